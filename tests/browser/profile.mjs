// Where the encoder spends its time in chromium: a sampling CPU profile (DevTools protocol) of
// Encoder.embed, summed by function, top 25 printed.
// Run: node tests/browser/profile.mjs --pkg pkg --onnx model.onnx [--seconds 4]
// (`mmplace bench encoder --write-onnx DIR` writes the built-in architectures' files.)
import path from 'node:path';
import { parseArgs } from 'node:util';
import { openPage, root, serve } from './harness.mjs';

const { values: args } = parseArgs({ options: { pkg: { type: 'string' }, onnx: { type: 'string' }, seconds: { type: 'string', default: '4' } } });
const onnx = path.resolve(args.onnx);
const { server, origin } = await serve({ '/': path.join(root, 'tests/browser/pages'), '/pkg/': path.resolve(args.pkg), '/model/': path.dirname(onnx) });
const { browser, page } = await openPage(origin);
const cdp = await page.context().newCDPSession(page);
await page.evaluate(async (file) => {
  const mm = await import('/pkg/mmplace.js');
  await mm.default();
  const bytes = new Uint8Array(await (await fetch(`/model/${file}`)).arrayBuffer());
  window.encoder = mm.Encoder.fromOnnx(bytes, file);
  window.input = new Float32Array(encoder.angleBins * encoder.rangeBins).map((_, i) => (i % 97) / 97);
  for (let i = 0; i < 5; i++) encoder.embed(input); // past the baseline compiler
}, path.basename(onnx));
await cdp.send('Profiler.enable');
await cdp.send('Profiler.setSamplingInterval', { interval: 200 });
await cdp.send('Profiler.start');
const runs = await page.evaluate((ms) => {
  const t = performance.now();
  let n = 0;
  while (performance.now() - t < ms) { encoder.embed(input); n++; }
  return n;
}, 1000 * Number(args.seconds));
const { profile } = await cdp.send('Profiler.stop');
const nodes = new Map(profile.nodes.map((n) => [n.id, n]));
const self = new Map();
for (const id of profile.samples) {
  const f = nodes.get(id).callFrame;
  const name = f.functionName || f.url || '(anonymous)';
  self.set(name, (self.get(name) ?? 0) + 1);
}
console.log(`${runs} runs of ${path.basename(onnx)}; self time by function:`);
for (const [name, n] of [...self].sort((a, b) => b[1] - a[1]).slice(0, 25)) {
  console.log(`${((100 * n) / profile.samples.length).toFixed(1).padStart(5)} %  ${name.slice(0, 140)}`);
}
await browser.close();
server.close();
