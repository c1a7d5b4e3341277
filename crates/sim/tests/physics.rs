//! The simulator against the physics: point targets at analytic bins, angular separation,
//! occlusion, the element pattern, Doppler phase, noise level, real-format round trip and
//! determinism.
#![allow(clippy::unwrap_used, missing_docs)]

use glam::DVec2;
use mmplace_core::{CaptureReader, CaptureWriter, Heatmap, HeatmapOptions, HeatmapPlan, RadarConfig, RawFrame};
use mmplace_sim::radar::SceneView;
use mmplace_sim::world::{Kind, ObjectSet, Occluder, Scatterer};
use mmplace_sim::{FrontEndSpec, Pose2, RadarSim};
use num_complex::Complex64;

const C: f64 = 299_792_458.0;

fn config(loops: usize) -> RadarConfig {
    RadarConfig { loops_per_frame: loops, ..RadarConfig::awr1642_paper() }
}

fn quiet() -> FrontEndSpec {
    FrontEndSpec { leakage_dbm: -200.0, dc_offset_rms_codes: 0.0, multipath: false, ..FrontEndSpec::default() }
}

fn point(position: DVec2, rcs_m2: f32) -> Scatterer {
    Scatterer { position, rcs_m2, phase_rad: 0.4, normal: None, specular: 0.0, height_m: 1.0, kind: Kind::Target }
}

fn set(points: &[Scatterer], occluders: &[Occluder]) -> ObjectSet {
    let mut s = ObjectSet::default();
    s.scatterers = points.to_vec();
    s.occluders = occluders.to_vec();
    s.index();
    s
}

/// Simulate one frame from a radar at the origin facing +x (moving at `velocity`).
fn frame(
    cfg: &RadarConfig,
    spec: FrontEndSpec,
    objects: &ObjectSet,
    movers: &[(Scatterer, DVec2)],
    seed: u64,
) -> RawFrame {
    let radar = RadarSim::new(cfg, spec, 11).unwrap();
    let sets = [objects];
    let view = SceneView { sets: &sets, movers };
    let mut echoes = Vec::new();
    radar.echoes(&view, &Pose2::default(), &mut echoes);
    let mut frame = RawFrame::zeroed(radar.layout());
    radar.synthesize(&echoes, &|_| Pose2::default(), 0.0, 0.0, seed, &mut frame);
    frame
}

fn heatmap(cfg: &RadarConfig, f: &RawFrame) -> (Heatmap, HeatmapPlan) {
    let mut plan = HeatmapPlan::new(cfg, &HeatmapOptions::default()).unwrap();
    let mut out = plan.new_heatmap();
    plan.compute(f, &mut out).unwrap();
    (out, plan)
}

/// Expected (row, column) of a target at (range, azimuth) from the FMCW formulas.
fn expected_cell(cfg: &RadarConfig, range_m: f64, azimuth_rad: f64) -> (f64, f64) {
    let spacing = C * cfg.sample_rate_hz / (2.0 * cfg.slope_hz_per_s * 1024.0);
    (32.0 - 32.0 * azimuth_rad.sin(), range_m / spacing)
}

#[test]
fn point_targets_land_at_the_analytic_bins() {
    let cfg = config(4);
    for (range, az_deg) in [(3.0, 0.0), (8.5, 25.0), (14.2, -40.0), (22.0, 10.0), (31.0, -15.0)] {
        let az = f64::to_radians(az_deg);
        let objects = set(&[point(DVec2::from_angle(az) * range, 5.0)], &[]);
        let (h, _) = heatmap(&cfg, &frame(&cfg, quiet(), &objects, &[], 1));
        let (row, col) = h.argmax();
        let (er, ec) = expected_cell(&cfg, range, az);
        assert!(
            (row as f64 - er).abs() <= 1.0 && (col as f64 - ec).abs() <= 1.0,
            "target {range} m {az_deg}°: ({row},{col}) vs ({er:.1},{ec:.1})"
        );
    }
}

#[test]
fn two_targets_at_plus_minus_theta_are_separated() {
    let cfg = config(4);
    let az = 20f64.to_radians();
    let objects = set(&[point(DVec2::from_angle(az) * 10.0, 3.0), point(DVec2::from_angle(-az) * 10.0, 3.0)], &[]);
    let (h, _) = heatmap(&cfg, &frame(&cfg, quiet(), &objects, &[], 2));
    let (_, col) = expected_cell(&cfg, 10.0, az);
    let col = col.round() as usize;
    let column: Vec<f32> = (0..64).map(|r| (col - 1..=col + 1).map(|c| h.get(r, c)).fold(0.0, f32::max)).collect();
    let (left, right) = ((32.0 - 32.0 * az.sin()).round() as usize, (32.0 + 32.0 * az.sin()).round() as usize);
    let peak_l = column[left - 1..=left + 1].iter().cloned().fold(0.0, f32::max);
    let peak_r = column[right - 1..=right + 1].iter().cloned().fold(0.0, f32::max);
    let dip = column[32];
    assert!(dip < 0.5 * peak_l.min(peak_r), "no dip between ±20°: {dip} vs {peak_l}, {peak_r}");
    assert!((peak_l / peak_r - 1.0).abs() < 0.5, "equal targets, unequal peaks {peak_l} {peak_r}");
}

fn peak_near(h: &Heatmap, row: f64, col: f64) -> f32 {
    let (r0, c0) = (row.round() as i64, col.round() as i64);
    let mut best = 0f32;
    for r in (r0 - 2).max(0)..=(r0 + 2).min(63) {
        for c in (c0 - 2).max(0)..=(c0 + 2) {
            best = best.max(h.get(r as usize, c as usize));
        }
    }
    best
}

#[test]
fn a_target_behind_a_wall_disappears() {
    let cfg = config(4);
    let target = point(DVec2::new(12.0, 0.0), 5.0);
    let wall = Occluder { a: DVec2::new(6.0, -3.0), b: DVec2::new(6.0, 3.0), height_m: 3.0 };
    let low_kerb = Occluder { a: DVec2::new(6.0, -3.0), b: DVec2::new(6.0, 3.0), height_m: 0.2 };
    let (er, ec) = expected_cell(&cfg, 12.0, 0.0);
    let (open, _) = heatmap(&cfg, &frame(&cfg, quiet(), &set(&[target], &[]), &[], 3));
    let (walled, _) = heatmap(&cfg, &frame(&cfg, quiet(), &set(&[target], &[wall]), &[], 3));
    let (kerbed, _) = heatmap(&cfg, &frame(&cfg, quiet(), &set(&[target], &[low_kerb]), &[], 3));
    let (p_open, p_wall, p_kerb) = (peak_near(&open, er, ec), peak_near(&walled, er, ec), peak_near(&kerbed, er, ec));
    assert!(p_wall < p_open / 30.0, "occluded target still at {p_wall} vs {p_open}");
    assert!((p_kerb / p_open - 1.0).abs() < 0.05, "a kerb lower than the radar must not hide it");
}

#[test]
fn a_target_off_boresight_is_attenuated_by_the_pattern() {
    let cfg = config(4);
    let spec = quiet();
    let db = |x: f32| 20.0 * f64::from(x).log10();
    let level = |az_deg: f64| {
        let az = az_deg.to_radians();
        let (h, _) =
            heatmap(&cfg, &frame(&cfg, spec.clone(), &set(&[point(DVec2::from_angle(az) * 10.0, 5.0)], &[]), &[], 4));
        let (er, ec) = expected_cell(&cfg, 10.0, az);
        db(peak_near(&h, er, ec))
    };
    let (boresight, off) = (level(0.0), level(70.0));
    // Two-way power ∝ cos^2.5 θ: at 70° that is 2.5·10·log10(cos 70°) = −11.7 dB.
    let model = 2.5 * 10.0 * 70f64.to_radians().cos().log10();
    assert!((off - boresight - model).abs() < 1.5, "70°: {:.1} dB vs model {model:.1} dB", off - boresight);
    let behind = level(150.0 - 360.0);
    assert!(behind - boresight < -50.0, "behind the radar: {:.1} dB", behind - boresight);
}

#[test]
fn a_moving_target_advances_in_phase_by_4_pi_v_t_over_lambda_per_chirp() {
    let cfg = config(16);
    let v = 0.6; // receding, m/s
    let target = point(DVec2::new(8.0, 0.0), 10.0);
    let f = frame(&cfg, quiet(), &set(&[], &[]), &[(target, DVec2::new(v, 0.0))], 5);
    let layout = mmplace_core::FrameLayout::new(&cfg).unwrap();
    // Range bin of the target, then its phase per loop (TX1 chirps, RX1) by a direct DFT.
    let n = cfg.adc_samples;
    let k = (8.0 / (C * cfg.sample_rate_hz / (2.0 * cfg.slope_hz_per_s * n as f64))).round();
    let phases: Vec<f64> = (0..cfg.loops_per_frame)
        .map(|lp| {
            (0..n)
                .map(|s| {
                    let z = f.sample(&layout, lp, 0, 0, s);
                    Complex64::new(f64::from(z.re), f64::from(z.im))
                        * Complex64::from_polar(1.0, -std::f64::consts::TAU * k * s as f64 / n as f64)
                })
                .sum::<Complex64>()
                .arg()
        })
        .collect();
    let steps: Vec<f64> = phases.windows(2).map(|w| mmplace_sim::geometry::wrap_angle(w[1] - w[0])).collect();
    let mean = steps.iter().sum::<f64>() / steps.len() as f64;
    let expected = 4.0 * std::f64::consts::PI * v * cfg.loop_time_s() / cfg.wavelength_m();
    assert!((mean - expected).abs() < 0.02, "phase step {mean:.4} rad, expected {expected:.4}");
}

#[test]
fn thermal_noise_has_the_stated_level() {
    let cfg = config(4);
    let spec = quiet();
    let radar = RadarSim::new(&cfg, spec.clone(), 1).unwrap();
    let f = frame(&cfg, spec.clone(), &set(&[], &[]), &[], 6);
    let var = f.words.iter().map(|&w| f64::from(w).powi(2)).sum::<f64>() / f.words.len() as f64;
    // Complex noise RMS σ splits into σ/√2 per word.
    let per_word = radar.noise_rms_codes() / std::f64::consts::SQRT_2;
    assert!((var.sqrt() / per_word - 1.0).abs() < 0.05, "{} vs {per_word}", var.sqrt());
    assert!((radar.noise_rms_codes() - spec.noise_rms_codes_at_30db).abs() < 1e-9);
}

#[test]
fn written_capture_reads_back_and_gives_the_same_heatmap() {
    let cfg = config(4);
    let objects = set(&[point(DVec2::new(5.0, 2.0), 2.0), point(DVec2::new(15.0, -4.0), 8.0)], &[]);
    let f = frame(&cfg, FrontEndSpec::default(), &objects, &[], 7);
    let mut writer = CaptureWriter::new(Vec::new(), &cfg).unwrap();
    writer.write_frame(&f).unwrap();
    let bytes = writer.finish().unwrap();
    let mut reader = CaptureReader::new(&bytes[..], &cfg).unwrap();
    let mut back = RawFrame::zeroed(reader.layout());
    assert!(reader.read_frame(&mut back).unwrap());
    assert_eq!(back.words, f.words);
    assert_eq!(heatmap(&cfg, &back).0, heatmap(&cfg, &f).0);
}

#[test]
fn same_seed_same_bytes_other_seed_other_noise() {
    let cfg = config(2);
    let objects = set(&[point(DVec2::new(5.0, 1.0), 1.0)], &[]);
    let a = frame(&cfg, FrontEndSpec::default(), &objects, &[], 42);
    let b = frame(&cfg, FrontEndSpec::default(), &objects, &[], 42);
    let c = frame(&cfg, FrontEndSpec::default(), &objects, &[], 43);
    assert_eq!(a, b);
    assert_ne!(a, c);
}

#[test]
fn a_mirror_wall_adds_the_image_method_ghost() {
    use mmplace_sim::world::Mirror;
    let cfg = config(4);
    let target = point(DVec2::new(10.0, 0.0), 5.0);
    let mut objects = set(&[target], &[]);
    // A smooth wall along y = 5 m: the double-bounce ghost sits at the target's mirror image
    // (10, 10): 14.1 m away at 45° to the left.
    objects.mirrors.push(Mirror {
        a: DVec2::new(-20.0, 5.0),
        b: DVec2::new(30.0, 5.0),
        reflectivity: 0.7,
        normal: DVec2::new(0.0, -1.0),
    });
    let with = FrontEndSpec { multipath: true, ..quiet() };
    let without = FrontEndSpec { multipath: false, ..quiet() };
    let (er, ec) = expected_cell(&cfg, 200f64.sqrt(), 45f64.to_radians());
    let (h_with, _) = heatmap(&cfg, &frame(&cfg, with, &objects, &[], 8));
    let (h_without, _) = heatmap(&cfg, &frame(&cfg, without, &objects, &[], 8));
    let (ghost, clean) = (peak_near(&h_with, er, ec), peak_near(&h_without, er, ec));
    assert!(ghost > 30.0 * clean, "ghost {ghost} vs {clean} without multipath");
    // Still weaker than the direct return.
    let (tr, tc) = expected_cell(&cfg, 10.0, 0.0);
    assert!(ghost < peak_near(&h_with, tr, tc));
}

#[test]
fn real_adc_data_puts_the_target_at_the_same_bins() {
    let cfg = RadarConfig { adc_format: mmplace_core::AdcFormat::Real, ..config(4) };
    let az = 15f64.to_radians();
    let objects = set(&[point(DVec2::from_angle(az) * 9.0, 5.0)], &[]);
    let f = frame(&cfg, quiet(), &objects, &[], 9);
    let options = HeatmapOptions { range_bins: 512, ..HeatmapOptions::default() };
    let mut plan = HeatmapPlan::new(&cfg, &options).unwrap();
    let mut h = plan.new_heatmap();
    plan.compute(&f, &mut h).unwrap();
    let (row, col) = h.argmax();
    let (er, ec) = expected_cell(&cfg, 9.0, az);
    assert!((row as f64 - er).abs() <= 1.0 && (col as f64 - ec).abs() <= 1.0, "({row},{col}) vs ({er:.1},{ec:.1})");
}

#[test]
fn noise_follows_the_rx_gain_and_the_adc_clips_at_full_scale() {
    let spec = quiet();
    let loud = RadarConfig { rx_gain_db: 36.0, ..config(2) };
    let r30 = RadarSim::new(&config(2), spec.clone(), 1).unwrap();
    let r36 = RadarSim::new(&loud, spec.clone(), 1).unwrap();
    // +6 dB of gain doubles the noise in codes (20·log10 2 = 6.02).
    assert!((r36.noise_rms_codes() / r30.noise_rms_codes() - 10f64.powf(0.3)).abs() < 1e-9);
    let measured = |cfg: &RadarConfig| {
        let f = frame(cfg, spec.clone(), &set(&[], &[]), &[], 10);
        (f.words.iter().map(|&w| f64::from(w).powi(2)).sum::<f64>() / f.words.len() as f64).sqrt()
    };
    let ratio = measured(&loud) / measured(&config(2));
    assert!((ratio - 2.0).abs() < 0.1, "noise ratio {ratio}");
    // A huge reflector at 3 m saturates: 16-bit words clip at ±32767/−32768, 12-bit at ±2047/−2048.
    let huge = set(&[point(DVec2::new(3.0, 0.0), 1e6)], &[]);
    for (bits, top) in [(16u8, 32767i16), (12, 2047)] {
        let cfg = RadarConfig { adc_bits: bits, ..config(2) };
        let f = frame(&cfg, spec.clone(), &huge, &[], 11);
        assert!(f.words.iter().all(|&w| w <= top && w >= -top - 1));
        assert!(f.words.iter().filter(|&&w| w == top || w == -top - 1).count() > 100, "{bits} bits never clipped");
    }
}
