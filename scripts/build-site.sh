#!/usr/bin/env bash
# Assembles the page into one static folder: www/ at its root, the browser package under pkg/,
# and the sample (a 3-frame AWR1642 capture of point targets, its .cfg and a map of its 3 places,
# made with the shipped encoder) under sample/, so that it works offline.
# Usage: bash scripts/build-site.sh --out DIR --pkg PKGDIR   (PKGDIR from scripts/build-wasm.sh)
set -euo pipefail
cd "$(dirname "$0")/.."
out= pkg=
while [ $# -gt 0 ]; do
  case "$1" in
    --out) out=$2; shift 2 ;;
    --pkg) pkg=$2; shift 2 ;;
    *) echo "build-site: unknown argument $1 (use --out DIR --pkg DIR)" >&2; exit 2 ;;
  esac
done
[ -n "$out" ] && [ -n "$pkg" ] || { echo "usage: bash scripts/build-site.sh --out DIR --pkg PKGDIR" >&2; exit 2; }
[ -f "$pkg/mmplace_wasm_bg.wasm" ] || { echo "build-site: $pkg has no built module; run bash scripts/build-wasm.sh" >&2; exit 1; }
rm -rf "$out"
mkdir -p "$out/pkg" "$out/sample"
cp www/index.html www/app.js www/plots.js www/serial.js www/style.css "$out/"
cp "$pkg"/*.js "$pkg"/*.wasm "$pkg"/build-info.json "$out/pkg/"
fixtures=tests/fixtures/browser
cp "$fixtures/paper_targets.cfg" "$out/sample/sample.cfg"
cp "$fixtures/paper_targets.bin" "$out/sample/sample.bin"
cp "$fixtures/map.bin" "$out/sample/sample.map"
echo "build-site: $out"
