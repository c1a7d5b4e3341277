// Browser tests of the package that need a page, a Worker or the CLI beside the browser:
// - the Worker client recreates its worker after a trap (a test-only panic), and errors arrive
//   as MmplaceError with a kind;
// - map files interoperate: a map built in the browser answers `mmplace query` as the browser
//   does, and a map built by `mmplace index build` loads and answers in the browser.
// - both builds of the module (SIMD128, and relaxed SIMD) give the native golden descriptors,
//   and the package entry picks the relaxed one where the engine has it;
// Run: node tests/browser/run.mjs --pkg DIR (built with --test-hooks) --cli PATH/TO/mmplace
import assert from 'node:assert/strict';
import { execFileSync } from 'node:child_process';
import fs from 'node:fs';
import os from 'node:os';
import path from 'node:path';
import { parseArgs } from 'node:util';
import { openPage, root, serve, testRunner } from './harness.mjs';

const { values: args } = parseArgs({ options: { pkg: { type: 'string' }, cli: { type: 'string' } } });
assert.ok(args.pkg && args.cli, 'usage: node tests/browser/run.mjs --pkg DIR --cli PATH');
const work = fs.mkdtempSync(path.join(os.tmpdir(), 'mmplace-browser-'));
const fixtures = path.join(root, 'tests/fixtures');
const { server, origin } = await serve({ '/': path.join(root, 'tests/browser/pages'), '/pkg/': path.resolve(args.pkg), '/fixtures/': fixtures, '/work/': work });
const { browser, page, log, version } = await openPage(origin);
console.log(`browser tests in chromium ${version}`);

// Where entry i of the fixture maps was recorded (as tests/common/mod.rs in crates/wasm).
const placeOf = (i) => ({ x_m: 2.5 * i, y_m: -1 + 0.5 * i, yaw_deg: 10 * i, frame: i, sequence: 'fixture' });

const { test, finish } = testRunner(() => `--- page log ---\n${log.join('\n')}`);

await test('the worker client recovers from a trap; errors carry a kind', async () => {
  const r = await page.evaluate(async () => {
    const { MmplaceClient, MmplaceError } = await import('/pkg/client.js');
    const bytes = async (u) => new Uint8Array(await (await fetch(u)).arrayBuffer());
    const kindOf = async (promise) => promise.then(() => 'resolved', (e) => ({ kind: e.kind, mm: e instanceof MmplaceError, message: e.message }));
    const client = await MmplaceClient.create();
    const info = await client.ready();
    const cfg = await client.loadConfig(await bytes('/fixtures/point_targets.cfg'), 'point_targets.cfg');
    const out = { testHooks: info.testHooks };
    out.badConfig = await kindOf(client.loadConfig(new TextEncoder().encode('channelCfg 15 3 0\nadcCfg 2 one\n'), 'bad.cfg'));
    out.badOptions = await kindOf(client.createPipeline(cfg, null, { input: 'tcp' }));
    out.badMap = await kindOf(client.loadMap(new Uint8Array([1, 2, 3])));
    out.stillFine = (await client.createPipeline(cfg, null)).handle > 0;
    out.panic = await kindOf(client.call('panicForTests'));
    // The new worker holds objects of its own before the old handle is tried, so a reused
    // handle number would show.
    const cfg2 = await client.loadConfig(await bytes('/fixtures/point_targets.cfg'), 'point_targets.cfg');
    out.newHandle = cfg2.handle;
    out.stale = await kindOf(client.createPipeline(cfg, null));
    out.uncloneable = await kindOf(client.loadConfig(() => 1, 'x.cfg'));
    const pipeline = await client.createPipeline(cfg2, null);
    const frames = await client.push(pipeline, await bytes('/fixtures/point_targets.bin'));
    out.framesAfterRestart = frames.length;
    out.heatmapLength = frames[0].heatmap.length;
    out.restarts = client.restarts;
    client.close();
    out.afterClose = await kindOf(client.loadConfig(new Uint8Array(1)));
    // A worker that cannot load is not restarted again and again.
    const broken = new MmplaceClient({ workerUrl: '/pkg/no-such-worker.js' });
    out.brokenStart = await kindOf(broken.ready());
    await new Promise((r) => setTimeout(r, 500));
    out.brokenRestarts = broken.restarts;
    out.brokenCall = await kindOf(broken.loadConfig(new Uint8Array(1)));
    return out;
  });
  assert.equal(r.testHooks, true, 'the package under test must be built with --test-hooks');
  assert.deepEqual([r.badConfig.kind, r.badConfig.mm], ['config', true]);
  assert.match(r.badConfig.message, /line 2/);
  assert.equal(r.badOptions.kind, 'options');
  assert.equal(r.badMap.kind, 'index');
  assert.equal(r.stillFine, true);
  assert.equal(r.panic.kind, 'crashed');
  assert.match(r.panic.message, /unreachable|panic/i);
  assert.equal(r.stale.kind, 'stale-handle');
  assert.ok(r.newHandle > 1e9, `handles of the second worker are numbered apart (got ${r.newHandle})`);
  assert.equal(r.uncloneable.kind, 'options');
  assert.equal(r.afterClose.kind, 'closed');
  assert.equal(r.brokenStart.kind, 'crashed');
  assert.match(r.brokenStart.message, /could not start/);
  assert.equal(r.brokenRestarts, 0);
  assert.equal(r.brokenCall.kind, 'crashed');
  assert.equal(r.restarts, 1);
  assert.equal(r.framesAfterRestart, 4);
  assert.equal(r.heatmapLength, 64 * 256);
});

// The browser's map, for the CLI.
const browserMap = path.join(work, 'browser.map');
const capture = path.join(fixtures, 'browser/paper_targets.bin');
const cfg = path.join(fixtures, 'browser/paper_targets.cfg');
let browserQuery;

await test('both module builds give the native golden descriptors; the entry picks relaxed SIMD here', async () => {
  const golden = JSON.parse(fs.readFileSync(path.join(fixtures, 'browser/golden.json'), 'utf8'));
  const r = await page.evaluate(async () => {
    const bytes = async (u) => new Uint8Array(await (await fetch(u)).arrayBuffer());
    const entry = await import('/pkg/mmplace.js');
    await entry.default();
    const builds = { default: entry };
    // The glue under another URL is another module instance, started on the other build.
    for (const [name, wasm] of [['simd', 'mmplace_wasm_bg.wasm'], ['relaxed', 'mmplace_wasm_relaxed_bg.wasm']]) {
      const mm = await import(`/pkg/mmplace_wasm.js?build=${name}`);
      await mm.default({ module_or_path: `/pkg/${wasm}` });
      builds[name] = mm;
    }
    const cfg = await bytes('/fixtures/browser/paper_targets.cfg');
    const capture = await bytes('/fixtures/browser/paper_targets.bin');
    const descriptors = {};
    for (const [name, mm] of Object.entries(builds)) {
      const pipeline = new mm.Pipeline(mm.RadarConfig.load(cfg, 'paper_targets.cfg'), mm.Encoder.shipped(), { heatmaps: false });
      descriptors[name] = pipeline.push(capture).map((f) => Array.from(f.descriptor));
    }
    return { relaxedSimd: entry.relaxedSimd, wasmUrl: String(entry.wasmUrl), descriptors };
  });
  assert.equal(r.relaxedSimd, true, 'chromium has relaxed SIMD');
  assert.match(r.wasmUrl, /\/pkg\/mmplace_wasm_relaxed_bg\.wasm$/);
  for (const [name, ds] of Object.entries(r.descriptors)) {
    assert.equal(ds.length, golden.descriptors.length, name);
    for (const [i, d] of ds.entries()) {
      const worst = d.reduce((m, v, k) => Math.max(m, Math.abs(v - golden.descriptors[i][k])), 0);
      assert.ok(worst < 1e-5, `${name} build, descriptor ${i}: max |Δ| vs native ${worst}`);
    }
  }
});

await test('a map built in the browser answers mmplace query as it does in the browser', async () => {
  const r = await page.evaluate(async (places) => {
    const { MmplaceClient } = await import('/pkg/client.js');
    const bytes = async (u) => new Uint8Array(await (await fetch(u)).arrayBuffer());
    const client = await MmplaceClient.create();
    const config = await client.loadConfig(await bytes('/fixtures/browser/paper_targets.cfg'), 'paper_targets.cfg');
    const encoder = await client.loadEncoder();
    const pipeline = await client.createPipeline(config, encoder, { heatmaps: false });
    const frames = await client.push(pipeline, await bytes('/fixtures/browser/paper_targets.bin'));
    const builder = await client.createMapBuilder(encoder);
    for (const f of frames) await client.addToMap(builder, f.descriptor, places[f.index]);
    const map = await client.finishMap(builder, 'exact');
    const query = [];
    for (const f of frames) query.push(await client.query(map, encoder, f.descriptor, 3));
    const saved = await client.saveMap(map);
    client.close();
    return { saved: Array.from(saved), query, length: map.length, encoderLabel: map.encoderLabel };
  }, [0, 1, 2].map(placeOf));
  assert.equal(r.length, 3);
  fs.writeFileSync(browserMap, Uint8Array.from(r.saved));
  browserQuery = r.query;
  const lines = execFileSync(args.cli, ['query', '--map', browserMap, '--capture', capture, '--radar-config', cfg, '--top', '3'], { encoding: 'utf8' })
    .trim().split('\n').map((l) => JSON.parse(l));
  assert.equal(lines.length, 3);
  for (const [i, line] of lines.entries()) {
    assert.equal(line.frame, i);
    assert.deepEqual(line.top.map((m) => m.entry), r.query[i].map((m) => m.entry));
    for (const [a, b] of line.top.map((m, k) => [m, r.query[i][k]])) {
      // Squared distances agree to rounding; a distance near 0 is the root of a rounding error.
      assert.ok(Math.abs(a.distance ** 2 - b.distance ** 2) < 1e-5, `distance ${a.distance} vs ${b.distance}`);
      assert.deepEqual([a.x_m, a.y_m, a.yaw_deg, a.frame, a.sequence], [b.x_m, b.y_m, b.yaw_deg, b.frame, b.sequence]);
    }
    assert.equal(line.best.entry, i, 'each frame finds itself first');
  }
});

await test('a map built by mmplace index build loads and answers in the browser', async () => {
  const poses = path.join(work, 'poses.txt');
  fs.writeFileSync(poses, [0, 1, 2].map((i) => { const p = placeOf(i); return `frame${i} ${0.1 * i} ${p.x_m} ${p.y_m} ${p.yaw_deg}`; }).join('\n') + '\n');
  const cliMap = path.join(work, 'cli.map');
  execFileSync(args.cli, ['index', 'build', '--capture', capture, '--radar-config', cfg, '--poses', poses, '--name', 'fixture', '--out', cliMap], { stdio: 'pipe' });
  const r = await page.evaluate(async () => {
    const { MmplaceClient } = await import('/pkg/client.js');
    const bytes = async (u) => new Uint8Array(await (await fetch(u)).arrayBuffer());
    const client = await MmplaceClient.create();
    const map = await client.loadMap(await bytes('/work/cli.map'));
    const places = await client.call('mapPlaces', { map: map.handle });
    const config = await client.loadConfig(await bytes('/fixtures/browser/paper_targets.cfg'), 'paper_targets.cfg');
    const encoder = await client.loadEncoder();
    const pipeline = await client.createPipeline(config, encoder, { heatmaps: false, topK: 3 });
    await client.attachMap(pipeline, map);
    const frames = await client.push(pipeline, await bytes('/fixtures/browser/paper_targets.bin'));
    client.close();
    return { length: map.length, encoderLabel: map.encoderLabel, places, matches: frames.map((f) => f.matches) };
  });
  assert.equal(r.length, 3);
  assert.match(r.encoderLabel, /shipped/);
  assert.deepEqual(r.places, [0, 1, 2].map(placeOf));
  for (const [i, matches] of r.matches.entries()) {
    assert.deepEqual(matches.map((m) => m.entry), browserQuery[i].map((m) => m.entry));
    assert.ok(matches[0].distance < 1e-3, 'each frame finds itself first');
  }
});

await browser.close();
server.close();
fs.rmSync(work, { recursive: true, force: true });
finish('browser');
