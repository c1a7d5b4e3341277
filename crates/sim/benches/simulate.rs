//! Frames per second of the simulator on one core: the benchmark radar (1024 samples × 2 loops
//! × 2 TX × 4 RX) and the paper-sized frame (64 loops), in each area.

use criterion::{Criterion, criterion_group, criterion_main};
use mmplace_core::{RadarConfig, RawFrame};
use mmplace_sim::dataset::{benchmark_radar, plan};
use mmplace_sim::{FrontEndSpec, Sequence};
use std::hint::black_box;

fn bench(c: &mut Criterion) {
    let dataset = plan("mini", 2024).expect("preset");
    let mut group = c.benchmark_group("simulate_frame");
    group.sample_size(10);
    let radars = [("benchmark_2_loops", benchmark_radar()), ("paper_64_loops", RadarConfig::awr1642_paper())];
    for (seq_index, area) in [(0usize, "campus"), (3, "city"), (4, "parking")] {
        for (radar_name, radar) in &radars {
            if *radar_name == "paper_64_loops" && area != "campus" {
                continue;
            }
            let spec = &dataset.sequences[seq_index].spec;
            let seq = Sequence::new(spec, radar, FrontEndSpec::default(), 1).expect("sequence");
            let mut frame = RawFrame::zeroed(seq.radar().layout());
            let mut k = 0;
            group.bench_function(format!("{area}/{radar_name}"), |b| {
                b.iter(|| {
                    k = (k + 7) % seq.frame_count();
                    seq.simulate_frame(black_box(k), &mut frame);
                })
            });
        }
    }
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
