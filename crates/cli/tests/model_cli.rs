//! `mmplace model concat` writes one model that gives its members' descriptors, and refuses
//! members it cannot combine without writing anything.
#![allow(clippy::unwrap_used, missing_docs)]

mod common;

use common::mmplace;
use mmplace_model::Encoder;
use mmplace_model::onnx_writer::{Architecture, InputScale, encoder_onnx, random_weights};

fn arch(range_bins: usize) -> Architecture {
    Architecture {
        angle_bins: 8,
        range_bins,
        channels: vec![3, 5],
        pools: vec![(2, 4), (2, 2)],
        input_scale: InputScale::LogOverMean,
        center: false,
    }
}

#[test]
fn concat_writes_one_model_with_both_members_descriptors() {
    let dir = tempfile::tempdir().unwrap();
    let (a, b, out) = (dir.path().join("a.onnx"), dir.path().join("b.onnx"), dir.path().join("ab.onnx"));
    std::fs::write(&a, encoder_onnx(&arch(64), &random_weights(&arch(64), 1)).unwrap()).unwrap();
    std::fs::write(&b, encoder_onnx(&arch(64), &random_weights(&arch(64), 2)).unwrap()).unwrap();
    let o = mmplace(&[
        "model",
        "concat",
        "--member",
        a.to_str().unwrap(),
        "--member",
        b.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(stdout.contains("2 members") && stdout.contains("160-d"), "{stdout}");

    let combined = Encoder::from_onnx_bytes(&std::fs::read(&out).unwrap()).unwrap();
    let input: Vec<f32> = (0..8 * 64).map(|i| ((i * 37) % 101) as f32 / 100.0).collect();
    let got = combined.embed(&input).unwrap();
    let mut want = Encoder::from_onnx_bytes(&std::fs::read(&a).unwrap()).unwrap().embed(&input).unwrap();
    want.extend(Encoder::from_onnx_bytes(&std::fs::read(&b).unwrap()).unwrap().embed(&input).unwrap());
    assert_eq!(got.len(), 2 * 5 * 2 * 8);
    let worst = got.iter().zip(&want).map(|(g, w)| (g - w / 2f32.sqrt()).abs()).fold(0.0, f32::max);
    assert!(worst < 1e-6, "{worst}");
}

#[test]
fn members_of_different_inputs_are_refused_and_nothing_is_written() {
    let dir = tempfile::tempdir().unwrap();
    let (a, b, out) = (dir.path().join("a.onnx"), dir.path().join("b.onnx"), dir.path().join("ab.onnx"));
    std::fs::write(&a, encoder_onnx(&arch(64), &random_weights(&arch(64), 1)).unwrap()).unwrap();
    std::fs::write(&b, encoder_onnx(&arch(128), &random_weights(&arch(128), 2)).unwrap()).unwrap();
    let o = mmplace(&[
        "model",
        "concat",
        "--member",
        a.to_str().unwrap(),
        "--member",
        b.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("member 2 takes") && err.contains("b.onnx"), "{err}");
    assert!(!out.exists());
    let missing = dir.path().join("missing.onnx");
    let o = mmplace(&[
        "model",
        "concat",
        "--member",
        a.to_str().unwrap(),
        "--member",
        missing.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("missing.onnx"));
    assert!(!out.exists());
}
