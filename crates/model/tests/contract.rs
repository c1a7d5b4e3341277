//! The encoder contract: a model written independently (Python `onnx` package) and our own
//! writer both run in tract and match references computed without tract; models that break
//! the contract are refused with the reason.
#![allow(clippy::unwrap_used, missing_docs)]

use mmplace_model::onnx_writer::{Architecture, ConvWeights, InputScale, encoder_onnx, random_weights};
use mmplace_model::{Encoder, ModelError};
use prost::Message;
use std::path::Path;
use tract_onnx::pb;

fn fixture(name: &str) -> Vec<u8> {
    // At run time first: a build cache shared by checkouts at other paths would bake in theirs.
    std::fs::read(
        Path::new(&std::env::var("CARGO_MANIFEST_DIR").unwrap_or_else(|_| env!("CARGO_MANIFEST_DIR").into()))
            .join("../../tests/fixtures/encoder")
            .join(name),
    )
    .unwrap()
}

fn npy(name: &str) -> Vec<f32> {
    npyz::NpyFile::new(&fixture(name)[..]).unwrap().into_vec::<f32>().unwrap()
}

#[test]
fn a_model_exported_by_the_onnx_package_runs_and_matches_numpy() {
    let encoder = Encoder::from_onnx_bytes(&fixture("tiny_encoder.onnx")).unwrap();
    let c = encoder.contract();
    assert_eq!((c.angle_bins, c.range_bins, c.descriptor_dim, c.batched), (16, 64, 128, true));
    let (input, expected) = (npy("tiny_input.npy"), npy("tiny_output.npy"));
    let got = encoder.embed_batch(&input, 3).unwrap();
    let worst = got.iter().zip(&expected).map(|(a, b)| (a - b).abs()).fold(0.0, f32::max);
    assert!(worst < 1e-5, "max |tract − numpy| = {worst}");
    // One at a time gives the same rows as the batch.
    let second = encoder.embed(&input[16 * 64..2 * 16 * 64]).unwrap();
    assert!(second.iter().zip(&got[128..256]).all(|(a, b)| (a - b).abs() < 1e-6));
}

/// Plain-Rust forward pass of the architecture (the reference for our writer).
fn reference(arch: &Architecture, weights: &[ConvWeights], x: &[f32]) -> Vec<f32> {
    let (mut h, mut w, mut c) = (arch.angle_bins, arch.range_bins, 1usize);
    let mut act: Vec<f64> = x.iter().map(|&v| f64::from(v)).collect();
    for (k, cw) in weights.iter().enumerate() {
        let cout = arch.channels[k];
        let mut conv = vec![0f64; cout * h * w];
        for o in 0..cout {
            for y in 0..h {
                for xx in 0..w {
                    let mut s = f64::from(cw.bias[o]);
                    for i in 0..c {
                        for dy in 0..3 {
                            for dx in 0..3 {
                                let (yy, xs) = (y as i64 + dy as i64 - 1, xx as i64 + dx as i64 - 1);
                                if yy >= 0 && xs >= 0 && (yy as usize) < h && (xs as usize) < w {
                                    s += f64::from(cw.weight[((o * c + i) * 3 + dy) * 3 + dx])
                                        * act[(i * h + yy as usize) * w + xs as usize];
                                }
                            }
                        }
                    }
                    conv[(o * h + y) * w + xx] = s.max(0.0);
                }
            }
        }
        let pool = arch.pools[k];
        let (ph, pw) = (h / pool.0, w / pool.1);
        let mut pooled = vec![f64::MIN; cout * ph * pw];
        for o in 0..cout {
            for y in 0..ph * pool.0 {
                for xx in 0..pw * pool.1 {
                    let p = &mut pooled[(o * ph + y / pool.0) * pw + xx / pool.1];
                    *p = p.max(conv[(o * h + y) * w + xx]);
                }
            }
        }
        (act, h, w, c) = (pooled, ph, pw, cout);
    }
    let norm = (act.iter().map(|v| v * v).sum::<f64>() + 1e-12).sqrt();
    act.iter().map(|v| (v / norm) as f32).collect()
}

#[test]
fn our_writer_matches_a_plain_rust_forward_pass() {
    // Blocks with pools of their own: (2, 4) then (2, 2).
    let arch = Architecture {
        angle_bins: 8,
        range_bins: 32,
        channels: vec![3, 5],
        pools: vec![(2, 4), (2, 2)],
        input_scale: InputScale::Linear,
        center: false,
    };
    let mut weights = random_weights(&arch, 7);
    for (k, w) in weights.iter_mut().enumerate() {
        w.bias = (0..w.bias.len()).map(|i| 0.01 * (i as f32 + k as f32) - 0.02).collect();
    }
    let encoder = Encoder::from_onnx_bytes(&encoder_onnx(&arch, &weights).unwrap()).unwrap();
    assert_eq!(encoder.contract().descriptor_dim, arch.descriptor_dim());
    let x: Vec<f32> = (0..8 * 32).map(|i| ((i * 37) % 101) as f32 / 100.0).collect();
    let got = encoder.embed(&x).unwrap();
    let want = reference(&arch, &weights, &x);
    let worst = got.iter().zip(&want).map(|(a, b)| (a - b).abs()).fold(0.0, f32::max);
    assert!(worst < 1e-5, "max |tract − reference| = {worst}");
}

#[test]
fn the_same_weights_run_over_more_rows_as_a_plain_forward_pass_of_the_wider_input() {
    let arch = Architecture {
        angle_bins: 8,
        range_bins: 32,
        channels: vec![3, 5],
        pools: vec![(2, 4), (2, 2)],
        input_scale: InputScale::Linear,
        center: false,
    };
    let weights = random_weights(&arch, 11);
    let bytes = encoder_onnx(&arch, &weights).unwrap();
    let wide = Encoder::from_onnx_bytes_with_rows(&bytes, 24).unwrap();
    let wider = Architecture { angle_bins: 24, ..arch.clone() };
    assert_eq!(wide.contract().angle_bins, 24);
    assert_eq!(wide.contract().descriptor_dim, wider.descriptor_dim());
    let x: Vec<f32> = (0..24 * 32).map(|i| ((i * 53) % 97) as f32 / 96.0).collect();
    let got = wide.embed(&x).unwrap();
    let want = reference(&wider, &weights, &x);
    let worst = got.iter().zip(&want).map(|(a, b)| (a - b).abs()).fold(0.0, f32::max);
    assert!(worst < 1e-5, "max |tract − reference| = {worst}");
    // Its identity is not the single-frame encoder's: maps of the two never mix.
    let single = Encoder::from_onnx_bytes(&bytes).unwrap();
    assert_eq!(single.identity().sha256, wide.identity().sha256);
    assert_ne!(single.identity(), wide.identity());
    assert!(matches!(Encoder::from_onnx_bytes_with_rows(&bytes, 0), Err(ModelError::Input(_))));
}

#[test]
fn the_log_input_scale_in_the_graph_is_ln_1_plus_x_over_the_frame_mean() {
    let arch = Architecture {
        angle_bins: 8,
        range_bins: 32,
        channels: vec![3, 5],
        pools: vec![(2, 4); 2],
        input_scale: InputScale::LogOverMean,
        center: false,
    };
    let weights = random_weights(&arch, 13);
    let encoder = Encoder::from_onnx_bytes(&encoder_onnx(&arch, &weights).unwrap()).unwrap();
    // A heatmap-like input: a floor near 0.01 of the peak and a few strong cells.
    let x: Vec<f32> =
        (0..8 * 32).map(|i| if i % 29 == 3 { 1.0 } else { 0.01 + ((i * 37) % 101) as f32 / 5000.0 }).collect();
    let mean = x.iter().map(|&v| f64::from(v)).sum::<f64>() / x.len() as f64;
    let scaled: Vec<f32> = x.iter().map(|&v| (1.0 + f64::from(v) / mean).ln() as f32).collect();
    let linear = Architecture { input_scale: InputScale::Linear, ..arch.clone() };
    let want = reference(&linear, &weights, &scaled);
    let got = encoder.embed(&x).unwrap();
    let worst = got.iter().zip(&want).map(|(a, b)| (a - b).abs()).fold(0.0, f32::max);
    assert!(worst < 1e-5, "max |tract − reference| = {worst}");
    // The scale divides the frame's gain out: any positive multiple gives the same descriptor.
    let louder: Vec<f32> = x.iter().map(|v| v * 37.5).collect();
    let again = encoder.embed(&louder).unwrap();
    assert!(again.iter().zip(&got).all(|(a, b)| (a - b).abs() < 1e-5));
    // And the Rust copy of the scaling the trainer and the tests use is the same function.
    let mut applied = x.clone();
    InputScale::LogOverMean.apply(&mut applied);
    assert!(applied.iter().zip(&scaled).all(|(a, b)| (a - b).abs() < 1e-6));
    // An all-zero input gives finite zeros through the scale, not NaN (ε under the mean).
    let mut zeros = vec![0.0f32; 8];
    InputScale::LogOverMean.apply(&mut zeros);
    assert!(zeros.iter().all(|&v| v == 0.0));
}

#[test]
fn the_two_shipped_architectures_have_the_documented_shapes() {
    assert_eq!(Architecture::paper().descriptor_dim(), 6144);
    assert_eq!(Architecture::default_cpu().descriptor_dim(), 2048);
    let arch = Architecture::default_cpu();
    let encoder = Encoder::from_onnx_bytes(&encoder_onnx(&arch, &random_weights(&arch, 1)).unwrap()).unwrap();
    let c = encoder.contract();
    assert_eq!((c.angle_bins, c.range_bins, c.descriptor_dim), (32, 512, 2048));
    let batch: Vec<f32> = (0..2 * 32 * 512).map(|i| (i % 13) as f32 / 13.0).collect();
    let d = encoder.embed_batch(&batch, 2).unwrap();
    for row in d.chunks(2048) {
        let n: f32 = row.iter().map(|v| v * v).sum::<f32>().sqrt();
        assert!((n - 1.0).abs() < 1e-4);
    }
}

fn edited(edit: impl FnOnce(&mut pb::ModelProto)) -> Vec<u8> {
    let arch = Architecture {
        angle_bins: 8,
        range_bins: 32,
        channels: vec![2],
        pools: vec![(2, 4); 1],
        input_scale: InputScale::Linear,
        center: false,
    };
    let mut model = pb::ModelProto::decode(&encoder_onnx(&arch, &random_weights(&arch, 3)).unwrap()[..]).unwrap();
    edit(&mut model);
    model.encode_to_vec()
}

fn contract_error(bytes: &[u8]) -> String {
    match Encoder::from_onnx_bytes(bytes) {
        Err(e @ ModelError::Contract(_)) => e.to_string(),
        Err(other) => panic!("expected a contract error, got {other}"),
        Ok(_) => panic!("a model that breaks the contract was accepted"),
    }
}

#[test]
fn models_that_break_the_contract_are_refused() {
    // Output not L2-normalised: stop after Flatten.
    let unnormalised = edited(|m| {
        let g = m.graph.as_mut().unwrap();
        g.node.truncate(g.node.len() - 5);
        g.output[0].name = "flat".into();
    });
    assert!(contract_error(&unnormalised).contains("L2-normalised"));
    // Batch fixed at 2.
    let fixed_batch = edited(|m| {
        let g = m.graph.as_mut().unwrap();
        for v in [&mut g.input[0], &mut g.output[0]] {
            if let Some(pb::type_proto::Value::TensorType(t)) = v.r#type.as_mut().and_then(|t| t.value.as_mut()) {
                t.shape.as_mut().unwrap().dim[0].value = Some(pb::tensor_shape_proto::dimension::Value::DimValue(2));
            }
        }
    });
    assert!(contract_error(&fixed_batch).contains("batch is fixed at 2"));
    // Two channels in: [N, 2, A, R].
    let two_channels = edited(|m| {
        let g = m.graph.as_mut().unwrap();
        if let Some(pb::type_proto::Value::TensorType(t)) = g.input[0].r#type.as_mut().and_then(|t| t.value.as_mut()) {
            t.shape.as_mut().unwrap().dim[1].value = Some(pb::tensor_shape_proto::dimension::Value::DimValue(2));
        }
    });
    assert!(Encoder::from_onnx_bytes(&two_channels).is_err());
    assert!(matches!(Encoder::from_onnx_bytes(b"not a model at all"), Err(ModelError::Load(_))));
    assert!(Encoder::from_onnx_bytes(&[]).is_err());
}

#[test]
fn bad_input_is_refused() {
    let encoder = Encoder::from_onnx_bytes(&fixture("tiny_encoder.onnx")).unwrap();
    let mut x = vec![0.5f32; 16 * 64];
    assert!(matches!(encoder.embed(&x[1..]), Err(ModelError::Input(_))));
    x[70] = f32::NAN;
    let e = encoder.embed(&x).unwrap_err().to_string();
    assert!(e.contains("value 70") && e.contains("not finite"), "{e}");
}

#[test]
fn a_model_exported_with_batch_fixed_at_one_runs_batches_frame_by_frame() {
    // What `torch.onnx.export` writes without dynamic axes: [1, 1, A, R] → [1, D].
    let fixed_one = edited(|m| {
        let g = m.graph.as_mut().unwrap();
        for v in [&mut g.input[0], &mut g.output[0]] {
            if let Some(pb::type_proto::Value::TensorType(t)) = v.r#type.as_mut().and_then(|t| t.value.as_mut()) {
                t.shape.as_mut().unwrap().dim[0].value = Some(pb::tensor_shape_proto::dimension::Value::DimValue(1));
            }
        }
    });
    let fixed = Encoder::from_onnx_bytes(&fixed_one).unwrap();
    assert!(!fixed.contract().batched);
    let symbolic = Encoder::from_onnx_bytes(&edited(|_| {})).unwrap();
    assert!(symbolic.contract().batched);
    let batch: Vec<f32> = (0..3 * 8 * 32).map(|i| ((i * 53) % 97) as f32 / 97.0).collect();
    let (a, b) = (fixed.embed_batch(&batch, 3).unwrap(), symbolic.embed_batch(&batch, 3).unwrap());
    assert_eq!(a.len(), 3 * fixed.contract().descriptor_dim);
    assert!(a.iter().zip(&b).all(|(x, y)| (x - y).abs() < 1e-6));
    // Rows differ between frames, so a batch is not one frame repeated.
    let d = fixed.contract().descriptor_dim;
    assert!(a[..d].iter().zip(&a[d..2 * d]).any(|(x, y)| (x - y).abs() > 1e-4));
}
