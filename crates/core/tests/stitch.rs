#![allow(clippy::unwrap_used, missing_docs)]

//! Stitching against scenes rendered analytically: point targets at known azimuths seen through
//! the 8-element virtual array's own array factor, the radar turned by a known schedule.

use mmplace_core::Heatmap;
use mmplace_core::stitch::{
    Blend, Fallback, FrameSummary, Panorama, StitchError, StitchMethod, StitchOptions, Stitcher, estimate_offset,
};

const A: usize = 64;
const R: usize = 768;

/// A target: range bin, azimuth in the vehicle frame (degrees, counter-clockwise), power.
#[derive(Clone, Copy)]
struct Target {
    bin: f64,
    azimuth_deg: f64,
    power: f64,
}

/// A small deterministic generator (no dependency on the code under test).
struct Lcg(u64);
impl Lcg {
    fn next(&mut self) -> f64 {
        self.0 = self.0.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        (self.0 >> 11) as f64 / (1u64 << 53) as f64
    }
}

fn scene(seed: u64, n: usize) -> Vec<Target> {
    let mut g = Lcg(seed);
    (0..n)
        .map(|_| Target { bin: 20.0 + 480.0 * g.next(), azimuth_deg: -175.0 + 350.0 * g.next(), power: 0.2 + g.next() })
        .collect()
}

/// The heatmap of `targets` seen from turntable angle `psi_deg`, the radar `advance_bins`
/// closer to everything (a crude forward motion): |array factor| of 8 elements at λ/2 in
/// sin θ, a Gaussian range response, a noise floor.
fn render(targets: &[Target], psi_deg: f64, advance_bins: f64, noise_seed: u64) -> Heatmap {
    let mut h = Heatmap::zeros(A, R);
    let mut g = Lcg(noise_seed);
    for v in h.values.iter_mut() {
        *v = (0.002 * (1.0 + g.next())) as f32;
    }
    for t in targets {
        let theta = (t.azimuth_deg - psi_deg).to_radians();
        if theta.abs() >= std::f64::consts::FRAC_PI_2 {
            continue;
        }
        let st = theta.sin();
        let bin = t.bin - advance_bins;
        for i in 0..A {
            let s = 2.0 * (A as f64 / 2.0 - i as f64) / A as f64;
            let u = std::f64::consts::PI * (s - st) / 2.0;
            let af = if u.sin().abs() < 1e-12 { 1.0 } else { ((8.0 * u).sin() / (8.0 * u.sin())).abs() };
            let gain = t.power * af * theta.cos();
            let lo = (bin - 4.0).max(0.0) as usize;
            let hi = ((bin + 4.0) as usize).min(R - 1);
            for k in lo..=hi {
                let d = k as f64 - bin;
                h.values[i * R + k] += (gain * (-0.5 * d * d).exp()) as f32;
            }
        }
    }
    h
}

fn summary(h: &Heatmap) -> FrameSummary {
    FrameSummary::new(h, &StitchOptions::default()).unwrap()
}

#[test]
fn the_rotation_between_neighbours_is_recovered_to_under_a_grid_step() {
    let o = StitchOptions::default();
    let targets = scene(1, 60);
    for (k, &(psi, step)) in
        [(-80.0, 14.3), (-20.0, -7.7), (10.0, 3.2), (35.0, 9.6), (0.0, 0.4), (50.0, -15.0)].iter().enumerate()
    {
        let a = summary(&render(&targets, psi, 0.0, 10 + k as u64));
        let b = summary(&render(&targets, psi + step, 0.0, 20 + k as u64));
        let e = estimate_offset(&a, &b, &o, 0.0, o.max_step_deg);
        assert!(e.confident, "step {step}: {e:?}");
        // The beam broadens as 1/cos θ towards the edges, fixed to the radar: a bias towards
        // zero of a few tenths of a degree remains (the grid is 1°).
        assert!((e.angle_deg - step).abs() < 0.75, "step {step}: estimated {}", e.angle_deg);
    }
}

#[test]
fn the_range_shift_follows_the_motion() {
    let o = StitchOptions::default();
    let targets = scene(2, 60);
    let a = summary(&render(&targets, 0.0, 0.0, 1));
    let b = summary(&render(&targets, 5.0, 3.0, 2));
    let e = estimate_offset(&a, &b, &o, 0.0, o.max_step_deg);
    assert!((e.angle_deg - 5.0).abs() < 0.5, "{e:?}");
    assert!((e.range_bins - 3.0).abs() < 0.75, "{e:?}");
}

#[test]
fn an_empty_scene_is_not_a_confident_offset() {
    let o = StitchOptions::default();
    let a = summary(&render(&[], 0.0, 0.0, 1));
    let b = summary(&render(&[], 10.0, 0.0, 2));
    let e = estimate_offset(&a, &b, &o, 0.0, o.max_step_deg);
    assert!(!e.confident, "{e:?}");
}

/// The paper's platform: ±90° sweeps, accelerating and braking, dwelling at the ends.
fn sweep_schedule(frames: usize) -> Vec<f64> {
    // Per 0.1 s frame: 0.3 s dwell, then a trapezoid over 180° (accel 600°/s², 150°/s peak).
    let mut out = Vec::new();
    let (accel, peak) = (600.0, 150.0);
    let ta = peak / accel;
    let tc = (180.0 - peak * ta) / peak;
    let moving = 2.0 * ta + tc;
    let period = moving + 0.3;
    for f in 0..frames {
        let t = f as f64 * 0.1;
        let cycle = (t / period).floor();
        let u = t - cycle * period;
        let dir = if (cycle as i64) % 2 == 0 { 1.0 } else { -1.0 };
        let from = if dir > 0.0 { -90.0 } else { 90.0 };
        let travelled = if u < ta {
            0.5 * accel * u * u
        } else if u < ta + tc {
            0.5 * peak * ta + peak * (u - ta)
        } else if u < moving {
            let w = u - ta - tc;
            0.5 * peak * ta + peak * tc + peak * w - 0.5 * accel * w * w
        } else {
            180.0
        };
        out.push(from + dir * travelled);
    }
    out
}

#[test]
fn a_sweep_becomes_one_panorama_per_cycle_with_the_true_azimuths() {
    let targets = scene(3, 80);
    let psi = sweep_schedule(75);
    let mut st = Stitcher::new(StitchOptions::default()).unwrap();
    let mut panoramas = Vec::new();
    for (f, &p) in psi.iter().enumerate() {
        if let Some(pan) = st.push(&render(&targets, p, 0.0, f as u64), None).unwrap() {
            panoramas.push(pan);
        }
    }
    // 75 frames at 1.75 s per sweep: four complete sweeps (the fifth is under way).
    assert_eq!(panoramas.len(), 4, "{:?}", st.counters());
    for (i, pan) in panoramas.iter().enumerate() {
        assert_eq!(pan.direction, if i % 2 == 0 { 1 } else { -1 });
        for (step, &az) in pan.steps.iter().zip(&pan.azimuths_deg) {
            let truth = psi[step.frame as usize];
            assert!((az - truth).abs() < 3.0, "cycle {i} frame {}: placed at {az:.2}°, truly {truth:.2}°", step.frame);
        }
        assert!((pan.span_deg() - 180.0).abs() < 5.0, "span {}", pan.span_deg());
    }
}

#[test]
fn a_target_lands_at_its_azimuth_and_fixed_steps_miss_it_when_the_speed_varies() {
    // One strong reflector far to the left, over a weak random scene.
    let mut targets = scene(4, 40);
    targets.iter_mut().for_each(|t| t.power *= 0.05);
    targets.push(Target { bin: 200.0, azimuth_deg: 130.0, power: 5.0 });
    let psi = sweep_schedule(20);
    let run = |method| {
        let o = StitchOptions { method, ..StitchOptions::default() };
        let mut st = Stitcher::new(o).unwrap();
        let mut out = None;
        for (f, &p) in psi.iter().enumerate() {
            if let Some(pan) = st.push(&render(&targets, p, 0.0, 100 + f as u64), None).unwrap() {
                out.get_or_insert(pan);
            }
        }
        out.expect("a panorama")
    };
    let peak_azimuth = |pan: &Panorama| {
        let i = pan.values.iter().enumerate().max_by(|a, b| a.1.total_cmp(b.1)).unwrap().0;
        Panorama::row_azimuth_deg(pan.rows, i / pan.range_bins)
    };
    let rp = run(StitchMethod::Relative);
    let fs = run(StitchMethod::Fixed);
    let row_width = 360.0 / rp.rows as f64;
    assert!((peak_azimuth(&rp) - 130.0).abs() <= row_width, "RP peak at {}", peak_azimuth(&rp));
    let err = |pan: &Panorama| {
        pan.steps.iter().zip(&pan.azimuths_deg).map(|(s, a)| (a - psi[s.frame as usize]).abs()).fold(0.0, f64::max)
    };
    assert!(err(&fs) > 3.0 * err(&rp).max(1.0), "FS error {} vs RP {}", err(&fs), err(&rp));
}

#[test]
fn mean_blending_never_exceeds_max_blending() {
    let targets = scene(5, 60);
    let psi = sweep_schedule(20);
    let run = |blend| {
        let mut st = Stitcher::new(StitchOptions { blend, ..StitchOptions::default() }).unwrap();
        psi.iter().enumerate().find_map(|(f, &p)| st.push(&render(&targets, p, 0.0, f as u64), None).unwrap()).unwrap()
    };
    let (max, mean) = (run(Blend::Max), run(Blend::Mean));
    assert_eq!(max.values.len(), mean.values.len());
    assert!(max.values.iter().zip(&mean.values).all(|(a, b)| b <= &(a + 1e-6)));
    assert!(max.values.iter().zip(&mean.values).any(|(a, b)| a - b > 1e-3), "overlaps must differ");
}

#[test]
fn without_a_scene_the_turntable_reading_stands_in() {
    let psi = sweep_schedule(20);
    let mut st = Stitcher::new(StitchOptions::default()).unwrap();
    let mut pan = None;
    for (f, &p) in psi.iter().enumerate() {
        if let Some(x) = st.push(&render(&[], p, 0.0, f as u64), Some(p)).unwrap() {
            pan.get_or_insert(x);
        }
    }
    let pan = pan.expect("the readings still make cycles");
    assert!(st.counters().turntable_fallbacks > 10, "{:?}", st.counters());
    for (step, &az) in pan.steps.iter().zip(&pan.azimuths_deg) {
        assert!((az - psi[step.frame as usize]).abs() < 1e-6);
        if step.frame != pan.first_frame() {
            assert_eq!(step.fallback, Some(Fallback::Turntable));
        }
    }
}

#[test]
fn bad_frames_are_refused_with_where_and_what() {
    let mut st = Stitcher::new(StitchOptions::default()).unwrap();
    st.push(&render(&scene(6, 10), 0.0, 0.0, 1), None).unwrap();
    let mut h = render(&scene(6, 10), 5.0, 0.0, 2);
    h.values[3 * R + 7] = f32::NAN;
    let e = st.push(&h, None).unwrap_err();
    assert!(matches!(&e, StitchError::Frame { frame: 1, what } if what.contains("angle 3, range 7")), "{e}");
    let e = st.push(&Heatmap::zeros(A, 100), None).unwrap_err();
    assert!(e.to_string().contains("100 range bins"), "{e}");
    let e = st.push(&render(&[], 0.0, 0.0, 3), Some(f64::INFINITY)).unwrap_err();
    assert!(e.to_string().contains("not finite"), "{e}");
    // What came before is kept: the next good frame goes on from frame 0.
    assert!(st.push(&render(&scene(6, 10), 8.0, 0.0, 4), None).is_ok());
    assert_eq!(st.counters().frames, 2);
}
