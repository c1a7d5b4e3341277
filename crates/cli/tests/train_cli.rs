//! `mmplace train` never replaces a checkpoint it cannot read.
#![cfg(feature = "train")]
#![allow(clippy::unwrap_used, missing_docs)]

mod common;

use common::mmplace;

#[test]
fn an_unreadable_checkpoint_is_refused_and_left_as_it_was() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("model.onnx");
    let ckpt = dir.path().join("model.ckpt");
    // A damaged checkpoint: refused by name before any training, and not touched.
    std::fs::write(&ckpt, b"not a checkpoint at all").unwrap();
    let dataset = dir.path().join("no-such-dataset");
    let args = ["train", "--dataset", dataset.to_str().unwrap(), "--out", out.to_str().unwrap()];
    let o = mmplace(&args);
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("model.ckpt"), "{err}");
    assert_eq!(std::fs::read(&ckpt).unwrap(), b"not a checkpoint at all");
    assert!(!out.exists());
    // A checkpoint path that cannot be read at all (a directory): refused with the reason.
    std::fs::remove_file(&ckpt).unwrap();
    std::fs::create_dir(&ckpt).unwrap();
    let o = mmplace(&args);
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("cannot read checkpoint") && err.contains("left as it is"), "{err}");
    assert!(ckpt.is_dir());
}

#[test]
fn zero_epochs_write_the_seeds_untrained_model_with_the_chosen_input_scale() {
    use mmplace_model::onnx_writer::{Architecture, InputScale, encoder_onnx, random_weights};
    let dir = tempfile::tempdir().unwrap();
    let dataset = dir.path().join("no-dataset-needed");
    let write = |name: &str, scale: &str| {
        let out = dir.path().join(name);
        let args = ["train", "--dataset", dataset.to_str().unwrap(), "--epochs", "0", "--seed", "5"];
        let o = mmplace(&[&args[..], &["--input-scale", scale, "--out", out.to_str().unwrap()]].concat());
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        std::fs::read(out).unwrap()
    };
    let (log, linear) = (write("log.onnx", "log-mean"), write("linear.onnx", "linear"));
    for (bytes, input_scale) in [(&log, InputScale::LogOverMean), (&linear, InputScale::Linear)] {
        let arch = Architecture { input_scale, ..Architecture::default_cpu() };
        assert_eq!(bytes, &encoder_onnx(&arch, &random_weights(&arch, 5)).unwrap());
    }
    // The same weights with and without the scale are different functions of the same heatmap.
    let x: Vec<f32> = (0..32 * 512).map(|i| ((i * 7) % 97) as f32 / 96.0).collect();
    let embed = |b: &[u8]| mmplace_model::Encoder::from_onnx_bytes(b).unwrap().embed(&x).unwrap();
    let (a, b) = (embed(&log), embed(&linear));
    assert!(a.iter().zip(&b).any(|(p, q)| (p - q).abs() > 1e-3));
}

#[test]
fn a_world_given_twice_is_refused_before_any_reading() {
    let dir = tempfile::tempdir().unwrap();
    let data = dir.path().join("data");
    std::fs::create_dir(&data).unwrap();
    let out = dir.path().join("m.onnx");
    let (d, o) = (data.to_str().unwrap(), out.to_str().unwrap());
    // The training sequence again as an extra world, and an extra world held out too.
    for extra in [
        &["--extra-train-dataset", d, "--extra-train-sequences", "0"][..],
        &[
            "--extra-train-dataset",
            d,
            "--extra-train-sequences",
            "3",
            "--held-out-dataset",
            d,
            "--held-out-sequences",
            "3",
        ],
    ] {
        let o =
            mmplace(&[&["train", "--dataset", d, "--sequence", "0", "--epochs", "1", "--out", o][..], extra].concat());
        assert!(!o.status.success());
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(err.contains("is given twice"), "{err}");
        assert!(!out.exists());
    }
}

#[test]
fn one_simulated_world_under_two_paths_is_the_same_world() {
    // Two copies of one benchmark (same generator, preset and seed): a world is named by what it
    // is, not where it lies, so the copy's sequence 0 is the training world again.
    let dir = tempfile::tempdir().unwrap();
    let meta = r#"{"generator_version": "mmplace-sim test", "preset": "standard", "seed": 5, "sequences": []}"#;
    let (a, b) = (dir.path().join("a"), dir.path().join("copy"));
    for root in [&a, &b] {
        std::fs::create_dir(root).unwrap();
        std::fs::write(root.join("dataset.json"), meta).unwrap();
    }
    let out = dir.path().join("m.onnx");
    let args = [
        "train",
        "--dataset",
        a.to_str().unwrap(),
        "--extra-train-dataset",
        b.to_str().unwrap(),
        "--extra-train-sequences",
        "0",
        "--epochs",
        "1",
        "--out",
        out.to_str().unwrap(),
    ];
    let o = mmplace(&args);
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("standard seed 5 (mmplace-sim test)#0 is given twice"), "{err}");
    assert!(!out.exists());
}
