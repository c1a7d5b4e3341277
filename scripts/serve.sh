#!/usr/bin/env bash
# Builds the page and serves it on localhost (a secure context, so Web Serial works); prints the
# URL. Usage: bash scripts/serve.sh [PORT]   (default 8080)
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh >/dev/null
source scripts/env.sh
bash scripts/build-wasm.sh
site="$CARGO_TARGET_DIR/site"
bash scripts/build-site.sh --out "$site" --pkg pkg
exec node scripts/static-server.mjs "$site" "${1:-8080}"
