//! `mmplace bench encoder`: times a user's ONNX file and reports what it read from it; writes
//! the built-in architectures as ONNX that load again; refuses what it cannot time.
#![allow(clippy::unwrap_used, missing_docs)]

mod common;

use common::{fixture, mmplace, ok};

#[test]
fn times_a_model_file_and_reports_its_shapes() {
    let model = fixture("encoder/tiny_encoder.onnx");
    let out = mmplace(&[
        "bench",
        "encoder",
        "--model",
        model.to_str().unwrap(),
        "--runs",
        "3",
        "--seconds",
        "0.02",
        "--json",
    ]);
    ok(&out);
    let line: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(line["input"], serde_json::json!([16, 64]));
    assert_eq!(line["descriptor_dim"], 128);
    let (min, median, max) =
        (line["min_ms"].as_f64().unwrap(), line["median_ms"].as_f64().unwrap(), line["max_ms"].as_f64().unwrap());
    assert!(min > 0.0 && min <= median && median <= max, "{line}");
}

#[test]
fn writes_the_built_in_architectures_as_loadable_onnx() {
    let dir = tempfile::tempdir().unwrap();
    let out = mmplace(&[
        "bench",
        "encoder",
        "--write-onnx",
        dir.path().to_str().unwrap(),
        "--runs",
        "1",
        "--seconds",
        "0.01",
    ]);
    ok(&out);
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.contains("32×512 → 2048") && text.contains("64×768 → 6144"), "{text}");
    let bytes = std::fs::read(dir.path().join("default_32x512.onnx")).unwrap();
    let c = mmplace_model::Encoder::from_onnx_bytes(&bytes).unwrap().contract();
    assert_eq!((c.angle_bins, c.range_bins, c.descriptor_dim), (32, 512, 2048));
}

#[test]
fn refuses_a_file_that_is_not_an_encoder() {
    let dir = tempfile::tempdir().unwrap();
    let bogus = dir.path().join("bogus.onnx");
    std::fs::write(&bogus, b"not a protobuf").unwrap();
    let out = mmplace(&["bench", "encoder", "--model", bogus.to_str().unwrap()]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("bogus.onnx") && err.contains("ONNX"), "{err}");
}
