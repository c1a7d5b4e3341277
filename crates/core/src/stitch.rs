//! Turntable heatmap stitching: the paper's heatmap concatenation within a rotation cycle
//! (Sec. III-C), as a push-style [`Stitcher`].
//!
//! A radar on a turntable sweeps back and forth between two end stops. Each frame's heatmap is
//! uniform in sin θ (θ positive to the left, row 0 = +90°), so a rotation is a shift only after
//! the angle axis is resampled to uniform θ; that is done first, on a 1° grid.
//!
//! 1. **Offset between neighbouring frames** ([`estimate_offset`]): the rotation Δψ (degrees,
//!    counter-clockwise positive, the turntable's sense) that makes the overlap of the two
//!    frames most similar — cosine similarity of the `ln(1 + x / mean)` maps, each θ column's
//!    mean removed, over
//!    their overlapping columns, on a θ × range-band grid, searched over a bounded window, refined
//!    to a fraction of a degree by a parabola through the peak. Then the range shift (bins) by
//!    the same similarity of the two frames' range profiles over the overlap. The estimate says
//!    whether it is *confident*: a flat or ambiguous similarity (an empty scene, a tiny overlap)
//!    is reported as such, and the stitcher then uses the turntable's reading when it has one,
//!    else the previous step, instead of a confident wrong offset.
//! 2. **Cycles**: the sign of Δψ is the direction; a cycle is a maximal run of frames moving the
//!    same way, from the frame at the end stop where the sweep starts (offsets below
//!    [`StitchOptions::dwell_deg`] are dwell, not motion) to the last moving frame.
//! 3. **Panorama** ([`Panorama`]): every frame of the cycle resampled into one fixed
//!    360° × range grid at its cumulative azimuth — relative-pose (RP-HC: the estimated offsets)
//!    or fixed-step (FS-HC: the nominal step per frame, the estimated direction) — overlaps
//!    blended by max or mean. The sweep is symmetric about the vehicle's forward direction, so
//!    the middle of the cycle's azimuth span is anchored at 0°: panoramas of the same place are
//!    comparable across passes without any absolute angle sensor.
//!
//! Pure: heatmaps in, panoramas out; no files, clocks or threads.

use serde::{Deserialize, Serialize};
use thiserror::Error;

use std::sync::Arc;

use crate::heatmap::Heatmap;

/// Why a frame or the options cannot be used.
#[derive(Debug, Clone, PartialEq, Error)]
#[non_exhaustive]
pub enum StitchError {
    /// Options that cannot work together.
    #[error("stitch options: {0}")]
    Options(String),
    /// A frame the stitcher cannot take.
    #[error("frame {frame}: {what}")]
    Frame {
        /// 0-based count of frames pushed.
        frame: u64,
        /// What is wrong with it.
        what: String,
    },
}

/// How a cycle's frames are placed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum StitchMethod {
    /// RP-HC: each frame at the cumulative estimated rotation.
    Relative,
    /// FS-HC: each frame one fixed step further ([`StitchOptions::fixed_step_deg`]) in the
    /// estimated direction.
    Fixed,
}

/// How overlapping frames are combined in a panorama cell.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Blend {
    /// The strongest return of any frame (a target seen off-boresight by one frame and on
    /// boresight by the next keeps its boresight power).
    Max,
    /// The mean of the frames that see the cell.
    Mean,
}

/// Stitching settings; [`StitchOptions::default`] is for the AWR1642 heatmap (64 × 768) on the
/// paper's platform (±90° at up to 150°/s, 10 frames/s).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StitchOptions {
    /// RP-HC or FS-HC.
    pub method: StitchMethod,
    /// Max or mean where frames overlap.
    pub blend: Blend,
    /// Each frame contributes ±this many degrees around its boresight: the patch antennas'
    /// gain and the sin θ grid's resolution fall off beyond ±60°.
    pub frame_half_fov_deg: f64,
    /// Offsets are estimated on ±this many degrees of each frame: a target's shape in θ
    /// broadens as 1/cos θ towards the edges, which biases the match there.
    pub estimate_half_fov_deg: f64,
    /// Step of the uniform-θ grid the offsets are estimated on, degrees.
    pub grid_step_deg: f64,
    /// Range bins used, from the first (estimation and panorama).
    pub range_bins: usize,
    /// Range bins summed per band of the estimation grid.
    pub band_bins: usize,
    /// The largest rotation between neighbouring frames searched for, degrees.
    pub max_step_deg: f64,
    /// With the turntable's reading, search only this many degrees either side of it.
    pub prior_window_deg: f64,
    /// The largest range shift between neighbouring frames searched for, bins.
    pub max_range_shift_bins: usize,
    /// A rotation smaller than this is dwell at an end stop, degrees.
    pub dwell_deg: f64,
    /// A cycle spanning fewer degrees gives no panorama (the turntable stopped mid-sweep).
    pub min_cycle_deg: f64,
    /// A cycle is closed after this many frames (a stuck estimate never grows one forever).
    pub max_cycle_frames: usize,
    /// FS-HC's step per frame: the platform's nominal speed × the frame period, degrees.
    pub fixed_step_deg: f64,
    /// Panorama rows over 360° of azimuth (row 0 = 180°, then clockwise... see [`Panorama`]).
    pub panorama_rows: usize,
    /// A confident estimate has at least this peak similarity.
    pub min_similarity: f64,
    /// …and its peak is at least this much above any other local maximum of the similarity.
    pub min_contrast: f64,
}

impl Default for StitchOptions {
    fn default() -> Self {
        StitchOptions {
            method: StitchMethod::Relative,
            // Measured on the benchmark's turntable sequences: mean blending gives 4 points more
            // recall@1 than max (docs/stitching.md).
            blend: Blend::Mean,
            frame_half_fov_deg: 60.0,
            estimate_half_fov_deg: 45.0,
            grid_step_deg: 1.0,
            range_bins: 512,
            band_bins: 32,
            max_step_deg: 25.0,
            prior_window_deg: 6.0,
            max_range_shift_bins: 8,
            dwell_deg: 1.5,
            min_cycle_deg: 90.0,
            max_cycle_frames: 64,
            fixed_step_deg: 15.0,
            panorama_rows: 96,
            min_similarity: 0.3,
            min_contrast: 0.02,
        }
    }
}

impl StitchOptions {
    fn check(&self) -> Result<(), StitchError> {
        let bad = |m: String| Err(StitchError::Options(m));
        let finite_pos = |v: f64| v.is_finite() && v > 0.0;
        if !(finite_pos(self.frame_half_fov_deg) && self.frame_half_fov_deg < 90.0) {
            return bad(format!("frame_half_fov_deg {} must be in (0, 90)", self.frame_half_fov_deg));
        }
        if !(finite_pos(self.estimate_half_fov_deg) && self.estimate_half_fov_deg < 90.0) {
            return bad(format!("estimate_half_fov_deg {} must be in (0, 90)", self.estimate_half_fov_deg));
        }
        if !(finite_pos(self.grid_step_deg) && self.grid_step_deg <= self.estimate_half_fov_deg) {
            return bad(format!("grid_step_deg {} must be positive and at most the half FOV", self.grid_step_deg));
        }
        if !(finite_pos(self.max_step_deg) && self.max_step_deg < 2.0 * self.estimate_half_fov_deg) {
            return bad(format!(
                "max_step_deg {} must be positive and below the estimation FOV ({}°): neighbours must overlap",
                self.max_step_deg,
                2.0 * self.estimate_half_fov_deg
            ));
        }
        if self.range_bins == 0 || self.band_bins == 0 || self.band_bins > self.range_bins {
            return bad(format!(
                "range_bins {} and band_bins {} must be 1 ≤ band ≤ range",
                self.range_bins, self.band_bins
            ));
        }
        if !(finite_pos(self.prior_window_deg) && finite_pos(self.fixed_step_deg)) {
            return bad("prior_window_deg and fixed_step_deg must be positive".into());
        }
        if !(self.dwell_deg.is_finite() && self.dwell_deg >= 0.0 && self.min_cycle_deg.is_finite()) {
            return bad("dwell_deg must be ≥ 0 and min_cycle_deg finite".into());
        }
        if self.max_cycle_frames < 2 || self.panorama_rows < 2 {
            return bad("max_cycle_frames and panorama_rows must be at least 2".into());
        }
        if !(self.min_similarity.is_finite() && self.min_contrast.is_finite()) {
            return bad("min_similarity and min_contrast must be finite".into());
        }
        Ok(())
    }

    /// Columns of the estimation grid: θ from −half FOV to +half FOV.
    fn grid_columns(&self) -> usize {
        (2.0 * self.estimate_half_fov_deg / self.grid_step_deg).floor() as usize + 1
    }
}

/// What one frame gives the estimator: its θ × band grid, mean-removed, and its heatmap rows.
#[derive(Debug, Clone)]
pub struct FrameSummary {
    /// `[column][band]`, column c at θ = −estimation half FOV + c·step (ascending θ), each
    /// column's mean removed.
    grid: Vec<f32>,
    bands: usize,
    columns: usize,
    /// The heatmap's rows (angle bins) and sin θ per row.
    angle_bins: usize,
    /// First `range_bins` columns of each row, linear, as pushed.
    values: Vec<f32>,
    range_bins: usize,
    /// Log range profile over the estimation FOV, mean removed.
    profile: Vec<f32>,
}

impl FrameSummary {
    /// Summarise `heatmap` (`[angle][range]`, rows uniform in sin θ, row 0 = +90°).
    pub fn new(heatmap: &Heatmap, options: &StitchOptions) -> Result<Self, String> {
        let (a, n) = (heatmap.angle_bins, heatmap.range_bins);
        if a < 2 || heatmap.values.len() != a * n {
            return Err(format!("{} values for a {a}×{n} heatmap", heatmap.values.len()));
        }
        if n < options.range_bins {
            return Err(format!("{n} range bins; stitching uses the first {}", options.range_bins));
        }
        let r = options.range_bins;
        let bands = r / options.band_bins;
        let mut values = Vec::with_capacity(a * r);
        let mut band_sums = vec![0.0f32; a * bands];
        // One pass: copy, band sums, and the smallest value and the total (a NaN or an
        // infinity makes the total non-finite); eight lanes so the sums vectorise.
        let (mut total, mut smallest) = (0.0f64, f32::INFINITY);
        for (row, sums) in heatmap.values.chunks_exact(n).zip(band_sums.chunks_exact_mut(bands)) {
            let row = &row[..r];
            values.extend_from_slice(row);
            let (sum, min) = lane_sum_min(row);
            total += f64::from(sum);
            smallest = smallest.min(min);
            for (b, s) in sums.iter_mut().enumerate() {
                *s =
                    lane_sum_min(&row[b * options.band_bins..(b + 1) * options.band_bins]).0 / options.band_bins as f32;
            }
        }
        if !total.is_finite() || smallest < 0.0 || smallest.is_nan() {
            if let Some(i) = values.iter().position(|v| !v.is_finite() || *v < 0.0) {
                return Err(format!("cell (angle {}, range {}) is {} (want finite and ≥ 0)", i / r, i % r, values[i]));
            }
            return Err("the heatmap's values add up to more than a float holds".into());
        }
        let mean = total / values.len() as f64;
        if mean <= 0.0 {
            return Err("the heatmap is all zero".into());
        }
        let mean = mean as f32;
        let columns = options.grid_columns();
        let mut grid = vec![0.0f32; columns * bands];
        for c in 0..columns {
            let theta = (-options.estimate_half_fov_deg + c as f64 * options.grid_step_deg).to_radians();
            let (lo, hi, w) = row_weights(theta.sin(), a);
            let column = &mut grid[c * bands..(c + 1) * bands];
            for (b, g) in column.iter_mut().enumerate() {
                let v = band_sums[lo * bands + b] * (1.0 - w) + band_sums[hi * bands + b] * w;
                *g = fast_ln_1p(v / mean);
            }
            // Each column's own mean out: the antenna's gain over θ is a factor per column, an
            // offset in the log, and it turns with the radar, not with the scene.
            let m = column.iter().sum::<f32>() / bands as f32;
            column.iter_mut().for_each(|g| *g -= m);
        }
        // The log range profile of the rows within the estimation FOV, mean removed.
        let h = options.estimate_half_fov_deg;
        let mut profile = vec![0.0f32; r];
        for (i, row) in values.chunks_exact(r).enumerate() {
            let theta = (2.0 * (a as f64 / 2.0 - i as f64) / a as f64).clamp(-1.0, 1.0).asin().to_degrees();
            if theta.abs() <= h {
                profile.iter_mut().zip(row).for_each(|(p, v)| *p += v);
            }
        }
        let m = profile.iter().sum::<f32>() / r as f32;
        if m > 0.0 {
            profile.iter_mut().for_each(|v| *v = fast_ln_1p(*v / m));
        }
        let m = profile.iter().sum::<f32>() / r as f32;
        profile.iter_mut().for_each(|v| *v -= m);
        Ok(FrameSummary { grid, bands, columns, angle_bins: a, values, range_bins: r, profile })
    }

    /// Row `(lo, hi, weight of hi)` of the sin θ grid at `sin_theta`, and the two rows' values.
    fn rows_at(&self, sin_theta: f64) -> (&[f32], &[f32], f32) {
        let (lo, hi, w) = row_weights(sin_theta, self.angle_bins);
        let r = self.range_bins;
        (&self.values[lo * r..(lo + 1) * r], &self.values[hi * r..(hi + 1) * r], w)
    }
}

/// The two rows around sin θ and the weight of the second: row i holds sin θ = 2(A/2 − i)/A.
fn row_weights(sin_theta: f64, angle_bins: usize) -> (usize, usize, f32) {
    let a = angle_bins as f64;
    let y = (a / 2.0 - sin_theta * a / 2.0).clamp(0.0, a - 1.0);
    let lo = y.floor() as usize;
    let hi = (lo + 1).min(angle_bins - 1);
    (lo, hi, (y - lo as f64) as f32)
}

/// The offset of a frame from the one before it.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct OffsetEstimate {
    /// Rotation of the radar since the previous frame, degrees, counter-clockwise positive:
    /// what the previous frame saw at θ + Δψ this one sees at θ.
    pub angle_deg: f64,
    /// Range shift, bins: what the previous frame saw at range bin r this one sees at
    /// r − shift (positive when the radar moved towards the scene ahead).
    pub range_bins: f64,
    /// Cosine similarity of the mean-removed maps over the overlap at the best rotation.
    pub similarity: f64,
    /// How far the best similarity stands above any other local maximum.
    pub contrast: f64,
    /// Whether the similarity and contrast clear [`StitchOptions::min_similarity`] and
    /// [`StitchOptions::min_contrast`]; an unconfident estimate is not used for stitching.
    pub confident: bool,
}

/// Estimate the offset of `current` from `previous`, searching rotations within
/// `[centre − half_window, centre + half_window]` degrees.
pub fn estimate_offset(
    previous: &FrameSummary,
    current: &FrameSummary,
    options: &StitchOptions,
    centre_deg: f64,
    half_window_deg: f64,
) -> OffsetEstimate {
    let step = options.grid_step_deg;
    let (cols, bands) = (current.columns, current.bands);
    let k_lo = ((centre_deg - half_window_deg) / step).floor() as isize;
    let k_hi = ((centre_deg + half_window_deg) / step).ceil() as isize;
    // Keep a quarter of the FOV overlapping at the window's edge.
    let k_max = (cols as isize * 3) / 4;
    let (k_lo, k_hi) = (k_lo.max(-k_max), k_hi.min(k_max));
    let score = |k: isize| overlap_cosine(previous, current, k, cols, bands);
    // Coarse: every other shift (a return's peak in θ is a beam, several degrees, wide).
    let coarse: Vec<(isize, f64)> = (k_lo..=k_hi).step_by(2).map(|k| (k, score(k))).collect();
    let Some(i) = (0..coarse.len()).max_by(|&a, &b| coarse[a].1.total_cmp(&coarse[b].1)) else {
        return OffsetEstimate {
            angle_deg: centre_deg,
            range_bins: 0.0,
            similarity: 0.0,
            contrast: 0.0,
            confident: false,
        };
    };
    // Other local maxima of the coarse curve (the window's ends count when they rise to it).
    let other = (0..coarse.len())
        .filter(|&j| j.abs_diff(i) > 1)
        .filter(|&j| {
            let s = coarse[j].1;
            (j == 0 || coarse[j - 1].1 <= s) && (j + 1 == coarse.len() || coarse[j + 1].1 <= s)
        })
        .map(|j| coarse[j].1)
        .fold(f64::NEG_INFINITY, f64::max);
    // Fine: the neighbours of the coarse peak, then a parabola through the best and its two.
    let mut fine: Vec<(isize, f64)> = Vec::with_capacity(5);
    let mut at = |k: isize| -> Option<f64> {
        if k < k_lo || k > k_hi {
            return None;
        }
        if let Some(&(_, v)) = coarse.iter().chain(fine.iter()).find(|e| e.0 == k) {
            return Some(v);
        }
        let v = score(k);
        fine.push((k, v));
        Some(v)
    };
    let kc = coarse[i].0;
    let (mut best_k, mut best) = (kc, coarse[i].1);
    for k in [kc - 1, kc + 1] {
        if let Some(v) = at(k)
            && v > best
        {
            (best_k, best) = (k, v);
        }
    }
    let contrast =
        if other.is_finite() { best - other } else { best - coarse.iter().map(|s| s.1).fold(best, f64::min) };
    let frac = match (at(best_k - 1), at(best_k + 1)) {
        (Some(a), Some(c)) => parabola_peak(a, best, c),
        _ => 0.0,
    };
    let angle_deg = (best_k as f64 + frac) * step;
    let range_bins = range_shift(previous, current, options);
    OffsetEstimate {
        angle_deg,
        range_bins,
        similarity: best,
        contrast,
        confident: best >= options.min_similarity && contrast >= options.min_contrast,
    }
}

/// Cosine of `previous[c + k]` and `current[c]` over the columns both have.
fn overlap_cosine(previous: &FrameSummary, current: &FrameSummary, k: isize, cols: usize, bands: usize) -> f64 {
    let c0 = (-k).max(0) as usize;
    let c1 = (cols as isize - k).min(cols as isize).max(0) as usize;
    if c1 <= c0 {
        return 0.0;
    }
    let p0 = (c0 as isize + k) as usize;
    let a = &previous.grid[p0 * bands..(p0 + c1 - c0) * bands];
    let b = &current.grid[c0 * bands..c1 * bands];
    cosine(a, b)
}

/// ln(1 + x) for x ≥ 0 to about 1e-5 (exponent bits plus the atanh series of the mantissa):
/// the estimator takes a few thousand per frame, and the library's `ln_1p` would cost more
/// than all the rest of it.
fn fast_ln_1p(x: f32) -> f32 {
    let y = 1.0 + x.max(0.0);
    if !y.is_finite() {
        return y;
    }
    let bits = y.to_bits();
    let exponent = ((bits >> 23) & 0xff) as i32 - 127;
    let m = f32::from_bits((bits & 0x007f_ffff) | 0x3f80_0000);
    let t = (m - 1.0) / (m + 1.0);
    let t2 = t * t;
    exponent as f32 * std::f32::consts::LN_2 + 2.0 * t * (1.0 + t2 * (1.0 / 3.0 + t2 * (0.2 + t2 * (1.0 / 7.0))))
}

/// Sum and minimum of `v` in eight lanes (NaN poisons the sum).
fn lane_sum_min(v: &[f32]) -> (f32, f32) {
    let (mut sum, mut min) = ([0.0f32; 8], [f32::INFINITY; 8]);
    let chunks = v.chunks_exact(8);
    let rest = chunks.remainder();
    for c in chunks {
        for l in 0..8 {
            sum[l] += c[l];
            min[l] = min[l].min(c[l]);
        }
    }
    let (mut s, mut m) = (sum.iter().sum::<f32>(), min.iter().copied().fold(f32::INFINITY, f32::min));
    for &x in rest {
        s += x;
        m = m.min(x);
    }
    (s, m)
}

/// Cosine of two equal-length vectors, 0 if either is zero; eight lanes so it vectorises.
fn cosine(a: &[f32], b: &[f32]) -> f64 {
    let (mut ab, mut aa, mut bb) = ([0.0f32; 8], [0.0f32; 8], [0.0f32; 8]);
    let (ca, cb) = (a.chunks_exact(8), b.chunks_exact(8));
    let (ra, rb) = (ca.remainder(), cb.remainder());
    for (x, y) in ca.zip(cb) {
        for l in 0..8 {
            ab[l] += x[l] * y[l];
            aa[l] += x[l] * x[l];
            bb[l] += y[l] * y[l];
        }
    }
    let (mut sab, mut saa, mut sbb): (f32, f32, f32) = (ab.iter().sum(), aa.iter().sum(), bb.iter().sum());
    for (x, y) in ra.iter().zip(rb) {
        sab += x * y;
        saa += x * x;
        sbb += y * y;
    }
    if saa <= 0.0 || sbb <= 0.0 {
        return 0.0;
    }
    (sab / (saa.sqrt() * sbb.sqrt())) as f64
}

/// Offset of a parabola's vertex through (−1, a), (0, b), (1, c), within ±0.5.
fn parabola_peak(a: f64, b: f64, c: f64) -> f64 {
    let d = a - 2.0 * b + c;
    if d >= 0.0 {
        return 0.0;
    }
    (0.5 * (a - c) / d).clamp(-0.5, 0.5)
}

/// The range shift: the best cosine of the two frames' log range profiles over the
/// estimation FOV (each computed once per frame; a 15° step leaves 5/6 of the FOV shared).
fn range_shift(previous: &FrameSummary, current: &FrameSummary, options: &StitchOptions) -> f64 {
    let (prev, cur) = (&previous.profile, &current.profile);
    let n = cur.len() as isize;
    let m = options.max_range_shift_bins as isize;
    let score = |s: isize| {
        let (r0, r1) = (0.max(-s), n.min(n - s));
        if r1 <= r0 {
            return 0.0;
        }
        cosine(&prev[(r0 + s) as usize..(r1 + s) as usize], &cur[r0 as usize..r1 as usize])
    };
    let scores: Vec<f64> = (-m..=m).map(score).collect();
    let Some((i, _)) = scores.iter().enumerate().max_by(|a, b| a.1.total_cmp(b.1)) else { return 0.0 };
    let frac = if i > 0 && i + 1 < scores.len() { parabola_peak(scores[i - 1], scores[i], scores[i + 1]) } else { 0.0 };
    (i as isize - m) as f64 + frac
}

/// One frame's place in a cycle.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct CycleStep {
    /// 0-based index of the frame among all frames pushed.
    pub frame: u64,
    /// Offset from the previous frame as used (estimated, or the fallback).
    pub offset: OffsetEstimate,
    /// Whether the offset came from a fallback (turntable reading, or the previous step)
    /// because the estimate was not confident; `None` for the cycle's first frame.
    pub fallback: Option<Fallback>,
    /// The turntable's reading for this frame, when given, degrees.
    pub turntable_deg: Option<f64>,
}

/// What stood in for an unconfident estimate.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Fallback {
    /// The turntable's own reading.
    Turntable,
    /// The previous frame's rotation (the platform's speed changes slowly).
    PreviousStep,
}

/// A rotation cycle stitched into one heatmap.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Panorama {
    /// Rows: uniform in azimuth over 360°; row p is centred at φ = 180° − (p + ½)·360°/rows
    /// (φ counter-clockwise from the vehicle's forward direction, so row 0 is behind on the
    /// left, the middle rows ahead, as a heatmap's row 0 is its left edge).
    pub rows: usize,
    /// Range bins (the first ones of each frame).
    pub range_bins: usize,
    /// `rows × range_bins` linear values, the frames' own scale; cells no frame sees are 0.
    pub values: Vec<f32>,
    /// RP-HC or FS-HC.
    pub method: StitchMethod,
    /// Max or mean.
    pub blend: Blend,
    /// +1 counter-clockwise, −1 clockwise.
    pub direction: i8,
    /// Each frame, first to last.
    pub steps: Vec<CycleStep>,
    /// Azimuth each frame's boresight was placed at, degrees (vehicle frame, 0 = forward).
    pub azimuths_deg: Vec<f64>,
    /// Range shift each frame was placed with, bins.
    pub range_shifts: Vec<f64>,
}

impl Panorama {
    /// Frames in the cycle.
    pub fn frames(&self) -> usize {
        self.steps.len()
    }
    /// Azimuth span of the boresights, degrees.
    pub fn span_deg(&self) -> f64 {
        let (lo, hi) =
            self.azimuths_deg.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), &a| (l.min(a), h.max(a)));
        hi - lo
    }
    /// The first frame's index.
    pub fn first_frame(&self) -> u64 {
        self.steps.first().map_or(0, |s| s.frame)
    }
    /// The middle frame's index (the panorama's place).
    pub fn middle_frame(&self) -> u64 {
        self.steps[self.steps.len() / 2].frame
    }
    /// Azimuth of row `p`, degrees.
    pub fn row_azimuth_deg(rows: usize, p: usize) -> f64 {
        180.0 - (p as f64 + 0.5) * 360.0 / rows as f64
    }
}

/// Counters of what the stitcher did.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct StitchCounters {
    /// Frames pushed.
    pub frames: u64,
    /// Offsets estimated.
    pub estimates: u64,
    /// Unconfident estimates replaced by the turntable's reading.
    pub turntable_fallbacks: u64,
    /// Unconfident estimates replaced by the previous step.
    pub previous_step_fallbacks: u64,
    /// Panoramas made.
    pub panoramas: u64,
    /// Cycles closed without a panorama (spanning less than `min_cycle_deg`).
    pub short_cycles: u64,
}

/// A frame kept for the cycle: shared between the cycle and the last-frame slot (no copy).
struct Stored {
    summary: Arc<FrameSummary>,
    step: CycleStep,
}

/// Push heatmaps one frame at a time (with the turntable's angle when known); a [`Panorama`]
/// comes out whenever a rotation cycle completes.
pub struct Stitcher {
    options: StitchOptions,
    /// The last frame pushed (the anchor of the next cycle while nothing moves).
    last: Option<Stored>,
    /// The current cycle's frames, when one is under way, and its direction.
    cycle: Vec<Stored>,
    direction: i8,
    last_rotation: f64,
    counters: StitchCounters,
}

impl std::fmt::Debug for Stitcher {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Stitcher")
            .field("options", &self.options)
            .field("cycle_frames", &self.cycle.len())
            .field("counters", &self.counters)
            .finish_non_exhaustive()
    }
}

impl Stitcher {
    /// A stitcher with these options.
    pub fn new(options: StitchOptions) -> Result<Self, StitchError> {
        options.check()?;
        Ok(Stitcher {
            options,
            last: None,
            cycle: Vec::new(),
            direction: 0,
            last_rotation: 0.0,
            counters: StitchCounters::default(),
        })
    }

    /// The options.
    pub fn options(&self) -> &StitchOptions {
        &self.options
    }

    /// What it has done so far.
    pub fn counters(&self) -> &StitchCounters {
        &self.counters
    }

    /// Frames in the cycle under way (0 while the turntable stands).
    pub fn cycle_frames(&self) -> usize {
        self.cycle.len()
    }

    /// The panorama of the cycle under way so far (for a display that shows it growing), or
    /// `None` while no cycle is under way.
    pub fn partial(&self) -> Option<Panorama> {
        (self.cycle.len() >= 2).then(|| self.assemble(&self.cycle))
    }

    /// Push the next frame's heatmap and, when known, the turntable's angle at that frame
    /// (degrees, counter-clockwise positive; used only when the estimate is not confident,
    /// and to narrow its search). Returns the panorama of a cycle this frame completes.
    pub fn push(&mut self, heatmap: &Heatmap, turntable_deg: Option<f64>) -> Result<Option<Panorama>, StitchError> {
        let frame = self.counters.frames;
        let bad = |what: String| StitchError::Frame { frame, what };
        if let Some(t) = turntable_deg
            && !t.is_finite()
        {
            return Err(bad(format!("turntable angle {t} is not finite")));
        }
        let summary = Arc::new(FrameSummary::new(heatmap, &self.options).map_err(bad)?);
        if let Some(last) = &self.last
            && last.summary.angle_bins != summary.angle_bins
        {
            return Err(bad(format!(
                "{} angle bins after frames of {}: one stitcher takes one heatmap size",
                summary.angle_bins, last.summary.angle_bins
            )));
        }
        self.counters.frames += 1;
        let Some(last) = self.last.take() else {
            let step = CycleStep { frame, offset: zero_offset(), fallback: None, turntable_deg };
            self.last = Some(Stored { summary, step });
            return Ok(None);
        };
        let prior = turntable_deg.zip(last.step.turntable_deg).map(|(t, p)| t - p);
        let (centre, window) = match prior {
            Some(d) => (d, self.options.prior_window_deg),
            None => (0.0, self.options.max_step_deg),
        };
        let mut offset = estimate_offset(&last.summary, &summary, &self.options, centre, window);
        self.counters.estimates += 1;
        let fallback = if offset.confident {
            None
        } else if let Some(d) = prior {
            self.counters.turntable_fallbacks += 1;
            offset.angle_deg = d;
            Some(Fallback::Turntable)
        } else {
            self.counters.previous_step_fallbacks += 1;
            offset.angle_deg = self.last_rotation;
            Some(Fallback::PreviousStep)
        };
        self.last_rotation = offset.angle_deg;
        let step = CycleStep { frame, offset, fallback, turntable_deg };
        let moving = offset.angle_deg.abs() >= self.options.dwell_deg;
        let sign: i8 = if offset.angle_deg > 0.0 { 1 } else { -1 };
        let mut done = None;
        if !self.cycle.is_empty()
            && (!moving || sign != self.direction || self.cycle.len() >= self.options.max_cycle_frames)
        {
            if !moving {
                // The first frame at rest is the sweep's end stop: it closes the cycle, so a
                // cycle runs from stop to stop and its middle is the sweep's.
                self.cycle.push(Stored { summary: Arc::clone(&summary), step });
            }
            done = self.close_cycle();
        }
        if moving {
            if self.cycle.is_empty() {
                // The cycle starts at the frame before the first moving step (the end stop).
                let anchor = Stored {
                    summary: Arc::clone(&last.summary),
                    step: CycleStep { offset: zero_offset(), fallback: None, ..last.step },
                };
                self.cycle.push(anchor);
                self.direction = sign;
            }
            self.cycle.push(Stored { summary: Arc::clone(&summary), step });
        }
        self.last = Some(Stored { summary, step });
        Ok(done)
    }

    /// Close the cycle under way now (the end of a recording): its panorama, if it spans
    /// enough.
    pub fn finish(&mut self) -> Option<Panorama> {
        self.close_cycle()
    }

    fn close_cycle(&mut self) -> Option<Panorama> {
        let frames = std::mem::take(&mut self.cycle);
        if frames.len() < 2 {
            return None;
        }
        let panorama = self.assemble(&frames);
        if panorama.span_deg() + 1e-9 < self.options.min_cycle_deg {
            self.counters.short_cycles += 1;
            return None;
        }
        self.counters.panoramas += 1;
        Some(panorama)
    }

    fn assemble(&self, frames: &[Stored]) -> Panorama {
        let o = &self.options;
        let direction = self.direction;
        let mut azimuths = Vec::with_capacity(frames.len());
        let mut shifts = Vec::with_capacity(frames.len());
        let (mut psi, mut rho) = (0.0f64, 0.0f64);
        for (j, f) in frames.iter().enumerate() {
            if j > 0 {
                psi += match o.method {
                    StitchMethod::Relative => f.step.offset.angle_deg,
                    StitchMethod::Fixed => direction as f64 * o.fixed_step_deg,
                };
                rho += f.step.offset.range_bins;
            }
            azimuths.push(psi);
            shifts.push(rho);
        }
        // Anchor: the sweep is symmetric about the vehicle's forward direction.
        let (lo, hi) = azimuths.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), &a| (l.min(a), h.max(a)));
        let mid = 0.5 * (lo + hi);
        azimuths.iter_mut().for_each(|a| *a -= mid);
        // Range: relative to the middle frame, where the panorama's place is taken.
        let rho_mid = shifts[shifts.len() / 2];
        shifts.iter_mut().for_each(|r| *r -= rho_mid);

        let (rows, r) = (o.panorama_rows, o.range_bins);
        let mut values = vec![0.0f32; rows * r];
        let mut counts = vec![0u16; if o.blend == Blend::Mean { rows * r } else { 0 }];
        for (f, (&psi, &rho)) in frames.iter().zip(azimuths.iter().zip(&shifts)) {
            // A target this frame saw at bin k sits at k + ρ in the middle frame's ranges.
            let shift = rho.round() as isize;
            for p in 0..rows {
                let theta = wrap_deg(Panorama::row_azimuth_deg(rows, p) - psi);
                if theta.abs() > o.frame_half_fov_deg {
                    continue;
                }
                let (lo, hi, w) = f.summary.rows_at(theta.to_radians().sin());
                // Panorama bins k whose source bin k − shift exists.
                let k0 = shift.max(0) as usize;
                let k1 = ((r as isize + shift).min(r as isize)).max(0) as usize;
                if k1 <= k0 {
                    continue;
                }
                let s0 = (k0 as isize - shift) as usize;
                let n = k1 - k0;
                let row = &mut values[p * r + k0..p * r + k1];
                let (lo, hi) = (&lo[s0..s0 + n], &hi[s0..s0 + n]);
                match o.blend {
                    Blend::Max => {
                        for ((cell, a), b) in row.iter_mut().zip(lo).zip(hi) {
                            *cell = cell.max(a + (b - a) * w);
                        }
                    }
                    Blend::Mean => {
                        for ((cell, a), b) in row.iter_mut().zip(lo).zip(hi) {
                            *cell += a + (b - a) * w;
                        }
                        counts[p * r + k0..p * r + k1].iter_mut().for_each(|c| *c += 1);
                    }
                }
            }
        }
        if o.blend == Blend::Mean {
            for (v, &c) in values.iter_mut().zip(&counts) {
                if c > 0 {
                    *v /= c as f32;
                }
            }
        }
        Panorama {
            rows,
            range_bins: r,
            values,
            method: o.method,
            blend: o.blend,
            direction,
            steps: frames.iter().map(|f| f.step).collect(),
            azimuths_deg: azimuths,
            range_shifts: shifts,
        }
    }
}

fn zero_offset() -> OffsetEstimate {
    OffsetEstimate { angle_deg: 0.0, range_bins: 0.0, similarity: 1.0, contrast: 0.0, confident: true }
}

/// `deg` in (−180, 180].
fn wrap_deg(deg: f64) -> f64 {
    let w = deg.rem_euclid(360.0);
    if w > 180.0 { w - 360.0 } else { w }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wrap_and_parabola() {
        assert_eq!(wrap_deg(190.0), -170.0);
        assert_eq!(wrap_deg(-180.0), 180.0);
        // Vertex of −(x − 0.3)²: samples at −1, 0, 1.
        let f = |x: f64| -(x - 0.3) * (x - 0.3);
        assert!((parabola_peak(f(-1.0), f(0.0), f(1.0)) - 0.3).abs() < 1e-12);
    }

    #[test]
    fn the_fast_log_is_the_log() {
        let mut worst = 0.0f64;
        let mut x = 0.0f32;
        while x < 1e6 {
            let want = f64::from(x).ln_1p();
            worst = worst.max((f64::from(fast_ln_1p(x)) - want).abs() / want.max(1.0));
            x = x * 1.013 + 1e-4;
        }
        assert!(worst < 2e-5, "worst relative error {worst}");
        assert_eq!(fast_ln_1p(0.0), 0.0);
    }

    #[test]
    fn bad_options_are_refused() {
        let o = StitchOptions { max_step_deg: 150.0, ..StitchOptions::default() };
        assert!(matches!(Stitcher::new(o), Err(StitchError::Options(m)) if m.contains("max_step_deg")));
        let o = StitchOptions { grid_step_deg: f64::NAN, ..StitchOptions::default() };
        assert!(Stitcher::new(o).is_err());
    }
}
