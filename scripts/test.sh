#!/usr/bin/env bash
# Sets up the machine and runs every check: formatting, lints, all tests, the wasm builds of the
# portable crates, and the crate-layering check.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
source scripts/env.sh

step() { echo; echo "== $*"; }

step "format"
cargo fmt --all --check

step "lints"
cargo clippy --workspace --all-targets --locked -- -D warnings

step "tests"
cargo test --workspace --locked

step "wasm builds (browser and WASI) of the portable crates"
for target in wasm32-unknown-unknown wasm32-wasip1; do
  cargo build --locked -p mmplace-core -p mmplace-viz -p mmplace-sim -p mmplace-model -p mmplace-index \
    -p mmplace-eval -p mmplace-dataset --target "$target"
done

step "crate layering"
bash scripts/check-deps.sh

step "end to end: the demo on the mini benchmark with the shipped model"
cargo build --release --locked -p mmplace-cli
"$CARGO_TARGET_DIR/release/mmplace" demo --out "$CARGO_TARGET_DIR/demo-ci" > "$CARGO_TARGET_DIR/demo-ci.log"
cat "$CARGO_TARGET_DIR/demo-ci.log"
# The shipped model must beat chance by far on unseen worlds: recall@1 of at least 0.5 on average.
python3 - "$CARGO_TARGET_DIR/demo-ci/demo.json" <<'PY'
import json, sys
doc = json.load(open(sys.argv[1]))
r1 = [s["report"]["recall"][0][1] for s in doc["sequences"]]
mean = sum(r1) / len(r1)
print(f"demo: mean recall@1 over {len(r1)} sequences = {mean:.3f}")
sys.exit(0 if mean >= 0.5 else 1)
PY

echo
echo "all checks passed"
