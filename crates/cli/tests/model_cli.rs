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

/// A random encoder over `range_bins` columns written to `path`.
fn write_member(path: &std::path::Path, range_bins: usize, seed: u64) {
    std::fs::write(path, encoder_onnx(&arch(range_bins), &random_weights(&arch(range_bins), seed)).unwrap()).unwrap();
}

/// `mmplace model concat` of `members` into `out`.
fn concat(members: &[&std::path::Path], out: &std::path::Path) -> std::process::Output {
    let mut args = vec!["model".to_string(), "concat".into()];
    for m in members {
        args.extend(["--member".into(), m.to_str().unwrap().to_string()]);
    }
    args.extend(["--out".into(), out.to_str().unwrap().to_string()]);
    mmplace(&args.iter().map(String::as_str).collect::<Vec<_>>())
}

#[test]
fn concat_writes_one_model_with_both_members_descriptors() {
    let dir = tempfile::tempdir().unwrap();
    let (a, b, out) = (dir.path().join("a.onnx"), dir.path().join("b.onnx"), dir.path().join("ab.onnx"));
    write_member(&a, 64, 1);
    write_member(&b, 64, 2);
    let o = concat(&[&a, &b], &out);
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
    write_member(&a, 64, 1);
    write_member(&b, 128, 2);
    let o = concat(&[&a, &b], &out);
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("member 2 takes") && err.contains("b.onnx"), "{err}");
    assert!(!out.exists());
    let missing = dir.path().join("missing.onnx");
    let o = concat(&[&a, &missing], &out);
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("missing.onnx"));
    assert!(!out.exists());
}
