//! `mmplace eval`: the paper's evaluation on a dataset — map from each sequence's map frames,
//! queries from the rest; recall@N, max F1, PR curve, recall by offset; table, JSON, pictures.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use clap::{Args, ValueEnum};
use mmplace_dataset::{Sequence, list_sequences, open_sequence};
use mmplace_eval::{QueryOutcome, Report, report};
use mmplace_index::{CompactParams, MapIndex, Place};
use mmplace_model::Encoder;
use mmplace_viz::{Scatter, Segments, Series, line_plot_png, top_down_png};
use serde::Serialize;

use crate::output::{write_bytes, write_npy_f32};
use crate::pipeline::{Source, embed_all, input_size, load_encoder, model_inputs};

/// Index stores.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum IndexKind {
    /// f32 descriptors, brute force.
    Exact,
    /// PCA + 8-bit codes learned on the map.
    Compact,
}

/// Arguments of `mmplace eval`.
#[derive(Debug, Args)]
pub struct EvalArgs {
    /// Dataset in the milliSonic layout.
    #[arg(long)]
    pub dataset: PathBuf,
    /// Encoder (ONNX).
    #[arg(long)]
    pub model: PathBuf,
    /// Descriptor store.
    #[arg(long, value_enum, default_value_t = IndexKind::Exact)]
    pub index: IndexKind,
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
}

/// Evaluate one sequence with `encoder`; also writes its pictures under `out`.
pub fn evaluate_sequence(seq: &Sequence, encoder: &Encoder, args: &EvalArgs, out: &Path) -> Result<SequenceResult> {
    let split = seq.test_split(args.map_fraction);
    if split.database.is_empty() || split.queries.is_empty() {
        bail!("{}: {} map and {} query frames", seq.name, split.database.len(), split.queries.len());
    }
    let db_inputs = model_inputs(seq, &split.database, input_size(encoder), args.source)?;
    let db = embed_all(encoder, &db_inputs, &format!("{} map", seq.name))?;
    drop(db_inputs);
    let q_inputs = model_inputs(seq, &split.queries, input_size(encoder), args.source)?;
    let queries = embed_all(encoder, &q_inputs, &format!("{} queries", seq.name))?;
    drop(q_inputs);

    let dim = encoder.contract().descriptor_dim;
    if args.save_descriptors {
        let xy = |ids: &[usize]| -> Vec<f32> {
            ids.iter().flat_map(|&i| [seq.frames[i].pose.x as f32, seq.frames[i].pose.y as f32]).collect()
        };
        let (nd, nq) = (split.database.len() as u64, split.queries.len() as u64);
        write_npy_f32(&out.join(format!("{}_map.npy", seq.name)), &[nd, dim as u64], &db)?;
        write_npy_f32(&out.join(format!("{}_queries.npy", seq.name)), &[nq, dim as u64], &queries)?;
        write_npy_f32(&out.join(format!("{}_map_xy.npy", seq.name)), &[nd, 2], &xy(&split.database))?;
        write_npy_f32(&out.join(format!("{}_queries_xy.npy", seq.name)), &[nq, 2], &xy(&split.queries))?;
    }
    let mut map = MapIndex::new(dim)?;
    for (k, &i) in split.database.iter().enumerate() {
        let f = &seq.frames[i];
        let place = Place {
            x: f.pose.x,
            y: f.pose.y,
            yaw_deg: f.pose.yaw_deg,
            frame: f.index as u32,
            sequence: seq.name.clone(),
        };
        map.add(&db[k * dim..(k + 1) * dim], place)?;
    }
    if args.index == IndexKind::Compact {
        map = map.compact(CompactParams { dims: args.compact_dims, ..Default::default() })?;
    }
    let offsets = seq.offsets();
    let results = map.search_batch(&queries, split.queries.len(), 20)?;
    let mut outcomes = Vec::with_capacity(results.len());
    let mut without_positive = 0;
    let mut wrong = Vec::new();
    let (mut good_pts, mut bad_pts) = (Vec::new(), Vec::new());
    for (&i, matches) in split.queries.iter().zip(&results) {
        let f = &seq.frames[i];
        let q = [f.pose.x, f.pose.y];
        let ranked: Vec<([f64; 2], f32)> =
            matches.iter().filter_map(|m| map.place(m.entry).map(|p| ([p.x, p.y], m.distance))).collect();
        let mut o = QueryOutcome::from_ranking(q, &ranked, args.radius);
        if let Some(off) = &offsets {
            o.lateral_m = Some(off[i].0);
            o.rotation_deg = Some(off[i].1);
        }
        let has_positive =
            map.places().iter().any(|p| ((p.x - q[0]).powi(2) + (p.y - q[1]).powi(2)).sqrt() <= args.radius);
        without_positive += usize::from(!has_positive);
        if o.top1_correct() {
            good_pts.push((q[0], q[1]));
        } else {
            bad_pts.push((q[0], q[1]));
            if let Some(r) = ranked.first() {
                wrong.push(((q[0], q[1]), (r.0[0], r.0[1])));
            }
        }
        outcomes.push(o);
    }
    let rep = report(&outcomes, without_positive);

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
    let map_pts: Vec<(f64, f64)> = map.places().iter().map(|p| (p.x, p.y)).collect();
    let png = top_down_png(
        &format!("{}: recall@1 {:.3} ({} queries)", seq.name, rep.recall[0].1, rep.queries),
        &[
            Scatter { points: &map_pts, colour: (150, 150, 150), radius_px: 1, label: "map" },
            Scatter { points: &good_pts, colour: (44, 160, 44), radius_px: 2, label: "query, top-1 within 3 m" },
            Scatter { points: &bad_pts, colour: (214, 39, 40), radius_px: 3, label: "query, top-1 wrong" },
        ],
        &[Segments { segments: &wrong, colour: (214, 39, 40), label: "to the wrong match" }],
        900,
        900,
    )?;
    write_bytes(&out.join(format!("{}_trajectory.png", seq.name)), &png)?;
    Ok(SequenceResult {
        name: seq.name.clone(),
        description: seq.meta.as_ref().map(|m| m.description.clone()).unwrap_or_default(),
        map_entries: map.len(),
        bytes_per_entry: map.bytes_per_entry(),
        report: rep,
    })
}

/// Which sequences to evaluate.
pub fn chosen_sequences(dataset: &Path, list: Option<&str>) -> Result<Vec<usize>> {
    if let Some(s) = list {
        return crate::commands::parse_indices(s);
    }
    let all = list_sequences(dataset)?;
    let meta = mmplace_dataset::read_meta(dataset)?;
    Ok(all
        .into_iter()
        .filter(|&n| match &meta {
            Some(m) => m.iter().any(|s| s.index == n && s.role == "test"),
            None => n != 0,
        })
        .collect())
}

/// The Markdown table of results.
pub fn markdown(results: &[SequenceResult], title: &str) -> String {
    let mut s = format!(
        "### {title}\n\n| sequence | map | queries | R@1 | R@5 | R@10 | R@20 | max F1 | description |\n|---|---|---|---|---|---|---|---|---|\n"
    );
    for r in results {
        let rec = |n: usize| r.report.recall.iter().find(|x| x.0 == n).map_or(0.0, |x| x.1 * 100.0);
        let _ = writeln!(
            s,
            "| {} | {} | {} | {:.1} | {:.1} | {:.1} | {:.1} | {:.3} | {} |",
            r.name,
            r.map_entries,
            r.report.queries,
            rec(1),
            rec(5),
            rec(10),
            rec(20),
            r.report.max_f1,
            r.description
        );
    }
    let _ = write!(s, "\nRecall@1 (%) by rotational offset (°) | lateral offset (m):\n\n| sequence |");
    for b in &mmplace_eval::ROTATION_BINS {
        let _ = write!(s, " {}–{}° |", b.0, b.1);
    }
    for b in &mmplace_eval::LATERAL_BINS {
        let _ = write!(s, " {}–{} m |", b.0, b.1);
    }
    s.push_str("\n|---|---|---|---|---|---|---|---|---|\n");
    for r in results {
        let _ = write!(s, "| {} |", r.name);
        for b in r.report.by_rotation.iter().chain(&r.report.by_lateral) {
            if b.queries == 0 {
                s.push_str(" – |");
            } else {
                let _ = write!(s, " {:.1} ({}) |", b.recall_at_1 * 100.0, b.queries);
            }
        }
        s.push('\n');
    }
    s
}

/// Run `mmplace eval`.
pub fn run(args: EvalArgs) -> Result<()> {
    let encoder = load_encoder(&args.model)?;
    let sequences = chosen_sequences(&args.dataset, args.sequences.as_deref())?;
    if sequences.is_empty() {
        bail!("no sequences to evaluate in {}", args.dataset.display());
    }
    std::fs::create_dir_all(&args.out).with_context(|| format!("cannot create {}", args.out.display()))?;
    let mut results = Vec::new();
    for n in sequences {
        let seq = open_sequence(&args.dataset, n)?;
        if seq.unposed_heatmaps > 0 {
            eprintln!(
                "warning: {}: {} heatmaps have no odometry line and were skipped",
                seq.name, seq.unposed_heatmaps
            );
        }
        let r = evaluate_sequence(&seq, &encoder, &args, &args.out)?;
        eprintln!(
            "{}: recall@1 {:.3}  @5 {:.3}  @10 {:.3}  max F1 {:.3}",
            r.name, r.report.recall[0].1, r.report.recall[1].1, r.report.recall[2].1, r.report.max_f1
        );
        results.push(r);
    }
    let title = format!("{} with {} ({:?} index)", args.dataset.display(), args.model.display(), args.index);
    let md = markdown(&results, &title);
    println!("{md}");
    write_bytes(&args.out.join("eval.md"), md.as_bytes())?;
    let doc = serde_json::json!({ "dataset": args.dataset, "model": args.model, "index": args.index, "source": format!("{:?}", args.source), "sequences": results });
    write_bytes(&args.out.join("eval.json"), serde_json::to_string_pretty(&doc)?.as_bytes())?;
    eprintln!("wrote {}/eval.md, eval.json and the PR/trajectory pictures", args.out.display());
    Ok(())
}
