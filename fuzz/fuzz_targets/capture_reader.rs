//! Any bytes under a few layouts: frames read or an error, heatmaps finite.
#![no_main]

use libfuzzer_sys::fuzz_target;
use mmplace_core::{AdcFormat, CaptureReader, HeatmapOptions, HeatmapPlan, IqOrder, LvdsLanes, RadarConfig, RawFrame};

fuzz_target!(|data: &[u8]| {
    let Some((&selector, bytes)) = data.split_first() else { return };
    let cfg = RadarConfig {
        adc_samples: 32,
        loops_per_frame: 2,
        sample_rate_hz: 2e6,
        iq_order: if selector & 1 == 0 { IqOrder::IFirst } else { IqOrder::QFirst },
        lanes: if selector & 2 == 0 { LvdsLanes::Two } else { LvdsLanes::Four },
        adc_format: if selector & 4 == 0 { AdcFormat::Complex1x } else { AdcFormat::Real },
        adc_bits: if selector & 8 == 0 { 16 } else { 12 },
        ..RadarConfig::awr1642_paper()
    };
    let mut reader = CaptureReader::new(bytes, &cfg).expect("valid config");
    let mut frame = RawFrame::zeroed(reader.layout());
    let options = HeatmapOptions { range_bins: 16, angle_bins: 16, ..HeatmapOptions::default() };
    let mut plan = HeatmapPlan::new(&cfg, &options).expect("valid plan");
    let mut out = plan.new_heatmap();
    while let Ok(true) = reader.read_frame(&mut frame) {
        plan.compute(&frame, &mut out).expect("frame fits");
        assert!(out.values.iter().all(|v| v.is_finite()));
    }
});
