#!/usr/bin/env python3
"""Runs a WASI command module under the wasmtime runtime that PyPI's `wasmtime` package ships (the
gateway tests' host): stdin and stdout from files (its WASI config takes no in-memory pipes),
stderr inherited, directories preopened, the module's exit code as ours; compile and run times
on stderr.

Usage: wasi-run.py --stdin FILE --stdout FILE [--dir HOST::GUEST ...] MODULE -- ARGS...
"""
import argparse
import sys
import time

import wasmtime


def main():
    p = argparse.ArgumentParser()
    p.add_argument("module")
    p.add_argument("--stdin", required=True)
    p.add_argument("--stdout", required=True)
    p.add_argument("--dir", action="append", default=[], help="HOST::GUEST, preopened")
    p.add_argument("args", nargs=argparse.REMAINDER)
    a = p.parse_args()
    args = a.args[1:] if a.args[:1] == ["--"] else a.args
    engine = wasmtime.Engine()
    t0 = time.perf_counter()
    module = wasmtime.Module.from_file(engine, a.module)
    t1 = time.perf_counter()
    linker = wasmtime.Linker(engine)
    linker.define_wasi()
    store = wasmtime.Store(engine)
    wasi = wasmtime.WasiConfig()
    wasi.argv = ["mmplace", *args]
    wasi.stdin_file = a.stdin
    wasi.stdout_file = a.stdout
    wasi.inherit_stderr()
    for d in a.dir:
        host, _, guest = d.partition("::")
        wasi.preopen_dir(host, guest or host)
    store.set_wasi(wasi)
    start = linker.instantiate(store, module).exports(store)["_start"]
    code = 0
    t2 = time.perf_counter()
    try:
        start(store)
    except wasmtime.ExitTrap as e:
        code = e.code
    t3 = time.perf_counter()
    print(f"wasi-run: compile {t1 - t0:.2f} s, instantiate {t2 - t1:.3f} s, run {t3 - t2:.3f} s", file=sys.stderr)
    sys.exit(code)


if __name__ == "__main__":
    main()
