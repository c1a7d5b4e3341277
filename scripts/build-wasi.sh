#!/usr/bin/env bash
# Builds the gateway module: the mmplace CLI without training for wasm32-wasip1, SIMD128 + relaxed
# SIMD (wasmtime runs both by default; the encoder's kernels then use fused multiply-add), stripped
# by wasm-opt, into pkg/wasi/mmplace.wasm (or FILE); prints its size raw, gzip and brotli (quality 9:
# 11 takes a minute on a module this size).
# Usage: bash scripts/build-wasi.sh [--out FILE] [--simd128-only]
set -euo pipefail
cd "$(dirname "$0")/.."
source scripts/env.sh
out=pkg/wasi/mmplace.wasm
flags="$CARGO_TARGET_WASM32_WASIP1_RUSTFLAGS -C target-feature=+relaxed-simd"
dir=$CARGO_TARGET_DIR/relaxed-simd
relaxed=(--enable-relaxed-simd)
while [ $# -gt 0 ]; do
  case "$1" in
    --out) out=$2; shift 2 ;;
    # For a runtime without relaxed SIMD.
    --simd128-only) flags=$CARGO_TARGET_WASM32_WASIP1_RUSTFLAGS dir=$CARGO_TARGET_DIR relaxed=(); shift ;;
    *) echo "build-wasi: unknown argument $1 (use --out FILE, --simd128-only)" >&2; exit 2 ;;
  esac
done
wasm_opt=tests/browser/node_modules/.bin/wasm-opt
[ -x "$wasm_opt" ] || { echo "build-wasi: $wasm_opt missing; run bash scripts/tools.sh" >&2; exit 1; }
# Its own target directory per flag set, shared with the browser package's relaxed build.
CARGO_TARGET_WASM32_WASIP1_RUSTFLAGS="$flags" cargo build --locked --profile wasm -p mmplace-cli \
  --no-default-features --target wasm32-wasip1 --target-dir "$dir"
mkdir -p "$(dirname "$out")"
# Only stripping, as for the browser package: wasm-opt's optimisation levels slowed the encoder.
"$wasm_opt" --strip-debug --strip-producers --remove-unused-module-elements --enable-simd "${relaxed[@]}" \
  --enable-bulk-memory --enable-reference-types --enable-sign-ext --enable-nontrapping-float-to-int \
  --enable-mutable-globals --enable-multivalue "$dir/wasm32-wasip1/wasm/mmplace.wasm" -o "$out"
node -e '
  const fs = require("fs"), zlib = require("zlib");
  const f = process.argv[1], b = fs.readFileSync(f), mb = (n) => (n / 1e6).toFixed(2) + " MB";
  const br = zlib.brotliCompressSync(b, { params: { [zlib.constants.BROTLI_PARAM_QUALITY]: 9 } });
  console.log(`build-wasi: ${f}: ${mb(b.length)} raw, ${mb(zlib.gzipSync(b, { level: 9 }).length)} gzip, ${mb(br.length)} brotli-9`);
' "$out"
