#!/usr/bin/env python3
"""tract (through `mmplace bench encoder`) and onnxruntime side by side on the same ONNX files:
batch 1, one thread, same input, same protocol (warm-up, then timed runs of about a second,
median with min and max). The two runtimes alternate, round by round, so a noisy machine hits
both alike. Outside the Rust build and the tests.

  pip install onnxruntime numpy
  source scripts/env.sh && cargo build --release -p mmplace-cli
  python3 scripts/bench_encoder_peers.py [--rounds 3] [--runs 5] [--nodes] [model.onnx ...]

Without model files it times the two built-in architectures (random weights). --nodes adds
onnxruntime's own time per node (its profiler, median over the runs), to set beside
`cargo run --release -p mmplace-model --example profile_encoder -- paper --nodes`.
"""
import argparse, json, os, pathlib, shutil, statistics, subprocess, sys, tempfile, time
import numpy as np
import onnxruntime as ort

ROOT = pathlib.Path(__file__).resolve().parent.parent
# Where scripts/env.sh builds (run.sh and test.sh source it), unless CARGO_TARGET_DIR says otherwise.
CACHE = pathlib.Path(os.environ.get("XDG_CACHE_HOME", pathlib.Path.home() / ".cache"))
TARGET = pathlib.Path(os.environ.get("CARGO_TARGET_DIR", CACHE / "mmplace" / "target"))
MMPLACE = TARGET / "release" / "mmplace"


def onnxruntime_session(path, profile_prefix=None):
    """One-thread CPU session on `path` and the input it runs on (batch 1, as tract's bench)."""
    opts = ort.SessionOptions()
    opts.intra_op_num_threads = 1
    opts.inter_op_num_threads = 1
    if profile_prefix:
        opts.enable_profiling = True
        opts.profile_file_prefix = profile_prefix
    sess = ort.InferenceSession(str(path), opts, providers=["CPUExecutionProvider"])
    inp = sess.get_inputs()[0]
    x = (np.arange(int(np.prod(inp.shape[1:]))) % 97 / 97.0).astype(np.float32).reshape([1] + list(inp.shape[1:]))
    return sess, {inp.name: x}


def time_onnxruntime(path, runs, seconds):
    sess, feed = onnxruntime_session(path)
    t0 = time.perf_counter()
    while time.perf_counter() - t0 < seconds / 5:
        sess.run(None, feed)
    out = []
    for _ in range(runs):
        n, t0 = 0, time.perf_counter()
        while time.perf_counter() - t0 < seconds:
            sess.run(None, feed)
            n += 1
        out.append((time.perf_counter() - t0) / n * 1e3)
    return statistics.median(out)


def onnxruntime_nodes(path, frames):
    """Median time per node over `frames` runs, from onnxruntime's profiler: [(node, op, ms)]."""
    sess, feed = onnxruntime_session(path, str(pathlib.Path(tempfile.mkdtemp(prefix="mmplace-ort-")) / "profile"))
    for _ in range(frames):
        sess.run(None, feed)
    profile = pathlib.Path(sess.end_profiling())
    events = json.loads(profile.read_text())
    shutil.rmtree(profile.parent, ignore_errors=True)
    times = {}
    for e in events:
        if e.get("cat") == "Node" and e["name"].endswith("_kernel_time"):
            times.setdefault((e["name"][: -len("_kernel_time")], e["args"].get("op_name", "?")), []).append(e["dur"])
    # The first frames include the session's warm-up; the median leaves them out.
    return [(name, op, statistics.median(d) / 1e3) for (name, op), d in times.items()]


def time_tract(path, runs, seconds):
    cmd = [str(MMPLACE), "bench", "encoder", "--model", str(path), "--runs", str(runs), "--seconds", str(seconds), "--json"]
    line = subprocess.run(cmd, check=True, capture_output=True, text=True).stdout.strip().splitlines()[-1]
    return json.loads(line)["median_ms"]


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("models", nargs="*")
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--runs", type=int, default=5)
    ap.add_argument("--seconds", type=float, default=1.0)
    ap.add_argument("--nodes", action="store_true", help="also onnxruntime's time per node")
    args = ap.parse_args()
    if not MMPLACE.exists():
        sys.exit(f"{MMPLACE} not found: source scripts/env.sh && cargo build --release -p mmplace-cli first")
    tmp = tempfile.mkdtemp(prefix="mmplace-bench-")
    try:
        run(args, tmp)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def run(args, tmp):
    models = [pathlib.Path(m) for m in args.models]
    if not models:
        subprocess.run([str(MMPLACE), "bench", "encoder", "--write-onnx", tmp, "--runs", "1", "--seconds", "0.05"],
                       check=True, capture_output=True)
        models = sorted(pathlib.Path(tmp).glob("*.onnx"))
    print(f"onnxruntime {ort.__version__}, tract via {MMPLACE.name}; batch 1, one thread; "
          f"{args.rounds} alternating rounds × median of {args.runs} runs of {args.seconds} s")
    for path in models:
        tract, onnx = [], []
        for _ in range(args.rounds):
            tract.append(time_tract(path, args.runs, args.seconds))
            onnx.append(time_onnxruntime(path, args.runs, args.seconds))
        ratios = [t / o for t, o in zip(tract, onnx)]
        print(f"{path.stem}: tract {statistics.median(tract):.3f} ms [{min(tract):.3f}–{max(tract):.3f}], "
              f"onnxruntime {statistics.median(onnx):.3f} ms [{min(onnx):.3f}–{max(onnx):.3f}], "
              f"tract/onnxruntime {statistics.median(ratios):.2f}× [{min(ratios):.2f}–{max(ratios):.2f}]")
        if args.nodes:
            # About a second of frames, at least 20.
            nodes = onnxruntime_nodes(path, max(20, int(1e3 / statistics.median(onnx))))
            for name, op, ms in nodes:
                print(f"  onnxruntime {ms:8.3f} ms  {op:14s} {name}")
            print(f"  onnxruntime {sum(ms for _, _, ms in nodes):8.3f} ms  in all nodes")


if __name__ == "__main__":
    main()
