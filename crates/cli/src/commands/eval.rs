//! `mmplace eval`: the paper's evaluation on a dataset — map from each sequence's map frames,
//! queries from the rest; recall@N, max F1, PR curve, recall by offset; table, JSON, pictures.
//! Files and pictures here; the evaluation itself is the facade's (`mmplace::evaluate`).

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use clap::{Args, ValueEnum};
use mmplace::{EvalInput, Place, Pose, RankedInput, evaluate, evaluate_ranked};
use mmplace_dataset::{Sequence, open_sequence, test_sequences};
use mmplace_eval::{Report, TableRow, markdown_table};
use mmplace_model::Encoder;
use mmplace_model::pooled::{PooledDescriptor, PooledScale};
use mmplace_viz::{Scatter, Segments, Series, line_plot_png, top_down_png};
use rayon::prelude::*;
use serde::Serialize;

use crate::clouds::{PointCloudArgs, SequencePoints};
use crate::commands::compare::{Described, PointCloudMethod, describe_clouds, load_pc_image_encoder};
use crate::commands::stitched::{BlendArg, PanoramaDescriber, StitchArg, evaluate_stitched, has_turntable};
use crate::output::{write_bytes, write_npy_f32};
use crate::pipeline::{Source, bar, embed_all, input_size, load_encoder, model_inputs};

/// What makes the descriptors.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum MethodArg {
    /// The encoder (--model, or the shipped one): mmPlace.
    #[value(alias = "mmplace")]
    Encoder,
    /// No learning: ln(1 + h / median) averaged in 4 × 8 blocks over 64 angle × the first 512
    /// range bins, mean removed, L2-normalised.
    PooledLog,
    /// No learning: as pooled-log, scaled by the mean instead of the median.
    PooledLogMean,
    /// No learning: the same pooling of the encoder's linear input (÷ max).
    PooledLinear,
    /// Point cloud: ScanContext (occupancy, 20 rings × 60 sectors, ring-key shortlist of 20,
    /// column-shift distance). Needs the raw captures.
    Scancontext,
    /// Point cloud: M2DP, 192-d, L2. Needs the raw captures.
    M2dp,
    /// Point-cloud image: the accumulated cloud as occupancy on the heatmap's grid through a
    /// spatial encoder trained on such images (--pc-image-model, or the shipped one). Needs
    /// the raw captures.
    PcImage,
}

/// A descriptor method, ready to describe frames.
#[derive(Debug)]
pub enum Describer {
    /// A trained (or any) encoder.
    Encoder(Encoder),
    /// A descriptor that learns nothing.
    Pooled(PooledDescriptor),
    /// A method on point clouds.
    PointCloud(PointCloudMethod),
}

impl Describer {
    /// The method `method` asks for (`model` for the encoder), with its label.
    pub fn load(method: MethodArg, model: Option<&Path>, pc_image_model: Option<&Path>) -> Result<(Self, String)> {
        let pooled =
            |scale, name: &str| (Describer::Pooled(PooledDescriptor::new(scale)), format!("{name} (no learning)"));
        Ok(match method {
            MethodArg::Encoder => {
                let (encoder, label) = load_encoder(model)?;
                (Describer::Encoder(encoder), label)
            }
            MethodArg::PooledLog => pooled(PooledScale::LogOverMedian, "pooled-log"),
            MethodArg::PooledLogMean => pooled(PooledScale::LogOverMean, "pooled-log-mean"),
            MethodArg::PooledLinear => pooled(PooledScale::Linear, "pooled-linear"),
            MethodArg::Scancontext => (Describer::PointCloud(PointCloudMethod::ScanContext), "ScanContext".into()),
            MethodArg::M2dp => (Describer::PointCloud(PointCloudMethod::M2dp), "M2DP".into()),
            MethodArg::PcImage => {
                let (encoder, label) = load_pc_image_encoder(pc_image_model)?;
                (Describer::PointCloud(PointCloudMethod::PcImage(encoder)), format!("pc-image ({label})"))
            }
        })
    }

    /// The model input size (angle, range) it takes.
    pub fn input_size(&self) -> (usize, usize) {
        match self {
            Describer::Encoder(e) | Describer::PointCloud(PointCloudMethod::PcImage(e)) => input_size(e),
            Describer::Pooled(p) => (p.angle_bins, p.range_bins),
            Describer::PointCloud(_) => (0, 0),
        }
    }

    /// Descriptor length.
    pub fn dim(&self) -> usize {
        match self {
            Describer::Encoder(e) | Describer::PointCloud(PointCloudMethod::PcImage(e)) => e.contract().descriptor_dim,
            Describer::Pooled(p) => p.dim(),
            Describer::PointCloud(PointCloudMethod::M2dp) => mmplace_baselines::m2dp::DIM,
            Describer::PointCloud(PointCloudMethod::ScanContext) => 20 * 60,
        }
    }

    /// Descriptors of `inputs`, end to end.
    pub fn describe_all(&self, inputs: &[Vec<f32>], what: &str) -> Result<Vec<f32>> {
        match self {
            Describer::Encoder(e) => embed_all(e, inputs, what),
            // Its inputs are point-cloud images, which only `describe_clouds` makes.
            Describer::PointCloud(_) => bail!("{what}: this method describes point clouds, not heatmaps"),
            Describer::Pooled(p) => {
                let pb = bar(inputs.len(), what.to_string());
                let out = inputs
                    .par_iter()
                    .map(|x| {
                        pb.inc(1);
                        p.describe(x)
                    })
                    .collect::<Result<Vec<_>, _>>()?;
                pb.finish_and_clear();
                Ok(out.concat())
            }
        }
    }
}

/// Index stores on the command line.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum IndexArg {
    /// f32 descriptors, brute force.
    Exact,
    /// PCA + 8-bit codes learned on the map.
    Compact,
}

impl IndexArg {
    /// The facade's store with `compact_dims` PCA components for the compact one.
    pub fn kind(self, compact_dims: usize) -> mmplace::IndexKind {
        match self {
            IndexArg::Exact => mmplace::IndexKind::Exact,
            IndexArg::Compact => mmplace::IndexKind::Compact { dims: compact_dims },
        }
    }
}

/// Arguments of `mmplace eval`.
#[derive(Debug, Args)]
pub struct EvalArgs {
    /// Dataset in the milliSonic layout.
    #[arg(long)]
    pub dataset: PathBuf,
    /// Encoder (ONNX) [default: the shipped model].
    #[arg(long)]
    pub model: Option<PathBuf>,
    /// What makes the descriptors: the encoder, or a descriptor that learns nothing.
    #[arg(long, value_enum, default_value_t = MethodArg::Encoder)]
    pub method: MethodArg,
    /// Descriptor store.
    #[arg(long, value_enum, default_value_t = IndexArg::Exact)]
    pub index: IndexArg,
    /// PCA components of the compact store (bytes per entry − 4).
    #[arg(long, default_value_t = 248)]
    pub compact_dims: usize,
    /// Sequences to evaluate (comma-separated) [default: the test sequences, or all but 0].
    #[arg(long)]
    pub sequences: Option<String>,
    /// Heatmaps from the `.npy` files, or computed from the raw captures.
    #[arg(long, value_enum, default_value_t = Source::Heatmaps)]
    pub source: Source,
    /// Share of frames used as the map when the dataset does not say (real data; the official
    /// sequence 1 split is 10500 of 19000).
    #[arg(long, default_value_t = 10500.0 / 19000.0)]
    pub map_fraction: f64,
    /// Positive radius (m).
    #[arg(long, default_value_t = 3.0)]
    pub radius: f64,
    /// Output directory for eval.json, eval.md and the pictures.
    #[arg(long, default_value = "eval-out")]
    pub out: PathBuf,
    /// Also write each sequence's descriptors and positions as .npy (for peer comparisons).
    #[arg(long)]
    pub save_descriptors: bool,
    /// Turntable stitching to compare, comma-separated (e.g. none,fixed,relative): evaluates
    /// the turntable sequences only, each way, as the paper's `table_compare_hc`.
    #[arg(long, value_enum, value_delimiter = ',')]
    pub stitch: Vec<StitchArg>,
    /// How overlapping frames are combined in a panorama.
    #[arg(long, value_enum, default_value_t = BlendArg::Mean)]
    pub blend: BlendArg,
    /// Rotation search: each query panorama is also described at azimuth shifts up to ±this
    /// many degrees (in 7.5° steps) and a map entry ranks by the nearest (0: off). The vehicle's
    /// own heading differs between passes, and the panorama's anchor turns with it.
    #[arg(long, default_value_t = 0.0)]
    pub rotation_search: f64,
    /// The paper's `table_compare_if`: every method (mmPlace, the descriptor that learns
    /// nothing, ScanContext, M2DP, pc-image, and ScanContext and M2DP on OpenRadar's
    /// range–Doppler detections) on the same queries, with the paper's figures and each method's
    /// time per frame; each arm sets its own --detection. Needs the raw captures (`mmplace
    /// dataset --raw`).
    #[arg(long, conflicts_with_all = ["stitch", "method"])]
    pub compare: bool,
    /// Encoder of the pc-image method (ONNX, trained with `mmplace train --input pc-image`)
    /// [default: the shipped one].
    #[arg(long)]
    pub pc_image_model: Option<PathBuf>,
    #[command(flatten)]
    pub cloud: PointCloudArgs,
}

/// How to evaluate: what `mmplace eval` and `mmplace demo` share.
#[derive(Debug, Clone)]
pub struct EvalSettings {
    /// Descriptor store.
    pub index: mmplace::IndexKind,
    /// Where heatmaps come from.
    pub source: Source,
    /// Map share when the dataset does not say.
    pub map_fraction: f64,
    /// Positive radius, m.
    pub radius_m: f64,
    /// Where pictures (and descriptors) go.
    pub out: PathBuf,
    /// Write descriptors and positions as .npy.
    pub save_descriptors: bool,
    /// How the point-cloud methods make their clouds.
    pub cloud: PointCloudArgs,
}

/// One sequence's evaluation.
#[derive(Debug, Serialize)]
pub struct SequenceResult {
    /// Sequence name.
    pub name: String,
    /// From dataset.json, if any.
    pub description: String,
    /// Map entries.
    pub map_entries: usize,
    /// Metrics.
    pub report: Report,
    /// Bytes per map entry in the chosen store.
    pub bytes_per_entry: usize,
    /// How concentrated the top-1 matches are.
    pub hubness: mmplace::Hubness,
}

/// Evaluate one sequence with `method`; also writes its pictures under `settings.out`.
pub fn evaluate_sequence(seq: &Sequence, method: &Describer, settings: &EvalSettings) -> Result<SequenceResult> {
    evaluate_sequence_with(seq, method, settings, None)
}

/// [`evaluate_sequence`] with the sequence's point clouds already made (for the point-cloud
/// methods; made here when `None`).
pub fn evaluate_sequence_with(
    seq: &Sequence,
    method: &Describer,
    settings: &EvalSettings,
    points: Option<&SequencePoints>,
) -> Result<SequenceResult> {
    let split = seq.test_split(settings.map_fraction);
    if split.database.is_empty() || split.queries.is_empty() {
        bail!("{}: {} map and {} query frames", seq.name, split.database.len(), split.queries.len());
    }
    let made;
    let points = match (method, points) {
        (Describer::PointCloud(_), None) => {
            made = SequencePoints::of_sequence(seq, &settings.cloud)?;
            Some(&made)
        }
        (_, p) => p,
    };
    let (db, queries, rankings) = match (method, points) {
        (Describer::PointCloud(pc), Some(points)) => match describe_clouds(pc, points, &split, &seq.name)? {
            Described::Vectors { map, queries } => (map, queries, None),
            Described::Ranked(r) => (Vec::new(), Vec::new(), Some(r)),
        },
        _ => {
            let db_inputs = model_inputs(seq, &split.database, method.input_size(), settings.source)?;
            let db = method.describe_all(&db_inputs, &format!("{} map", seq.name))?;
            drop(db_inputs);
            let q_inputs = model_inputs(seq, &split.queries, method.input_size(), settings.source)?;
            let queries = method.describe_all(&q_inputs, &format!("{} queries", seq.name))?;
            (db, queries, None)
        }
    };

    let dim = method.dim();
    let out = &settings.out;
    if settings.save_descriptors && rankings.is_none() {
        let xy = |ids: &[usize]| -> Vec<f32> {
            ids.iter().flat_map(|&i| [seq.frames[i].pose.x_m as f32, seq.frames[i].pose.y_m as f32]).collect()
        };
        let (nd, nq) = (split.database.len() as u64, split.queries.len() as u64);
        write_npy_f32(&out.join(format!("{}_map.npy", seq.name)), &[nd, dim as u64], &db)?;
        write_npy_f32(&out.join(format!("{}_queries.npy", seq.name)), &[nq, dim as u64], &queries)?;
        write_npy_f32(&out.join(format!("{}_map_xy.npy", seq.name)), &[nd, 2], &xy(&split.database))?;
        write_npy_f32(&out.join(format!("{}_queries_xy.npy", seq.name)), &[nq, 2], &xy(&split.queries))?;
    }
    let map_places: Vec<Place> = split
        .database
        .iter()
        .map(|&i| Place { pose: seq.frames[i].pose, frame: seq.frames[i].index as u32, sequence: seq.name.clone() })
        .collect();
    let query_poses: Vec<Pose> = split.queries.iter().map(|&i| seq.frames[i].pose).collect();
    let offsets = seq.offsets().map(|all| split.queries.iter().map(|&i| all[i]).collect::<Vec<_>>());
    let ev = match &rankings {
        Some(rankings) => {
            let input = RankedInput {
                map_places: &map_places,
                query_poses: &query_poses,
                query_offsets: offsets.as_deref(),
                rankings,
                bytes_per_entry: dim * 4,
            };
            evaluate_ranked(input, settings.radius_m)?
        }
        None => {
            let input = EvalInput {
                dim,
                map_descriptors: &db,
                map_places: &map_places,
                query_descriptors: &queries,
                query_poses: &query_poses,
                query_offsets: offsets.as_deref(),
                query_variants: 1,
            };
            evaluate(input, settings.index, settings.radius_m)?
        }
    };
    let rep = &ev.report;

    // Pictures: PR curve and the trajectory with wrong matches.
    let pr: Vec<(f64, f64)> = rep.pr_curve.iter().map(|p| (p.recall, p.precision)).collect();
    let png = line_plot_png(
        &format!("{}: precision–recall (max F1 {:.3})", seq.name, rep.max_f1),
        "recall",
        "precision",
        &[Series { points: &pr, label: "top-1 distance threshold", colour: (31, 119, 180) }],
        800,
        600,
    )?;
    write_bytes(&out.join(format!("{}_pr.png", seq.name)), &png)?;
    let within = format!("query, top-1 within {} m", settings.radius_m);
    let png = top_down_png(
        &format!("{}: recall@1 {:.3} ({} queries)", seq.name, rep.recall[0].1, rep.queries),
        &[
            Scatter { points: &ev.map_xy, colour: (150, 150, 150), radius_px: 1, label: "map" },
            Scatter { points: &ev.correct_xy, colour: (44, 160, 44), radius_px: 2, label: &within },
            Scatter { points: &ev.wrong_xy, colour: (214, 39, 40), radius_px: 3, label: "query, top-1 wrong" },
        ],
        &[Segments { segments: &ev.wrong_links, colour: (214, 39, 40), label: "to the wrong match" }],
        900,
        900,
    )?;
    write_bytes(&out.join(format!("{}_trajectory.png", seq.name)), &png)?;
    Ok(SequenceResult {
        name: seq.name.clone(),
        description: seq.meta.as_ref().map(|m| m.description.clone()).unwrap_or_default(),
        map_entries: ev.map_entries,
        bytes_per_entry: ev.bytes_per_entry,
        report: ev.report,
        hubness: ev.hubness,
    })
}

/// Which sequences to evaluate.
pub fn chosen_sequences(dataset: &Path, list: Option<&str>) -> Result<Vec<usize>> {
    match list {
        Some(s) => crate::commands::parse_indices(s),
        None => Ok(test_sequences(dataset)?),
    }
}

/// The Markdown table of results.
pub fn markdown(results: &[SequenceResult], title: &str) -> String {
    let rows: Vec<TableRow<'_>> = results
        .iter()
        .map(|r| TableRow { name: &r.name, description: &r.description, map_entries: r.map_entries, report: &r.report })
        .collect();
    markdown_table(title, &rows)
}

/// How concentrated each sequence's wrong top-1 matches are (hub descriptors), as Markdown.
pub fn hub_table(results: &[SequenceResult]) -> String {
    let mut md = String::from(
        "\n| sequence | wrong top-1 | on entries | on the 5 most hit | most hit (entry: wrong) | max top-1 in-degree |\n|---|---|---|---|---|---|\n",
    );
    for r in results {
        let h = &r.hubness;
        let hubs: Vec<String> = h.wrong_hubs.iter().map(|(e, n)| format!("{e}: {n}")).collect();
        md.push_str(&format!(
            "| {} | {} | {} | {:.0} % | {} | {} |\n",
            r.name,
            h.wrong,
            h.wrong_distinct_entries,
            100.0 * h.wrong_top5_share,
            hubs.join(", "),
            h.max_top1_in_degree
        ));
    }
    md
}

/// Run `mmplace eval`.
pub fn run(args: EvalArgs) -> Result<()> {
    if args.compare {
        return crate::commands::compare::run(&args);
    }
    let (method, label) = Describer::load(args.method, args.model.as_deref(), args.pc_image_model.as_deref())?;
    let sequences = chosen_sequences(&args.dataset, args.sequences.as_deref())?;
    if sequences.is_empty() {
        bail!("no sequences to evaluate in {}", args.dataset.display());
    }
    std::fs::create_dir_all(&args.out).with_context(|| format!("cannot create {}", args.out.display()))?;
    let settings = EvalSettings {
        index: args.index.kind(args.compact_dims),
        source: args.source,
        map_fraction: args.map_fraction,
        radius_m: args.radius,
        out: args.out.clone(),
        save_descriptors: args.save_descriptors,
        cloud: args.cloud.clone(),
    };
    if !args.stitch.is_empty() {
        return run_stitched(&args, &method, &label, &sequences, &settings);
    }
    let mut results = Vec::new();
    for n in sequences {
        let seq = open_sequence(&args.dataset, n)?;
        if seq.unposed_heatmaps > 0 {
            eprintln!(
                "warning: {}: {} heatmaps have no odometry line and were skipped",
                seq.name, seq.unposed_heatmaps
            );
        }
        let r = evaluate_sequence(&seq, &method, &settings)?;
        let h = &r.hubness;
        eprintln!(
            "{}: recall@1 {:.3}  @5 {:.3}  @10 {:.3}  max F1 {:.3}; {} wrong top-1 on {} entries, {:.0} % on the 5 most hit",
            r.name,
            r.report.recall[0].1,
            r.report.recall[1].1,
            r.report.recall[2].1,
            r.report.max_f1,
            h.wrong,
            h.wrong_distinct_entries,
            100.0 * h.wrong_top5_share
        );
        results.push(r);
    }
    let title = format!("{} with {label} ({:?} index)", args.dataset.display(), args.index);
    let mut md = markdown(&results, &title);
    md.push_str(&hub_table(&results));
    println!("{md}");
    write_bytes(&args.out.join("eval.md"), md.as_bytes())?;
    let doc = serde_json::json!({ "dataset": args.dataset, "method": args.method, "model": label, "index": args.index, "source": format!("{:?}", args.source), "sequences": results });
    write_bytes(&args.out.join("eval.json"), serde_json::to_string_pretty(&doc)?.as_bytes())?;
    eprintln!("wrote {}/eval.md, eval.json and the PR/trajectory pictures", args.out.display());
    Ok(())
}

/// `mmplace eval --stitch …`: the turntable sequences, each way of matching.
fn run_stitched(
    args: &EvalArgs,
    method: &Describer,
    label: &str,
    sequences: &[usize],
    settings: &EvalSettings,
) -> Result<()> {
    if let Describer::PointCloud(_) = method {
        bail!(
            "--stitch stitches heatmaps: the point-cloud methods have no panorama nor a frame-by-frame heatmap arm (use --method encoder or a pooled one)"
        );
    }
    let options = mmplace::StitchOptions { blend: args.blend.into(), ..mmplace::StitchOptions::default() };
    let panorama = if args.stitch.iter().any(|&a| a != StitchArg::None) {
        Some(PanoramaDescriber::load(args.method, args.model.as_deref(), &options, args.rotation_search)?)
    } else {
        None
    };
    let mut results = Vec::new();
    for &n in sequences {
        let seq = open_sequence(&args.dataset, n)?;
        if !has_turntable(&seq) {
            eprintln!("{}: no turntable frames, skipped (--stitch evaluates the turntable sequences)", seq.name);
            continue;
        }
        let r = evaluate_stitched(&seq, Some(method), panorama.as_ref(), &args.stitch, &options, settings)?;
        for a in &r.arms {
            if let Some(all) = &a.subsets.all {
                eprintln!(
                    "{}: {:?}: recall@1 {:.3} over {} queries against {} map entries{}",
                    r.name,
                    a.stitch,
                    all.recall[0].1,
                    a.queries,
                    a.map_entries,
                    a.offset_error.as_ref().map_or(String::new(), |e| format!(
                        "; rotation error {:.2}° mean, {:.2}° p95",
                        e.mean_abs_deg, e.p95_abs_deg
                    ))
                );
            }
        }
        results.push(r);
    }
    if results.is_empty() {
        bail!("none of the chosen sequences of {} has turntable frames", args.dataset.display());
    }
    let title = format!(
        "{} with {label}, turntable stitching ({:?} blend, {:?} index)",
        args.dataset.display(),
        args.blend,
        args.index
    );
    let md = crate::commands::stitched::markdown(&results, &title);
    println!("{md}");
    write_bytes(&args.out.join("stitch.md"), md.as_bytes())?;
    let doc = serde_json::json!({ "dataset": args.dataset, "method": args.method, "model": label, "blend": args.blend, "index": args.index, "options": options, "sequences": results });
    write_bytes(&args.out.join("stitch.json"), serde_json::to_string_pretty(&doc)?.as_bytes())?;
    eprintln!("wrote {}/stitch.md, stitch.json and the *_stitch.png pictures", args.out.display());
    Ok(())
}
