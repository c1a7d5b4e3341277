#!/usr/bin/env bash
# Runs each cargo-fuzz target for a while (default 60 s each): bash scripts/fuzz.sh [SECONDS] [TARGET ...]
# Installs cargo-fuzz (pinned) into the build cache on first use. libFuzzer needs nightly
# compiler flags; RUSTC_BOOTSTRAP lets the stable toolchain accept them.
set -euo pipefail
cd "$(dirname "$0")/.."
source scripts/env.sh
seconds=${1:-60}
tools="$MMPLACE_CACHE/tools"
if ! "$tools/bin/cargo-fuzz" --version 2>/dev/null | grep -q "0.13.2"; then
  cargo install cargo-fuzz --version 0.13.2 --locked --root "$tools"
fi
export PATH="$tools/bin:$PATH" RUSTC_BOOTSTRAP=1
unset CARGO_TARGET_DIR # cargo-fuzz keeps its own target under fuzz/
targets=("${@:2}")
[ ${#targets[@]} -eq 0 ] && targets=(ti_cfg capture_reader udp_reassembly uart_stream turntable_stream)
for target in "${targets[@]}"; do
  echo "== fuzzing $target for ${seconds}s"
  corpus=(fuzz/corpus/$target)
  mkdir -p "${corpus[0]}"
  [ -d fuzz/seeds/$target ] && corpus+=(fuzz/seeds/$target)
  # The real-world .cfg forms of the tests seed the reader's fuzzing too (read, never written).
  [ "$target" = ti_cfg ] && corpus+=(tests/fixtures/cfg)
  # A recorded demo stream (frames, garbage, a gap) seeds the UART decoder's.
  [ "$target" = uart_stream ] && corpus+=(tests/fixtures/browser)
  extra=()
  [ -f fuzz/$target.dict ] && extra+=(-dict=fuzz/$target.dict)
  cargo fuzz run "$target" "${corpus[@]}" -- -max_total_time="$seconds" -max_len=8192 "${extra[@]}"
done
