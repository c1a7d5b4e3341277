//! An analytic point target peaks where the FMCW formulas say it must.
#![allow(clippy::unwrap_used, missing_docs)]

mod common;

use common::{Rng, encode_capture, point_target, quantise};
use mmplace_core::{AdcFormat, CaptureReader, HeatmapOptions, HeatmapPlan, IqOrder, LvdsLanes, RadarConfig, RawFrame};
use std::io::Cursor;

/// (row, column) of the peak of the heatmap of one frame holding a target at (range, sin θ).
fn peak(cfg: &RadarConfig, options: &HeatmapOptions, range_m: f64, sin_theta: f64) -> (usize, usize) {
    let mut rng = Rng(7);
    let noise: Vec<f64> = (0..cfg.words_per_frame()).map(|_| 30.0 * rng.uniform()).collect();
    let bytes = encode_capture(cfg, 1, |_, lp, slot, rx, n| {
        let tx = cfg.chirp_tx[slot] as usize;
        let z = point_target(cfg, range_m, sin_theta, 3000.0, tx, rx, n);
        let k = ((lp * cfg.chirp_tx.len() + slot) * 4 + rx) * cfg.adc_samples + n;
        let z = num_complex::Complex64::new(z.re + noise[k % noise.len()], z.im - noise[(k * 7) % noise.len()]);
        quantise(z)
    });
    let mut reader = CaptureReader::new(Cursor::new(bytes), cfg).unwrap();
    let mut frame = RawFrame::zeroed(reader.layout());
    assert!(reader.read_frame(&mut frame).unwrap());
    let mut plan = HeatmapPlan::new(cfg, options).unwrap();
    let mut out = plan.new_heatmap();
    plan.compute(&frame, &mut out).unwrap();
    out.argmax()
}

fn expected(cfg: &RadarConfig, options: &HeatmapOptions, range_m: f64, sin_theta: f64) -> (f64, f64) {
    let nfft = options.range_fft_size.unwrap_or(cfg.adc_samples.next_power_of_two());
    let spacing = 299_792_458.0 * cfg.sample_rate_hz / (2.0 * cfg.slope_hz_per_s * nfft as f64);
    let a = options.angle_bins as f64;
    (a / 2.0 - a * sin_theta / 2.0, range_m / spacing)
}

fn check(cfg: &RadarConfig, options: &HeatmapOptions, targets: &[(f64, f64)]) {
    for &(range_m, sin_theta) in targets {
        let (row, col) = peak(cfg, options, range_m, sin_theta);
        let (er, ec) = expected(cfg, options, range_m, sin_theta);
        assert!(
            (row as f64 - er).abs() <= 1.0 && (col as f64 - ec).abs() <= 1.0,
            "target at {range_m} m, sin θ {sin_theta}: peak at row {row} col {col}, expected row {er:.1} col {ec:.1} \
             ({:?}, {:?}, tx order {:?})",
            cfg.lanes,
            cfg.iq_order,
            cfg.chirp_tx
        );
    }
}

const TARGETS: [(f64, f64); 6] = [(3.0, 0.0), (7.3, 0.5), (12.9, -0.4), (20.0, 0.8), (28.4, -0.75), (1.2, 0.25)];

#[test]
fn paper_config_both_iq_orders_both_tx_orders() {
    let options = HeatmapOptions::default();
    for iq in [IqOrder::IFirst, IqOrder::QFirst] {
        for tx_order in [vec![0u8, 1], vec![1, 0]] {
            let cfg =
                RadarConfig { iq_order: iq, chirp_tx: tx_order, loops_per_frame: 8, ..RadarConfig::awr1642_paper() };
            check(&cfg, &options, &TARGETS);
        }
    }
}

#[test]
fn sdk_config_with_padding_and_4_lane_layout() {
    let options =
        HeatmapOptions { angle_bins: 128, range_bins: 256, range_fft_size: Some(512), ..HeatmapOptions::default() };
    for lanes in [LvdsLanes::Two, LvdsLanes::Four] {
        for iq in [IqOrder::IFirst, IqOrder::QFirst] {
            let cfg = RadarConfig { lanes, iq_order: iq, loops_per_frame: 4, ..RadarConfig::awr1642_sdk_default() };
            check(&cfg, &options, &[(2.0, 0.1), (3.5, -0.6), (5.0, 0.45)]);
        }
    }
}

#[test]
fn wrong_iq_order_mirrors_the_target() {
    // Reading a Q-first capture as I-first conjugates it (up to a factor j): range bin k goes
    // to N − k, so the peak must NOT be where the target is. This shows the test can fail.
    let written = RadarConfig { iq_order: IqOrder::QFirst, loops_per_frame: 4, ..RadarConfig::awr1642_sdk_default() };
    let options = HeatmapOptions { range_bins: 256, ..HeatmapOptions::default() };
    let bytes = encode_capture(&written, 1, |_, _, slot, rx, n| {
        quantise(point_target(&written, 3.0, 0.3, 3000.0, written.chirp_tx[slot] as usize, rx, n))
    });
    let read_as = RadarConfig { iq_order: IqOrder::IFirst, ..written.clone() };
    let mut reader = CaptureReader::new(Cursor::new(bytes), &read_as).unwrap();
    let mut frame = RawFrame::zeroed(reader.layout());
    reader.read_frame(&mut frame).unwrap();
    let mut plan = HeatmapPlan::new(&read_as, &options).unwrap();
    let mut out = plan.new_heatmap();
    plan.compute(&frame, &mut out).unwrap();
    let (row, col) = out.argmax();
    let (er, ec) = expected(&written, &options, 3.0, 0.3);
    assert!((col as f64 - (256.0 - ec)).abs() <= 1.5, "col {col}");
    assert!((row as f64 - er).abs() > 2.0);
}

#[test]
fn real_adc_data_uses_the_positive_half_of_the_spectrum() {
    let cfg = RadarConfig { adc_format: AdcFormat::Real, loops_per_frame: 4, ..RadarConfig::awr1642_sdk_default() };
    let options = HeatmapOptions { range_bins: 128, ..HeatmapOptions::default() };
    // A real signal is cos(·): its positive-frequency image carries the range and the angle.
    let bytes = encode_capture(&cfg, 1, |_, _, slot, rx, n| {
        let z = point_target(&cfg, 4.0, -0.2, 3000.0, cfg.chirp_tx[slot] as usize, rx, n);
        (z.re.round() as i16, 0)
    });
    let mut reader = CaptureReader::new(Cursor::new(bytes), &cfg).unwrap();
    let mut frame = RawFrame::zeroed(reader.layout());
    reader.read_frame(&mut frame).unwrap();
    let mut plan = HeatmapPlan::new(&cfg, &options).unwrap();
    let mut out = plan.new_heatmap();
    plan.compute(&frame, &mut out).unwrap();
    let (row, col) = out.argmax();
    let (er, ec) = expected(&cfg, &options, 4.0, -0.2);
    assert!((row as f64 - er).abs() <= 1.0 && (col as f64 - ec).abs() <= 1.0, "({row},{col}) vs ({er},{ec})");
    // And more than 128 bins of a 256-point real FFT is refused.
    let too_many = HeatmapOptions { range_bins: 129, ..HeatmapOptions::default() };
    assert!(HeatmapPlan::new(&cfg, &too_many).is_err());
}

#[test]
fn axes_report_the_target_position() {
    let cfg = RadarConfig { loops_per_frame: 4, ..RadarConfig::awr1642_paper() };
    let options = HeatmapOptions::default();
    let plan = HeatmapPlan::new(&cfg, &options).unwrap();
    let (row, col) = peak(&cfg, &options, 10.0, 0.5);
    let axes = plan.axes();
    assert!((axes.range_m[col] - 10.0).abs() < 0.05, "{}", axes.range_m[col]);
    assert!((axes.azimuth_deg()[row] - 30.0).abs() < 2.0, "{}", axes.azimuth_deg()[row]);
    assert_eq!(axes.azimuth_sin[32], 0.0);
    assert_eq!(axes.azimuth_sin[0], 1.0);
}
