#!/usr/bin/env bash
# The gateway module under wasmtime: the CLI built for wasm32-wasip1 (no training) runs
# `mmplace stream` on a capture and on a UART stream from stdin under PyPI's wasmtime runtime
# (scripts/wasi-run.py; installed by scripts/tools.sh), and gives the native CLI's JSON lines:
# the same frames, matches and counters, squared distances within 1e-5 (latencies differ).
# Usage: bash scripts/test-wasi.sh [PATH/TO/native/mmplace]
set -euo pipefail
cd "$(dirname "$0")/.."
source scripts/env.sh
tools="${XDG_CACHE_HOME:-$HOME/.cache}/mmplace/tools"
python="$tools/wasmtime-py/bin/python"
[ -x "$python" ] || { echo "test-wasi: no wasmtime host at $python; run bash scripts/tools.sh" >&2; exit 1; }
native=${1:-$CARGO_TARGET_DIR/debug/mmplace}
cargo build --locked --profile wasm -p mmplace-cli --no-default-features --target wasm32-wasip1
module="$CARGO_TARGET_DIR/wasm32-wasip1/wasm/mmplace.wasm"
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
fixtures=tests/fixtures/browser
run_both() { # name stdin-file args...
  local name=$1 input=$2
  shift 2
  "$native" stream "$@" < "$input" > "$work/$name.native.jsonl"
  local guest=("${@//$fixtures/fixtures}")
  "$python" scripts/wasi-run.py --stdin "$input" --stdout "$work/$name.wasi.jsonl" \
    --dir "$fixtures::fixtures" "$module" -- stream "${guest[@]}"
  python3 - "$work/$name.native.jsonl" "$work/$name.wasi.jsonl" "$name" <<'PY'
import json, sys
native, wasi = ([json.loads(l) for l in open(f)] for f in sys.argv[1:3])
name = sys.argv[3]
assert len(native) == len(wasi) and len(native) > 1, f"{name}: {len(native)} native lines, {len(wasi)} under wasmtime"
for n, w in zip(native[:-1], wasi[:-1]):
    assert n["frame"] == w["frame"], (n["frame"], w["frame"])
    assert [m["entry"] for m in n["top"]] == [m["entry"] for m in w["top"]], f"{name} frame {n['frame']}: matches differ"
    for a, b in zip(n["top"], w["top"]):
        assert abs(a["distance"] ** 2 - b["distance"] ** 2) < 1e-5, (a["distance"], b["distance"])
assert native[-1] == wasi[-1], f"{name}: counters differ: {native[-1]} vs {wasi[-1]}"
print(f"test-wasi: {name}: {len(native) - 1} frames, the same under wasmtime as native")
PY
}
run_both capture "$fixtures/paper_targets.bin" --radar-config "$fixtures/paper_targets.cfg" --map "$fixtures/map.bin" --top 3
# The TI demo stream for the same radar, frames written by the bench command's encoder of the
# format, with garbage between them.
"$native" bench pipeline --radar-config "$fixtures/paper_targets.cfg" --write-inputs "$work" --runs 1 --frames 1 --map-entries 1 --json > /dev/null
python3 -c 'import sys; b = open(sys.argv[1], "rb").read(); open(sys.argv[2], "wb").write(b[:120000] + b"U" * 333 + b[120000:320000])' \
  "$work/uart.bin" "$work/uart-garbage.bin"
run_both uart "$work/uart-garbage.bin" --format uart --radar-config "$fixtures/paper_targets.cfg" --map "$fixtures/map.bin"
