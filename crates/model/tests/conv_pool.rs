//! The fused single-channel conv + ReLU + block max-pool: the kernel against a naive direct
//! convolution, and the graph rewrite against tract's own plan of the same model.
#![allow(clippy::unwrap_used, missing_docs)]

use mmplace_model::Encoder;
use mmplace_model::conv_pool::{ConvPoolShape, conv_relu_pool, fuse_single_channel_conv_pools};
use mmplace_model::onnx_writer::{Architecture, encoder_onnx, random_weights};
use mmplace_model::pool::fuse_relu_max_pools;
use tract_onnx::prelude::*;

/// Conv by the definition (zero padding, stride 1), bias, clamp at `floor`, then max over each
/// pool block: all by direct indexing, in f64.
fn naive(input: &[f32], shape: &ConvPoolShape, weights: &[f32], bias: &[f32], floor: f32) -> Vec<f32> {
    let (h, w) = shape.input;
    let (kh, kw) = shape.kernel;
    let (ph, pw) = shape.pool;
    let [top, left, bottom, right] = shape.padding;
    let (ch, cw) = (h + top + bottom + 1 - kh, w + left + right + 1 - kw);
    let at = |plane: usize, y: isize, x: isize| -> f64 {
        if y < 0 || x < 0 || y >= h as isize || x >= w as isize {
            0.0
        } else {
            input[plane * h * w + y as usize * w + x as usize] as f64
        }
    };
    let mut out = Vec::new();
    for plane in 0..input.len() / (h * w) {
        for (c, &b) in bias.iter().enumerate() {
            for i in 0..ch / ph {
                for j in 0..cw / pw {
                    let mut best = floor as f64;
                    for y in i * ph..(i + 1) * ph {
                        for x in j * pw..(j + 1) * pw {
                            let mut v = b as f64;
                            for dy in 0..kh {
                                for dx in 0..kw {
                                    let (sy, sx) = (
                                        y as isize + dy as isize - top as isize,
                                        x as isize + dx as isize - left as isize,
                                    );
                                    v += weights[(c * kh + dy) * kw + dx] as f64 * at(plane, sy, sx);
                                }
                            }
                            best = best.max(v);
                        }
                    }
                    out.push(best as f32);
                }
            }
        }
    }
    out
}

fn values(n: usize, seed: usize) -> Vec<f32> {
    (0..n).map(|i| ((((i + seed) * 7919) % 211) as f32 - 105.0) / 50.0).collect()
}

#[test]
fn the_fused_kernel_matches_a_naive_convolution_for_odd_sizes_paddings_and_pools() {
    let cases = [
        // input, kernel, padding (t, l, b, r), pool: the encoder's block, then ragged edges,
        // asymmetric and no padding, non-square kernels, widths below and across one chunk.
        ((16, 64), (3, 3), [1, 1, 1, 1], (2, 4)),
        ((7, 29), (3, 3), [1, 1, 1, 1], (2, 4)),
        ((9, 13), (3, 3), [0, 0, 0, 0], (2, 2)),
        ((6, 5), (5, 3), [2, 0, 1, 2], (1, 3)),
        ((5, 40), (1, 1), [0, 0, 0, 0], (3, 3)),
        ((4, 3), (2, 4), [0, 3, 1, 0], (1, 1)),
    ];
    let mut negatives_seen = false;
    for (k, &(input, kernel, padding, pool)) in cases.iter().enumerate() {
        let shape = ConvPoolShape { input, kernel, padding, pool };
        let channels = 3;
        let x = values(2 * input.0 * input.1, k);
        let weights = values(channels * kernel.0 * kernel.1, 100 + k);
        let bias = values(channels, 200 + k);
        for floor in [0.0, f32::NEG_INFINITY, 0.5] {
            let got = conv_relu_pool(&x, &shape, &weights, &bias, floor).unwrap();
            let want = naive(&x, &shape, &weights, &bias, floor);
            let (oh, ow) = shape.output().unwrap();
            assert_eq!(got.len(), 2 * channels * oh * ow, "case {k}");
            let worst = got.iter().zip(&want).map(|(a, b)| (a - b).abs()).fold(0.0, f32::max);
            assert!(worst < 1e-5, "case {k} {shape:?} floor {floor}: max |Δ| = {worst}");
            if floor == f32::NEG_INFINITY {
                negatives_seen |= got.iter().any(|&v| v < 0.0);
            } else {
                assert!(got.iter().all(|&v| v >= floor), "case {k}: the floor holds");
            }
        }
    }
    assert!(negatives_seen, "without a floor, negative values stay");
}

#[test]
fn the_fused_kernel_refuses_sizes_that_do_not_add_up() {
    let shape = ConvPoolShape { input: (4, 4), kernel: (3, 3), padding: [1; 4], pool: (2, 2) };
    let (w, b) = (vec![0.1; 18], vec![0.0; 2]);
    assert!(conv_relu_pool(&[0.0; 15], &shape, &w, &b, 0.0).is_none(), "not a whole plane");
    assert!(conv_relu_pool(&[0.0; 16], &shape, &w[..17], &b, 0.0).is_none(), "weights short");
    let too_big = ConvPoolShape { kernel: (7, 7), padding: [0; 4], ..shape };
    assert!(too_big.output().is_none() && conv_relu_pool(&[0.0; 16], &too_big, &[0.0; 98], &b, 0.0).is_none());
    let no_pool = ConvPoolShape { pool: (0, 2), ..shape };
    assert!(conv_relu_pool(&[0.0; 16], &no_pool, &w, &b, 0.0).is_none());
}

fn typed(bytes: &[u8], arch: &Architecture) -> TypedModel {
    let fact = f32::fact([1, 1, arch.angle_bins, arch.range_bins]);
    let model = tract_onnx::onnx().model_for_read(&mut std::io::Cursor::new(bytes)).unwrap();
    model.with_input_fact(0, fact.into()).unwrap().into_typed().unwrap().into_decluttered().unwrap()
}

fn plan_output(model: TypedModel, input: &Tensor) -> Vec<f32> {
    let plan = model.into_optimized().unwrap().into_runnable().unwrap();
    let out = plan.run(tvec!(input.clone().into())).unwrap();
    out[0].to_plain_array_view::<f32>().unwrap().iter().copied().collect()
}

#[test]
fn the_rewrite_fuses_the_first_block_only_and_changes_nothing() {
    let arch = Architecture { angle_bins: 16, range_bins: 128, channels: vec![6, 8, 8], pool: (2, 4) };
    let mut weights = random_weights(&arch, 9);
    // Non-zero biases, so that a bias dropped or misplaced shows.
    for (k, block) in weights.iter_mut().enumerate() {
        block.bias.iter_mut().enumerate().for_each(|(i, b)| *b = 0.05 * (i as f32 - 2.0) + 0.01 * k as f32);
    }
    let bytes = encoder_onnx(&arch, &weights).unwrap();
    let x: Vec<f32> = (0..arch.angle_bins * arch.range_bins).map(|i| ((i * 37) % 101) as f32 / 101.0).collect();
    let input = Tensor::from_shape(&[1, 1, arch.angle_bins, arch.range_bins], &x).unwrap();
    let mut rewritten = typed(&bytes, &arch);
    fuse_relu_max_pools(&mut rewritten).unwrap();
    assert_eq!(fuse_single_channel_conv_pools(&mut rewritten).unwrap(), 1, "only block 0 has one input channel");
    let (a, b) = (plan_output(rewritten, &input), plan_output(typed(&bytes, &arch), &input));
    assert_eq!(a.len(), b.len());
    let worst = a.iter().zip(&b).map(|(p, q)| (p - q).abs()).fold(0.0, f32::max);
    assert!(worst < 1e-5, "max |rewritten − tract| = {worst}");
    let ops = Encoder::from_onnx_bytes(&bytes).unwrap().plan_ops();
    assert_eq!(ops.iter().filter(|o| *o == "SingleChannelConvPool").count(), 1, "{ops:?}");
    assert_eq!(ops.iter().filter(|o| *o == "BlockMaxPool").count(), 2, "{ops:?}");
}

#[test]
fn the_shipped_sized_encoders_get_the_fused_first_block() {
    for arch in [Architecture::default_cpu(), Architecture::paper()] {
        let bytes = encoder_onnx(&arch, &random_weights(&arch, 3)).unwrap();
        let ops = Encoder::from_onnx_bytes(&bytes).unwrap().plan_ops();
        assert_eq!(ops.iter().filter(|o| *o == "SingleChannelConvPool").count(), 1, "{ops:?}");
    }
}
