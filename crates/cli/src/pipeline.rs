//! The CLI's side of the pipeline: files in, progress bars drawn. The computing is the facade's
//! (`mmplace`): heatmaps of capture frames, model inputs, descriptors.

use std::fs::File;
use std::io::BufReader;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use clap::ValueEnum;
use indicatif::{ProgressBar, ProgressStyle};
use mmplace::{DEFAULT_MODEL_LABEL, Encoder, Event, Heatmap, HeatmapOptions, Pipeline, PipelineOptions, RadarConfig};
use mmplace_core::capture::SegmentedReader;
use mmplace_core::{CaptureReader, RawFrame};
use mmplace_dataset::{Sequence, read_heatmap};
use mmplace_model::prepare_input;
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

/// The facade's progress events drawn on `bar`.
pub fn draw(bar: &ProgressBar) -> impl FnMut(Event<'_>) + '_ {
    move |event| match event {
        Event::Started { total: Some(n), .. } => bar.set_length(n),
        Event::Started { .. } => {}
        Event::Advanced { items } => bar.inc(items),
        Event::Finished => bar.finish_and_clear(),
    }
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
    let mut capture = CaptureHeatmaps::open(cfg_path, bin_path)?;
    let all: Vec<usize>;
    let numbers = if numbers.is_empty() {
        all = (0..capture.frames()).collect();
        pb.set_length(all.len() as u64);
        &all[..]
    } else {
        numbers
    };
    let mut out = Vec::with_capacity(numbers.len());
    for &number in numbers {
        capture.with_heatmap(number, &mut |h| {
            out.push(prepare_input(h, angle_bins, range_bins)?);
            Ok(())
        })?;
        pb.inc(1);
    }
    Ok(out)
}

/// The heatmaps of a raw DCA1000 capture's frames, by frame number: the paper's heatmap of the
/// IF samples, one frame read at a time.
pub struct CaptureHeatmaps {
    pipeline: Pipeline,
    reader: CaptureReader<SegmentedReader<BufReader<File>>>,
    frame: RawFrame,
    bin_path: PathBuf,
    frames: usize,
}

impl CaptureHeatmaps {
    /// The capture `bin_path` of the radar configured by `cfg_path`.
    pub fn open(cfg_path: &Path, bin_path: &Path) -> Result<Self> {
        let (config, parsed) = RadarConfigInput { path: cfg_path.to_path_buf(), iq: None, lanes: None }.load()?;
        crate::radar_input::check_raw_capture(&config, parsed.as_ref(), cfg_path)?;
        let pipeline = heatmap_pipeline(&config, None)?;
        let capture = open_capture(&[bin_path.to_path_buf()])
            .context("generate the dataset with --raw for the capture pipeline")?;
        let (frames, _) = pipeline.plan().layout().frames_in(capture.len());
        let reader = CaptureReader::new(capture, &config)?;
        let frame = RawFrame::zeroed(reader.layout());
        Ok(CaptureHeatmaps { pipeline, reader, frame, bin_path: bin_path.to_path_buf(), frames: frames as usize })
    }

    /// Whole frames in the capture.
    pub fn frames(&self) -> usize {
        self.frames
    }

    /// Call `use_heatmap` with the heatmap of frame `number`.
    pub fn with_heatmap(&mut self, number: usize, use_heatmap: &mut dyn FnMut(&Heatmap) -> Result<()>) -> Result<()> {
        let path = self.bin_path.display();
        self.reader.seek_to_frame(number as u64).with_context(|| format!("{path}: frame {number}"))?;
        if !self.reader.read_frame(&mut self.frame)? {
            bail!("{path}: the capture ends before frame {number}");
        }
        let mut failed = None;
        self.pipeline.process(&self.frame, &mut |f| {
            use_heatmap(f.heatmap).map_err(|e| {
                let message = format!("{e:#}");
                failed = Some(e);
                mmplace::Error::Io(message)
            })
        })?;
        match failed {
            Some(e) => Err(e),
            None => Ok(()),
        }
    }
}

/// A pipeline that makes heatmaps only (the paper's options, fitted to `config`, unless given).
pub fn heatmap_pipeline(config: &RadarConfig, options: Option<HeatmapOptions>) -> Result<Pipeline> {
    let options = PipelineOptions { heatmap: options, ..PipelineOptions::default() };
    Ok(Pipeline::new(config.clone(), options, None)?)
}

/// Descriptors of `inputs`, `n × D`, on every core, with a progress bar.
pub fn embed_all(encoder: &Encoder, inputs: &[Vec<f32>], what: &str) -> Result<Vec<f32>> {
    let pb = bar(inputs.len(), what.to_string());
    Ok(mmplace::embed_all(encoder, inputs, &mut draw(&pb))?)
}

/// The input size an encoder takes.
pub fn input_size(encoder: &Encoder) -> (usize, usize) {
    let c = encoder.contract();
    (c.angle_bins, c.range_bins)
}

/// The encoder in `path`, or the shipped one; with the label maps record for it.
pub fn load_encoder(path: Option<&Path>) -> Result<(Encoder, String)> {
    match path {
        Some(path) => {
            let bytes = std::fs::read(path).with_context(|| format!("cannot read model {}", path.display()))?;
            let encoder = Encoder::from_onnx_bytes(&bytes).with_context(|| format!("model {}", path.display()))?;
            let label = path.file_name().map_or_else(|| path.display().to_string(), |n| n.to_string_lossy().into());
            Ok((encoder, label))
        }
        None => Ok((mmplace::default_model().context("the shipped model")?, DEFAULT_MODEL_LABEL.to_string())),
    }
}

/// The ONNX bytes of the model in `path`, or of the shipped one.
pub fn model_bytes(path: Option<&Path>) -> Result<Vec<u8>> {
    match path {
        Some(path) => std::fs::read(path).with_context(|| format!("cannot read model {}", path.display())),
        None => Ok(mmplace::DEFAULT_MODEL_ONNX.to_vec()),
    }
}
