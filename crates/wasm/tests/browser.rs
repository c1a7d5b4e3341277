//! The package in a real browser (headless chromium through wasm-bindgen-test-runner): the
//! bindings give the numbers native code gives (the golden file `tests/common/mod.rs` describes),
//! and bad input arrives as a JavaScript exception with a `kind`, never a trap.
//!
//! Run: `bash scripts/test-browser.sh` (part of `scripts/test.sh`).

#![cfg(target_arch = "wasm32")]

mod common;

use common::*;
use js_sys::{Array, Float32Array, Reflect};
use mmplace_wasm::{
    Encoder, MapBuilder, MapIndex, Matcher, Pipeline, RadarConfig, Stitcher, TurntableDecoder, UartDecoder,
};
use wasm_bindgen::{JsCast, JsValue};
use wasm_bindgen_test::{wasm_bindgen_test, wasm_bindgen_test_configure};

wasm_bindgen_test_configure!(run_in_browser);

fn get(obj: &JsValue, key: &str) -> JsValue {
    Reflect::get(obj, &JsValue::from_str(key)).expect("property")
}

fn num(obj: &JsValue, key: &str) -> f64 {
    get(obj, key).as_f64().unwrap_or_else(|| panic!("{key} is not a number"))
}

fn floats(v: &JsValue) -> Vec<f32> {
    v.dyn_ref::<Float32Array>().expect("a Float32Array").to_vec()
}

fn options(json: &str) -> JsValue {
    js_sys::JSON::parse(json).expect("options JSON")
}

fn config() -> RadarConfig {
    RadarConfig::load(CFG, Some("point_targets.cfg".into()), JsValue::UNDEFINED).expect("config")
}

fn paper_config() -> RadarConfig {
    RadarConfig::load(PAPER_CFG, None, JsValue::UNDEFINED).expect("paper config")
}

/// The exception `result` must be: an Error named MmplaceError with `kind` and a message
/// containing `needle`.
fn assert_exception<T>(result: Result<T, JsValue>, kind: &str, needle: &str) {
    let Err(e) = result else { panic!("expected a {kind} exception") };
    let error = e.dyn_ref::<js_sys::Error>().expect("a JavaScript Error");
    assert_eq!(String::from(error.name()), "MmplaceError");
    assert_eq!(get(&e, "kind").as_string().as_deref(), Some(kind));
    let message = String::from(error.message());
    assert!(message.contains(needle), "message {message:?} should mention {needle:?}");
}

#[wasm_bindgen_test]
fn config_reads_as_natively() {
    let g = golden();
    let c = config();
    assert_eq!(c.to_json_text(), g.config_json);
    assert_eq!(c.frame_bytes(), g.frame_bytes);
    let plain = c.to_json().expect("object");
    assert_eq!(num(&plain, "adc_samples"), 256.0);
}

#[wasm_bindgen_test]
fn capture_heatmaps_in_any_chunking_match_native() {
    let g = golden();
    let mut p = Pipeline::heatmaps_only(&config(), JsValue::UNDEFINED).expect("pipeline");
    let mut frames = Vec::new();
    // Uneven chunks: frame boundaries fall inside pushes.
    for chunk in CAPTURE.chunks(40_001) {
        frames.extend(p.push(chunk).expect("push").iter());
    }
    frames.extend(p.finish().expect("finish").iter());
    assert_eq!(frames.len() as u64, g.capture_frames);
    let f0 = &frames[0];
    assert_eq!([num(f0, "angleBins") as usize, num(f0, "rangeBins") as usize], g.heatmap_shape);
    assert!(get(f0, "descriptor").is_null());
    assert_heatmap_close("capture heatmap 0", &floats(&get(f0, "heatmap")), &f32s(CAPTURE_HEATMAP0));
    assert_eq!(num(&p.counters().expect("counters"), "frames"), 4.0);
}

#[wasm_bindgen_test]
fn descriptors_and_matches_match_native() {
    let g = golden();
    let encoder = Encoder::shipped().expect("shipped encoder");
    let mut p = Pipeline::new(&paper_config(), &encoder, JsValue::UNDEFINED).expect("pipeline");
    let frames = p.push(PAPER_CAPTURE).expect("push");
    assert_eq!(frames.length() as usize, g.descriptors.len());
    let mut builder = MapBuilder::new(&encoder).expect("builder");
    let mut descriptors = Vec::new();
    for (i, f) in frames.iter().enumerate() {
        let d = floats(&get(&f, "descriptor"));
        assert_descriptor_close(&format!("descriptor {i}"), &d, &g.descriptors[i]);
        let (x, y) = place_xy(i);
        let place = options(&format!(
            r#"{{"x_m": {x}, "y_m": {y}, "yaw_deg": {}, "frame": {i}, "sequence": "fixture"}}"#,
            10 * i
        ));
        builder.add(&d, place).expect("add");
        descriptors.push(d);
    }
    let map = builder.finish(JsValue::UNDEFINED).expect("map");
    // The browser's map file has the native one's layout; the native file loads here and
    // answers the same queries.
    assert_eq!(map.to_bytes().length() as usize, MAP.len());
    let native_map = MapIndex::from_bytes(MAP).expect("native map loads in the browser");
    assert_eq!(native_map.length(), g.descriptors.len());
    for m in [&map, &native_map] {
        let matcher = Matcher::new(m, &encoder).expect("matcher");
        for (i, d) in descriptors.iter().enumerate() {
            let matches: Array = matcher.query(d, 3, JsValue::UNDEFINED).expect("query").into();
            let entries: Vec<usize> = matches.iter().map(|m| num(&m, "entry") as usize).collect();
            assert_eq!(entries, g.match_entries[i]);
            // Squared distances agree to float rounding (a distance near 0 is the square root
            // of a rounding error, so distances themselves may differ by ~sqrt(1e-7)).
            for (m, want) in matches.iter().zip(&g.match_distances[i]) {
                let got = num(&m, "distance") as f32;
                assert!((got * got - want * want).abs() < 1e-5, "distance {got}, golden {want}");
            }
            let first = matches.get(0);
            assert_eq!(num(&first, "x_m"), place_xy(g.match_entries[i][0]).0);
            assert_eq!(get(&first, "sequence").as_string().as_deref(), Some("fixture"));
        }
    }
    // Matching inside the pipeline gives the same best entry.
    let mut p =
        Pipeline::new(&paper_config(), &encoder, options(r#"{"topK": 2, "heatmaps": false}"#)).expect("pipeline");
    p.attach_map(&native_map).expect("attach");
    let frames = p.push(PAPER_CAPTURE).expect("push");
    for (i, f) in frames.iter().enumerate() {
        assert!(get(&f, "heatmap").is_null());
        let best = Array::from(&get(&f, "matches")).get(0);
        assert_eq!(num(&best, "entry") as usize, g.match_entries[i][0]);
    }
}

#[wasm_bindgen_test]
fn encoder_embeds_a_prepared_input() {
    let encoder = Encoder::shipped().expect("shipped encoder");
    let n = encoder.angle_bins() * encoder.range_bins();
    let input: Vec<f32> = (0..n).map(|i| ((i * 7919) % 1000) as f32 / 1000.0).collect();
    let d = encoder.embed(&input).expect("embed").to_vec();
    assert_eq!(d.len(), encoder.descriptor_dim());
    let norm: f32 = d.iter().map(|x| x * x).sum::<f32>().sqrt();
    assert!((norm - 1.0).abs() < 1e-3, "descriptors are unit length, got {norm}");
    assert_exception(encoder.embed(&input[..n - 1]), "model", "");
}

#[wasm_bindgen_test]
fn uart_stream_in_small_chunks_matches_native() {
    let g = golden();
    let mut p = Pipeline::heatmaps_only(&config(), options(r#"{"input": "uart"}"#)).expect("pipeline");
    let mut frames = Vec::new();
    for chunk in UART.chunks(997) {
        frames.extend(p.push(chunk).expect("push").iter());
    }
    frames.extend(p.finish().expect("finish").iter());
    let numbers: Vec<u64> = frames.iter().map(|f| num(f, "index") as u64).collect();
    assert_eq!(numbers, g.uart_frames);
    assert_heatmap_close("UART heatmap 0", &floats(&get(&frames[0], "heatmap")), &f32s(UART_HEATMAP0));
    let c = p.counters().expect("counters");
    assert_eq!(num(&c, "resyncs") as u64, g.uart_resyncs);
    assert_eq!(num(&c, "dropped_bytes") as u64, g.uart_dropped_bytes);
    assert_eq!(num(&c, "frame_number_gaps") as u64, g.uart_frame_number_gaps);

    let mut decoder = UartDecoder::new();
    let mut shown = Vec::new();
    shown.extend(decoder.push(UART).expect("push").iter());
    shown.extend(decoder.finish().expect("finish").iter());
    assert_eq!(shown.len(), 4);
    let points = Array::from(&get(&shown[0], "points"));
    let p0 = points.get(0);
    let got = [num(&p0, "x_m"), num(&p0, "y_m"), num(&p0, "z_m"), num(&p0, "doppler")].map(|v| v as f32);
    assert_eq!(got, g.uart_points[0]);
    assert_eq!(Array::from(&get(&shown[0], "tlvTypes")).length(), 2);
}

#[wasm_bindgen_test]
fn turntable_lines_across_pushes() {
    let mut t = TurntableDecoder::new(false);
    let a: Array = t.push(b"0.00 0.0\r\n0.10 3.6\r\n0.2").expect("push").into();
    let b: Array = t.push(b"0 7.2\nnoise!\n").expect("push").into();
    assert_eq!(a.length() + b.length(), 3);
    assert_eq!(num(&b.get(0), "angle_deg"), 7.2);
    assert_eq!(num(&t.counters().expect("counters"), "noise_lines"), 1.0);
}

#[wasm_bindgen_test]
fn a_turntable_sweep_stitches_into_the_native_panorama() {
    let g = golden();
    let mut st = Stitcher::with_shipped_encoder(JsValue::UNDEFINED).expect("stitcher");
    assert_eq!(st.descriptor_dim(), g.panorama_descriptor.len());
    let mut panoramas = Vec::new();
    let sweep = turntable_sweep();
    for (k, (h, _)) in sweep.iter().enumerate() {
        let p = st.push(h, 64, 768, None).expect("push");
        if !p.is_undefined() {
            panoramas.push(p);
        }
        if k == 6 {
            // The cycle under way, for a display that shows it growing.
            let partial = st.partial().expect("partial");
            assert_eq!(num(&partial, "frames") as usize, 7);
            assert_eq!(floats(&get(&partial, "values")).len(), 96 * 512);
            assert!(get(&partial, "descriptor").is_null());
        }
    }
    assert_eq!(panoramas.len(), 1);
    let p = &panoramas[0];
    assert_eq!(num(p, "frames") as usize, g.panorama_frames);
    let azimuths: Vec<f64> = serde_wasm_bindgen::from_value(get(p, "azimuthsDeg")).expect("azimuths");
    for (got, want) in azimuths.iter().zip(&g.panorama_azimuths_deg) {
        assert!((got - want).abs() < 1e-3, "azimuth {got}, native {want}");
    }
    assert_descriptor_close("panorama descriptor", &floats(&get(p, "descriptor")), &g.panorama_descriptor);
    let counters = st.counters().expect("counters");
    assert_eq!(num(&counters, "panoramas"), 1.0);
    // A frame of the wrong size or with a NaN is an exception, and changes nothing.
    assert_exception(st.push(&sweep[0].0[..100], 64, 768, None), "stitch", "100 values");
    let mut bad = sweep[0].0.clone();
    bad[5] = f32::NAN;
    assert_exception(st.push(&bad, 64, 768, None), "stitch", "angle 0, range 5");
    assert_eq!(num(&st.counters().expect("counters"), "frames") as usize, sweep.len());
    assert_exception(Stitcher::new(options(r#"{"blend": "median"}"#)), "options", "unknown variant `median`");
}

#[wasm_bindgen_test]
fn bad_input_arrives_as_exceptions_with_a_kind() {
    assert_exception(
        RadarConfig::load(b"channelCfg 15 3 0\nadcCfg 2 one\n", None, JsValue::UNDEFINED),
        "config",
        "line 2",
    );
    assert_exception(RadarConfig::load(CFG, None, options(r#"{"lanes": 3}"#)), "options", "lanes");
    assert_exception(RadarConfig::load(CFG, None, options(r#"{"colour": 1}"#)), "options", "colour");
    assert_exception(Encoder::from_onnx(b"not a model", "junk.onnx".into()), "model", "");
    assert_exception(MapIndex::from_bytes(&MAP[..MAP.len() / 2]), "index", "");
    assert_exception(Pipeline::heatmaps_only(&config(), options(r#"{"input": "tcp"}"#)), "options", "tcp");
    assert_exception(Pipeline::heatmaps_only(&config(), options(r#"{"heatmap": {"angle_bins": 7}}"#)), "heatmap", "");
    let encoder = Encoder::shipped().expect("encoder");
    let mut builder = MapBuilder::new(&encoder).expect("builder");
    assert_exception(
        builder.add(&[0.0; 3], options(r#"{"x_m": 0, "y_m": 0, "frame": 0, "sequence": "s"}"#)),
        "index",
        "",
    );
    assert_exception(
        builder.add(&[f32::NAN; 4096], options(r#"{"x_m": 0, "y_m": 0, "frame": 0, "sequence": "s"}"#)),
        "index",
        "",
    );
    assert_exception(builder.add(&[0.0; 4096], JsValue::UNDEFINED), "options", "place");
    let _ = builder.finish(JsValue::UNDEFINED).expect("an empty map");
    assert_exception(builder.finish(JsValue::UNDEFINED), "finished", "already");
    // Inputs that would once have trapped: a huge k, buffers past 2^24 cells, a frame whose size
    // wraps a 32-bit usize (4 RX · 8192 samples · 2 words · 32 chirps · 1024 loops · 2 bytes).
    let map = MapIndex::from_bytes(MAP).expect("map");
    let matcher = Matcher::new(&map, &encoder).expect("matcher");
    let all: Array = matcher.query(&golden().descriptors[0], usize::MAX, JsValue::UNDEFINED).expect("query").into();
    assert_eq!(all.length() as usize, map.length());
    assert_exception(
        Pipeline::heatmaps_only(
            &config(),
            options(r#"{"heatmap": {"angle_bins": 4096, "range_fft_size": 65536, "range_bins": 65536}}"#),
        ),
        "heatmap",
        "cells",
    );
    let huge = b"channelCfg 15 1 0\nadcCfg 2 1\nprofileCfg 0 77 7 6 340 0 0 10 1 8192 25000 0 0 30\n\
                 chirpCfg 0 31 0 0 0 0 0 1\nframeCfg 0 31 1024 0 12000 1 0\n";
    assert_exception(RadarConfig::load(huge, None, JsValue::UNDEFINED), "config", "");
    let mut b = MapBuilder::new(&encoder).expect("builder");
    b.add(&golden().descriptors[0], options(r#"{"x_m": 0, "y_m": 0, "frame": 0, "sequence": "s"}"#)).expect("add");
    assert!(b.finish(options(r#"{"compact": 8}"#)).is_err(), "one entry cannot teach 8 components");
    assert_eq!(b.added(), 1, "a failed compact finish keeps the entries");
    assert!(b.finish(JsValue::UNDEFINED).is_ok());
    // After all of that the module still works.
    assert_eq!(config().frame_bytes(), golden().frame_bytes);
}

/// The point-cloud baselines' pure code in the page's engine: CFAR finds an analytic point
/// target where it is, ScanContext is blind to a turn by whole sectors and M2DP to any turn and
/// move of the cloud.
#[wasm_bindgen_test]
fn point_clouds_and_their_descriptors_run_in_the_browser() {
    use mmplace_baselines::m2dp::m2dp;
    use mmplace_baselines::scancontext::{ScanContext, ScanContextParams};
    use mmplace_core::pointcloud::{Point, PointCloudOptions, PointCloudPlan};
    use mmplace_core::{Complex, FrameLayout, RawFrame};

    // A 12.3 m, +20° target of 200 codes on every chirp, no noise.
    let cfg = mmplace_core::RadarConfig { loops_per_frame: 2, ..mmplace_core::RadarConfig::awr1642_paper() };
    let layout = FrameLayout::new(&cfg).expect("layout");
    let mut frame = RawFrame::zeroed(&layout);
    let (range, az) = (12.3f64, 20f64.to_radians());
    let fb = 2.0 * cfg.slope_hz_per_s * range / 299_792_458.0;
    for lp in 0..layout.loops() {
        for slot in 0..layout.chirps_per_loop() {
            for rx in 0..layout.rx() {
                let v = layout.virtual_antenna(slot, rx) as f64;
                for n in 0..layout.samples() {
                    let ph = 2.0 * std::f64::consts::PI * fb * n as f64 / cfg.sample_rate_hz
                        - std::f64::consts::PI * v * az.sin();
                    let z = Complex::new((200.0 * ph.cos()).round() as i16, (200.0 * ph.sin()).round() as i16);
                    frame.set_sample(&layout, lp, slot, rx, n, z);
                }
            }
        }
    }
    let mut plan = PointCloudPlan::new(&cfg, &PointCloudOptions::default()).expect("plan");
    let mut points = Vec::new();
    plan.compute(&frame, &mut points).expect("points");
    let best = points.iter().max_by(|a, b| a.snr.total_cmp(&b.snr)).expect("a point");
    assert!((f64::from(best.range_m()) - range).abs() < 0.05, "{best:?}");
    assert!((f64::from(best.azimuth_rad()) - az).abs() < 2f64.to_radians(), "{best:?}");

    let polar = |r: f64, deg: f64| {
        let t = deg.to_radians();
        Point { x_m: (r * t.cos()) as f32, y_m: (r * t.sin()) as f32, velocity_m_per_s: 0.0, snr: 1.0 }
    };
    // Points at sector centres ± 2° (6° sectors), so a turn by whole sectors moves whole bins;
    // drawn at random, so that sectors hold different counts (a uniform sector key would leave
    // the alignment nothing to find).
    let mut next = uniform(0x9e37_79b9_7f4a_7c15);
    let scene: Vec<(f64, f64)> =
        (0..150).map(|_| (1.3 + 47.0 * next(), (60.0 * next()).floor() * 6.0 + 3.0 + 4.0 * (next() - 0.5))).collect();
    let params = ScanContextParams::new(50.0);
    let a = ScanContext::new(&scene.iter().map(|&(r, d)| polar(r, d)).collect::<Vec<_>>(), &params).expect("sc");
    let b = ScanContext::new(&scene.iter().map(|&(r, d)| polar(r, d + 42.0)).collect::<Vec<_>>(), &params).expect("sc");
    let (d, shift) = b.distance(&a, params.search_ratio).expect("distance");
    assert!(d.abs() < 1e-6 && shift == 7, "distance {d}, shift {shift}");

    let cloud: Vec<Point> = scene.iter().map(|&(r, d)| polar(r, d * 0.3 - 40.0)).collect();
    let (s, c) = 71f32.to_radians().sin_cos();
    let moved: Vec<Point> = cloud
        .iter()
        .map(|p| Point { x_m: p.x_m * c - p.y_m * s + 3.0, y_m: p.x_m * s + p.y_m * c - 8.0, ..*p })
        .collect();
    let (d0, d1) = (m2dp(&cloud).expect("m2dp"), m2dp(&moved).expect("m2dp"));
    let l2 = d0.iter().zip(&d1).map(|(x, y)| (x - y).powi(2)).sum::<f32>().sqrt();
    assert!(l2 < 2e-3, "M2DP moved by {l2}");
}
