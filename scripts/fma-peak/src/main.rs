//! One core's f32 multiply-add peak at the widest vector this CPU has: 12 independent FMA chains
//! (enough to cover two FMA ports at 4–5 cycles of latency), best of 5 runs, in GFLOP/s (an FMA
//! counts 2). Both 8 and 16 lanes are timed: with AVX-512 the 16-lane chains run on zmm registers
//! and the peak is theirs; without it they split into two 8-lane halves and time the same.
use std::time::Instant;
use wide::{f32x8, f32x16};

/// Best-of-5 GFLOP/s of 12 chains of `V`, each `lanes` wide.
fn peak<V: Copy>(splat: fn(f32) -> V, fma: fn(V, V, V) -> V, sum: fn(V) -> f32, lanes: u64) -> (f64, f32) {
    let mut acc = [splat(0.0); 12];
    let (a, b) = (splat(0.999_999), splat(1e-7));
    let iters = 3_200_000_000u64 / (12 * lanes);
    let mut best = f64::MAX;
    for _ in 0..5 {
        let t = Instant::now();
        for _ in 0..iters {
            for x in acc.iter_mut() {
                *x = fma(*x, a, b);
            }
        }
        best = best.min(t.elapsed().as_secs_f64());
    }
    let flops = (iters * 12 * lanes * 2) as f64;
    // The sum keeps the chains alive.
    (flops / best / 1e9, acc.iter().map(|&v| sum(v)).sum())
}

fn main() {
    let (g8, c8) = peak(f32x8::splat, |x, a, b| x.mul_add(a, b), |v| v.reduce_add(), 8);
    let (g16, c16) = peak(f32x16::splat, |x, a, b| x.mul_add(a, b), |v| v.reduce_add(), 16);
    let (gflops, lanes) = if g16 > g8 * 1.1 { (g16, 16) } else { (g8, 8) };
    println!(
        "{{\"gflops\": {gflops:.2}, \"lanes\": {lanes}, \"gflops_8\": {g8:.2}, \"gflops_16\": {g16:.2}, \"check\": {}}}",
        c8 + c16
    );
}
