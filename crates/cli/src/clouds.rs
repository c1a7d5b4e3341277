//! Point clouds of raw captures for the CLI: read frames, detect points on every core, and
//! accumulate consecutive frames with the odometry. The computing is `mmplace-core`'s
//! (`pointcloud`); files, threads and progress bars are here.

use std::path::Path;
use std::time::Instant;

use anyhow::{Context, Result, bail};
use clap::{Args, ValueEnum};
use mmplace_core::pointcloud::{AngleEstimator, Detection, Point, PointCloudOptions, PointCloudPlan, accumulate};
use mmplace_core::{CaptureReader, Pose, RadarConfig, RawFrame};
use mmplace_dataset::Sequence;
use rayon::prelude::*;
use serde::Serialize;

use mmplace_baselines::pc_image::PcImageGrid;

use crate::pipeline::bar;
use crate::radar_input::{RadarConfigInput, check_raw_capture, open_capture};

/// Detection maps on the command line.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum DetectionArg {
    /// CA-CFAR on the zero-Doppler range–azimuth map (resolves several objects at one range).
    RangeAzimuth,
    /// OpenRadar's: CA-CFAR on the range–Doppler map, then each detection's angle.
    RangeDoppler,
}

/// Angle estimators of the range–Doppler path.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum AngleArg {
    /// Zero-padded FFT peak.
    Fft,
    /// Bartlett spectrum peak (1° grid).
    Bartlett,
    /// Capon (MVDR) spectrum peak, loops as snapshots.
    Capon,
}

/// How point clouds are made: what `mmplace pointcloud` and the point-cloud methods of
/// `mmplace eval` share.
#[derive(Debug, Clone, Args)]
pub struct PointCloudArgs {
    /// Detection map of the point clouds.
    #[arg(long, value_enum, default_value_t = DetectionArg::RangeAzimuth)]
    pub detection: DetectionArg,
    /// Angle estimator of `--detection range-doppler`.
    #[arg(long, value_enum, default_value_t = AngleArg::Fft)]
    pub angle_estimator: AngleArg,
    /// Remove the mean over the loops before the Doppler FFT (OpenRadar's clutter removal; it
    /// removes static objects).
    #[arg(long)]
    pub clutter_removal: bool,
    /// Consecutive frames moved by the odometry into one cloud (the paper's 5).
    #[arg(long, default_value_t = 5)]
    pub accumulate: usize,
    /// Farthest detection range, m [default: every usable range bin].
    #[arg(long)]
    pub max_range_m: Option<f64>,
}

impl Default for PointCloudArgs {
    fn default() -> Self {
        PointCloudArgs {
            detection: DetectionArg::RangeAzimuth,
            angle_estimator: AngleArg::Fft,
            clutter_removal: false,
            accumulate: 5,
            max_range_m: None,
        }
    }
}

impl PointCloudArgs {
    /// The core's options.
    pub fn options(&self) -> PointCloudOptions {
        PointCloudOptions {
            detection: match self.detection {
                DetectionArg::RangeAzimuth => Detection::RangeAzimuth,
                DetectionArg::RangeDoppler => Detection::RangeDoppler,
            },
            angle_estimator: match self.angle_estimator {
                AngleArg::Fft => AngleEstimator::Fft,
                AngleArg::Bartlett => AngleEstimator::Bartlett,
                AngleArg::Capon => AngleEstimator::Capon,
            },
            clutter_removal: self.clutter_removal,
            max_range_m: self.max_range_m,
            ..PointCloudOptions::default()
        }
    }

    /// The accumulation depth, checked.
    pub fn frames(&self) -> Result<usize> {
        if self.accumulate == 0 || self.accumulate > 100 {
            bail!("--accumulate {}: give 1 to 100 frames", self.accumulate);
        }
        Ok(self.accumulate)
    }
}

/// Every frame's own points, in the order asked for, with what they took.
#[derive(Debug, Clone)]
pub struct Clouds {
    /// Points per frame.
    pub points: Vec<Vec<Point>>,
    /// Farthest range searched, m.
    pub max_range_m: f64,
    /// Metres per range bin (the heatmap's own spacing).
    pub range_spacing_m: f64,
    /// Per-frame detection time, ms (frames computed on every core at once).
    pub ms_per_frame: Vec<f64>,
}

/// The points of frames `numbers` of the capture `bin_path` made with `config`.
pub fn capture_clouds(
    config: &RadarConfig,
    bin_paths: &[std::path::PathBuf],
    numbers: &[usize],
    options: &PointCloudOptions,
    what: &str,
) -> Result<Clouds> {
    let plan = PointCloudPlan::new(config, options)?;
    let max_range_m = plan.max_range_m();
    let range_spacing_m = config.range_bin_spacing_m(plan.range_fft_size());
    drop(plan);
    let capture = open_capture(bin_paths)?;
    let mut reader = CaptureReader::new(capture, config)?;
    let layout = reader.layout().clone();
    let pb = bar(numbers.len(), what.to_string());
    let (mut points, mut ms_per_frame) = (Vec::with_capacity(numbers.len()), Vec::with_capacity(numbers.len()));
    // Read a block of frames in order, then detect on every core.
    for block in numbers.chunks(256) {
        let mut frames = Vec::with_capacity(block.len());
        for &number in block {
            let mut frame = RawFrame::zeroed(&layout);
            let name = bin_paths.first().map(|p| p.display().to_string()).unwrap_or_default();
            reader.seek_to_frame(number as u64).with_context(|| format!("{name}: frame {number}"))?;
            if !reader.read_frame(&mut frame)? {
                bail!("{name}: the capture ends before frame {number}");
            }
            frames.push(frame);
        }
        let done = frames
            .par_iter()
            .map_init(
                || PointCloudPlan::new(config, options),
                |plan, frame| -> Result<(Vec<Point>, f64)> {
                    let plan = plan.as_mut().map_err(|e| anyhow::anyhow!("{e}"))?;
                    let mut out = Vec::new();
                    let t = Instant::now();
                    plan.compute(frame, &mut out).with_context(|| format!("frame {}", frame.index))?;
                    pb.inc(1);
                    Ok((out, t.elapsed().as_secs_f64() * 1e3))
                },
            )
            .collect::<Result<Vec<_>>>()?;
        for (p, ms) in done {
            points.push(p);
            ms_per_frame.push(ms);
        }
    }
    pb.finish_and_clear();
    Ok(Clouds { points, max_range_m, range_spacing_m, ms_per_frame })
}

/// The radar configuration of a raw capture, checked for decoding.
pub fn capture_config(cfg_path: &Path) -> Result<RadarConfig> {
    let (config, parsed) = RadarConfigInput { path: cfg_path.to_path_buf(), iq: None, lanes: None }.load()?;
    check_raw_capture(&config, parsed.as_ref(), cfg_path)?;
    Ok(config)
}

/// The points of every frame of a dataset sequence, from its raw capture (`raw_data/`), in the
/// order of `seq.frames`.
pub fn sequence_clouds(seq: &Sequence, options: &PointCloudOptions) -> Result<Clouds> {
    let raw = seq.dir.join("raw_data");
    let bin = raw.join("adc_data.bin");
    if !bin.exists() {
        bail!(
            "{}: the point-cloud methods need the raw IF capture {} (make the dataset with `mmplace dataset --raw`)",
            seq.name,
            bin.display()
        );
    }
    let config = capture_config(&raw.join("radar.cfg"))?;
    let numbers: Vec<usize> = seq.frames.iter().map(|f| f.index).collect();
    capture_clouds(&config, &[bin], &numbers, options, &format!("{} point clouds", seq.name))
}

/// The cloud of entry `at` of `frames` (frame number, radar pose, points) with the up to
/// `depth − 1` entries before it whose frame numbers are within `depth − 1` of its own, moved
/// into its coordinates.
/// Entries with a number not below the frame's own (out of order) do not count, but the frame.
pub fn accumulated(frames: &[(usize, Pose, &[Point])], at: usize, depth: usize) -> Vec<Point> {
    let (number, pose, _) = frames[at];
    let first = at.saturating_sub(depth.saturating_sub(1));
    let mut out = Vec::new();
    let within = |k: usize, n: usize| first + k == at || number.checked_sub(n).is_some_and(|d| d > 0 && d < depth);
    accumulate(
        frames[first..=at].iter().enumerate().filter(|(k, f)| within(*k, f.0)).map(|(_, f)| (f.1, f.2)),
        pose,
        &mut out,
    );
    out
}

/// Every frame of `seq`'s accumulated cloud (by position in `seq.frames`).
pub fn sequence_accumulated(seq: &Sequence, clouds: &Clouds, depth: usize) -> Vec<Vec<Point>> {
    let frames: Vec<(usize, Pose, &[Point])> =
        seq.frames.iter().zip(&clouds.points).map(|(f, p)| (f.index, f.pose, &p[..])).collect();
    (0..frames.len()).into_par_iter().map(|i| accumulated(&frames, i, depth)).collect()
}

/// A sequence's accumulated clouds, made once, and what its frames look like to the methods.
#[derive(Debug, Clone)]
pub struct SequencePoints {
    /// Accumulated cloud per entry of `seq.frames`.
    pub accumulated: Vec<Vec<Point>>,
    /// The frames' own clouds, as computed.
    pub clouds: Clouds,
}

impl SequencePoints {
    /// Detect and accumulate every frame of `seq`.
    pub fn of_sequence(seq: &Sequence, args: &PointCloudArgs) -> Result<Self> {
        let clouds = sequence_clouds(seq, &args.options())?;
        let accumulated = sequence_accumulated(seq, &clouds, args.frames()?);
        Ok(SequencePoints { accumulated, clouds })
    }

    /// The point-cloud images of entries `ids`, `angle_bins × range_bins` on the heatmap's grid
    /// (what the encoder reads from a heatmap).
    pub fn images(&self, ids: &[usize], (angle_bins, range_bins): (usize, usize)) -> Result<Vec<Vec<f32>>> {
        let grid = PcImageGrid { angle_bins, range_bins, range_spacing_m: self.clouds.range_spacing_m };
        ids.par_iter()
            .map(|&i| {
                let mut out = Vec::new();
                grid.render(&self.accumulated[i], &mut out)?;
                Ok(out)
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::accumulated;
    use mmplace_core::Pose;
    use mmplace_core::pointcloud::Point;

    #[test]
    fn accumulation_takes_the_frames_within_depth_and_skips_gaps() {
        let p = |x: f32| [Point { x_m: x, y_m: 0.0, velocity_m_per_s: 0.0, snr: 1.0 }];
        let clouds = [p(1.0), p(2.0), p(3.0), p(4.0)];
        let still = Pose::new(0.0, 0.0, 0.0);
        // Frame numbers 10, 11, 14, 15: with depth 3, frame 15 takes 14 and 15 (11 is 4 before).
        let frames: Vec<(usize, Pose, &[Point])> =
            [10, 11, 14, 15].iter().zip(&clouds).map(|(&n, c)| (n, still, &c[..])).collect();
        let xs = |at: usize| accumulated(&frames, at, 3).iter().map(|q| q.x_m).collect::<Vec<_>>();
        assert_eq!(xs(3), vec![3.0, 4.0]);
        assert_eq!(xs(1), vec![1.0, 2.0]);
        assert_eq!(xs(0), vec![1.0]);
        // Depth 1: every frame alone.
        assert_eq!(accumulated(&frames, 2, 1).len(), 1);
    }
}
