// A small client for pkg/worker.js: the mmplace module runs in a Web Worker, calls are promises,
// errors are MmplaceError with a `kind`, and a worker whose instance trapped is replaced by a
// fresh one (objects made in the old one are gone: calls on them fail with kind "stale-handle").

/** An error from mmplace: `kind` says what went wrong (see the package README). */
export class MmplaceError extends Error {
  constructor(kind, message) {
    super(message);
    this.name = 'MmplaceError';
    this.kind = kind;
  }
}

export class MmplaceClient {
  #workerUrl; #wasmUrl; #worker = null; #pending = new Map(); #nextId = 1; #ready = null;
  // A worker is replaced after a trap only if it had started: one that cannot even load (a
  // missing file, a module this browser refuses) would fail again, forever.
  #started = false;
  /** Times the worker was replaced after a trap. */
  restarts = 0;
  /** Called with the trap's message after each restart. */
  onrestart = null;

  constructor({ workerUrl, wasmUrl } = {}) {
    this.#workerUrl = workerUrl ?? new URL('./worker.js', import.meta.url);
    this.#wasmUrl = wasmUrl;
  }

  /** A client with its worker started and the module instantiated. */
  static async create(options) {
    const client = new MmplaceClient(options);
    await client.ready();
    return client;
  }

  /** Resolves with `{ version, relaxedSimd, testHooks }` once the module is instantiated (`relaxedSimd`:
   * which build the worker loaded; undefined when a `wasm` URL was given). */
  ready() {
    if (!this.#ready) this.#ready = this.#start();
    return this.#ready;
  }

  #start() {
    const worker = new Worker(this.#workerUrl, { type: 'module' });
    this.#worker = worker;
    this.#started = false;
    worker.onmessage = ({ data }) => {
      if (data.crashed) return this.#crashed(worker, data.message);
      // A trap answers its call with kind "crashed": replace the worker before anything else
      // is sent to it (the call itself is rejected with the rest).
      if (!data.ok && data.error.kind === 'crashed') return this.#crashed(worker, data.error.message);
      const call = this.#pending.get(data.id);
      if (!call) return;
      this.#pending.delete(data.id);
      if (data.ok) call.resolve(data.result);
      else call.reject(new MmplaceError(data.error.kind, data.error.message));
    };
    worker.onerror = (event) => {
      event.preventDefault?.();
      this.#crashed(worker, event.message ?? 'the worker failed');
    };
    const wasm = this.#wasmUrl === undefined ? undefined : String(this.#wasmUrl);
    const ready = this.#post('init', { wasm, handleBase: 1 + this.restarts * 1e9 }, []).then(
      (info) => {
        if (worker === this.#worker) this.#started = true;
        return info;
      },
      (e) => {
        // The module could not start in this worker: stop it and say why on every call.
        if (worker === this.#worker) worker.terminate();
        throw e;
      },
    );
    ready.catch(() => {});
    return ready;
  }

  #crashed(worker, message) {
    if (worker !== this.#worker) return;
    worker.terminate();
    const started = this.#started;
    const why = started ? `the module trapped: ${message}` : `the module could not start: ${message}`;
    for (const call of this.#pending.values()) call.reject(new MmplaceError('crashed', why));
    this.#pending.clear();
    if (!started) {
      this.#ready = Promise.reject(new MmplaceError('crashed', why));
      this.#ready.catch(() => {});
      return;
    }
    this.restarts += 1;
    this.#ready = this.#start();
    this.onrestart?.(message);
  }

  #post(op, args, transfer) {
    const id = this.#nextId++;
    return new Promise((resolve, reject) => {
      if (!this.#worker) {
        reject(new MmplaceError('closed', 'the client was closed'));
        return;
      }
      this.#pending.set(id, { resolve, reject });
      try {
        this.#worker.postMessage({ id, op, args }, transfer);
      } catch (e) {
        // Arguments that cannot be cloned (a function, say) never reach the worker.
        this.#pending.delete(id);
        reject(new MmplaceError('options', `${op}: ${e?.message ?? e}`));
      }
    });
  }

  /** Run one worker operation (see worker.js for the list); `transfer` moves buffers. */
  async call(op, args = {}, transfer = []) {
    await this.ready();
    return this.#post(op, args, transfer);
  }

  /** Stop the worker; pending calls fail with kind "closed". */
  close() {
    this.#worker?.terminate();
    for (const call of this.#pending.values()) call.reject(new MmplaceError('closed', 'the client was closed'));
    this.#pending.clear();
    this.#worker = null;
    this.#ready = Promise.reject(new MmplaceError('closed', 'the client was closed'));
    this.#ready.catch(() => {});
  }

  loadConfig(bytes, fileName, overrides) { return this.call('loadConfig', { bytes, fileName, overrides }); }
  loadEncoder(onnx, label) { return this.call('loadEncoder', { onnx, label }); }
  createPipeline(config, encoder, options) {
    return this.call('createPipeline', { config: config.handle, encoder: encoder?.handle, options });
  }
  /** `transfer: true` moves `bytes` into the worker instead of copying them (they are then
   * unusable here): worth it for megabytes of IF samples. */
  push(pipeline, bytes, { transfer = false } = {}) {
    return this.call('push', { pipeline: pipeline.handle, bytes }, transfer ? [bytes.buffer] : []);
  }
  finish(pipeline) { return this.call('finish', { pipeline: pipeline.handle }); }
  counters(obj) { return this.call('counters', { handle: obj.handle }); }
  attachMap(pipeline, map) { return this.call('attachMap', { pipeline: pipeline.handle, map: map.handle }); }
  createMapBuilder(encoder, extend) { return this.call('createMapBuilder', { encoder: encoder.handle, extend: extend?.handle }); }
  addToMap(builder, descriptor, place) { return this.call('addToMap', { builder: builder.handle, descriptor, place }); }
  finishMap(builder, kind) { return this.call('finishMap', { builder: builder.handle, kind }); }
  loadMap(bytes) { return this.call('loadMap', { bytes }); }
  saveMap(map) { return this.call('saveMap', { map: map.handle }); }
  query(map, encoder, descriptor, k = 5, prior) {
    return this.call('query', { map: map.handle, encoder: encoder.handle, descriptor, k, prior });
  }
  /** A turntable stitcher (`options`: `{ method, blend, fixedStepDeg }`); `describe` gives each
   * panorama a descriptor from the shipped encoder run over the panorama. */
  createStitcher(options, { describe = true } = {}) { return this.call('createStitcher', { options, describe }); }
  /** Push a pipeline frame (`{ heatmap, angleBins, rangeBins }`) and the turntable's angle (or
   * undefined): `{ done, partial, cycleFrames, counters }`, `done` the panorama a completed cycle
   * gives, `partial` the cycle so far (with `partial: true`). */
  stitch(stitcher, frame, turntableDeg, { partial = false } = {}) {
    return this.call('stitch', { handle: stitcher.handle, heatmap: frame.heatmap, angleBins: frame.angleBins, rangeBins: frame.rangeBins, turntableDeg, partial });
  }
  finishStitch(stitcher) { return this.call('finishStitch', { handle: stitcher.handle }); }
  createUartDecoder() { return this.call('createUartDecoder'); }
  createTurntableDecoder(joining = false) { return this.call('createTurntableDecoder', { joining }); }
  pushStream(decoder, bytes) { return this.call('pushStream', { handle: decoder.handle, bytes }); }
  finishStream(decoder) { return this.call('finishStream', { handle: decoder.handle }); }
  mapPlaces(map) { return this.call('mapPlaces', { map: map.handle }); }
  parseOdometry(text) { return this.call('parseOdometry', { text }); }
  free(obj) { return this.call('free', { handle: obj.handle }); }
}
