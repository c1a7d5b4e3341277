#!/usr/bin/env bash
# Train the pc-image baseline's encoder (models/mmplace-pc-image.onnx): the shipped encoder's
# recipe (scripts/train_default.sh) on the point-cloud images of sequence 0's raw captures.
set -euo pipefail
cd "$(dirname "$0")/.."
source scripts/env.sh
DATA="${MMPLACE_DATA:-$MMPLACE_CACHE/data}/standard-raw"
cargo build --release --locked -p mmplace-cli
MMPLACE="$CARGO_TARGET_DIR/release/mmplace"
"$MMPLACE" dataset --preset standard --seed 2024 --raw --sequences 0 --out "$DATA"
"$MMPLACE" train --dataset "$DATA" --sequence 0 --arch default --input pc-image \
  --epochs "${EPOCHS:-4}" --queries-per-epoch 800 --batch 8 --lr 0.005 --weight-decay 1e-6 --seed 2024 \
  --frame-stride 2 --workers 1 \
  --out models/mmplace-pc-image.onnx --checkpoint "${CHECKPOINT:-$MMPLACE_CACHE/mmplace-pc-image.ckpt}"
