#!/usr/bin/env bash
# The main job on the embedded default: sets up, builds, and runs `mmplace demo` — simulates the
# mini benchmark with raw IF captures (once; reused afterwards), runs the shipped encoder
# (models/mmplace-default.onnx, built into the binary) from the captures, builds each map,
# queries it, and prints recall@1/5/10/20 and max F1 per sequence; PR curves, trajectory plots
# and demo.json go to demo-out/. Then it turns the bundled AWR1642 capture
# (tests/fixtures/point_targets.bin + .cfg) into heatmaps under out/heatmaps.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
source scripts/env.sh
cargo build --release --locked -p mmplace-cli
mmplace="$CARGO_TARGET_DIR/release/mmplace"
"$mmplace" demo --out "${1:-demo-out}"
out=${2:-out/heatmaps}
"$mmplace" heatmap --capture tests/fixtures/point_targets.bin --radar-config tests/fixtures/point_targets.cfg \
  --out "$out/png" --format png
echo "heatmaps of the bundled capture: $out/png/NNNNN.png"
