// The mmplace page: build a map and match against it, from files or live over Web Serial. All
// computation runs in the package's Web Worker (pkg/client.js); this thread only reads files and
// ports, and draws the latest frame once per animation frame.
import { MmplaceClient } from './pkg/client.js';
import { drawHeatmap, drawTrajectory, SectorView } from './plots.js';
import * as serial from './serial.js';

const $ = (id) => document.getElementById(id);
const state = {
  client: null, encoder: null, config: null, cfgText: null, configName: null, map: null, places: [],
  latest: null, sector: null, sectorAxes: null, query: [], current: null,
  live: null, turntable: null, namedPlaces: [], baseMap: null, busy: false,
  stitcher: null, stitchQueue: Promise.resolve(), panoramas: [], turntableAngle: undefined,
  stats: { frames: 0, workerMs: 0, started: 0, firstMatchMs: null },
};
/** Exposed for the page's end-to-end test and for curious users (read-only use). */
window.mmplace = state;

function log(message, cls = '') {
  const line = document.createElement('div');
  line.textContent = `${new Date().toLocaleTimeString()} ${message}`;
  if (cls) line.className = cls;
  $('log').prepend(line);
}

function fail(e) {
  log(`${e.kind ? `[${e.kind}] ` : ''}${e.message ?? e}`, 'error');
}

// The buttons that start a job: disabled while one runs (one job at a time).
const JOB_BUTTONS = ['build-map', 'sample', 'query-run', 'connect-cli', 'connect-data', 'connect-turntable'];

/** Run `fn` with the job buttons held off, errors to the log. */
async function job(fn) {
  if (state.busy) {
    log('busy: wait for the current job to end', 'warn');
    return;
  }
  state.busy = true;
  const held = JOB_BUTTONS.map((id) => [$(id), $(id).disabled]);
  for (const [b] of held) b.disabled = true;
  try {
    await fn();
  } catch (e) {
    fail(e);
  } finally {
    for (const [b, was] of held) b.disabled = was;
    state.busy = false;
  }
}

const bytesOf = async (blob) => new Uint8Array(await blob.arrayBuffer());
const fetchBytes = async (url) => {
  const r = await fetch(url);
  if (!r.ok) throw new Error(`${url}: HTTP ${r.status}`);
  return new Uint8Array(await r.arrayBuffer());
};

async function setConfig(bytes, name) {
  if (state.config) await state.client.free(state.config);
  state.config = await state.client.loadConfig(bytes, name);
  state.cfgText = new TextDecoder().decode(bytes);
  state.configName = name;
  for (const note of state.config.notes) log(`${name}: ${note}`, 'warn');
  const b = serial.uartBudget(state.config.config);
  const line = `${name}: ${state.config.frameBytes} B per frame in a capture; over UART the demo's heatmap (TLV 4, ${b.rangeBins} range bins × ${b.virtualAntennas} antennas) is ${b.frameBytes} B per frame, ${(b.bytesPerSecond / 1000).toFixed(1)} kB/s at ${b.framesPerSecond.toFixed(1)} frames/s`;
  $('budget').textContent = b.fits ? `${line}: fits 921600 baud.` : `${line}: more than 921600 baud carries (${(b.linkBytesPerSecond / 1000).toFixed(1)} kB/s, at most ${b.maxFramesPerSecond.toFixed(1)} frames/s); frames will be lost. Lower the frame rate or the range bins.`;
  $('budget').className = b.fits ? 'hint' : 'warn';
}

async function setMap(map) {
  if (state.map) await state.client.free(state.map);
  state.map = map;
  state.places = await state.client.mapPlaces(map);
  $('download-map').disabled = false;
  $('map-info').textContent = `map: ${map.length} places, ${map.dim}-d descriptors${map.isCompact ? ' (compact)' : ''}, encoder ${map.encoderLabel ?? 'unknown'}`;
  redrawTrajectory();
}

/** Poses by frame number from an odometry file, or null. */
async function posesOf(input) {
  const file = input.files[0];
  if (!file) return null;
  const list = await state.client.parseOdometry(await file.text());
  return new Map(list.map((p) => [p.frame, p]));
}

/**
 * Push a capture file through a new pipeline in slices of a few frames (wasm memory never
 * shrinks, so a file is never read whole), calling `onFrame` for each frame.
 */
async function runCapture(file, { map = null, onFrame }) {
  const pipeline = await state.client.createPipeline(state.config, state.encoder, { heatmaps: true, topK: 5, timings: true });
  try {
    watchAxes(pipeline);
    if (map) await state.client.attachMap(pipeline, map);
    const slice = Math.max(1, state.config.frameBytes) * 4;
    resetStats();
    for (let offset = 0; offset < file.size; offset += slice) {
      const frames = await timedPush(pipeline, await bytesOf(file.slice(offset, offset + slice)));
      for (const f of frames) await onFrame(f);
    }
    for (const f of await state.client.finish(pipeline)) await onFrame(f);
    state.stats.ended = performance.now();
    showCounters(await state.client.counters(pipeline));
  } finally {
    await state.client.free(pipeline);
  }
}

/** One push, timed over the worker's round trip; frames counted for the throughput line. */
async function timedPush(pipeline, bytes) {
  const t0 = performance.now();
  const frames = await state.client.push(pipeline, bytes, { transfer: true });
  noteFrames(frames, performance.now() - t0);
  return frames;
}

function resetStats() {
  state.stats = { frames: 0, workerMs: 0, stages: { heatmap_ms: 0, encoder_ms: 0, match_ms: 0 }, started: performance.now(), firstMatchMs: state.stats.firstMatchMs };
}

function noteFrames(frames, ms) {
  const s = state.stats;
  const n = frames.length;
  s.frames += n;
  s.workerMs += ms;
  for (const f of frames) for (const k in s.stages) s.stages[k] += f.timings?.[k] ?? 0;
  const per = (k) => (s.stages[k] / Math.max(s.frames, 1)).toFixed(2);
  const wall = (performance.now() - s.started) / 1000;
  $('stats').textContent = [
    `${s.frames} frames, ${(s.frames / Math.max(wall, 1e-3)).toFixed(1)} frames/s`,
    `per frame: ${(s.workerMs / Math.max(s.frames, 1)).toFixed(2)} ms through the worker; heatmap ${per('heatmap_ms')}, encoder ${per('encoder_ms')}, match ${per('match_ms')} ms`,
    s.firstMatchMs === null ? '' : `page load → first match: ${s.firstMatchMs.toFixed(0)} ms`,
  ].filter(Boolean).join('\n');
}

// Always shown; the other counters (UDP's, gaps) only when they are not zero.
const MAIN_COUNTERS = ['bytes', 'frames', 'trailing_bytes', 'resyncs', 'dropped_bytes', 'damaged_frames', 'frame_number_gaps'];

function showCounters(c) {
  $('counters').textContent = Object.entries(c)
    .filter(([k, v]) => MAIN_COUNTERS.includes(k) || (v !== null && v !== 0))
    .map(([k, v]) => `${k}: ${v}`)
    .join('\n');
}

function watchAxes(pipeline) {
  const key = JSON.stringify([pipeline.axes.range_m.length, pipeline.axes.azimuth_sin.length, pipeline.axes.range_m.at(-1)]);
  if (key === state.sectorAxes) return;
  const rMax = Math.min(pipeline.axes.range_m.at(-1), 40);
  state.sector = new SectorView($('sector'), pipeline.axes, { maxRangeM: rMax, pixelsPerM: Math.min(12, 360 / rMax) });
  state.sectorAxes = key;
}

function show(frame) {
  // performance.now() counts from the navigation: this is the cold start when it is the first.
  if (frame.matches?.length && state.stats.firstMatchMs === null) state.stats.firstMatchMs = performance.now();
  if (state.latest === null) requestAnimationFrame(draw);
  state.latest = frame;
}

function draw() {
  const f = state.latest;
  state.latest = null;
  if (!f) return;
  if (f.heatmap) {
    drawHeatmap($('heatmap'), f.heatmap, f.angleBins, f.rangeBins);
    state.sector?.draw(f.heatmap);
  }
  $('frame-label').textContent = `(frame ${f.index})`;
  const rows = (f.matches ?? []).map((m, k) => {
    const tr = document.createElement('tr');
    for (const v of [k + 1, `${m.sequence} #${m.frame}`, `${m.x_m.toFixed(1)}, ${m.y_m.toFixed(1)}`, m.distance.toFixed(4)]) {
      const td = document.createElement('td');
      td.textContent = v;
      tr.append(td);
    }
    return tr;
  });
  $('matches').replaceChildren(...rows);
  state.current = f.pose ?? null;
  redrawTrajectory(f.matches?.[0] ?? null);
}

// ------------------------------------------------------------------------------------------
// Turntable stitching: every shown frame goes to one stitcher (in order), the panorama is
// drawn as it grows, and each completed cycle's panorama is kept with its descriptor.

function stitchFrame(frame) {
  if (!$('stitch').checked || !frame.heatmap) return Promise.resolve();
  const next = state.stitchQueue.then(async () => {
    state.stitcher ??= await state.client.createStitcher({}, { describe: true });
    const r = await state.client.stitch(state.stitcher, frame, state.turntableAngle, { partial: true });
    const p = r.done ?? r.partial;
    if (p) {
      $('panorama-figure').hidden = false;
      drawHeatmap($('panorama'), p.values, p.rows, p.rangeBins);
    }
    if (r.done) {
      state.panoramas.push({ frames: r.done.frames, spanDeg: r.done.spanDeg, middleFrame: r.done.middleFrame, descriptorDim: r.done.descriptor?.length ?? 0 });
      $('panorama-caption').textContent = `panorama ${state.panoramas.length}: frames ${r.done.firstFrame}–${r.done.firstFrame + r.done.frames - 1}, ${r.done.frames} frames over ${r.done.spanDeg.toFixed(0)}° (RP-HC), ${r.done.descriptor?.length ?? 0}-d descriptor`;
      log(`turntable cycle stitched: ${r.done.frames} frames over ${r.done.spanDeg.toFixed(0)}°`, 'ok');
    } else if (r.partial) {
      $('panorama-caption').textContent = `cycle under way: ${r.cycleFrames} frames so far`;
    }
  });
  // A refused frame (wrong size for stitching, say) is logged; the queue goes on.
  state.stitchQueue = next.catch((e) => fail(e));
  return state.stitchQueue;
}

async function resetStitcher() {
  await state.stitchQueue;
  if (state.stitcher) await state.client.free(state.stitcher).catch(() => {});
  state.stitcher = null;
}

function redrawTrajectory(match = null) {
  const places = state.places.map((p) => ({ ...p, label: state.namedPlaces.some((n) => n.place.sequence === p.sequence) ? p.sequence : null }));
  drawTrajectory($('trajectory'), { places, query: state.query, match, current: state.current });
}

// ------------------------------------------------------------------------------------------
// Files

async function buildMap() {
  const cfg = $('cfg-file').files[0];
  const capture = $('capture-file').files[0];
  if (!capture || (!cfg && !state.config)) throw new Error('choose a radar config and a capture first');
  if (cfg) await setConfig(await bytesOf(cfg), cfg.name);
  const poses = await posesOf($('poses-file'));
  const builder = await state.client.createMapBuilder(state.encoder);
  const sequence = capture.name.replace(/\.[^.]*$/, '');
  let added = 0;
  state.query = [];
  // The plot shows the map growing as frames are added; the finished map replaces this list.
  state.places = [];
  await runCapture(capture, {
    onFrame: async (f) => {
      const pose = poses ? poses.get(f.index) : { x_m: f.index, y_m: 0, yaw_deg: 0 };
      show(f);
      if (!pose) return; // a frame without a pose is not a place
      const place = { x_m: pose.x_m, y_m: pose.y_m, yaw_deg: pose.yaw_deg ?? 0, frame: f.index, sequence };
      await state.client.addToMap(builder, f.descriptor, place);
      state.places.push(place);
      added++;
    },
  });
  if (added === 0) throw new Error('no frame had a pose: nothing to map');
  await setMap(await state.client.finishMap(builder, 'exact'));
  log(`map built from ${capture.name}: ${added} places${poses ? '' : ' (no poses: frame k placed at x = k m)'}`, 'ok');
}

async function queryCapture(file, posesInput) {
  if (!state.map) throw new Error('load or build a map first');
  if (!file) throw new Error('choose a capture to match');
  const poses = posesInput ? await posesOf(posesInput) : null;
  state.query = [];
  const results = [];
  await runCapture(file, {
    map: state.map,
    onFrame: async (f) => {
      f.pose = poses?.get(f.index) ?? null;
      if (f.pose) state.query.push(f.pose);
      results.push({ index: f.index, matches: f.matches });
      show(f);
      await stitchFrame(f);
    },
  });
  await resetStitcher();
  state.lastQuery = results;
  log(`${file.name}: ${results.length} frames matched; best: ${results.map((r) => r.matches[0] ? `${r.matches[0].sequence}#${r.matches[0].frame}` : '–').join(' ')}`, 'ok');
  return results;
}

async function loadSample() {
  await setConfig(await fetchBytes('sample/sample.cfg'), 'sample.cfg');
  await setMap(await state.client.loadMap(await fetchBytes('sample/sample.map')));
  const capture = new File([await fetchBytes('sample/sample.bin')], 'sample.bin');
  log('sample loaded: a 3-place map and a capture of the same 3 places; matching it…');
  return queryCapture(capture, null);
}

// ------------------------------------------------------------------------------------------
// Web Serial

async function configureRadar() {
  if (!state.config) throw new Error('choose the radar config (.cfg) first: it is what gets sent');
  const port = await serial.requestPort();
  log('CLI port: sending the config…');
  try {
    await serial.sendConfig(port, state.cfgText, { onLine: (line, answer) => log(`> ${line}  ${answer}`) });
    log('radar configured (every line answered Done)', 'ok');
  } finally {
    await serial.closePort(port);
  }
}

async function streamRadar() {
  if (!state.config) throw new Error('choose the radar config (.cfg) first: frames are decoded with it');
  const port = await serial.requestPort();
  await serial.openStream(port, serial.DATA_BAUD);
  let pipeline;
  try {
    pipeline = await state.client.createPipeline(state.config, state.encoder, { input: 'uart', heatmaps: true, topK: 5, timings: true });
    watchAxes(pipeline);
    if (state.map) await state.client.attachMap(pipeline, state.map);
  } catch (e) {
    // Never leave a port open behind an error: the next try would find it "already open".
    await serial.closePort(port);
    throw e;
  }
  resetStats();
  const live = { port, pipeline, lastFrame: null };
  live.pump = serial.pump(port, async (bytes) => {
    const t0 = performance.now();
    const frames = await state.client.push(pipeline, bytes, { transfer: true });
    if (frames.length) noteFrames(frames, performance.now() - t0);
    for (const f of frames) {
      live.lastFrame = f;
      show(f);
      await stitchFrame(f);
    }
    showCounters(await state.client.counters(pipeline));
  });
  live.pump.done.catch((e) => fail(e)).finally(() => { if (state.live === live) disconnect(); });
  state.live = live;
  $('disconnect').disabled = false;
  $('save-place').disabled = false;
  log('data port open at 921600 baud: waiting for frames', 'ok');
}

async function connectTurntable() {
  const port = await serial.requestPort({ ti: false });
  await serial.openStream(port, serial.TURNTABLE_BAUD);
  const decoder = await state.client.createTurntableDecoder(true).catch(async (e) => {
    await serial.closePort(port);
    throw e;
  });
  const table = { port, decoder };
  table.pump = serial.pump(port, async (bytes) => {
    const samples = await state.client.pushStream(decoder, bytes);
    const last = samples.at(-1);
    if (last) {
      $('turntable').textContent = `turntable: ${last.angle_deg.toFixed(1)}° at ${last.time_s.toFixed(2)} s`;
      state.turntableAngle = last.angle_deg;
    }
  });
  table.pump.done.catch((e) => fail(e));
  state.turntable = table;
  $('disconnect').disabled = false;
  log('turntable connected', 'ok');
}

async function disconnect() {
  const { live, turntable } = state;
  state.live = null;
  state.turntable = null;
  for (const link of [live, turntable]) {
    if (!link) continue;
    await link.pump.stop();
    await serial.closePort(link.port);
  }
  if (live) {
    // The decoder holds the last frame until it sees the next one begin; flush it.
    const flushed = await state.client.finish(live.pipeline).catch(fail) ?? [];
    if (flushed.length) noteFrames(flushed, 0);
    for (const f of flushed) {
      live.lastFrame = f;
      show(f);
    }
    showCounters(await state.client.counters(live.pipeline).catch(() => ({})));
    await state.client.free(live.pipeline).catch(() => {});
  }
  if (turntable) await state.client.free(turntable.decoder).catch(() => {});
  state.turntableAngle = undefined;
  await resetStitcher();
  $('disconnect').disabled = true;
  $('save-place').disabled = true;
  log('disconnected');
}

/** Add the latest live frame to the map as a place with the user's name. */
async function savePlace() {
  const f = state.live?.lastFrame;
  if (!f?.descriptor) throw new Error('no live frame yet');
  const name = $('place-name').value.trim() || `place ${state.namedPlaces.length + 1}`;
  // Named places have no odometry: they are laid out on a line, 2 m apart, for the plot.
  const k = state.namedPlaces.length;
  state.namedPlaces.push({ descriptor: f.descriptor, place: { x_m: 2 * k, y_m: 0, yaw_deg: 0, frame: f.index, sequence: name } });
  if (state.baseMap === null) state.baseMap = state.map ? await state.client.saveMap(state.map) : false;
  const base = state.baseMap ? await state.client.loadMap(state.baseMap) : null;
  const builder = await state.client.createMapBuilder(state.encoder, base);
  for (const p of state.namedPlaces) await state.client.addToMap(builder, p.descriptor, p.place);
  await setMap(await state.client.finishMap(builder, 'exact'));
  if (base) await state.client.free(base);
  await state.client.attachMap(state.live.pipeline, state.map);
  log(`saved frame ${f.index} as "${name}"`, 'ok');
}

async function downloadMap() {
  const bytes = await state.client.saveMap(state.map);
  const url = URL.createObjectURL(new Blob([bytes], { type: 'application/octet-stream' }));
  const a = Object.assign(document.createElement('a'), { href: url, download: 'mmplace.map' });
  a.click();
  setTimeout(() => URL.revokeObjectURL(url), 1000);
}

// ------------------------------------------------------------------------------------------

function showStatus() {
  const { info, encoder } = state;
  $('status').textContent = `mmplace ${info.version} · ${info.relaxedSimd ? 'relaxed-SIMD' : 'SIMD128'} build · encoder ${encoder.label} (${encoder.descriptorDim}-d)`;
}

async function start() {
  $('serial-support').textContent = serial.hasWebSerial()
    ? 'Web Serial: available'
    : 'Web Serial: not in this browser (use Chrome or Edge on a desktop, from localhost or https); files still work';
  for (const id of ['connect-cli', 'connect-data', 'connect-turntable']) $(id).disabled = !serial.hasWebSerial();
  state.client = await MmplaceClient.create({ workerUrl: new URL('./pkg/worker.js', import.meta.url) });
  state.client.onrestart = (m) => log(`the module crashed and was restarted (${m}); reload your files`, 'error');
  state.info = await state.client.ready();
  state.encoder = await state.client.loadEncoder();
  showStatus();
  $('build-map').onclick = () => job(buildMap);
  $('sample').onclick = () => job(loadSample);
  $('map-file').onchange = () => job(async () => {
    const f = $('map-file').files[0];
    if (f) await setMap(await state.client.loadMap(await bytesOf(f)));
  });
  $('model-file').onchange = () => job(async () => {
    const f = $('model-file').files[0];
    if (!f) return;
    const encoder = await state.client.loadEncoder(await bytesOf(f), f.name);
    await state.client.free(state.encoder);
    state.encoder = encoder;
    showStatus();
    log(`encoder ${encoder.label}: ${encoder.descriptorDim}-d descriptors; maps made with another encoder are refused`, 'ok');
  });
  $('cfg-file').onchange = () => job(async () => {
    const f = $('cfg-file').files[0];
    if (f) await setConfig(await bytesOf(f), f.name);
  });
  $('query-run').onclick = () => job(() => queryCapture($('query-file').files[0], $('query-poses')));
  $('download-map').onclick = () => downloadMap().catch(fail);
  $('connect-cli').onclick = () => job(configureRadar);
  $('connect-data').onclick = () => job(streamRadar);
  $('connect-turntable').onclick = () => job(connectTurntable);
  $('disconnect').onclick = () => disconnect().catch(fail);
  $('save-place').onclick = () => job(savePlace);
  // Release the ports when the page goes away, or the next visit finds them "already open".
  window.addEventListener('pagehide', () => { disconnect().catch(() => {}); });
  redrawTrajectory();
  state.ready = true;
  log('ready');
}

start().catch((e) => {
  $('status').textContent = `could not start: ${e.message}`;
  $('status').className = 'error';
  fail(e);
});
