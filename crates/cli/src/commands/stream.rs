//! `mmplace stream`: bytes on stdin (DCA1000 capture frames, or the TI demo's UART stream), one
//! JSON line per frame on stdout, the stream's counters as the last line. What a gateway runs
//! next to the radar (natively, or as the WASI module under wasmtime).

use std::io::{Read, Write};
use std::path::PathBuf;
use std::sync::OnceLock;
use std::time::Instant;

use anyhow::{Context, Result};
use clap::{Args, ValueEnum};
use mmplace::{Embedder, InputFormat, MapIndex, Pipeline, PipelineOptions, RadarConfig};

use crate::pipeline::load_encoder;
use crate::radar_input::RadarConfigInput;

/// What stdin carries.
#[derive(Debug, Clone, Copy, ValueEnum)]
pub enum StreamFormat {
    /// DCA1000 `adc_data.bin` frames, back to back.
    Capture,
    /// The TI out-of-box demo's UART data stream (TLV 4: the azimuth static heatmap).
    Uart,
}

/// Arguments of `mmplace stream`.
#[derive(Debug, Args)]
pub struct StreamArgs {
    /// What stdin carries.
    #[arg(long, value_enum, default_value = "capture")]
    format: StreamFormat,
    /// Radar configuration (`.cfg` or JSON) [default: the paper's AWR1642 configuration].
    #[arg(long = "radar-config", value_name = "FILE")]
    radar_config: Option<PathBuf>,
    /// Map to match against (without one, frames get descriptors only).
    #[arg(long)]
    map: Option<PathBuf>,
    /// Encoder (ONNX), the one the map was built with [default: the shipped model].
    #[arg(long)]
    model: Option<PathBuf>,
    /// Matches per frame.
    #[arg(long, default_value_t = 5)]
    top: usize,
    /// Also write each frame's descriptor (`"descriptor": [...]`), to match elsewhere.
    #[arg(long)]
    descriptor: bool,
}

/// Milliseconds since the first reading: the pipeline's stage clock.
fn now_ms() -> f64 {
    static START: OnceLock<Instant> = OnceLock::new();
    START.get_or_init(Instant::now).elapsed().as_secs_f64() * 1e3
}

/// Run `mmplace stream`.
pub fn run(args: StreamArgs) -> Result<()> {
    let config = match &args.radar_config {
        Some(path) => RadarConfigInput { path: path.clone(), iq: None, lanes: None }.load()?.0,
        None => RadarConfig::awr1642_paper(),
    };
    let (encoder, label) = load_encoder(args.model.as_deref())?;
    let input = match args.format {
        StreamFormat::Capture => InputFormat::Capture,
        StreamFormat::Uart => InputFormat::Uart,
    };
    let options = PipelineOptions { input, top_k: args.top, ..PipelineOptions::default() };
    let mut pipeline = Pipeline::new(config, options, Some(Embedder::new(encoder, &label)))?;
    if let Some(path) = &args.map {
        let bytes = std::fs::read(path).with_context(|| format!("cannot read map {}", path.display()))?;
        let map = MapIndex::from_bytes(&bytes).with_context(|| format!("{}", path.display()))?;
        pipeline.attach_map(map).with_context(|| format!("{}", path.display()))?;
    }
    pipeline.set_clock(Some(now_ms));

    let stdout = std::io::stdout();
    let mut out = stdout.lock();
    let with_descriptor = args.descriptor;
    let mut failed_frames = 0u64;
    // Set when stdout fails: that ends the stream, where a frame the chain refuses does not.
    let stdout_error = std::cell::Cell::new(None::<std::io::Error>);
    let mut emit = |f: mmplace::FrameOutput<'_>| -> Result<(), mmplace::Error> {
        let t = f.timings.unwrap_or_default();
        let mut line = serde_json::json!({
            "frame": f.index,
            "best": f.matches.first(),
            "top": f.matches,
            "latency_ms": { "heatmap": t.heatmap_ms, "encoder": t.encoder_ms, "match": t.match_ms,
                            "total": t.heatmap_ms + t.encoder_ms + t.match_ms },
        });
        if with_descriptor {
            line["descriptor"] = serde_json::json!(f.descriptor);
        }
        writeln!(out, "{line}").map_err(|e| {
            let message = format!("writing to stdout: {e}");
            stdout_error.set(Some(e));
            mmplace::Error::Io(message)
        })
    };
    let mut stdin = std::io::stdin().lock();
    let mut buf = vec![0u8; 64 * 1024];
    loop {
        let n = match stdin.read(&mut buf) {
            Ok(0) => break,
            Ok(n) => n,
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => continue,
            Err(e) => return Err(e).context("reading stdin"),
        };
        // A frame the chain cannot take (an all-zero heatmap, say) is reported and counted; the
        // stream goes on. A closed stdout (as `head` closes it) stops it.
        if let Err(e) = pipeline.push(&buf[..n], &mut emit) {
            if let Some(io) = stdout_error.take() {
                return Err(io).context("writing to stdout");
            }
            failed_frames += 1;
            eprintln!("mmplace stream: a frame was skipped: {e}");
        }
    }
    if let Err(e) = pipeline.finish(&mut emit) {
        if let Some(io) = stdout_error.take() {
            return Err(io).context("writing to stdout");
        }
        failed_frames += 1;
        eprintln!("mmplace stream: the last frame was skipped: {e}");
    }
    let counters = serde_json::json!({ "counters": pipeline.counters(), "failed_frames": failed_frames });
    writeln!(out, "{counters}").context("writing to stdout")?;
    Ok(())
}
