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
# The same through the page: cold start, frames/s for both architectures, UART at link pace.
bash scripts/build-site.sh --out "$CARGO_TARGET_DIR/site-bench" --pkg pkg
node tests/browser/page-bench.mjs --site "$CARGO_TARGET_DIR/site-bench" --cli "$CARGO_TARGET_DIR/release/mmplace" --runs "${1:-7}"
