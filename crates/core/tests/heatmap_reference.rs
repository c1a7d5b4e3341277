//! The fast heatmap (chirps summed first, FFTs) equals a naive per-chirp DFT implementation of
//! the paper's formula, for every option and layout.
#![allow(clippy::unwrap_used, missing_docs)]

mod common;

use common::{Rng, encode_capture, point_target, quantise, small_config};
use mmplace_core::heatmap::{Integration, Normalisation, Scale, Window};
use mmplace_core::{
    AdcFormat, CaptureReader, Complex32, HeatmapOptions, HeatmapPlan, IqOrder, LvdsLanes, RadarConfig, RawFrame,
};
use num_complex::Complex64;
use std::f64::consts::PI;
use std::io::Cursor;

type Samples = Vec<Vec<Vec<Vec<(i16, i16)>>>>; // [loop][slot][rx][n]

fn random_samples(cfg: &RadarConfig, seed: u64) -> Samples {
    let mut rng = Rng(seed);
    let n_rx = cfg.num_rx();
    (0..cfg.loops_per_frame)
        .map(|_| {
            (0..cfg.chirp_tx.len())
                .map(|slot| {
                    (0..n_rx)
                        .map(|rx| {
                            (0..cfg.adc_samples)
                                .map(|n| {
                                    let t = point_target(cfg, 1.7, 0.35, 2000.0, cfg.chirp_tx[slot] as usize, rx, n)
                                        + point_target(cfg, 3.1, -0.5, 900.0, cfg.chirp_tx[slot] as usize, rx, n);
                                    let z =
                                        t + Complex64::new(400.0 * rng.uniform() + 150.0, 400.0 * rng.uniform() - 80.0);
                                    let (i, q) = quantise(z);
                                    if cfg.adc_format.is_complex() { (i, q) } else { (i, 0) }
                                })
                                .collect()
                        })
                        .collect()
                })
                .collect()
        })
        .collect()
}

fn window(kind: Window, n: usize) -> Vec<f64> {
    (0..n)
        .map(|i| {
            let x = 2.0 * PI * i as f64 / (n - 1) as f64;
            match kind {
                Window::None => 1.0,
                Window::Hann => 0.5 - 0.5 * x.cos(),
                Window::Blackman => 0.42 - 0.5 * x.cos() + 0.08 * (2.0 * x).cos(),
            }
        })
        .collect()
}

fn dft(x: &[Complex64], size: usize) -> Vec<Complex64> {
    (0..size)
        .map(|k| {
            x.iter()
                .enumerate()
                .map(|(n, &v)| v * Complex64::from_polar(1.0, -2.0 * PI * (k * n) as f64 / size as f64))
                .sum()
        })
        .collect()
}

/// H[row][k] straight from the formula: per chirp (loop), range DFT per virtual antenna, angle
/// DFT per range bin, then |Σ| (coherent) or Σ|·| (non-coherent); fftshift rows.
fn naive(cfg: &RadarConfig, o: &HeatmapOptions, s: &Samples) -> Vec<f64> {
    let n = cfg.adc_samples;
    let nfft = o.range_fft_size.unwrap_or(n.next_power_of_two());
    let n_rx = cfg.num_rx();
    let txs = cfg.tx_used();
    let v_count = n_rx * txs.len();
    let w = window(o.window, n);
    let (a, r) = (o.angle_bins, o.range_bins);
    let mut coherent = vec![Complex64::default(); a * r];
    let mut magnitude = vec![0.0; a * r];
    for chirps in s {
        let mut spectra = vec![vec![Complex64::default(); nfft]; v_count];
        for (slot, block) in chirps.iter().enumerate() {
            let rank = txs.iter().position(|&t| t == cfg.chirp_tx[slot]).unwrap();
            for (rx, samples) in block.iter().enumerate() {
                let x: Vec<Complex64> = samples.iter().map(|&(i, q)| Complex64::new(i as f64, q as f64)).collect();
                let mean = if o.remove_dc { x.iter().sum::<Complex64>() / n as f64 } else { Complex64::default() };
                let x: Vec<Complex64> = x.iter().zip(&w).map(|(&z, &w)| (z - mean) * w).collect();
                for (acc, z) in spectra[rank * n_rx + rx].iter_mut().zip(dft(&x, nfft)) {
                    *acc += z;
                }
            }
        }
        for k in 0..r {
            let column: Vec<Complex64> = (0..v_count)
                .map(|v| {
                    let c = o
                        .calibration
                        .as_ref()
                        .map_or(Complex64::new(1.0, 0.0), |c| Complex64::new(c[v].re as f64, c[v].im as f64));
                    spectra[v][k] * c
                })
                .collect();
            let ang = dft(&column, a);
            for row in 0..a {
                let z = ang[(row + a / 2) % a];
                coherent[row * r + k] += z;
                magnitude[row * r + k] += z.norm();
            }
        }
    }
    let mut h: Vec<f64> = match o.integration {
        Integration::Coherent => coherent.iter().map(|z| z.norm()).collect(),
        Integration::NonCoherent => magnitude,
    };
    for row in 0..a {
        for k in 0..o.zero_near_range_bins {
            h[row * r + k] = 0.0;
        }
    }
    if o.normalisation == Normalisation::FrameMax {
        let max = h.iter().cloned().fold(0.0, f64::max);
        h.iter_mut().for_each(|x| *x /= max);
    }
    if o.scale == Scale::Decibel {
        h.iter_mut().for_each(|x| *x = 20.0 * x.max(1e-300).log10());
    }
    h
}

fn fast(cfg: &RadarConfig, o: &HeatmapOptions, s: &Samples) -> Vec<f32> {
    let bytes = encode_capture(cfg, 1, |_, lp, slot, rx, n| s[lp][slot][rx][n]);
    let mut reader = CaptureReader::new(Cursor::new(bytes), cfg).unwrap();
    let mut frame = RawFrame::zeroed(reader.layout());
    assert!(reader.read_frame(&mut frame).unwrap());
    let mut plan = HeatmapPlan::new(cfg, o).unwrap();
    let mut out = plan.new_heatmap();
    plan.compute(&frame, &mut out).unwrap();
    // A second frame through the same plan must give the same result (buffers reused cleanly).
    let first = out.values.clone();
    plan.compute(&frame, &mut out).unwrap();
    assert_eq!(first, out.values);
    out.values
}

fn assert_close(cfg: &RadarConfig, o: &HeatmapOptions, seed: u64) {
    let s = random_samples(cfg, seed);
    let reference = naive(cfg, o, &s);
    let got = fast(cfg, o, &s);
    assert_eq!(reference.len(), got.len());
    if o.scale == Scale::Decibel {
        let worst = reference.iter().zip(&got).map(|(r, g)| (r - *g as f64).abs()).fold(0.0, f64::max);
        assert!(worst < 1e-3, "dB error {worst} for {o:?}");
    } else {
        let scale = reference.iter().cloned().fold(0.0, f64::max);
        let worst = reference.iter().zip(&got).map(|(r, g)| (r - *g as f64).abs()).fold(0.0, f64::max) / scale;
        assert!(
            worst < 1e-5,
            "relative error {worst:e} for {o:?} on {:?}/{:?}/{:?}",
            cfg.lanes,
            cfg.iq_order,
            cfg.adc_format
        );
    }
}

fn small_options() -> HeatmapOptions {
    HeatmapOptions { angle_bins: 16, range_bins: 48, ..HeatmapOptions::default() }
}

#[test]
fn default_options_match_the_formula() {
    assert_close(&small_config(), &small_options(), 1);
}

#[test]
fn every_option_matches_the_formula() {
    let cfg = small_config();
    let cal: Vec<Complex32> = (0..8).map(|v| Complex32::from_polar(1.0 + 0.05 * v as f32, 0.2 * v as f32)).collect();
    let variants = [
        HeatmapOptions { window: Window::Hann, ..small_options() },
        HeatmapOptions { window: Window::Blackman, remove_dc: true, ..small_options() },
        HeatmapOptions { integration: Integration::NonCoherent, ..small_options() },
        HeatmapOptions { calibration: Some(cal), angle_bins: 32, ..small_options() },
        HeatmapOptions { range_fft_size: Some(128), range_bins: 100, zero_near_range_bins: 3, ..small_options() },
        HeatmapOptions { normalisation: Normalisation::FrameMax, ..small_options() },
        HeatmapOptions { normalisation: Normalisation::FrameMax, scale: Scale::Decibel, ..small_options() },
        HeatmapOptions { angle_bins: 8, range_bins: 64, ..small_options() },
    ];
    for (i, o) in variants.iter().enumerate() {
        assert_close(&cfg, o, 10 + i as u64);
    }
}

#[test]
fn every_layout_matches_the_formula() {
    for lanes in [LvdsLanes::Two, LvdsLanes::Four] {
        for iq in [IqOrder::IFirst, IqOrder::QFirst] {
            for tx in [vec![0u8, 1], vec![1, 0], vec![0, 1, 0]] {
                let cfg = RadarConfig { lanes, iq_order: iq, chirp_tx: tx, ..small_config() };
                assert_close(&cfg, &small_options(), 3);
                assert_close(&cfg, &HeatmapOptions { integration: Integration::NonCoherent, ..small_options() }, 4);
            }
        }
    }
    let real = RadarConfig { adc_format: AdcFormat::Real, ..small_config() };
    assert_close(&real, &HeatmapOptions { range_bins: 32, ..small_options() }, 5);
    let one_tx = RadarConfig { tx_mask: 0b10, chirp_tx: vec![1], ..small_config() };
    assert_close(&one_tx, &HeatmapOptions { angle_bins: 8, ..small_options() }, 6);
    let three_rx = RadarConfig { rx_mask: 0b1110, tx_mask: 0b1, chirp_tx: vec![0], ..small_config() };
    assert_close(&three_rx, &HeatmapOptions { angle_bins: 8, ..small_options() }, 7);
}

#[test]
fn arrays_that_are_not_uniform_are_refused() {
    // RX1 + RX3: elements λ apart with a hole; 2 TX with 2 RX: positions 0, 1, 4, 5.
    for (rx_mask, chirp_tx) in [(0b0101u8, vec![0u8]), (0b0011, vec![0, 1])] {
        let cfg = RadarConfig { rx_mask, chirp_tx, ..small_config() };
        let e = HeatmapPlan::new(&cfg, &small_options()).unwrap_err();
        assert!(e.to_string().contains("array"), "{e}");
    }
}

#[test]
fn every_other_row_of_a_64_bin_heatmap_is_the_32_bin_heatmap() {
    let cfg = small_config();
    let s = random_samples(&cfg, 21);
    let big = fast(&cfg, &HeatmapOptions { angle_bins: 64, range_bins: 48, ..HeatmapOptions::default() }, &s);
    let small = fast(&cfg, &HeatmapOptions { angle_bins: 32, range_bins: 40, ..HeatmapOptions::default() }, &s);
    let big = mmplace_core::Heatmap { angle_bins: 64, range_bins: 48, values: big };
    let resampled = big.resampled(32, 40).unwrap();
    let scale = small.iter().cloned().fold(0.0, f32::max);
    let worst = resampled.values.iter().zip(&small).map(|(a, b)| (a - b).abs()).fold(0.0, f32::max) / scale;
    assert!(worst < 1e-5, "{worst}");
    assert!(big.resampled(24, 40).is_err() && big.resampled(32, 49).is_err());
}
