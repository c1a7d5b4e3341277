#!/usr/bin/env bash
# Reproduce the shipped default encoder (models/mmplace-default.onnx): two encoders of the
# default architecture (log input scale; 2 × 4, 2 × 4, 2 × 2, 2 × 2 pools) combined into one
# ONNX model with `mmplace model concat` (models/README.md):
#   a: sequence 0 of the `standard` benchmark (seed 2024), 4 epochs of 800 random training
#      queries, selected on sequence 0's validation pass, one worker;
#   b: the same recipe with two more training worlds (seed 77's campus and city, sequences 0
#      and 3), 6 epochs, selected on two held-out worlds of seed 99 (sequences 3 and 4), two
#      workers.
# The worker count fixes the gradient summation order, so it is part of each recipe.
# Resumable: each member's checkpoint models/mmplace-default-{a,b}.ckpt is written after every
# epoch, and a re-run goes on from it (commit it to carry a run over to another session).
set -euo pipefail
cd "$(dirname "$0")/.."
source scripts/env.sh
DATA="${MMPLACE_DATA:-$MMPLACE_CACHE/data}"
cargo build --release --locked -p mmplace-cli
MMPLACE="$CARGO_TARGET_DIR/release/mmplace"
"$MMPLACE" dataset --preset standard --seed 2024 --sequences 0 --out "$DATA/standard"
RECIPE=(--dataset "$DATA/standard" --sequence 0 --arch default --queries-per-epoch 800 --batch 8
  --lr 0.005 --weight-decay 1e-6 --seed 2024 --frame-stride 2)
"$MMPLACE" train "${RECIPE[@]}" --epochs 4 --workers 1 \
  --out models/mmplace-default-a.onnx --checkpoint models/mmplace-default-a.ckpt
"$MMPLACE" dataset --preset standard --seed 77 --sequences 0,3 --out "$DATA/train77"
"$MMPLACE" dataset --preset standard --seed 99 --sequences 3,4 --out "$DATA/val99"
"$MMPLACE" train "${RECIPE[@]}" --epochs 6 --workers 2 \
  --extra-train-dataset "$DATA/train77" --extra-train-sequences 0,3 \
  --held-out-dataset "$DATA/val99" --held-out-sequences 3,4 \
  --out models/mmplace-default-b.onnx --checkpoint models/mmplace-default-b.ckpt
"$MMPLACE" model concat --member models/mmplace-default-a.onnx --member models/mmplace-default-b.onnx \
  --out models/mmplace-default.onnx
