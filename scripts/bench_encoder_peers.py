#!/usr/bin/env python3
"""onnxruntime (one thread, batch 1) on the ONNX files the Rust encoder benchmark wrote, for a
side-by-side comparison with tract. Outside the Rust build and the tests.

  pip install onnxruntime numpy
  MMPLACE_BENCH_ONNX_DIR=/tmp/onnx cargo bench -p mmplace-model --bench encoder
  python3 scripts/bench_encoder_peers.py /tmp/onnx
"""
import pathlib, statistics, sys, time
import numpy as np
import onnxruntime as ort

def main(directory):
    for path in sorted(pathlib.Path(directory).glob("*.onnx")):
        opts = ort.SessionOptions()
        opts.intra_op_num_threads = 1
        opts.inter_op_num_threads = 1
        sess = ort.InferenceSession(str(path), opts, providers=["CPUExecutionProvider"])
        shape = sess.get_inputs()[0].shape
        x = (np.arange(int(np.prod(shape[1:]))) % 97 / 97.0).astype(np.float32).reshape([1] + list(shape[1:]))
        for _ in range(5):
            sess.run(None, {"heatmap": x})
        runs = []
        for _ in range(7):
            n, t0 = 0, time.perf_counter()
            while time.perf_counter() - t0 < 1.0:
                sess.run(None, {"heatmap": x})
                n += 1
            runs.append((time.perf_counter() - t0) / n * 1e3)
        print(f"onnxruntime {ort.__version__} {path.stem}: median {statistics.median(runs):.3f} ms (min {min(runs):.3f}, max {max(runs):.3f}) over 7 runs")

if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else "/tmp/onnx")
