//! `mmplace train`: train the spatial encoder on a dataset's training sequence and export ONNX.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use clap::{Args, ValueEnum};
use indicatif::ProgressBar;
use mmplace_dataset::{Sequence, open_sequence};
use mmplace_model::onnx_writer::{Architecture, InputScale, encoder_onnx};
use mmplace_train::{Augment, Event, Frames, HeldOut, TrainConfig, TrainState, TrainingSet, run_epoch};

use crate::clouds::{PointCloudArgs, SequencePoints};
use crate::output::write_bytes;
use crate::pipeline::{Source, bar, model_inputs};

/// Encoder shapes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Arch {
    /// 32 × 512 input, channels 16-32-64-128, 2048-d (CPU and browser sized).
    Default,
    /// The paper's 64 × 768 input, channels 64-128-256-512, 6144-d.
    Paper,
}

impl Arch {
    /// The architecture.
    pub fn architecture(self) -> Architecture {
        match self {
            Arch::Default => Architecture::default_cpu(),
            Arch::Paper => Architecture::paper(),
        }
    }
}

/// The input scaling the exported graph applies to the max-normalised heatmap.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum InputScaleArg {
    /// ln(1 + x / mean(x)) per frame, inside the graph.
    LogMean,
    /// None: the linear heatmap ÷ max, as the paper's loader (for comparison).
    Linear,
}

impl From<InputScaleArg> for InputScale {
    fn from(a: InputScaleArg) -> Self {
        match a {
            InputScaleArg::LogMean => InputScale::LogOverMean,
            InputScaleArg::Linear => InputScale::Linear,
        }
    }
}

/// Arguments of `mmplace train`.
#[derive(Debug, Args)]
pub struct TrainArgs {
    /// Dataset in the milliSonic layout (simulated with `mmplace dataset`, or the real one).
    #[arg(long)]
    dataset: PathBuf,
    /// Training sequence.
    #[arg(long, default_value_t = 0)]
    sequence: usize,
    /// Encoder architecture.
    #[arg(long, value_enum, default_value_t = Arch::Default)]
    arch: Arch,
    /// Max-pool of each block as ANGLExRANGE, comma-separated (default: the architecture's:
    /// 2x4,2x4,2x2,2x2 for default, 2x4 in every block for paper).
    #[arg(long, value_parser = parse_pools)]
    pools: Option<Pools>,
    /// Centre each descriptor (subtract its mean) before the L2 norm, in the graph.
    #[arg(long)]
    center: bool,
    /// The input scaling the model carries in its graph.
    #[arg(long, value_enum, default_value_t = InputScaleArg::LogMean)]
    input_scale: InputScaleArg,
    /// Where to write the trained model (ONNX; the best epoch by validation recall@1).
    #[arg(long)]
    out: PathBuf,
    /// Epochs in all (a resumed run goes on up to this many); 0 writes the untrained model
    /// (the seed's random weights), the baseline training has to beat.
    #[arg(long, default_value_t = 50)]
    epochs: usize,
    /// Triplets per optimiser step (paper 16, authors' code 8).
    #[arg(long, default_value_t = 16)]
    batch: usize,
    /// Weight decay (paper 1e-3, authors' code 1e-6).
    #[arg(long, default_value_t = 1e-3)]
    weight_decay: f64,
    /// Initial learning rate (halved every 5 epochs).
    #[arg(long, default_value_t = 0.01)]
    lr: f64,
    /// Seed of the initial weights, query order and negative sampling.
    #[arg(long, default_value_t = 2024)]
    seed: u64,
    /// Train on a random subset of this many queries per epoch (default: all).
    #[arg(long)]
    queries_per_epoch: Option<usize>,
    /// Shift each training query up to this many input rows along angle, either way, at
    /// random (a rotation of the radar).
    #[arg(long, default_value_t = 0)]
    augment_angle_rows: usize,
    /// Shift each training query up to this many range bins, either way, at random.
    #[arg(long, default_value_t = 0)]
    augment_range_bins: usize,
    /// Use every k-th frame of each split (consecutive frames 10 Hz apart are near duplicates).
    #[arg(long, default_value_t = 1)]
    frame_stride: usize,
    /// Worker threads for gradients and embedding.
    #[arg(long, default_value_t = 2)]
    workers: usize,
    /// Select the best epoch on worlds the training never sees: this dataset's
    /// `--held-out-sequences`, each split into its map pass and revisits as `mmplace eval`
    /// does (generate them with another seed than the test benchmark's).
    #[arg(long, requires = "held_out_sequences")]
    held_out_dataset: Option<PathBuf>,
    /// Sequences of `--held-out-dataset` (comma-separated); selection is their mean recall@1.
    #[arg(long, requires = "held_out_dataset", value_delimiter = ',')]
    held_out_sequences: Vec<usize>,
    /// More training worlds: this dataset's `--extra-train-sequences`, each split into its map
    /// pass (mined for positives and negatives) and its revisits (trained on as queries), as
    /// `mmplace eval` splits them. Each world is set apart from the others so that no frame of
    /// one is ever a positive of another. Generate them with other seeds than the test
    /// benchmark's. May be given more than once.
    #[arg(long, requires = "extra_train_sequences")]
    extra_train_dataset: Vec<PathBuf>,
    /// Sequences of every `--extra-train-dataset` (comma-separated).
    #[arg(long, requires = "extra_train_dataset", value_delimiter = ',')]
    extra_train_sequences: Vec<usize>,
    /// What the encoder reads: the heatmaps, or the point-cloud image of the raw captures (the
    /// `pc-image` baseline of `mmplace eval`; needs the datasets made with `--raw`).
    #[arg(long, value_enum, default_value_t = TrainInput::Heatmap)]
    input: TrainInput,
    #[command(flatten)]
    cloud: PointCloudArgs,
    /// Checkpoint file (default: OUT with `.ckpt`); an existing one is resumed.
    #[arg(long)]
    checkpoint: Option<PathBuf>,
    /// Start afresh even if the checkpoint exists (it is overwritten).
    #[arg(long)]
    restart: bool,
}

/// What the encoder is trained on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum TrainInput {
    /// The range–azimuth heatmaps.
    Heatmap,
    /// The accumulated CFAR point cloud drawn as occupancy on the heatmap's grid.
    PcImage,
}

/// Where one sequence's model inputs come from.
enum Inputs {
    Heatmaps,
    PcImages(Box<SequencePoints>),
}

impl Inputs {
    fn of(seq: &Sequence, args: &TrainArgs) -> Result<Self> {
        Ok(match args.input {
            TrainInput::Heatmap => Inputs::Heatmaps,
            TrainInput::PcImage => Inputs::PcImages(Box::new(SequencePoints::of_sequence(seq, &args.cloud)?)),
        })
    }
}

/// Per-block pools from the command line.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Pools(Vec<(usize, usize)>);

fn parse_pools(s: &str) -> Result<Pools, String> {
    s.split(',')
        .map(|p| {
            let (a, r) = p.trim().split_once('x').ok_or_else(|| format!("`{p}`: want ANGLExRANGE, e.g. 2x4"))?;
            let n = |v: &str| {
                v.parse::<usize>()
                    .ok()
                    .filter(|&n| n > 0)
                    .ok_or_else(|| format!("`{p}`: {v} is not a positive whole number"))
            };
            Ok((n(a)?, n(r)?))
        })
        .collect::<Result<Vec<_>, String>>()
        .map(Pools)
}

/// Frames `indices` of `seq` as model inputs, with their positions.
fn load_frames(seq: &Sequence, indices: &[usize], arch: &Architecture, from: &Inputs) -> Result<Frames> {
    let size = (arch.angle_bins, arch.range_bins);
    let inputs = match from {
        Inputs::Heatmaps => model_inputs(seq, indices, size, Source::Heatmaps)?,
        Inputs::PcImages(points) => points.images(indices, size)?,
    };
    let positions = indices.iter().map(|&i| [seq.frames[i].pose.x_m, seq.frames[i].pose.y_m]).collect();
    Ok(Frames { positions, inputs })
}

/// One world split as `mmplace eval` splits it: its map pass and its revisits, every
/// `--frame-stride`-th frame, announced as `role`.
fn load_world(
    root: &Path,
    n: usize,
    role: &str,
    args: &TrainArgs,
    arch: &Architecture,
) -> Result<(String, Frames, Frames)> {
    let seq = open_sequence(root, n)?;
    // The share only matters for sequences without recorded passes (real data).
    let split = seq.test_split(10500.0 / 19000.0);
    let every = |v: &[usize]| v.iter().copied().step_by(args.frame_stride).collect::<Vec<_>>();
    eprintln!(
        "{role} {} of {}: map {}, queries {} (every {} frame{})",
        seq.name,
        root.display(),
        split.database.len(),
        split.queries.len(),
        args.frame_stride,
        if args.frame_stride == 1 { "" } else { "s" }
    );
    let from = Inputs::of(&seq, args)?;
    let database = load_frames(&seq, &every(&split.database), arch, &from)?;
    let queries = load_frames(&seq, &every(&split.queries), arch, &from)?;
    Ok((seq.name, database, queries))
}

/// The held-out validation worlds: map pass against revisits, every `--frame-stride`-th frame.
fn held_out_worlds(args: &TrainArgs, arch: &Architecture) -> Result<Vec<HeldOut>> {
    let Some(root) = &args.held_out_dataset else { return Ok(vec![]) };
    args.held_out_sequences
        .iter()
        .map(|&n| {
            let (name, database, queries) = load_world(root, n, "held out", args, arch)?;
            Ok(HeldOut { name, database, queries })
        })
        .collect()
}

/// How far apart (m) the training worlds are put: farther than any route is long, so that
/// frames of different worlds are always negatives of each other and never positives.
const WORLD_SPACING_M: f64 = 1.0e6;

/// Every pose of every training world must lie this close to its own origin (m), so that the
/// shifted worlds stay [`WORLD_SPACING_M`] minus twice this apart.
const WORLD_REACH_M: f64 = 0.4 * WORLD_SPACING_M;

/// The worlds a run trains and selects on, in order, as `dataset#sequence` with canonical paths:
/// kept in the model's training report, and compared when a checkpoint is resumed.
fn data_sources(args: &TrainArgs) -> Result<Vec<String>> {
    let mut sources = vec![format!("train {}#{}", world_name(&args.dataset)?, args.sequence)];
    for root in &args.extra_train_dataset {
        for n in &args.extra_train_sequences {
            sources.push(format!("train {}#{n}", world_name(root)?));
        }
    }
    if let Some(root) = &args.held_out_dataset {
        for n in &args.held_out_sequences {
            sources.push(format!("select {}#{n}", world_name(root)?));
        }
    }
    // A world given twice would be its own negative (or, held out, trained on).
    let mut seen = std::collections::HashSet::new();
    for s in &sources {
        let world = s.split_once(' ').map_or(s.as_str(), |(_, w)| w);
        if !seen.insert(world.to_string()) {
            bail!("{world} is given twice (training, extra training and held-out worlds must all differ)");
        }
    }
    Ok(sources)
}

/// What a dataset is, independent of where it lies: a simulated one by its generator, preset
/// and seed (so a checkpoint resumes on another machine's copy, and one benchmark under two
/// paths is caught as the same), a real one by its full path.
fn world_name(root: &Path) -> Result<String> {
    let canonical = std::fs::canonicalize(root).with_context(|| format!("{} cannot be opened", root.display()))?;
    let path = canonical.join("dataset.json");
    match std::fs::read_to_string(&path) {
        Ok(text) => {
            let doc: mmplace_dataset::DatasetMeta =
                serde_json::from_str(&text).with_context(|| format!("reading {}", path.display()))?;
            // A hand-written dataset.json (a real dataset's roles, say) names no generator.
            if doc.generator_version.is_empty() || doc.preset.is_empty() {
                return Ok(canonical.display().to_string());
            }
            Ok(format!("{} seed {} ({})", doc.preset, doc.seed, doc.generator_version))
        }
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(canonical.display().to_string()),
        Err(e) => Err(e).with_context(|| format!("reading {}", path.display())),
    }
}

/// Refuse poses too far out to keep the shifted worlds apart.
fn check_reach(name: &str, frames: &Frames) -> Result<()> {
    if let Some(p) = frames.positions.iter().find(|p| p[0].abs() >= WORLD_REACH_M || p[1].abs() >= WORLD_REACH_M) {
        bail!(
            "{name}: a pose at ({}, {}) m is farther than {WORLD_REACH_M} m from its origin, too far to keep the training worlds apart",
            p[0],
            p[1]
        );
    }
    Ok(())
}

/// Append the `--extra-train-sequences` to the mining map and the training queries, the k-th
/// world moved `k × WORLD_SPACING_M` along x.
fn add_extra_worlds(args: &TrainArgs, arch: &Architecture, data: &mut TrainingSet) -> Result<()> {
    let worlds =
        args.extra_train_dataset.iter().flat_map(|root| args.extra_train_sequences.iter().map(move |&n| (root, n)));
    for (k, (root, n)) in worlds.enumerate() {
        let (name, database, queries) = load_world(root, n, "extra training world", args, arch)?;
        let shift = WORLD_SPACING_M * (k + 1) as f64;
        for (mut frames, into) in [(database, &mut data.database), (queries, &mut data.train_queries)] {
            check_reach(&format!("{name} of {}", root.display()), &frames)?;
            into.positions.extend(frames.positions.iter().map(|p| [p[0] + shift, p[1]]));
            into.inputs.append(&mut frames.inputs);
        }
    }
    Ok(())
}

fn checkpoint_path(args: &TrainArgs) -> PathBuf {
    args.checkpoint.clone().unwrap_or_else(|| args.out.with_extension("ckpt"))
}

/// Run `mmplace train`.
pub fn run(args: TrainArgs) -> Result<()> {
    if args.batch == 0 || args.frame_stride == 0 || args.workers == 0 {
        bail!("--batch, --frame-stride and --workers must be at least 1");
    }
    let mut arch = Architecture { input_scale: args.input_scale.into(), ..args.arch.architecture() };
    arch.center = args.center;
    if let Some(Pools(pools)) = &args.pools {
        if pools.len() != arch.channels.len() {
            bail!(
                "--pools gives {} pools for the {} blocks of --arch {:?}",
                pools.len(),
                arch.channels.len(),
                args.arch
            );
        }
        arch.pools = pools.clone();
    }
    if arch.descriptor_dim() == 0 {
        bail!("a {}×{} input pools down to nothing with pools {:?}", arch.angle_bins, arch.range_bins, arch.pools);
    }
    let mut config = TrainConfig::paper(&arch);
    config.epochs = args.epochs;
    config.batch_triplets = args.batch;
    config.weight_decay = args.weight_decay;
    config.learning_rate = args.lr;
    config.seed = args.seed;
    config.queries_per_epoch = args.queries_per_epoch;
    config.workers = args.workers;
    config.augment = Augment { angle_rows: args.augment_angle_rows, range_bins: args.augment_range_bins };

    if args.epochs == 0 {
        // No data and no checkpoint needed: the random initialisation of this seed, as ONNX.
        write_model(&args.out, &arch, &TrainState::new(config), &[])?;
        eprintln!("untrained model (seed {}) written to {}", args.seed, args.out.display());
        return Ok(());
    }
    let ckpt = checkpoint_path(&args);
    let mut state = match std::fs::read(&ckpt) {
        Ok(bytes) if !args.restart => {
            let state = TrainState::from_bytes(&bytes).with_context(|| format!("reading {}", ckpt.display()))?;
            let mut want = config.clone();
            want.epochs = state.config.epochs;
            if state.config != want {
                bail!(
                    "{} was made with other settings ({:?}); use the same arguments, another --checkpoint, or --restart",
                    ckpt.display(),
                    state.config
                );
            }
            eprintln!("resuming {} after epoch {}", ckpt.display(), state.epochs_done);
            let mut state = state;
            state.config.epochs = config.epochs;
            state
        }
        Ok(_) => TrainState::new(config.clone()),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => TrainState::new(config.clone()),
        // A checkpoint that exists but cannot be read is never silently replaced.
        Err(e) => {
            bail!("cannot read checkpoint {}: {e}; it was left as it is (use another --checkpoint)", ckpt.display())
        }
    };

    let sources = data_sources(&args)?;
    if state.epochs_done > 0 {
        // The checkpoint does not record its data; the report written beside the model does.
        let report = args.out.with_extension("training.json");
        if let Some(recorded) = std::fs::read(&report)
            .ok()
            .and_then(|b| serde_json::from_slice::<serde_json::Value>(&b).ok())
            .and_then(|v| v.get("data").cloned())
            && recorded != serde_json::json!(sources)
        {
            bail!(
                "{} was trained on other worlds ({recorded}, from {}); use the same data, another --checkpoint, or --restart",
                ckpt.display(),
                report.display()
            );
        }
    }
    let seq = open_sequence(&args.dataset, args.sequence)?;
    let split = seq.training_split();
    let every = |v: &[usize]| v.iter().copied().step_by(args.frame_stride).collect::<Vec<_>>();
    eprintln!(
        "{}: {} frames; database {}, training queries {}, validation queries {} (every {} frame{})",
        seq.name,
        seq.frames.len(),
        split.database.len(),
        split.queries.len(),
        split.validation.len(),
        args.frame_stride,
        if args.frame_stride == 1 { "" } else { "s" }
    );
    let from = Inputs::of(&seq, &args)?;
    let mut data = TrainingSet {
        database: load_frames(&seq, &every(&split.database), &arch, &from)?,
        train_queries: load_frames(&seq, &every(&split.queries), &arch, &from)?,
        validation_queries: load_frames(&seq, &every(&split.validation), &arch, &from)?,
        held_out: held_out_worlds(&args, &arch)?,
    };
    if !args.extra_train_dataset.is_empty() {
        check_reach(&seq.name, &data.database)?;
        check_reach(&seq.name, &data.train_queries)?;
    }
    add_extra_worlds(&args, &arch, &mut data)?;

    while state.epochs_done < state.config.epochs {
        let epoch = state.epochs_done + 1;
        let mut pb: Option<ProgressBar> = None;
        let mut on_event = |e: Event| match e {
            Event::Stage { epoch, what, total } => {
                if let Some(p) = pb.take() {
                    p.finish_and_clear();
                }
                pb = Some(bar(total, format!("epoch {epoch}/{} {what}", args.epochs)));
            }
            Event::Advance { n, loss } => {
                if let Some(p) = &pb {
                    p.inc(n as u64);
                    if let Some(l) = loss {
                        p.set_message(format!("loss {l:.4}"));
                    }
                }
            }
            Event::EpochDone(_) => {
                if let Some(p) = pb.take() {
                    p.finish_and_clear();
                }
            }
        };
        let report = run_epoch(&mut state, &data, &mut on_event).with_context(|| format!("epoch {epoch}"))?;
        eprintln!(
            "epoch {:>2}: lr {:.5}  loss {:.4}  triplets {} (skipped {}, violating negatives {})  val recall@1 {:.3}  {:.1} triplets/s  cache {:.0} s  train {:.0} s  val {:.0} s",
            report.epoch,
            report.learning_rate,
            report.loss,
            report.triplets,
            report.skipped,
            report.violating_negatives,
            report.validation_recall_at_1,
            report.triplets_per_second(),
            report.cache_seconds,
            report.train_seconds,
            report.validation_seconds
        );
        if let Some(own) = report.in_world_recall_at_1 {
            let each: Vec<String> = report.held_out_recall_at_1.iter().map(|(n, r)| format!("{n} {r:.3}")).collect();
            eprintln!("          held out: {} (selection: their mean); training world's own {own:.3}", each.join(", "));
        }
        // Checkpoint first, then the model: a crash between the two loses nothing.
        write_bytes(&ckpt, &state.to_bytes()?)?;
        write_model(&args.out, &arch, &state, &sources)?;
    }
    let best = state.best.as_ref().map(|b| (b.epoch, b.validation_recall_at_1));
    if let Some((epoch, recall)) = best {
        eprintln!("model {} from epoch {epoch} (validation recall@1 {recall:.3})", args.out.display());
    }
    Ok(())
}

/// Write the best weights as ONNX and a JSON report beside it.
fn write_model(out: &Path, arch: &Architecture, state: &TrainState, sources: &[String]) -> Result<()> {
    let bytes = encoder_onnx(arch, state.best_weights())?;
    write_bytes(out, &bytes)?;
    let report = serde_json::json!({
        "config": state.config,
        "data": sources,
        "epochs_done": state.epochs_done,
        "best_epoch": state.best.as_ref().map(|b| b.epoch),
        "best_validation_recall_at_1": state.best.as_ref().map(|b| b.validation_recall_at_1),
        "history": state.history,
        "onnx_bytes": bytes.len(),
    });
    write_bytes(&out.with_extension("training.json"), serde_json::to_string_pretty(&report)?.as_bytes())
}
