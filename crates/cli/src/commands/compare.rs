//! The point-cloud methods of `mmplace eval`, and `mmplace eval --compare`: the paper's
//! `table_compare_if` — mmPlace, the descriptor that learns nothing, and the point-cloud
//! baselines on the same queries, beside the paper's figures, with each method's time per frame.

use std::path::Path;
use std::time::Instant;

use anyhow::{Context, Result, bail};
use mmplace::{Encoder, Place};
use mmplace_baselines::m2dp::{DIM as M2DP_DIM, m2dp};
use mmplace_baselines::scancontext::{ScanContext, ScanContextIndex, ScanContextParams};
use mmplace_core::pointcloud::{Point, PointCloudPlan};
use mmplace_core::{CaptureReader, HeatmapOptions, HeatmapPlan, RawFrame};
use mmplace_dataset::{Sequence, Split, open_sequence};
use mmplace_index::MapIndex;
use mmplace_model::prepare_input;
use mmplace_viz::{Series, line_plot_png};
use rayon::prelude::*;
use serde::Serialize;

use crate::clouds::{DetectionArg, PointCloudArgs, SequencePoints, accumulated, capture_config};
use crate::commands::eval::{
    Describer, EvalArgs, EvalSettings, MethodArg, SequenceResult, chosen_sequences, evaluate_sequence_with,
};
use crate::output::write_bytes;
use crate::radar_input::open_capture;

/// The shipped encoder of the pc-image baseline (`models/mmplace-pc-image.onnx`).
const PC_IMAGE_MODEL: &[u8] = include_bytes!("../../../../models/mmplace-pc-image.onnx");

/// A method on point clouds.
#[derive(Debug)]
pub enum PointCloudMethod {
    /// ScanContext: ring-key shortlist, column-shift distance.
    ScanContext,
    /// M2DP, L2.
    M2dp,
    /// The point-cloud image through a spatial encoder.
    PcImage(Encoder),
}

/// What a point-cloud method gives for one sequence.
#[derive(Debug)]
pub enum Described {
    /// Descriptors for an L2 index, map and queries end to end.
    Vectors {
        /// Map descriptors.
        map: Vec<f32>,
        /// Query descriptors.
        queries: Vec<f32>,
    },
    /// Rankings already made (ScanContext): per query, (map entry, distance) nearest first.
    Ranked(Vec<Vec<(usize, f32)>>),
}

/// The pc-image encoder in `path`, or the shipped one, with its label.
pub fn load_pc_image_encoder(path: Option<&Path>) -> Result<(Encoder, String)> {
    match path {
        Some(path) => {
            let bytes = std::fs::read(path).with_context(|| format!("cannot read model {}", path.display()))?;
            let e = Encoder::from_onnx_bytes(&bytes).with_context(|| format!("model {}", path.display()))?;
            Ok((e, path.file_name().map_or_else(|| path.display().to_string(), |n| n.to_string_lossy().into())))
        }
        None => Ok((
            Encoder::from_onnx_bytes(PC_IMAGE_MODEL).context("the shipped pc-image model")?,
            "mmplace-pc-image.onnx".into(),
        )),
    }
}

/// M2DP of a cloud; an empty cloud (nothing detected) gets the zero vector, which no frame
/// with points is near (their descriptors have norm √2).
fn m2dp_or_zero(points: &[Point]) -> Result<Vec<f32>> {
    if points.is_empty() {
        return Ok(vec![0.0; M2DP_DIM]);
    }
    Ok(m2dp(points)?)
}

/// ScanContext parameters for clouds searched out to `max_range_m`.
fn scancontext_params(max_range_m: f64) -> ScanContextParams {
    ScanContextParams::new(max_range_m as f32)
}

/// Describe (or rank) a sequence's map and query frames with a point-cloud method.
pub fn describe_clouds(
    method: &PointCloudMethod,
    points: &SequencePoints,
    split: &Split,
    name: &str,
) -> Result<Described> {
    let clouds = |ids: &[usize]| -> Vec<&[Point]> { ids.iter().map(|&i| &points.accumulated[i][..]).collect() };
    Ok(match method {
        PointCloudMethod::ScanContext => {
            let params = scancontext_params(points.clouds.max_range_m);
            let mut index = ScanContextIndex::new();
            for c in clouds(&split.database) {
                index.add(ScanContext::new(c, &params)?)?;
            }
            let ranked = clouds(&split.queries)
                .par_iter()
                .map(|c| Ok(index.search(&ScanContext::new(c, &params)?, &params)?))
                .collect::<Result<Vec<_>>>()?;
            Described::Ranked(ranked)
        }
        PointCloudMethod::M2dp => {
            let all = |ids: &[usize]| -> Result<Vec<f32>> {
                Ok(clouds(ids).par_iter().map(|c| m2dp_or_zero(c)).collect::<Result<Vec<_>>>()?.concat())
            };
            Described::Vectors { map: all(&split.database)?, queries: all(&split.queries)? }
        }
        PointCloudMethod::PcImage(encoder) => {
            let size = crate::pipeline::input_size(encoder);
            let map =
                crate::pipeline::embed_all(encoder, &points.images(&split.database, size)?, &format!("{name} map"))?;
            let queries =
                crate::pipeline::embed_all(encoder, &points.images(&split.queries, size)?, &format!("{name} queries"))?;
            Described::Vectors { map, queries }
        }
    })
}

/// The paper's figures (`table_compare_if`, milliSonic sequences 1–4): recall@1/5/10 and max
/// F1 per sequence, and the mean recall@1.
struct PaperRow {
    method: &'static str,
    per_sequence: [([f64; 3], f64); 4],
    mean_recall_at_1: f64,
}

const PAPER: [PaperRow; 6] = [
    PaperRow {
        method: "M2DP",
        per_sequence: [
            ([52.60, 62.77, 67.14], 0.714),
            ([40.16, 49.03, 53.59], 0.596),
            ([30.39, 41.78, 47.38], 0.471),
            ([45.40, 57.68, 63.74], 0.677),
        ],
        mean_recall_at_1: 42.13,
    },
    PaperRow {
        method: "LoGG3D",
        per_sequence: [
            ([56.59, 70.14, 74.80], 0.772),
            ([53.36, 69.55, 75.38], 0.723),
            ([38.71, 54.89, 62.29], 0.568),
            ([46.49, 67.16, 71.85], 0.681),
        ],
        mean_recall_at_1: 48.78,
    },
    PaperRow {
        method: "ScanContext",
        per_sequence: [
            ([51.46, 59.80, 64.12], 0.679),
            ([47.98, 56.85, 61.07], 0.653),
            ([43.61, 54.00, 59.37], 0.609),
            ([53.13, 57.91, 59.86], 0.737),
        ],
        mean_recall_at_1: 49.04,
    },
    PaperRow {
        method: "Kidnapped",
        per_sequence: [
            ([43.78, 51.37, 55.35], 0.696),
            ([39.98, 49.44, 53.75], 0.614),
            ([35.24, 46.74, 52.30], 0.552),
            ([50.03, 62.09, 66.51], 0.720),
        ],
        mean_recall_at_1: 42.25,
    },
    PaperRow {
        method: "AutoPlace",
        per_sequence: [
            ([58.40, 63.59, 65.72], 0.781),
            ([59.01, 65.47, 68.65], 0.753),
            ([53.69, 62.71, 67.47], 0.705),
            ([58.74, 64.63, 67.51], 0.764),
        ],
        mean_recall_at_1: 57.46,
    },
    PaperRow {
        method: "mmPlace",
        per_sequence: [
            ([88.47, 89.15, 89.27], 0.941),
            ([88.60, 90.40, 90.98], 0.943),
            ([88.16, 89.42, 89.90], 0.940),
            ([88.34, 89.38, 89.48], 0.941),
        ],
        mean_recall_at_1: 88.39,
    },
];

/// One compared method.
struct Arm {
    /// Table name.
    name: &'static str,
    /// Input column of the table.
    input: &'static str,
    /// The paper's rows this one stands beside.
    paper: &'static [&'static str],
    /// What makes its descriptors.
    describer: Describer,
    /// Which detections it reads (point-cloud methods).
    detection: Option<DetectionArg>,
    /// Sub-folder of its pictures.
    slug: &'static str,
}

/// One method's timing, single thread, ms per frame (median over the timed frames).
#[derive(Debug, Clone, Default, Serialize)]
struct Timing {
    /// Heatmap or point cloud (with accumulation) from the IF samples.
    input_ms: f64,
    /// Descriptor from that.
    descriptor_ms: f64,
    /// One query against the sequence's map (exact L2 scan, or ScanContext's shortlist and
    /// re-ranking).
    match_ms: f64,
    /// Points per accumulated cloud (point-cloud methods).
    points_per_cloud: Option<f64>,
}

#[derive(Debug, Serialize)]
struct ArmResult {
    name: &'static str,
    input: &'static str,
    /// The detection map of its point clouds (point-cloud methods).
    detection: Option<DetectionArg>,
    sequences: Vec<SequenceResult>,
    mean_recall_at_1: f64,
    timing: Timing,
}

/// Run `mmplace eval --compare`.
pub fn run(args: &EvalArgs) -> Result<()> {
    let sequences = chosen_sequences(&args.dataset, args.sequences.as_deref())?;
    if sequences.is_empty() {
        bail!("no sequences to evaluate in {}", args.dataset.display());
    }
    // Every point-cloud method reads the raw captures: say so before any work is done.
    for &n in &sequences {
        let bin = args.dataset.join(format!("sequence{n}/raw_data/adc_data.bin"));
        if !bin.exists() {
            bail!(
                "--compare needs the raw IF captures of every sequence, and {} is missing (make the dataset with `mmplace dataset --raw`)",
                bin.display()
            );
        }
    }
    std::fs::create_dir_all(&args.out).with_context(|| format!("cannot create {}", args.out.display()))?;
    let load = |m: MethodArg| Describer::load(m, args.model.as_deref(), args.pc_image_model.as_deref()).map(|d| d.0);
    let arms = vec![
        Arm {
            name: "mmPlace (shipped encoder)",
            input: "IF heatmap",
            paper: &["mmPlace"],
            describer: load(MethodArg::Encoder)?,
            detection: None,
            slug: "mmplace",
        },
        Arm {
            name: "pooled-log (learns nothing)",
            input: "IF heatmap",
            paper: &[],
            describer: load(MethodArg::PooledLog)?,
            detection: None,
            slug: "pooled-log",
        },
        Arm {
            name: "ScanContext",
            input: "point cloud",
            paper: &["ScanContext"],
            describer: load(MethodArg::Scancontext)?,
            detection: Some(DetectionArg::RangeAzimuth),
            slug: "scancontext",
        },
        Arm {
            name: "M2DP",
            input: "point cloud",
            paper: &["M2DP"],
            describer: load(MethodArg::M2dp)?,
            detection: Some(DetectionArg::RangeAzimuth),
            slug: "m2dp",
        },
        Arm {
            name: "ScanContext, range–Doppler detections",
            input: "point cloud",
            paper: &[],
            describer: load(MethodArg::Scancontext)?,
            detection: Some(DetectionArg::RangeDoppler),
            slug: "scancontext-rd",
        },
        Arm {
            name: "M2DP, range–Doppler detections",
            input: "point cloud",
            paper: &[],
            describer: load(MethodArg::M2dp)?,
            detection: Some(DetectionArg::RangeDoppler),
            slug: "m2dp-rd",
        },
        Arm {
            name: "pc-image (spatial encoder on the point-cloud image)",
            input: "point-cloud image",
            paper: &["Kidnapped", "AutoPlace"],
            describer: load(MethodArg::PcImage)?,
            detection: Some(DetectionArg::RangeAzimuth),
            slug: "pc-image",
        },
    ];
    let settings_for = |slug: &str, detection: Option<DetectionArg>| EvalSettings {
        index: args.index.kind(args.compact_dims),
        source: args.source,
        map_fraction: args.map_fraction,
        radius_m: args.radius,
        out: args.out.join(slug),
        save_descriptors: false,
        cloud: PointCloudArgs { detection: detection.unwrap_or(args.cloud.detection), ..args.cloud.clone() },
    };
    let mut results: Vec<Vec<SequenceResult>> = arms.iter().map(|_| Vec::new()).collect();
    for &n in &sequences {
        let seq = open_sequence(&args.dataset, n)?;
        // Each detection path's clouds once per sequence, shared by its methods.
        let mut points: Vec<(DetectionArg, SequencePoints)> = Vec::new();
        for (k, arm) in arms.iter().enumerate() {
            let settings = settings_for(arm.slug, arm.detection);
            std::fs::create_dir_all(&settings.out)
                .with_context(|| format!("cannot create {}", settings.out.display()))?;
            let shared = match arm.detection {
                Some(d) => {
                    if !points.iter().any(|p| p.0 == d) {
                        points.push((d, SequencePoints::of_sequence(&seq, &settings.cloud)?));
                    }
                    points.iter().find(|p| p.0 == d).map(|p| &p.1)
                }
                None => None,
            };
            let r = evaluate_sequence_with(&seq, &arm.describer, &settings, shared)?;
            eprintln!(
                "{}: {}: recall@1 {:.3}  @5 {:.3}  @10 {:.3}  max F1 {:.3}",
                r.name, arm.name, r.report.recall[0].1, r.report.recall[1].1, r.report.recall[2].1, r.report.max_f1
            );
            results[k].push(r);
        }
        compare_pr_picture(&seq.name, &arms, &results, &args.out)?;
    }
    let first = open_sequence(&args.dataset, sequences[0])?;
    let mut out = Vec::new();
    for (arm, seqs) in arms.iter().zip(results) {
        let settings = settings_for(arm.slug, arm.detection);
        let timing = time_method(&first, arm, &settings).with_context(|| format!("timing {}", arm.name))?;
        let mean = seqs.iter().map(|r| r.report.recall[0].1).sum::<f64>() / seqs.len() as f64;
        out.push(ArmResult {
            name: arm.name,
            input: arm.input,
            detection: arm.detection,
            sequences: seqs,
            mean_recall_at_1: mean,
            timing,
        });
    }
    let md = markdown(args, &arms, &out, &sequences);
    println!("{md}");
    write_bytes(&args.out.join("compare.md"), md.as_bytes())?;
    let doc = serde_json::json!({
        "dataset": args.dataset,
        "point_clouds": { "accumulate": args.cloud.accumulate, "angle_estimator": args.cloud.angle_estimator, "clutter_removal": args.cloud.clutter_removal },
        "timing_cpu": cpu_name(),
        "methods": out,
    });
    write_bytes(&args.out.join("compare.json"), serde_json::to_string_pretty(&doc)?.as_bytes())?;
    eprintln!(
        "wrote {}/compare.md, compare.json, the *_compare_pr.png pictures and each method's pictures in its folder",
        args.out.display()
    );
    Ok(())
}

/// Every method's precision–recall curve of one sequence in one picture.
fn compare_pr_picture(name: &str, arms: &[Arm], results: &[Vec<SequenceResult>], out: &Path) -> Result<()> {
    const COLOURS: [(u8, u8, u8); 7] =
        [(214, 39, 40), (127, 127, 127), (31, 119, 180), (44, 160, 44), (148, 103, 189), (140, 86, 75), (255, 127, 14)];
    let curves: Vec<(String, Vec<(f64, f64)>)> = arms
        .iter()
        .zip(results)
        .filter_map(|(arm, rs)| {
            let r = rs.last()?;
            let pts = r.report.pr_curve.iter().map(|p| (p.recall, p.precision)).collect();
            Some((format!("{} (max F1 {:.3})", arm.name, r.report.max_f1), pts))
        })
        .collect();
    let series: Vec<Series<'_>> = curves
        .iter()
        .enumerate()
        .map(|(i, (label, pts))| Series { points: pts, label, colour: COLOURS[i % COLOURS.len()] })
        .collect();
    let png =
        line_plot_png(&format!("{name}: precision–recall of every method"), "recall", "precision", &series, 1000, 700)?;
    write_bytes(&out.join(format!("{name}_compare_pr.png")), &png)
}

/// The machine's CPU model, for the timing figures.
fn cpu_name() -> String {
    std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|t| {
            t.lines()
                .find(|l| l.starts_with("model name"))
                .and_then(|l| l.split(':').nth(1))
                .map(|s| s.trim().to_string())
        })
        .unwrap_or_else(|| "unknown CPU".into())
}

fn median(mut v: Vec<f64>) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// Frames timed per method.
const TIMED_FRAMES: usize = 100;

/// One method's time per frame on one thread, over up to [`TIMED_FRAMES`] consecutive frames
/// of `seq`: the input from the IF samples (each frame read before its clock starts), the
/// descriptor, one query.
fn time_method(seq: &Sequence, arm: &Arm, settings: &EvalSettings) -> Result<Timing> {
    let raw = seq.dir.join("raw_data");
    let config = capture_config(&raw.join("radar.cfg"))?;
    let mut reader = CaptureReader::new(open_capture(&[raw.join("adc_data.bin")])?, &config)?;
    // A run of consecutive frames from the middle, as a stream delivers them.
    let n = seq.frames.len();
    let start = n.saturating_sub(TIMED_FRAMES) / 2;
    let positions: Vec<usize> = (start..n.min(start + TIMED_FRAMES)).collect();
    let split = seq.test_split(settings.map_fraction);
    let map_places = split.database.len();
    let mut timing = Timing::default();
    let (mut input_ms, mut descriptor_ms, mut match_ms) = (Vec::new(), Vec::new(), Vec::new());
    let read = |reader: &mut CaptureReader<_>, number: usize| -> Result<RawFrame> {
        let mut f = RawFrame::zeroed(reader.layout());
        reader.seek_to_frame(number as u64)?;
        if !reader.read_frame(&mut f)? {
            bail!("the capture ends before frame {number}");
        }
        Ok(f)
    };
    let ms = |t: Instant| t.elapsed().as_secs_f64() * 1e3;
    match (&arm.describer, arm.detection) {
        (Describer::Encoder(_) | Describer::Pooled(_), _) => {
            let mut plan = HeatmapPlan::new(&config, &HeatmapOptions::for_config(&config))?;
            let mut heatmap = plan.new_heatmap();
            let (a, r) = arm.describer.input_size();
            let dim = arm.describer.dim();
            let mut map = MapIndex::new(dim)?;
            let mut descriptors = Vec::new();
            for &i in &positions {
                let frame = read(&mut reader, seq.frames[i].index)?;
                let t = Instant::now();
                plan.compute(&frame, &mut heatmap)?;
                input_ms.push(ms(t));
                let t = Instant::now();
                let input = prepare_input(&heatmap, a, r)?;
                let d = match &arm.describer {
                    Describer::Encoder(e) => e.embed(&input)?,
                    Describer::Pooled(p) => p.describe(&input)?,
                    Describer::PointCloud(_) => unreachable!("matched above"),
                };
                descriptor_ms.push(ms(t));
                descriptors.push(d);
            }
            // A map of the sequence's size from the timed descriptors, repeated.
            for k in 0..map_places {
                map.add(
                    &descriptors[k % descriptors.len()],
                    Place { pose: mmplace::Pose::new(k as f64, 0.0, 0.0), frame: k as u32, sequence: String::new() },
                )?;
            }
            for d in &descriptors {
                let t = Instant::now();
                std::hint::black_box(map.search(d, mmplace::RETRIEVED)?);
                match_ms.push(ms(t));
            }
        }
        (Describer::PointCloud(method), Some(_)) => {
            let options = settings.cloud.options();
            let depth = settings.cloud.frames()?;
            let mut plan = PointCloudPlan::new(&config, &options)?;
            let params = scancontext_params(plan.max_range_m());
            let spacing = config.range_bin_spacing_m(plan.range_fft_size());
            let mut sizes = Vec::new();
            let mut scs = Vec::new();
            let mut vectors = Vec::new();
            // Each frame is detected once, as in a stream; its cloud accumulates the ones before.
            let mut own: Vec<(usize, mmplace::Pose, Vec<Point>)> = Vec::new();
            for &i in &positions {
                let f = &seq.frames[i];
                let frame = read(&mut reader, f.index)?;
                let mut pts = Vec::new();
                let t = Instant::now();
                plan.compute(&frame, &mut pts)?;
                own.push((f.index, f.pose, pts));
                let frames: Vec<(usize, mmplace::Pose, &[Point])> = own.iter().map(|f| (f.0, f.1, &f.2[..])).collect();
                let cloud = accumulated(&frames, frames.len() - 1, depth);
                input_ms.push(ms(t));
                sizes.push(cloud.len() as f64);
                let t = Instant::now();
                match method {
                    PointCloudMethod::ScanContext => scs.push(ScanContext::new(&cloud, &params)?),
                    PointCloudMethod::M2dp => vectors.push(m2dp_or_zero(&cloud)?),
                    PointCloudMethod::PcImage(e) => {
                        let (a, r) = crate::pipeline::input_size(e);
                        let grid = mmplace_baselines::pc_image::PcImageGrid {
                            angle_bins: a,
                            range_bins: r,
                            range_spacing_m: spacing,
                        };
                        let mut img = Vec::new();
                        grid.render(&cloud, &mut img)?;
                        vectors.push(e.embed(&img)?);
                    }
                }
                descriptor_ms.push(ms(t));
            }
            timing.points_per_cloud = Some(sizes.iter().sum::<f64>() / sizes.len().max(1) as f64);
            if !scs.is_empty() {
                let mut index = ScanContextIndex::new();
                for k in 0..map_places {
                    index.add(scs[k % scs.len()].clone())?;
                }
                for q in &scs {
                    let t = Instant::now();
                    std::hint::black_box(index.search(q, &params)?);
                    match_ms.push(ms(t));
                }
            } else if let Some(first) = vectors.first() {
                let mut map = MapIndex::new(first.len())?;
                for k in 0..map_places {
                    map.add(
                        &vectors[k % vectors.len()],
                        Place {
                            pose: mmplace::Pose::new(k as f64, 0.0, 0.0),
                            frame: k as u32,
                            sequence: String::new(),
                        },
                    )?;
                }
                for d in &vectors {
                    let t = Instant::now();
                    std::hint::black_box(map.search(d, mmplace::RETRIEVED)?);
                    match_ms.push(ms(t));
                }
            }
        }
        (Describer::PointCloud(_), None) => bail!("a point-cloud method without a detection path"),
    }
    timing.input_ms = median(input_ms);
    timing.descriptor_ms = median(descriptor_ms);
    timing.match_ms = median(match_ms);
    Ok(timing)
}

/// The paper-style table: per sequence recall@1/5/10 and max F1, mean recall@1, time per frame;
/// the paper's rows beside ours, and the rows we do not implement.
fn markdown(args: &EvalArgs, arms: &[Arm], results: &[ArmResult], sequences: &[usize]) -> String {
    let mut md = format!(
        "## {}: mmPlace against the point-cloud methods (the paper's `table_compare_if`)\n\n\
         Recall@1/5/10 in %, max F1; same map and queries for every method; point clouds: CA-CFAR \
         ({} frames accumulated with the odometry). Paper rows: milliSonic, the real AWR1642 data.\n\n",
        args.dataset.display(),
        args.cloud.accumulate
    );
    md.push_str("| input | method |");
    for &n in sequences {
        md.push_str(&format!(" seq {n} R@1/5/10 | max F1 |"));
    }
    md.push_str(" mean R@1 | points per cloud | input ms | descriptor ms | match ms |\n|---|---|");
    for _ in sequences {
        md.push_str("---|---|");
    }
    md.push_str("---|---|---|---|---|\n");
    let pct = |x: f64| 100.0 * x;
    for (arm, r) in arms.iter().zip(results) {
        md.push_str(&format!("| {} | **{}** |", r.input, r.name));
        for s in &r.sequences {
            let rec = &s.report.recall;
            md.push_str(&format!(
                " {:.1}/{:.1}/{:.1} | {:.3} |",
                pct(rec[0].1),
                pct(rec[1].1),
                pct(rec[2].1),
                s.report.max_f1
            ));
        }
        let t = &r.timing;
        md.push_str(&format!(
            " **{:.1}** | {} | {:.2} | {:.2} | {:.2} |\n",
            pct(r.mean_recall_at_1),
            t.points_per_cloud.map_or("—".into(), |p| format!("{p:.0}")),
            t.input_ms,
            t.descriptor_ms,
            t.match_ms
        ));
        for name in arm.paper {
            if let Some(p) = PAPER.iter().find(|p| p.method == *name) {
                md.push_str(&paper_row(p, sequences));
            }
        }
    }
    md.push_str("| point cloud | LoGG3D-Net: not implemented |\n");
    for p in PAPER.iter().filter(|p| p.method == "LoGG3D") {
        md.push_str(&paper_row(p, sequences));
    }
    md.push_str(
        "| point-cloud image | AutoPlace's full pipeline (Doppler dynamic-point removal, temporal LSTM, RCS re-ranking): not implemented |\n\
         | point-cloud image | Kidnapped Radar's full pipeline (VGG16, circular padding, NetVLAD): not implemented |\n\n",
    );
    md.push_str(&format!(
        "Paper rows are printed where our sequence numbers are 1–4 (milliSonic's). Timing: one thread, \
         median of up to {TIMED_FRAMES} frames of {}; input = heatmap or point cloud (with accumulation) from \
         the IF samples, match = one query against a map of the sequence's size; {}.\n",
        sequences.first().map_or(String::new(), |n| format!("sequence {n}")),
        cpu_name()
    ));
    md
}

fn paper_row(p: &PaperRow, sequences: &[usize]) -> String {
    let mut row = format!("| | *paper: {}* |", p.method);
    for &n in sequences {
        match (1..=4).contains(&n).then(|| p.per_sequence[n - 1]) {
            Some((r, f1)) => row.push_str(&format!(" *{:.1}/{:.1}/{:.1}* | *{f1:.3}* |", r[0], r[1], r[2])),
            None => row.push_str(" | |"),
        }
    }
    row.push_str(&format!(" *{:.1}* | | | | |\n", p.mean_recall_at_1));
    row
}
