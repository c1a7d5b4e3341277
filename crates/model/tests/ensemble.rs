//! Several encoders as one ONNX graph: the combined model's descriptor equals its members'
//! descriptors, each run as its own model, end to end and scaled by 1/√M; members that cannot
//! share an input are refused with the reason.
#![allow(clippy::unwrap_used, missing_docs)]

use mmplace_model::Encoder;
use mmplace_model::ensemble::concat_encoders;
use mmplace_model::onnx_writer::{Architecture, InputScale, encoder_onnx, random_weights};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn small(center: bool, input_scale: InputScale, pools: Vec<(usize, usize)>) -> Architecture {
    Architecture { angle_bins: 16, range_bins: 64, channels: vec![4, 6, 8], pools, input_scale, center }
}

/// A random member of the common small architecture.
fn member(seed: u64) -> Vec<u8> {
    let arch = small(false, InputScale::LogOverMean, vec![(2, 4), (2, 2), (2, 2)]);
    encoder_onnx(&arch, &random_weights(&arch, seed)).unwrap()
}

fn heatmaps(n: usize, cells: usize, seed: u64) -> Vec<f32> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    (0..n * cells).map(|_| rng.random::<f32>().powi(3)).collect()
}

fn fixture(name: &str) -> Vec<u8> {
    std::fs::read(
        std::path::Path::new(
            &std::env::var("CARGO_MANIFEST_DIR").unwrap_or_else(|_| env!("CARGO_MANIFEST_DIR").into()),
        )
        .join("../../tests/fixtures/encoder")
        .join(name),
    )
    .unwrap()
}

/// Each member's descriptors, run as its own model, end to end per frame and scaled by 1/√M.
fn expected(members: &[&[u8]], input: &[f32], n: usize, rows: Option<usize>) -> Vec<f32> {
    let encoders: Vec<Encoder> = members
        .iter()
        .map(|b| match rows {
            Some(r) => Encoder::from_onnx_bytes_with_rows(b, r).unwrap(),
            None => Encoder::from_onnx_bytes(b).unwrap(),
        })
        .collect();
    let outputs: Vec<Vec<f32>> = encoders.iter().map(|e| e.embed_batch(input, n).unwrap()).collect();
    let scale = 1.0 / (members.len() as f32).sqrt();
    (0..n)
        .flat_map(|i| {
            encoders.iter().zip(&outputs).flat_map(move |(e, o)| {
                let d = e.contract().descriptor_dim;
                o[i * d..(i + 1) * d].iter().map(move |v| v * scale)
            })
        })
        .collect()
}

fn worst(a: &[f32], b: &[f32]) -> f32 {
    assert_eq!(a.len(), b.len());
    a.iter().zip(b).map(|(x, y)| (x - y).abs()).fold(0.0, f32::max)
}

#[test]
fn the_ensemble_gives_its_members_descriptors_end_to_end() {
    // Three different members: log and linear input scales, a centred one, other pools (so
    // another descriptor length).
    let archs = [
        small(false, InputScale::LogOverMean, vec![(2, 4), (2, 2), (2, 2)]),
        small(true, InputScale::Linear, vec![(2, 4), (2, 2), (2, 2)]),
        small(false, InputScale::LogOverMean, vec![(2, 2), (2, 2), (1, 2)]),
    ];
    let bytes: Vec<Vec<u8>> =
        archs.iter().enumerate().map(|(k, a)| encoder_onnx(a, &random_weights(a, 40 + k as u64)).unwrap()).collect();
    let members: Vec<&[u8]> = bytes.iter().map(Vec::as_slice).collect();
    let combined = Encoder::from_onnx_bytes(&concat_encoders(&members).unwrap()).unwrap();
    let c = combined.contract();
    let dims: usize = archs.iter().map(Architecture::descriptor_dim).sum();
    assert_eq!((c.angle_bins, c.range_bins, c.descriptor_dim, c.batched), (16, 64, dims, true));
    // 8 channels over 2 × 4 cells twice, then over 4 × 8.
    assert_eq!(dims, 2 * 8 * 2 * 4 + 8 * 4 * 8);

    let n = 4;
    let input = heatmaps(n, 16 * 64, 1);
    let got = combined.embed_batch(&input, n).unwrap();
    let want = expected(&members, &input, n, None);
    assert!(worst(&got, &want) < 1e-6, "max |ensemble − members| = {}", worst(&got, &want));
    for d in got.chunks_exact(dims) {
        let norm = d.iter().map(|x| x * x).sum::<f32>().sqrt();
        assert!((norm - 1.0).abs() < 1e-5, "norm {norm}");
    }
    // Every member's pools are still replaced by the fused pool.
    let fused = combined.plan_ops().iter().filter(|o| o.contains("BlockMaxPool") || o.contains("ConvReluPool")).count();
    assert_eq!(fused, 9, "{:?}", combined.plan_ops());
}

#[test]
fn the_squared_distance_is_the_mean_of_the_members() {
    let (a, b) = (member(1), member(2));
    let combined = Encoder::from_onnx_bytes(&concat_encoders(&[&a, &b]).unwrap()).unwrap();
    let (ea, eb) = (Encoder::from_onnx_bytes(&a).unwrap(), Encoder::from_onnx_bytes(&b).unwrap());
    let input = heatmaps(2, 16 * 64, 2);
    let (x, y) = (&input[..16 * 64], &input[16 * 64..]);
    let sq = |e: &Encoder| {
        let (p, q) = (e.embed(x).unwrap(), e.embed(y).unwrap());
        p.iter().zip(&q).map(|(u, v)| (u - v) * (u - v)).sum::<f32>()
    };
    let (da, db, dc) = (sq(&ea), sq(&eb), sq(&combined));
    assert!(da > 1e-3 && db > 1e-3 && (da - db).abs() > 1e-4, "members must differ: {da} {db}");
    assert!((dc - (da + db) / 2.0).abs() < 1e-5, "{dc} vs ({da} + {db}) / 2");
}

#[test]
fn a_member_exported_elsewhere_joins_one_of_ours() {
    // The fixture was written by the Python onnx package (16 × 64 → 128).
    let foreign = fixture("tiny_encoder.onnx");
    let arch = small(false, InputScale::LogOverMean, vec![(2, 4), (2, 2), (2, 2)]);
    let ours = encoder_onnx(&arch, &random_weights(&arch, 3)).unwrap();
    let members: [&[u8]; 2] = [&foreign, &ours];
    let combined = Encoder::from_onnx_bytes(&concat_encoders(&members).unwrap()).unwrap();
    assert_eq!(combined.contract().descriptor_dim, 128 + arch.descriptor_dim());
    let input = heatmaps(3, 16 * 64, 3);
    let got = combined.embed_batch(&input, 3).unwrap();
    assert!(worst(&got, &expected(&members, &input, 3, None)) < 1e-6);
}

#[test]
fn the_ensemble_runs_over_wider_inputs_as_its_members_do() {
    // A turntable panorama: the members run over 48 rows, so does the ensemble.
    let (a, b) = (member(5), member(6));
    let combined = Encoder::from_onnx_bytes_with_rows(&concat_encoders(&[&a, &b]).unwrap(), 48).unwrap();
    // Two members of 8 channels over 6 × 4 cells.
    assert_eq!(combined.contract().descriptor_dim, 2 * 8 * 6 * 4);
    let input = heatmaps(1, 48 * 64, 4);
    let got = combined.embed(&input).unwrap();
    assert!(worst(&got, &expected(&[&a, &b], &input, 1, Some(48))) < 1e-6);
}

#[test]
fn members_that_cannot_share_an_input_are_refused() {
    let arch = small(false, InputScale::LogOverMean, vec![(2, 4), (2, 2), (2, 2)]);
    let a = encoder_onnx(&arch, &random_weights(&arch, 1)).unwrap();
    let err = concat_encoders(&[&a]).unwrap_err().to_string();
    assert!(err.contains("at least two members"), "{err}");

    let wide = Architecture { range_bins: 128, ..arch.clone() };
    let b = encoder_onnx(&wide, &random_weights(&wide, 2)).unwrap();
    let err = concat_encoders(&[&a, &b]).unwrap_err().to_string();
    assert!(err.contains("member 2 takes [N, 1, 16, 128], member 1 [N, 1, 16, 64]"), "{err}");

    let err = concat_encoders(&[&a, b"not an onnx model"]).unwrap_err().to_string();
    assert!(err.contains("member 2"), "{err}");

    // A member that breaks the contract (its output is not unit length) is named.
    use prost::Message;
    let mut model = tract_onnx::pb::ModelProto::decode(&a[..]).unwrap();
    let graph = model.graph.as_mut().unwrap();
    let last = graph.node.last_mut().unwrap();
    last.op_type = "Mul".into();
    let broken = model.encode_to_vec();
    let err = concat_encoders(&[&a, &a, &broken]).unwrap_err().to_string();
    assert!(err.contains("member 3") && err.contains("L2-normalised"), "{err}");

    // Members of different opsets cannot share one graph.
    let mut model = tract_onnx::pb::ModelProto::decode(&a[..]).unwrap();
    model.opset_import[0].version = 14;
    let newer = model.encode_to_vec();
    assert!(Encoder::from_onnx_bytes(&newer).is_ok(), "opset 14 alone is a fine encoder");
    let err = concat_encoders(&[&a, &newer]).unwrap_err().to_string();
    assert!(err.contains("member 2 imports opsets") && err.contains("14"), "{err}");

    // A node with a subgraph (an If) is refused by name.
    let mut model = tract_onnx::pb::ModelProto::decode(&a[..]).unwrap();
    let graph = model.graph.as_mut().unwrap();
    graph.node[0].attribute.push(tract_onnx::pb::AttributeProto {
        name: "then_branch".into(),
        g: Some(tract_onnx::pb::GraphProto::default()),
        ..Default::default()
    });
    let err = concat_encoders(&[&a, &model.encode_to_vec()]).unwrap_err().to_string();
    assert!(err.contains("member 2") && err.contains("subgraph"), "{err}");
}

#[test]
fn the_same_members_give_the_same_bytes() {
    // The model's SHA-256 keys every map: combining the same members again must not change it.
    let (a, b) = (member(1), member(2));
    let once = concat_encoders(&[&a, &b]).unwrap();
    assert_eq!(once, concat_encoders(&[&a, &b]).unwrap());
    use prost::Message;
    let model = tract_onnx::pb::ModelProto::decode(&once[..]).unwrap();
    assert!(model.producer_version.is_empty(), "{}", model.producer_version);
    // Swapping the members is another model (the descriptor's halves swap).
    assert_ne!(once, concat_encoders(&[&b, &a]).unwrap());
}
