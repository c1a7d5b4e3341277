//! `mmplace eval`, `index build` and `query` on a simulated sequence with the shipped model:
//! the capture path and the heatmap path agree, a map queried with its own frames finds each
//! frame, and a damaged map file is refused by name.
#![allow(clippy::unwrap_used, missing_docs)]

mod common;

use common::{mmplace, ok};
use std::path::{Path, PathBuf};

fn model() -> String {
    Path::new(&std::env::var("CARGO_MANIFEST_DIR").unwrap_or_else(|_| env!("CARGO_MANIFEST_DIR").into()))
        .join("../../models/mmplace-default.onnx")
        .to_str()
        .unwrap()
        .to_string()
}

fn dataset(dir: &Path) -> PathBuf {
    let data = dir.join("data");
    ok(&mmplace(&[
        "dataset",
        "--preset",
        "mini",
        "--seed",
        "7",
        "--sequences",
        "1",
        "--raw",
        "--out",
        data.to_str().unwrap(),
    ]));
    data
}

fn eval(data: &Path, out: &Path, extra: &[&str]) -> serde_json::Value {
    let mut args = vec!["eval", "--dataset", data.to_str().unwrap(), "--out", out.to_str().unwrap()];
    let m = model();
    args.extend_from_slice(&["--model", &m, "--sequences", "1"]);
    args.extend_from_slice(extra);
    let o = mmplace(&args);
    ok(&o);
    assert!(String::from_utf8_lossy(&o.stdout).contains("| sequence1 |"));
    assert!(out.join("sequence1_pr.png").exists() && out.join("sequence1_trajectory.png").exists());
    serde_json::from_str(&std::fs::read_to_string(out.join("eval.json")).unwrap()).unwrap()
}

#[test]
fn eval_from_captures_equals_eval_from_heatmaps_and_recognises_places() {
    let dir = tempfile::tempdir().unwrap();
    let data = dataset(dir.path());
    let a = eval(&data, &dir.path().join("a"), &[]);
    let b = eval(&data, &dir.path().join("b"), &["--source", "captures"]);
    let (ra, rb) = (&a["sequences"][0]["report"], &b["sequences"][0]["report"]);
    assert_eq!(ra, rb, "the capture pipeline must give the same descriptors as the stored heatmaps");
    let r1 = ra["recall"][0][1].as_f64().unwrap();
    assert!(r1 >= 0.9, "recall@1 {r1}");
    assert!(ra["max_f1"].as_f64().unwrap() > 0.8);
    let c = eval(&data, &dir.path().join("c"), &["--index", "compact"]);
    let rc = c["sequences"][0]["report"]["recall"][0][1].as_f64().unwrap();
    assert!(rc >= r1 - 0.02, "compact recall@1 {rc} vs exact {r1}");
    // PCA keeps at most as many components as the map has entries (136 here), at most 248.
    let entries = c["sequences"][0]["map_entries"].as_u64().unwrap();
    assert_eq!(c["sequences"][0]["bytes_per_entry"].as_u64().unwrap(), entries.min(248) + 4);
    // The descriptor that learns nothing, by name; its wrong top-1 matches are counted as hubs.
    for (method, d) in [("pooled-log", "d"), ("pooled-linear", "e")] {
        let p = eval(&data, &dir.path().join(d), &["--method", method]);
        assert_eq!(p["method"], method);
        assert!(p["model"].as_str().unwrap().contains("no learning"), "{}", p["model"]);
        let seq = &p["sequences"][0];
        let (queries, r1) =
            (seq["report"]["queries"].as_f64().unwrap(), seq["report"]["recall"][0][1].as_f64().unwrap());
        assert!(r1 > 0.5, "{method}: recall@1 {r1}");
        let wrong = seq["hubness"]["wrong"].as_f64().unwrap();
        assert_eq!(wrong, (queries * (1.0 - r1)).round(), "{method}: wrong top-1 matches vs recall@1");
        let hubs: u64 = seq["hubness"]["wrong_hubs"].as_array().unwrap().iter().map(|h| h[1].as_u64().unwrap()).sum();
        let share = seq["hubness"]["wrong_top5_share"].as_f64().unwrap();
        assert!(wrong == 0.0 && share == 0.0 || (share - hubs as f64 / wrong).abs() < 1e-9);
    }
}

#[test]
fn a_map_queried_with_its_own_capture_finds_every_frame() {
    let dir = tempfile::tempdir().unwrap();
    let data = dataset(dir.path());
    let raw = data.join("sequence1/raw_data");
    let (bin, cfg, poses) = (raw.join("adc_data.bin"), raw.join("radar.cfg"), raw.join("radar_odometry.txt"));
    let map = dir.path().join("route.mmpmap");
    let m = model();
    let capture = ["--capture", bin.to_str().unwrap(), "--radar-config", cfg.to_str().unwrap()];
    let mut build =
        vec!["index", "build", "--poses", poses.to_str().unwrap(), "--model", &m, "--out", map.to_str().unwrap()];
    build.extend_from_slice(&capture);
    ok(&mmplace(&build));
    let mut query = vec!["query", "--map", map.to_str().unwrap(), "--model", &m, "--top", "1"];
    query.extend_from_slice(&capture);
    let o = mmplace(&query);
    ok(&o);
    let lines: Vec<serde_json::Value> =
        String::from_utf8_lossy(&o.stdout).lines().map(|l| serde_json::from_str(l).unwrap()).collect();
    let frames = std::fs::read_to_string(&poses).unwrap().lines().count();
    assert_eq!(lines.len(), frames);
    for l in &lines {
        assert_eq!(l["best"]["frame"], l["frame"], "{l}");
        assert!(l["best"]["distance"].as_f64().unwrap() < 1e-3, "{l}");
        assert_eq!(l["best"]["sequence"], "adc_data");
    }

    // The facade in-process, fed the same capture file in chunks of uneven sizes with the map
    // file attached, gives the CLI's matches: same entries, distances within 1e-5.
    let loaded = mmplace::load_radar_config(
        &std::fs::read(&cfg).unwrap(),
        mmplace::ConfigFormat::TiCfg,
        mmplace::ConfigOverrides::default(),
    )
    .unwrap();
    let encoder = mmplace::Encoder::from_onnx_bytes(&std::fs::read(model()).unwrap()).unwrap();
    let mut pipeline = mmplace::Pipeline::new(
        loaded.config,
        mmplace::PipelineOptions { top_k: 1, ..Default::default() },
        Some(mmplace::Embedder::new(encoder, "mmplace-default.onnx")),
    )
    .unwrap();
    pipeline.attach_map(mmplace::MapIndex::from_bytes(&std::fs::read(&map).unwrap()).unwrap()).unwrap();
    let capture_bytes = std::fs::read(&bin).unwrap();
    let mut facade = Vec::new();
    let mut descriptors: Vec<Vec<f32>> = Vec::new();
    let mut at = 0;
    for (k, size) in [7usize, 70_001, 1 << 20, 333, 5 << 18].into_iter().cycle().enumerate() {
        let end = (at + size).min(capture_bytes.len());
        pipeline
            .push(&capture_bytes[at..end], &mut |f| {
                facade.push((f.index, f.matches[0].frame, f.matches[0].distance));
                descriptors.push(f.descriptor.unwrap().to_vec());
                Ok(())
            })
            .unwrap();
        at = end;
        if at == capture_bytes.len() || k > 10_000 {
            break;
        }
    }
    assert_eq!(facade.len(), lines.len());
    for ((index, frame, distance), l) in facade.iter().zip(&lines) {
        assert_eq!(*index, l["frame"].as_u64().unwrap());
        assert_eq!(u64::from(*frame), l["best"]["frame"].as_u64().unwrap(), "{l}");
        assert!((f64::from(*distance) - l["best"]["distance"].as_f64().unwrap()).abs() < 1e-5, "{l}");
    }
    // Without --model the shipped encoder is used: the same map answers the same.
    let mut default_query = vec!["query", "--map", map.to_str().unwrap(), "--top", "1"];
    default_query.extend_from_slice(&capture);
    let o2 = mmplace(&default_query);
    ok(&o2);
    assert_eq!(o2.stdout, o.stdout);

    // Exported for a vector engine: the descriptors the facade computes from the capture, frame
    // by frame, and the poses of the odometry file, in order.
    let export = dir.path().join("export");
    ok(&mmplace(&["index", "export", "--map", map.to_str().unwrap(), "--out", export.to_str().unwrap()]));
    let npy = |name: &str| std::fs::read(export.join(name)).unwrap();
    let d_bytes = npy("descriptors.npy");
    let d = npyz::NpyFile::new(&d_bytes[..]).unwrap();
    let dim = descriptors[0].len() as u64;
    assert_eq!(d.shape(), &[descriptors.len() as u64, dim]);
    let exported: Vec<f32> = d.into_vec().unwrap();
    for (i, (row, want)) in exported.chunks(dim as usize).zip(&descriptors).enumerate() {
        let gap = row.iter().zip(want).map(|(a, b)| (a - b).abs()).fold(0.0f32, f32::max);
        assert!(gap < 1e-5, "entry {i}: exported descriptor differs by {gap}");
    }
    let p_bytes = npy("poses.npy");
    let p = npyz::NpyFile::new(&p_bytes[..]).unwrap();
    assert_eq!(p.shape(), &[frames as u64, 3]);
    let poses_out: Vec<f64> = p.into_vec().unwrap();
    for (line, row) in std::fs::read_to_string(&poses).unwrap().lines().zip(poses_out.chunks(3)) {
        let v: Vec<f64> = line.split_whitespace().skip(2).map(|x| x.parse().unwrap()).collect();
        assert_eq!(&v[..3], row, "{line}");
    }
    let csv = String::from_utf8(npy("places.csv")).unwrap();
    assert_eq!(csv.lines().count(), frames + 1);
    assert!(csv.lines().nth(2).unwrap().starts_with("1,adc_data,1,"), "{csv:.200}");
    let about: serde_json::Value = serde_json::from_slice(&npy("export.json")).unwrap();
    assert_eq!((about["entries"].as_u64(), about["store"].as_str()), (Some(frames as u64), Some("exact")));

    // A pose prior far from the route leaves nothing to match.
    let mut far = query.clone();
    far.extend_from_slice(&["--near", "5000,5000,10"]);
    let o = mmplace(&far);
    ok(&o);
    assert!(String::from_utf8_lossy(&o.stdout).lines().all(|l| l.contains("\"best\":null")));

    // A truncated map is refused with the reason, and the file is left as it was.
    let bytes = std::fs::read(&map).unwrap();
    std::fs::write(&map, &bytes[..bytes.len() - 100]).unwrap();
    let o = mmplace(&query);
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("checksum mismatch: the file is truncated or corrupt"), "{err}");
    // Extending it is refused too, and nothing is overwritten (no silent fresh map).
    let damaged = std::fs::read(&map).unwrap();
    let o = mmplace(&build);
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("not a readable map; it was left as it is"), "{err}");
    assert_eq!(std::fs::read(&map).unwrap(), damaged);
}

#[test]
fn a_map_refuses_another_encoder_by_name() {
    let dir = tempfile::tempdir().unwrap();
    let data = dataset(dir.path());
    let raw = data.join("sequence1/raw_data");
    let (bin, cfg, poses) = (raw.join("adc_data.bin"), raw.join("radar.cfg"), raw.join("radar_odometry.txt"));
    let map = dir.path().join("route.mmpmap");
    let capture = ["--capture", bin.to_str().unwrap(), "--radar-config", cfg.to_str().unwrap()];
    let mut build = vec!["index", "build", "--poses", poses.to_str().unwrap(), "--out", map.to_str().unwrap()];
    build.extend_from_slice(&capture);
    ok(&mmplace(&build));
    // Another encoder of the same descriptor size: the default architecture's random weights
    // (written by `bench`) twice side by side, as the shipped model is two members.
    let models = dir.path().join("models");
    std::fs::create_dir_all(&models).unwrap();
    ok(&mmplace(&["bench", "encoder", "--write-onnx", models.to_str().unwrap(), "--seconds", "0.01"]));
    let single = models.join("default_32x512.onnx");
    assert!(single.exists(), "{:?}", std::fs::read_dir(&models).unwrap().collect::<Vec<_>>());
    let other = models.join("random_pair.onnx");
    let (s, o) = (single.to_str().unwrap(), other.to_str().unwrap());
    ok(&mmplace(&["model", "concat", "--member", s, "--member", s, "--out", o]));
    let mut query = vec!["query", "--map", map.to_str().unwrap(), "--model", other.to_str().unwrap()];
    query.extend_from_slice(&capture);
    let o = mmplace(&query);
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("mmplace-default.onnx (shipped)") && err.contains("random_pair.onnx"), "{err}");
    assert!(err.contains("cannot be compared"), "{err}");
    let before = std::fs::read(&map).unwrap();
    let mut extend = build.clone();
    extend.extend_from_slice(&["--model", other.to_str().unwrap()]);
    assert!(!mmplace(&extend).status.success());
    assert_eq!(std::fs::read(&map).unwrap(), before);
}
