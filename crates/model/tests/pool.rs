//! The fused ReLU + block max-pool: the kernel against a naive reference, and the graph rewrite
//! against tract's own plan of the same model (which never sees the rewrite).
#![allow(clippy::unwrap_used, missing_docs)]

use mmplace_model::Encoder;
use mmplace_model::onnx_writer::{Architecture, InputScale, encoder_onnx, random_weights};
use mmplace_model::pool::{Rewrite, block_max_pool, fuse_relu_max_pools};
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
    let mut input: Vec<f32> = (0..planes * h * w).map(|i| (((i * 7919) % 211) as f32 - 105.0) / 10.0).collect();
    // NaN never wins a comparison (as in tract's pool); infinities are ordinary values. Put them
    // in first rows and first columns of blocks, where a pass that starts from the data would
    // let them shadow the rest.
    input[0] = f32::NAN;
    input[w + 5] = f32::NAN;
    input[2 * h * w + 3] = f32::INFINITY;
    input[h * w + 8] = f32::NEG_INFINITY;
    for kernel in [(2, 4), (2, 2), (3, 3), (1, 5), (4, 1), (8, 30)] {
        for floor in [f32::NEG_INFINITY, 0.0, 2.5] {
            let got = block_max_pool(&input, h, w, kernel, floor).unwrap();
            let want = naive(&input, planes, h, w, kernel, floor);
            assert_eq!(got.len(), want.len(), "kernel {kernel:?}");
            assert!(
                got.iter().zip(&want).all(|(a, b)| a == b || (a.is_nan() && b.is_nan())),
                "kernel {kernel:?}, floor {floor}: {got:?} vs {want:?}"
            );
        }
    }
}

#[test]
fn the_block_pool_refuses_sizes_that_do_not_add_up() {
    assert_eq!(block_max_pool(&[1.0; 10], 2, 4, (2, 2), 0.0), None, "10 values are not whole 2×4 planes");
    assert_eq!(block_max_pool(&[1.0; 8], 2, 4, (0, 2), 0.0), None, "a zero kernel");
    assert_eq!(block_max_pool(&[], 0, 4, (2, 2), 0.0), Some(vec![]));
    assert_eq!(block_max_pool(&[1.0; 8], 2, 4, (4, 4), 0.0), Some(vec![]), "blocks larger than the plane");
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

/// Rewritten and plain plans of `bytes` on one input: what the rewrite did, the max |Δ| of the
/// first outputs, and the rewritten plan's first output.
fn compare(bytes: &[u8], arch: &Architecture) -> (Rewrite, f32, Vec<f32>) {
    let x: Vec<f32> = (0..arch.angle_bins * arch.range_bins).map(|i| ((i * 37) % 101) as f32 / 50.0 - 1.0).collect();
    let input = Tensor::from_shape(&[1, 1, arch.angle_bins, arch.range_bins], &x).unwrap();
    let mut rewritten = typed(bytes, arch);
    let done = fuse_relu_max_pools(&mut rewritten).unwrap();
    let (a, b) = (plan_output(rewritten, &input), plan_output(typed(bytes, arch), &input));
    assert_eq!(a.len(), b.len());
    (done, a.iter().zip(&b).map(|(p, q)| (p - q).abs()).fold(0.0, f32::max), a)
}

#[test]
fn the_rewrite_replaces_every_encoder_pool_and_changes_nothing() {
    let arch = Architecture {
        angle_bins: 16,
        range_bins: 128,
        channels: vec![4, 8, 8],
        pools: vec![(2, 4); 3],
        input_scale: InputScale::Linear,
        center: false,
    };
    let bytes = encoder_onnx(&arch, &random_weights(&arch, 5)).unwrap();
    let (done, worst, _) = compare(&bytes, &arch);
    assert_eq!(done, Rewrite { pools: 3, relus_folded: 3 });
    assert!(worst < 1e-6, "max |rewritten − tract| = {worst}");
    // The encoder runs the rewritten plan: no tract max-pool left (each pool on its own, or
    // fused with its conv where the CPU has FMA).
    let ops = Encoder::from_onnx_bytes(&bytes).unwrap().plan_ops();
    assert_eq!(ops.iter().filter(|o| *o == "BlockMaxPool" || *o == "ConvReluPool").count(), 3, "{ops:?}");
    assert!(!ops.iter().any(|o| o.contains("MaxPool") && o != "BlockMaxPool"), "{ops:?}");
}

#[test]
fn ragged_sizes_pool_in_floor_mode_as_tract_does() {
    // 10 × 70: blocks 2 × 4 leave a row and columns over at every level.
    let arch = Architecture {
        angle_bins: 10,
        range_bins: 70,
        channels: vec![3, 4],
        pools: vec![(2, 4); 2],
        input_scale: InputScale::Linear,
        center: false,
    };
    let (done, worst, _) = compare(&encoder_onnx(&arch, &random_weights(&arch, 11)).unwrap(), &arch);
    assert_eq!(done, Rewrite { pools: 2, relus_folded: 2 });
    assert!(worst < 1e-6, "max |rewritten − tract| = {worst}");
}

fn edit(arch: &Architecture, change: impl FnOnce(&mut pb::GraphProto)) -> Vec<u8> {
    let bytes = encoder_onnx(arch, &random_weights(arch, 9)).unwrap();
    let mut model = pb::ModelProto::decode(&bytes[..]).unwrap();
    change(model.graph.as_mut().unwrap());
    model.encode_to_vec()
}

#[test]
fn a_model_written_by_the_onnx_package_gets_the_fused_pools_too() {
    let path = std::path::Path::new(
        &std::env::var("CARGO_MANIFEST_DIR").unwrap_or_else(|_| env!("CARGO_MANIFEST_DIR").into()),
    )
    .join("../../tests/fixtures/encoder/tiny_encoder.onnx");
    let ops = Encoder::from_onnx_bytes(&std::fs::read(path).unwrap()).unwrap().plan_ops();
    assert!(ops.iter().any(|o| o == "BlockMaxPool" || o == "ConvReluPool"), "{ops:?}");
    assert!(!ops.iter().any(|o| o == "OptMaxPool" || o == "MaxPool"), "{ops:?}");
}

#[test]
fn a_pool_without_relu_keeps_negative_values() {
    let arch = Architecture {
        angle_bins: 8,
        range_bins: 64,
        channels: vec![3],
        pools: vec![(2, 4); 1],
        input_scale: InputScale::Linear,
        center: false,
    };
    // Drop the ReLU: the pool reads the conv output directly, and so does the descriptor. A
    // negative bias makes most block maxima negative.
    let bytes = edit(&arch, |g| {
        for t in g.initializer.iter_mut().filter(|t| t.name == "conv0.bias") {
            t.raw_data = (0..3).flat_map(|_| (-3.0f32).to_le_bytes()).collect();
        }
        g.node.retain(|n| n.name != "relu0");
        g.node.iter_mut().filter(|n| n.name == "pool0").for_each(|n| n.input[0] = "conv0".into());
    });
    let (done, worst, out) = compare(&bytes, &arch);
    assert_eq!(done, Rewrite { pools: 1, relus_folded: 0 });
    assert!(worst < 1e-6, "max |rewritten − tract| = {worst}");
    assert!(out.iter().any(|&v| v < 0.0), "no negative block maximum: the case is not exercised");
}

#[test]
fn a_relu_read_elsewhere_stays_and_a_constant_first_max_folds() {
    let arch = Architecture {
        angle_bins: 8,
        range_bins: 64,
        channels: vec![3, 4],
        pools: vec![(2, 4); 2],
        input_scale: InputScale::Linear,
        center: false,
    };
    // relu0 also feeds a second graph output; relu1 becomes Max(0, conv1), constant first
    // (tract's declutter puts the constant second, so that one folds).
    let bytes = edit(&arch, |g| {
        g.node.push(pb::NodeProto {
            op_type: "Mul".into(),
            name: "relu0_squared".into(),
            input: vec!["relu0".into(), "relu0".into()],
            output: vec!["relu0_squared".into()],
            ..Default::default()
        });
        g.output.push(pb::ValueInfoProto { name: "relu0_squared".into(), ..g.output[0].clone() });
        g.output[1].r#type = None;
        g.initializer.push(pb::TensorProto {
            name: "zero".into(),
            dims: vec![],
            data_type: pb::tensor_proto::DataType::Float as i32,
            raw_data: 0f32.to_le_bytes().to_vec(),
            ..Default::default()
        });
        for n in g.node.iter_mut().filter(|n| n.name == "relu1") {
            n.op_type = "Max".into();
            n.input = vec!["zero".into(), "conv1".into()];
        }
    });
    let (done, worst, _) = compare(&bytes, &arch);
    assert_eq!(done, Rewrite { pools: 2, relus_folded: 1 });
    assert!(worst < 1e-6, "max |rewritten − tract| = {worst}");
}

#[test]
fn overlapping_or_padded_pools_are_left_to_tract() {
    let arch = Architecture {
        angle_bins: 8,
        range_bins: 64,
        channels: vec![3],
        pools: vec![(2, 4); 1],
        input_scale: InputScale::Linear,
        center: false,
    };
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
        assert_eq!(fuse_relu_max_pools(&mut rewritten).unwrap().pools, 0, "{what} pool was rewritten");
    }
}
