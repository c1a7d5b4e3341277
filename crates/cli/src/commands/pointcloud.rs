//! `mmplace pointcloud`: the 2-D point clouds of a raw capture, as the point-cloud baselines
//! see them — CA-CFAR detections, optionally accumulated over consecutive frames with the
//! odometry — written as CSV or `.npy` with a top-down picture.

use std::io::Write;
use std::path::PathBuf;

use anyhow::{Context, Result, bail};
use clap::Args;
use mmplace_core::Pose;
use mmplace_core::pointcloud::Point;
use mmplace_dataset::parse_odometry;
use mmplace_viz::{Scatter, top_down_png};

use crate::clouds::{PointCloudArgs, accumulated, capture_clouds, capture_config};
use crate::commands::heatmap::FrameRange;
use crate::output::{write_atomic, write_bytes, write_npy_f32};

/// Arguments of `mmplace pointcloud`.
#[derive(Debug, Args)]
pub struct PointCloudCommandArgs {
    /// DCA1000 raw capture (`.bin`). Repeat for a capture split into several files, in order.
    #[arg(long, value_name = "FILE", required = true)]
    capture: Vec<PathBuf>,
    /// Radar configuration: a TI mmWave CLI `.cfg` file, or the JSON form.
    #[arg(long = "radar-config", value_name = "FILE")]
    radar_config: PathBuf,
    /// Odometry (`radar_odometry.txt`: name t x y yaw_deg per frame) to accumulate consecutive
    /// frames; without it every frame's cloud is its own.
    #[arg(long, value_name = "FILE")]
    poses: Option<PathBuf>,
    #[command(flatten)]
    cloud: PointCloudArgs,
    /// Frames: `A..B` (B excluded), `A..=B`, `A..`, `..B` or a single index [default: all].
    #[arg(long, value_name = "A..B")]
    frames: Option<String>,
    /// Output file: `.csv` (frame, x_m, y_m, velocity_m_per_s, snr per point) or `.npy`
    /// (float32 [points, 5], the same columns); a top-down `.png` of one frame goes beside it.
    #[arg(long, value_name = "FILE")]
    out: PathBuf,
    /// The frame drawn in the picture [default: the middle one selected].
    #[arg(long)]
    picture_frame: Option<usize>,
}

/// Run `mmplace pointcloud`.
pub fn run(args: PointCloudCommandArgs) -> Result<()> {
    let ext = args.out.extension().map(|e| e.to_string_lossy().to_ascii_lowercase()).unwrap_or_default();
    if ext != "csv" && ext != "npy" {
        bail!("--out {} must end in .csv or .npy", args.out.display());
    }
    let depth = args.cloud.frames()?;
    let config = capture_config(&args.radar_config)?;
    let options = args.cloud.options();
    let layout = mmplace_core::FrameLayout::new(&config)?;
    let total = crate::radar_input::open_capture(&args.capture)?.len();
    let (in_capture, leftover) = layout.frames_in(total);
    if leftover != 0 {
        eprintln!("warning: the capture ends with {leftover} bytes of a partial frame, not read");
    }
    let range = match &args.frames {
        Some(text) => FrameRange::parse(text)?,
        None => FrameRange { start: 0, end: None },
    };
    let end = range.end.unwrap_or(in_capture).min(in_capture);
    if range.start >= end {
        bail!("no frame selected: the capture has {in_capture} frames");
    }
    let poses = match &args.poses {
        Some(path) => {
            let text = std::fs::read_to_string(path).with_context(|| format!("cannot read {}", path.display()))?;
            Some(parse_odometry(&text).with_context(|| format!("in {}", path.display()))?)
        }
        None => {
            if depth > 1 {
                eprintln!("note: no --poses: each frame's cloud is its own (no accumulation)");
            }
            None
        }
    };
    // The frames before the first selected one feed its accumulation.
    let depth = if poses.is_some() { depth } else { 1 };
    let first = (range.start as usize).saturating_sub(depth - 1) as u64;
    let mut numbers: Vec<usize> = (first..end).map(|n| n as usize).collect();
    if let Some(p) = &poses {
        let missing: Vec<usize> = numbers.iter().copied().filter(|n| !p.contains_key(n)).collect();
        if let Some(&n) = missing.iter().find(|&&n| n as u64 >= range.start) {
            bail!("frame {n} has no line in the odometry ({} selected frames have none)", missing.len());
        }
        numbers.retain(|n| p.contains_key(n));
    }
    let clouds = capture_clouds(&config, &args.capture, &numbers, &options, "point clouds")?;
    let pose_of = |n: usize| poses.as_ref().and_then(|p| p.get(&n).copied()).unwrap_or(Pose::new(0.0, 0.0, 0.0));
    let frames: Vec<(usize, Pose, &[Point])> =
        numbers.iter().zip(&clouds.points).map(|(&n, p)| (n, pose_of(n), &p[..])).collect();
    let selected: Vec<usize> = (0..frames.len()).filter(|&i| frames[i].0 as u64 >= range.start).collect();
    let out_clouds: Vec<(usize, Vec<Point>)> =
        selected.iter().map(|&i| (frames[i].0, accumulated(&frames, i, depth))).collect();

    let rows: usize = out_clouds.iter().map(|c| c.1.len()).sum();
    if ext == "csv" {
        write_atomic(&args.out, |w: &mut dyn Write| {
            writeln!(w, "frame,x_m,y_m,velocity_m_per_s,snr")?;
            for (n, pts) in &out_clouds {
                for p in pts {
                    writeln!(w, "{n},{},{},{},{}", p.x_m, p.y_m, p.velocity_m_per_s, p.snr)?;
                }
            }
            Ok(())
        })?;
    } else {
        let values: Vec<f32> = out_clouds
            .iter()
            .flat_map(|(n, pts)| pts.iter().flat_map(move |p| [*n as f32, p.x_m, p.y_m, p.velocity_m_per_s, p.snr]))
            .collect();
        write_npy_f32(&args.out, &[rows as u64, 5], &values)?;
    }

    // The picture: one frame's own points and its accumulated cloud, radar at the origin.
    let pick = args.picture_frame.unwrap_or(out_clouds[out_clouds.len() / 2].0);
    let Some(k) = selected.iter().position(|&i| frames[i].0 == pick) else {
        bail!("--picture-frame {pick} is not among the selected frames");
    };
    let own: Vec<(f64, f64)> = frames[selected[k]].2.iter().map(|p| (f64::from(p.x_m), f64::from(p.y_m))).collect();
    let acc: Vec<(f64, f64)> = out_clouds[k].1.iter().map(|p| (f64::from(p.x_m), f64::from(p.y_m))).collect();
    let acc_label = format!("{depth} frames accumulated");
    let png = top_down_png(
        &format!("frame {pick}: {} points ({} accumulated), x forward, y left, m", own.len(), acc.len()),
        &[
            Scatter { points: &acc, colour: (150, 150, 150), radius_px: 2, label: &acc_label },
            Scatter { points: &own, colour: (214, 39, 40), radius_px: 3, label: "this frame" },
            Scatter { points: &[(0.0, 0.0)], colour: (31, 119, 180), radius_px: 5, label: "radar" },
        ],
        &[],
        900,
        900,
    )?;
    let png_path = args.out.with_extension("png");
    write_bytes(&png_path, &png)?;
    let per_frame = rows as f64 / out_clouds.len() as f64;
    let mut ms = clouds.ms_per_frame.clone();
    ms.sort_by(f64::total_cmp);
    eprintln!(
        "{} frames, {rows} points ({per_frame:.1} per cloud; {:.1} per frame before accumulation), {:.2} ms per frame (median, on every core); wrote {} and {}",
        out_clouds.len(),
        clouds.points.iter().map(Vec::len).sum::<usize>() as f64 / clouds.points.len() as f64,
        ms[ms.len() / 2],
        args.out.display(),
        png_path.display()
    );
    Ok(())
}
