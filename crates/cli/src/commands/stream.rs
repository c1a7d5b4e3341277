//! `mmplace stream`: bytes on stdin (DCA1000 capture frames, or the TI demo's UART stream), one
//! JSON line per frame on stdout, the stream's counters as the last line. What a gateway runs
//! next to the radar (natively, or as the WASI module under wasmtime).

use std::collections::VecDeque;
use std::io::{Read, Write};
use std::path::PathBuf;
use std::sync::OnceLock;
use std::time::Instant;

use anyhow::{Context, Result};
use clap::{Args, ValueEnum};
use mmplace::{Embedder, InputFormat, MapIndex, Pipeline, PipelineOptions, RadarConfig};

use crate::pipeline::{load_encoder, model_bytes};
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
    /// Stitch the frames of each turntable rotation cycle into a panorama (RP-HC): a
    /// `{"panorama": …}` line per completed cycle, with its descriptor (the encoder over the
    /// panorama's rows) under `--descriptor`.
    #[arg(long)]
    stitch: bool,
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

    let mut stitching = match args.stitch {
        true => {
            let options = mmplace::StitchOptions::default();
            let encoder = mmplace::panorama_encoder(&model_bytes(args.model.as_deref())?, &options)?;
            Some(Stitching { stitcher: mmplace::Stitcher::new(options, Some(encoder))?, recent: VecDeque::new() })
        }
        false => None,
    };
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
        let mut write = |line: &serde_json::Value| {
            writeln!(out, "{line}").map_err(|e| {
                let message = format!("writing to stdout: {e}");
                stdout_error.set(Some(e));
                mmplace::Error::Io(message)
            })
        };
        write(&line)?;
        if let Some(s) = stitching.as_mut() {
            // A frame the stitcher refuses is said so and left out of the panoramas; the frame
            // itself was delivered above.
            match s.push(f.index, f.heatmap) {
                Ok(Some(place)) => write(&s.line(&place, with_descriptor))?,
                Ok(None) => {}
                Err(e) => eprintln!("mmplace stream: frame {} left out of stitching: {e}", f.index),
            }
        }
        Ok(())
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
    let mut counters = serde_json::json!({ "counters": pipeline.counters(), "failed_frames": failed_frames });
    if let Some(s) = stitching.as_mut() {
        // The cycle under way when the stream ended, if it spans enough.
        if let Some(place) = s.stitcher.finish()? {
            writeln!(out, "{}", s.line(&place, with_descriptor)).context("writing to stdout")?;
        }
        counters["stitch"] = serde_json::to_value(s.stitcher.counters())?;
    }
    writeln!(out, "{counters}").context("writing to stdout")?;
    Ok(())
}

/// The stream's stitcher and the frame numbers of its recent pushes (a cycle's steps count
/// frames pushed; the stream's own numbers may jump where the radar dropped frames).
struct Stitching {
    stitcher: mmplace::Stitcher,
    recent: VecDeque<u64>,
}

impl Stitching {
    fn push(
        &mut self,
        frame: u64,
        heatmap: &mmplace::Heatmap,
    ) -> Result<Option<mmplace::StitchedPlace>, mmplace::Error> {
        let keep = self.stitcher.options().max_cycle_frames + 2;
        self.recent.push_back(frame);
        if self.recent.len() > keep {
            self.recent.pop_front();
        }
        match self.stitcher.push(heatmap, None) {
            Ok(place) => Ok(place),
            Err(e) => {
                // The frame itself was delivered; one the stitcher refuses is dropped from it.
                self.recent.pop_back();
                Err(e)
            }
        }
    }

    /// The stream's number of the frame pushed as the stitcher's `count`-th.
    fn frame_number(&self, count: u64) -> Option<u64> {
        let pushed = self.stitcher.counters().frames;
        let back = pushed.checked_sub(count + 1)? as usize;
        self.recent.len().checked_sub(back + 1).and_then(|i| self.recent.get(i)).copied()
    }

    fn line(&self, place: &mmplace::StitchedPlace, with_descriptor: bool) -> serde_json::Value {
        let p = &place.panorama;
        let frames: Vec<Option<u64>> = p.steps.iter().map(|s| self.frame_number(s.frame)).collect();
        let mut line = serde_json::json!({
            "panorama": {
                "frames": frames,
                "span_deg": p.span_deg(),
                "direction": p.direction,
                "azimuths_deg": p.azimuths_deg,
                "method": p.method,
                "blend": p.blend,
                "fallbacks": p.steps.iter().filter(|s| s.fallback.is_some()).count(),
            }
        });
        if with_descriptor {
            line["descriptor"] = serde_json::json!(place.descriptor);
        }
        line
    }
}
