#!/usr/bin/env python3
"""A wasmtime host with the wasmtime CLI's `run` and `compile` command lines, on the wasmtime
runtime that PyPI's `wasmtime` package ships prebuilt (the CLI takes ~16 minutes to build here).
The gateway tests and benchmarks run the WASI module through it; a gateway with the wasmtime CLI
runs the very same command lines.

  wasmtime-host.py run [--dir HOST[::GUEST]]... [--env K=V]... [--allow-precompiled]
                       [-W max-memory-size=BYTES] [--report FILE] MODULE [ARGS...]
  wasmtime-host.py compile MODULE -o OUT.cwasm

stdin, stdout and stderr are the process's own (pipes and FIFOs stream). The exit code is the
module's; a trap prints `wasmtime-host: trap: …` and exits with 134, as the wasmtime CLI does.
`--report FILE` writes a JSON object: load (compile or deserialize), instantiate and run seconds,
and the linear memory's final size, which is its peak (wasm memory never shrinks).
"""
import argparse
import json
import sys
import time

import wasmtime


def engine():
    # The same settings for `compile` and `run`: a .cwasm only loads into an engine configured
    # as the one that wrote it.
    config = wasmtime.Config()
    config.wasm_simd = True
    config.wasm_relaxed_simd = True
    config.cranelift_opt_level = "speed"
    return wasmtime.Engine(config)


def run(a):
    eng = engine()
    t0 = time.perf_counter()
    with open(a.module, "rb") as f:
        precompiled = f.read(4) != b"\0asm"
    if precompiled:
        if not a.allow_precompiled:
            sys.exit(f"wasmtime-host: {a.module} is not a wasm module; a .cwasm needs --allow-precompiled")
        module = wasmtime.Module.deserialize_file(eng, a.module)
    else:
        module = wasmtime.Module.from_file(eng, a.module)
    t1 = time.perf_counter()
    linker = wasmtime.Linker(eng)
    linker.define_wasi()
    store = wasmtime.Store(eng)
    for w in a.W:
        key, _, value = w.partition("=")
        if key != "max-memory-size" or not value.isdigit():
            sys.exit(f"wasmtime-host: -W {w}: only max-memory-size=BYTES is known here")
        # A memory.grow past the cap fails (the guest sees an allocation failure), as in the CLI.
        store.set_limits(memory_size=int(value))
    wasi = wasmtime.WasiConfig()
    wasi.argv = [a.module, *a.args]
    wasi.inherit_stdin()
    wasi.inherit_stdout()
    wasi.inherit_stderr()
    names, values = [], []
    for kv in a.env:
        k, _, v = kv.partition("=")
        names.append(k)
        values.append(v)
    wasi.env = list(zip(names, values))
    for d in a.dir:
        host, _, guest = d.partition("::")
        wasi.preopen_dir(host, guest or host)
    store.set_wasi(wasi)
    instance = linker.instantiate(store, module)
    exports = instance.exports(store)
    t2 = time.perf_counter()
    code = 0
    try:
        exports["_start"](store)
    except wasmtime.ExitTrap as e:
        code = e.code
    except (wasmtime.Trap, wasmtime.WasmtimeError) as e:
        print(f"wasmtime-host: trap: {e}", file=sys.stderr)
        code = 134
    t3 = time.perf_counter()
    if a.report:
        memory = exports["memory"]
        report = {
            "precompiled": precompiled,
            "load_s": t1 - t0,
            "instantiate_s": t2 - t1,
            "run_s": t3 - t2,
            "memory_bytes": memory.data_len(store),
            "exit_code": code,
        }
        with open(a.report, "w") as f:
            json.dump(report, f)
    sys.stdout.flush()
    sys.exit(code)


def compile_module(a):
    eng = engine()
    t0 = time.perf_counter()
    module = wasmtime.Module.from_file(eng, a.module)
    with open(a.output, "wb") as f:
        f.write(module.serialize())
    print(f"wasmtime-host: compiled {a.module} → {a.output} in {time.perf_counter() - t0:.1f} s", file=sys.stderr)


def main():
    p = argparse.ArgumentParser(prog="wasmtime-host.py")
    sub = p.add_subparsers(dest="command", required=True)
    r = sub.add_parser("run")
    r.add_argument("--dir", action="append", default=[], help="HOST[::GUEST], preopened")
    r.add_argument("--env", action="append", default=[], help="K=V for the guest")
    r.add_argument("--allow-precompiled", action="store_true")
    r.add_argument("-W", action="append", default=[], help="max-memory-size=BYTES")
    r.add_argument("--report", help="write load/instantiate/run times and memory here (JSON)")
    r.add_argument("module")
    r.add_argument("args", nargs=argparse.REMAINDER)
    c = sub.add_parser("compile")
    c.add_argument("module")
    c.add_argument("-o", "--output", required=True)
    a = p.parse_args()
    run(a) if a.command == "run" else compile_module(a)


if __name__ == "__main__":
    main()
