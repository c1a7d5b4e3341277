//! The fused ReLU + block max-pool: the kernel against a naive reference, and the graph rewrite
//! against tract's own plan of the same model (which never sees the rewrite).
#![allow(clippy::unwrap_used, missing_docs)]

use mmplace_model::Encoder;
use mmplace_model::onnx_writer::{Architecture, encoder_onnx, random_weights};
use mmplace_model::pool::{block_max_pool, fuse_relu_max_pools};
use prost::Message;
use tract_onnx::pb;
use tract_onnx::prelude::*;

/// Max over each block by direct indexing, clamped at `floor`.
fn naive(input: &[f32], planes: usize, h: usize, w: usize, (kh, kw): (usize, usize), floor: f32) -> Vec<f32> {
    let (oh, ow) = (h / kh, w / kw);
    let mut out = Vec::new();
    for p in 0..planes {
        for i in 0..oh {
            for j in 0..ow {
                let mut m = floor;
                for di in 0..kh {
                    for dj in 0..kw {
                        m = m.max(input[(p * h + i * kh + di) * w + j * kw + dj]);
                    }
                }
                out.push(m);
            }
        }
    }
    out
}

#[test]
fn the_block_pool_matches_a_naive_pool_for_every_width_and_ragged_edges() {
    let (planes, h, w) = (3, 7, 26);
    let input: Vec<f32> = (0..planes * h * w).map(|i| (((i * 7919) % 211) as f32 - 105.0) / 10.0).collect();
    for kernel in [(2, 4), (2, 2), (3, 3), (1, 5), (4, 1)] {
        for floor in [f32::NEG_INFINITY, 0.0, 2.5] {
            let got = block_max_pool(&input, planes, h, w, kernel, floor);
            assert_eq!(got, naive(&input, planes, h, w, kernel, floor), "kernel {kernel:?}, floor {floor}");
        }
    }
}

fn plan_output(model: TypedModel, input: &Tensor) -> Vec<f32> {
    let plan = model.into_optimized().unwrap().into_runnable().unwrap();
    let out = plan.run(tvec!(input.clone().into())).unwrap();
    out[0].to_plain_array_view::<f32>().unwrap().iter().copied().collect()
}

fn typed(bytes: &[u8], arch: &Architecture) -> TypedModel {
    let fact = f32::fact([1, 1, arch.angle_bins, arch.range_bins]);
    let model = tract_onnx::onnx().model_for_read(&mut std::io::Cursor::new(bytes)).unwrap();
    model.with_input_fact(0, fact.into()).unwrap().into_typed().unwrap().into_decluttered().unwrap()
}

/// Rewritten and plain plans of `bytes` on one input; returns (pools replaced, max |Δ|).
fn compare(bytes: &[u8], arch: &Architecture) -> (usize, f32) {
    let x: Vec<f32> = (0..arch.angle_bins * arch.range_bins).map(|i| ((i * 37) % 101) as f32 / 50.0 - 1.0).collect();
    let input = Tensor::from_shape(&[1, 1, arch.angle_bins, arch.range_bins], &x).unwrap();
    let mut rewritten = typed(bytes, arch);
    let replaced = fuse_relu_max_pools(&mut rewritten).unwrap();
    let (a, b) = (plan_output(rewritten, &input), plan_output(typed(bytes, arch), &input));
    assert_eq!(a.len(), b.len());
    (replaced, a.iter().zip(&b).map(|(p, q)| (p - q).abs()).fold(0.0, f32::max))
}

#[test]
fn the_rewrite_replaces_every_encoder_pool_and_changes_nothing() {
    let arch = Architecture { angle_bins: 16, range_bins: 128, channels: vec![4, 8, 8], pool: (2, 4) };
    let bytes = encoder_onnx(&arch, &random_weights(&arch, 5)).unwrap();
    let (replaced, worst) = compare(&bytes, &arch);
    assert_eq!(replaced, 3);
    assert!(worst < 1e-6, "max |rewritten − tract| = {worst}");
    // The encoder runs the rewritten plan: no tract max-pool and no separate ReLU left.
    let ops = Encoder::from_onnx_bytes(&bytes).unwrap().plan_ops();
    assert_eq!(ops.iter().filter(|o| *o == "BlockMaxPool").count(), 3, "{ops:?}");
    assert!(!ops.iter().any(|o| o.contains("MaxPool") && o != "BlockMaxPool"), "{ops:?}");
    assert!(!ops.iter().any(|o| o.contains("MaxByScalar")), "{ops:?}");
}

fn edit(arch: &Architecture, change: impl FnOnce(&mut pb::GraphProto)) -> Vec<u8> {
    let bytes = encoder_onnx(arch, &random_weights(arch, 9)).unwrap();
    let mut model = pb::ModelProto::decode(&bytes[..]).unwrap();
    change(model.graph.as_mut().unwrap());
    model.encode_to_vec()
}

#[test]
fn a_model_written_by_the_onnx_package_gets_the_fused_pools_too() {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../tests/fixtures/encoder/tiny_encoder.onnx");
    let ops = Encoder::from_onnx_bytes(&std::fs::read(path).unwrap()).unwrap().plan_ops();
    assert!(ops.iter().any(|o| o == "BlockMaxPool"), "{ops:?}");
    assert!(!ops.iter().any(|o| o == "OptMaxPool" || o == "MaxPool"), "{ops:?}");
}

#[test]
fn a_pool_without_relu_keeps_negative_values() {
    let arch = Architecture { angle_bins: 8, range_bins: 64, channels: vec![3, 4], pool: (2, 4) };
    // Drop the first ReLU: pool0 reads the conv output directly.
    let bytes = edit(&arch, |g| {
        g.node.retain(|n| n.name != "relu0");
        for n in &mut g.node {
            if n.name == "pool0" {
                n.input[0] = "conv0".into();
            }
        }
    });
    let (replaced, worst) = compare(&bytes, &arch);
    assert_eq!(replaced, 2);
    assert!(worst < 1e-6, "max |rewritten − tract| = {worst}");
}

#[test]
fn overlapping_or_padded_pools_are_left_to_tract() {
    let arch = Architecture { angle_bins: 8, range_bins: 64, channels: vec![3], pool: (2, 4) };
    let set = |name: &'static str, values: Vec<i64>| {
        move |g: &mut pb::GraphProto| {
            for n in g.node.iter_mut().filter(|n| n.op_type == "MaxPool") {
                n.attribute.retain(|a| a.name != name);
                n.attribute.push(pb::AttributeProto {
                    name: name.into(),
                    r#type: pb::attribute_proto::AttributeType::Ints as i32,
                    ints: values.clone(),
                    ..Default::default()
                });
            }
        }
    };
    for (what, bytes) in [
        ("overlapping", edit(&arch, set("strides", vec![1, 2]))),
        ("padded", edit(&arch, set("pads", vec![0, 1, 0, 1]))),
    ] {
        let model = typed(&bytes, &arch);
        assert!(model.nodes().iter().any(|n| n.op().name() == "MaxPool"), "{what}: no pool to leave");
        let mut rewritten = model.clone();
        assert_eq!(fuse_relu_max_pools(&mut rewritten).unwrap(), 0, "{what} pool was rewritten");
    }
}
