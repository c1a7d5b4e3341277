#!/usr/bin/env bash
# Installs the browser toolchain, pinned, into the cache outside the clone (safe to re-run; each
# tool is kept while its version matches):
# - Debian's chromium + chromium-driver (headless browser tests);
# - wasm-bindgen-cli at exactly the wasm-bindgen version in Cargo.lock (it also gives
#   wasm-bindgen-test-runner);
# - npm packages under tests/browser (binaryen's wasm-opt, playwright-core, onnxruntime-web).
set -euo pipefail
cd "$(dirname "$0")/.."
tools="${XDG_CACHE_HOME:-$HOME/.cache}/mmplace/tools"
mkdir -p "$tools"
sudo=""
[ "$(id -u)" -ne 0 ] && sudo="sudo"
apt_updated=false
apt_install() {
  $apt_updated || { $sudo apt-get update -qq; apt_updated=true; }
  DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -qq "$@" >/dev/null
}

if ! command -v node >/dev/null || ! command -v npm >/dev/null; then
  echo "tools: installing Node.js and npm (apt)"
  apt_install nodejs npm
fi

if ! command -v chromium >/dev/null || ! command -v chromedriver >/dev/null; then
  echo "tools: installing chromium and chromium-driver (apt)"
  apt_install chromium chromium-driver
fi

# The CLI must match the crate exactly, or the generated glue and the module disagree.
bindgen_version=$(awk '/^name = "wasm-bindgen"$/ { getline; gsub(/version = |"/, ""); print; exit }' Cargo.lock)
if ! "$tools/bin/wasm-bindgen" --version 2>/dev/null | grep -qx "wasm-bindgen $bindgen_version"; then
  echo "tools: building wasm-bindgen-cli $bindgen_version (a few minutes, once)"
  # `cargo info` fetches the crate from the registry (cargo has no plain download command).
  cargo info "wasm-bindgen-cli@$bindgen_version" >/dev/null 2>&1 || true
  registry="${CARGO_HOME:-$HOME/.cargo}/registry"
  work=$(mktemp -d)
  src=$(ls -d "$registry"/src/*/"wasm-bindgen-cli-$bindgen_version" 2>/dev/null | head -1 || true)
  crate=$(ls "$registry"/cache/*/"wasm-bindgen-cli-$bindgen_version.crate" 2>/dev/null | head -1 || true)
  if [ -n "$src" ]; then
    cp -r "$src/." "$work"
  elif [ -n "$crate" ]; then
    tar -xzf "$crate" -C "$work" --strip-components=1
  else
    echo "tools: could not fetch wasm-bindgen-cli $bindgen_version from the crate registry" >&2
    exit 1
  fi
  # The registry here lacks webpki-roots 1.0.11, which the CLI's lock file names; 1.0.10 is
  # the same API (it only serves the CLI's download feature, unused here).
  (cd "$work" && cargo update -q -p webpki-roots --precise 1.0.10 2>/dev/null || true)
  CARGO_TARGET_DIR="$tools/build" cargo install --quiet --locked --path "$work" --root "$tools"
  rm -rf "$work"
fi

if [ ! -x tests/browser/node_modules/.bin/wasm-opt ] || ! cmp -s tests/browser/package-lock.json tests/browser/node_modules/.package-lock.json.installed; then
  echo "tools: installing the browser test's npm packages"
  (cd tests/browser && npm ci --no-audit --no-fund --loglevel=error)
  cp tests/browser/package-lock.json tests/browser/node_modules/.package-lock.json.installed
fi
# The WASI gateway's test host: the wasmtime runtime PyPI ships prebuilt (the wasmtime CLI takes
# about 16 minutes to build here), pinned, in a venv outside the clone.
wasmtime_py=51.0.0
if [ "$("$tools/wasmtime-py/bin/pip" show wasmtime 2>/dev/null | awk '/^Version:/ {print $2}')" != "$wasmtime_py" ]; then
  echo "tools: installing the wasmtime $wasmtime_py runtime (PyPI) for the WASI tests"
  python3 -c 'import ensurepip' 2>/dev/null || apt_install python3-venv
  rm -rf "$tools/wasmtime-py"
  python3 -m venv "$tools/wasmtime-py"
  "$tools/wasmtime-py/bin/pip" install --quiet "wasmtime==$wasmtime_py"
fi
echo "tools: chromium $(chromium --version | awk '{print $2}'), wasm-bindgen $bindgen_version, wasm-opt $(tests/browser/node_modules/.bin/wasm-opt --version | awk '{print $3}'), wasmtime (PyPI) $wasmtime_py"
