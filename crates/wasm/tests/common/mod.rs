//! The golden file the browser suite and the native suite both check against
//! (`tests/fixtures/browser/`): the native pipeline's results on the fixtures, written with
//! `MMPLACE_BLESS=1 cargo test -p mmplace-wasm --test golden_native`. Its job is to show the
//! browser computes what native code does; that the native numbers are right is shown by the
//! core's tests against analytic targets and the independent Python reference.

#![allow(dead_code)]

use serde::{Deserialize, Serialize};

pub const CFG: &[u8] = include_bytes!("../../../../tests/fixtures/point_targets.cfg");
pub const CAPTURE: &[u8] = include_bytes!("../../../../tests/fixtures/point_targets.bin");
pub const PAPER_CFG: &[u8] = include_bytes!("../../../../tests/fixtures/browser/paper_targets.cfg");
pub const PAPER_CAPTURE: &[u8] = include_bytes!("../../../../tests/fixtures/browser/paper_targets.bin");
pub const UART: &[u8] = include_bytes!("../../../../tests/fixtures/browser/uart_stream.bin");
pub const GOLDEN_JSON: &str = include_str!("../../../../tests/fixtures/browser/golden.json");
pub const CAPTURE_HEATMAP0: &[u8] = include_bytes!("../../../../tests/fixtures/browser/capture_heatmap0.f32");
pub const UART_HEATMAP0: &[u8] = include_bytes!("../../../../tests/fixtures/browser/uart_heatmap0.f32");
pub const MAP: &[u8] = include_bytes!("../../../../tests/fixtures/browser/map.bin");

/// Descriptors may differ by this much between machines (FFT and convolution kernels differ
/// between SIMD instruction sets; the bound).
pub const DESCRIPTOR_TOL: f32 = 1e-5;
/// Heatmap values may differ by this fraction of the heatmap's peak.
pub const HEATMAP_REL_TOL: f32 = 1e-5;

#[derive(Debug, Serialize, Deserialize, PartialEq)]
pub struct Golden {
    /// `RadarConfig::to_json` of the fixture `.cfg`.
    pub config_json: String,
    pub frame_bytes: usize,
    pub heatmap_shape: [usize; 2],
    /// Capture frames the fixture gives.
    pub capture_frames: u64,
    /// Descriptors of every frame of `paper_targets.bin` with the shipped encoder.
    pub descriptors: Vec<Vec<f32>>,
    /// Entries of the 3 best matches of each descriptor in the map of all of them.
    pub match_entries: Vec<Vec<usize>>,
    pub match_distances: Vec<Vec<f32>>,
    /// Frame numbers the UART stream delivers, and its counters.
    pub uart_frames: Vec<u64>,
    pub uart_resyncs: u64,
    pub uart_dropped_bytes: u64,
    pub uart_frame_number_gaps: u64,
    /// TLV 1 points of the first UART frame: x, y, z, doppler.
    pub uart_points: Vec<[f32; 4]>,
    /// The RP-HC panorama of [`turntable_sweep`]: its frames, their placed azimuths, and its
    /// descriptor with the shipped encoder over the panorama's rows.
    pub panorama_frames: usize,
    pub panorama_azimuths_deg: Vec<f64>,
    pub panorama_descriptor: Vec<f32>,
}

pub fn golden() -> Golden {
    serde_json::from_str(GOLDEN_JSON).expect("golden.json parses")
}

pub fn f32s(bytes: &[u8]) -> Vec<f32> {
    bytes.chunks_exact(4).map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]])).collect()
}

/// The place map entry `i` of the fixture map is recorded at.
pub fn place_xy(i: usize) -> (f64, f64) {
    (2.5 * i as f64, -1.0 + 0.5 * i as f64)
}

pub fn assert_heatmap_close(what: &str, got: &[f32], want: &[f32]) {
    assert_eq!(got.len(), want.len(), "{what}: length");
    let peak = want.iter().fold(0f32, |m, v| m.max(v.abs()));
    assert!(peak > 0.0, "{what}: the golden heatmap is all zero");
    for (i, (g, w)) in got.iter().zip(want).enumerate() {
        assert!((g - w).abs() <= HEATMAP_REL_TOL * peak, "{what}: value {i} is {g}, golden {w} (peak {peak})");
    }
}

pub fn assert_descriptor_close(what: &str, got: &[f32], want: &[f32]) {
    assert_eq!(got.len(), want.len(), "{what}: length");
    for (i, (g, w)) in got.iter().zip(want).enumerate() {
        assert!((g - w).abs() <= DESCRIPTOR_TOL, "{what}: component {i} is {g}, golden {w}");
    }
}

/// Uniform [0, 1) from a 64-bit LCG seeded with `seed`: the suites' test data, the same in
/// native code and in the browser, without a dependency.
pub fn uniform(seed: u64) -> impl FnMut() -> f64 {
    let mut state = seed;
    move || {
        state = state.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        (state >> 11) as f64 / (1u64 << 53) as f64
    }
}

/// One sweep of a turntable over a scene of point targets, rendered analytically (the
/// 8-element array's factor in sin θ, a Gaussian in range): the heatmaps (64 × 768) and the
/// turntable's angle of each. Deterministic, so native code and the browser render the same.
pub fn turntable_sweep() -> Vec<(Vec<f32>, f64)> {
    const A: usize = 64;
    const R: usize = 768;
    let mut next = uniform(12345);
    let targets: Vec<(f64, f64, f64)> =
        (0..60).map(|_| (20.0 + 480.0 * next(), -175.0 + 350.0 * next(), 0.2 + next())).collect();
    // −90° to +90°: accelerating, cruising at 15° a frame, braking, then resting at the stop.
    let angles =
        [-90.0, -87.0, -78.0, -64.0, -49.0, -34.0, -19.0, -4.0, 11.0, 26.0, 41.0, 56.0, 71.0, 83.0, 89.0, 90.0, 90.0];
    angles
        .iter()
        .map(|&psi| {
            let mut h = vec![0.002f32; A * R];
            for &(bin, azimuth, power) in &targets {
                let theta = (azimuth - psi).to_radians();
                if theta.abs() >= std::f64::consts::FRAC_PI_2 {
                    continue;
                }
                for i in 0..A {
                    let s = 2.0 * (A as f64 / 2.0 - i as f64) / A as f64;
                    let u = std::f64::consts::PI * (s - theta.sin()) / 2.0;
                    let af = if u.sin().abs() < 1e-12 { 1.0 } else { ((8.0 * u).sin() / (8.0 * u.sin())).abs() };
                    for k in (bin as usize).saturating_sub(4)..=((bin as usize) + 4).min(R - 1) {
                        let d = k as f64 - bin;
                        h[i * R + k] += (power * af * theta.cos() * (-0.5 * d * d).exp()) as f32;
                    }
                }
            }
            (h, psi)
        })
        .collect()
}
