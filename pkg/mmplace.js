// The package's entry: the wasm-bindgen bindings (mmplace_wasm.js) started on the faster of two
// builds of the same code. Engines with relaxed SIMD (Chrome 114+, Firefox 120+) get the build
// whose encoder kernels use fused multiply-add (f32x4.relaxed_madd); the others (Safari) the
// plain SIMD128 build. A module with relaxed-SIMD instructions does not even validate where it
// is missing, hence two files and this check. Both give the same descriptors within rounding.
import initBindings from './mmplace_wasm.js';

export * from './mmplace_wasm.js';

// (v128, v128, v128) -> v128 { f32x4.relaxed_madd }: valid exactly where relaxed SIMD is.
const RELAXED_SIMD_PROBE = new Uint8Array([
  0, 97, 115, 109, 1, 0, 0, 0, 1, 8, 1, 96, 3, 123, 123, 123, 1, 123, 3, 2, 1, 0,
  10, 13, 1, 11, 0, 32, 0, 32, 1, 32, 2, 253, 133, 2, 11,
]);

/** Whether this engine has relaxed SIMD (then `init()` loads the relaxed build). */
export const relaxedSimd = typeof WebAssembly === 'object' && WebAssembly.validate(RELAXED_SIMD_PROBE);

/** The module `init()` loads by default here. */
export const wasmUrl = new URL(relaxedSimd ? 'mmplace_wasm_relaxed_bg.wasm' : 'mmplace_wasm_bg.wasm', import.meta.url);

/**
 * Start the module: with no argument, the build this engine runs fastest (`wasmUrl`); otherwise
 * as wasm-bindgen's init (`{ module_or_path }`).
 */
export default function init(options) {
  return initBindings(options === undefined ? { module_or_path: wasmUrl } : options);
}
