//! `mmplace simulate` and `mmplace dataset` write real formats that the rest of the tool reads
//! back: captures, .cfg, poses, turntable logs, heatmaps, dataset.json.
#![allow(clippy::unwrap_used, missing_docs)]

mod common;

use common::{mmplace, ok};
use std::path::Path;
use std::process::Output;

fn simulate(out: &Path, extra: &[&str]) -> Output {
    let mut args =
        vec!["simulate", "--world", "parking", "--seed", "5", "--route-length", "6", "--out", out.to_str().unwrap()];
    args.extend_from_slice(extra);
    mmplace(&args)
}

#[test]
fn simulated_capture_reads_back_to_the_simulators_own_heatmaps() {
    let dir = tempfile::tempdir().unwrap();
    let sim = dir.path().join("sim");
    ok(&simulate(&sim, &["--passes", "map", "--heatmaps", "--turntable"]));
    let odometry = std::fs::read_to_string(sim.join("radar_odometry.txt")).unwrap();
    let frames = odometry.lines().count();
    assert!(frames > 20, "{frames} frames");
    for (k, line) in odometry.lines().enumerate() {
        let cols: Vec<&str> = line.split_whitespace().collect();
        assert_eq!(cols.len(), 5);
        assert_eq!(cols[0], format!("{k:05}"));
        let t: f64 = cols[1].parse().unwrap();
        assert!((t - k as f64 * 0.1).abs() < 1e-6);
    }
    let bin = std::fs::metadata(sim.join("adc_data.bin")).unwrap().len();
    assert_eq!(bin, frames as u64 * 1024 * 2 * 2 * 4 * 4);
    assert!(std::fs::read_to_string(sim.join("turntable.txt")).unwrap().lines().count() > 100);

    let back = dir.path().join("back");
    ok(&mmplace(&[
        "heatmap",
        "--capture",
        sim.join("adc_data.bin").to_str().unwrap(),
        "--radar-config",
        sim.join("radar.cfg").to_str().unwrap(),
        "--out",
        back.to_str().unwrap(),
    ]));
    for k in [0, frames / 2, frames - 1] {
        let name = format!("{k:05}.npy");
        assert_eq!(
            std::fs::read(back.join(&name)).unwrap(),
            std::fs::read(sim.join("heatmap").join(&name)).unwrap(),
            "{name}"
        );
    }
}

#[test]
fn same_seed_same_bytes() {
    let dir = tempfile::tempdir().unwrap();
    let (a, b) = (dir.path().join("a"), dir.path().join("b"));
    ok(&simulate(&a, &["--passes", "map,hard"]));
    ok(&simulate(&b, &["--passes", "map,hard"]));
    for f in ["adc_data.bin", "radar_odometry.txt", "radar.cfg", "truth.json"] {
        assert_eq!(std::fs::read(a.join(f)).unwrap(), std::fs::read(b.join(f)).unwrap(), "{f}");
    }
}

#[test]
fn bad_simulation_arguments_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let o = simulate(&dir.path().join("x"), &["--passes", "map,sideways"]);
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("unknown pass `sideways`"));
    let o = mmplace(&["dataset", "--preset", "enormous", "--out", dir.path().join("d").to_str().unwrap()]);
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("unknown preset"));
}

#[test]
fn dataset_has_the_millisonic_layout_and_is_reused() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("bench");
    let args = ["dataset", "--preset", "mini", "--out", out.to_str().unwrap(), "--sequences", "4"];
    ok(&mmplace(&args));
    let doc: serde_json::Value = serde_json::from_slice(&std::fs::read(out.join("dataset.json")).unwrap()).unwrap();
    let seq = &doc["sequences"][0];
    assert_eq!(seq["name"], "sequence4");
    assert_eq!(seq["area"], "parking");
    let frames = seq["frames"].as_u64().unwrap() as usize;
    let map_end = seq["map_frames"][1].as_u64().unwrap() as usize;
    assert!(map_end > 0 && map_end < frames);
    assert_eq!(seq["per_frame"]["lateral_offset_m"].as_array().unwrap().len(), frames);
    let lat_max = seq["per_frame"]["lateral_offset_m"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_f64().unwrap())
        .fold(0.0, f64::max);
    assert!(lat_max <= 1.05, "normal sequence strays {lat_max} m");
    let heatmaps = std::fs::read_dir(out.join("sequence4/heatmap")).unwrap().count();
    assert_eq!(heatmaps, frames);
    let first = std::fs::read(out.join("sequence4/heatmap/00000.npy")).unwrap();
    let npy = npyz::NpyFile::new(&first[..]).unwrap();
    assert_eq!(npy.shape(), &[64, 768]);
    assert_eq!(
        std::fs::read_to_string(out.join("sequence4/raw_data/radar_odometry.txt")).unwrap().lines().count(),
        frames
    );
    assert!(!out.join("sequence4/raw_data/adc_data.bin").exists(), "raw IF only with --raw");
    // A second run finds the sequence complete and leaves its files alone.
    let before = std::fs::metadata(out.join("sequence4/heatmap/00000.npy")).unwrap().modified().unwrap();
    ok(&mmplace(&args));
    assert_eq!(before, std::fs::metadata(out.join("sequence4/heatmap/00000.npy")).unwrap().modified().unwrap());
    // The in-progress marker is gone once a sequence is complete, and a run that stopped between
    // the two markers is mended by the next one instead of refused for good.
    let generating = out.join("sequence4").join(mmplace_dataset::GENERATING_MARKER);
    assert!(!generating.exists());
    std::fs::write(&generating, b"").unwrap();
    ok(&mmplace(&args));
    assert!(!generating.exists());
    assert_eq!(before, std::fs::metadata(out.join("sequence4/heatmap/00000.npy")).unwrap().modified().unwrap());
}
