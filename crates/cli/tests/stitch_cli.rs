//! `mmplace eval --stitch`: a simulated turntable sequence matched frame by frame, with
//! fixed-step and with relative-pose panoramas; the rotations estimated between neighbouring
//! frames are checked against the simulator's own turntable and vehicle headings.
#![allow(clippy::unwrap_used, missing_docs)]

mod common;

use common::{mmplace, ok};

#[test]
fn stitching_a_turntable_sequence_places_frames_by_their_true_rotation_and_helps_recall() {
    let dir = tempfile::tempdir().unwrap();
    let data = dir.path().join("data");
    // The mini benchmark's second parking hall: the turntable sweeps through every pass.
    ok(&mmplace(&["dataset", "--preset", "mini", "--seed", "7", "--sequences", "9", "--out", data.to_str().unwrap()]));
    let out = dir.path().join("eval");
    let o = mmplace(&[
        "eval",
        "--dataset",
        data.to_str().unwrap(),
        "--sequences",
        "9",
        "--stitch",
        "none,fixed,relative",
        "--out",
        out.to_str().unwrap(),
    ]);
    ok(&o);
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(stdout.contains("| sequence9 | RP-HC (relative pose) |"), "{stdout}");
    let doc: serde_json::Value = serde_json::from_slice(&std::fs::read(out.join("stitch.json")).unwrap()).unwrap();
    let arms = doc["sequences"][0]["arms"].as_array().unwrap();
    let arm = |name: &str| arms.iter().find(|a| a["stitch"] == name).unwrap();
    let (none, fixed, relative) = (arm("none"), arm("fixed"), arm("relative"));
    for a in [fixed, relative] {
        assert!(a["map_entries"].as_u64().unwrap() > 0 && a["queries"].as_u64().unwrap() > 0, "{a}");
        // A 180° sweep at up to 15° per frame, starting and stopping: at least 12 frames a cycle.
        let per = a["frames_per_panorama"].as_f64().unwrap();
        assert!((12.0..=30.0).contains(&per), "{per} frames per panorama");
    }
    // The turntable starts and stops, so the fixed step is off by far more than the estimates.
    let err = |a: &serde_json::Value, k: &str| a["offset_error"][k].as_f64().unwrap();
    assert!(err(relative, "mean_abs_deg") < 2.0, "{}", relative["offset_error"]);
    assert!(err(relative, "p95_abs_deg") < 6.0, "{}", relative["offset_error"]);
    assert!(err(fixed, "mean_abs_deg") > 2.0 * err(relative, "mean_abs_deg"), "{}", fixed["offset_error"]);
    // The panoramas see the whole sweep; single frames a third of it.
    let r1 = |a: &serde_json::Value| a["subsets"]["all"]["recall"][0][1].as_f64().unwrap();
    assert!(r1(relative) >= r1(none), "RP-HC {} vs frames {}", r1(relative), r1(none));
    // The picture: eight frames of a cycle on two rows of four, then the two panoramas.
    let png = std::fs::read(out.join("sequence9_stitch.png")).unwrap();
    let decoder = png::Decoder::new(std::io::Cursor::new(png));
    let reader = decoder.read_info().unwrap();
    assert_eq!((reader.info().width, reader.info().height), (4 * 480, 3 * 360));
}

#[test]
fn stitching_without_turntable_frames_says_so() {
    let dir = tempfile::tempdir().unwrap();
    let data = dir.path().join("data");
    ok(&mmplace(&["dataset", "--preset", "mini", "--seed", "7", "--sequences", "4", "--out", data.to_str().unwrap()]));
    let o = mmplace(&[
        "eval",
        "--dataset",
        data.to_str().unwrap(),
        "--sequences",
        "4",
        "--stitch",
        "relative",
        "--out",
        dir.path().join("eval").to_str().unwrap(),
    ]);
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("sequence4: no turntable frames") && err.contains("has turntable frames"), "{err}");
}
