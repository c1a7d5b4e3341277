//! `mmplace index build` and `mmplace query`: a user's map from a capture (or heatmaps) with
//! poses, and per-frame matches of another capture against it as JSON lines. Files here; maps,
//! matching and the encoder check are the facade's.

use std::io::Write;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use clap::{Args, Subcommand};
use mmplace::{MapBuilder, MapIndex, Matcher, Place, Pose, PosePrior, parse_odometry};
use mmplace_dataset::{numbered_heatmaps, read_heatmap};
use mmplace_model::{Encoder, prepare_input};
use rayon::prelude::*;

use crate::commands::eval::IndexArg;
use crate::output::{write_atomic, write_bytes, write_npy_f64};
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
    /// Write a map's descriptors and poses as NumPy arrays, for a vector engine (faiss, a
    /// database) once a map outgrows one machine's scan.
    Export(ExportArgs),
}

/// Arguments of `mmplace index export`.
#[derive(Debug, Args)]
pub struct ExportArgs {
    /// Map file (`.mmpmap`).
    #[arg(long)]
    map: PathBuf,
    /// Directory to write `descriptors.npy` (float32, entries × dim), `poses.npy` (float64,
    /// entries × 3: x_m, y_m, yaw_deg), `places.csv` and `export.json` into.
    #[arg(long)]
    out: PathBuf,
}

/// Run `mmplace index export`. `export.json` is written last, as the set's manifest: a
/// directory without it (a run that failed part-way) is not a complete export.
pub fn run_export(args: ExportArgs) -> Result<()> {
    let bytes = std::fs::read(&args.map).with_context(|| format!("reading {}", args.map.display()))?;
    let map = MapIndex::from_bytes(&bytes).with_context(|| format!("{}", args.map.display()))?;
    let (n, dim) = (map.len(), map.dim());
    std::fs::create_dir_all(&args.out).with_context(|| format!("creating {}", args.out.display()))?;
    let manifest = args.out.join("export.json");
    match std::fs::remove_file(&manifest) {
        Err(e) if e.kind() != std::io::ErrorKind::NotFound => {
            return Err(e).with_context(|| format!("removing the old {}", manifest.display()));
        }
        _ => {}
    }
    // Row by row: a compact map's decoded descriptors may be far larger than the map.
    let descriptors = args.out.join("descriptors.npy");
    write_atomic(&descriptors, |w| {
        let rows = (0..n).flat_map(|i| map.descriptor(i).into_iter().flatten());
        Ok(mmplace_dataset::write_npy_f32_iter(w, &[n as u64, dim as u64], rows)?)
    })
    .with_context(|| format!("writing {}", descriptors.display()))?;
    let mut poses = Vec::with_capacity(n * 3);
    let mut csv = String::from("entry,sequence,frame,x_m,y_m,yaw_deg\n");
    for (i, place) in map.places().iter().enumerate() {
        let p = place.pose;
        poses.extend([p.x_m, p.y_m, p.yaw_deg]);
        csv.push_str(&format!(
            "{i},{},{},{},{},{}\n",
            csv_field(&place.sequence),
            place.frame,
            p.x_m,
            p.y_m,
            p.yaw_deg
        ));
    }
    write_npy_f64(&args.out.join("poses.npy"), &[n as u64, 3], &poses)?;
    write_bytes(&args.out.join("places.csv"), csv.as_bytes())?;
    let about = serde_json::json!({
        "map": args.map.display().to_string(),
        "entries": n,
        "dim": dim,
        "store": if map.is_compact() { "compact" } else { "exact" },
        "descriptors": if map.is_compact() {
            "the compact codes decoded and mapped back from the PCA subspace; the map's own distances also add each entry's dropped residual energy"
        } else {
            "as stored (the encoder's L2-normalised descriptors); compare by Euclidean distance"
        },
        "encoder": map.encoder().map(|e| serde_json::json!({ "key": e.key, "label": e.label })),
        "files": ["descriptors.npy", "poses.npy", "places.csv"],
    });
    write_bytes(&manifest, serde_json::to_string_pretty(&about)?.as_bytes())?;
    eprintln!("{n} entries of {dim} values written to {}", args.out.display());
    Ok(())
}

/// A CSV field: quoted when it holds a comma, quote or line break.
fn csv_field(s: &str) -> String {
    if s.contains([',', '"', '\n', '\r']) { format!("\"{}\"", s.replace('"', "\"\"")) } else { s.to_string() }
}

/// Arguments of `mmplace index build`.
#[derive(Debug, Args)]
pub struct BuildArgs {
    #[command(flatten)]
    input: FramesInput,
    /// Poses, one line per frame: `name t x y yaw_deg` (radar_odometry.txt).
    #[arg(long)]
    poses: PathBuf,
    /// Encoder (ONNX) [default: the shipped model].
    #[arg(long)]
    model: Option<PathBuf>,
    /// Sequence name stored with the entries [default: the input's name].
    #[arg(long)]
    name: Option<String>,
    /// Descriptor store.
    #[arg(long, value_enum, default_value_t = IndexArg::Exact)]
    index: IndexArg,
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
    /// Encoder (ONNX), the one the map was built with [default: the shipped model].
    #[arg(long)]
    model: Option<PathBuf>,
    /// Matches per frame.
    #[arg(long, default_value_t = 5)]
    top: usize,
    /// Only match entries within R metres of (X, Y) metres: `X,Y,R`.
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
            let files: Vec<(usize, PathBuf)> = numbered_heatmaps(dir)?
                .into_iter()
                .filter(|(n, _)| numbers.is_empty() || numbers.binary_search(n).is_ok())
                .collect();
            if files.is_empty() {
                bail!("no heatmap in {} has a frame number the poses list", dir.display());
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

/// The map in `path`: `None` if there is no such file. A file that exists but cannot be read is
/// an error, so it is never replaced by a new map.
fn read_map(path: &Path) -> Result<Option<MapIndex>> {
    match std::fs::read(path) {
        Ok(bytes) => Ok(Some(MapIndex::from_bytes(&bytes).with_context(|| {
            format!(
                "{} is not a readable map; it was left as it is (give another --out to start a new map)",
                path.display()
            )
        })?)),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(None),
        Err(e) => Err(e).with_context(|| format!("cannot read {}; it was left as it is", path.display())),
    }
}

/// Run `mmplace index build`.
pub fn run_build(args: BuildArgs) -> Result<()> {
    let (encoder, label) = load_encoder(args.model.as_deref())?;
    let text = std::fs::read_to_string(&args.poses).with_context(|| format!("cannot read {}", args.poses.display()))?;
    let poses = parse_odometry(&text).with_context(|| format!("in {}", args.poses.display()))?;
    // Before any work: an existing map must be readable and made by this encoder.
    let mut builder = match read_map(&args.out)? {
        Some(map) => {
            if !mmplace::encoder_recorded(&map) {
                eprintln!(
                    "note: {} records no encoder (written before maps did); it is taken to be {label}'s",
                    args.out.display()
                );
            }
            MapBuilder::extend(map, &encoder, &label).with_context(|| format!("extending {}", args.out.display()))?
        }
        None => MapBuilder::new(&encoder, &label)?,
    };
    let before = builder.added();
    let numbers: Vec<usize> = poses.keys().copied().collect();
    let (found, x) = inputs(&args.input, &encoder, &numbers)?;
    let descriptors = embed_all(&encoder, &x, "map descriptors")?;
    let name = args.name.clone().unwrap_or_else(|| {
        stem(args.input.capture.as_deref().or(args.input.heatmaps.as_deref()).unwrap_or(Path::new("map")))
    });
    let dim = encoder.contract().descriptor_dim;
    for (d, n) in descriptors.chunks(dim).zip(&found) {
        builder.add(d, Place { pose: poses[n], frame: *n as u32, sequence: name.clone() })?;
    }
    let added = builder.added() - before;
    let map = builder.finish(args.index.kind(args.compact_dims))?;
    write_bytes(&args.out, &map.to_bytes())?;
    eprintln!(
        "{}: {} entries ({added} new, {} without a heatmap skipped), {} bytes per descriptor, encoder {label}",
        args.out.display(),
        map.len(),
        numbers.len() - found.len(),
        map.bytes_per_entry()
    );
    Ok(())
}

fn parse_near(s: &str) -> Result<PosePrior> {
    let v: Vec<f64> = s
        .split(',')
        .map(|x| x.trim().parse::<f64>())
        .collect::<Result<_, _>>()
        .with_context(|| format!("--near `{s}`: expected X,Y,R"))?;
    if v.len() != 3 {
        bail!("--near `{s}`: expected X,Y,R");
    }
    Ok(PosePrior { pose: Pose::new(v[0], v[1], 0.0), radius_m: v[2] })
}

/// Run `mmplace query`.
pub fn run_query(args: QueryArgs) -> Result<()> {
    let (encoder, label) = load_encoder(args.model.as_deref())?;
    let bytes = std::fs::read(&args.map).with_context(|| format!("cannot read {}", args.map.display()))?;
    let map = MapIndex::from_bytes(&bytes).with_context(|| format!("{}", args.map.display()))?;
    if !mmplace::encoder_recorded(&map) {
        eprintln!(
            "note: {} records no encoder (written before maps did): the matches are right only if {label} made it",
            args.map.display()
        );
    }
    let matcher = Matcher::new(map, &encoder, &label).with_context(|| format!("{}", args.map.display()))?;
    let prior = args.near.as_deref().map(parse_near).transpose()?;
    let (frames, x) = inputs(&args.input, &encoder, &[])?;
    let descriptors = embed_all(&encoder, &x, "query descriptors")?;
    let dim = encoder.contract().descriptor_dim;
    let stdout = std::io::stdout();
    let mut out = stdout.lock();
    for (frame, q) in frames.iter().zip(descriptors.chunks(dim)) {
        let top = matcher.query(q, args.top, prior)?;
        let line = serde_json::json!({ "frame": frame, "best": top.first(), "top": top });
        writeln!(out, "{line}")?;
    }
    Ok(())
}
