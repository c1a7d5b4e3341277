/** An error from mmplace. `kind`: "config", "capture", "heatmap", "model", "index", "odometry",
 * "encoder-mismatch", "io", "finished", "no-encoder", "options", "internal", and from the client
 * "crashed" (the module trapped; the worker was replaced), "stale-handle", "closed". */
export class MmplaceError extends Error {
  readonly kind: string;
  constructor(kind: string, message: string);
}

/** An object living in the worker. */
export interface Handle { readonly handle: number }
export interface ConfigHandle extends Handle { config: Record<string, unknown>; notes: string[]; frameBytes: number }
export interface EncoderHandle extends Handle { label: string; descriptorDim: number; identity: string }
export interface PipelineHandle extends Handle {
  axes: { range_m: number[]; azimuth_sin: number[] };
  heatmapOptions: Record<string, unknown>;
}
export interface MapHandle extends Handle { length: number; dim: number; isCompact: boolean; encoderLabel: string | null }

export interface Pose { x_m: number; y_m: number; yaw_deg?: number }
export interface Place extends Pose { frame: number; sequence: string }
export interface PlaceMatch extends Place { entry: number; distance: number; yaw_deg: number }
export interface Prior { x_m: number; y_m: number; radius_m: number }

export interface PipelineOptions {
  input?: 'capture' | 'uart' | 'udp';
  heatmap?: Record<string, unknown>;
  gaps?: 'zero-fill' | 'drop';
  firstFrame?: number;
  topK?: number;
  prior?: Prior;
  heatmaps?: boolean;
  /** Time each frame's stages (`Frame.timings`, from performance.now()). */
  timings?: boolean;
}

export interface Frame {
  index: number;
  angleBins: number;
  rangeBins: number;
  heatmap: Float32Array | null;
  descriptor: Float32Array | null;
  matches: PlaceMatch[];
  /** With `timings: true`: milliseconds per stage. */
  timings?: { heatmap_ms: number; encoder_ms: number; match_ms: number };
}

export interface TurntableSample { time_s: number; angle_deg: number }
export interface StitchOptions { method?: 'relative' | 'fixed'; blend?: 'max' | 'mean'; fixedStepDeg?: number }
/** A rotation cycle's frames stitched into one heatmap over 360° (rows uniform in azimuth,
 * row 0 at +180°, counter-clockwise from the vehicle's forward direction). */
export interface Panorama {
  rows: number; rangeBins: number; values: Float32Array; rowAzimuthsDeg: number[];
  method: 'relative' | 'fixed'; blend: 'max' | 'mean'; direction: 1 | -1;
  frames: number; spanDeg: number; firstFrame: number; middleFrame: number;
  azimuthsDeg: number[]; rangeShifts: number[]; steps: unknown[];
  /** With an encoder: the panorama's descriptor; else null. */
  descriptor: Float32Array | null;
}
export interface StitchResult { done: Panorama | null; partial: Panorama | null; cycleFrames: number; counters: Record<string, number> }
export interface UartFrameInfo {
  header: {
    version: number; total_len: number; platform: number; frame_number: number;
    time_cpu_cycles: number; detected_objects: number; tlvs: number; subframe: number | null;
  };
  tlvTypes: number[];
  points: { x_m: number; y_m: number; z_m: number; doppler: number }[] | null;
}

export class MmplaceClient {
  constructor(options?: { workerUrl?: string | URL; wasmUrl?: string | URL });
  static create(options?: { workerUrl?: string | URL; wasmUrl?: string | URL }): Promise<MmplaceClient>;
  restarts: number;
  onrestart: ((message: string) => void) | null;
  ready(): Promise<{ version: string; relaxedSimd?: boolean; testHooks: boolean }>;
  call(op: string, args?: Record<string, unknown>, transfer?: Transferable[]): Promise<unknown>;
  close(): void;
  loadConfig(bytes: Uint8Array, fileName?: string, overrides?: { iqOrder?: 'i-first' | 'q-first'; lanes?: 2 | 4 }): Promise<ConfigHandle>;
  loadEncoder(onnx?: Uint8Array, label?: string): Promise<EncoderHandle>;
  createPipeline(config: ConfigHandle, encoder?: EncoderHandle | null, options?: PipelineOptions): Promise<PipelineHandle>;
  /** `transfer: true` moves `bytes` into the worker instead of copying them (then unusable here). */
  push(pipeline: PipelineHandle, bytes: Uint8Array, options?: { transfer?: boolean }): Promise<Frame[]>;
  finish(pipeline: PipelineHandle): Promise<Frame[]>;
  counters(obj: Handle): Promise<Record<string, number | null>>;
  attachMap(pipeline: PipelineHandle, map: MapHandle): Promise<null>;
  createMapBuilder(encoder: EncoderHandle, extend?: MapHandle): Promise<Handle>;
  addToMap(builder: Handle, descriptor: Float32Array, place: Place): Promise<null>;
  finishMap(builder: Handle, kind?: 'exact' | { compact: number }): Promise<MapHandle>;
  loadMap(bytes: Uint8Array): Promise<MapHandle>;
  saveMap(map: MapHandle): Promise<Uint8Array>;
  query(map: MapHandle, encoder: EncoderHandle, descriptor: Float32Array, k?: number, prior?: Prior): Promise<PlaceMatch[]>;
  createUartDecoder(): Promise<Handle>;
  createTurntableDecoder(joining?: boolean): Promise<Handle>;
  createStitcher(options?: StitchOptions, opts?: { describe?: boolean }): Promise<Handle>;
  stitch(stitcher: Handle, frame: Frame, turntableDeg?: number, opts?: { partial?: boolean }): Promise<StitchResult>;
  finishStitch(stitcher: Handle): Promise<Panorama | null>;
  pushStream(decoder: Handle, bytes: Uint8Array): Promise<UartFrameInfo[] | TurntableSample[]>;
  finishStream(decoder: Handle): Promise<UartFrameInfo[] | TurntableSample[]>;
  mapPlaces(map: MapHandle): Promise<Place[]>;
  /** An odometry file's poses (`name t x y yaw_deg` lines), in frame order. */
  parseOdometry(text: string): Promise<(Pose & { frame: number; yaw_deg: number })[]>;
  free(obj: Handle): Promise<null>;
}
