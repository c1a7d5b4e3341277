//! From a sequence's frames to descriptors: heatmaps read from `.npy` files, or computed from
//! the raw IF capture (`raw_data/adc_data.bin` + `raw_data/radar.cfg`) — the full pipeline.

use std::path::Path;

use anyhow::{Context, Result, bail};
use clap::ValueEnum;
use indicatif::{ProgressBar, ProgressStyle};
use mmplace_core::{CaptureReader, HeatmapOptions, HeatmapPlan, RawFrame};
use mmplace_dataset::{Sequence, read_heatmap};
use mmplace_model::{Encoder, prepare_input};
use rayon::prelude::*;

use crate::radar_input::{RadarConfigInput, open_capture};

/// Where heatmaps come from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Source {
    /// `sequenceN/heatmap/*.npy`.
    Heatmaps,
    /// The raw DCA1000 capture in `raw_data/` (IF samples → heatmap → descriptor).
    Captures,
}

/// A progress bar in the project's style.
pub fn bar(total: usize, prefix: impl Into<String>) -> ProgressBar {
    let style = ProgressStyle::with_template("{prefix:>24} [{bar:30}] {pos}/{len} {msg} ({eta})")
        .unwrap_or_else(|_| ProgressStyle::default_bar())
        .progress_chars("=> ");
    ProgressBar::new(total as u64).with_style(style).with_prefix(prefix.into())
}

/// Model inputs (`angle_bins × range_bins`) of `frames` (indices into `seq.frames`).
pub fn model_inputs(
    seq: &Sequence,
    frames: &[usize],
    (angle_bins, range_bins): (usize, usize),
    source: Source,
) -> Result<Vec<Vec<f32>>> {
    let pb = bar(frames.len(), format!("{} heatmaps", seq.name));
    let out = match source {
        Source::Heatmaps => frames
            .par_iter()
            .map(|&i| {
                let path = &seq.frames[i].heatmap;
                let h = read_heatmap(path)?;
                let x = prepare_input(&h, angle_bins, range_bins).with_context(|| path.display().to_string())?;
                pb.inc(1);
                Ok(x)
            })
            .collect::<Result<Vec<_>>>()?,
        Source::Captures => {
            let raw = seq.dir.join("raw_data");
            let numbers: Vec<usize> = frames.iter().map(|&i| seq.frames[i].index).collect();
            from_capture(&raw.join("radar.cfg"), &raw.join("adc_data.bin"), &numbers, angle_bins, range_bins, &pb)?
        }
    };
    pb.finish_and_clear();
    Ok(out)
}

/// Model inputs of the capture frames `numbers` (all frames when empty), computed from the
/// IF samples with the paper's heatmap.
pub fn from_capture(
    cfg_path: &Path,
    bin_path: &Path,
    numbers: &[usize],
    angle_bins: usize,
    range_bins: usize,
    pb: &ProgressBar,
) -> Result<Vec<Vec<f32>>> {
    let config = RadarConfigInput { path: cfg_path.to_path_buf(), iq: None, lanes: None }.load()?.0;
    let options = HeatmapOptions::default();
    let mut plan = HeatmapPlan::new(&config, &options)?;
    let capture =
        open_capture(&[bin_path.to_path_buf()]).context("generate the dataset with --raw for the capture pipeline")?;
    let (full, _) = plan.layout().frames_in(capture.len());
    let mut reader = CaptureReader::new(capture, &config)?;
    let mut frame = RawFrame::zeroed(reader.layout());
    let mut heatmap = plan.new_heatmap();
    let all: Vec<usize>;
    let numbers = if numbers.is_empty() {
        all = (0..full as usize).collect();
        pb.set_length(all.len() as u64);
        &all[..]
    } else {
        numbers
    };
    let mut out = Vec::with_capacity(numbers.len());
    for &number in numbers {
        reader.seek_to_frame(number as u64).with_context(|| format!("{}: frame {number}", bin_path.display()))?;
        if !reader.read_frame(&mut frame)? {
            bail!("{}: the capture ends before frame {number}", bin_path.display());
        }
        plan.compute(&frame, &mut heatmap)?;
        out.push(prepare_input(&heatmap, angle_bins, range_bins).with_context(|| format!("frame {number}"))?);
        pb.inc(1);
    }
    Ok(out)
}

/// Descriptors of `inputs`, `n × D`, in parallel batches.
pub fn embed_all(encoder: &Encoder, inputs: &[Vec<f32>], what: &str) -> Result<Vec<f32>> {
    let pb = bar(inputs.len(), what.to_string());
    let parts: Vec<Vec<f32>> = inputs
        .par_chunks(16)
        .map(|chunk| {
            let flat = chunk.concat();
            let d = encoder.embed_batch(&flat, chunk.len())?;
            pb.inc(chunk.len() as u64);
            Ok(d)
        })
        .collect::<Result<_>>()?;
    pb.finish_and_clear();
    Ok(parts.concat())
}

/// The input size an encoder takes.
pub fn input_size(encoder: &Encoder) -> (usize, usize) {
    let c = encoder.contract();
    (c.angle_bins, c.range_bins)
}

/// Read an ONNX encoder.
pub fn load_encoder(path: &Path) -> Result<Encoder> {
    let bytes = std::fs::read(path).with_context(|| format!("cannot read model {}", path.display()))?;
    Encoder::from_onnx_bytes(&bytes).with_context(|| format!("model {}", path.display()))
}
