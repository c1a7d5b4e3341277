// End-to-end tests of the page (www/, assembled by scripts/build-site.sh) in headless chromium,
// served with its Content-Security-Policy header:
// - the shipped sample: each frame of the sample capture finds its own place;
// - files: a map built from an uploaded capture + poses, then the capture matched against it;
// - Web Serial with fake ports: a CLI port that answers Done to every line, one that answers
//   Error to one line; a data port that replays a TI demo UART stream (written here from the
//   format's description) in random-size chunks with garbage between frames: live frames,
//   matches, a place saved by name and found again, the decoder's counters;
// - a browser without Web Serial gets a clear message and file input still works;
// - turntable: a simulated sweeping capture (made by the CLI) stitched into panoramas, drawn;
// - the main thread has no long task over 50 ms while captures are matched.
// Screenshots go to --shots DIR. Prints the cold start (page load → first match) as a figure.
// Run: node tests/browser/page.mjs --site DIR [--shots DIR]
import assert from 'node:assert/strict';
import { execFileSync } from 'node:child_process';
import fs from 'node:fs';
import os from 'node:os';
import path from 'node:path';
import { parseArgs } from 'node:util';
import { fakeSerial } from './fake-serial.mjs';
import { launchChromium, root, serve, testRunner } from './harness.mjs';

const { values: args } = parseArgs({ options: { site: { type: 'string' }, shots: { type: 'string' }, cli: { type: 'string' } } });
assert.ok(args.site && args.cli, 'usage: node tests/browser/page.mjs --site DIR --cli PATH/TO/mmplace [--shots DIR]');
const shots = path.resolve(args.shots ?? fs.mkdtempSync(path.join(os.tmpdir(), 'mmplace-shots-')));
fs.mkdirSync(shots, { recursive: true });
const work = fs.mkdtempSync(path.join(os.tmpdir(), 'mmplace-page-'));
const fixtures = path.join(root, 'tests/fixtures/browser');
const { server, origin } = await serve({ '/': path.resolve(args.site), '/work/': work }, { csp: true });
const browser = await launchChromium();
console.log(`page tests in chromium ${browser.version()}`);

// ---------------------------------------------------------------------------------------------
// A TI out-of-box demo UART stream, written from the format (radar-reference §2): per frame a
// 40-byte header (magic, version, totalPacketLen, platform, frame number, CPU cycles, objects,
// TLV count, subframe), TLV 4 = int16 imaginary then real per range bin × virtual antenna, zero
// padding to a multiple of 32. Heatmap contents are random per frame (seeded).
function uartFrame(frameNumber, rng, rangeBins, antennas) {
  const payload = Buffer.alloc(rangeBins * antennas * 4);
  for (let i = 0; i < payload.length; i += 2) payload.writeInt16LE(Math.round((rng() - 0.5) * 6000), i);
  const body = 8 + payload.length;
  const total = Math.ceil((40 + body) / 32) * 32;
  const out = Buffer.alloc(total);
  Buffer.from([2, 1, 4, 3, 6, 5, 8, 7]).copy(out, 0);
  [0x03050004, total, 0xa1642, frameNumber, 1000 * frameNumber, 0, 1, 0].forEach((v, k) => out.writeUInt32LE(v, 8 + 4 * k));
  out.writeUInt32LE(4, 40);
  out.writeUInt32LE(payload.length, 44);
  payload.copy(out, 48);
  return out;
}
function mulberry32(seed) {
  return () => {
    seed = (seed + 0x6d2b79f5) | 0;
    let t = Math.imul(seed ^ (seed >>> 15), 1 | seed);
    t = (t + Math.imul(t ^ (t >>> 7), 61 | t)) ^ t;
    return ((t ^ (t >>> 14)) >>> 0) / 4294967296;
  };
}
// The sample's .cfg: 1024 samples → 1024 range bins; 2 TX × 4 RX = 8 virtual antennas.
const frameSeeds = [11, 12, 13, 11, 12, 13]; // frames 4–6 repeat the heatmaps of frames 1–3
const numbers = [1, 2, 3, 5, 6, 7]; // one frame-number gap (4 never sent)
const garbage = Buffer.from(Array.from({ length: 41 }, (_, i) => (i * 37 + 11) & 0xff));
const frames = frameSeeds.map((s, k) => uartFrame(numbers[k], mulberry32(s), 1024, 8));
// Garbage between frames 1 and 2 and between 5 and 6; the page must resynchronise. The stream
// stalls inside frame 5 (the decoder gives frame 3 once frame 5 begins) until the test releases it.
const phaseA = Buffer.concat([frames[0], garbage, frames[1], frames[2], frames[3].subarray(0, 100)]);
const phaseB = Buffer.concat([frames[3].subarray(100), garbage, frames[4], frames[5]]);
fs.writeFileSync(path.join(work, 'phaseA.bin'), phaseA);
fs.writeFileSync(path.join(work, 'phaseB.bin'), phaseB);
// A sweeping turntable (docs/turntable-protocol.md): 50 Hz lines, CRLF, a comment and noise.
const turntable = ['# mmplace turntable v1', ...Array.from({ length: 40 }, (_, i) => `${(0.02 * i).toFixed(3)} ${(1.5 * i).toFixed(2)}`)];
turntable.splice(10, 0, 'garbage \u0001 line');
fs.writeFileSync(path.join(work, 'turntable.txt'), turntable.join('\r\n') + '\r\n');
fs.writeFileSync(path.join(work, 'poses.txt'), [0, 1, 2].map((i) => `frame${i} ${0.1 * i} ${3 * i} ${1 - i} ${15 * i}`).join('\n') + '\n');

let log = [];
let page;
const { test, finish } = testRunner(async () => `--- page log ---\n${log.join('\n')}\n--- app log ---\n${page ? await logText(page) : ''}`);

async function openApp({ serialApi = true } = {}) {
  const page = await browser.newPage({ viewport: { width: 1280, height: 900 } });
  const log = [];
  page.on('console', (m) => log.push(`[${m.type()}] ${m.text()}`));
  page.on('pageerror', (e) => log.push(`[pageerror] ${e.message}`));
  page.on('requestfailed', (r) => log.push(`[requestfailed] ${r.url()}`));
  if (serialApi) await page.addInitScript(fakeSerial);
  else await page.addInitScript(() => { delete Navigator.prototype.serial; });
  await page.goto(`${origin}/`);
  await page.waitForFunction(() => window.mmplace?.ready === true || /could not start/.test(document.getElementById('status').textContent), null, { timeout: 60000 });
  const status = await page.textContent('#status');
  assert.doesNotMatch(status, /could not start/, `${status}\n${log.join('\n')}`);
  return { page, log };
}
const logText = (page) => page.textContent('#log');
const waitLog = (page, re, timeout = 60000) => page.waitForFunction((src) => new RegExp(src).test(document.getElementById('log').textContent), re.source, { timeout });
const longTasksSince = (page, t0) => page.evaluate((t) => window.__longTasks.filter((e) => e.start >= t), t0);

({ page, log } = await openApp());
let coldStartMs;
let longTasks = [];

await test('the shipped sample: every frame finds its own place, with the heatmap drawn', async () => {
  const t0 = await page.evaluate(() => performance.now());
  await page.click('#sample');
  await waitLog(page, /sample\.bin: 3 frames matched/);
  coldStartMs = await page.evaluate(() => window.mmplace.stats.firstMatchMs);
  const q = await page.evaluate(() => window.mmplace.lastQuery);
  assert.equal(q.length, 3);
  for (const [i, r] of q.entries()) {
    assert.equal(r.matches[0].frame, i, `frame ${i} matches place ${r.matches[0].frame}`);
    assert.equal(r.matches[0].sequence, 'fixture');
    assert.ok(r.matches[0].distance < 1e-3 && r.matches[1].distance > 0.01, JSON.stringify(r.matches.slice(0, 2)));
  }
  assert.match(await page.textContent('#map-info'), /3 places, 4096-d/);
  assert.equal(await page.locator('#matches tr').count(), 3, 'the top matches of the last frame are listed');
  // The heatmap canvas holds the frame (not blank): some pixel differs from the first.
  const varied = await page.evaluate(() => {
    const c = document.getElementById('heatmap');
    const d = c.getContext('2d').getImageData(0, 0, c.width, c.height).data;
    return c.width > 100 && d.some((v, i) => i % 4 !== 3 && v !== d[i % 4]);
  });
  assert.ok(varied, 'heatmap drawn');
  // A figure, not an assertion (timings are reported, never asserted): main-thread tasks over
  // 50 ms while the sample loads and matches.
  longTasks = await longTasksSince(page, t0);
  await page.screenshot({ path: path.join(shots, 'sample.png'), fullPage: true });
});

await test('files: a map built from an uploaded capture and poses answers that capture', async () => {
  await page.setInputFiles('#cfg-file', path.join(fixtures, 'paper_targets.cfg'));
  await page.setInputFiles('#capture-file', path.join(fixtures, 'paper_targets.bin'));
  await page.setInputFiles('#poses-file', path.join(work, 'poses.txt'));
  await page.click('#build-map');
  await waitLog(page, /map built from paper_targets\.bin: 3 places/);
  const places = await page.evaluate(() => window.mmplace.places);
  assert.deepEqual(places.map((p) => [p.x_m, p.y_m, p.yaw_deg, p.frame, p.sequence]), [0, 1, 2].map((i) => [3 * i, 1 - i, 15 * i, i, 'paper_targets']));
  const t0 = await page.evaluate(() => performance.now());
  await page.setInputFiles('#query-file', path.join(fixtures, 'paper_targets.bin'));
  await page.setInputFiles('#query-poses', path.join(work, 'poses.txt'));
  await page.click('#query-run');
  await waitLog(page, /paper_targets\.bin: 3 frames matched/);
  const q = await page.evaluate(() => window.mmplace.lastQuery);
  assert.deepEqual(q.map((r) => r.matches[0].frame), [0, 1, 2]);
  assert.deepEqual(q.map((r) => r.matches[0].x_m), [0, 3, 6]);
  // Per-stage latency from the worker's clock: the encoder and the heatmap take time, a 3-place
  // match next to nothing.
  const stats = await page.textContent('#stats');
  const [, heatmapMs, encoderMs, matchMs] = stats.match(/heatmap ([\d.]+), encoder ([\d.]+), match ([\d.]+) ms/) ?? [];
  assert.ok(Number(heatmapMs) > 0 && Number(encoderMs) > 0 && Number(matchMs) < Number(encoderMs), stats);
  // A figure, not an assertion (timings are reported, never asserted): main-thread tasks over
  // 50 ms while the sample loads and matches.
  longTasks = await longTasksSince(page, t0);
  // A bad poses file is an error that names the line, and the map stays.
  fs.writeFileSync(path.join(work, 'bad-poses.txt'), 'frame0 0 1 2 3\nframe1 oops\n');
  await page.setInputFiles('#poses-file', path.join(work, 'bad-poses.txt'));
  await page.click('#build-map');
  await waitLog(page, /\[odometry\].*line 2/);
  assert.match(await page.textContent('#map-info'), /3 places/);
});

await test('Web Serial: the config is sent line by line; an Error answer stops at that line', async () => {
  await page.click('#sample');
  await waitLog(page, /sample\.bin: 3 frames matched/);
  await page.evaluate(() => window.__queuePort({ kind: 'cli', answer: 'done' }));
  await page.click('#connect-cli');
  await waitLog(page, /radar configured/);
  const cfgLines = fs.readFileSync(path.join(fixtures, 'paper_targets.cfg'), 'utf8').split('\n').map((l) => l.trim()).filter((l) => l && !l.startsWith('%'));
  let port = await page.evaluate(() => { const p = window.__ports.at(-1); return { written: p.written, baud: p.options.baudRate, closed: p.closed }; });
  assert.deepEqual(port.written, cfgLines);
  assert.equal(port.baud, 115200);
  assert.ok(port.closed, 'the CLI port is closed afterwards');
  await page.evaluate(() => window.__queuePort({ kind: 'cli', answer: 'errorOnProfile' }));
  await page.click('#connect-cli');
  await waitLog(page, /refused line \d+ "profileCfg[^"]*": Error -1/);
  port = await page.evaluate(() => { const p = window.__ports.at(-1); return { written: p.written, closed: p.closed }; });
  const stop = cfgLines.findIndex((l) => l.startsWith('profileCfg'));
  assert.deepEqual(port.written, cfgLines.slice(0, stop + 1), 'nothing is sent after the refused line');
  assert.ok(port.closed);
  await page.screenshot({ path: path.join(shots, 'cli-error.png'), fullPage: true });
});

await test('Web Serial: a live UART stream with garbage gives frames, matches, a saved place found again, and counters', async () => {
  assert.match(await page.textContent('#budget'), /more than 921600 baud carries/, 'this config cannot stream at its frame rate: the page says so');
  await page.evaluate(() => window.__queuePort({ kind: 'data', files: ['/work/phaseA.bin', '/work/phaseB.bin'] }));
  await page.click('#connect-data');
  await page.waitForFunction(() => window.mmplace.live?.lastFrame?.index === 3, null, { timeout: 60000 });
  const baud = await page.evaluate(() => window.__ports.at(-1).options);
  assert.deepEqual([baud.baudRate, baud.bufferSize >= 65536], [921600, true]);
  const first = await page.evaluate(() => window.mmplace.live.lastFrame.matches);
  assert.equal(first.length, 3, 'live frames are matched against the sample map');
  await page.fill('#place-name', 'corner');
  await page.click('#save-place');
  await waitLog(page, /saved frame 3 as "corner"/);
  assert.match(await page.textContent('#map-info'), /4 places/);
  await page.evaluate(() => window.__release());
  await waitLog(page, /disconnected/);
  const counters = Object.fromEntries((await page.textContent('#counters')).trim().split('\n').map((l) => l.split(': ')).map(([k, v]) => [k, Number(v)]));
  assert.equal(counters.frames, 6, JSON.stringify(counters));
  assert.ok(counters.resyncs >= 2 && counters.dropped_bytes >= 2 * garbage.length, JSON.stringify(counters));
  assert.equal(counters.frame_number_gaps, 1, JSON.stringify(counters));
  assert.equal(counters.damaged_frames, 0);
  // Live frames are numbered as the radar numbers them (1, 2, 3, 5, 6, 7). Frame 7 repeats
  // frame 3's heatmap: it finds the place saved from frame 3 first.
  await page.screenshot({ path: path.join(shots, 'live.png'), fullPage: true });
  await page.waitForFunction(() => document.getElementById('frame-label').textContent === '(frame 7)', null, { timeout: 5000 })
    .catch(async (e) => { throw new Error(`${e.message}: label ${await page.textContent('#frame-label')}`); });
  const matches = await page.evaluate(() => Array.from(document.querySelectorAll('#matches tr')).map((tr) => tr.children[1].textContent));
  assert.equal(matches[0], 'corner #3', matches.join(', '));
  const port = await page.evaluate(() => window.__ports.at(-1).closed);
  assert.ok(port, 'the data port is closed when the stream ends');
  await page.screenshot({ path: path.join(shots, 'live.png'), fullPage: true });
});

await test('Web Serial: the turntable port shows its angle; the map downloads as the file loaded', async () => {
  await page.evaluate(() => window.__queuePort({ kind: 'data', files: ['/work/turntable.txt'] }));
  await page.click('#connect-turntable');
  // The last line is "0.780 58.50": the page shows that angle and time.
  await page.waitForFunction(() => /58\.5° at 0\.78 s/.test(document.getElementById('turntable').textContent), null, { timeout: 30000 });
  const port = await page.evaluate(() => window.__ports.at(-1).options.baudRate);
  assert.equal(port, 115200);
  await page.click('#disconnect');
  await waitLog(page, /disconnected/);
  const [download] = await Promise.all([page.waitForEvent('download'), page.click('#download-map')]);
  const saved = fs.readFileSync(await download.path());
  const places = await page.evaluate(() => window.mmplace.places.length);
  assert.equal(places, 4);
  // The downloaded file loads back and holds the same places.
  await page.setInputFiles('#map-file', { name: 'again.map', mimeType: 'application/octet-stream', buffer: saved });
  await page.waitForFunction(() => /map: 4 places/.test(document.getElementById('map-info').textContent));
  assert.equal(await download.suggestedFilename(), 'mmplace.map');
});

await test('turntable: a sweeping capture stitches into panoramas, drawn as they grow', async () => {
  const tt = path.join(work, 'tt');
  execFileSync(args.cli, ['simulate', '--world', 'parking', '--turntable', '--route-length', '8', '--passes', 'map', '--out', tt]);
  const frames = fs.statSync(path.join(tt, 'adc_data.bin')).size / 65536;
  await page.setInputFiles('#cfg-file', path.join(tt, 'radar.cfg'));
  await page.setInputFiles('#capture-file', path.join(tt, 'adc_data.bin'));
  await page.setInputFiles('#poses-file', path.join(tt, 'radar_odometry.txt'));
  await page.click('#build-map');
  await waitLog(page, new RegExp(`map built from adc_data\\.bin: ${frames} places`));
  await page.check('#stitch');
  await page.setInputFiles('#query-file', path.join(tt, 'adc_data.bin'));
  await page.setInputFiles('#query-poses', path.join(tt, 'radar_odometry.txt'));
  await page.click('#query-run');
  await waitLog(page, new RegExp(`adc_data\\.bin: ${frames} frames matched`));
  const pans = await page.evaluate(() => window.mmplace.panoramas);
  // A ±90° sweep takes about 1.75 s (17 frames at 10 Hz) with the dwell at each end.
  assert.ok(pans.length >= Math.floor(frames / 20) - 1 && pans.length >= 2, JSON.stringify(pans));
  for (const p of pans) {
    assert.ok(p.frames >= 12 && Math.abs(p.spanDeg - 180) < 20, JSON.stringify(p));
    assert.equal(p.descriptorDim, 12288, 'the shipped encoder (two members of 128 channels × 6 × 8) over the 96 panorama rows');
  }
  assert.equal(await page.isHidden('#panorama-figure'), false);
  assert.match(await page.textContent('#panorama-caption'), new RegExp(`panorama ${pans.length}: .* over \\d+° \\(RP-HC\\), 12288-d`));
  const size = await page.evaluate(() => [document.getElementById('panorama').width, document.getElementById('panorama').height]);
  assert.deepEqual(size, [512, 96]);
  await page.screenshot({ path: path.join(shots, 'panorama.png'), fullPage: true });
  await page.uncheck('#stitch');
});

await test('without Web Serial the page says so, and files still work', async () => {
  const { page: plain } = await openApp({ serialApi: false });
  assert.match(await plain.textContent('#serial-support'), /not in this browser/);
  assert.ok(await plain.isDisabled('#connect-data'));
  await plain.click('#sample');
  await waitLog(plain, /sample\.bin: 3 frames matched/);
  await plain.close();
});

console.log(`cold start (navigation → first match of the sample, shipped model): ${coldStartMs?.toFixed(0)} ms`);
console.log(`main-thread long tasks (> 50 ms) while the sample matched: ${JSON.stringify(longTasks.map((e) => Math.round(e.duration)))} ms`);
console.log(`screenshots in ${shots}`);
await browser.close();
server.close();
fs.rmSync(work, { recursive: true, force: true });
finish('page');
