export * from './mmplace_wasm.js';
import type { InitInput, InitOutput } from './mmplace_wasm.js';

/** Whether this engine has relaxed SIMD (then `init()` loads the relaxed build). */
export declare const relaxedSimd: boolean;
/** The module `init()` loads by default here. */
export declare const wasmUrl: URL;
/**
 * Start the module: with no argument, the build this engine runs fastest (`wasmUrl`); otherwise
 * as wasm-bindgen's init (`{ module_or_path }`).
 */
export default function init(
  options?: { module_or_path: InitInput | Promise<InitInput> } | InitInput | Promise<InitInput>,
): Promise<InitOutput>;
