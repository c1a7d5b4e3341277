//! Heatmap cost per frame on one core, for the paper's and the SDK's frame shapes.

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use mmplace_core::{FrameLayout, HeatmapOptions, HeatmapPlan, RadarConfig, RawFrame};
use std::hint::black_box;

fn frame_with_noise(layout: &FrameLayout) -> RawFrame {
    let mut frame = RawFrame::zeroed(layout);
    // A cheap LCG: the values only need to be non-trivial.
    let mut state = 0x2545_f491_4f6c_dd1du64;
    for w in &mut frame.words {
        state = state.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        *w = ((state >> 33) as i16) >> 4;
    }
    frame
}

fn bench(c: &mut Criterion) {
    let cases = [
        ("1024x64x2x4_to_64x768", RadarConfig::awr1642_paper(), 768),
        ("256x128x2x4_to_64x256", RadarConfig::awr1642_sdk_default(), 256),
    ];
    let mut group = c.benchmark_group("heatmap");
    for (name, config, range_bins) in cases {
        let options = HeatmapOptions { angle_bins: 64, range_bins, ..HeatmapOptions::default() };
        let mut plan = HeatmapPlan::new(&config, &options).expect("valid plan");
        let frame = frame_with_noise(plan.layout());
        let mut out = plan.new_heatmap();
        group.throughput(Throughput::Bytes(config.frame_bytes() as u64));
        group.bench_function(name, |b| b.iter(|| plan.compute(black_box(&frame), &mut out).expect("frame fits")));
    }
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
