#!/usr/bin/env bash
# The package in a real browser: the wasm-bindgen-test suite (crates/wasm/tests/browser.rs) in
# headless chromium, then the page-level tests (tests/browser/run.mjs: Worker recovery, map files
# shared with the CLI) on a package built with test hooks, then the page end to end
# (tests/browser/page.mjs on www/ assembled by scripts/build-site.sh; screenshots under
# $CARGO_TARGET_DIR/screenshots). Needs scripts/tools.sh to have run, and
# the CLI binary (default: the debug build `cargo test` makes).
# Usage: bash scripts/test-browser.sh [PATH/TO/mmplace]
set -euo pipefail
cd "$(dirname "$0")/.."
source scripts/env.sh
tools="$MMPLACE_CACHE/tools"
cli=${1:-$CARGO_TARGET_DIR/debug/mmplace}
[ -x "$cli" ] || { echo "test-browser: no CLI at $cli (build it first: cargo test --workspace)" >&2; exit 1; }
CHROMEDRIVER=${CHROMEDRIVER:-$(command -v chromedriver || true)}
[ -n "$CHROMEDRIVER" ] || { echo "test-browser: chromedriver not found; run bash scripts/tools.sh" >&2; exit 1; }
export CHROMEDRIVER
export WASM_BINDGEN_TEST_TIMEOUT=${WASM_BINDGEN_TEST_TIMEOUT:-300}
export CARGO_TARGET_WASM32_UNKNOWN_UNKNOWN_RUNNER="$tools/bin/wasm-bindgen-test-runner"
# The suite runs on the package's own optimised profile, so it shares the package's build.
cargo test --locked -p mmplace-wasm --target wasm32-unknown-unknown --profile wasm --test browser
pkg="$CARGO_TARGET_DIR/pkg-test"
bash scripts/build-wasm.sh --out "$pkg" --test-hooks
node tests/browser/run.mjs --pkg "$pkg" --cli "$cli"
site="$CARGO_TARGET_DIR/site-test"
bash scripts/build-site.sh --out "$site" --pkg "$pkg"
node tests/browser/page.mjs --site "$site" --cli "$cli" --shots "$CARGO_TARGET_DIR/screenshots"
