//! One fused conv 3 × 3 + ReLU + max-pool layer of any shape, timed on the kernel this CPU
//! runs: milliseconds and GFLOP/s, median of 7 runs of about 2 GFLOP each, one thread. For
//! comparing tile kinds and layouts on a new CPU, layer by layer.
//!
//!   cargo run --release -p mmplace-model --example profile_conv -- CIN COUT H W [PH PW]
//!
//! (the pool defaults to 2 × 4, the encoder's; padding is 1 on every side). The paper encoder's
//! blocks: `1 64 64 768`, `64 128 32 192`, `128 256 16 48`, `256 512 8 12`.

use mmplace_model::conv_pool::{ConvPoolShape, ConvReluPool};
use std::time::Instant;

fn main() {
    let args: Result<Vec<usize>, _> = std::env::args().skip(1).map(|a| a.parse::<usize>()).collect();
    let (cin, cout, h, w, pool) = match args.as_deref() {
        Ok([cin, cout, h, w]) => (*cin, *cout, *h, *w, (2, 4)),
        Ok([cin, cout, h, w, ph, pw]) => (*cin, *cout, *h, *w, (*ph, *pw)),
        _ => {
            eprintln!("usage: profile_conv CIN COUT H W [PH PW]");
            std::process::exit(2);
        }
    };
    let shape = ConvPoolShape { input_channels: cin, input: (h, w), kernel: (3, 3), padding: [1; 4], pool };
    let value = |i: usize| ((i * 7919) % 211) as f32 / 211.0 - 0.5;
    let weights: Vec<f32> = (0..cout * cin * 9).map(value).collect();
    let bias: Vec<f32> = (0..cout).map(value).collect();
    let input: Vec<f32> = (0..cin * h * w).map(|i| value(i + 3)).collect();
    let Some(op) = ConvReluPool::new(shape, &weights, &bias, 0.0) else {
        eprintln!("no fused kernel for {shape:?}");
        std::process::exit(1);
    };
    let Some((oh, ow)) = shape.output() else {
        eprintln!("the pool does not fit {shape:?}");
        std::process::exit(1);
    };
    let mut out = vec![0f32; cout * oh * ow];
    let flops = 2.0 * 9.0 * (cin * cout * h * w) as f64;
    let reps = (2e9 / flops).max(3.0) as usize;
    let mut runs: Vec<f64> = (0..7)
        .map(|_| {
            let t = Instant::now();
            for _ in 0..reps {
                op.run_into(&input, &mut out).expect("sizes checked above");
            }
            t.elapsed().as_secs_f64() / reps as f64
        })
        .collect();
    runs.sort_by(f64::total_cmp);
    let (median, min, max) = (runs[3], runs[0], runs[6]);
    let kernel = if op.uses_fma_kernel() { "FMA kernel" } else { "portable kernel" };
    println!(
        "{cin} → {cout} at {h} × {w}, pool {pool:?}, {kernel}: {:.3} ms (min {:.3}, max {:.3}), {:.1} GFLOP/s",
        median * 1e3,
        min * 1e3,
        max * 1e3,
        flops / median / 1e9
    );
}
