//! The fused conv + ReLU + block max-pool: the kernel against a naive direct convolution, and the
//! graph rewrite against tract's own plan of the same model.
#![allow(clippy::unwrap_used, missing_docs)]

use mmplace_model::Encoder;
use mmplace_model::conv_pool::{ConvPoolShape, ConvReluPool, fuse_conv_relu_pools};
use mmplace_model::onnx_writer::{Architecture, InputScale, encoder_onnx, random_weights};
use mmplace_model::pool::fuse_relu_max_pools;
use tract_onnx::prelude::*;

/// Conv by the definition (zero padding, stride 1, OIHW weights), bias, clamp at `floor`, then
/// max over each pool block: all by direct indexing, in f64.
fn naive(input: &[f32], shape: &ConvPoolShape, weights: &[f32], bias: &[f32], floor: f32) -> Vec<f32> {
    let cin = shape.input_channels;
    let (h, w) = shape.input;
    let (kh, kw) = shape.kernel;
    let (ph, pw) = shape.pool;
    let [top, left, bottom, right] = shape.padding;
    let (ch, cw) = (h + top + bottom + 1 - kh, w + left + right + 1 - kw);
    let at = |sample: usize, ci: usize, y: isize, x: isize| -> f64 {
        if y < 0 || x < 0 || y >= h as isize || x >= w as isize {
            0.0
        } else {
            input[((sample * cin + ci) * h + y as usize) * w + x as usize] as f64
        }
    };
    let mut out = Vec::new();
    for sample in 0..input.len() / (cin * h * w) {
        for (c, &b) in bias.iter().enumerate() {
            for i in 0..ch / ph {
                for j in 0..cw / pw {
                    let mut best = floor as f64;
                    for y in i * ph..(i + 1) * ph {
                        for x in j * pw..(j + 1) * pw {
                            let mut v = b as f64;
                            for ci in 0..cin {
                                for dy in 0..kh {
                                    for dx in 0..kw {
                                        let sy = y as isize + dy as isize - top as isize;
                                        let sx = x as isize + dx as isize - left as isize;
                                        v += weights[((c * cin + ci) * kh + dy) * kw + dx] as f64
                                            * at(sample, ci, sy, sx);
                                    }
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
        // input channels, input, kernel, padding (t, l, b, r), pool: the encoder's blocks, then
        // ragged edges, asymmetric and no padding, non-square kernels, widths below and across
        // one tile, channel counts that do not fill the last tile of 4.
        (1, (16, 64), (3, 3), [1, 1, 1, 1], (2, 4), 3),
        (5, (8, 24), (3, 3), [1, 1, 1, 1], (2, 4), 6),
        (2, (7, 29), (3, 3), [1, 1, 1, 1], (2, 4), 4),
        (3, (9, 13), (3, 3), [0, 0, 0, 0], (2, 2), 5),
        (1, (6, 5), (5, 3), [2, 0, 1, 2], (1, 3), 3),
        (4, (5, 40), (1, 1), [0, 0, 0, 0], (3, 3), 1),
        (2, (4, 3), (2, 4), [0, 3, 1, 0], (1, 1), 7),
        // Pool widths of a whole tile (8) and past one (10, 12): the portable kernel's row path.
        (2, (4, 35), (3, 3), [1, 1, 1, 1], (2, 8), 5),
        (1, (3, 25), (3, 3), [1, 1, 1, 1], (1, 10), 6),
        (3, (5, 30), (3, 3), [1, 1, 1, 1], (2, 12), 4),
        // 3 × 3 with pool widths 1, 2 and 4: the shapes of the CPU's FMA kernel, with channel
        // counts below, at and past one and two vectors of 8 and 16, rows that end inside a
        // tile, odd pool heights and one-sided padding.
        (3, (6, 37), (3, 3), [1, 1, 1, 1], (2, 4), 8),
        (2, (5, 26), (3, 3), [1, 1, 1, 1], (1, 2), 9),
        (4, (7, 19), (3, 3), [0, 1, 1, 0], (3, 1), 17),
        (1, (9, 50), (3, 3), [1, 1, 1, 1], (2, 4), 33),
        (6, (4, 12), (3, 3), [1, 1, 1, 1], (2, 2), 40),
        (2, (3, 70), (3, 3), [0, 0, 0, 0], (1, 1), 5),
        // More than 8 input channels: the FMA kernel's column tiles (6 or 12 conv columns, so
        // pool blocks of 3, 4 and 5 straddle tiles), with any pool width.
        (12, (6, 37), (3, 3), [1, 1, 1, 1], (2, 4), 17),
        (9, (5, 50), (3, 3), [1, 1, 1, 1], (2, 3), 16),
        (10, (4, 29), (3, 3), [0, 1, 1, 0], (1, 5), 9),
        (16, (4, 26), (3, 3), [1, 1, 1, 1], (3, 8), 20),
        // More than 16: the column tiles over channels-last cells.
        (17, (5, 31), (3, 3), [1, 1, 1, 1], (2, 4), 20),
        (24, (6, 26), (3, 3), [0, 1, 1, 0], (3, 5), 9),
        (32, (4, 14), (3, 3), [1, 1, 1, 1], (2, 2), 33),
    ];
    let mut negatives_seen = false;
    let mut fma_cases = 0;
    for (k, &(input_channels, input, kernel, padding, pool, channels)) in cases.iter().enumerate() {
        let shape = ConvPoolShape { input_channels, input, kernel, padding, pool };
        let x = values(2 * input_channels * input.0 * input.1, k);
        let weights = values(channels * input_channels * kernel.0 * kernel.1, 100 + k);
        let bias = values(channels, 200 + k);
        for floor in [0.0, f32::NEG_INFINITY, 0.5] {
            let op = ConvReluPool::new(shape, &weights, &bias, floor).unwrap();
            let fma_expected = fma_cpu() && kernel == (3, 3);
            assert_eq!(op.uses_fma_kernel(), fma_expected, "case {k}");
            fma_cases += usize::from(fma_expected);
            let want = naive(&x, &shape, &weights, &bias, floor);
            let (oh, ow) = shape.output().unwrap();
            // The kernel this CPU runs, and the portable one beside it.
            for got in [op.run(&x).unwrap(), op.clone().portable().run(&x).unwrap()] {
                assert_eq!(got.len(), 2 * channels * oh * ow, "case {k}");
                let worst = got.iter().zip(&want).map(|(a, b)| (a - b).abs()).fold(0.0, f32::max);
                // f32 rounding grows with the terms summed (the reference sums in f64).
                let tolerance = 1e-5 * (input_channels * kernel.0 * kernel.1).max(9) as f32 / 9.0;
                assert!(worst < tolerance, "case {k} {shape:?} floor {floor}: max |Δ| = {worst}");
            }
            let got = op.run(&x).unwrap();
            if floor == f32::NEG_INFINITY {
                negatives_seen |= got.iter().any(|&v| v < 0.0);
            } else {
                assert!(got.iter().all(|&v| v >= floor), "case {k}: the floor holds");
            }
        }
    }
    assert!(negatives_seen, "without a floor, negative values stay");
    // Every 3 × 3 case, whatever its pool, at each of the three floors.
    let three_by_three = cases.iter().filter(|c| c.2 == (3, 3)).count();
    assert!(!fma_cpu() || fma_cases == 3 * three_by_three, "{fma_cases} cases on the FMA kernel");
}

/// Whether this CPU has the instruction sets of the native FMA kernel: x86-64-v3 (AVX2, FMA and
/// the rest of that level, as `pulp` asks), which AVX-512 CPUs have too.
fn fma_cpu() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        use std::arch::is_x86_feature_detected as has;
        has!("avx2")
            && has!("fma")
            && has!("avx")
            && has!("bmi1")
            && has!("bmi2")
            && has!("lzcnt")
            && has!("popcnt")
            && has!("sse4.2")
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}

#[test]
fn a_nan_in_the_input_never_wins_a_pool_block() {
    // One NaN input poisons the conv outputs that read it; the pool keeps the block's other
    // values (or the floor), on both kernels, like tract's ReLU + max-pool on finite inputs.
    // Two input channels, twelve and 24: the three tile kinds of the FMA kernel.
    for cin in [2, 12, 24] {
        let shape =
            ConvPoolShape { input_channels: cin, input: (4, 16), kernel: (3, 3), padding: [1; 4], pool: (2, 4) };
        let weights = values(20 * cin * 9, 3);
        let bias = values(20, 4);
        let mut x = values(cin * 4 * 16, 5);
        x[16 + 5] = f32::NAN;
        let op = ConvReluPool::new(shape, &weights, &bias, 0.0).unwrap();
        for got in [op.run(&x).unwrap(), op.clone().portable().run(&x).unwrap()] {
            assert!(got.iter().all(|v| v.is_finite() && *v >= 0.0), "{cin} inputs: {got:?}");
        }
    }
}

#[test]
fn the_fused_kernel_refuses_sizes_that_do_not_add_up() {
    let shape = ConvPoolShape { input_channels: 2, input: (4, 4), kernel: (3, 3), padding: [1; 4], pool: (2, 2) };
    let (w, b) = (vec![0.1; 36], vec![0.0; 2]);
    let op = ConvReluPool::new(shape, &w, &b, 0.0).unwrap();
    assert!(op.run(&[0.0; 31]).is_none(), "not a whole sample");
    assert_eq!(op.run(&[]).unwrap(), Vec::<f32>::new(), "no samples, no output");
    // Into a caller's buffer (as the op writes into its output tensor): 2 channels × 2 × 2.
    let x: Vec<f32> = (0..32).map(|i| i as f32 / 31.0).collect();
    let mut short = vec![f32::NAN; 7];
    assert!(op.run_into(&x, &mut short).is_none(), "an output buffer a value short");
    assert!(short.iter().all(|v| v.is_nan()), "and nothing written into it");
    let mut exact = vec![f32::NAN; 8];
    assert_eq!(op.run_into(&x, &mut exact), Some(()));
    assert_eq!(exact, op.run(&x).unwrap());
    // A profile names the kernel that ran.
    let info = tract_onnx::tract_core::ops::Op::info(&op).unwrap().join(" ");
    assert_eq!(info.contains("portable kernel"), !op.uses_fma_kernel(), "{info}");
    assert!(ConvReluPool::new(shape, &w[..35], &b, 0.0).is_none(), "weights short");
    assert!(ConvReluPool::new(shape, &w, &[], 0.0).is_none(), "no output channels");
    let too_big = ConvPoolShape { kernel: (7, 7), padding: [0; 4], ..shape };
    assert!(too_big.output().is_none() && ConvReluPool::new(too_big, &[0.0; 196], &b, 0.0).is_none());
    let no_pool = ConvPoolShape { pool: (0, 2), ..shape };
    assert!(ConvReluPool::new(no_pool, &w, &b, 0.0).is_none());
    let pool_too_big = ConvPoolShape { pool: (5, 1), ..shape };
    assert!(ConvReluPool::new(pool_too_big, &w, &b, 0.0).is_none(), "an empty output");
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
fn the_rewrite_fuses_every_conv_block_and_changes_nothing() {
    let arch = Architecture {
        angle_bins: 16,
        range_bins: 128,
        channels: vec![6, 8, 8],
        pools: vec![(2, 4); 3],
        input_scale: InputScale::Linear,
        center: false,
    };
    let mut weights = random_weights(&arch, 9);
    // Non-zero biases, so that a bias dropped or misplaced shows.
    for (k, block) in weights.iter_mut().enumerate() {
        block.bias.iter_mut().enumerate().for_each(|(i, b)| *b = 0.05 * (i as f32 - 2.0) + 0.01 * k as f32);
    }
    let bytes = encoder_onnx(&arch, &weights).unwrap();
    let x: Vec<f32> = (0..arch.angle_bins * arch.range_bins).map(|i| ((i * 37) % 101) as f32 / 101.0).collect();
    let input = Tensor::from_shape(&[1, 1, arch.angle_bins, arch.range_bins], &x).unwrap();
    let mut rewritten = typed(&bytes, &arch);
    assert_eq!(fuse_conv_relu_pools(&mut typed(&bytes, &arch), usize::MAX).unwrap(), 0, "pools must come first");
    fuse_relu_max_pools(&mut rewritten).unwrap();
    let mut first_only = rewritten.clone();
    assert_eq!(fuse_conv_relu_pools(&mut first_only, 1).unwrap(), 1, "only block 0 has one input channel");
    assert_eq!(fuse_conv_relu_pools(&mut rewritten, usize::MAX).unwrap(), 3);
    let names: Vec<String> = rewritten.nodes().iter().map(|n| n.op().name().to_string()).collect();
    assert!(!names.iter().any(|n| n == "Conv" || n == "BlockMaxPool"), "{names:?}");
    let tract = plan_output(typed(&bytes, &arch), &input);
    for plan in [rewritten, first_only] {
        let fused = plan_output(plan, &input);
        assert_eq!(fused.len(), tract.len());
        let worst = fused.iter().zip(&tract).map(|(p, q)| (p - q).abs()).fold(0.0, f32::max);
        assert!(worst < 1e-5, "max |rewritten − tract| = {worst}");
    }
}

#[test]
fn the_encoder_fuses_its_convs_where_its_kernels_are_the_faster() {
    // In wasm (this test runs under wasmtime too) every block runs the portable fused kernel.
    // Natively, with AVX2 + FMA (or AVX-512) every block runs the fused FMA kernel; without,
    // tract's own conv kernels are the faster ones and only the pools are rewritten.
    let arch = Architecture::default_cpu();
    let ops = Encoder::from_onnx_bytes(&encoder_onnx(&arch, &random_weights(&arch, 3)).unwrap()).unwrap().plan_ops();
    let wasm = cfg!(target_arch = "wasm32");
    assert_eq!(mmplace_model::conv_pool::FUSED_INPUT_CHANNELS, wasm.then_some(usize::MAX));
    let (fused, pools) = if wasm || fma_cpu() { (4, 0) } else { (0, 4) };
    assert_eq!(ops.iter().filter(|o| *o == "ConvReluPool").count(), fused, "{ops:?}");
    assert_eq!(ops.iter().filter(|o| *o == "BlockMaxPool").count(), pools, "{ops:?}");
}

#[test]
fn the_fused_encoder_matches_tract_on_both_architectures() {
    // The whole default and paper encoders (trained-like weights with biases) against tract's
    // plan of the same ONNX file without any rewrite.
    for (k, arch) in [Architecture::default_cpu(), Architecture::paper()].into_iter().enumerate() {
        let mut weights = random_weights(&arch, 11 + k as u64);
        for block in &mut weights {
            let n = block.bias.len();
            block.bias.iter_mut().enumerate().for_each(|(i, b)| *b = 0.02 * (i as f32 / n as f32 - 0.3));
        }
        let bytes = encoder_onnx(&arch, &weights).unwrap();
        let per = arch.angle_bins * arch.range_bins;
        let x: Vec<f32> = (0..per).map(|i| ((i * 7919) % 1009) as f32 / 1009.0).collect();
        let input = Tensor::from_shape(&[1, 1, arch.angle_bins, arch.range_bins], &x).unwrap();
        let want = plan_output(typed(&bytes, &arch), &input);
        let encoder = Encoder::from_onnx_bytes(&bytes).unwrap();
        let got = encoder.embed(&x).unwrap();
        assert_eq!(got.len(), want.len());
        assert!(want.iter().filter(|v| **v > 0.0).count() > want.len() / 20, "a live network");
        let worst = got.iter().zip(&want).map(|(a, b)| (a - b).abs()).fold(0.0, f32::max);
        assert!(worst < 1e-5, "arch {k}: max |fused − tract| = {worst}");
    }
}
