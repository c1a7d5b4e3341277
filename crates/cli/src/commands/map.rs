//! `mmplace index build` and `mmplace query`: a user's map from a capture (or heatmaps) with
//! poses, and per-frame matches of another capture against it as JSON lines.

use std::collections::HashSet;
use std::io::Write;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use clap::{Args, Subcommand};
use mmplace_dataset::{parse_odometry, read_heatmap, trailing_number};
use mmplace_index::{CompactParams, MapIndex, Place};
use mmplace_model::{Encoder, prepare_input};
use rayon::prelude::*;

use crate::commands::eval::IndexKind;
use crate::output::write_bytes;
use crate::pipeline::{bar, embed_all, from_capture, load_encoder};

/// Where frames come from.
#[derive(Debug, Args)]
pub struct FramesInput {
    /// DCA1000 capture (`adc_data.bin`); needs --radar-config.
    #[arg(long, conflicts_with = "heatmaps")]
    capture: Option<PathBuf>,
    /// The radar configuration for --capture: TI `.cfg`, or the JSON form (`.json`).
    #[arg(long)]
    radar_config: Option<PathBuf>,
    /// Directory of `.npy` heatmaps (frame number at the end of each name).
    #[arg(long)]
    heatmaps: Option<PathBuf>,
}

/// `mmplace index …`.
#[derive(Debug, Subcommand)]
pub enum IndexCommand {
    /// Build a map file from a capture or heatmaps and their poses.
    Build(BuildArgs),
}

/// Arguments of `mmplace index build`.
#[derive(Debug, Args)]
pub struct BuildArgs {
    #[command(flatten)]
    input: FramesInput,
    /// Poses, one line per frame: `name t x y yaw_deg` (radar_odometry.txt).
    #[arg(long)]
    poses: PathBuf,
    /// Encoder (ONNX).
    #[arg(long)]
    model: PathBuf,
    /// Sequence name stored with the entries [default: the input's name].
    #[arg(long)]
    name: Option<String>,
    /// Descriptor store.
    #[arg(long, value_enum, default_value_t = IndexKind::Exact)]
    index: IndexKind,
    /// PCA components of the compact store.
    #[arg(long, default_value_t = 248)]
    compact_dims: usize,
    /// Map file to write (a new file, or an existing map to extend).
    #[arg(long)]
    out: PathBuf,
}

/// Arguments of `mmplace query`.
#[derive(Debug, Args)]
pub struct QueryArgs {
    #[command(flatten)]
    input: FramesInput,
    /// Map file.
    #[arg(long)]
    map: PathBuf,
    /// Encoder (ONNX), the one the map was built with.
    #[arg(long)]
    model: PathBuf,
    /// Matches per frame.
    #[arg(long, default_value_t = 5)]
    top: usize,
    /// Only match entries within R metres of (X, Y): `X,Y,R`.
    #[arg(long, value_name = "X,Y,R")]
    near: Option<String>,
}

/// Frame numbers and model inputs of `input` (all frames, or those in `numbers`).
fn inputs(input: &FramesInput, encoder: &Encoder, numbers: &[usize]) -> Result<(Vec<usize>, Vec<Vec<f32>>)> {
    let c = encoder.contract();
    match (&input.capture, &input.heatmaps) {
        (Some(bin), None) => {
            let cfg = input.radar_config.as_ref().context("--capture needs --radar-config")?;
            let pb = bar(numbers.len(), "heatmaps from IF");
            let x = from_capture(cfg, bin, numbers, c.angle_bins, c.range_bins, &pb)?;
            pb.finish_and_clear();
            let nums = if numbers.is_empty() { (0..x.len()).collect() } else { numbers.to_vec() };
            Ok((nums, x))
        }
        (None, Some(dir)) => {
            let wanted: HashSet<usize> = numbers.iter().copied().collect();
            let mut files: Vec<(usize, PathBuf)> = std::fs::read_dir(dir)
                .with_context(|| format!("cannot read {}", dir.display()))?
                .filter_map(|e| e.ok().map(|e| e.path()))
                .filter(|p| p.extension().is_some_and(|x| x == "npy"))
                .filter_map(|p| trailing_number(p.file_stem()?.to_str()?).map(|n| (n, p)))
                .filter(|(n, _)| wanted.is_empty() || wanted.contains(n))
                .collect();
            files.sort();
            if files.is_empty() {
                bail!("no numbered .npy heatmaps in {}", dir.display());
            }
            let x = files
                .par_iter()
                .map(|(_, p)| {
                    let h = read_heatmap(p)?;
                    prepare_input(&h, c.angle_bins, c.range_bins).with_context(|| p.display().to_string())
                })
                .collect::<Result<Vec<_>>>()?;
            Ok((files.into_iter().map(|f| f.0).collect(), x))
        }
        _ => bail!("give either --capture (with --radar-config) or --heatmaps"),
    }
}

fn stem(p: &Path) -> String {
    p.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_else(|| "map".into())
}

/// Run `mmplace index build`.
pub fn run_build(args: BuildArgs) -> Result<()> {
    let encoder = load_encoder(&args.model)?;
    let text = std::fs::read_to_string(&args.poses).with_context(|| format!("cannot read {}", args.poses.display()))?;
    let poses = parse_odometry(&text).map_err(|m| anyhow::anyhow!("{}: {m}", args.poses.display()))?;
    let numbers: Vec<usize> = poses.keys().copied().collect();
    let (found, x) = inputs(&args.input, &encoder, &numbers)?;
    let descriptors = embed_all(&encoder, &x, "map descriptors")?;
    let name = args.name.clone().unwrap_or_else(|| {
        stem(args.input.capture.as_deref().or(args.input.heatmaps.as_deref()).unwrap_or(Path::new("map")))
    });
    let dim = encoder.contract().descriptor_dim;
    let mut map = match std::fs::read(&args.out) {
        Ok(bytes) => {
            let m = MapIndex::from_bytes(&bytes).with_context(|| format!("extending {}", args.out.display()))?;
            if m.dim() != dim {
                bail!("{} holds {}-d descriptors; this model makes {dim}-d", args.out.display(), m.dim());
            }
            m
        }
        Err(_) => MapIndex::new(dim)?,
    };
    let before = map.len();
    for (k, n) in found.iter().enumerate() {
        let p = poses[n];
        let place = Place { x: p.x, y: p.y, yaw_deg: p.yaw_deg, frame: *n as u32, sequence: name.clone() };
        map.add(&descriptors[k * dim..(k + 1) * dim], place)?;
    }
    if args.index == IndexKind::Compact && !map.is_compact() {
        map = map.compact(CompactParams { dims: args.compact_dims, ..Default::default() })?;
    }
    write_bytes(&args.out, &map.to_bytes())?;
    eprintln!(
        "{}: {} entries ({} new, {} without a heatmap skipped), {} bytes per descriptor",
        args.out.display(),
        map.len(),
        map.len() - before,
        numbers.len() - found.len(),
        map.bytes_per_entry()
    );
    Ok(())
}

/// Run `mmplace query`.
pub fn run_query(args: QueryArgs) -> Result<()> {
    let encoder = load_encoder(&args.model)?;
    let bytes = std::fs::read(&args.map).with_context(|| format!("cannot read {}", args.map.display()))?;
    let map = MapIndex::from_bytes(&bytes).with_context(|| format!("{}", args.map.display()))?;
    let dim = encoder.contract().descriptor_dim;
    if map.dim() != dim {
        bail!("{} holds {}-d descriptors; this model makes {dim}-d", args.map.display(), map.dim());
    }
    let near = args
        .near
        .as_deref()
        .map(|s| -> Result<(f64, f64, f64)> {
            let v: Vec<f64> = s
                .split(',')
                .map(|x| x.trim().parse::<f64>())
                .collect::<Result<_, _>>()
                .with_context(|| format!("--near `{s}`: expected X,Y,R"))?;
            if v.len() != 3 {
                bail!("--near `{s}`: expected X,Y,R");
            }
            Ok((v[0], v[1], v[2]))
        })
        .transpose()?;
    let (frames, x) = inputs(&args.input, &encoder, &[])?;
    let descriptors = embed_all(&encoder, &x, "query descriptors")?;
    let stdout = std::io::stdout();
    let mut out = stdout.lock();
    for (k, frame) in frames.iter().enumerate() {
        let q = &descriptors[k * dim..(k + 1) * dim];
        let matches = match near {
            Some((x, y, r)) => map.search_near(q, args.top, x, y, r)?,
            None => map.search(q, args.top)?,
        };
        let top: Vec<serde_json::Value> = matches
            .iter()
            .filter_map(|m| {
                let p = map.place(m.entry)?;
                Some(serde_json::json!({ "sequence": p.sequence, "frame": p.frame, "x": p.x, "y": p.y, "yaw_deg": p.yaw_deg, "distance": m.distance }))
            })
            .collect();
        let line = serde_json::json!({ "frame": frame, "best": top.first(), "top": top });
        writeln!(out, "{line}")?;
    }
    Ok(())
}
