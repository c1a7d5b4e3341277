#!/usr/bin/env bash
# Sets up the machine and runs every check: formatting, lints, all tests, the wasm builds of the
# portable crates, and the crate-layering check.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
source scripts/env.sh
# A build from nothing gains nothing from incremental compilation's bookkeeping.
if [ "${CI:-}" = true ]; then export CARGO_INCREMENTAL=0; fi
start=$SECONDS
step() { echo; echo "== $* ($((SECONDS - start)) s)"; }


step "format"
cargo fmt --all --check

step "lints"
cargo clippy --workspace --all-targets --locked -- -D warnings

step "tests"
cargo test --workspace --locked

step "wasm builds (browser and WASI) of the portable crates"
# Type-checked for both targets; the browser package is built and run in chromium below.
for target in wasm32-unknown-unknown wasm32-wasip1; do
  cargo check --locked -p mmplace-core -p mmplace-baselines -p mmplace-viz -p mmplace-sim -p mmplace-model -p mmplace-index \
    -p mmplace-eval -p mmplace-dataset -p mmplace --target "$target"
done
# The browser package's own code, lints included (its browser tests exist only for wasm).
cargo clippy --locked -p mmplace-wasm --target wasm32-unknown-unknown --all-targets -- -D warnings
# The encoder's relaxed-SIMD code path (the package's second build, scripts/build-wasm.sh).
CARGO_TARGET_WASM32_UNKNOWN_UNKNOWN_RUSTFLAGS="$CARGO_TARGET_WASM32_UNKNOWN_UNKNOWN_RUSTFLAGS -C target-feature=+relaxed-simd" \
  cargo clippy --locked -p mmplace-model --target wasm32-unknown-unknown --target-dir "$CARGO_TARGET_DIR/relaxed-simd" -- -D warnings

step "WASI: the gateway module under wasmtime"
# The CLI built for wasm32-wasip1 without training (pkg/wasi's build) gives the native CLI's
# output for stream, heatmap, index build and query, never traps on bad input, streams 10 000
# frames in bounded memory; then core's, the index's and the facade's tests under wasmtime.
bash scripts/test-wasi.sh "$CARGO_TARGET_DIR/debug/mmplace"

step "browser: the package and the page in headless chromium"
# wasm-bindgen-test suite (same numbers as native, errors as exceptions), then Worker recovery
# and map files shared with the CLI built by `cargo test` above, then the page end to end.
bash scripts/test-browser.sh "$CARGO_TARGET_DIR/debug/mmplace"

step "crate layering"
bash scripts/check-deps.sh

step "end to end: the demo on the mini benchmark with the shipped model"
# The binary `cargo test` built for the CLI tests (the per-frame crates are optimised in dev; see
# Cargo.toml). A separate `cargo build -p mmplace-cli` would resolve features differently and
# rebuild much of the tree.
# The shipped model must beat chance by far on worlds it never saw: mean recall@1 of at least 0.5.
"$CARGO_TARGET_DIR/debug/mmplace" demo --out "$CARGO_TARGET_DIR/demo-ci" --min-mean-recall 0.5
# Next to it, the yardstick that learns nothing, on the same sequences.
python3 -c 'import json, sys; d = json.load(open(sys.argv[1])); assert [s["name"] for s in d["pooled_log"]] == [s["name"] for s in d["sequences"]] and len(d["sequences"]) == 9, d.keys()' \
  "$CARGO_TARGET_DIR/demo-ci/demo.json"
# And its turntable sequences stitched: every one has RP-HC panoramas as queries.
python3 -c 'import json, sys; st = json.load(open(sys.argv[1]))["stitched"]; assert [s["name"] for s in st] == ["sequence6", "sequence7", "sequence8", "sequence9"], st; assert all(a["queries"] > 0 for s in st for a in s["arms"]), st' \
  "$CARGO_TARGET_DIR/demo-ci/demo.json"

echo
echo "all checks passed in $((SECONDS - start)) s"
