# Shared settings for the project scripts (sourced, not run).
# Builds are cached outside the clone so repeated runs on one machine are fast; a fresh machine
# builds from nothing in the same place.
# The one cache root: builds, tools and simulated data (mmplace demo follows the same rule).
export MMPLACE_CACHE="${XDG_CACHE_HOME:-$HOME/.cache}/mmplace"
export CARGO_TARGET_DIR="${CARGO_TARGET_DIR:-$MMPLACE_CACHE/target}"
# wasm builds need SIMD: without +simd128 rustfft picks SIMD code it cannot inline (5–8× slower).
export CARGO_TARGET_WASM32_UNKNOWN_UNKNOWN_RUSTFLAGS="${CARGO_TARGET_WASM32_UNKNOWN_UNKNOWN_RUSTFLAGS:--C target-feature=+simd128}"
export CARGO_TARGET_WASM32_WASIP1_RUSTFLAGS="${CARGO_TARGET_WASM32_WASIP1_RUSTFLAGS:--C target-feature=+simd128}"
export CARGO_TERM_COLOR="${CARGO_TERM_COLOR:-never}"
# The gateway's test host (scripts/wasmtime-host.py): PyPI's wasmtime runtime in a venv that
# scripts/tools.sh installs. `wasmtime_python` fails with the fix when it is missing.
wasmtime_python() {
  local python="$MMPLACE_CACHE/tools/wasmtime-py/bin/python"
  [ -x "$python" ] || { echo "no wasmtime host at $python; run bash scripts/tools.sh" >&2; return 1; }
  echo "$python"
}
