#!/usr/bin/env python3
"""Recall@1 of faiss's stores on the encoder's own descriptors, beside mmplace's numbers.

Usage: pip install faiss-cpu numpy
       mmplace eval --dataset D --model M --save-descriptors --out E      (exact)
       mmplace eval --dataset D --model M --index compact --out E2         (compact, for the Rust figure)
       python3 scripts/bench_index_peers.py E [sequence1 sequence2 ...]

A query is correct if its top-1 map entry lies within 3 m (x, y), as in `mmplace eval`.
Outside the Rust build and the test path.
"""
import sys, glob, os, time
import numpy as np
import faiss

def recall1(index, db_xy, q, q_xy):
    _, ids = index.search(q, 1)
    d = np.linalg.norm(db_xy[ids[:, 0]] - q_xy, axis=1)
    return float(np.mean(d <= 3.0))

def stores(dim, n):
    out = [("faiss IndexFlatL2 (exact)", lambda: faiss.IndexFlatL2(dim), dim * 4)]
    out.append(("faiss SQ8", lambda: faiss.IndexScalarQuantizer(dim, faiss.ScalarQuantizer.QT_8bit), dim))
    for m in (64, 128, 256):
        if dim % m == 0:
            out.append((f"faiss PQ{m}x8", lambda m=m: faiss.IndexPQ(dim, m, 8), m))
    k = min(248, n - 1, dim)
    out.append((f"faiss PCA{k} + SQ8", lambda: faiss.IndexPreTransform(faiss.PCAMatrix(dim, k),
                faiss.IndexScalarQuantizer(k, faiss.ScalarQuantizer.QT_8bit)), k))
    if dim % 64 == 0:
        out.append(("faiss OPQ64 + PQ64x8", lambda: faiss.index_factory(dim, "OPQ64,PQ64"), 64))
    return out

def main():
    d = sys.argv[1]
    names = sys.argv[2:] or sorted({os.path.basename(p)[:-len("_map.npy")] for p in glob.glob(f"{d}/*_map.npy")})
    faiss.omp_set_num_threads(1)
    print("| sequence | store | bytes/entry | recall@1 | ms/query |")
    print("|---|---|---|---|---|")
    for s in names:
        db = np.load(f"{d}/{s}_map.npy").astype(np.float32)
        q = np.load(f"{d}/{s}_queries.npy").astype(np.float32)
        db_xy = np.load(f"{d}/{s}_map_xy.npy")
        q_xy = np.load(f"{d}/{s}_queries_xy.npy")
        for name, make, nbytes in stores(db.shape[1], db.shape[0]):
            try:
                index = make()
                index.train(db)
                index.add(db)
            except Exception as e:  # e.g. too few training points for 256 centroids
                print(f"| {s} | {name} | {nbytes} | n/a ({e.__class__.__name__}) | |")
                continue
            t = time.perf_counter()
            r = recall1(index, db_xy, q, q_xy)
            ms = (time.perf_counter() - t) * 1e3 / len(q)
            print(f"| {s} | {name} | {nbytes} | {100 * r:.1f} | {ms:.3f} |")

if __name__ == "__main__":
    main()
