//! burn's forward pass and gradients against a naive f64 reference written from the paper's
//! definitions (conv 3×3 pad 1, ReLU, max-pool, flatten, x/√(Σx²+ε), PyTorch's triplet loss),
//! with the gradients checked by central finite differences of that reference.

#![allow(clippy::unwrap_used)]

use burn::tensor::{Device, Tensor, TensorData};
use mmplace_model::onnx_writer::{Architecture, ConvWeights, InputScale, random_weights};
use mmplace_train::network::{self, L2_EPSILON};
use mmplace_train::trainer::{triplet_gradient, triplet_loss};

fn tiny() -> Architecture {
    Architecture {
        angle_bins: 8,
        range_bins: 16,
        channels: vec![2, 3],
        pools: vec![(2, 2); 2],
        input_scale: InputScale::Linear,
        center: false,
    }
}

/// Deterministic pseudo-random values in [0, 1).
fn values(n: usize, seed: u64) -> Vec<f32> {
    let mut s = seed;
    (0..n)
        .map(|_| {
            s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            ((s >> 40) as f32) / (1u64 << 24) as f32
        })
        .collect()
}

/// Naive reference forward of one input in f64.
fn reference_descriptor(arch: &Architecture, w: &[Vec<f64>], b: &[Vec<f64>], input: &[f64]) -> Vec<f64> {
    let (mut h, mut wd, mut c) = (arch.angle_bins, arch.range_bins, 1usize);
    let mut x = input.to_vec();
    for k in 0..arch.channels.len() {
        let co = arch.channels[k];
        let mut y = vec![0.0; co * h * wd];
        for o in 0..co {
            for i in 0..h {
                for j in 0..wd {
                    let mut acc = b[k][o];
                    for ci in 0..c {
                        for di in 0..3 {
                            for dj in 0..3 {
                                let (ii, jj) = (i as isize + di as isize - 1, j as isize + dj as isize - 1);
                                if ii >= 0 && jj >= 0 && (ii as usize) < h && (jj as usize) < wd {
                                    acc += w[k][((o * c + ci) * 3 + di) * 3 + dj]
                                        * x[(ci * h + ii as usize) * wd + jj as usize];
                                }
                            }
                        }
                    }
                    y[(o * h + i) * wd + j] = acc.max(0.0);
                }
            }
        }
        let (ph, pw) = arch.pools[k];
        let (nh, nw) = (h / ph, wd / pw);
        let mut z = vec![0.0; co * nh * nw];
        for o in 0..co {
            for i in 0..nh {
                for j in 0..nw {
                    let mut m = f64::NEG_INFINITY;
                    for a in 0..ph {
                        for bb in 0..pw {
                            m = m.max(y[(o * h + i * ph + a) * wd + j * pw + bb]);
                        }
                    }
                    z[(o * nh + i) * nw + j] = m;
                }
            }
        }
        x = z;
        h = nh;
        wd = nw;
        c = co;
    }
    let norm = (x.iter().map(|v| v * v).sum::<f64>() + f64::from(L2_EPSILON)).sqrt();
    x.iter().map(|v| v / norm).collect()
}

fn reference_loss(arch: &Architecture, w: &[Vec<f64>], b: &[Vec<f64>], inputs: &[Vec<f64>], margin: f64) -> f64 {
    let d: Vec<Vec<f64>> = inputs.iter().map(|x| reference_descriptor(arch, w, b, x)).collect();
    let dist = |a: &[f64], c: &[f64]| a.iter().zip(c).map(|(x, y)| (x - y + 1e-6).powi(2)).sum::<f64>().sqrt();
    let dp = dist(&d[0], &d[1]);
    d[2..].iter().map(|n| (dp - dist(&d[0], n) + margin).max(0.0)).sum()
}

fn as_f64(weights: &[ConvWeights]) -> (Vec<Vec<f64>>, Vec<Vec<f64>>) {
    (
        weights.iter().map(|c| c.weight.iter().map(|&v| f64::from(v)).collect()).collect(),
        weights.iter().map(|c| c.bias.iter().map(|&v| f64::from(v)).collect()).collect(),
    )
}

fn setup() -> (Architecture, Vec<ConvWeights>, Vec<Vec<f32>>) {
    let arch = tiny();
    let mut weights = random_weights(&arch, 11);
    // Non-zero biases so their gradients are exercised away from symmetric points.
    for (k, c) in weights.iter_mut().enumerate() {
        c.bias = values(c.bias.len(), 50 + k as u64).iter().map(|v| v * 0.2 - 0.1).collect();
    }
    let per = arch.angle_bins * arch.range_bins;
    let inputs: Vec<Vec<f32>> = (0..5).map(|i| values(per, 100 + i)).collect();
    (arch, weights, inputs)
}

#[test]
fn forward_matches_the_naive_reference() {
    let (arch, weights, inputs) = setup();
    let refs: Vec<&[f32]> = inputs.iter().map(|v| v.as_slice()).collect();
    let got = network::embed(&arch, &weights, &refs, 2, &Device::flex()).unwrap();
    let (w, b) = as_f64(&weights);
    let dim = arch.descriptor_dim();
    assert_eq!(got.len(), inputs.len() * dim);
    for (n, x) in inputs.iter().enumerate() {
        let x: Vec<f64> = x.iter().map(|&v| f64::from(v)).collect();
        let want = reference_descriptor(&arch, &w, &b, &x);
        for (g, e) in got[n * dim..(n + 1) * dim].iter().zip(&want) {
            assert!((f64::from(*g) - e).abs() < 1e-5, "descriptor {n}: {g} vs {e}");
        }
    }
}

#[test]
fn triplet_loss_matches_pytorch_definition() {
    // Descriptors chosen by hand: q = (1, 0), p = (0.8, 0.6), negatives (0, 1) and (1, 0.1).
    let device = Device::flex();
    let d = Tensor::<2>::from_data(TensorData::new(vec![1.0f32, 0.0, 0.8, 0.6, 0.0, 1.0, 1.0, 0.1], [4, 2]), &device);
    let got = network::to_vec(triplet_loss(d, 0.5).into_data()).unwrap()[0];
    let dist = |a: [f64; 2], b: [f64; 2]| ((a[0] - b[0] + 1e-6).powi(2) + (a[1] - b[1] + 1e-6).powi(2)).sqrt();
    let dp = dist([1.0, 0.0], [0.8, 0.6]);
    let want = (dp - dist([1.0, 0.0], [0.0, 1.0]) + 0.5).max(0.0) + (dp - dist([1.0, 0.0], [1.0, 0.1]) + 0.5).max(0.0);
    assert!((f64::from(got) - want).abs() < 1e-6, "{got} vs {want}");
}

#[test]
fn gradients_match_finite_differences() {
    let (arch, weights, inputs) = setup();
    let margin = 1.5; // every negative inside the margin: all hinge terms active
    let refs: Vec<&[f32]> = inputs.iter().map(|v| v.as_slice()).collect();
    let (loss, grads) = triplet_gradient(&arch, &weights, &refs, margin).unwrap();
    let (mut w, mut b) = as_f64(&weights);
    let x64: Vec<Vec<f64>> = inputs.iter().map(|x| x.iter().map(|&v| f64::from(v)).collect()).collect();
    let base = reference_loss(&arch, &w, &b, &x64, f64::from(margin));
    assert!((loss - base).abs() < 1e-4 * base.abs().max(1.0), "loss {loss} vs reference {base}");
    assert!(base > 0.0);
    let h = 1e-5;
    let mut checked = 0;
    let mut worst: f64 = 0.0;
    for k in 0..arch.channels.len() {
        for i in 0..w[k].len() + b[k].len() {
            let param = |w: &mut Vec<Vec<f64>>, b: &mut Vec<Vec<f64>>, delta: f64| {
                if i < w[k].len() { w[k][i] += delta } else { b[k][i - w[k].len()] += delta }
            };
            param(&mut w, &mut b, h);
            let up = reference_loss(&arch, &w, &b, &x64, f64::from(margin));
            param(&mut w, &mut b, -2.0 * h);
            let down = reference_loss(&arch, &w, &b, &x64, f64::from(margin));
            param(&mut w, &mut b, h);
            let numeric = (up - down) / (2.0 * h);
            let g = &grads[k];
            let analytic = f64::from(if i < g.weight.len() { g.weight[i] } else { g.bias[i - g.weight.len()] });
            let err = (analytic - numeric).abs() / numeric.abs().max(1e-2);
            worst = worst.max(err);
            assert!(err < 2e-3, "block {k} parameter {i}: autodiff {analytic} vs finite difference {numeric}");
            checked += 1;
        }
    }
    assert_eq!(checked, 2 * 9 + 2 + 3 * 2 * 9 + 3);
    eprintln!("checked {checked} parameters, worst relative error {worst:.2e}");
}
