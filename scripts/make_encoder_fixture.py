#!/usr/bin/env python3
"""Write tests/fixtures/encoder/tiny_encoder.onnx: a small spatial encoder with the mmplace I/O
contract (input [N, 1, A, R] float32, output [N, D] L2-normalised), built with the `onnx`
package exactly as a user's PyTorch export would look (Conv, Relu, MaxPool, Flatten, and the
L2 norm as x / sqrt(sum(x^2) + eps)), together with an input batch and the output computed
here by plain numpy loops — the golden that tract must reproduce.

Run: pip install onnx numpy && python3 scripts/make_encoder_fixture.py   (deterministic)
"""
import pathlib
import numpy as np
import onnx
from onnx import TensorProto, helper, numpy_helper

OUT = pathlib.Path(__file__).resolve().parent.parent / "tests" / "fixtures" / "encoder"
A, R = 16, 64             # heatmap rows (angle) x columns (range)
CH = [1, 4, 8]            # two conv blocks
POOL = (2, 4)             # the paper's max-pool: 2 along angle, 4 along range
EPS = 1e-12


def conv3x3(x, w, b):
    n, c, h, wd = x.shape
    out = np.zeros((n, w.shape[0], h, wd), dtype=np.float64)
    xp = np.pad(x, ((0, 0), (0, 0), (1, 1), (1, 1)))
    for o in range(w.shape[0]):
        for i in range(c):
            for dy in range(3):
                for dx in range(3):
                    out[:, o] += w[o, i, dy, dx] * xp[:, i, dy:dy + h, dx:dx + wd]
        out[:, o] += b[o]
    return out


def maxpool(x, k):
    n, c, h, w = x.shape
    return x[:, :, : h // k[0] * k[0], : w // k[1] * k[1]].reshape(n, c, h // k[0], k[0], w // k[1], k[1]).max(axis=(3, 5))


def main():
    rng = np.random.default_rng(1642)
    weights, nodes, inits = [], [], []
    prev = "heatmap"
    for k in range(len(CH) - 1):
        w = (rng.standard_normal((CH[k + 1], CH[k], 3, 3)) * np.sqrt(2.0 / (9 * CH[k]))).astype(np.float32)
        b = (rng.standard_normal(CH[k + 1]) * 0.05).astype(np.float32)
        weights.append((w, b))
        inits += [numpy_helper.from_array(w, f"conv{k}.weight"), numpy_helper.from_array(b, f"conv{k}.bias")]
        nodes += [
            helper.make_node("Conv", [prev, f"conv{k}.weight", f"conv{k}.bias"], [f"c{k}"], kernel_shape=[3, 3], pads=[1, 1, 1, 1]),
            helper.make_node("Relu", [f"c{k}"], [f"r{k}"]),
            helper.make_node("MaxPool", [f"r{k}"], [f"p{k}"], kernel_shape=list(POOL), strides=list(POOL)),
        ]
        prev = f"p{k}"
    inits += [numpy_helper.from_array(np.array([1], dtype=np.int64), "axes"), numpy_helper.from_array(np.array(EPS, dtype=np.float32), "eps")]
    nodes += [
        helper.make_node("Flatten", [prev], ["flat"], axis=1),
        helper.make_node("Mul", ["flat", "flat"], ["sq"]),
        helper.make_node("ReduceSum", ["sq", "axes"], ["ss"], keepdims=1),
        helper.make_node("Add", ["ss", "eps"], ["sse"]),
        helper.make_node("Sqrt", ["sse"], ["norm"]),
        helper.make_node("Div", ["flat", "norm"], ["descriptor"]),
    ]
    d = CH[-1] * (A // POOL[0] ** 2) * (R // POOL[1] ** 2)
    graph = helper.make_graph(
        nodes, "tiny_encoder",
        [helper.make_tensor_value_info("heatmap", TensorProto.FLOAT, ["N", 1, A, R])],
        [helper.make_tensor_value_info("descriptor", TensorProto.FLOAT, ["N", d])],
        inits,
    )
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", 13)], producer_name="mmplace-fixture")
    onnx.checker.check_model(model)
    OUT.mkdir(parents=True, exist_ok=True)
    onnx.save(model, OUT / "tiny_encoder.onnx")

    x = rng.random((3, 1, A, R)).astype(np.float32)
    x /= x.max(axis=(1, 2, 3), keepdims=True)  # the paper's loader: divide by the frame maximum
    h = x.astype(np.float64)
    for w, b in weights:
        h = maxpool(np.maximum(conv3x3(h, w.astype(np.float64), b.astype(np.float64)), 0.0), POOL)
    flat = h.reshape(h.shape[0], -1)
    y = flat / np.sqrt((flat ** 2).sum(axis=1, keepdims=True) + EPS)
    np.save(OUT / "tiny_input.npy", x)
    np.save(OUT / "tiny_output.npy", y.astype(np.float32))
    print(f"wrote {OUT}: input {x.shape}, descriptor {y.shape}")


if __name__ == "__main__":
    main()
