#!/usr/bin/env bash
# Every benchmark in one Markdown table with the peers beside ours: the heatmap (numpy), the
# encoder (onnxruntime, on the same ONNX files), the map scan (faiss, on descriptors of the same
# statistics) and the chain end to end — one thread each, medians with their spread, the CPU
# named. The peers live in a venv outside the clone, pinned. Not part of .ci/run: timings are
# for people, never asserted. Takes about 10 minutes; run it on an otherwise idle machine.
#   bash scripts/bench.sh [--runs 5] [--rounds 3] [--map-dim 2048]
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh >&2
source scripts/env.sh
venv="$MMPLACE_CACHE/tools/bench-py"
want="numpy==2.2.6 onnxruntime==1.23.2 faiss-cpu==1.12.0"
if [ "$(cat "$venv/.pins" 2>/dev/null)" != "$want" ]; then
  python3 -c 'import ensurepip' 2>/dev/null || { echo "python3-venv is missing (apt-get install python3-venv)" >&2; exit 1; }
  python3 -m venv "$venv"
  # shellcheck disable=SC2086
  "$venv/bin/pip" install --quiet $want
  echo "$want" > "$venv/.pins"
fi
cargo build --release --locked -p mmplace-cli
cargo bench --locked -p mmplace-index --bench search --no-run
"$venv/bin/python" scripts/bench_all.py "$@"
