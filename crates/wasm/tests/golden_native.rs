//! The native half of the browser check: the facade's results on the fixtures equal the golden
//! file the browser suite (`tests/browser.rs`) compares against. `MMPLACE_BLESS=1` rewrites it.

#![cfg(not(target_arch = "wasm32"))]

mod common;

use common::*;
use mmplace::{
    ConfigFormat, ConfigOverrides, IndexKind, InputFormat, MapBuilder, Matcher, Pipeline, PipelineOptions, Place, Pose,
    load_radar_config,
};

struct Computed {
    golden: Golden,
    capture_heatmap0: Vec<f32>,
    uart_heatmap0: Vec<f32>,
    map: Vec<u8>,
}

fn compute() -> Computed {
    let loaded = load_radar_config(CFG, ConfigFormat::TiCfg, ConfigOverrides::default()).expect("cfg");
    let config = loaded.config;
    let mut heatmaps = Pipeline::new(config.clone(), PipelineOptions::default(), None).expect("pipeline");
    let (mut capture_heatmap0, mut shape) = (Vec::new(), [0, 0]);
    heatmaps
        .push(CAPTURE, &mut |out| {
            if out.index == 0 {
                capture_heatmap0 = out.heatmap.values.clone();
                shape = [out.heatmap.angle_bins, out.heatmap.range_bins];
            }
            Ok(())
        })
        .expect("capture");

    let paper =
        load_radar_config(PAPER_CFG, ConfigFormat::TiCfg, ConfigOverrides::default()).expect("paper cfg").config;
    let encoder = mmplace::default_model().expect("shipped model");
    let embedder = mmplace::Embedder::new(encoder.clone(), mmplace::DEFAULT_MODEL_LABEL);
    let mut pipeline = Pipeline::new(paper, PipelineOptions::default(), Some(embedder)).expect("pipeline");
    let mut descriptors = Vec::new();
    pipeline
        .push(PAPER_CAPTURE, &mut |out| {
            descriptors.push(out.descriptor.expect("descriptor").to_vec());
            Ok(())
        })
        .expect("paper capture");

    let mut builder = MapBuilder::new(&encoder, mmplace::DEFAULT_MODEL_LABEL).expect("builder");
    for (i, d) in descriptors.iter().enumerate() {
        let (x_m, y_m) = place_xy(i);
        let place =
            Place { pose: Pose { x_m, y_m, yaw_deg: 10.0 * i as f64 }, frame: i as u32, sequence: "fixture".into() };
        builder.add(d, place).expect("add");
    }
    let map = builder.finish(IndexKind::Exact).expect("map");
    let map_bytes = map.to_bytes();
    let matcher = Matcher::new(map, &encoder, mmplace::DEFAULT_MODEL_LABEL).expect("matcher");
    let (mut match_entries, mut match_distances) = (Vec::new(), Vec::new());
    for d in &descriptors {
        let m = matcher.query(d, 3, None).expect("query");
        match_entries.push(m.iter().map(|m| m.entry).collect());
        match_distances.push(m.iter().map(|m| m.distance).collect());
    }

    let options = PipelineOptions { input: InputFormat::Uart, ..PipelineOptions::default() };
    let mut uart = Pipeline::new(config.clone(), options, None).expect("uart pipeline");
    let (mut uart_frames, mut uart_heatmap0) = (Vec::new(), Vec::new());
    let mut on_frame = |out: mmplace::FrameOutput<'_>| {
        if uart_frames.is_empty() {
            uart_heatmap0 = out.heatmap.values.clone();
        }
        uart_frames.push(out.index);
        Ok(())
    };
    uart.push(UART, &mut on_frame).expect("uart");
    uart.finish(&mut on_frame).expect("uart finish");
    let c = uart.counters().clone();
    let mut decoder = mmplace::UartDecoder::new();
    let mut uart_points = Vec::new();
    decoder
        .push::<()>(UART, &mut |f| {
            if uart_points.is_empty() {
                let pts =
                    mmplace::detected_points(f.tlv(1).expect("TLV 1").payload, f.header.version >> 24).expect("points");
                uart_points = pts.iter().map(|p| [p.x_m, p.y_m, p.z_m, p.doppler]).collect();
            }
            Ok(())
        })
        .expect("decoder");

    let options = mmplace::StitchOptions::default();
    let encoder = mmplace::panorama_encoder(mmplace::DEFAULT_MODEL_ONNX, &options).expect("panorama encoder");
    let mut stitcher = mmplace::Stitcher::new(options, Some(encoder)).expect("stitcher");
    let mut panoramas = Vec::new();
    for (h, _) in turntable_sweep() {
        let h = mmplace::Heatmap { angle_bins: 64, range_bins: 768, values: h };
        panoramas.extend(stitcher.push(&h, None).expect("stitch"));
    }
    let place = panoramas.pop().expect("the sweep makes a panorama");

    Computed {
        golden: Golden {
            config_json: config.to_json(),
            frame_bytes: config.frame_bytes(),
            heatmap_shape: shape,
            capture_frames: heatmaps.counters().frames,
            descriptors,
            match_entries,
            match_distances,
            uart_frames,
            uart_resyncs: c.resyncs,
            uart_dropped_bytes: c.dropped_bytes,
            uart_frame_number_gaps: c.frame_number_gaps,
            uart_points,
            panorama_frames: place.panorama.frames(),
            panorama_azimuths_deg: place.panorama.azimuths_deg.clone(),
            panorama_descriptor: place.descriptor.expect("descriptor"),
        },
        capture_heatmap0,
        uart_heatmap0,
        map: map_bytes,
    }
}

#[test]
fn native_results_equal_the_golden_file() {
    let c = compute();
    if std::env::var_os("MMPLACE_BLESS").is_some() {
        let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/../../tests/fixtures/browser");
        let le = |v: &[f32]| v.iter().flat_map(|x| x.to_le_bytes()).collect::<Vec<u8>>();
        std::fs::write(format!("{dir}/golden.json"), serde_json::to_string_pretty(&c.golden).expect("json") + "\n")
            .expect("write");
        std::fs::write(format!("{dir}/capture_heatmap0.f32"), le(&c.capture_heatmap0)).expect("write");
        std::fs::write(format!("{dir}/uart_heatmap0.f32"), le(&c.uart_heatmap0)).expect("write");
        std::fs::write(format!("{dir}/map.bin"), &c.map).expect("write");
        return;
    }
    let g = golden();
    // Facts of the fixtures worked out by hand: 256 samples × 4 RX × 8 loops × 2 TX × 4 bytes per
    // frame; the 262 144-byte capture holds 4 frames; the UART stream has frames 1, 2, 4 and 5
    // (one gap) and 37 bytes of garbage; the 196 608-byte paper capture holds 3 frames.
    assert_eq!(g.frame_bytes, 256 * 4 * 8 * 2 * 4);
    assert_eq!(g.capture_frames, 4);
    assert_eq!(g.descriptors.len(), 196_608 / (1024 * 4 * 2 * 2 * 4));
    assert_eq!(g.uart_frames, [1, 2, 4, 5]);
    assert_eq!((g.uart_resyncs, g.uart_dropped_bytes, g.uart_frame_number_gaps), (1, 37, 1));
    assert_eq!(g.uart_points, [[1.5, 2.25, 0.0, -0.5], [-3.0, 7.75, 0.25, 1.0]]);

    assert_eq!(c.golden.config_json, g.config_json);
    assert_eq!(
        (c.golden.frame_bytes, c.golden.heatmap_shape, c.golden.capture_frames),
        (g.frame_bytes, g.heatmap_shape, g.capture_frames)
    );
    assert_eq!(c.golden.uart_frames, g.uart_frames);
    assert_eq!(c.golden.uart_points, g.uart_points);
    assert_eq!(c.golden.match_entries, g.match_entries);
    assert_eq!(
        (c.golden.uart_resyncs, c.golden.uart_dropped_bytes, c.golden.uart_frame_number_gaps),
        (g.uart_resyncs, g.uart_dropped_bytes, g.uart_frame_number_gaps)
    );
    for (got, want) in c.golden.match_distances.iter().flatten().zip(g.match_distances.iter().flatten()) {
        assert!((got * got - want * want).abs() < 1e-5, "distance {got}, golden {want}");
    }
    assert_eq!(c.golden.descriptors.len(), g.descriptors.len());
    assert_heatmap_close("capture heatmap 0", &c.capture_heatmap0, &f32s(CAPTURE_HEATMAP0));
    assert_heatmap_close("UART heatmap 0", &c.uart_heatmap0, &f32s(UART_HEATMAP0));
    for (i, (got, want)) in c.golden.descriptors.iter().zip(&g.descriptors).enumerate() {
        assert_descriptor_close(&format!("descriptor {i}"), got, want);
    }
    // The panorama: one sweep of 16 frames from stop to stop (the 17th rests), its frames at
    // the turntable's angles to a degree, the descriptor as blessed.
    assert_eq!(g.panorama_frames, 16);
    let truth = turntable_sweep();
    for (k, az) in g.panorama_azimuths_deg.iter().enumerate() {
        assert!((az - truth[k].1).abs() < 2.0, "frame {k} placed at {az}°, truly {}°", truth[k].1);
    }
    assert_eq!(c.golden.panorama_frames, g.panorama_frames);
    for (got, want) in c.golden.panorama_azimuths_deg.iter().zip(&g.panorama_azimuths_deg) {
        assert!((got - want).abs() < 1e-3, "azimuth {got}, golden {want}");
    }
    assert_descriptor_close("panorama descriptor", &c.golden.panorama_descriptor, &g.panorama_descriptor);
    // The map file of the same descriptors: the same places, descriptors equal to rounding.
    assert_eq!(c.map.len(), MAP.len());
    let (mine, golden_map) =
        (mmplace::MapIndex::from_bytes(&c.map).expect("map"), mmplace::MapIndex::from_bytes(MAP).expect("golden map"));
    assert_eq!(mine.places(), golden_map.places());
}
