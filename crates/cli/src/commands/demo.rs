//! `mmplace demo`: the whole product in one command, with nothing to download — simulate the
//! `mini` benchmark's test sequences with raw IF captures (or reuse them), run the shipped
//! default encoder from the captures, build each map, query it, and report the paper's metrics.

use std::path::PathBuf;
use std::time::Instant;

use anyhow::{Context, Result};
use clap::Args;
use mmplace_sim::dataset;

use crate::clouds::PointCloudArgs;
use crate::commands::eval::{Describer, EvalSettings, IndexArg, MethodArg, evaluate_sequence, markdown};
use crate::commands::simulate::generate_dataset;
use crate::commands::stitched::{PanoramaDescriber, StitchArg, Subsets, evaluate_stitched, has_turntable};
use crate::output::write_bytes;
use crate::pipeline::{Source, load_encoder};

/// Dataset seed of the demo. The shipped model was trained on the `standard` benchmark with
/// seed 2024; this seed makes other worlds, so the demo never shows it a place it trained on.
pub const DEMO_SEED: u64 = 7;

/// Arguments of `mmplace demo`.
#[derive(Debug, Args)]
pub struct DemoArgs {
    /// Where the simulated dataset lives (made once, reused) [default: $MMPLACE_DATA/demo-mini, else
    /// ${XDG_CACHE_HOME:-~/.cache}/mmplace/data/demo-mini].
    #[arg(long)]
    data: Option<PathBuf>,
    /// Where results and pictures go.
    #[arg(long, default_value = "demo-out")]
    out: PathBuf,
    /// Encoder to use instead of the shipped one (ONNX).
    #[arg(long)]
    model: Option<PathBuf>,
    /// Descriptor store.
    #[arg(long, value_enum, default_value_t = IndexArg::Exact)]
    index: IndexArg,
    /// Fail (exit status 1) if the mean recall@1 over the sequences is below this (for CI).
    #[arg(long)]
    min_mean_recall: Option<f64>,
}

fn default_data() -> PathBuf {
    let var = |name| std::env::var_os(name).filter(|v| !v.is_empty()).map(PathBuf::from);
    data_root(var("MMPLACE_DATA"), var("XDG_CACHE_HOME"), var("HOME")).join("demo-mini")
}

/// Where simulated datasets live: `$MMPLACE_DATA`, else `mmplace/data` under the same cache
/// root as the scripts' builds and tools (`${XDG_CACHE_HOME:-$HOME/.cache}`), so a run with
/// another `XDG_CACHE_HOME` starts from nothing. A relative `XDG_CACHE_HOME` is ignored, as
/// the XDG base directory rules say.
fn data_root(mmplace_data: Option<PathBuf>, xdg_cache: Option<PathBuf>, home: Option<PathBuf>) -> PathBuf {
    mmplace_data
        .or_else(|| xdg_cache.filter(|p| p.is_absolute()).map(|p| p.join("mmplace/data")))
        .or_else(|| home.map(|h| h.join(".cache/mmplace/data")))
        .unwrap_or_else(|| PathBuf::from(".mmplace-data"))
}

/// Run `mmplace demo`.
pub fn run(args: DemoArgs) -> Result<()> {
    let t0 = Instant::now();
    let data = args.data.clone().unwrap_or_else(default_data);
    let plan = dataset::plan("mini", DEMO_SEED)?;
    let tests: Vec<usize> = plan.sequences.iter().filter(|s| s.role == dataset::Role::Test).map(|s| s.index).collect();
    eprintln!("1/3 simulating the mini benchmark (seed {DEMO_SEED}, raw IF captures) in {}", data.display());
    generate_dataset(&plan, &data, true, Some(&tests))?;

    let (encoder, label) = load_encoder(args.model.as_deref())?;
    let model_name = if args.model.is_some() { label } else { "shipped default model".to_string() };
    let c = encoder.contract();
    eprintln!(
        "2/3 {model_name}: {}×{} heatmaps → {}-d descriptors; IF capture → heatmap → descriptor → map → match",
        c.angle_bins, c.range_bins, c.descriptor_dim
    );
    let method = Describer::Encoder(encoder);
    std::fs::create_dir_all(&args.out).with_context(|| format!("cannot create {}", args.out.display()))?;
    let settings = EvalSettings {
        index: args.index.kind(248),
        source: Source::Captures,
        map_fraction: 0.5,
        radius_m: 3.0,
        out: args.out.clone(),
        save_descriptors: false,
        cloud: PointCloudArgs::default(),
    };
    // Next to the encoder, the yardstick: a descriptor that learns nothing, on the same
    // sequences (its pictures in a folder of their own).
    let (yardstick, _) = Describer::load(MethodArg::PooledLog, None, None)?;
    let yardstick_settings = EvalSettings { out: args.out.join("pooled-log"), ..settings.clone() };
    std::fs::create_dir_all(&yardstick_settings.out)
        .with_context(|| format!("cannot create {}", yardstick_settings.out.display()))?;
    let (mut results, mut pooled) = (Vec::new(), Vec::new());
    let mut frames = 0;
    // The encoder's time only: what the per-frame figure reports.
    let mut pipeline_s = 0.0;
    for sp in plan.sequences.iter().filter(|s| s.role == dataset::Role::Test) {
        let seq = mmplace_dataset::open_sequence(&data, sp.index)?;
        frames += seq.frames.len();
        let t1 = Instant::now();
        results.push(evaluate_sequence(&seq, &method, &settings)?);
        pipeline_s += t1.elapsed().as_secs_f64();
        pooled.push(evaluate_sequence(&seq, &yardstick, &yardstick_settings)?);
    }
    // The turntable sequences again, stitched: one RP-HC panorama per rotation cycle, next
    // to their sweeping frames matched one by one.
    let stitch_options = mmplace::StitchOptions::default();
    let panorama_method = PanoramaDescriber::load(MethodArg::Encoder, args.model.as_deref(), &stitch_options, 0.0)?;
    let stitched_settings = EvalSettings { out: args.out.join("stitched"), ..settings.clone() };
    std::fs::create_dir_all(&stitched_settings.out)
        .with_context(|| format!("cannot create {}", stitched_settings.out.display()))?;
    let mut stitched = Vec::new();
    for sp in plan.sequences.iter().filter(|s| s.role == dataset::Role::Test) {
        let seq = mmplace_dataset::open_sequence(&data, sp.index)?;
        if has_turntable(&seq) {
            stitched.push(evaluate_stitched(
                &seq,
                Some(&method),
                Some(&panorama_method),
                &[StitchArg::None, StitchArg::Relative],
                &stitch_options,
                &stitched_settings,
            )?);
        }
    }
    eprintln!("3/3 results");
    let mut md = markdown(
        &results,
        &format!("mmplace demo: mini benchmark (seed {DEMO_SEED}), {model_name}, {:?} index", args.index),
    );
    md.push_str(&format!(
        "\n| sequence | recall@1, {model_name} | recall@1, pooled-log (no learning) |\n|---|---|---|\n"
    ));
    for (r, p) in results.iter().zip(&pooled) {
        md.push_str(&format!(
            "| {} | {:.1} | {:.1} |\n",
            r.name,
            100.0 * r.report.recall[0].1,
            100.0 * p.report.recall[0].1
        ));
    }
    if !stitched.is_empty() {
        md.push_str(&format!(
            "\nTurntable sequences with stitching: each rotation cycle's frames made into one RP-HC panorama (a place), \
             against the same sweeping frames matched one by one ({model_name}); queries in brackets.\n\n\
             | sequence | recall@1, single frames | recall@1, RP-HC panoramas | 10–40° rotated: frames / panoramas | 1–3 m beside: frames / panoramas |\n|---|---|---|---|---|\n"
        ));
        for s in &stitched {
            let r1 = |arm: StitchArg, pick: &dyn Fn(&Subsets) -> Option<&mmplace_eval::Report>| {
                s.arms
                    .iter()
                    .find(|a| a.stitch == arm)
                    .and_then(|a| pick(&a.subsets))
                    .map_or("–".to_string(), |r| format!("{:.1} ({})", 100.0 * r.recall[0].1, r.queries))
            };
            md.push_str(&format!(
                "| {} | {} | {} | {} / {} | {} / {} |\n",
                s.name,
                r1(StitchArg::None, &|x| x.all.as_ref()),
                r1(StitchArg::Relative, &|x| x.all.as_ref()),
                r1(StitchArg::None, &|x| x.rotation_10_40.as_ref()),
                r1(StitchArg::Relative, &|x| x.rotation_10_40.as_ref()),
                r1(StitchArg::None, &|x| x.lateral_1_3.as_ref()),
                r1(StitchArg::Relative, &|x| x.lateral_1_3.as_ref()),
            ));
        }
    }
    println!("{md}");
    println!(
        "{frames} frames from IF capture to match in {pipeline_s:.1} s ({:.2} ms per frame on this machine, all cores); total {:.0} s",
        pipeline_s * 1e3 / frames.max(1) as f64,
        t0.elapsed().as_secs_f64()
    );
    write_bytes(&args.out.join("demo.md"), md.as_bytes())?;
    let doc = serde_json::json!({ "seed": DEMO_SEED, "model": model_name, "index": args.index, "sequences": results, "pooled_log": pooled, "stitched": stitched });
    write_bytes(&args.out.join("demo.json"), serde_json::to_string_pretty(&doc)?.as_bytes())?;
    println!(
        "pictures (PR curves, trajectories; stitched/*_stitch.png: a cycle and its panorama) and demo.json in {}",
        args.out.display()
    );
    let mean_of = |rs: &[crate::commands::eval::SequenceResult]| {
        rs.iter().map(|r| r.report.recall[0].1).sum::<f64>() / rs.len().max(1) as f64
    };
    let mean = mean_of(&results);
    println!(
        "mean recall@1 over {} sequences: {mean:.3} (pooled-log, which learns nothing: {:.3})",
        results.len(),
        mean_of(&pooled)
    );
    if let Some(min) = args.min_mean_recall
        && mean < min
    {
        anyhow::bail!("mean recall@1 {mean:.3} is below --min-mean-recall {min}");
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn root(data: Option<&str>, xdg: Option<&str>, home: Option<&str>) -> PathBuf {
        data_root(data.map(PathBuf::from), xdg.map(PathBuf::from), home.map(PathBuf::from))
    }

    #[test]
    fn the_data_root_follows_mmplace_data_then_the_xdg_cache_then_home() {
        assert_eq!(root(Some("/d"), Some("/x"), Some("/h")), PathBuf::from("/d"));
        assert_eq!(root(None, Some("/x"), Some("/h")), PathBuf::from("/x/mmplace/data"));
        assert_eq!(root(None, None, Some("/h")), PathBuf::from("/h/.cache/mmplace/data"));
        // A relative XDG_CACHE_HOME is not a cache root (XDG base directory rules).
        assert_eq!(root(None, Some("x"), Some("/h")), PathBuf::from("/h/.cache/mmplace/data"));
        assert_eq!(root(None, None, None), PathBuf::from(".mmplace-data"));
    }
}
