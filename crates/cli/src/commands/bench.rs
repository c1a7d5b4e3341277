//! `mmplace bench encoder`: encoder inference time per frame, batch 1, on this thread — for
//! the shipped architectures with random weights or for any ONNX file that keeps the contract
//! (so a model can be timed here and in another runtime on the very same file).

use std::path::PathBuf;
use std::time::Instant;

use anyhow::Result;
use clap::{Args, Subcommand};
use mmplace_model::Encoder;
use mmplace_model::onnx_writer::{Architecture, encoder_onnx, random_weights};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::output::write_bytes;
use crate::pipeline::load_encoder;

/// What to time.
#[derive(Debug, Subcommand)]
pub enum BenchCommand {
    /// Encoder inference, batch 1, one thread.
    Encoder(EncoderBenchArgs),
    /// The whole chain per frame, one thread: IF capture → heatmap → descriptor → match, and
    /// the UART decoder's throughput.
    Pipeline(PipelineBenchArgs),
    /// Turntable stitching per frame, one thread, on simulated turntable frames, next to the
    /// encoder's time per frame and per panorama.
    Stitch(StitchBenchArgs),
}

/// Arguments of `mmplace bench stitch`.
#[derive(Debug, Args)]
pub struct StitchBenchArgs {
    /// Encoder (ONNX) [default: the shipped model].
    #[arg(long)]
    model: Option<PathBuf>,
    /// Simulated turntable frames (the mini benchmark's parking sequence, seed 7).
    #[arg(long, default_value_t = 120)]
    frames: usize,
    /// Timed runs over all the frames; the median, minimum and maximum are reported.
    #[arg(long, default_value_t = 7)]
    runs: usize,
    /// One JSON object on stdout instead of text.
    #[arg(long)]
    json: bool,
}

/// Arguments of `mmplace bench pipeline`.
#[derive(Debug, Args)]
pub struct PipelineBenchArgs {
    /// Radar configuration (TI .cfg or JSON) [default: the benchmark's AWR1642 profile, 1024
    /// samples × 64 loops × 2 TX × 4 RX, 2 MiB per frame].
    #[arg(long)]
    radar_config: Option<PathBuf>,
    /// Encoder (ONNX) [default: the shipped model].
    #[arg(long)]
    model: Option<PathBuf>,
    /// Entries of the map each frame is matched against (random unit descriptors: the scan's
    /// cost does not depend on the values).
    #[arg(long, default_value_t = 2000)]
    map_entries: usize,
    /// Frames per timed run (a capture of random samples: the FFTs' cost does not depend on them).
    #[arg(long, default_value_t = 10)]
    frames: usize,
    /// Timed runs; the median, minimum and maximum are reported.
    #[arg(long, default_value_t = 7)]
    runs: usize,
    /// Write the inputs here (`bench.json` radar configuration, `capture.bin`, `uart.bin`) to
    /// time the very same in the browser (scripts/bench-browser.sh).
    #[arg(long)]
    write_inputs: Option<PathBuf>,
    /// One JSON object on stdout instead of text.
    #[arg(long)]
    json: bool,
}

/// Arguments of `mmplace bench encoder`.
#[derive(Debug, Args)]
pub struct EncoderBenchArgs {
    /// ONNX models to time [default: the default and paper architectures, random weights].
    #[arg(long = "model")]
    models: Vec<PathBuf>,
    /// Write the built-in architectures' ONNX files here (to time them elsewhere too).
    #[arg(long, conflicts_with = "models")]
    write_onnx: Option<PathBuf>,
    /// Timed runs; the median, minimum and maximum are reported.
    #[arg(long, default_value_t = 7)]
    runs: usize,
    /// Seconds per timed run (as many inferences as fit).
    #[arg(long, default_value_t = 1.0)]
    seconds: f64,
    /// One JSON object per model on stdout instead of a table.
    #[arg(long)]
    json: bool,
}

/// Run `mmplace bench`.
pub fn run(command: BenchCommand) -> Result<()> {
    match command {
        BenchCommand::Encoder(args) => run_encoder(args),
        BenchCommand::Pipeline(args) => run_pipeline(args),
        BenchCommand::Stitch(args) => run_stitch(args),
    }
}

/// Seeded bytes whose int16 words stay within ±2048 (a plausible IF level): bench inputs need no
/// statistics, only the same bytes on every run.
fn noise_samples(rng: &mut impl Rng, bytes: usize) -> Vec<u8> {
    (0..bytes / 2).flat_map(|_| rng.random_range(-2048i16..2048).to_le_bytes()).collect()
}

/// The median, minimum and maximum of `values`.
fn spread(mut values: Vec<f64>) -> (f64, f64, f64) {
    values.sort_by(f64::total_cmp);
    (values[values.len() / 2], values[0], values[values.len() - 1])
}

fn run_pipeline(args: PipelineBenchArgs) -> Result<()> {
    use mmplace::{Embedder, MapBuilder, Pipeline, PipelineOptions, Place, Pose};
    anyhow::ensure!(args.runs > 0 && args.frames > 0, "--runs and --frames must be at least 1");
    let config = match &args.radar_config {
        Some(path) => crate::radar_input::RadarConfigInput { path: path.clone(), iq: None, lanes: None }.load()?.0,
        None => mmplace::RadarConfig::awr1642_paper(),
    };
    let (encoder, label) = load_encoder(args.model.as_deref())?;
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let capture = noise_samples(&mut rng, config.frame_bytes() * args.frames);

    let dim = encoder.contract().descriptor_dim;
    let mut builder = MapBuilder::new(&encoder, &label)?;
    for i in 0..args.map_entries {
        let d: Vec<f32> = (0..dim).map(|_| rng.random::<f32>() - 0.5).collect();
        let norm = d.iter().map(|x| x * x).sum::<f32>().sqrt();
        let d: Vec<f32> = d.iter().map(|x| x / norm).collect();
        let place = Place { pose: Pose::new(i as f64, 0.0, 0.0), frame: i as u32, sequence: "bench".into() };
        builder.add(&d, place)?;
    }
    let map = builder.finish(mmplace::IndexKind::Exact)?;

    // The UART stream of the same radar: TLV 4 of every range bin and virtual antenna.
    let range_bins = config.adc_samples.next_power_of_two();
    let tlv4 = noise_samples(&mut rng, range_bins * config.num_virtual_antennas() * 4);
    let uart: Vec<u8> = (0..args.frames.max(50) as u32)
        .flat_map(|n| mmplace_core::uart::encode_frame(0xA1642, 0x0305_0004, n + 1, &[(4, &tlv4)]))
        .collect();

    if let Some(dir) = &args.write_inputs {
        write_bytes(&dir.join("bench.json"), config.to_json().as_bytes())?;
        write_bytes(&dir.join("capture.bin"), &capture)?;
        write_bytes(&dir.join("uart.bin"), &uart)?;
    }

    let mut full = Pipeline::new(config.clone(), PipelineOptions::default(), Some(Embedder::new(encoder, &label)))?;
    full.attach_map(map)?;
    let mut heatmaps_only = Pipeline::new(config.clone(), PipelineOptions::default(), None)?;
    let time = |pipeline: &mut Pipeline| -> Result<Vec<f64>> {
        let mut rates = Vec::with_capacity(args.runs);
        for run in 0..=args.runs {
            let (start, mut n) = (Instant::now(), 0usize);
            pipeline.push(&capture, &mut |out| {
                std::hint::black_box(out.matches.first());
                n += 1;
                Ok(())
            })?;
            anyhow::ensure!(n == args.frames, "the capture gave {n} frames, not {}", args.frames);
            // The first run warms caches up and is not counted.
            if run > 0 {
                rates.push(n as f64 / start.elapsed().as_secs_f64());
            }
        }
        Ok(rates)
    };
    let (fps, fps_min, fps_max) = spread(time(&mut full)?);
    let (hfps, hfps_min, hfps_max) = spread(time(&mut heatmaps_only)?);

    let mut uart_rates = Vec::with_capacity(args.runs);
    for _ in 0..args.runs {
        let mut decoder = mmplace_core::uart::UartDecoder::new();
        let (start, mut frames) = (Instant::now(), 0usize);
        for chunk in uart.chunks(64 * 1024) {
            decoder
                .push::<()>(chunk, &mut |f| {
                    std::hint::black_box(f.tlvs.len());
                    frames += 1;
                    Ok(())
                })
                .ok();
        }
        std::hint::black_box(frames);
        uart_rates.push(uart.len() as f64 / 1e6 / start.elapsed().as_secs_f64());
    }
    let (uart_mbps, uart_min, uart_max) = spread(uart_rates);

    if args.json {
        let line = serde_json::json!({
            "frame_bytes": config.frame_bytes(), "frames_per_run": args.frames, "map_entries": args.map_entries,
            "runs": args.runs,
            "pipeline_fps": { "median": fps, "min": fps_min, "max": fps_max },
            "heatmap_fps": { "median": hfps, "min": hfps_min, "max": hfps_max },
            "uart_mb_per_s": { "median": uart_mbps, "min": uart_min, "max": uart_max },
        });
        println!("{line}");
    } else {
        println!(
            "IF → heatmap → descriptor → match ({} B frames, {} map entries): median {fps:.1} frames/s (min {fps_min:.1}, max {fps_max:.1})",
            config.frame_bytes(),
            args.map_entries
        );
        println!("IF → heatmap only: median {hfps:.1} frames/s (min {hfps_min:.1}, max {hfps_max:.1})");
        println!("UART decoder: median {uart_mbps:.0} MB/s (min {uart_min:.0}, max {uart_max:.0})");
        println!("over {} runs of {} frames, one thread", args.runs, args.frames);
    }
    Ok(())
}

fn run_encoder(args: EncoderBenchArgs) -> Result<()> {
    anyhow::ensure!(args.runs > 0, "--runs must be at least 1");
    anyhow::ensure!(
        args.seconds > 0.0 && args.seconds <= 600.0,
        "--seconds must be above 0 and at most 600, not {}",
        args.seconds
    );
    let mut models: Vec<(String, Encoder)> = Vec::new();
    if args.models.is_empty() {
        for (name, arch) in [("default_32x512", Architecture::default_cpu()), ("paper_64x768", Architecture::paper())] {
            let bytes = encoder_onnx(&arch, &random_weights(&arch, 1))?;
            if let Some(dir) = &args.write_onnx {
                write_bytes(&dir.join(format!("{name}.onnx")), &bytes)?;
            }
            models.push((name.into(), Encoder::from_onnx_bytes(&bytes)?));
        }
    } else {
        for path in &args.models {
            models.push((path.display().to_string(), load_encoder(Some(path))?.0));
        }
    }
    for (name, encoder) in models {
        let c = encoder.contract();
        let x: Vec<f32> = (0..c.angle_bins * c.range_bins).map(|i| (i % 97) as f32 / 97.0).collect();
        // Warm up (caches, page faults) for about a fifth of a run.
        let warm = Instant::now();
        while warm.elapsed().as_secs_f64() < args.seconds / 5.0 {
            encoder.embed(&x)?;
        }
        let mut runs = Vec::with_capacity(args.runs);
        for _ in 0..args.runs {
            // At least one inference per run, however short the run.
            let (start, mut n) = (Instant::now(), 0u32);
            loop {
                std::hint::black_box(encoder.embed(std::hint::black_box(&x))?);
                n += 1;
                if start.elapsed().as_secs_f64() >= args.seconds {
                    break;
                }
            }
            runs.push(start.elapsed().as_secs_f64() * 1e3 / f64::from(n));
        }
        runs.sort_by(f64::total_cmp);
        let (median, min, max) = (runs[runs.len() / 2], runs[0], runs[runs.len() - 1]);
        if args.json {
            let line = serde_json::json!({
                "model": name, "input": [c.angle_bins, c.range_bins], "descriptor_dim": c.descriptor_dim,
                "median_ms": median, "min_ms": min, "max_ms": max, "runs": args.runs,
            });
            println!("{line}");
        } else {
            println!(
                "tract {name} ({}×{} → {}): median {median:.3} ms (min {min:.3}, max {max:.3}) over {} runs",
                c.angle_bins, c.range_bins, c.descriptor_dim, args.runs
            );
        }
    }
    Ok(())
}

fn run_stitch(args: StitchBenchArgs) -> Result<()> {
    use mmplace::{HeatmapPlan, StitchOptions, Stitcher, panorama_encoder, panorama_input};
    use mmplace_sim::dataset::{Role, plan};
    use mmplace_sim::{FrontEndSpec, Sequence, TurntableUse};
    anyhow::ensure!(args.runs > 0 && args.frames >= 2, "--runs must be at least 1 and --frames at least 2");
    // Real-looking turntable frames: the simulator's radar on its sweeping turntable.
    let plan = plan("mini", 7)?;
    let sp = plan
        .sequences
        .iter()
        .find(|s| s.role == Role::Test && s.spec.turntable == TurntableUse::On)
        .ok_or_else(|| anyhow::anyhow!("the mini plan has no turntable sequence"))?;
    let seq = Sequence::new(&sp.spec, &plan.radar, FrontEndSpec::default(), plan.device_seed)?;
    let mut heatmap_plan = HeatmapPlan::new(&plan.radar, &plan.heatmap)?;
    let mut raw = mmplace::RawFrame::zeroed(seq.radar().layout());
    let n = args.frames.min(seq.frame_count());
    let mut heatmaps = Vec::with_capacity(n);
    for k in 0..n {
        seq.simulate_frame(k, &mut raw);
        let mut h = heatmap_plan.new_heatmap();
        heatmap_plan.compute(&raw, &mut h)?;
        heatmaps.push(h);
    }
    let options = StitchOptions::default();
    let mut panoramas = 0u64;
    let mut runs = Vec::with_capacity(args.runs);
    let mut last = None;
    for _ in 0..args.runs {
        let mut st = Stitcher::new(options.clone(), None)?;
        let start = Instant::now();
        for h in &heatmaps {
            if let Some(p) = std::hint::black_box(st.push(h, None)?) {
                last = Some(p.panorama);
            }
        }
        runs.push(start.elapsed().as_secs_f64() * 1e3 / n as f64);
        panoramas = st.counters().panoramas;
    }
    let (median, min, max) = spread(runs);
    // The encoder, per frame and per panorama, on the same thread.
    let (encoder, label) = load_encoder(args.model.as_deref())?;
    let c = encoder.contract();
    let frame_input = mmplace_model::prepare_input(&heatmaps[0], c.angle_bins, c.range_bins)?;
    let time = |f: &dyn Fn() -> Result<()>| -> Result<f64> {
        let mut t = Vec::new();
        for _ in 0..args.runs {
            let start = Instant::now();
            for _ in 0..10 {
                f()?;
            }
            t.push(start.elapsed().as_secs_f64() * 1e3 / 10.0);
        }
        Ok(spread(t).0)
    };
    let encoder_ms = time(&|| {
        std::hint::black_box(encoder.embed(&frame_input)?);
        Ok(())
    })?;
    let model = crate::pipeline::model_bytes(args.model.as_deref())?;
    let wide = panorama_encoder(&model, &options)?;
    let panorama_ms = match &last {
        Some(p) => {
            let x = panorama_input(p)?;
            Some(time(&|| {
                std::hint::black_box(wide.embed(&x)?);
                Ok(())
            })?)
        }
        None => None,
    };
    let frames_per_panorama = if panoramas > 0 { n as f64 / panoramas as f64 } else { f64::NAN };
    if args.json {
        let line = serde_json::json!({
            "frames": n, "panoramas": panoramas, "stitch_ms_per_frame": { "median": median, "min": min, "max": max },
            "encoder": label, "encoder_ms_per_frame": encoder_ms, "panorama_encoder_ms": panorama_ms,
            "stitch_share_of_encoder": median / encoder_ms, "runs": args.runs,
        });
        println!("{line}");
    } else {
        println!(
            "stitching (RP-HC, mean blend): median {median:.3} ms per frame (min {min:.3}, max {max:.3}) over {} runs of {n} frames, {panoramas} panoramas",
            args.runs
        );
        println!(
            "encoder {label}: {encoder_ms:.3} ms per frame ({}×{}); stitching is {:.1} % of it",
            c.angle_bins,
            c.range_bins,
            100.0 * median / encoder_ms
        );
        if let Some(p) = panorama_ms {
            println!(
                "panorama encoder ({}×{} → {}): {p:.3} ms per panorama, {:.3} ms per frame at {frames_per_panorama:.1} frames per panorama",
                options.panorama_rows,
                options.range_bins,
                wide.contract().descriptor_dim,
                p / frames_per_panorama
            );
        }
    }
    Ok(())
}
