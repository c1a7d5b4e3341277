// Browser benchmarks, each beside the native figure from the same machine and run:
// - IF capture → heatmap → descriptor → match per frame, one thread (the shipped encoder);
// - the encoder alone: tract in wasm (both builds: relaxed SIMD, which chromium loads, and plain
//   SIMD128, which Safari would) vs onnxruntime-web (wasm SIMD, one thread) on the very same ONNX
//   files (the default and the paper architecture, random weights) vs native tract;
// - the UART decoder's throughput; the module's instantiation time.
// Run: bash scripts/bench-browser.sh (builds pkg/ and the CLI first).
import { execFileSync } from 'node:child_process';
import fs from 'node:fs';
import os from 'node:os';
import path from 'node:path';
import { parseArgs } from 'node:util';
import { openPage, root, serve } from './harness.mjs';

const { values: args } = parseArgs({ options: { pkg: { type: 'string' }, cli: { type: 'string' }, runs: { type: 'string', default: '7' } } });
const runs = Number(args.runs);
const work = fs.mkdtempSync(path.join(os.tmpdir(), 'mmplace-bench-'));
const cli = (...a) => execFileSync(args.cli, a, { encoding: 'utf8', stdio: ['ignore', 'pipe', 'inherit'] });

console.log('native (this machine, one thread):');
const native = JSON.parse(cli('bench', 'pipeline', '--write-inputs', work, '--runs', String(runs), '--json'));
const nativeEncoders = cli('bench', 'encoder', '--write-onnx', work, '--runs', String(runs), '--json')
  .trim().split('\n').map((l) => JSON.parse(l));

const { server, origin } = await serve({
  '/': path.join(root, 'tests/browser/pages'),
  '/pkg/': path.resolve(args.pkg),
  '/ort/': path.join(root, 'tests/browser/node_modules/onnxruntime-web/dist'),
  '/work/': work,
});
const { browser, page, log, version } = await openPage(origin);
let result;
try {
  result = await page.evaluate(async ({ runs, mapEntries, framesPerRun }) => {
    const median = (v) => { const s = [...v].sort((a, b) => a - b); return { median: s[s.length >> 1], min: s[0], max: s[s.length - 1] }; };
    const bytes = async (u) => new Uint8Array(await (await fetch(u)).arrayBuffer());
    const out = {};

    let t = performance.now();
    const mm = await import('/pkg/mmplace.js');
    await mm.default();
    out.instantiate_ms = performance.now() - t;
    out.relaxed_simd = mm.relaxedSimd;
    // The plain SIMD128 build as a second instance (the glue under another URL).
    const simd = await import('/pkg/mmplace_wasm.js?build=simd');
    await simd.default({ module_or_path: '/pkg/mmplace_wasm_bg.wasm' });

    const config = mm.RadarConfig.load(await bytes('/work/bench.json'), 'bench.json');
    const encoder = mm.Encoder.shipped();
    // The same map size as natively: random unit descriptors.
    const builder = new mm.MapBuilder(encoder);
    const d = new Float32Array(encoder.descriptorDim);
    for (let i = 0; i < mapEntries; i++) {
      let n = 0;
      for (let k = 0; k < d.length; k++) { d[k] = Math.random() - 0.5; n += d[k] * d[k]; }
      for (let k = 0; k < d.length; k++) d[k] /= Math.sqrt(n);
      builder.add(d, { x_m: i, y_m: 0, frame: i, sequence: 'bench' });
    }
    const map = builder.finish('exact');
    const capture = await bytes('/work/capture.bin');
    const rate = (pipeline) => {
      const rates = [];
      for (let r = 0; r <= runs; r++) {
        const t0 = performance.now();
        const frames = pipeline.push(capture);
        const s = (performance.now() - t0) / 1e3;
        if (frames.length !== framesPerRun) throw new Error(`${frames.length} frames`);
        if (r > 0) rates.push(frames.length / s);
      }
      return median(rates);
    };
    const full = new mm.Pipeline(config, encoder, { heatmaps: false });
    full.attachMap(map);
    out.pipeline_fps = rate(full);
    out.heatmap_fps = rate(mm.Pipeline.heatmapsOnly(config, { heatmaps: false }));

    const uart = await bytes('/work/uart.bin');
    const uartRates = [];
    for (let r = 0; r < runs; r++) {
      const decoder = new mm.UartDecoder();
      const t0 = performance.now();
      let frames = 0;
      for (let o = 0; o < uart.length; o += 65536) frames += decoder.push(uart.subarray(o, o + 65536)).length;
      uartRates.push(uart.length / 1e6 / ((performance.now() - t0) / 1e3));
      decoder.free();
    }
    out.uart_mb_per_s = median(uartRates);

    const ort = await import('/ort/ort.wasm.min.mjs');
    ort.env.wasm.numThreads = 1;
    ort.env.wasm.simd = true;
    ort.env.wasm.wasmPaths = '/ort/';
    out.encoders = {};
    for (const name of ['default_32x512', 'paper_64x768']) {
      const onnx = await bytes(`/work/${name}.onnx`);
      const tract = mm.Encoder.fromOnnx(onnx, `${name}.onnx`);
      const tractSimd = simd.Encoder.fromOnnx(onnx, `${name}.onnx`);
      const [a, r] = [tract.angleBins, tract.rangeBins];
      const x = new Float32Array(a * r).map((_, i) => (i % 97) / 97);
      // The runtimes take turns, one second each per round, so that a slow spell on this shared
      // machine hits all of them rather than one.
      const timeAll = async (fns) => {
        // Warm-up long enough for V8 to finish optimising the kernels of each (2 s).
        for (const fn of Object.values(fns)) {
          const end = performance.now() + 2000;
          while (performance.now() < end) await fn();
        }
        const ms = Object.fromEntries(Object.keys(fns).map((k) => [k, []]));
        for (let k = 0; k < runs; k++) {
          for (const [name, fn] of Object.entries(fns)) {
            const t0 = performance.now();
            let n = 0;
            do { await fn(); n++; } while (performance.now() - t0 < 1000);
            ms[name].push((performance.now() - t0) / n);
          }
        }
        return ms;
      };
      const session = await ort.InferenceSession.create(onnx, { executionProviders: ['wasm'], graphOptimizationLevel: 'all' });
      const feeds = { [session.inputNames[0]]: new ort.Tensor('float32', x, [1, 1, a, r]) };
      // Both give the same descriptor (the same file, two runtimes).
      const dt = tract.embed(x);
      const dort = (await session.run(feeds))[session.outputNames[0]].data;
      let diff = 0;
      for (let k = 0; k < dt.length; k++) diff = Math.max(diff, Math.abs(dt[k] - dort[k]));
      const ms = await timeAll({ tract: () => tract.embed(x), ort: () => session.run(feeds), tractSimd: () => tractSimd.embed(x) });
      // Per round, tract's time over onnxruntime-web's (the two ran back to back).
      const ratio = ms.tract.map((t, k) => t / ms.ort[k]);
      out.encoders[name] = {
        tract_ms: median(ms.tract),
        ort_ms: median(ms.ort),
        tract_simd_ms: median(ms.tractSimd),
        ratio: median(ratio),
        max_abs_diff: diff,
      };
    }
    return out;
  }, { runs, mapEntries: native.map_entries, framesPerRun: native.frames_per_run });
} catch (e) {
  console.log(log.join('\n'));
  throw e;
} finally {
  await browser.close();
  server.close();
}

const cpu = (() => { try { return execFileSync('lscpu', { encoding: 'utf8' }).match(/Model name:\s*(.*)/)?.[1]; } catch { return undefined; } })();
const f = (s, digits = 1) => `${s.median.toFixed(digits)} (${s.min.toFixed(digits)}–${s.max.toFixed(digits)})`;
console.log(`\nmmplace in chromium ${version} vs native, ${cpu ?? 'unknown CPU'}; median (min–max) of ${runs} runs, one thread`);
console.log(`module instantiation (fetch + compile + init): ${result.instantiate_ms.toFixed(0)} ms`);
console.log(`IF → heatmap → descriptor → match (${native.frame_bytes} B frames, ${native.map_entries} entries): browser ${f(result.pipeline_fps)} frames/s, native ${f(native.pipeline_fps)} frames/s`);
console.log(`IF → heatmap only:                    browser ${f(result.heatmap_fps)} frames/s, native ${f(native.heatmap_fps)} frames/s`);
console.log(`UART decoder:                         browser ${f(result.uart_mb_per_s, 0)} MB/s, native ${f(native.uart_mb_per_s, 0)} MB/s`);
for (const n of nativeEncoders) {
  const b = result.encoders[n.model];
  console.log(`encoder ${n.model}: tract/wasm ${f(b.tract_ms, 2)} ms (${result.relaxed_simd ? 'relaxed-SIMD build' : 'SIMD128 build'}; SIMD128 build ${f(b.tract_simd_ms, 2)} ms), onnxruntime-web ${f(b.ort_ms, 2)} ms, native tract ${n.median_ms.toFixed(2)} ms; tract/ort per round ${f(b.ratio, 3)}; |tract − ort| ≤ ${b.max_abs_diff.toExponential(1)}`);
}
fs.rmSync(work, { recursive: true, force: true });
