#!/usr/bin/env bash
# Installs everything mmplace needs on a bare machine with rustup and cargo. Safe to re-run.
set -euo pipefail

command -v cargo >/dev/null || { echo "setup: cargo not found; install the Rust toolchain with rustup first" >&2; exit 1; }
command -v rustup >/dev/null || { echo "setup: rustup not found; it is needed to add the wasm targets" >&2; exit 1; }

# The core and every crate below the CLI must build for the browser and for WASI gateways.
installed=$(rustup target list --installed)
for target in wasm32-unknown-unknown wasm32-wasip1; do
  if ! grep -qx "$target" <<<"$installed"; then
    echo "setup: adding Rust target $target"
    rustup target add "$target"
  fi
done

# clippy and rustfmt are part of the checks.
for component in clippy rustfmt; do
  if ! rustup component list --installed | grep -q "^$component"; then
    rustup component add "$component"
  fi
done

# Tools for the browser package and its tests, installed outside the clone and reused while their
# pinned versions match (see scripts/tools.sh).
bash scripts/tools.sh
echo "setup: done"
