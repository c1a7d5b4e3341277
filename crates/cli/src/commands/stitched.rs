//! `mmplace eval --stitch none,fixed,relative`: the paper's `table_compare_hc` on the
//! turntable sequences. Single frames (none), fixed-step (FS-HC) and relative-pose (RP-HC)
//! panoramas, each on all the sweeping data, on queries 10–40° rotated from the map pass and
//! on queries 1–3 m beside it; and the error of the estimated rotation between neighbouring
//! frames against the simulator's truth. A panorama is one place: the pose of its cycle's
//! middle frame. Files and pictures here; stitching and evaluation are the facade's.

use std::path::Path;

use anyhow::{Context, Result, bail};
use clap::ValueEnum;
use mmplace::{
    Blend, EvalInput, Heatmap, IndexKind, Panorama, Place, Pose, StitchMethod, StitchOptions, Stitcher, evaluate,
    panorama_encoder, panorama_input,
};
use mmplace_dataset::{Sequence, read_heatmap};
use mmplace_eval::Report;
use mmplace_model::Encoder;
use mmplace_model::pooled::{PooledDescriptor, PooledScale};
use mmplace_viz::{ColourScale, HeatmapImage, heatmap_grid_png};
use serde::Serialize;

use crate::commands::eval::{Describer, EvalSettings, MethodArg};
use crate::output::write_bytes;
use crate::pipeline::{CaptureHeatmaps, Source, bar, model_bytes, model_inputs};
use crate::radar_input::RadarConfigInput;

/// How turntable frames are matched.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum StitchArg {
    /// Frame by frame, as without a turntable.
    None,
    /// FS-HC: each cycle's frames one nominal step (15°) apart.
    Fixed,
    /// RP-HC: each cycle's frames at their estimated rotations.
    Relative,
}

impl StitchArg {
    fn method(self) -> Option<StitchMethod> {
        match self {
            StitchArg::None => None,
            StitchArg::Fixed => Some(StitchMethod::Fixed),
            StitchArg::Relative => Some(StitchMethod::Relative),
        }
    }
    fn label(self) -> &'static str {
        match self {
            StitchArg::None => "none (single frames)",
            StitchArg::Fixed => "FS-HC (fixed step)",
            StitchArg::Relative => "RP-HC (relative pose)",
        }
    }
}

/// How overlapping frames are combined.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum BlendArg {
    /// The strongest return.
    Max,
    /// The mean of the frames that see a cell.
    Mean,
}

impl From<BlendArg> for Blend {
    fn from(b: BlendArg) -> Self {
        match b {
            BlendArg::Max => Blend::Max,
            BlendArg::Mean => Blend::Mean,
        }
    }
}

/// What describes a panorama: the encoder over the panorama's rows, or the same no-learning
/// pooling as for frames (2 × 8 blocks: 7.5° × 0.39 m); and the azimuth shifts a query
/// panorama is also described at (rotation search), each map entry ranking by its nearest.
#[derive(Debug)]
pub struct PanoramaDescriber {
    kind: PanoramaKind,
    /// Row shifts of each query panorama (`[0]`: no search).
    query_shifts: Vec<isize>,
}

#[derive(Debug)]
enum PanoramaKind {
    Encoder(Encoder),
    Pooled(PooledDescriptor),
}

impl PanoramaDescriber {
    /// The describer for `method` (`model` for the encoder); queries also shifted by up to
    /// ±`search_deg` of azimuth in steps of two panorama rows.
    pub fn load(method: MethodArg, model: Option<&Path>, options: &StitchOptions, search_deg: f64) -> Result<Self> {
        let pooled = |scale| {
            PanoramaKind::Pooled(PooledDescriptor {
                scale,
                angle_bins: options.panorama_rows,
                range_bins: options.range_bins,
                angle_pool: 2,
                range_pool: 8,
            })
        };
        let kind = match method {
            MethodArg::Encoder => PanoramaKind::Encoder(panorama_encoder(&model_bytes(model)?, options)?),
            MethodArg::PooledLog => pooled(PooledScale::LogOverMedian),
            MethodArg::PooledLogMean => pooled(PooledScale::LogOverMean),
            MethodArg::PooledLinear => pooled(PooledScale::Linear),
            MethodArg::Scancontext | MethodArg::M2dp | MethodArg::PcImage => {
                bail!(
                    "--stitch stitches heatmaps: the point-cloud methods have no panorama (use --method encoder or a pooled one)"
                )
            }
        };
        if !(search_deg.is_finite() && (0.0..=180.0).contains(&search_deg)) {
            bail!("--rotation-search {search_deg}: give degrees from 0 to 180");
        }
        let step = 2isize;
        let row_deg = 360.0 / options.panorama_rows as f64;
        let max = (search_deg / (row_deg * step as f64)).floor() as isize;
        let query_shifts = (-max..=max).map(|k| k * step).collect();
        Ok(PanoramaDescriber { kind, query_shifts })
    }

    fn dim(&self) -> usize {
        match &self.kind {
            PanoramaKind::Encoder(e) => e.contract().descriptor_dim,
            PanoramaKind::Pooled(p) => p.dim(),
        }
    }

    /// Descriptors per query panorama.
    fn variants(&self) -> usize {
        self.query_shifts.len()
    }

    fn describe_values(&self, x: &[f32]) -> Result<Vec<f32>> {
        Ok(match &self.kind {
            PanoramaKind::Encoder(e) => e.embed(x)?,
            PanoramaKind::Pooled(p) => p.describe(x)?,
        })
    }

    /// A map panorama's descriptor.
    fn describe(&self, panorama: &Panorama) -> Result<Vec<f32>> {
        self.describe_values(&panorama_input(panorama)?)
    }

    /// A query panorama's descriptors, one per shift, end to end. The panorama spans 360°, so
    /// a shift of azimuth is a circular shift of its rows.
    fn describe_query(&self, panorama: &Panorama) -> Result<Vec<f32>> {
        let x = panorama_input(panorama)?;
        let (rows, r) = (panorama.rows, panorama.range_bins);
        let mut out = Vec::with_capacity(self.variants() * self.dim());
        for &k in &self.query_shifts {
            let shift = k.rem_euclid(rows as isize) as usize;
            let mut rolled = x.clone();
            rolled.rotate_right(shift * r);
            out.extend(self.describe_values(&rolled)?);
        }
        Ok(out)
    }
}

/// Recall and F1 on the paper's three subsets of the queries.
#[derive(Debug, Serialize)]
pub struct Subsets {
    /// Every query.
    pub all: Option<Report>,
    /// Queries 10–40° rotated from the map pass.
    pub rotation_10_40: Option<Report>,
    /// Queries 1–3 m beside the map pass.
    pub lateral_1_3: Option<Report>,
}

/// How well the rotations between neighbouring frames were estimated.
#[derive(Debug, Clone, Serialize)]
pub struct OffsetError {
    /// Steps compared.
    pub steps: usize,
    /// Mean |placed − true| rotation between neighbouring frames, degrees (the estimate for
    /// RP-HC, the fixed step for FS-HC).
    pub mean_abs_deg: f64,
    /// 95th percentile of it.
    pub p95_abs_deg: f64,
    /// Steps whose estimate was not confident (the previous step stood in).
    pub unconfident: usize,
}

/// One way of matching on one sequence.
#[derive(Debug, Serialize)]
pub struct ArmResult {
    /// none, fixed or relative.
    pub stitch: StitchArg,
    /// Map entries (frames, or panoramas).
    pub map_entries: usize,
    /// Queries.
    pub queries: usize,
    /// The metrics.
    pub subsets: Subsets,
    /// Frames per panorama, on average (stitching only).
    pub frames_per_panorama: Option<f64>,
    /// The estimated rotations against the truth (stitching only).
    pub offset_error: Option<OffsetError>,
}

/// One turntable sequence.
#[derive(Debug, Serialize)]
pub struct StitchedSequence {
    /// Sequence name.
    pub name: String,
    /// From dataset.json.
    pub description: String,
    /// Frames with the turntable sweeping.
    pub sweeping_frames: usize,
    /// Each way of matching.
    pub arms: Vec<ArmResult>,
}

/// Whether a sequence has turntable frames (only those are evaluated with --stitch).
pub fn has_turntable(seq: &Sequence) -> bool {
    seq.turntable_on().is_some_and(|on| on.iter().any(|&b| b))
}

/// The sweeping frames of each pass, as runs of consecutive frames (a gap starts a new run).
fn sweeping_runs(seq: &Sequence) -> Result<Vec<(usize, Vec<usize>)>> {
    let passes = seq.passes().with_context(|| format!("{}: --stitch needs the passes in dataset.json", seq.name))?;
    let on = seq.turntable_on().with_context(|| format!("{}: no turntable facts in dataset.json", seq.name))?;
    let mut runs: Vec<(usize, Vec<usize>)> = Vec::new();
    for i in 0..seq.frames.len() {
        if !on[i] {
            continue;
        }
        let continues = runs.last().is_some_and(|(p, r)| {
            *p == passes[i] && r.last().is_some_and(|&j| seq.frames[j].index + 1 == seq.frames[i].index)
        });
        if continues {
            if let Some(run) = runs.last_mut() {
                run.1.push(i);
            }
        } else {
            runs.push((passes[i], vec![i]));
        }
    }
    Ok(runs)
}

/// A panorama made into a place.
struct Entry {
    pass: usize,
    /// Index into `seq.frames` of the cycle's middle frame.
    middle: usize,
    descriptor: Vec<f32>,
    /// Indices into `seq.frames` of the cycle's frames.
    frames: Vec<usize>,
    panorama: Panorama,
}

fn wrap_deg(d: f64) -> f64 {
    let w = (d + 180.0).rem_euclid(360.0) - 180.0;
    if w == -180.0 { 180.0 } else { w }
}

/// Heatmaps of a sequence's frames, in the order asked: from the `.npy` files, or computed
/// from the raw IF capture with the paper's heatmap (what `mmplace demo` does).
enum Heatmaps {
    Files,
    Capture(Box<CaptureHeatmaps>),
}

impl Heatmaps {
    fn open(seq: &Sequence, source: Source) -> Result<Self> {
        Ok(match source {
            Source::Heatmaps => Heatmaps::Files,
            Source::Captures => {
                let raw = seq.dir.join("raw_data");
                Heatmaps::Capture(Box::new(CaptureHeatmaps::open(&raw.join("radar.cfg"), &raw.join("adc_data.bin"))?))
            }
        })
    }

    fn get(&mut self, seq: &Sequence, i: usize) -> Result<Heatmap> {
        match self {
            Heatmaps::Files => Ok(read_heatmap(&seq.frames[i].heatmap)?),
            Heatmaps::Capture(capture) => {
                let mut out = None;
                capture.with_heatmap(seq.frames[i].index, &mut |h| {
                    out = Some(h.clone());
                    Ok(())
                })?;
                out.with_context(|| format!("{}: frame {} gave no heatmap", seq.name, seq.frames[i].index))
            }
        }
    }
}

/// Stitch every sweeping run of `seq` with each of `methods` (heatmaps read once).
fn stitch_all(
    seq: &Sequence,
    describer: &PanoramaDescriber,
    options: &StitchOptions,
    methods: &[StitchMethod],
    source: Source,
) -> Result<(Vec<Vec<Entry>>, Vec<OffsetError>)> {
    let runs = sweeping_runs(seq)?;
    let mut heatmaps = Heatmaps::open(seq, source)?;
    let truth = seq.radar_heading_deg().or_else(|| seq.turntable_deg());
    let total: usize = runs.iter().map(|r| r.1.len()).sum();
    let pb = bar(total, format!("{} stitching", seq.name));
    let mut entries: Vec<Vec<Entry>> = methods.iter().map(|_| Vec::new()).collect();
    let mut errors: Vec<(Vec<f64>, usize)> = methods.iter().map(|_| (Vec::new(), 0)).collect();
    for (pass, run) in &runs {
        let mut stitchers = methods
            .iter()
            .map(|&method| Stitcher::new(StitchOptions { method, ..options.clone() }, None))
            .collect::<Result<Vec<_>, _>>()?;
        for (k, &i) in run.iter().enumerate() {
            let h = heatmaps.get(seq, i)?;
            let last = k + 1 == run.len();
            for (m, st) in stitchers.iter_mut().enumerate() {
                let mut done = st
                    .push(&h, None)
                    .with_context(|| format!("{} frame {}", seq.name, seq.frames[i].index))?
                    .into_iter()
                    .collect::<Vec<_>>();
                if last {
                    done.extend(st.finish()?);
                }
                for place in done {
                    let p = place.panorama;
                    let frames: Vec<usize> = p.steps.iter().map(|s| run[s.frame as usize]).collect();
                    if let Some(truth) = &truth {
                        // The step each frame was placed at (the estimate for RP-HC, the fixed
                        // step for FS-HC) against the radar's true turn.
                        for (w, s) in p.steps.iter().enumerate().skip(1) {
                            let (a, b) = (frames[w - 1], frames[w]);
                            let true_step = wrap_deg(truth[b] - truth[a]);
                            let placed = p.azimuths_deg[w] - p.azimuths_deg[w - 1];
                            errors[m].0.push((placed - true_step).abs());
                            errors[m].1 += usize::from(s.fallback.is_some());
                        }
                    }
                    let descriptor = if *pass == 0 { describer.describe(&p)? } else { describer.describe_query(&p)? };
                    let middle = run[p.middle_frame() as usize];
                    entries[m].push(Entry { pass: *pass, middle, descriptor, frames, panorama: p });
                }
            }
            pb.inc(1);
        }
    }
    pb.finish_and_clear();
    let errors = errors
        .into_iter()
        .map(|(mut e, unconfident)| {
            e.sort_by(f64::total_cmp);
            let n = e.len();
            OffsetError {
                steps: n,
                mean_abs_deg: if n == 0 { 0.0 } else { e.iter().sum::<f64>() / n as f64 },
                p95_abs_deg: if n == 0 { 0.0 } else { e[((0.95 * n as f64).ceil() as usize).clamp(1, n) - 1] },
                unconfident,
            }
        })
        .collect();
    Ok((entries, errors))
}

/// The three subsets' reports of one map and its queries.
/// The queries of one evaluation: `variants` descriptors each, their poses and offsets.
struct Queries<'a> {
    descriptors: &'a [f32],
    poses: &'a [Pose],
    offsets: &'a [(f64, f64)],
    variants: usize,
}

fn subsets(
    dim: usize,
    map: (&[f32], &[Place]),
    queries: Queries<'_>,
    index: IndexKind,
    radius_m: f64,
) -> Result<Subsets> {
    let (qd, qp, qo, v) = (queries.descriptors, queries.poses, queries.offsets, queries.variants);
    let per = dim * v;
    let pick = |keep: &dyn Fn(&(f64, f64)) -> bool| -> Result<Option<Report>> {
        let ids: Vec<usize> = (0..qp.len()).filter(|&i| keep(&qo[i])).collect();
        if ids.is_empty() || map.1.is_empty() {
            return Ok(None);
        }
        let d: Vec<f32> = ids.iter().flat_map(|&i| qd[i * per..(i + 1) * per].iter().copied()).collect();
        let p: Vec<Pose> = ids.iter().map(|&i| qp[i]).collect();
        let o: Vec<(f64, f64)> = ids.iter().map(|&i| qo[i]).collect();
        let input = EvalInput {
            dim,
            map_descriptors: map.0,
            map_places: map.1,
            query_descriptors: &d,
            query_poses: &p,
            query_offsets: Some(&o),
            query_variants: v,
        };
        Ok(Some(evaluate(input, index, radius_m)?.report))
    };
    Ok(Subsets {
        all: pick(&|_| true)?,
        rotation_10_40: pick(&|o| (10.0..40.0).contains(&o.1.abs()))?,
        lateral_1_3: pick(&|o| (1.0..3.0).contains(&o.0.abs()))?,
    })
}

/// Evaluate one turntable sequence with each of `arms`; writes its cycle picture.
pub fn evaluate_stitched(
    seq: &Sequence,
    frame_method: Option<&Describer>,
    panorama_method: Option<&PanoramaDescriber>,
    arms: &[StitchArg],
    options: &StitchOptions,
    settings: &EvalSettings,
) -> Result<StitchedSequence> {
    let passes = seq.passes().with_context(|| format!("{}: --stitch needs the passes in dataset.json", seq.name))?;
    let offsets = seq.offsets().with_context(|| format!("{}: no offsets in dataset.json", seq.name))?;
    let on = seq.turntable_on().unwrap_or_default();
    let sweeping: Vec<usize> = (0..seq.frames.len()).filter(|&i| on.get(i).copied().unwrap_or(false)).collect();
    let place =
        |i: usize| Place { pose: seq.frames[i].pose, frame: seq.frames[i].index as u32, sequence: seq.name.clone() };
    let mut out = Vec::new();

    let methods: Vec<StitchMethod> = arms.iter().filter_map(|a| a.method()).collect();
    let stitched = match (panorama_method, methods.is_empty()) {
        (Some(d), false) => Some((stitch_all(seq, d, options, &methods, settings.source)?, (d.dim(), d.variants()))),
        _ => None,
    };
    for &arm in arms {
        match arm.method() {
            None => {
                let Some(describer) = frame_method else { continue };
                let (map_ids, query_ids): (Vec<usize>, Vec<usize>) = sweeping.iter().partition(|&&i| passes[i] == 0);
                let size = describer.input_size();
                let md = describer.describe_all(&model_inputs(seq, &map_ids, size, settings.source)?, "map frames")?;
                let qd =
                    describer.describe_all(&model_inputs(seq, &query_ids, size, settings.source)?, "query frames")?;
                let places: Vec<Place> = map_ids.iter().map(|&i| place(i)).collect();
                let poses: Vec<Pose> = query_ids.iter().map(|&i| seq.frames[i].pose).collect();
                let offs: Vec<(f64, f64)> = query_ids.iter().map(|&i| offsets[i]).collect();
                out.push(ArmResult {
                    stitch: arm,
                    map_entries: places.len(),
                    queries: poses.len(),
                    subsets: subsets(
                        describer.dim(),
                        (&md, &places),
                        Queries { descriptors: &qd, poses: &poses, offsets: &offs, variants: 1 },
                        settings.index,
                        settings.radius_m,
                    )?,
                    frames_per_panorama: None,
                    offset_error: None,
                });
            }
            Some(method) => {
                let Some(((entries, errors), (dim, variants))) = &stitched else { continue };
                let m = methods.iter().position(|&x| x == method).unwrap_or(0);
                let (map, queries): (Vec<&Entry>, Vec<&Entry>) = entries[m].iter().partition(|e| e.pass == 0);
                let md: Vec<f32> = map.iter().flat_map(|e| e.descriptor.iter().copied()).collect();
                let qd: Vec<f32> = queries.iter().flat_map(|e| e.descriptor.iter().copied()).collect();
                let places: Vec<Place> = map.iter().map(|e| place(e.middle)).collect();
                let poses: Vec<Pose> = queries.iter().map(|e| seq.frames[e.middle].pose).collect();
                let offs: Vec<(f64, f64)> = queries.iter().map(|e| offsets[e.middle]).collect();
                let n = entries[m].len().max(1);
                out.push(ArmResult {
                    stitch: arm,
                    map_entries: places.len(),
                    queries: poses.len(),
                    subsets: subsets(
                        *dim,
                        (&md, &places),
                        Queries { descriptors: &qd, poses: &poses, offsets: &offs, variants: *variants },
                        settings.index,
                        settings.radius_m,
                    )?,
                    frames_per_panorama: Some(
                        entries[m].iter().map(|e| e.frames.len()).sum::<usize>() as f64 / n as f64,
                    ),
                    offset_error: Some(errors[m].clone()),
                });
            }
        }
    }
    if let Some(((entries, _), _)) = &stitched {
        cycle_picture(seq, &methods, entries, settings)?;
    }
    Ok(StitchedSequence {
        name: seq.name.clone(),
        description: seq.meta.as_ref().map(|m| m.description.clone()).unwrap_or_default(),
        sweeping_frames: sweeping.len(),
        arms: out,
    })
}

/// `{seq}_stitch.png`: one query cycle's frames and its panoramas, method by method.
fn cycle_picture(
    seq: &Sequence,
    methods: &[StitchMethod],
    entries: &[Vec<Entry>],
    settings: &EvalSettings,
) -> Result<()> {
    let out = &settings.out;
    let Some(first) = entries.first() else { return Ok(()) };
    let queries: Vec<&Entry> = first.iter().filter(|e| e.pass > 0).collect();
    let Some(chosen) = queries.get(queries.len() / 2) else { return Ok(()) };
    // The same cycle under each method (the cycles are cut from the same estimates).
    let same: Vec<&Entry> = entries.iter().filter_map(|es| es.iter().find(|e| e.frames == chosen.frames)).collect();
    // Eight of the cycle's frames, evenly spread from its first to its last.
    let n = chosen.frames.len();
    let shown: Vec<usize> =
        if n <= 8 { chosen.frames.clone() } else { (0..8).map(|k| chosen.frames[(k * (n - 1) + 3) / 7]).collect() };
    let mut source = Heatmaps::open(seq, settings.source)?;
    let frames: Vec<Heatmap> = shown.iter().map(|&i| source.get(seq, i)).collect::<Result<_>>()?;
    let r = chosen.panorama.range_bins;
    // Metres from the sequence's radar configuration (the heatmap's range FFT is the ADC
    // sample count rounded up to a power of two); bin numbers if it cannot be read.
    let cfg = seq.dir.join("raw_data").join("radar.cfg");
    let spacing = RadarConfigInput { path: cfg, iq: None, lanes: None }
        .load()
        .ok()
        .map(|(c, _)| c.range_bin_spacing_m(c.adc_samples.next_power_of_two()));
    let range_label = if spacing.is_some() { "range (m)" } else { "range bin" };
    let range_m: Vec<f64> = (0..r).map(|k| k as f64 * spacing.unwrap_or(1.0)).collect();
    let crops: Vec<Vec<f32>> = frames
        .iter()
        .map(|h| h.values.chunks_exact(h.range_bins).flat_map(|row| row[..r].iter().copied()).collect())
        .collect();
    let sin_rows = |a: usize| -> Vec<f64> {
        (0..a).map(|i| (2.0 * (a as f64 / 2.0 - i as f64) / a as f64).clamp(-1.0, 1.0).asin().to_degrees()).collect()
    };
    let frame_rows: Vec<Vec<f64>> = frames.iter().map(|h| sin_rows(h.angle_bins)).collect();
    let titles: Vec<String> = shown.iter().map(|&i| format!("frame {}", seq.frames[i].index)).collect();
    let pan_rows: Vec<f64> =
        (0..chosen.panorama.rows).map(|p| Panorama::row_azimuth_deg(chosen.panorama.rows, p)).collect();
    let pan_titles: Vec<String> = same
        .iter()
        .zip(methods)
        .map(|(e, m)| {
            format!(
                "{} panorama, {} frames, span {:.0}°",
                if *m == StitchMethod::Relative { "RP-HC" } else { "FS-HC" },
                e.panorama.frames(),
                e.panorama.span_deg()
            )
        })
        .collect();
    let db = ColourScale::Decibel { floor_db: -40.0 };
    let mut panels: Vec<HeatmapImage> = crops
        .iter()
        .zip(&frame_rows)
        .zip(&titles)
        .zip(&frames)
        .map(|(((v, rows), title), h)| HeatmapImage {
            values: v,
            rows: h.angle_bins,
            cols: r,
            col_coords: &range_m,
            row_coords: rows,
            col_label: range_label,
            row_label: "azimuth in the frame (°)",
            title,
            scale: db,
        })
        .collect();
    for (e, title) in same.iter().zip(&pan_titles) {
        panels.push(HeatmapImage {
            values: &e.panorama.values,
            rows: e.panorama.rows,
            cols: r,
            col_coords: &range_m,
            row_coords: &pan_rows,
            col_label: range_label,
            row_label: "azimuth from the vehicle's forward (°)",
            title,
            scale: db,
        });
    }
    // The frames in rows of four, then the panoramas on a row of their own.
    let mut grid = Vec::new();
    for row in panels.chunks(4) {
        grid.extend_from_slice(row);
    }
    let png = heatmap_grid_png(&grid, 4, 480, 360)?;
    write_bytes(&out.join(format!("{}_stitch.png", seq.name)), &png)?;
    Ok(())
}

fn cells(r: Option<&Report>) -> String {
    match r {
        Some(r) => format!(
            "{:.1} | {:.1} | {:.1} | {:.3}",
            100.0 * r.recall[0].1,
            100.0 * r.recall[1].1,
            100.0 * r.recall[2].1,
            r.max_f1
        ),
        None => "– | – | – | –".into(),
    }
}

/// The comparison table (the paper's `table_compare_hc`), per sequence and the mean.
pub fn markdown(results: &[StitchedSequence], title: &str) -> String {
    let mut md = format!(
        "## {title}\n\nRecall@1 / @5 / @10 (%) and max F1; a panorama is one place (its cycle's middle frame).\n\n\
         | sequence | stitching | map | queries | all R@1 | R@5 | R@10 | F1 | 10–40° R@1 | R@5 | R@10 | F1 | 1–3 m R@1 | R@5 | R@10 | F1 | rotation error mean / p95 (°) |\n\
         |---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|\n"
    );
    for s in results {
        for a in &s.arms {
            let err = a
                .offset_error
                .as_ref()
                .map_or("–".to_string(), |e| format!("{:.2} / {:.2}", e.mean_abs_deg, e.p95_abs_deg));
            md.push_str(&format!(
                "| {} | {} | {} | {} | {} | {} | {} | {} |\n",
                s.name,
                a.stitch.label(),
                a.map_entries,
                a.queries,
                cells(a.subsets.all.as_ref()),
                cells(a.subsets.rotation_10_40.as_ref()),
                cells(a.subsets.lateral_1_3.as_ref()),
                err
            ));
        }
    }
    // Means over the sequences, arm by arm.
    let arms: Vec<StitchArg> = results.first().map(|s| s.arms.iter().map(|a| a.stitch).collect()).unwrap_or_default();
    for arm in arms {
        let pick = |f: &dyn Fn(&Subsets) -> Option<&Report>| -> String {
            let rs: Vec<&Report> = results
                .iter()
                .filter_map(|s| s.arms.iter().find(|a| a.stitch == arm))
                .filter_map(|a| f(&a.subsets))
                .collect();
            if rs.is_empty() {
                return "– | – | – | –".into();
            }
            let n = rs.len() as f64;
            let m = |k: usize| 100.0 * rs.iter().map(|r| r.recall[k].1).sum::<f64>() / n;
            format!("{:.1} | {:.1} | {:.1} | {:.3}", m(0), m(1), m(2), rs.iter().map(|r| r.max_f1).sum::<f64>() / n)
        };
        md.push_str(&format!(
            "| **mean** | **{}** | | | {} | {} | {} | |\n",
            arm.label(),
            pick(&|s| s.all.as_ref()),
            pick(&|s| s.rotation_10_40.as_ref()),
            pick(&|s| s.lateral_1_3.as_ref())
        ));
    }
    md
}
