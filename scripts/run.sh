#!/usr/bin/env bash
# The main job on the embedded default: sets up, builds, and turns the bundled AWR1642 capture
# (tests/fixtures/point_targets.bin + .cfg) into range–azimuth heatmaps, as NumPy arrays and
# pictures, under out/heatmaps.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
source scripts/env.sh
cargo build --release --locked -p mmplace-cli
mmplace="$CARGO_TARGET_DIR/release/mmplace"
out=${1:-out/heatmaps}
"$mmplace" radar-config --radar-config tests/fixtures/point_targets.cfg
"$mmplace" heatmap --capture tests/fixtures/point_targets.bin --radar-config tests/fixtures/point_targets.cfg \
  --out "$out/npy"
"$mmplace" heatmap --capture tests/fixtures/point_targets.bin --radar-config tests/fixtures/point_targets.cfg \
  --out "$out/png" --format png
echo "heatmaps: $out/npy/NNNNN.npy (float32 [angle, range]), pictures: $out/png/NNNNN.png, axes: $out/npy/axes.json"
