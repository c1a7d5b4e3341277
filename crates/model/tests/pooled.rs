//! The no-learning descriptors against a naive f64 reference written from their definition.
#![allow(clippy::unwrap_used, missing_docs)]

use mmplace_model::pooled::{PooledDescriptor, PooledScale};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// From the definition: scale each cell, average each block, subtract the mean, divide by the norm.
fn reference(p: &PooledDescriptor, x: &[f32]) -> Vec<f64> {
    let mut sorted: Vec<f64> = x.iter().map(|&v| f64::from(v)).collect();
    sorted.sort_by(f64::total_cmp);
    let median = sorted[sorted.len() / 2];
    let mean = sorted.iter().sum::<f64>() / sorted.len() as f64;
    let scale = |v: f32| match p.scale {
        PooledScale::Linear => f64::from(v),
        PooledScale::LogOverMedian => (1.0 + f64::from(v) / median).ln(),
        PooledScale::LogOverMean => (1.0 + f64::from(v) / mean).ln(),
    };
    let (pa, pr) = (p.angle_bins / p.angle_pool, p.range_bins / p.range_pool);
    let mut out = Vec::new();
    for i in 0..pa {
        for j in 0..pr {
            let mut sum = 0.0;
            for a in i * p.angle_pool..(i + 1) * p.angle_pool {
                for r in j * p.range_pool..(j + 1) * p.range_pool {
                    sum += scale(x[a * p.range_bins + r]);
                }
            }
            out.push(sum / (p.angle_pool * p.range_pool) as f64);
        }
    }
    let mean = out.iter().sum::<f64>() / out.len() as f64;
    let norm = out.iter().map(|v| (v - mean).powi(2)).sum::<f64>().sqrt();
    out.iter().map(|v| (v - mean) / norm).collect()
}

/// A heatmap-like input: an exponential noise floor with a few strong targets, ÷ max.
fn input(seed: u64, p: &PooledDescriptor) -> Vec<f32> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut x: Vec<f32> = (0..p.angle_bins * p.range_bins).map(|_| -rng.random::<f32>().max(1e-6).ln()).collect();
    for _ in 0..20 {
        let i = rng.random_range(0..x.len());
        x[i] += rng.random_range(50.0..2000.0);
    }
    let max = x.iter().fold(0.0f32, |m, &v| m.max(v));
    x.iter().map(|v| v / max).collect()
}

#[test]
fn both_scales_match_the_definition() {
    for scale in [PooledScale::LogOverMedian, PooledScale::LogOverMean, PooledScale::Linear] {
        let p = PooledDescriptor::new(scale);
        assert_eq!(p.dim(), 16 * 64);
        for seed in 0..3 {
            let x = input(seed, &p);
            let got = p.describe(&x).unwrap();
            let want = reference(&p, &x);
            assert_eq!(got.len(), want.len());
            let worst = got.iter().zip(&want).map(|(g, w)| (f64::from(*g) - w).abs()).fold(0.0, f64::max);
            assert!(worst < 1e-5, "{scale:?} seed {seed}: off by {worst}");
            let norm: f64 = got.iter().map(|&v| f64::from(v).powi(2)).sum();
            assert!((norm - 1.0).abs() < 1e-5);
        }
    }
}

#[test]
fn the_frame_gain_does_not_matter_and_the_scales_differ() {
    let p = PooledDescriptor::new(PooledScale::LogOverMedian);
    let x = input(7, &p);
    let louder: Vec<f32> = x.iter().map(|v| v * 0.137).collect();
    let (a, b) = (p.describe(&x).unwrap(), p.describe(&louder).unwrap());
    assert!(a.iter().zip(&b).all(|(u, v)| (u - v).abs() < 1e-5));
    let linear = PooledDescriptor::new(PooledScale::Linear).describe(&x).unwrap();
    let dot: f32 = a.iter().zip(&linear).map(|(u, v)| u * v).sum();
    assert!(dot < 0.99, "log and linear scaling gave the same descriptor (cosine {dot})");
}

#[test]
fn bad_inputs_are_refused_with_the_reason() {
    let p = PooledDescriptor::new(PooledScale::LogOverMedian);
    let n = p.angle_bins * p.range_bins;
    let err = |x: &[f32]| p.describe(x).unwrap_err().to_string();
    assert!(err(&vec![0.5; n - 1]).contains("values for a 64 × 512 input"));
    let mut x = vec![0.5; n];
    x[77] = f32::NAN;
    assert!(err(&x).contains("cell 77"));
    assert!(err(&vec![0.0; n]).contains("all zero"));
    assert!(err(&vec![0.25; n]).contains("flat"));
    let odd = PooledDescriptor { range_pool: 7, ..p };
    assert!(odd.describe(&vec![0.5; n]).unwrap_err().to_string().contains("blocks"));
}
