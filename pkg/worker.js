// The mmplace module inside a Web Worker; pkg/client.js is its other half. Wasm objects cannot
// cross postMessage, so the worker keeps them under numeric handles. A trap (a panic, or memory
// exhausted) leaves the instance unusable: the worker says so and closes, and the client starts a
// fresh one.
import init, * as mm from './mmplace.js';

const objects = new Map();
let nextHandle = 1;
let dead = false;

function fail(kind, message) {
  const e = new Error(message);
  e.name = 'MmplaceError';
  e.kind = kind;
  return e;
}
const keep = (obj) => { const h = nextHandle++; objects.set(h, obj); return h; };
function get(handle) {
  const obj = objects.get(handle);
  if (obj === undefined) throw fail('stale-handle', `no object ${handle} in this worker (freed, or made before a restart)`);
  return obj;
}
const buffers = (frames) => frames.flatMap((f) => [f.heatmap?.buffer, f.descriptor?.buffer].filter(Boolean));

const ops = {
  async init({ wasm, handleBase }) {
    // Handles never repeat across restarts, so a handle from a dead worker is refused.
    nextHandle = handleBase ?? 1;
    await init(wasm === undefined ? undefined : { module_or_path: wasm });
    return { version: mm.version(), relaxedSimd: wasm === undefined ? mm.relaxedSimd : undefined, testHooks: typeof mm.__panicForTests === 'function' };
  },
  loadConfig({ bytes, fileName, overrides }) {
    const c = mm.RadarConfig.load(bytes, fileName, overrides);
    return { handle: keep(c), config: c.toJSON(), notes: c.notes, frameBytes: c.frameBytes };
  },
  loadEncoder({ onnx, label }) {
    const e = onnx ? mm.Encoder.fromOnnx(onnx, label ?? 'model.onnx') : mm.Encoder.shipped();
    return { handle: keep(e), label: e.label, descriptorDim: e.descriptorDim, identity: e.identity };
  },
  createPipeline({ config, encoder, options }) {
    const p = encoder === undefined || encoder === null
      ? mm.Pipeline.heatmapsOnly(get(config), options)
      : new mm.Pipeline(get(config), get(encoder), options);
    return { handle: keep(p), axes: p.axes(), heatmapOptions: p.heatmapOptions() };
  },
  push({ pipeline, bytes }) { return get(pipeline).push(bytes); },
  finish({ pipeline }) { return get(pipeline).finish(); },
  counters({ handle }) { return get(handle).counters(); },
  attachMap({ pipeline, map }) { get(pipeline).attachMap(get(map)); return null; },
  createMapBuilder({ encoder, extend }) {
    const b = extend ? mm.MapBuilder.extend(get(extend), get(encoder)) : new mm.MapBuilder(get(encoder));
    return { handle: keep(b) };
  },
  addToMap({ builder, descriptor, place }) { get(builder).add(descriptor, place); return null; },
  finishMap({ builder, kind }) { return mapInfo(get(builder).finish(kind)); },
  loadMap({ bytes }) { return mapInfo(mm.MapIndex.fromBytes(bytes)); },
  saveMap({ map }) { return get(map).toBytes(); },
  mapPlaces({ map }) { return get(map).places(); },
  parseOdometry({ text }) { return mm.parseOdometry(text); },
  query({ map, encoder, descriptor, k, prior }) {
    // A matcher holds a copy of the map: free it now rather than when the GC gets to it.
    const matcher = new mm.Matcher(get(map), get(encoder));
    try {
      return matcher.query(descriptor, k, prior);
    } finally {
      matcher.free();
    }
  },
  createStitcher({ options, describe }) {
    return { handle: keep(describe ? mm.Stitcher.withShippedEncoder(options) : new mm.Stitcher(options)) };
  },
  stitch({ handle, heatmap, angleBins, rangeBins, turntableDeg, partial }) {
    const st = get(handle);
    const done = st.push(heatmap, angleBins, rangeBins, turntableDeg ?? undefined) ?? null;
    return { done, partial: partial && !done ? st.partial() ?? null : null, cycleFrames: st.cycleFrames, counters: st.counters() };
  },
  finishStitch({ handle }) { return get(handle).finish() ?? null; },
  createUartDecoder() { return { handle: keep(new mm.UartDecoder()) }; },
  createTurntableDecoder({ joining }) { return { handle: keep(new mm.TurntableDecoder(!!joining)) }; },
  pushStream({ handle, bytes }) { return get(handle).push(bytes); },
  finishStream({ handle }) { return get(handle).finish(); },
  free({ handle }) { objects.get(handle)?.free(); objects.delete(handle); return null; },
  panicForTests() {
    if (typeof mm.__panicForTests !== 'function') throw fail('options', 'this build has no test hooks');
    mm.__panicForTests();
  },
};

function mapInfo(m) {
  return { handle: keep(m), length: m.length, dim: m.dim, isCompact: m.isCompact, encoderLabel: m.encoderLabel ?? null };
}

self.onmessage = async ({ data: { id, op, args } }) => {
  if (dead) return;
  try {
    const fn = ops[op];
    if (!fn) throw fail('options', `unknown operation ${op}`);
    const result = await fn(args ?? {});
    const transfer = Array.isArray(result) && result.length && result[0]?.heatmap !== undefined ? buffers(result) : [];
    self.postMessage({ id, ok: true, result }, transfer);
  } catch (e) {
    // A RuntimeError is a trap: the instance and every object in it are gone.
    const trap = e instanceof WebAssembly.RuntimeError;
    const kind = trap ? 'crashed' : (e?.kind ?? 'internal');
    self.postMessage({ id, ok: false, error: { name: e?.name ?? 'Error', message: String(e?.message ?? e), kind } });
    if (trap) {
      dead = true;
      self.postMessage({ crashed: true, message: String(e?.message ?? e) });
      self.close();
    }
  }
};
