//! `mmplace simulate` (one sequence) and `mmplace dataset` (the whole benchmark): the
//! simulator run in parallel over frames, written in the real formats.

use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use clap::{Args, ValueEnum};
use indicatif::{MultiProgress, ProgressBar, ProgressStyle};
use mmplace_core::config::ti_cfg::write_ti_cfg;
use mmplace_core::{CaptureWriter, Heatmap, HeatmapOptions, HeatmapPlan, RadarConfig, RawFrame};
use mmplace_dataset::{DatasetMeta, FrameFacts, Pose, SequenceMeta, odometry_line};
use mmplace_sim::dataset::{self, DatasetPlan, SequencePlan};
use mmplace_sim::motion::{Path as DrivePath, Perturbation};
use mmplace_sim::{Area, FrameTruth, FrontEndSpec, Sequence, SequenceSpec, TurntableUse};
use rayon::prelude::*;

use crate::output::{write_atomic, write_bytes, write_npy_f32};
use crate::radar_input::RadarConfigInput;

/// Area on the command line.
#[derive(Debug, Clone, Copy, ValueEnum)]
pub enum AreaArg {
    /// Buildings, trees and poles along paths.
    Campus,
    /// Facades both sides, parked and moving cars.
    City,
    /// Underground parking hall.
    Parking,
}

/// Arguments of `mmplace simulate`.
#[derive(Debug, Args)]
pub struct SimulateArgs {
    /// Kind of world.
    #[arg(long, value_enum)]
    world: AreaArg,
    /// World and drive seed.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Route: a random walk on the street grid of this many metres.
    #[arg(long, default_value_t = 40.0)]
    route_length: f64,
    /// Passes over the route, comma-separated: map (on the centreline), normal (0–1 m, 0–10°), hard (0–3 m, 0–40°).
    #[arg(long, default_value = "map,normal")]
    passes: String,
    /// Mount the radar on the sweeping turntable.
    #[arg(long)]
    turntable: bool,
    /// Radar configuration (TI .cfg or JSON) [default: the benchmark's AWR1642 profile].
    #[arg(long = "radar-config", value_name = "FILE")]
    radar_config: Option<PathBuf>,
    /// Output directory.
    #[arg(long)]
    out: PathBuf,
    /// Also write heatmaps (heatmap/NNNNN.npy, 64 × 768 or as many range bins as there are).
    #[arg(long)]
    heatmaps: bool,
    /// Write PNGs of a few heatmaps beside a bird's-eye view of the world and the radar's FOV.
    #[arg(long)]
    preview: bool,
}

/// Arguments of `mmplace dataset`.
#[derive(Debug, Args)]
pub struct DatasetArgs {
    /// Benchmark size: mini (tests, demo, CI) or standard (training, the paper's tables).
    #[arg(long, default_value = "mini")]
    preset: String,
    /// Dataset seed.
    #[arg(long, default_value_t = 2024)]
    seed: u64,
    /// Output directory (milliSonic layout: sequenceN/raw_data, sequenceN/heatmap).
    #[arg(long)]
    out: PathBuf,
    /// Store the raw IF captures too (raw_data/adc_data.bin; 64 KiB per frame).
    #[arg(long)]
    raw: bool,
    /// Only these sequences (comma-separated indices) [default: all].
    #[arg(long)]
    sequences: Option<String>,
}

fn parse_passes(text: &str) -> Result<Vec<Perturbation>> {
    text.split(',')
        .map(|p| match p.trim() {
            "map" => Ok(Perturbation::NONE),
            "normal" => Ok(Perturbation::NORMAL),
            "hard" => Ok(Perturbation::HARD),
            other => bail!("unknown pass `{other}` in --passes (map, normal, hard)"),
        })
        .collect()
}

/// Files written for one sequence.
struct SequenceOutput<'a> {
    raw_dir: PathBuf,
    heatmap_dir: Option<PathBuf>,
    write_raw: bool,
    heatmap: &'a HeatmapOptions,
}

fn frame_facts(seq: &Sequence, truths: &[FrameTruth]) -> FrameFacts {
    let map: Vec<FrameTruth> = truths.iter().filter(|t| t.pass == 0).copied().collect();
    let offsets: Vec<(f64, f64)> =
        truths.iter().map(|t| if t.pass == 0 { (0.0, 0.0) } else { seq.offset_from_map(t.index, &map) }).collect();
    FrameFacts {
        pass: truths.iter().map(|t| t.pass).collect(),
        lateral_offset_m: offsets.iter().map(|o| round(o.0, 3)).collect(),
        rotation_offset_deg: offsets.iter().map(|o| round(o.1, 2)).collect(),
        turntable_on: truths.iter().map(|t| t.turntable_on).collect(),
        turntable_deg: truths.iter().map(|t| round(t.turntable_rad.to_degrees(), 2)).collect(),
        radar_pose: truths
            .iter()
            .map(|t| [round(t.radar.x, 4), round(t.radar.y, 4), round(t.radar.yaw_rad.to_degrees(), 3)])
            .collect(),
    }
}

fn round(x: f64, digits: i32) -> f64 {
    let f = 10f64.powi(digits);
    (x * f).round() / f
}

/// Simulate every frame of `seq` (in parallel, in chunks) and write the outputs in order.
fn run_sequence(seq: &Sequence, out: &SequenceOutput, bar: &ProgressBar) -> Result<Vec<FrameTruth>> {
    std::fs::create_dir_all(&out.raw_dir).with_context(|| format!("cannot create {}", out.raw_dir.display()))?;
    if let Some(dir) = &out.heatmap_dir {
        std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
    }
    let config = seq.radar().config().clone();
    write_bytes(&out.raw_dir.join("radar.cfg"), write_ti_cfg(&config)?.as_bytes())?;
    let frames = seq.frame_count();
    let truths: Vec<FrameTruth> = (0..frames).map(|k| seq.truth(k)).collect();
    write_atomic(&out.raw_dir.join("radar_odometry.txt"), |w| {
        for t in &truths {
            let pose = Pose::new(t.vehicle.x, t.vehicle.y, t.vehicle.yaw_rad.to_degrees());
            writeln!(w, "{}", odometry_line(t.index, t.t_s, &pose))?;
        }
        Ok(())
    })?;
    let log = seq.turntable_log(50.0);
    if !log.is_empty() {
        write_atomic(&out.raw_dir.join("turntable.txt"), |w| {
            writeln!(w, "# timestamp_s angle_deg (encoder, 0 = vehicle forward, + = counter-clockwise)")?;
            for (t, a) in &log {
                writeln!(w, "{t:.6} {a:.4}")?;
            }
            Ok(())
        })?;
    }
    // The capture is written through a temporary name and renamed when complete.
    let raw_path = out.raw_dir.join("adc_data.bin");
    let raw_tmp = out.raw_dir.join(".adc_data.bin.partial");
    let mut capture = if out.write_raw {
        let file = File::create(&raw_tmp).with_context(|| format!("cannot create {}", raw_tmp.display()))?;
        Some(CaptureWriter::new(BufWriter::with_capacity(1 << 20, file), &config)?)
    } else {
        None
    };
    let layout = seq.radar().layout().clone();
    let chunk = 16 * rayon::current_num_threads().max(1);
    let mut start = 0;
    while start < frames {
        let end = (start + chunk).min(frames);
        let results: Vec<(RawFrame, Option<Heatmap>)> = (start..end)
            .into_par_iter()
            .map_init(
                || out.heatmap_dir.as_ref().map(|_| HeatmapPlan::new(&config, out.heatmap)),
                |plan, k| -> Result<(RawFrame, Option<Heatmap>)> {
                    let mut frame = RawFrame::zeroed(&layout);
                    seq.simulate_frame(k, &mut frame);
                    frame.index = k as u64;
                    let heatmap = match plan {
                        Some(Ok(plan)) => {
                            let mut h = plan.new_heatmap();
                            plan.compute(&frame, &mut h)?;
                            Some(h)
                        }
                        Some(Err(e)) => return Err(anyhow::anyhow!("{e}")),
                        None => None,
                    };
                    Ok((frame, heatmap))
                },
            )
            .collect::<Result<_>>()?;
        for (frame, heatmap) in results {
            if let Some(w) = capture.as_mut() {
                w.write_frame(&frame)?;
            }
            if let (Some(dir), Some(h)) = (&out.heatmap_dir, heatmap) {
                write_npy_f32(
                    &dir.join(format!("{:05}.npy", frame.index)),
                    &[h.angle_bins as u64, h.range_bins as u64],
                    &h.values,
                )?;
            }
            bar.inc(1);
        }
        start = end;
    }
    if let Some(w) = capture {
        let file = w.finish()?.into_inner().map_err(|e| e.into_error())?;
        file.sync_all()?;
        std::fs::rename(&raw_tmp, &raw_path)
            .with_context(|| format!("cannot move {} into place", raw_path.display()))?;
    }
    Ok(truths)
}

fn style() -> ProgressStyle {
    ProgressStyle::with_template("{prefix:>12} {bar:36} {pos}/{len} frames  {per_sec}  eta {eta}")
        .unwrap_or_else(|_| ProgressStyle::default_bar())
}

fn heatmap_options_for(config: &RadarConfig) -> HeatmapOptions {
    let usable = config.usable_range_bins(config.adc_samples.next_power_of_two());
    HeatmapOptions { range_bins: usable.min(768), ..HeatmapOptions::default() }
}

/// Run `mmplace simulate`.
pub fn run_simulate(args: SimulateArgs) -> Result<()> {
    let config = match &args.radar_config {
        Some(path) => RadarConfigInput { path: path.clone(), iq: None, lanes: None }.load()?.0,
        None => dataset::benchmark_radar(),
    };
    let area = match args.world {
        AreaArg::Campus => Area::Campus,
        AreaArg::City => Area::City,
        AreaArg::Parking => Area::Parking,
    };
    if !(args.route_length > 1.0 && args.route_length < 100_000.0) {
        bail!("--route-length {} m must be between 1 m and 100 km", args.route_length);
    }
    let grid = mmplace_sim::areas::street_grid(area);
    let nodes = if area == Area::Parking {
        mmplace_sim::areas::parking_route(args.seed)
    } else {
        let start = (grid.nodes.0 / 2, grid.nodes.1 / 2);
        mmplace_sim::areas::Route::random_loop(
            &grid,
            start,
            args.route_length / 0.55,
            &Default::default(),
            (1, 0),
            args.seed,
        )
    };
    let route = DrivePath::rounded(&nodes.waypoints(&grid), 4.0).waypoints_between(0.0, args.route_length);
    let spec = SequenceSpec {
        area,
        world_seed: args.seed,
        route,
        passes: parse_passes(&args.passes)?,
        turntable: if args.turntable { TurntableUse::On } else { TurntableUse::Off },
        seed: args.seed,
    };
    let seq = Sequence::new(&spec, &config, FrontEndSpec::default(), args.seed)?;
    let heatmap = heatmap_options_for(&config);
    let out = SequenceOutput {
        raw_dir: args.out.clone(),
        heatmap_dir: args.heatmaps.then(|| args.out.join("heatmap")),
        write_raw: true,
        heatmap: &heatmap,
    };
    let bar = ProgressBar::new(seq.frame_count() as u64).with_style(style()).with_prefix("simulate");
    let truths = run_sequence(&seq, &out, &bar)?;
    bar.finish_and_clear();
    let truth = serde_json::json!({
        "generator_version": dataset::GENERATOR_VERSION,
        "spec": spec,
        "radar": config,
        "frames": frame_facts(&seq, &truths),
    });
    write_bytes(&args.out.join("truth.json"), serde_json::to_string(&truth)?.as_bytes())?;
    if args.preview {
        crate::commands::preview::write_previews(&seq, &heatmap, &args.out.join("preview"), 4)?;
    }
    eprintln!(
        "simulated {} frames ({} world, {} passes, {:.0} m route) into {}",
        seq.frame_count(),
        args.passes,
        spec.passes.len(),
        args.route_length,
        args.out.display()
    );
    Ok(())
}

/// Record of a finished sequence, so a re-run can reuse it.
fn completion_marker(plan: &SequencePlan, raw: bool, radar: &RadarConfig, heatmap: &HeatmapOptions) -> String {
    serde_json::json!({ "spec": plan.spec, "raw": raw, "radar": radar, "heatmap": heatmap, "version": dataset::GENERATOR_VERSION }).to_string()
}

/// Run `mmplace dataset`.
pub fn run_dataset(args: DatasetArgs) -> Result<()> {
    let plan = dataset::plan(&args.preset, args.seed)?;
    let wanted = args.sequences.as_deref().map(crate::commands::parse_indices).transpose()?;
    generate_dataset(&plan, &args.out, args.raw, wanted.as_deref())
}

/// Generate (or reuse) the sequences of `plan` under `out`, then write dataset.json.
pub fn generate_dataset(plan: &DatasetPlan, out: &Path, raw: bool, wanted: Option<&[usize]>) -> Result<()> {
    std::fs::create_dir_all(out).with_context(|| format!("cannot create {}", out.display()))?;
    let progress = MultiProgress::new();
    let mut records = Vec::new();
    let mut facts_removed = false;
    for sp in &plan.sequences {
        let asked = wanted.is_none_or(|w| w.contains(&sp.index));
        let dir = out.join(sp.name());
        let marker_path = dir.join(mmplace_dataset::COMPLETE_MARKER);
        let generating = dir.join(mmplace_dataset::GENERATING_MARKER);
        let marker = completion_marker(sp, raw, &plan.radar, &plan.heatmap);
        let reuse = std::fs::read_to_string(&marker_path).is_ok_and(|m| m == marker);
        // A sequence not asked for stays listed in dataset.json if an earlier run finished it.
        if !asked && !reuse {
            continue;
        }
        let seq = Sequence::new(&sp.spec, &plan.radar, FrontEndSpec::default(), plan.device_seed)?;
        let truths = if reuse {
            // Left by a run that stopped between writing the marker and removing this.
            if generating.exists() {
                std::fs::remove_file(&generating).with_context(|| format!("cannot remove {}", generating.display()))?;
            }
            (0..seq.frame_count()).map(|k| seq.truth(k)).collect()
        } else {
            if !facts_removed {
                // The old dataset.json would describe the new sequences with another run's facts
                // until this run ends (or for good, should it fail): gone until it is rewritten,
                // so the sequences are refused meanwhile.
                let facts = out.join("dataset.json");
                if facts.exists() {
                    std::fs::remove_file(&facts).with_context(|| format!("cannot remove {}", facts.display()))?;
                }
                facts_removed = true;
            }
            let _ = std::fs::remove_file(&marker_path);
            std::fs::create_dir_all(&dir).with_context(|| format!("cannot create {}", dir.display()))?;
            write_bytes(&generating, b"")?;
            let bar =
                progress.add(ProgressBar::new(seq.frame_count() as u64).with_style(style()).with_prefix(sp.name()));
            let output = SequenceOutput {
                raw_dir: dir.join("raw_data"),
                heatmap_dir: Some(dir.join("heatmap")),
                write_raw: raw,
                heatmap: &plan.heatmap,
            };
            let truths = run_sequence(&seq, &output, &bar)?;
            bar.finish();
            write_bytes(&marker_path, marker.as_bytes())?;
            std::fs::remove_file(&generating).with_context(|| format!("cannot remove {}", generating.display()))?;
            truths
        };
        let map_frames = truths.iter().filter(|t| t.pass == 0).count();
        records.push(SequenceMeta {
            name: sp.name(),
            index: sp.index,
            role: serde_json::to_value(sp.role)?.as_str().unwrap_or_default().to_string(),
            difficulty: sp.difficulty.clone(),
            description: sp.description.clone(),
            area: serde_json::to_value(sp.spec.area)?.as_str().unwrap_or_default().to_string(),
            platform: sp.platform().to_string(),
            frames: truths.len(),
            map_frames: [0, map_frames],
            query_frames: [map_frames, truths.len()],
            passes: serde_json::to_value(&sp.spec.passes)?,
            world_seed: sp.spec.world_seed,
            seed: sp.spec.seed,
            route_m: DrivePath::rounded(&sp.spec.route, 4.0).length(),
            raw_data: raw,
            per_frame: frame_facts(&seq, &truths),
        });
    }
    let doc = DatasetMeta {
        generator_version: plan.generator_version.clone(),
        preset: plan.preset.clone(),
        seed: plan.seed,
        device_seed: plan.device_seed,
        radar: Some(plan.radar.clone()),
        heatmap: Some(plan.heatmap.clone()),
        layout: mmplace_dataset::LAYOUT.to_string(),
        sequences: records,
    };
    write_bytes(&out.join("dataset.json"), doc.to_json()?.as_bytes())?;
    eprintln!("dataset `{}` in {}", plan.preset, out.display());
    Ok(())
}
