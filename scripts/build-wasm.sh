#!/usr/bin/env bash
# Builds the browser package into pkg/ (or DIR): bash scripts/build-wasm.sh [--out DIR] [--test-hooks]
# Two builds of the same code: wasm SIMD128 (scripts/env.sh) → mmplace_wasm_bg.wasm, and SIMD128 +
# relaxed SIMD (fused multiply-add in the encoder's kernels) → mmplace_wasm_relaxed_bg.wasm; the
# entry pkg/mmplace.js loads the second where the engine validates it. Then wasm-bindgen --target
# web with the CLI at exactly the wasm-bindgen version in Cargo.lock (one JS glue serves both: the
# script checks that they are identical), wasm-opt from npm's binaryen (Debian's 108 breaks these
# modules), and the modules' sizes raw, gzip and brotli.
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
tools="$MMPLACE_CACHE/tools"
bindgen="$tools/bin/wasm-bindgen"
wasm_opt=tests/browser/node_modules/.bin/wasm-opt
want=$(awk '/^name = "wasm-bindgen"$/ { getline; gsub(/version = |"/, ""); print; exit }' Cargo.lock)
have=$("$bindgen" --version 2>/dev/null | awk '{print $2}' || true)
if [ "$have" != "$want" ]; then
  echo "build-wasm: wasm-bindgen CLI is '${have:-missing}' but Cargo.lock has $want; run bash scripts/tools.sh" >&2
  exit 1
fi
[ -x "$wasm_opt" ] || { echo "build-wasm: $wasm_opt missing; run bash scripts/tools.sh" >&2; exit 1; }

simd_flags=${CARGO_TARGET_WASM32_UNKNOWN_UNKNOWN_RUSTFLAGS}
relaxed_flags="$simd_flags -C target-feature=+relaxed-simd"
glue=$(mktemp -d)
trap 'rm -rf "$glue"' EXIT
# One target directory per flag set, so that neither build invalidates the other.
for variant in simd relaxed; do
  if [ $variant = simd ]; then flags=$simd_flags dir=$CARGO_TARGET_DIR; else flags=$relaxed_flags dir=$CARGO_TARGET_DIR/relaxed-simd; fi
  CARGO_TARGET_WASM32_UNKNOWN_UNKNOWN_RUSTFLAGS="$flags" cargo build --locked -p mmplace-wasm \
    --target wasm32-unknown-unknown --profile wasm --target-dir "$dir" "${features[@]}"
  "$bindgen" --target web --out-dir "$glue/$variant" --out-name mmplace_wasm "$dir/wasm32-unknown-unknown/wasm/mmplace_wasm.wasm"
done
for f in mmplace_wasm.js mmplace_wasm.d.ts mmplace_wasm_bg.wasm.d.ts; do
  cmp -s "$glue/simd/$f" "$glue/relaxed/$f" || { echo "build-wasm: the two builds' $f differ; one glue cannot serve both" >&2; exit 1; }
done
mkdir -p "$out"
cp "$glue/simd/"mmplace_wasm.js "$glue/simd/"*.d.ts "$out/"
# wasm-opt only strips (names, producers) and drops unused module elements: every optimisation
# level measured made the encoder slower in chromium (relaxed build, paper encoder: 57 ms
# unoptimised, 65-72 ms after -O1 to -O3; -Oz is slower still), while stripping alone brings the
# relaxed build from 18.9 to 16.7 MB raw and 2.84 to 2.49 MB brotli.
for variant in simd relaxed; do
  target=$out/mmplace_wasm_bg.wasm
  [ $variant = relaxed ] && target=$out/mmplace_wasm_relaxed_bg.wasm
  features_opt=(--enable-simd)
  [ $variant = relaxed ] && features_opt+=(--enable-relaxed-simd)
  "$wasm_opt" --strip-debug --strip-producers --remove-unused-module-elements "${features_opt[@]}" --enable-bulk-memory --enable-reference-types \
    --enable-sign-ext --enable-nontrapping-float-to-int --enable-mutable-globals --enable-multivalue \
    "$glue/$variant/mmplace_wasm_bg.wasm" -o "$target"
done
if [ "$(realpath "$out")" != "$(realpath pkg)" ]; then
  cp pkg/package.json pkg/README.md pkg/mmplace.js pkg/mmplace.d.ts pkg/client.js pkg/client.d.ts pkg/worker.js "$out/"
fi
commit=$(git rev-parse --short HEAD 2>/dev/null || echo unknown)
dirty=$([ -n "$(git status --porcelain 2>/dev/null)" ] && echo true || echo false)
printf '{"version": "%s", "commit": "%s", "dirty": %s, "wasm_bindgen": "%s", "test_hooks": %s}\n' \
  "$(awk -F'"' '/^version = /{print $2; exit}' Cargo.toml)" "$commit" "$dirty" "$want" \
  "$([ ${#features[@]} -gt 0 ] && echo true || echo false)" > "$out/build-info.json"
# Sizes, and a check that the builds are what they claim: the SIMD128 one validates in plain node;
# where node lacks relaxed SIMD, the relaxed one must not validate (it does use the instructions).
node -e '
  const fs = require("fs"), zlib = require("zlib");
  const mb = (n) => (n / 1e6).toFixed(2) + " MB";
  const [simd, relaxed] = process.argv.slice(1).map((f) => [f, fs.readFileSync(f)]);
  for (const [f, b] of [simd, relaxed]) {
    const br = zlib.brotliCompressSync(b, { params: { [zlib.constants.BROTLI_PARAM_QUALITY]: 11 } });
    console.log(`build-wasm: ${f}: ${mb(b.length)} raw, ${mb(zlib.gzipSync(b, { level: 9 }).length)} gzip, ${mb(br.length)} brotli`);
  }
  if (!WebAssembly.validate(simd[1])) throw new Error(`${simd[0]} does not validate in node ${process.version}`);
  const probe = new Uint8Array([0,97,115,109,1,0,0,0,1,8,1,96,3,123,123,123,1,123,3,2,1,0,10,13,1,11,0,32,0,32,1,32,2,253,133,2,11]);
  if (!WebAssembly.validate(probe) && WebAssembly.validate(relaxed[1])) throw new Error(`${relaxed[0]} has no relaxed-SIMD instructions`);
' "$out/mmplace_wasm_bg.wasm" "$out/mmplace_wasm_relaxed_bg.wasm"
