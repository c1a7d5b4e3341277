#!/usr/bin/env bash
# Enforces the direction of the crate map (docs/ARCHITECTURE.md): the pure layers must not pull in
# heavy or platform-bound crates, and the core must not touch files, threads or clocks.
set -euo pipefail
cd "$(dirname "$0")/.."
status=0

forbid() { # crate, target, forbidden crate names...
  local crate=$1 target=$2; shift 2
  local tree
  tree=$(cargo tree -p "$crate" -e normal --target "$target" --prefix none --format '{p}' 2>/dev/null | awk '{print $1}' | sort -u)
  for bad in "$@"; do
    if grep -qx "$bad" <<<"$tree"; then
      echo "check-deps: $crate ($target) depends on $bad, which its layer must not use" >&2
      cargo tree -p "$crate" -e normal --target "$target" -i "$bad" >&2 || true
      status=1
    fi
  done
}

host=$(rustc -vV | sed -n 's/^host: //p')
heavy=(tract-onnx tract-core tract-nnef clap rayon indicatif anyhow burn tokio)
# The model crate holds tract (which itself uses anyhow); nothing below it may.
for target in "$host" wasm32-unknown-unknown wasm32-wasip1; do
  # The core knows nothing of JS either; viz may (plotters links wasm-bindgen in the browser).
  forbid mmplace-core "$target" "${heavy[@]}" wasm-bindgen js-sys web-sys
  forbid mmplace-viz "$target" "${heavy[@]}"
  forbid mmplace-sim "$target" "${heavy[@]}" wasm-bindgen js-sys web-sys
  forbid mmplace-baselines "$target" "${heavy[@]}" wasm-bindgen js-sys web-sys
  forbid mmplace-model "$target" clap rayon indicatif burn tokio wasm-bindgen-futures
  forbid mmplace-index "$target" "${heavy[@]}" wasm-bindgen js-sys web-sys
  forbid mmplace-eval "$target" "${heavy[@]}" wasm-bindgen js-sys web-sys
  forbid mmplace-dataset "$target" "${heavy[@]}"
  # The facade every adapter shares: tract through the model crate (whose random-number source
  # needs wasm-bindgen in the browser, as for the model crate), nothing of the CLI's, no rayon in
  # its default build, no browser APIs (the browser package adds those).
  forbid mmplace "$target" clap rayon indicatif burn tokio wasm-bindgen-futures web-sys
done
# The browser package is bindings over the facade: nothing of the CLI's or of training.
forbid mmplace-wasm wasm32-unknown-unknown clap rayon indicatif burn tokio

# No file system, threads, processes or clocks in the pure crates' sources (tests may use them).
for crate in core baselines sim index eval mmplace; do
  if grep -rnE 'std::(fs|thread|process|time::(Instant|SystemTime))|File::(open|create)' crates/$crate/src; then
    echo "check-deps: mmplace-$crate must stay pure (values in, values out): the lines above touch the OS" >&2
    status=1
  fi
done

[ $status -eq 0 ] && echo "check-deps: crate layering OK"
exit $status
