#!/usr/bin/env bash
# Reproduce the shipped default encoder (models/mmplace-default.onnx): generate the `standard`
# benchmark's training sequence (sequence 0, seed 2024) and train the default architecture on it
# (log input scale and 2 × 4, 2 × 4, 2 × 2, 2 × 2 pools, the architecture's defaults): 4 epochs of
# 800 random training queries. One worker: the worker count fixes the gradient summation order,
# so it is part of the recipe (models/README.md).
# Resumable: the checkpoint models/mmplace-default.ckpt is written after every epoch, and a
# re-run goes on from it (commit it to carry a run over to another session).
set -euo pipefail
cd "$(dirname "$0")/.."
source scripts/env.sh
DATA="${MMPLACE_DATA:-$HOME/.cache/mmplace/data}/standard"
cargo build --release --locked -p mmplace-cli
MMPLACE="$CARGO_TARGET_DIR/release/mmplace"
"$MMPLACE" dataset --preset standard --seed 2024 --sequences 0 --out "$DATA"
"$MMPLACE" train --dataset "$DATA" --sequence 0 --arch default \
  --epochs "${EPOCHS:-4}" --queries-per-epoch 800 --batch 8 --lr 0.005 --weight-decay 1e-6 --seed 2024 \
  --frame-stride 2 --workers 1 \
  --out models/mmplace-default.onnx --checkpoint models/mmplace-default.ckpt
