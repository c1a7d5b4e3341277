#!/usr/bin/env python3
"""Every benchmark in one Markdown table, with the peers beside ours (scripts/bench.sh runs it).

Stages, all one thread:
- heatmap: `mmplace bench pipeline` (IF capture → heatmap) against numpy on the same capture size
  (the same chirp-sum-first formula: de-interleave, Σ loops, range FFT, zero-padded angle FFT);
- encoder: tract (`mmplace bench encoder`) against onnxruntime on the same ONNX files, alternating;
- map: `cargo bench -p mmplace-index --bench search` against faiss (IndexFlatL2, and PCA + SQ8
  like the compact store) on random-walk descriptors of the same statistics;
- end to end: `mmplace bench pipeline` (IF → heatmap → descriptor → match).

A peer whose Python package is missing gets "not installed". Outside `.ci/run`: timings are for
people, never asserted.
"""
import argparse, json, os, pathlib, platform, re, statistics, subprocess, sys, tempfile, time

ROOT = pathlib.Path(__file__).resolve().parent.parent
CACHE = pathlib.Path(os.environ.get("XDG_CACHE_HOME", pathlib.Path.home() / ".cache"))
TARGET = pathlib.Path(os.environ.get("CARGO_TARGET_DIR", CACHE / "mmplace" / "target"))
MMPLACE = TARGET / "release" / "mmplace"

try:
    import numpy as np
except ImportError:
    np = None


def cpu_name():
    try:
        for line in subprocess.run(["lscpu"], capture_output=True, text=True).stdout.splitlines():
            if line.startswith("Model name:"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown CPU"


def spread(values):
    return statistics.median(values), min(values), max(values)


def fmt(m, lo, hi, unit="ms"):
    return f"{m:.3f} {unit} ({lo:.3f}–{hi:.3f})"


def mmplace_json(*args):
    out = subprocess.run([str(MMPLACE), *args, "--json"], check=True, capture_output=True, text=True).stdout
    return [json.loads(l) for l in out.splitlines() if l.startswith("{")]


# ---------------------------------------------------------------- heatmap
def numpy_heatmap_ms(samples, loops, virtual, angle_bins, range_bins, runs):
    """The heatmap of one DCA1000 frame (complex, 2 lanes: I0 I1 Q0 Q1 words) in numpy."""
    rng = np.random.default_rng(1)
    raw = rng.integers(-2000, 2000, size=samples * loops * virtual * 2, dtype=np.int16).tobytes()
    window = np.ones(samples, np.float32)

    def frame():
        w = np.frombuffer(raw, dtype=np.int16).reshape(-1, 4)
        iq = np.empty((w.shape[0], 2), np.complex64)
        iq[:, 0] = w[:, 0] + 1j * w[:, 2]
        iq[:, 1] = w[:, 1] + 1j * w[:, 3]
        cube = iq.reshape(loops, virtual, samples)
        summed = cube.sum(axis=0) * window            # Σ chirps first (FFTs are linear)
        rng_fft = np.fft.fft(summed, axis=1)[:, :range_bins]
        ang = np.fft.fftshift(np.fft.fft(rng_fft, n=angle_bins, axis=0), axes=0)
        return np.abs(ang)

    for _ in range(3):
        frame()
    per_run = []
    for _ in range(runs):
        n, t0 = 0, time.perf_counter()
        while time.perf_counter() - t0 < 0.5:
            frame()
            n += 1
        per_run.append((time.perf_counter() - t0) / n * 1e3)
    return spread(per_run)


# ---------------------------------------------------------------- encoder
def onnxruntime_ms(path, runs, seconds):
    # The same protocol as scripts/bench_encoder_peers.py, which imports onnxruntime on load.
    sys.path.insert(0, str(ROOT / "scripts"))
    from bench_encoder_peers import time_onnxruntime
    return time_onnxruntime(path, runs, seconds)


def conv_gflop(h, w, channels, pools):
    """Multiply-adds ×2 of the encoder's 3×3 convolutions (the rest is noise beside them)."""
    flop, cin = 0, 1
    for cout, (ph, pw) in zip(channels, pools):
        flop += 2 * h * w * cin * cout * 9
        h, w, cin = h // ph, w // pw, cout
    return flop / 1e9


ARCH_GFLOP = {
    "default_32x512": conv_gflop(32, 512, [16, 32, 64, 128], [(2, 4), (2, 4), (2, 2), (2, 2)]),
    # The shipped model: two encoders of the default architecture side by side (models/README.md).
    "mmplace-default": 2 * conv_gflop(32, 512, [16, 32, 64, 128], [(2, 4), (2, 4), (2, 2), (2, 2)]),
    "paper_64x768": conv_gflop(64, 768, [64, 128, 256, 512], [(2, 4)] * 4),
}


def fma_peak_gflops():
    """One core's FMA peak at its widest vectors (scripts/fma-peak, built for this CPU) and the
    lanes it reached it at, or (None, None) if it cannot be built."""
    target = TARGET / "fma-peak"
    env = dict(os.environ, CARGO_TARGET_DIR=str(target), RUSTFLAGS="-C target-cpu=native")
    try:
        subprocess.run(["cargo", "build", "--release", "--locked", "-q", "--manifest-path",
                        str(ROOT / "scripts" / "fma-peak" / "Cargo.toml")], env=env, check=True, capture_output=True)
        out = subprocess.run([str(target / "release" / "fma-peak")], check=True, capture_output=True, text=True).stdout
        peak = json.loads(out)
        return peak["gflops"], peak["lanes"]
    except (OSError, subprocess.CalledProcessError, ValueError, KeyError):
        return None, None


# ---------------------------------------------------------------- map
def walk(n, dim, seed):
    """Random-walk ReLU descriptors, L2-normalised: the Rust bench's recipe (another generator)."""
    rng = np.random.default_rng(seed)
    state = rng.standard_normal(dim).astype(np.float32)
    out = np.empty((n, dim), np.float32)
    for i in range(n):
        state = 0.97 * state + 0.25 * rng.standard_normal(dim).astype(np.float32)
        v = np.maximum(state, 0)
        out[i] = v / np.linalg.norm(v)
    return out


# faiss picks its build (generic, AVX2, AVX-512) at import from the CPU's flags, and that is not
# always its fastest: on a Zen 5 EPYC faiss-cpu 1.12.0's AVX-512 build ran SQ8 over 100k × 248
# in 32.7 ms per query, its AVX2 build in 2.9. The peer is faiss at its best, so each build this
# CPU can run is timed on a small SQ8 scan in a process of its own, and the fastest is imported.
FAISS_PROBE = """
import time, numpy as np, faiss
faiss.omp_set_num_threads(1)
x = np.random.default_rng(0).standard_normal((20000, 248)).astype("float32")
index = faiss.IndexScalarQuantizer(248, faiss.ScalarQuantizer.QT_8bit)
index.train(x)
index.add(x)
best = 1e9
for _ in range(20):
    t = time.perf_counter()
    index.search(x[:1], 10)
    best = min(best, time.perf_counter() - t)
print(best)
"""


def pick_faiss_build():
    """Sets FAISS_OPT_LEVEL to the fastest faiss build this CPU runs; returns its name, or None."""
    if "FAISS_OPT_LEVEL" in os.environ:
        return os.environ["FAISS_OPT_LEVEL"]
    try:
        sets = subprocess.run([sys.executable, "-c", "import faiss.loader as l; print(' '.join(l.supported_instruction_sets()))"],
                              check=True, capture_output=True, text=True).stdout.split()
        # As faiss's loader reads them: any AVX512* flag means its AVX-512 build runs.
        builds = [b for b in ("AVX512", "AVX2") if any(x.upper().startswith(b) for x in sets)] + ["generic"]
        times = {}
        for build in builds:
            env = dict(os.environ, FAISS_OPT_LEVEL=build)
            out = subprocess.run([sys.executable, "-c", FAISS_PROBE], env=env, check=True, capture_output=True, text=True)
            times[build] = float(out.stdout.split()[-1])
    except (OSError, subprocess.CalledProcessError, ValueError, IndexError):
        return None
    best = min(times, key=times.get)
    os.environ["FAISS_OPT_LEVEL"] = best
    return best


def faiss_rows(n, dim, runs, which):
    """faiss's stores named in `which` ("exact", "compact"), as the Rust rows have them."""
    import faiss
    faiss.omp_set_num_threads(1)
    data, queries = walk(n, dim, 1), walk(64, dim, 2)
    learn = data[: min(n, 10_000)]
    rows = []
    stores = [("exact", "IndexFlatL2 (exact)", lambda: faiss.IndexFlatL2(dim)),
              ("compact", "PCA248 + SQ8 (as compact)", lambda: faiss.IndexPreTransform(
                  faiss.PCAMatrix(dim, 248), faiss.IndexScalarQuantizer(248, faiss.ScalarQuantizer.QT_8bit)))]
    for store, name, make in stores:
        if store not in which:
            continue
        index = make()
        index.train(learn)
        index.add(data)
        for batch in (1, 16):
            per = []
            for _ in range(runs):
                t0 = time.perf_counter()
                for s in range(0, len(queries), batch):
                    index.search(queries[s:s + batch], 10)
                per.append((time.perf_counter() - t0) / len(queries) * 1e3)
            rows.append((store, name, batch, spread(per)))
    return rows


def rust_map_rows(dim):
    env = dict(os.environ, MMPLACE_BENCH_DIMS=str(dim), CARGO_TARGET_DIR=str(TARGET))
    out = subprocess.run(["cargo", "bench", "--locked", "-q", "-p", "mmplace-index", "--bench", "search"],
                         cwd=ROOT, env=env, check=True, capture_output=True, text=True).stdout
    rows = []
    for line in out.splitlines():
        cells = [c.strip() for c in line.strip("|").split("|")]
        if len(cells) != 9 or not cells[0].isdigit():
            continue
        row = {"dim": int(cells[0]), "entries": int(cells[1]), "store": cells[2], "bytes": int(cells[3]),
               "mb": cells[4], "batch": int(cells[5]) if cells[5].isdigit() else None, "note": cells[6]}
        if row["batch"] is not None:
            row.update(median=float(cells[6]), spread=cells[7], gbs=cells[8])
        rows.append(row)
    return rows


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--runs", type=int, default=5)
    ap.add_argument("--rounds", type=int, default=3, help="alternating tract/onnxruntime rounds")
    ap.add_argument("--map-dim", type=int, default=2048)
    args = ap.parse_args()
    if not MMPLACE.exists():
        sys.exit(f"{MMPLACE} not found: scripts/bench.sh builds it")
    rows = []   # (stage, what, ours, peer, peer figure)

    # Heatmap and end to end.
    p = mmplace_json("bench", "pipeline", "--runs", str(args.runs))[0]
    h = p["heatmap_fps"]
    ours_h = fmt(1e3 / h["median"], 1e3 / h["max"], 1e3 / h["min"])
    if np is not None:
        peer = fmt(*numpy_heatmap_ms(1024, 64, 8, 64, 768, args.runs))
        rows.append(("heatmap", "IF frame (1024 × 64 loops × 8 virtual, 2 MiB) → 64 × 768", ours_h,
                     f"numpy {np.__version__}", peer))
    else:
        rows.append(("heatmap", "IF frame → 64 × 768", ours_h, "numpy", "not installed"))

    # Encoder.
    peak, peak_lanes = fma_peak_gflops()
    with tempfile.TemporaryDirectory() as tmp:
        subprocess.run([str(MMPLACE), "bench", "encoder", "--write-onnx", tmp, "--runs", "1", "--seconds", "0.05"],
                       check=True, capture_output=True)
        models = sorted(pathlib.Path(tmp).glob("*.onnx")) + [ROOT / "models" / "mmplace-default.onnx"]
        try:
            import onnxruntime as ort
            peer_name = f"onnxruntime {ort.__version__}"
        except ImportError:
            ort = None
            peer_name = "onnxruntime"
        for path in models:
            tract, onnx = [], []
            for _ in range(args.rounds):
                tract.append(mmplace_json("bench", "encoder", "--model", str(path), "--runs", str(args.runs))[0]["median_ms"])
                if ort is not None:
                    onnx.append(onnxruntime_ms(path, args.runs, 1.0))
            ours = fmt(*spread(tract))
            gflop = ARCH_GFLOP.get(path.stem)
            if gflop and peak:
                share = gflop / (statistics.median(tract) * 1e-3) / peak
                ours += f"; {gflop / (statistics.median(tract) * 1e-3):.0f} GFLOP/s, {100 * share:.0f} % of one core's FMA peak"
            if ort is None:
                peer = "not installed"
            else:
                ratio = statistics.median(t / o for t, o in zip(tract, onnx))
                peer = f"{fmt(*spread(onnx))}; tract/onnxruntime {ratio:.2f}×"
            rows.append(("encoder", f"{path.stem}, batch 1", ours, peer_name, peer))

    # Map.
    faiss_build = pick_faiss_build()
    try:
        import faiss  # noqa: F401
        have_faiss = np is not None
    except ImportError:
        have_faiss = False
    rust = rust_map_rows(args.map_dim)
    peers = {}
    if have_faiss:
        # Only what the Rust bench ran (it skips the exact store where it would not fit).
        for n in sorted({r["entries"] for r in rust}):
            which = {r["store"] for r in rust if r["entries"] == n and r["batch"] is not None}
            for store, name, batch, s in faiss_rows(n, args.map_dim, args.runs, which):
                peers[(n, store, batch)] = (name, s)
    for r in rust:
        if r["batch"] is None:
            rows.append(("map", f"{r['entries']} × {r['dim']}-d, {r['store']} ({r['bytes']} B/entry, {r['mb']} MB)",
                         r["note"], "", ""))
            continue
        what = f"{r['entries']} × {r['dim']}-d, {r['store']} ({r['bytes']} B/entry), {r['batch']} quer{'y' if r['batch'] == 1 else 'ies'} at once, top 10"
        lo, hi = (float(x) for x in r["spread"].split("–"))
        ours = f"{fmt(r['median'], lo, hi)} per query, {r['gbs']} GB/s"
        peer = peers.get((r["entries"], r["store"], r["batch"]))
        build = f", {faiss_build} build" if faiss_build else ""
        rows.append(("map", what, ours, f"faiss {peer[0]}{build}" if peer else "faiss",
                     f"{fmt(*peer[1])} per query" if peer else "not installed"))

    pf = p["pipeline_fps"]
    rows.append(("end to end", f"IF frame → heatmap → descriptor → match ({p['map_entries']} entries)",
                 fmt(1e3 / pf["median"], 1e3 / pf["max"], 1e3 / pf["min"]), "", ""))

    peak_text = (f"; one core's FMA peak {peak:.1f} GFLOP/s at {peak_lanes} f32 lanes (scripts/fma-peak)"
                 if peak else "")
    print(f"CPU: {cpu_name()}; one thread; medians of {args.runs} runs (min–max){peak_text}\n")
    print("| stage | what | mmplace | peer | peer figure |")
    print("|---|---|---|---|---|")
    for r in rows:
        print("| " + " | ".join(r) + " |")


if __name__ == "__main__":
    main()
