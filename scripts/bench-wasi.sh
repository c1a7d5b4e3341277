#!/usr/bin/env bash
# The gateway module's figures under wasmtime (scripts/wasmtime-host.py, PyPI's wasmtime runtime)
# next to the native CLI built from the same code with the same features, in the same run:
# - start-up: a cold start (cranelift compiles the module) and a start from the precompiled
#   .cwasm, each to the end of `stream < /dev/null` (module loaded, default encoder built, the
#   counters line written); the host's own load + instantiate + run times, and the whole
#   process's wall time (which includes the Python host's ~0.2 s start that the wasmtime CLI
#   does not have);
# - per frame: `mmplace bench pipeline` (IF capture → heatmap → descriptor → match against a
#   2000-entry map, one thread) natively and in the module, rounds interleaved, for the shipped
#   default encoder and the paper's architecture (random weights); the median (min–max) of the
#   rounds' medians and the ratio.
# Usage: bash scripts/bench-wasi.sh [--rounds N]
set -euo pipefail
cd "$(dirname "$0")/.."
source scripts/env.sh
rounds=9
[ "${1:-}" = --rounds ] && rounds=$2
python=$(wasmtime_python)
cargo build --locked --release -p mmplace-cli --no-default-features
native=$CARGO_TARGET_DIR/release/mmplace
bash scripts/build-wasi.sh
module=pkg/wasi/mmplace.wasm
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
host() { "$python" scripts/wasmtime-host.py "$@"; }
host compile "$module" -o "$work/mmplace.cwasm"
"$native" bench encoder --write-onnx "$work" > /dev/null
echo "bench-wasi: $(lscpu | awk -F: '/Model name/ {gsub(/^ +/, "", $2); print $2; exit}'), $(nproc) cores; wasmtime (PyPI) $("$python" -c 'import importlib.metadata as m; print(m.version("wasmtime"))')"

startup() { # label module [--allow-precompiled]
  local label=$1 file=$2 i
  shift 2
  for i in $(seq 1 "$1"); do
    local t0=$EPOCHREALTIME
    host run "${@:2}" --report "$work/start.json" "$file" stream < /dev/null > /dev/null
    local t1=$EPOCHREALTIME
    python3 -c 'import json,sys; r = json.load(open(sys.argv[1])); print(r["load_s"] + r["instantiate_s"], r["run_s"], float(sys.argv[3]) - float(sys.argv[2]))' \
      "$work/start.json" "$t0" "$t1"
  done > "$work/start-$label.txt"
  python3 - "$label" "$work/start-$label.txt" <<'PY'
import statistics, sys
rows = [list(map(float, l.split())) for l in open(sys.argv[2])]
def fmt(xs):
    xs = [x * 1e3 for x in xs]
    return f"{statistics.median(xs):.1f} ms ({min(xs):.1f}–{max(xs):.1f})"
load, run, wall = zip(*rows)
print(f"bench-wasi: start-up {sys.argv[1]} ({len(rows)} runs): load + instantiate {fmt(load)}, "
      f"default encoder + first line {fmt(run)}, whole process {fmt(wall)}")
PY
}
startup cold "$module" 3
startup precompiled "$work/mmplace.cwasm" 7 --allow-precompiled

for model in default paper; do
  args=(bench pipeline --runs 3 --json)
  if [ $model = paper ]; then args+=(--model "$work/paper_64x768.onnx" --frames 5); else args+=(--frames 20); fi
  guest=("${args[@]//$work/work}")
  : > "$work/native-$model.jsonl"
  : > "$work/wasi-$model.jsonl"
  for _ in $(seq 1 "$rounds"); do
    "$native" "${args[@]}" >> "$work/native-$model.jsonl"
    host run --allow-precompiled --dir "$work::work" "$work/mmplace.cwasm" "${guest[@]}" >> "$work/wasi-$model.jsonl"
  done
  python3 - "$model" "$work/native-$model.jsonl" "$work/wasi-$model.jsonl" <<'PY'
import json, statistics, sys
model = sys.argv[1]
native, wasi = ([json.loads(l) for l in open(f)] for f in sys.argv[2:4])
def ms(rows, key):
    return [1e3 / r[key]["median"] for r in rows]
def fmt(xs):
    return f"{statistics.median(xs):.2f} ms ({min(xs):.2f}–{max(xs):.2f})"
for key, what in (("pipeline_fps", "frame (heatmap + encoder + match)"), ("heatmap_fps", "heatmap")):
    n, w = ms(native, key), ms(wasi, key)
    ratio = [b / a for a, b in zip(n, w)]
    print(f"bench-wasi: {model} encoder, {what}: native {fmt(n)}, wasmtime {fmt(w)}, "
          f"ratio {statistics.median(ratio):.2f} ({min(ratio):.2f}–{max(ratio):.2f})")
n = [r["uart_mb_per_s"]["median"] for r in native]
w = [r["uart_mb_per_s"]["median"] for r in wasi]
print(f"bench-wasi: UART decoder: native {statistics.median(n):.0f} MB/s, wasmtime {statistics.median(w):.0f} MB/s")
PY
done
