//! The facade end to end on simulated DCA1000 bytes: pushed in chunks of random sizes it gives
//! exactly what one piece gives (heatmaps, descriptors, matches), over UDP too; maps remember
//! their encoder; errors have kinds.
#![allow(clippy::unwrap_used, missing_docs)]

use mmplace::{
    Embedder, Encoder, Error, FrameOutput, GapPolicy, IndexKind, InputFormat, MapBuilder, MapIndex, Matcher, Pipeline,
    PipelineOptions, Place, Pose, RadarConfig,
};
use mmplace_core::capture::udp::encode_datagram;
use mmplace_core::{CaptureWriter, RawFrame};
use mmplace_sim::{FrontEndSpec, Sequence, dataset};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

const SHIPPED: &[u8] = include_bytes!("../../../models/mmplace-default.onnx");
const FRAMES: usize = 6;

/// A few frames of the mini benchmark's first test sequence, as the bytes of a DCA1000 capture.
fn capture() -> (RadarConfig, Vec<u8>, Vec<Pose>) {
    let plan = dataset::plan("mini", 11).unwrap();
    let sp = plan.sequences.iter().find(|s| s.role == dataset::Role::Test).unwrap();
    let seq = Sequence::new(&sp.spec, &plan.radar, FrontEndSpec::default(), plan.device_seed).unwrap();
    let mut writer = CaptureWriter::new(Vec::new(), &plan.radar).unwrap();
    let mut frame = RawFrame::zeroed(seq.radar().layout());
    let mut poses = Vec::new();
    // Every 20th frame: places a few metres apart.
    for k in (0..FRAMES).map(|i| i * 20) {
        seq.simulate_frame(k, &mut frame);
        writer.write_frame(&frame).unwrap();
        let t = seq.truth(k);
        poses.push(Pose::new(t.vehicle.x, t.vehicle.y, t.vehicle.yaw_rad.to_degrees()));
    }
    (plan.radar.clone(), writer.finish().unwrap(), poses)
}

fn embedder() -> Embedder {
    Embedder::new(Encoder::from_onnx_bytes(SHIPPED).unwrap(), "shipped")
}

/// Everything the pipeline gave, copied out of the callbacks.
#[derive(Debug, Default, PartialEq)]
struct Seen {
    indices: Vec<u64>,
    heatmaps: Vec<Vec<f32>>,
    descriptors: Vec<Vec<f32>>,
    best: Vec<Vec<(usize, f32)>>,
}

impl Seen {
    fn record(&mut self, f: FrameOutput<'_>) -> Result<(), Error> {
        self.indices.push(f.index);
        self.heatmaps.push(f.heatmap.values.clone());
        self.descriptors.push(f.descriptor.map(<[f32]>::to_vec).unwrap_or_default());
        self.best.push(f.matches.iter().map(|m| (m.entry, m.distance)).collect());
        Ok(())
    }
}

fn run(pipeline: &mut Pipeline, chunks: &[&[u8]]) -> Seen {
    let mut seen = Seen::default();
    for c in chunks {
        pipeline.push(c, &mut |f| seen.record(f)).unwrap();
    }
    pipeline.finish(&mut |f| seen.record(f)).unwrap();
    seen
}

fn random_chunks(bytes: &[u8], seed: u64) -> Vec<&[u8]> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut out = Vec::new();
    let mut at = 0;
    while at < bytes.len() {
        // From 1 byte to a bit more than a frame, so chunks straddle frame boundaries every way.
        let n = match rng.random_range(0..4) {
            0 => rng.random_range(1..16),
            1 => rng.random_range(16..4096),
            _ => rng.random_range(4096..80_000),
        }
        .min(bytes.len() - at);
        out.push(&bytes[at..at + n]);
        at += n;
    }
    out
}

fn map_of(seen: &Seen, poses: &[Pose]) -> MapIndex {
    let mut b = MapBuilder::new(embedder().encoder(), "shipped").unwrap();
    for (k, (d, p)) in seen.descriptors.iter().zip(poses).enumerate() {
        b.add(d, Place { pose: *p, frame: k as u32, sequence: "sim".into() }).unwrap();
    }
    b.finish(IndexKind::Exact).unwrap()
}

#[test]
fn chunks_of_random_sizes_give_what_one_piece_gives() {
    let (config, bytes, poses) = capture();
    assert_eq!(bytes.len(), FRAMES * config.frame_bytes());
    let mut whole = Pipeline::new(config.clone(), PipelineOptions::default(), Some(embedder())).unwrap();
    let one = run(&mut whole, &[&bytes]);
    assert_eq!(one.indices, (0..FRAMES as u64).collect::<Vec<_>>());
    // The shipped model: two 2048-d encoders side by side.
    assert!(one.descriptors.iter().all(|d| d.len() == 4096));

    // With the map of those descriptors attached, each frame's best match is itself at distance ~0.
    let map = map_of(&one, &poses);
    for seed in 0..3 {
        let mut p = Pipeline::new(config.clone(), PipelineOptions::default(), Some(embedder())).unwrap();
        p.attach_map(map.clone()).unwrap();
        let chunked = run(&mut p, &random_chunks(&bytes, seed));
        assert_eq!(chunked.indices, one.indices);
        assert_eq!(chunked.heatmaps, one.heatmaps, "seed {seed}");
        assert_eq!(chunked.descriptors, one.descriptors, "seed {seed}");
        for (k, best) in chunked.best.iter().enumerate() {
            assert_eq!(best[0].0, k);
            assert!(best[0].1 < 1e-3, "frame {k}: {best:?}");
        }
        assert_eq!(p.counters().frames, FRAMES as u64);
        assert_eq!(p.counters().trailing_bytes, 0);
    }
    // A trailing partial frame is held back and counted, not delivered.
    let mut p = Pipeline::new(config.clone(), PipelineOptions::default(), None).unwrap();
    let part = run(&mut p, &[&bytes[..bytes.len() - 1000]]);
    assert_eq!(part.indices.len(), FRAMES - 1);
    assert_eq!(p.counters().trailing_bytes, (config.frame_bytes() - 1000) as u64);
}

#[test]
fn udp_datagrams_give_the_same_frames_and_count_a_lost_packet() {
    let (config, bytes, _) = capture();
    let mut whole = Pipeline::new(config.clone(), PipelineOptions::default(), None).unwrap();
    let one = run(&mut whole, &[&bytes]);
    let datagrams: Vec<Vec<u8>> =
        bytes.chunks(1456).enumerate().map(|(i, p)| encode_datagram(i as u32 + 1, (i * 1456) as u64, p)).collect();
    for (policy, lose) in [(GapPolicy::ZeroFill, None), (GapPolicy::ZeroFill, Some(100)), (GapPolicy::Drop, Some(100))]
    {
        let options = PipelineOptions { input: InputFormat::Udp, gaps: policy, ..PipelineOptions::default() };
        let mut p = Pipeline::new(config.clone(), options, None).unwrap();
        let kept: Vec<&[u8]> =
            datagrams.iter().enumerate().filter(|(i, _)| Some(*i) != lose).map(|(_, d)| &d[..]).collect();
        let seen = run(&mut p, &kept);
        let c = p.counters().clone();
        // Packet 100 lies in frame 100·1456 / frame_bytes.
        let hit = (100 * 1456 / config.frame_bytes()) as u64;
        match (policy, lose) {
            (_, None) => {
                assert_eq!(seen, one);
                assert_eq!((c.lost_packets, c.frames_with_gaps), (0, 0));
            }
            (GapPolicy::ZeroFill, Some(_)) => {
                assert_eq!(c.lost_packets, 1);
                assert_eq!((c.frames_with_gaps, c.zero_filled_bytes), (1, 1456));
                assert_eq!(seen.indices, one.indices);
                for k in 0..FRAMES {
                    assert_eq!(seen.heatmaps[k] == one.heatmaps[k], k as u64 != hit, "frame {k}");
                }
            }
            (GapPolicy::Drop, Some(_)) => {
                assert_eq!((c.lost_packets, c.frames_dropped), (1, 1));
                assert!(!seen.indices.contains(&hit));
                assert_eq!(seen.indices.len(), FRAMES - 1);
            }
        }
    }
}

#[test]
fn maps_remember_their_encoder_and_refuse_another() {
    let (config, bytes, poses) = capture();
    let mut p = Pipeline::new(config.clone(), PipelineOptions::default(), Some(embedder())).unwrap();
    let seen = run(&mut p, &[&bytes]);
    let map = MapIndex::from_bytes(&map_of(&seen, &poses).to_bytes()).unwrap();
    assert_eq!(map.encoder().unwrap().label, "shipped");
    // Another encoder with the same descriptor size: random weights of the same two architectures.
    use mmplace_model::onnx_writer::{Architecture, encoder_onnx, random_weights};
    let arch = Architecture::default_cpu();
    let (a, b) = (
        encoder_onnx(&arch, &random_weights(&arch, 5)).unwrap(),
        encoder_onnx(&arch, &random_weights(&arch, 6)).unwrap(),
    );
    let other = Encoder::from_onnx_bytes(&mmplace_model::ensemble::concat_encoders(&[&a, &b]).unwrap()).unwrap();
    assert_eq!(other.contract().descriptor_dim, embedder().encoder().contract().descriptor_dim);
    let e = Matcher::new(map.clone(), &other, "random.onnx").unwrap_err();
    assert_eq!(e.kind(), "encoder-mismatch");
    assert!(e.to_string().contains("`shipped`") && e.to_string().contains("`random.onnx`"), "{e}");
    assert!(MapBuilder::extend(map.clone(), &other, "random.onnx").is_err());
    let mut q = Pipeline::new(config, PipelineOptions::default(), Some(Embedder::new(other, "random.onnx"))).unwrap();
    assert_eq!(q.attach_map(map.clone()).unwrap_err().kind(), "encoder-mismatch");
    // The same encoder under another name is the same encoder.
    assert!(Matcher::new(map, embedder().encoder(), "renamed.onnx").is_ok());
}

#[test]
fn a_pose_prior_keeps_matches_near_it() {
    let (config, bytes, poses) = capture();
    let mut p = Pipeline::new(config, PipelineOptions::default(), Some(embedder())).unwrap();
    let seen = run(&mut p, &[&bytes]);
    let matcher = Matcher::new(map_of(&seen, &poses), embedder().encoder(), "shipped").unwrap();
    let prior = mmplace::PosePrior { pose: poses[3], radius_m: 0.5 };
    // Frame 0's descriptor, but only entries within 0.5 m of frame 3's pose: frame 3 alone.
    let near = matcher.query(&seen.descriptors[0], 5, Some(prior)).unwrap();
    assert_eq!(near.iter().map(|m| m.entry).collect::<Vec<_>>(), [3]);
    assert_eq!(matcher.query(&seen.descriptors[0], 5, None).unwrap()[0].entry, 0);
}

#[test]
fn bad_input_is_an_error_with_a_kind() {
    let (config, bytes, _) = capture();
    let e =
        Pipeline::new(config.clone(), PipelineOptions::default(), None).unwrap().attach_map(MapIndex::new(4).unwrap());
    assert_eq!(e.unwrap_err().kind(), "no-encoder");
    // An encoder whose input the heatmap cannot give (64 × 128 heatmaps for a 32 × 512 model).
    let small = mmplace::HeatmapOptions { range_bins: 128, ..mmplace::HeatmapOptions::default() };
    let e =
        Pipeline::new(config.clone(), PipelineOptions { heatmap: Some(small), ..Default::default() }, Some(embedder()));
    assert_eq!(e.unwrap_err().kind(), "model");
    // An error from the callback stops the push and comes back.
    let mut p = Pipeline::new(config, PipelineOptions::default(), None).unwrap();
    let e = p.push(&bytes, &mut |_| Err(Error::Io("disk full".into()))).unwrap_err();
    assert_eq!((e.kind(), e.to_string()), ("io", "output: disk full".to_string()));
    let e = mmplace::load_radar_config(b"{ not json", mmplace::ConfigFormat::Json, Default::default()).unwrap_err();
    assert!(matches!(e, mmplace_core::ConfigError::Json(_)));
}

#[test]
fn uart_stream_in_chunks_with_garbage_gives_the_heatmaps_of_its_tlv4() {
    use mmplace_core::uart::{azimuth_heatmap_spectra, encode_frame};
    // The out-of-box AWR1642 profile: 256 samples → 256 range bins, 8 virtual antennas.
    let config = RadarConfig::awr1642_sdk_default();
    let (bins, antennas) = (256usize, 8usize);
    let tlv4 = |k: u32| -> Vec<u8> {
        (0..bins * antennas * 2)
            .flat_map(|i| (((i as u32 * 7919 + k * 131) % 2000) as i16 - 1000).to_le_bytes())
            .collect()
    };
    let frames: Vec<Vec<u8>> = (0..5)
        .map(|k| {
            let points = vec![0u8; 32];
            let heat = tlv4(k);
            let tlvs: Vec<(u32, &[u8])> = if k == 3 { vec![(1, &points)] } else { vec![(1, &points), (4, &heat)] };
            encode_frame(0xA1642, 0x0305_0004, 100 + k, &tlvs)
        })
        .collect();
    let mut bytes = b"boot log: sensorStart Done\r\n".to_vec();
    for f in &frames {
        bytes.extend_from_slice(f);
        bytes.extend_from_slice(&[0xFF, 0x00, 0x13]);
    }
    let options = PipelineOptions { input: InputFormat::Uart, ..PipelineOptions::default() };
    let mut p = Pipeline::new(config.clone(), options, None).unwrap();
    let seen = run(&mut p, &random_chunks(&bytes, 9));
    // Frame 103 has no heatmap TLV: skipped and counted.
    assert_eq!(seen.indices, [100, 101, 102, 104]);
    let c = p.counters();
    assert_eq!((c.frames, c.frames_without_heatmap, c.damaged_frames), (4, 1, 0));
    assert_eq!(c.dropped_bytes, 28 + 5 * 3);
    // Each heatmap is the plan's angle stage on that frame's TLV 4.
    let mut plan = mmplace::HeatmapPlan::new(&config, &mmplace::HeatmapOptions::for_config(&config)).unwrap();
    let mut expected = plan.new_heatmap();
    let mut spectra = Vec::new();
    for (n, heatmap) in seen.indices.iter().zip(&seen.heatmaps) {
        azimuth_heatmap_spectra(&tlv4(*n as u32 - 100), antennas, &mut spectra).unwrap();
        plan.compute_from_range_spectra(&spectra, &mut expected).unwrap();
        assert_eq!(heatmap, &expected.values, "frame {n}");
    }
}

#[test]
fn a_failing_callback_leaves_the_stream_aligned_for_the_next_push() {
    let (config, bytes, _) = capture();
    let mut whole = Pipeline::new(config.clone(), PipelineOptions::default(), None).unwrap();
    let one = run(&mut whole, &[&bytes]);
    let fb = config.frame_bytes();
    let mut p = Pipeline::new(config, PipelineOptions::default(), None).unwrap();
    // The first push holds frames 0–2 and half of 3; the callback fails on frame 1.
    let cut = 3 * fb + fb / 2;
    let e = p.push(&bytes[..cut], &mut |f| if f.index == 1 { Err(Error::Io("full".into())) } else { Ok(()) });
    assert_eq!(e.unwrap_err().kind(), "io");
    assert_eq!(p.counters().frames_dropped, 1, "frame 2 completed after the error: not delivered, counted");
    // The next push starts mid-frame 3, and frames 3.. come out as in one piece.
    let mut seen = Seen::default();
    p.push(&bytes[cut..], &mut |f| seen.record(f)).unwrap();
    assert_eq!(seen.indices, (3..FRAMES as u64).collect::<Vec<_>>());
    assert_eq!(seen.heatmaps[..], one.heatmaps[3..]);
}

#[test]
fn options_and_inputs_that_would_give_wrong_descriptors_are_refused() {
    let (config, _, poses) = capture();
    let db = mmplace::HeatmapOptions {
        scale: mmplace_core::heatmap::Scale::Decibel,
        ..mmplace::HeatmapOptions::for_config(&config)
    };
    let e = Pipeline::new(config, PipelineOptions { heatmap: Some(db), ..Default::default() }, Some(embedder()))
        .unwrap_err();
    assert!(e.to_string().contains("linear heatmaps"), "{e}");
    // evaluate: descriptors and places that do not line up.
    let places: Vec<Place> = poses.iter().map(|p| Place { pose: *p, frame: 0, sequence: "s".into() }).collect();
    let d = vec![0.5f32; 4 * places.len()];
    let input = mmplace::EvalInput {
        dim: 4,
        map_descriptors: &d[..d.len() - 4],
        map_places: &places,
        query_descriptors: &d,
        query_poses: &poses,
        query_offsets: None,
        query_variants: 1,
    };
    assert!(mmplace::evaluate(input, IndexKind::Exact, 3.0).is_err());
}

#[test]
fn a_map_without_a_recorded_encoder_is_accepted_and_says_so() {
    let dim = embedder().encoder().contract().descriptor_dim;
    let mut old = MapIndex::new(dim).unwrap();
    old.add(
        &vec![1.0 / (dim as f32).sqrt(); dim],
        Place { pose: Pose::new(0.0, 0.0, 0.0), frame: 0, sequence: "s".into() },
    )
    .unwrap();
    assert!(!mmplace::encoder_recorded(&old));
    assert!(Matcher::new(old.clone(), embedder().encoder(), "shipped").is_ok());
    let extended = MapBuilder::extend(old, embedder().encoder(), "shipped").unwrap().finish(IndexKind::Exact).unwrap();
    assert!(mmplace::encoder_recorded(&extended));
    assert_eq!(extended.encoder().unwrap().label, "shipped");
}

/// A clock that advances by 1 per reading (per thread, so tests do not share it).
fn tick() -> f64 {
    thread_local!(static NOW: std::cell::Cell<f64> = const { std::cell::Cell::new(100.0) });
    NOW.with(|t| {
        let v = t.get();
        t.set(v + 1.0);
        v
    })
}

#[test]
fn a_clock_times_each_stage_that_ran_and_only_those() {
    let (config, bytes, poses) = capture();
    let timings = |pipeline: &mut Pipeline| {
        let mut out = Vec::new();
        pipeline
            .push(&bytes, &mut |f| {
                out.push(f.timings);
                Ok(())
            })
            .unwrap();
        out
    };
    let mut full = Pipeline::new(config.clone(), PipelineOptions::default(), Some(embedder())).unwrap();
    assert!(timings(&mut full).iter().all(Option::is_none), "no clock, no timings");
    full.set_clock(Some(tick));
    let one = mmplace::StageTimings { heatmap_ms: 1.0, encoder_ms: 1.0, match_ms: 0.0 };
    assert_eq!(timings(&mut full), vec![Some(one); FRAMES], "no map attached: matching took nothing");
    let seen =
        run(&mut Pipeline::new(config.clone(), PipelineOptions::default(), Some(embedder())).unwrap(), &[&bytes]);
    full.attach_map(map_of(&seen, &poses)).unwrap();
    let all = mmplace::StageTimings { match_ms: 1.0, ..one };
    assert_eq!(timings(&mut full), vec![Some(all); FRAMES]);
    let mut heatmaps = Pipeline::new(config, PipelineOptions::default(), None).unwrap();
    heatmaps.set_clock(Some(tick));
    let heatmap_only = mmplace::StageTimings { heatmap_ms: 1.0, encoder_ms: 0.0, match_ms: 0.0 };
    assert_eq!(timings(&mut heatmaps), vec![Some(heatmap_only); FRAMES]);
    heatmaps.set_clock(None);
    assert!(timings(&mut heatmaps).iter().all(Option::is_none));
}
