//! IF → point cloud: CA-CFAR against hand-computed floors, an analytic point target found at
//! its range and angle on both detection paths, and a frame of noise alone giving no points.

use mmplace_core::pointcloud::{
    AngleEstimator, Cfar, Detection, Point, PointCloudError, PointCloudOptions, PointCloudPlan, accumulate,
};
use mmplace_core::{Complex, FrameLayout, Pose, RadarConfig, RawFrame};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

const C: f64 = 299_792_458.0;

#[test]
fn cfar_floor_is_the_mean_of_the_noise_cells_beyond_the_guard_wrapping() {
    let x: Vec<f32> = (0..12).map(|i| i as f32).collect();
    let cfar = Cfar { guard: 1, noise: 2, lower_bound: 0.5 };
    let mut floor = Vec::new();
    cfar.noise_floor(&x, &mut floor);
    // Cell 0: noise cells −3, −2 (= 9, 10) and +2, +3.
    assert_eq!(floor[0], (9.0 + 10.0 + 2.0 + 3.0) / 4.0);
    // Cell 5: 2, 3 and 7, 8.
    assert_eq!(floor[5], (2.0 + 3.0 + 7.0 + 8.0) / 4.0);
    // A line shorter than the kernel wraps around itself, as scipy's "wrap" mode.
    let short = [1.0f32, 3.0];
    let cfar = Cfar { guard: 4, noise: 16, lower_bound: 1.5 };
    cfar.noise_floor(&short, &mut floor);
    assert_eq!(floor, vec![2.0, 2.0]);
}

#[test]
fn cfar_floor_matches_a_naive_wrapped_sum_on_long_lines() {
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let normal = Normal::new(0.0f32, 3.0).expect("normal");
    for n in [41usize, 42, 64, 1024] {
        let x: Vec<f32> = (0..n).map(|_| normal.sample(&mut rng)).collect();
        let cfar = Cfar { guard: 4, noise: 16, lower_bound: 1.5 };
        let mut floor = Vec::new();
        cfar.noise_floor(&x, &mut floor);
        for (i, &f) in floor.iter().enumerate() {
            let at = |o: isize| f64::from(x[(i as isize + o).rem_euclid(n as isize) as usize]);
            let want: f64 = (5..=20).map(|o| at(-o) + at(o)).sum::<f64>() / 32.0;
            assert!((f64::from(f) - want).abs() < 1e-5, "n {n}, cell {i}: {f} vs {want}");
        }
    }
}

#[test]
fn cfar_detects_a_spike_and_not_a_flat_floor() {
    let mut x = vec![3.0f32; 64];
    x[20] = 7.0;
    let cfar = Cfar::OPENRADAR_RANGE;
    let (mut floor, mut mask) = (Vec::new(), Vec::new());
    cfar.detect(&x, &mut floor, &mut mask);
    let hits: Vec<usize> = mask.iter().enumerate().filter(|p| *p.1).map(|p| p.0).collect();
    assert_eq!(hits, vec![20]);
    x[20] = 3.0 + 2.4; // below floor + 2.5
    cfar.detect(&x, &mut floor, &mut mask);
    assert!(mask.iter().all(|&m| !m));
}

/// The benchmark radar with `loops` loops.
fn config(loops: usize) -> RadarConfig {
    RadarConfig { loops_per_frame: loops, ..RadarConfig::awr1642_paper() }
}

/// One frame: complex Gaussian noise of `sigma` counts per component plus, when given, a point
/// target at (range m, azimuth rad) of `amplitude` counts — the beat tone of every chirp with
/// the element phase −π·v·sin θ of virtual antenna v.
fn frame(cfg: &RadarConfig, target: Option<(f64, f64, f64)>, sigma: f64, seed: u64) -> RawFrame {
    moving_frame(cfg, target, 0.0, sigma, seed)
}

/// [`frame`] with the target's phase advancing by `loop_phase` radians from loop to loop (its
/// Doppler), the same for both transmitters' chirps of a loop.
fn moving_frame(
    cfg: &RadarConfig,
    target: Option<(f64, f64, f64)>,
    loop_phase: f64,
    sigma: f64,
    seed: u64,
) -> RawFrame {
    let layout = FrameLayout::new(cfg).expect("layout");
    let mut f = RawFrame::zeroed(&layout);
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let noise = Normal::new(0.0, sigma).expect("normal");
    for lp in 0..layout.loops() {
        for slot in 0..layout.chirps_per_loop() {
            for rx in 0..layout.rx() {
                let v = layout.virtual_antenna(slot, rx) as f64;
                for n in 0..layout.samples() {
                    let (mut re, mut im) = (noise.sample(&mut rng), noise.sample(&mut rng));
                    if let Some((range, az, amp)) = target {
                        let fb = 2.0 * cfg.slope_hz_per_s * range / C;
                        let ph = 2.0 * std::f64::consts::PI * fb * n as f64 / cfg.sample_rate_hz
                            - std::f64::consts::PI * v * az.sin()
                            + loop_phase * lp as f64;
                        re += amp * ph.cos();
                        im += amp * ph.sin();
                    }
                    f.set_sample(&layout, lp, slot, rx, n, Complex::new(re.round() as i16, im.round() as i16));
                }
            }
        }
    }
    f
}

fn points(cfg: &RadarConfig, options: &PointCloudOptions, f: &RawFrame) -> Vec<Point> {
    let mut plan = PointCloudPlan::new(cfg, options).expect("plan");
    let mut out = Vec::new();
    plan.compute(f, &mut out).expect("points");
    out
}

#[test]
fn both_paths_find_an_analytic_point_target_where_it_is() {
    let (range, az) = (12.3, 20f64.to_radians());
    let want = (range * az.cos(), range * az.sin());
    for (detection, estimator, loops) in [
        (Detection::RangeAzimuth, AngleEstimator::Fft, 2),
        (Detection::RangeDoppler, AngleEstimator::Fft, 2),
        (Detection::RangeDoppler, AngleEstimator::Bartlett, 2),
        (Detection::RangeDoppler, AngleEstimator::Capon, 8),
        (Detection::RangeAzimuth, AngleEstimator::Fft, 8),
    ] {
        let cfg = config(loops);
        let f = frame(&cfg, Some((range, az, 200.0)), 20.0, 7);
        let options = PointCloudOptions { detection, angle_estimator: estimator, ..PointCloudOptions::default() };
        let found = points(&cfg, &options, &f);
        // The strongest point is the target: within a range bin (4.9 cm) and the angle grid
        // (2/64 in sin θ ≈ 1.9° at 20°, 1° for the scanned estimators) of it.
        let best = found.iter().max_by(|a, b| a.snr.total_cmp(&b.snr)).expect("a point");
        let err = (f64::from(best.x_m) - want.0).hypot(f64::from(best.y_m) - want.1);
        assert!(err < 0.05 + range * 0.035, "{detection:?}/{estimator:?}: {best:?} vs {want:?} ({err} m)");
        assert!((f64::from(best.range_m()) - range).abs() < 0.05, "{detection:?}: range {}", best.range_m());
        assert!(best.velocity_m_per_s.abs() < 1e-6, "a static target has no Doppler: {best:?}");
        // On the range–azimuth map every other detection is a sidelobe of it, near its range (the
        // range FFT's Blackman sidelobes are far below the bound, the angle FFT's are not). The
        // range–Doppler path's Σ of 8 log2 magnitudes has a noise spread of about 2.6 against
        // OpenRadar's bound of 2.5: it lets noise through (see the module's text).
        for p in found.iter().filter(|_| detection == Detection::RangeAzimuth) {
            assert!((f64::from(p.range_m()) - range).abs() < 0.5, "{detection:?}: a point away from the target {p:?}");
        }
    }
}

#[test]
fn a_receding_target_has_a_positive_speed_of_its_doppler_bin() {
    // 8 loops; the phase advancing by 2π/8 per loop is Doppler bin +1, and −2π/8 bin −1.
    let cfg = config(8);
    let options = PointCloudOptions { detection: Detection::RangeDoppler, ..PointCloudOptions::default() };
    for (step, bins) in [(1.0, 1.0), (-1.0, -1.0)] {
        let f = moving_frame(&cfg, Some((9.0, 0.0, 200.0)), step * 2.0 * std::f64::consts::PI / 8.0, 20.0, 3);
        let found = points(&cfg, &options, &f);
        let best = found.iter().max_by(|a, b| a.snr.total_cmp(&b.snr)).expect("a point");
        let want = bins * cfg.velocity_resolution_m_per_s();
        assert!((f64::from(best.velocity_m_per_s) - want).abs() < 1e-4, "{best:?}: want {want} m/s");
        assert!((f64::from(best.range_m()) - 9.0).abs() < 0.05, "{best:?}");
    }
}

#[test]
fn noise_alone_gives_no_points_on_the_range_azimuth_path() {
    let cfg = config(2);
    let mut total = 0;
    for seed in 0..3 {
        let f = frame(&cfg, None, 20.0, 100 + seed);
        total += points(&cfg, &PointCloudOptions::default(), &f).len();
    }
    // Per cell both CFAR masks pass with probability ≈ 1e-8 · 1e-2 for Rayleigh noise.
    assert_eq!(total, 0, "false alarms on pure noise");
}

#[test]
fn a_wrong_frame_size_and_bad_options_are_errors() {
    let cfg = config(2);
    let mut plan = PointCloudPlan::new(&cfg, &PointCloudOptions::default()).expect("plan");
    let short = RawFrame { index: 0, words: vec![0; 10] };
    assert!(matches!(plan.compute(&short, &mut Vec::new()), Err(PointCloudError::FrameSize { got: 10, .. })));
    let refused = |o: PointCloudOptions, what: &str| match PointCloudPlan::new(&cfg, &o) {
        Err(PointCloudError::Options(m)) => assert!(m.contains(what), "{m}"),
        other => panic!("{o:?}: {other:?}"),
    };
    refused(PointCloudOptions { angle_bins: 7, ..PointCloudOptions::default() }, "angle bins");
    refused(PointCloudOptions { max_range_m: Some(f64::NAN), ..PointCloudOptions::default() }, "range limits");
    let huge = Cfar { guard: usize::MAX, noise: 16, lower_bound: 1.0 };
    refused(PointCloudOptions { range_cfar: huge, ..PointCloudOptions::default() }, "range CFAR");
    // The floor itself never overflows on such counts.
    let mut floor = Vec::new();
    Cfar { guard: usize::MAX, noise: usize::MAX, lower_bound: 0.0 }.noise_floor(&[1.0, 2.0, 3.0], &mut floor);
    assert_eq!(floor.len(), 3);
}

#[test]
fn accumulation_moves_points_by_the_odometry() {
    // A landmark at world (10, 5) seen from two poses lands on one point in the last frame.
    let world = (10.0f64, 5.0f64);
    let seen_from = |pose: Pose| {
        let (dx, dy) = (world.0 - pose.x_m, world.1 - pose.y_m);
        let (s, c) = pose.yaw_deg.to_radians().sin_cos();
        Point { x_m: (dx * c + dy * s) as f32, y_m: (-dx * s + dy * c) as f32, velocity_m_per_s: 0.0, snr: 1.0 }
    };
    let (a, b) = (Pose::new(0.0, 0.0, 0.0), Pose::new(2.0, 1.0, 30.0));
    let (pa, pb) = ([seen_from(a)], [seen_from(b)]);
    let mut out = Vec::new();
    accumulate([(a, &pa[..]), (b, &pb[..])], b, &mut out);
    assert_eq!(out.len(), 2);
    for p in &out {
        assert!((p.x_m - pb[0].x_m).abs() < 1e-4 && (p.y_m - pb[0].y_m).abs() < 1e-4, "{p:?} vs {:?}", pb[0]);
    }
}
