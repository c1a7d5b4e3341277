//! One core's f32 multiply-add peak: 12 independent 8-lane FMA chains (enough to cover two FMA
//! ports at 4–5 cycles of latency), best of 5 runs, in GFLOP/s (an FMA counts 2).
use std::time::Instant;
use wide::f32x8;

fn main() {
    let mut acc = [f32x8::splat(0.0); 12];
    let (a, b) = (f32x8::splat(0.999_999), f32x8::splat(1e-7));
    let iters = 200_000_000u64 / 12;
    let mut best = f64::MAX;
    for _ in 0..5 {
        let t = Instant::now();
        for _ in 0..iters {
            for x in acc.iter_mut() {
                *x = x.mul_add(a, b);
            }
        }
        best = best.min(t.elapsed().as_secs_f64());
    }
    let flops = (iters * 12 * 8 * 2) as f64;
    // The sum keeps the chains alive.
    let check: f32 = acc.iter().map(|v| v.reduce_add()).sum();
    println!("{{\"gflops\": {:.2}, \"check\": {check}}}", flops / best / 1e9);
}
