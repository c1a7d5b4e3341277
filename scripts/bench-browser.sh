#!/usr/bin/env bash
# Browser benchmarks beside the native figures (tests/browser/bench.mjs): builds pkg/ and the
# release CLI, then times both on this machine. Run on a quiet machine (no build running).
# Usage: bash scripts/bench-browser.sh [RUNS]
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh >/dev/null
source scripts/env.sh
bash scripts/build-wasm.sh
cargo build --locked --release -p mmplace-cli
node tests/browser/bench.mjs --pkg pkg --cli "$CARGO_TARGET_DIR/release/mmplace" --runs "${1:-7}"
