// Benchmarks through the page (www/ assembled by scripts/build-site.sh), each beside the native
// figure from the same machine and run:
// - cold start: navigation → first match of the shipped sample;
// - frames per second through the page (files → worker → heatmap → descriptor → match, one
//   thread) for the shipped (default) and the paper architecture, on `mmplace bench pipeline`'s
//   inputs (the paper's AWR1642 chirp, random IF samples);
// - the UART path at the link's pace: the TI demo stream of that radar fed at 921600 baud
//   (92 160 bytes/s) through a fake data port: frames/s achieved vs what the link allows.
// Run: node tests/browser/page-bench.mjs --site DIR --cli PATH/TO/mmplace [--runs 5]
import { execFileSync } from 'node:child_process';
import fs from 'node:fs';
import os from 'node:os';
import path from 'node:path';
import { parseArgs } from 'node:util';
import { fakeSerial } from './fake-serial.mjs';
import { launchChromium, serve } from './harness.mjs';

const { values: args } = parseArgs({ options: { site: { type: 'string' }, cli: { type: 'string' }, runs: { type: 'string', default: '5' } } });
const runs = Number(args.runs);
const work = fs.mkdtempSync(path.join(os.tmpdir(), 'mmplace-page-bench-'));
const cli = (...a) => execFileSync(args.cli, a, { encoding: 'utf8', stdio: ['ignore', 'pipe', 'inherit'] });
cli('bench', 'encoder', '--write-onnx', work, '--runs', '1', '--json');
const native = {
  default: JSON.parse(cli('bench', 'pipeline', '--write-inputs', work, '--runs', String(runs), '--frames', '10', '--map-entries', '10', '--json')),
  paper: JSON.parse(cli('bench', 'pipeline', '--model', path.join(work, 'paper_64x768.onnx'), '--runs', String(runs), '--frames', '10', '--map-entries', '10', '--json')),
};

const { server, origin } = await serve({ '/': path.resolve(args.site), '/work/': work }, { csp: true });
const browser = await launchChromium();
const median = (v) => { const s = [...v].sort((a, b) => a - b); return { median: s[s.length >> 1], min: s[0], max: s.at(-1) }; };
const f = (s, d = 1) => `${s.median.toFixed(d)} (${s.min.toFixed(d)}–${s.max.toFixed(d)})`;
const waitLog = (page, re) => page.waitForFunction((src) => new RegExp(src).test(document.getElementById('log').textContent), re.source, { timeout: 300000 });

async function openApp() {
  const page = await browser.newPage();
  await page.addInitScript(fakeSerial);
  await page.goto(`${origin}/`);
  await page.waitForFunction(() => window.mmplace?.ready === true, null, { timeout: 60000 });
  return page;
}

// Cold start: a fresh page each time, the sample clicked as soon as the page is ready.
const cold = [];
for (let r = 0; r < runs; r++) {
  const page = await openApp();
  await page.click('#sample');
  await waitLog(page, /sample\.bin: 3 frames matched/);
  cold.push(await page.evaluate(() => window.mmplace.stats.firstMatchMs));
  await page.close();
}

const fps = {};
for (const arch of ['default', 'paper']) {
  const page = await openApp();
  if (arch === 'paper') {
    await page.setInputFiles('#model-file', path.join(work, 'paper_64x768.onnx'));
    await waitLog(page, /encoder paper_64x768\.onnx: 6144-d/);
  }
  await page.setInputFiles('#cfg-file', path.join(work, 'bench.json'));
  await page.setInputFiles('#capture-file', path.join(work, 'capture.bin'));
  await page.click('#build-map');
  await waitLog(page, /map built from capture\.bin: 10 places/);
  await page.setInputFiles('#query-file', path.join(work, 'capture.bin'));
  const rates = [];
  for (let r = 0; r <= runs; r++) {
    await page.evaluate(() => { document.getElementById('log').textContent = ''; });
    await page.click('#query-run');
    await waitLog(page, /capture\.bin: 10 frames matched/);
    const s = await page.evaluate(() => window.mmplace.stats);
    if (r > 0) rates.push(s.frames / ((s.ended - s.started) / 1000)); // the first run warms up
  }
  fps[arch] = median(rates);
  if (arch === 'default') {
    // The UART path at the link's pace: ~4 s of the stream at 92 160 bytes/s.
    const budget = await page.textContent('#budget');
    const uart = fs.readFileSync(path.join(work, 'uart.bin'));
    fs.writeFileSync(path.join(work, 'uart-4s.bin'), uart.subarray(0, 92160 * 4));
    await page.evaluate(() => window.__queuePort({ kind: 'data', files: ['/work/uart-4s.bin'], rate: 92160 }));
    await page.click('#connect-data');
    await waitLog(page, /disconnected/);
    const counters = Object.fromEntries((await page.textContent('#counters')).trim().split('\n').map((l) => l.split(': ')));
    fps.uart = { frames: Number(counters.frames), seconds: uart.subarray(0, 92160 * 4).length / 92160, budget };
  }
  await page.close();
}

await browser.close();
server.close();
const cpu = (() => { try { return execFileSync('lscpu', { encoding: 'utf8' }).match(/Model name:\s*(.*)/)?.[1]; } catch { return undefined; } })();
console.log(`\nthe page in chromium ${browser.version()} vs native, ${cpu ?? 'unknown CPU'}; median (min–max) of ${runs} runs, one thread`);
console.log(`cold start (navigation → first match of the sample, shipped model): ${f(median(cold), 0)} ms`);
for (const arch of ['default', 'paper']) {
  console.log(`${arch} architecture, IF capture → match through the page (10 frames of ${native[arch].frame_bytes} B, 10-place map): ${f(fps[arch])} frames/s; native ${f(native[arch].pipeline_fps)} frames/s`);
}
console.log(`UART at 921600 baud: ${fps.uart.frames} frames in ${fps.uart.seconds.toFixed(1)} s of stream = ${(fps.uart.frames / fps.uart.seconds).toFixed(2)} frames/s through the page; ${fps.uart.budget}`);
fs.rmSync(work, { recursive: true, force: true });
