#!/usr/bin/env bash
# The main job on the embedded default: sets up, builds, turns the bundled AWR1642 capture
# (tests/fixtures/point_targets.bin + .cfg) into range–azimuth heatmaps (NumPy arrays and
# pictures) under out/heatmaps, and simulates a short campus drive with previews under
# out/simulated.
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
sim=${2:-out/simulated}
"$mmplace" simulate --world campus --seed 7 --route-length 30 --passes map,normal --heatmaps --preview --out "$sim"
echo "simulated drive: $sim (adc_data.bin, radar.cfg, radar_odometry.txt, heatmap/, preview/*_heatmap.png + *_world.png)"
