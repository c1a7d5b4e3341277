#!/usr/bin/env bash
# Builds the browser package into pkg/ (or DIR): bash scripts/build-wasm.sh [--out DIR] [--test-hooks]
# wasm SIMD on (scripts/env.sh), wasm-bindgen --target web with the CLI at exactly the
# wasm-bindgen version in Cargo.lock, wasm-opt from npm's binaryen (Debian's 108 breaks these
# modules), then prints the module's size raw, gzip and brotli.
set -euo pipefail
cd "$(dirname "$0")/.."
source scripts/env.sh
out=pkg
features=()
while [ $# -gt 0 ]; do
  case "$1" in
    --out) out=$2; shift 2 ;;
    --test-hooks) features=(--features test-hooks); shift ;;
    *) echo "build-wasm: unknown argument $1 (use --out DIR, --test-hooks)" >&2; exit 2 ;;
  esac
done
tools="${XDG_CACHE_HOME:-$HOME/.cache}/mmplace/tools"
bindgen="$tools/bin/wasm-bindgen"
wasm_opt=tests/browser/node_modules/.bin/wasm-opt
want=$(awk '/^name = "wasm-bindgen"$/ { getline; gsub(/version = |"/, ""); print; exit }' Cargo.lock)
have=$("$bindgen" --version 2>/dev/null | awk '{print $2}' || true)
if [ "$have" != "$want" ]; then
  echo "build-wasm: wasm-bindgen CLI is '${have:-missing}' but Cargo.lock has $want; run bash scripts/tools.sh" >&2
  exit 1
fi
[ -x "$wasm_opt" ] || { echo "build-wasm: $wasm_opt missing; run bash scripts/tools.sh" >&2; exit 1; }

cargo build --locked -p mmplace-wasm --target wasm32-unknown-unknown --profile wasm "${features[@]}"
mkdir -p "$out"
"$bindgen" --target web --out-dir "$out" --out-name mmplace_wasm \
  "$CARGO_TARGET_DIR/wasm32-unknown-unknown/wasm/mmplace_wasm.wasm"
# -O3 (not -Oz): the encoder runs ~1.5-2x slower from a size-optimised module.
"$wasm_opt" -O3 --enable-simd --enable-bulk-memory --enable-reference-types --enable-sign-ext \
  --enable-nontrapping-float-to-int --enable-mutable-globals --enable-multivalue \
  "$out/mmplace_wasm_bg.wasm" -o "$out/mmplace_wasm_bg.wasm"
if [ "$(realpath "$out")" != "$(realpath pkg)" ]; then
  cp pkg/package.json pkg/README.md pkg/client.js pkg/client.d.ts pkg/worker.js "$out/"
fi
commit=$(git rev-parse --short HEAD 2>/dev/null || echo unknown)
dirty=$([ -n "$(git status --porcelain 2>/dev/null)" ] && echo true || echo false)
printf '{"version": "%s", "commit": "%s", "dirty": %s, "wasm_bindgen": "%s", "test_hooks": %s}\n' \
  "$(awk -F'"' '/^version = /{print $2; exit}' Cargo.toml)" "$commit" "$dirty" "$want" \
  "$([ ${#features[@]} -gt 0 ] && echo true || echo false)" > "$out/build-info.json"
node -e '
  const fs = require("fs"), zlib = require("zlib");
  const f = process.argv[1], b = fs.readFileSync(f);
  const br = zlib.brotliCompressSync(b, { params: { [zlib.constants.BROTLI_PARAM_QUALITY]: 11 } });
  const mb = (n) => (n / 1e6).toFixed(2) + " MB";
  console.log(`build-wasm: ${f}: ${mb(b.length)} raw, ${mb(zlib.gzipSync(b, { level: 9 }).length)} gzip, ${mb(br.length)} brotli`);
' "$out/mmplace_wasm_bg.wasm"
