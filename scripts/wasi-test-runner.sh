#!/usr/bin/env bash
# cargo's runner for wasm32-wasip1 test binaries (CARGO_TARGET_WASM32_WASIP1_RUNNER): runs each
# under wasmtime (scripts/wasmtime-host.py) with the clone preopened at its own absolute path, so
# the tests' fixture paths (built from CARGO_MANIFEST_DIR) resolve as natively, and a scratch
# directory as TMPDIR.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
source "$root/scripts/env.sh"
python=$(wasmtime_python)
scratch=$(mktemp -d)
trap 'rm -rf "$scratch"' EXIT
module=$1
shift
"$python" "$root/scripts/wasmtime-host.py" run --dir "$root::$root" --dir "$scratch::$scratch" \
  --env "TMPDIR=$scratch" --env "RUST_BACKTRACE=0" "$module" "$@"
