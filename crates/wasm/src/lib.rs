//! The mmplace browser package: wasm-bindgen bindings over the [`mmplace`] facade, and nothing
//! more. Every decision (formats, checks, numbers) is the facade's; this crate only converts:
//! bulk data as typed arrays (one copy, no per-element work), option and result objects with
//! serde-wasm-bindgen, and every [`mmplace::Error`] as a JavaScript exception carrying `kind`.
//!
//! Built into `pkg/` by `scripts/build-wasm.sh`; `pkg/README.md` shows the JavaScript side and
//! `pkg/client.js` the Web Worker client that survives a trap.

mod convert;

use convert::{JsResult, from_js, js_error, to_js};
use js_sys::{Array, Float32Array, Object, Reflect, Uint8Array};
use mmplace::{
    ConfigFormat, ConfigOverrides, FrameOutput, GapPolicy, HeatmapOptions, IndexKind, InputFormat, PipelineOptions,
    Place, Pose, PosePrior,
};
use serde::Deserialize;
use wasm_bindgen::prelude::*;

/// Panics print their message to the console (the instance is unusable after one anyway; the
/// Worker client starts a fresh one).
#[wasm_bindgen(start)]
pub fn start() {
    console_error_panic_hook::set_once();
}

/// The package version (the workspace's).
#[wasm_bindgen]
pub fn version() -> String {
    env!("CARGO_PKG_VERSION").to_string()
}

/// The poses of an odometry file (`name t x y yaw_deg` per line, the frame number read from the
/// name; blank lines and `#` comments skipped), in frame order: `[{ frame, x_m, y_m, yaw_deg }]`.
/// A bad line is an `odometry` error that names it.
#[wasm_bindgen(js_name = parseOdometry)]
pub fn parse_odometry(text: &str) -> JsResult<JsValue> {
    #[derive(serde::Serialize)]
    struct FramePose {
        frame: usize,
        x_m: f64,
        y_m: f64,
        yaw_deg: f64,
    }
    let poses = mmplace::parse_odometry(text).map_err(|e| convert::error(&mmplace::Error::from(e)))?;
    let list: Vec<FramePose> =
        poses.into_iter().map(|(frame, p)| FramePose { frame, x_m: p.x_m, y_m: p.y_m, yaw_deg: p.yaw_deg }).collect();
    to_js(&list)
}

// ---------------------------------------------------------------------------------------------
// Radar configuration

/// `{ iqOrder?: "i-first" | "q-first", lanes?: 2 | 4 }`
#[derive(Deserialize, Default)]
#[serde(rename_all = "camelCase", deny_unknown_fields, default)]
struct OverridesJs {
    iq_order: Option<mmplace::IqOrder>,
    lanes: Option<u8>,
}

/// A radar configuration read from a TI `.cfg` (any encoding editors save) or its JSON form.
#[wasm_bindgen]
pub struct RadarConfig {
    inner: mmplace::RadarConfig,
    notes: Vec<String>,
}

#[wasm_bindgen]
impl RadarConfig {
    /// Read `bytes` (a `.cfg`, or JSON when `fileName` ends in `.json`), with optional
    /// overrides `{ iqOrder, lanes }`. Throws `kind: "config"` naming the line and field.
    pub fn load(bytes: &[u8], file_name: Option<String>, overrides: JsValue) -> JsResult<RadarConfig> {
        let format = file_name.as_deref().map_or(ConfigFormat::TiCfg, ConfigFormat::from_file_name);
        let o: OverridesJs = from_js(overrides, "overrides")?;
        let lanes = match o.lanes {
            None => None,
            Some(2) => Some(mmplace::LvdsLanes::Two),
            Some(4) => Some(mmplace::LvdsLanes::Four),
            Some(n) => return Err(js_error("options", &format!("overrides.lanes is {n}; a DCA1000 uses 2 or 4"))),
        };
        let loaded = mmplace::load_radar_config(bytes, format, ConfigOverrides { iq_order: o.iq_order, lanes })
            .map_err(|e| convert::error(&mmplace::Error::from(e)))?;
        Ok(RadarConfig { inner: loaded.config, notes: loaded.notes })
    }

    /// What the reader assumed or decoded (encoding, repeated commands, lane layout…).
    #[wasm_bindgen(getter)]
    pub fn notes(&self) -> Vec<String> {
        self.notes.clone()
    }

    /// Bytes of one raw frame in a DCA1000 capture.
    #[wasm_bindgen(getter, js_name = frameBytes)]
    pub fn frame_bytes(&self) -> usize {
        self.inner.frame_bytes()
    }

    /// The configuration as a plain object (the JSON form's fields).
    #[wasm_bindgen(js_name = toJSON)]
    pub fn to_json(&self) -> JsResult<JsValue> {
        to_js(&self.inner)
    }

    /// The JSON form, as text (what `mmplace radar-config --json` writes).
    #[wasm_bindgen(js_name = toJsonText)]
    pub fn to_json_text(&self) -> String {
        self.inner.to_json()
    }
}

// ---------------------------------------------------------------------------------------------
// Encoder

/// A spatial encoder: the shipped default, or an ONNX model's bytes.
#[wasm_bindgen]
pub struct Encoder {
    inner: mmplace::Encoder,
    label: String,
}

#[wasm_bindgen]
impl Encoder {
    /// The shipped default encoder (built into the module).
    pub fn shipped() -> JsResult<Encoder> {
        let inner = mmplace::default_model().map_err(|e| convert::error(&e))?;
        Ok(Encoder { inner, label: mmplace::DEFAULT_MODEL_LABEL.to_string() })
    }

    /// An encoder from ONNX bytes, `label` naming it in messages and maps (its file name, say).
    /// Throws `kind: "model"` when the file is not an encoder mmplace can run.
    #[wasm_bindgen(js_name = fromOnnx)]
    pub fn from_onnx(bytes: &[u8], label: String) -> JsResult<Encoder> {
        let inner = mmplace::Encoder::from_onnx_bytes(bytes).map_err(|e| convert::error(&e.into()))?;
        Ok(Encoder { inner, label })
    }

    /// The label.
    #[wasm_bindgen(getter)]
    pub fn label(&self) -> String {
        self.label.clone()
    }

    /// Descriptor length.
    #[wasm_bindgen(getter, js_name = descriptorDim)]
    pub fn descriptor_dim(&self) -> usize {
        self.inner.contract().descriptor_dim
    }

    /// Input rows (angle bins).
    #[wasm_bindgen(getter, js_name = angleBins)]
    pub fn angle_bins(&self) -> usize {
        self.inner.contract().angle_bins
    }

    /// Input columns (range bins).
    #[wasm_bindgen(getter, js_name = rangeBins)]
    pub fn range_bins(&self) -> usize {
        self.inner.contract().range_bins
    }

    /// The identity maps record: `sha256:… (input transform)`.
    #[wasm_bindgen(getter)]
    pub fn identity(&self) -> String {
        self.inner.identity().to_string()
    }

    /// The descriptor of one prepared model input (`angleBins × rangeBins` values, row-major).
    pub fn embed(&self, input: &[f32]) -> JsResult<Float32Array> {
        let d = self.inner.embed(input).map_err(|e| convert::error(&e.into()))?;
        Ok(Float32Array::from(d.as_slice()))
    }
}

// ---------------------------------------------------------------------------------------------
// Pipeline

/// `{ x_m, y_m, radius_m }`: only match within `radius_m` of this position.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct PriorJs {
    x_m: f64,
    y_m: f64,
    radius_m: f64,
}

impl PriorJs {
    fn to_prior(&self) -> JsResult<PosePrior> {
        if !(self.x_m.is_finite() && self.y_m.is_finite() && self.radius_m.is_finite() && self.radius_m >= 0.0) {
            return Err(js_error("options", "prior: x_m, y_m and radius_m must be finite, radius_m ≥ 0"));
        }
        Ok(PosePrior { pose: Pose { x_m: self.x_m, y_m: self.y_m, yaw_deg: 0.0 }, radius_m: self.radius_m })
    }
}

/// Pipeline options; every field may be left out.
#[derive(Deserialize, Default)]
#[serde(rename_all = "camelCase", deny_unknown_fields, default)]
struct PipelineOptionsJs {
    /// `"capture"` (DCA1000 `adc_data.bin`, default), `"uart"` (TI demo stream), `"udp"` (one
    /// DCA1000 datagram per push).
    input: Option<String>,
    /// Heatmap options over the defaults fitted to the radar (`angle_bins`, `range_bins`, …).
    heatmap: Option<serde_json::Map<String, serde_json::Value>>,
    /// UDP frames that lost packets: `"zero-fill"` (default) or `"drop"`.
    gaps: Option<String>,
    /// Index of the first frame pushed.
    first_frame: u64,
    /// Matches per frame when a map is attached (default 5).
    top_k: Option<usize>,
    /// Only match near here.
    prior: Option<PriorJs>,
    /// Return each frame's heatmap (default true; off saves a copy per frame).
    heatmaps: Option<bool>,
    /// Time each frame's stages with `performance.now()` (`frame.timings`; default false).
    timings: bool,
}

/// `performance.now()` of the window or worker, in milliseconds (0 where there is none).
fn performance_now() -> f64 {
    let global = js_sys::global();
    let Ok(performance) = Reflect::get(&global, &JsValue::from_str("performance")) else { return 0.0 };
    let Ok(now) = Reflect::get(&performance, &JsValue::from_str("now")) else { return 0.0 };
    now.dyn_ref::<js_sys::Function>().and_then(|f| f.call0(&performance).ok()).and_then(|v| v.as_f64()).unwrap_or(0.0)
}

/// The whole chain for one radar: bytes in, per frame a heatmap, a descriptor and matches out.
#[wasm_bindgen]
pub struct Pipeline {
    inner: mmplace::Pipeline,
    heatmaps: bool,
}

#[wasm_bindgen]
impl Pipeline {
    /// A pipeline for `config`, embedding with `encoder`, with optional `options` (see the
    /// package README). Throws `kind: "options"`, `"heatmap"` or `"model"`.
    #[wasm_bindgen(constructor)]
    pub fn new(config: &RadarConfig, encoder: &Encoder, options: JsValue) -> JsResult<Pipeline> {
        Self::build(config, Some(encoder), options)
    }

    /// A pipeline that computes heatmaps only (no encoder, no descriptors).
    #[wasm_bindgen(js_name = heatmapsOnly)]
    pub fn heatmaps_only(config: &RadarConfig, options: JsValue) -> JsResult<Pipeline> {
        Self::build(config, None, options)
    }

    fn build(config: &RadarConfig, encoder: Option<&Encoder>, options: JsValue) -> JsResult<Pipeline> {
        let o: PipelineOptionsJs = from_js(options, "options")?;
        let input = match o.input.as_deref() {
            None | Some("capture") => InputFormat::Capture,
            Some("uart") => InputFormat::Uart,
            Some("udp") => InputFormat::Udp,
            Some(other) => {
                return Err(js_error(
                    "options",
                    &format!("options.input is {other:?}; use \"capture\", \"uart\" or \"udp\""),
                ));
            }
        };
        let gaps = match o.gaps.as_deref() {
            None | Some("zero-fill") => GapPolicy::ZeroFill,
            Some("drop") => GapPolicy::Drop,
            Some(other) => {
                return Err(js_error("options", &format!("options.gaps is {other:?}; use \"zero-fill\" or \"drop\"")));
            }
        };
        let mut heatmap = HeatmapOptions::for_config(&config.inner);
        if let Some(user) = o.heatmap {
            // The user's fields over the defaults fitted to this radar.
            let bad = |e: serde_json::Error| js_error("options", &format!("options.heatmap: {e}"));
            let mut merged = serde_json::to_value(&heatmap).map_err(bad)?;
            if let Some(fields) = merged.as_object_mut() {
                fields.extend(user);
            }
            heatmap = serde_json::from_value(merged).map_err(bad)?;
        }
        let options = PipelineOptions {
            heatmap: Some(heatmap),
            input,
            first_frame: o.first_frame,
            gaps,
            top_k: o.top_k.unwrap_or(5),
            prior: o.prior.as_ref().map(PriorJs::to_prior).transpose()?,
        };
        let embedder = encoder.map(|e| mmplace::Embedder::new(e.inner.clone(), &e.label));
        let mut inner =
            mmplace::Pipeline::new(config.inner.clone(), options, embedder).map_err(|e| convert::error(&e))?;
        if o.timings {
            inner.set_clock(Some(performance_now));
        }
        Ok(Pipeline { inner, heatmaps: o.heatmaps.unwrap_or(true) })
    }

    /// Match every frame against `map` from now on. Throws `kind: "encoder-mismatch"` when
    /// another encoder made the map.
    #[wasm_bindgen(js_name = attachMap)]
    pub fn attach_map(&mut self, map: &MapIndex) -> JsResult<()> {
        self.inner.attach_map(map.inner.clone()).map_err(|e| convert::error(&e))
    }

    /// Push bytes (any chunking; one datagram per call for `"udp"`); returns the frames they
    /// complete: `{ index, angleBins, rangeBins, heatmap: Float32Array, descriptor:
    /// Float32Array | null, matches: [...] }`.
    pub fn push(&mut self, bytes: &[u8]) -> JsResult<Array> {
        collect_frames(self.heatmaps, |sink| self.inner.push(bytes, sink))
    }

    /// End of input: frames still being assembled are returned; a partial one is counted.
    pub fn finish(&mut self) -> JsResult<Array> {
        collect_frames(self.heatmaps, |sink| self.inner.finish(sink))
    }

    /// What the source has seen (frames, skipped bytes, resyncs, gaps…).
    pub fn counters(&self) -> JsResult<JsValue> {
        to_js(self.inner.counters())
    }

    /// The heatmap's axes: `{ range_m: number[], azimuth_sin: number[] }`.
    pub fn axes(&self) -> JsResult<JsValue> {
        to_js(self.inner.plan().axes())
    }

    /// The heatmap options in use (the defaults fitted to the radar, with the user's).
    #[wasm_bindgen(js_name = heatmapOptions)]
    pub fn heatmap_options(&self) -> JsResult<JsValue> {
        to_js(self.inner.plan().options())
    }
}

/// The frames `run` delivers to its sink, as JavaScript objects. A conversion that fails stops
/// the run and is the exception; otherwise the pipeline's own error is.
fn collect_frames(
    heatmaps: bool,
    run: impl FnOnce(&mut dyn FnMut(FrameOutput<'_>) -> Result<(), mmplace::Error>) -> Result<(), mmplace::Error>,
) -> JsResult<Array> {
    let frames = Array::new();
    let mut failed = None;
    let result = run(&mut |out| match frame_to_js(&out, heatmaps) {
        Ok(f) => {
            frames.push(&f);
            Ok(())
        }
        Err(e) => {
            failed = Some(e);
            Err(mmplace::Error::Io("converting a frame for JavaScript".into()))
        }
    });
    match (result, failed) {
        (_, Some(js)) => Err(js),
        (Err(e), None) => Err(convert::error(&e)),
        (Ok(()), None) => Ok(frames),
    }
}

fn frame_to_js(out: &FrameOutput<'_>, heatmaps: bool) -> JsResult<JsValue> {
    let o = Object::new();
    let set = |k: &str, v: &JsValue| Reflect::set(&o, &JsValue::from_str(k), v).map(|_| ());
    set("index", &JsValue::from_f64(out.index as f64))?;
    set("angleBins", &JsValue::from_f64(out.heatmap.angle_bins as f64))?;
    set("rangeBins", &JsValue::from_f64(out.heatmap.range_bins as f64))?;
    let heatmap = if heatmaps { Float32Array::from(out.heatmap.values.as_slice()).into() } else { JsValue::NULL };
    set("heatmap", &heatmap)?;
    let descriptor = out.descriptor.map_or(JsValue::NULL, |d| Float32Array::from(d).into());
    set("descriptor", &descriptor)?;
    set("matches", &to_js(out.matches)?)?;
    if let Some(t) = &out.timings {
        set("timings", &to_js(t)?)?;
    }
    Ok(o.into())
}

// ---------------------------------------------------------------------------------------------
// Maps

/// A place map: descriptors and where they were recorded, in the CLI's file format.
#[wasm_bindgen]
pub struct MapIndex {
    inner: mmplace::MapIndex,
}

#[wasm_bindgen]
impl MapIndex {
    /// A map from the bytes of a map file (made here or by `mmplace map`). Throws
    /// `kind: "index"` saying what is wrong and at which byte.
    #[wasm_bindgen(js_name = fromBytes)]
    pub fn from_bytes(bytes: &[u8]) -> JsResult<MapIndex> {
        let inner = mmplace::MapIndex::from_bytes(bytes).map_err(|e| convert::error(&e.into()))?;
        Ok(MapIndex { inner })
    }

    /// The map file's bytes.
    #[wasm_bindgen(js_name = toBytes)]
    pub fn to_bytes(&self) -> Uint8Array {
        Uint8Array::from(self.inner.to_bytes().as_slice())
    }

    /// Entries.
    #[wasm_bindgen(getter)]
    pub fn length(&self) -> usize {
        self.inner.len()
    }

    /// Descriptor length.
    #[wasm_bindgen(getter)]
    pub fn dim(&self) -> usize {
        self.inner.dim()
    }

    /// Whether descriptors are stored compactly (PCA + 8 bits).
    #[wasm_bindgen(getter, js_name = isCompact)]
    pub fn is_compact(&self) -> bool {
        self.inner.is_compact()
    }

    /// The label of the encoder that made the map, if recorded.
    #[wasm_bindgen(getter, js_name = encoderLabel)]
    pub fn encoder_label(&self) -> Option<String> {
        self.inner.encoder().map(|e| e.label.clone())
    }

    /// Every entry's place: `[{ x_m, y_m, yaw_deg, frame, sequence }]`.
    pub fn places(&self) -> JsResult<JsValue> {
        let places: Vec<PlaceJs> = self.inner.places().iter().map(PlaceJs::from).collect();
        to_js(&places)
    }
}

/// A place as JavaScript sees it: the pose's fields, the frame and the sequence.
#[derive(serde::Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct PlaceJs {
    x_m: f64,
    y_m: f64,
    #[serde(default)]
    yaw_deg: f64,
    frame: u32,
    sequence: String,
}

impl From<&Place> for PlaceJs {
    fn from(p: &Place) -> Self {
        PlaceJs {
            x_m: p.pose.x_m,
            y_m: p.pose.y_m,
            yaw_deg: p.pose.yaw_deg,
            frame: p.frame,
            sequence: p.sequence.clone(),
        }
    }
}

/// Builds a map from descriptors and poses (a new one, or an existing one extended).
#[wasm_bindgen]
pub struct MapBuilder {
    inner: Option<mmplace::MapBuilder>,
}

#[wasm_bindgen]
impl MapBuilder {
    /// A new, empty map for `encoder`'s descriptors.
    #[wasm_bindgen(constructor)]
    pub fn new(encoder: &Encoder) -> JsResult<MapBuilder> {
        let inner = mmplace::MapBuilder::new(&encoder.inner, &encoder.label).map_err(|e| convert::error(&e))?;
        Ok(MapBuilder { inner: Some(inner) })
    }

    /// Extend a copy of `map` (refused with `kind: "encoder-mismatch"` if another encoder
    /// made it).
    pub fn extend(map: &MapIndex, encoder: &Encoder) -> JsResult<MapBuilder> {
        let inner = mmplace::MapBuilder::extend(map.inner.clone(), &encoder.inner, &encoder.label)
            .map_err(|e| convert::error(&e))?;
        Ok(MapBuilder { inner: Some(inner) })
    }

    /// Add one entry: its descriptor and `{ x_m, y_m, yaw_deg?, frame, sequence }`.
    pub fn add(&mut self, descriptor: &[f32], place: JsValue) -> JsResult<()> {
        let p: PlaceJs = convert::from_js_required(place, "place")?;
        let place =
            Place { pose: Pose { x_m: p.x_m, y_m: p.y_m, yaw_deg: p.yaw_deg }, frame: p.frame, sequence: p.sequence };
        self.builder()?.add(descriptor, place).map_err(|e| convert::error(&e))
    }

    /// Entries added so far.
    #[wasm_bindgen(getter)]
    pub fn added(&self) -> usize {
        self.inner.as_ref().map_or(0, mmplace::MapBuilder::added)
    }

    /// The map: `"exact"` (default) or `{ compact: dims }`. The builder is used up.
    pub fn finish(&mut self, kind: JsValue) -> JsResult<MapIndex> {
        let kind = if kind.is_undefined() || kind.is_null() || kind.as_string().as_deref() == Some("exact") {
            IndexKind::Exact
        } else {
            #[derive(Deserialize, Default)]
            #[serde(deny_unknown_fields)]
            struct Compact {
                compact: usize,
            }
            let c: Compact = from_js(kind, "kind (\"exact\" or { compact: dims })")?;
            IndexKind::Compact { dims: c.compact }
        };
        let builder = self.inner.take().ok_or_else(|| js_error("finished", "this map builder was already finished"))?;
        // Compacting can fail (too few entries for the components asked): keep a copy to restore,
        // so the entries are not lost (an exact finish cannot fail).
        let kept = matches!(kind, IndexKind::Compact { .. }).then(|| builder.clone());
        match builder.finish(kind) {
            Ok(inner) => Ok(MapIndex { inner }),
            Err(e) => {
                self.inner = kept;
                Err(convert::error(&e))
            }
        }
    }

    fn builder(&mut self) -> JsResult<&mut mmplace::MapBuilder> {
        self.inner.as_mut().ok_or_else(|| js_error("finished", "this map builder was already finished"))
    }
}

/// Queries a map with descriptors of the encoder that made it.
#[wasm_bindgen]
pub struct Matcher {
    inner: mmplace::Matcher,
}

#[wasm_bindgen]
impl Matcher {
    /// A matcher for a copy of `map` (refused if another encoder made it).
    #[wasm_bindgen(constructor)]
    pub fn new(map: &MapIndex, encoder: &Encoder) -> JsResult<Matcher> {
        let inner =
            mmplace::Matcher::new(map.inner.clone(), &encoder.inner, &encoder.label).map_err(|e| convert::error(&e))?;
        Ok(Matcher { inner })
    }

    /// The `k` best matches of `descriptor`, nearest first, optionally only near
    /// `prior = { x_m, y_m, radius_m }`.
    pub fn query(&self, descriptor: &[f32], k: usize, prior: JsValue) -> JsResult<JsValue> {
        let prior: Option<PriorJs> = from_js(prior, "prior")?;
        let prior = prior.as_ref().map(PriorJs::to_prior).transpose()?;
        let matches = self.inner.query(descriptor, k, prior).map_err(|e| convert::error(&e))?;
        to_js(&matches)
    }
}

// ---------------------------------------------------------------------------------------------
// Stream decoders for display

/// The TI demo's UART stream, frame by frame (header, TLV types, detected points), for display;
/// a [`Pipeline`] with `input: "uart"` turns the same bytes into heatmaps.
#[wasm_bindgen]
pub struct UartDecoder {
    inner: mmplace::UartDecoder,
}

impl Default for UartDecoder {
    fn default() -> Self {
        Self::new()
    }
}

#[wasm_bindgen]
impl UartDecoder {
    /// A decoder at any point of a stream (it finds the magic word).
    #[wasm_bindgen(constructor)]
    pub fn new() -> UartDecoder {
        UartDecoder { inner: mmplace::UartDecoder::new() }
    }

    /// Push bytes; returns the frames they complete: `{ header, tlvTypes, points }` (`points`:
    /// TLV 1's detected points, `[{ x_m, y_m, z_m, doppler }]`, or null).
    pub fn push(&mut self, bytes: &[u8]) -> JsResult<Array> {
        let frames = Array::new();
        self.inner.push(bytes, &mut |f| uart_frame_to_js(f).map(|v| _ = frames.push(&v)))?;
        Ok(frames)
    }

    /// End of input: the last frame, if whole.
    pub fn finish(&mut self) -> JsResult<Array> {
        let frames = Array::new();
        self.inner.finish(&mut |f| uart_frame_to_js(f).map(|v| _ = frames.push(&v)))?;
        Ok(frames)
    }

    /// What the decoder saw (frames, resyncs, dropped bytes, damaged frames, gaps).
    pub fn counters(&self) -> JsResult<JsValue> {
        to_js(self.inner.counters())
    }
}

fn uart_frame_to_js(f: &mmplace::UartFrame<'_>) -> JsResult<JsValue> {
    #[derive(serde::Serialize)]
    struct FrameJs<'a> {
        header: &'a mmplace::UartHeader,
        #[serde(rename = "tlvTypes")]
        tlv_types: Vec<u32>,
        points: Option<Vec<mmplace::DetectedPoint>>,
    }
    let major = f.header.version >> 24;
    let points = f.tlv(1).and_then(|t| mmplace::detected_points(t.payload, major));
    to_js(&FrameJs { header: &f.header, tlv_types: f.tlvs.iter().map(|t| t.kind).collect(), points })
}

/// The turntable's serial line stream (`docs/turntable-protocol.md`).
#[wasm_bindgen]
pub struct TurntableDecoder {
    inner: mmplace::TurntableDecoder,
}

#[wasm_bindgen]
impl TurntableDecoder {
    /// A decoder; `joining: true` for a live port opened while the turntable sends (the first,
    /// possibly partial, line is dropped).
    #[wasm_bindgen(constructor)]
    pub fn new(joining: bool) -> TurntableDecoder {
        let inner = if joining { mmplace::TurntableDecoder::joining() } else { mmplace::TurntableDecoder::new() };
        TurntableDecoder { inner }
    }

    /// Push bytes; returns the samples they complete: `[{ time_s, angle_deg }]`.
    pub fn push(&mut self, bytes: &[u8]) -> JsResult<JsValue> {
        let mut samples = Vec::new();
        self.inner.push(bytes, &mut |s| samples.push(s));
        to_js(&samples)
    }

    /// End of input: a last line without its line end.
    pub fn finish(&mut self) -> JsResult<JsValue> {
        let mut samples = Vec::new();
        self.inner.finish(&mut |s| samples.push(s));
        to_js(&samples)
    }

    /// What the decoder saw.
    pub fn counters(&self) -> JsResult<JsValue> {
        to_js(self.inner.counters())
    }
}

// ---------------------------------------------------------------------------------------------
// Turntable stitching

/// `{ method?: "relative" | "fixed", blend?: "max" | "mean", fixedStepDeg?: number }`
#[derive(Deserialize, Default)]
#[serde(rename_all = "camelCase", deny_unknown_fields, default)]
struct StitchOptionsJs {
    method: Option<mmplace::StitchMethod>,
    blend: Option<mmplace::Blend>,
    fixed_step_deg: Option<f64>,
}

impl StitchOptionsJs {
    fn options(self) -> mmplace::StitchOptions {
        let d = mmplace::StitchOptions::default();
        mmplace::StitchOptions {
            method: self.method.unwrap_or(d.method),
            blend: self.blend.unwrap_or(d.blend),
            fixed_step_deg: self.fixed_step_deg.unwrap_or(d.fixed_step_deg),
            ..d
        }
    }
}

/// Turntable stitching: push each frame's heatmap (a pipeline frame's `heatmap`, `angleBins`,
/// `rangeBins`) with the turntable's angle when a turntable stream is connected; a panorama
/// comes out when a rotation cycle completes, with its descriptor when the stitcher has an
/// encoder (the model's weights run over the panorama's rows).
#[wasm_bindgen]
pub struct Stitcher {
    inner: mmplace::Stitcher,
}

#[wasm_bindgen]
impl Stitcher {
    /// A stitcher without an encoder (panoramas only). Throws `kind: "options"` or `"stitch"`
    /// for options that cannot work.
    #[wasm_bindgen(constructor)]
    pub fn new(options: JsValue) -> JsResult<Stitcher> {
        let options = from_js::<StitchOptionsJs>(options, "stitch options")?.options();
        let inner = mmplace::Stitcher::new(options, None).map_err(|e| convert::error(&e))?;
        Ok(Stitcher { inner })
    }

    /// A stitcher whose panoramas are described by the shipped encoder.
    #[wasm_bindgen(js_name = withShippedEncoder)]
    pub fn with_shipped_encoder(options: JsValue) -> JsResult<Stitcher> {
        Self::with_model(options, mmplace::DEFAULT_MODEL_ONNX)
    }

    /// A stitcher whose panoramas are described by the encoder in ONNX `bytes`.
    #[wasm_bindgen(js_name = withModel)]
    pub fn with_model(options: JsValue, bytes: &[u8]) -> JsResult<Stitcher> {
        let options = from_js::<StitchOptionsJs>(options, "stitch options")?.options();
        let encoder = mmplace::panorama_encoder(bytes, &options).map_err(|e| convert::error(&e))?;
        let inner = mmplace::Stitcher::new(options, Some(encoder)).map_err(|e| convert::error(&e))?;
        Ok(Stitcher { inner })
    }

    /// Descriptor length of the panoramas (0 without an encoder).
    #[wasm_bindgen(getter, js_name = descriptorDim)]
    pub fn descriptor_dim(&self) -> usize {
        self.inner.descriptor_dim()
    }

    /// Frames in the cycle under way.
    #[wasm_bindgen(getter, js_name = cycleFrames)]
    pub fn cycle_frames(&self) -> usize {
        self.inner.cycle_frames()
    }

    /// Push one frame's heatmap (`angleBins × rangeBins` values, row-major) and the turntable's
    /// angle in degrees (or `undefined`). Returns the completed panorama, or `undefined`.
    /// A refused frame (`kind: "stitch"`: wrong size, NaN) changes nothing.
    pub fn push(
        &mut self,
        heatmap: &[f32],
        angle_bins: usize,
        range_bins: usize,
        turntable_deg: Option<f64>,
    ) -> JsResult<JsValue> {
        if angle_bins.checked_mul(range_bins) != Some(heatmap.len()) {
            return Err(js_error(
                "stitch",
                &format!("{} values for a {angle_bins}×{range_bins} heatmap", heatmap.len()),
            ));
        }
        let h = mmplace::Heatmap { angle_bins, range_bins, values: heatmap.to_vec() };
        match self.inner.push(&h, turntable_deg).map_err(|e| convert::error(&e))? {
            Some(place) => panorama_to_js(&place.panorama, place.descriptor.as_deref()),
            None => Ok(JsValue::UNDEFINED),
        }
    }

    /// The end of the input: the cycle under way as a panorama if it spans enough, or
    /// `undefined`.
    pub fn finish(&mut self) -> JsResult<JsValue> {
        match self.inner.finish().map_err(|e| convert::error(&e))? {
            Some(place) => panorama_to_js(&place.panorama, place.descriptor.as_deref()),
            None => Ok(JsValue::UNDEFINED),
        }
    }

    /// The cycle under way stitched so far (no descriptor), or `undefined`: for showing the
    /// panorama as it grows.
    pub fn partial(&self) -> JsResult<JsValue> {
        match self.inner.partial() {
            Some(p) => panorama_to_js(&p, None),
            None => Ok(JsValue::UNDEFINED),
        }
    }

    /// What the stitcher did (frames, estimates, fallbacks, panoramas, short cycles).
    pub fn counters(&self) -> JsResult<JsValue> {
        to_js(self.inner.counters())
    }
}

/// `{ rows, rangeBins, values, rowAzimuthsDeg, method, blend, direction, frames, spanDeg,
/// firstFrame, middleFrame, azimuthsDeg, rangeShifts, steps, descriptor }`.
fn panorama_to_js(p: &mmplace::Panorama, descriptor: Option<&[f32]>) -> JsResult<JsValue> {
    #[derive(serde::Serialize)]
    #[serde(rename_all = "camelCase")]
    struct Meta<'a> {
        rows: usize,
        range_bins: usize,
        row_azimuths_deg: Vec<f64>,
        method: mmplace::StitchMethod,
        blend: mmplace::Blend,
        direction: i8,
        frames: usize,
        span_deg: f64,
        first_frame: u64,
        middle_frame: u64,
        azimuths_deg: &'a [f64],
        range_shifts: &'a [f64],
        steps: &'a [mmplace::CycleStep],
    }
    let meta = Meta {
        rows: p.rows,
        range_bins: p.range_bins,
        row_azimuths_deg: (0..p.rows).map(|r| mmplace::Panorama::row_azimuth_deg(p.rows, r)).collect(),
        method: p.method,
        blend: p.blend,
        direction: p.direction,
        frames: p.frames(),
        span_deg: p.span_deg(),
        first_frame: p.first_frame(),
        middle_frame: p.middle_frame(),
        azimuths_deg: &p.azimuths_deg,
        range_shifts: &p.range_shifts,
        steps: &p.steps,
    };
    let o = to_js(&meta)?;
    let set = |k: &str, v: &JsValue| Reflect::set(&o, &JsValue::from_str(k), v).map(|_| ());
    set("values", &Float32Array::from(p.values.as_slice()).into())?;
    set("descriptor", &descriptor.map_or(JsValue::NULL, |d| Float32Array::from(d).into()))?;
    Ok(o)
}

/// Test-only: panics, so the Worker client's recovery can be tested. Not in published builds.
#[cfg(feature = "test-hooks")]
#[wasm_bindgen(js_name = __panicForTests)]
pub fn panic_for_tests() {
    panic!("deliberate panic (test hook)");
}
