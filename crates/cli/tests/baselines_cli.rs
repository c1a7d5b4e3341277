//! The point-cloud baselines from the command line: `mmplace pointcloud` on a simulated raw
//! capture, `mmplace eval --method scancontext|m2dp|pc-image`, and `--compare`'s table agreeing
//! with the methods run one by one.
#![allow(clippy::unwrap_used, missing_docs)]

mod common;

use common::{mmplace, ok};

/// The mini benchmark's sequence 1 (seed 7) in a fresh directory, with its raw IF capture when
/// `raw`: the directory and the dataset's path in it.
fn mini_sequence1(raw: bool) -> (tempfile::TempDir, std::path::PathBuf) {
    let dir = tempfile::tempdir().unwrap();
    let data = dir.path().join("data");
    let mut args =
        vec!["dataset", "--preset", "mini", "--seed", "7", "--sequences", "1", "--out", data.to_str().unwrap()];
    if raw {
        args.push("--raw");
    }
    ok(&mmplace(&args));
    (dir, data)
}

#[test]
fn pointcloud_writes_the_same_points_as_csv_and_npy_with_a_picture() {
    let (dir, data) = mini_sequence1(true);
    let raw = data.join("sequence1/raw_data");
    let run = |out: &str, extra: &[&str]| {
        let mut args = vec![
            "pointcloud",
            "--capture",
            raw.join("adc_data.bin").to_str().unwrap().to_string().leak(),
            "--radar-config",
            raw.join("radar.cfg").to_str().unwrap().to_string().leak(),
            "--poses",
            raw.join("radar_odometry.txt").to_str().unwrap().to_string().leak(),
            "--frames",
            "10..20",
            "--out",
            dir.path().join(out).to_str().unwrap().to_string().leak(),
        ];
        args.extend_from_slice(extra);
        mmplace(&args)
    };
    ok(&run("pc.csv", &[]));
    ok(&run("pc.npy", &[]));
    let csv = std::fs::read_to_string(dir.path().join("pc.csv")).unwrap();
    let mut lines = csv.lines();
    assert_eq!(lines.next(), Some("frame,x_m,y_m,velocity_m_per_s,snr"));
    let rows: Vec<Vec<f64>> = lines.map(|l| l.split(',').map(|v| v.parse().unwrap()).collect()).collect();
    let frames: std::collections::BTreeSet<u64> = rows.iter().map(|r| r[0] as u64).collect();
    assert_eq!(frames, (10..20).collect(), "every selected frame has points, no other");
    for r in &rows {
        // Detections lie in front of the radar or beside it, within the range searched (50 m);
        // accumulated ones from earlier frames may be slightly behind after the vehicle moved.
        assert!(r[1].hypot(r[2]) < 55.0 && r[1] > -5.0, "{r:?}");
        assert!(r[4] > 0.0, "a detection is above its noise floor: {r:?}");
    }
    let bytes = std::fs::read(dir.path().join("pc.npy")).unwrap();
    let npy = npyz::NpyFile::new(&bytes[..]).unwrap();
    assert_eq!(npy.shape(), &[rows.len() as u64, 5]);
    let values: Vec<f32> = npy.into_vec().unwrap();
    for (row, v) in rows.iter().zip(values.chunks(5)) {
        for (a, &b) in row.iter().zip(v) {
            assert!((a - f64::from(b)).abs() < 1e-4, "{row:?} vs {v:?}");
        }
    }
    assert!(dir.path().join("pc.png").exists());
    // Without accumulation each frame has fewer points.
    ok(&run("one.csv", &["--accumulate", "1"]));
    let single = std::fs::read_to_string(dir.path().join("one.csv")).unwrap().lines().count() - 1;
    assert!(single * 2 < rows.len(), "{single} single-frame points vs {} accumulated", rows.len());
    // Bad input is a clear error.
    let o = run("bad.txt", &[]);
    assert!(!o.status.success() && String::from_utf8_lossy(&o.stderr).contains(".csv or .npy"));
}

#[test]
fn compare_agrees_with_each_method_alone_and_prints_the_papers_rows() {
    let (dir, data) = mini_sequence1(true);
    let d = data.to_str().unwrap();
    let recall_alone = |method: &str| -> f64 {
        let out = dir.path().join(method);
        ok(&mmplace(&["eval", "--dataset", d, "--sequences", "1", "--method", method, "--out", out.to_str().unwrap()]));
        let doc: serde_json::Value = serde_json::from_slice(&std::fs::read(out.join("eval.json")).unwrap()).unwrap();
        doc["sequences"][0]["report"]["recall"][0][1].as_f64().unwrap()
    };
    let out = dir.path().join("compare");
    let o = mmplace(&["eval", "--dataset", d, "--sequences", "1", "--compare", "--out", out.to_str().unwrap()]);
    ok(&o);
    let md = String::from_utf8_lossy(&o.stdout);
    for row in [
        "**ScanContext**",
        "**M2DP**",
        "**pc-image",
        "*paper: ScanContext*",
        "*paper: AutoPlace*",
        "LoGG3D-Net: not implemented",
    ] {
        assert!(md.contains(row), "{row} missing from\n{md}");
    }
    let doc: serde_json::Value = serde_json::from_slice(&std::fs::read(out.join("compare.json")).unwrap()).unwrap();
    let methods = doc["methods"].as_array().unwrap();
    let r1 = |name: &str| {
        let m = methods.iter().find(|m| m["name"] == name).unwrap();
        m["sequences"][0]["report"]["recall"][0][1].as_f64().unwrap()
    };
    for (name, method) in [("ScanContext", "scancontext"), ("M2DP", "m2dp")] {
        let alone = recall_alone(method);
        assert_eq!(r1(name), alone, "{name} in the table and alone");
        // A working method is far above chance (a random map entry is within 3 m of a mini
        // query a few % of the time).
        assert!(alone > 0.5, "{name}: recall@1 {alone}");
    }
    for m in methods {
        let t = &m["timing"];
        assert!(t["input_ms"].as_f64().unwrap() > 0.0 && t["descriptor_ms"].as_f64().unwrap() > 0.0, "{m}");
    }
    assert!(out.join("sequence1_compare_pr.png").exists());
}

#[test]
fn point_cloud_methods_without_raw_captures_say_how_to_get_them() {
    let (dir, data) = mini_sequence1(false);
    let o = mmplace(&[
        "eval",
        "--dataset",
        data.to_str().unwrap(),
        "--sequences",
        "1",
        "--method",
        "m2dp",
        "--out",
        dir.path().join("e").to_str().unwrap(),
    ]);
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("--raw") && err.contains("adc_data.bin"), "{err}");
    let o = mmplace(&[
        "eval",
        "--dataset",
        data.to_str().unwrap(),
        "--sequences",
        "1",
        "--compare",
        "--out",
        dir.path().join("c").to_str().unwrap(),
    ]);
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("--compare needs the raw IF captures") && err.contains("--raw"), "{err}");
    assert!(!dir.path().join("c").exists(), "nothing written before the check");
}
