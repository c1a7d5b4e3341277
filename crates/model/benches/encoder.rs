//! Encoder inference, batch 1, one thread: the paper's architecture (64 × 768 → 6144) and the
//! CPU-sized default (32 × 512 → 512), random weights (speed does not depend on their values).
//! For onnxruntime on the same files, side by side: `scripts/bench_encoder_peers.py`.

use criterion::{Criterion, criterion_group, criterion_main};
use mmplace_model::Encoder;
use mmplace_model::onnx_writer::{Architecture, encoder_onnx, random_weights};
use std::hint::black_box;

fn bench(c: &mut Criterion) {
    let mut group = c.benchmark_group("encoder_batch1");
    group.sample_size(20);
    for (name, arch) in [("default_32x512", Architecture::default_cpu()), ("paper_64x768", Architecture::paper())] {
        let bytes = encoder_onnx(&arch, &random_weights(&arch, 1)).expect("model");
        let encoder = Encoder::from_onnx_bytes(&bytes).expect("load");
        let x: Vec<f32> = (0..arch.angle_bins * arch.range_bins).map(|i| (i % 97) as f32 / 97.0).collect();
        group.bench_function(name, |b| b.iter(|| encoder.embed(black_box(&x)).expect("run")));
    }
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
