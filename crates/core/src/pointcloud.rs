//! IF → 2-D point cloud, as the point-cloud baselines of mmPlace's comparison made it (the paper,
//! Sec. IV-C, "following OpenRadar"): range FFT with a Blackman window, detection by
//! cell-averaging CFAR, angle of arrival from the virtual antennas, z = 0; then a few consecutive
//! frames moved by the odometry into the last one's coordinates ([`accumulate`]).
//!
//! Two detection paths ([`Detection`]):
//! - **range–Doppler** (OpenRadar's `doppler_processing` + `ca_`): a Hamming-windowed Doppler FFT
//!   over the loops, the detection matrix Σ_antennas log2|·| as `[range][Doppler]`, CA-CFAR along
//!   Doppler (guard 4, noise 16, +1.5) and along range (guard 4, noise 16, +2.5), both wrapping;
//!   the angle of each detection from its 8-antenna vector (zero-padded FFT peak, or Bartlett /
//!   Capon). With only 2 loops per frame (the benchmark's configuration, made for the heatmap)
//!   the Doppler axis has 2 bins: the Doppler CFAR's "noise" is then the mean of the cell and its
//!   only neighbour, so it keeps the cell that holds most of the energy of its range bin, and
//!   each range bin gives at most one or two points — every object at one range collapses into
//!   one angle;
//! - **range–azimuth** (the default): the same CA-CFAR on log2 of the zero-Doppler range–azimuth
//!   map (Blackman in range, chirps summed coherently, zero-padded angle FFT), along range
//!   (guard 4, noise 16, +2.5) and along azimuth (guard 4, noise 16, +1.5, wrapping: the angle
//!   FFT is periodic in sin θ). It resolves several objects at one range, which the 2-bin
//!   Doppler axis cannot, so the point-cloud baselines are not handicapped by a configuration
//!   that has no Doppler resolution.
//!
//! Coordinates follow the heatmap's: x forward (boresight), y to the left, azimuth θ positive to
//! the left, element phases −π·v·sin θ.

use std::sync::Arc;

use nalgebra::{DMatrix, DVector};
use num_complex::Complex32;
use rustfft::{Fft, FftPlanner};
use serde::{Deserialize, Serialize};
use thiserror::Error;

use crate::capture::{FrameLayout, RawFrame};
use crate::config::RadarConfig;
use crate::heatmap::{Heatmap, HeatmapOptions, HeatmapPlan, Window};
use crate::pose::Pose;

/// One detection: a point in the radar's plane (z = 0).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Point {
    /// Forward, m.
    pub x_m: f32,
    /// Left, m.
    pub y_m: f32,
    /// Radial speed, m/s, positive moving away (the sign of TI's and the simulator's I/Q
    /// convention; 0 on the range–azimuth path, which only sees zero Doppler).
    pub velocity_m_per_s: f32,
    /// Peak over the range CFAR's noise floor, in the detection map's log2 units.
    pub snr: f32,
}

impl Point {
    /// Distance from the radar, m.
    pub fn range_m(&self) -> f32 {
        self.x_m.hypot(self.y_m)
    }
    /// Azimuth, radians, positive to the left.
    pub fn azimuth_rad(&self) -> f32 {
        self.y_m.atan2(self.x_m)
    }
}

/// Cell-averaging CFAR along one axis, as OpenRadar's `ca_`: a cell's noise floor is the mean of
/// `noise` cells on each side beyond `guard` cells, the axis taken as periodic (scipy's
/// `convolve1d(mode="wrap")`); a cell is detected when it exceeds floor + `lower_bound`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Cfar {
    /// Guard cells on each side.
    pub guard: usize,
    /// Noise cells on each side.
    pub noise: usize,
    /// Added to the noise floor (the map's units: log2 of magnitude).
    pub lower_bound: f32,
}

impl Cfar {
    /// OpenRadar's along-Doppler settings.
    pub const OPENRADAR_DOPPLER: Cfar = Cfar { guard: 4, noise: 16, lower_bound: 1.5 };
    /// OpenRadar's along-range settings.
    pub const OPENRADAR_RANGE: Cfar = Cfar { guard: 4, noise: 16, lower_bound: 2.5 };
    /// The most guard or noise cells on a side.
    pub const MAX_CELLS: usize = 4096;

    /// The noise floor of every cell of `x` into `floor` (resized).
    /// Guard and noise counts above [`Cfar::MAX_CELLS`] are taken as that many.
    pub fn noise_floor(&self, x: &[f32], floor: &mut Vec<f32>) {
        self.noise_floor_with(x, floor, &mut Vec::new());
    }

    /// [`Self::noise_floor`] with a reused buffer for the running sums.
    fn noise_floor_with(&self, x: &[f32], floor: &mut Vec<f32>, sums: &mut Vec<f64>) {
        let n = x.len();
        floor.clear();
        if n == 0 {
            return;
        }
        let (g, w) = (self.guard.min(Self::MAX_CELLS), self.noise.min(Self::MAX_CELLS));
        let reach = g + w;
        let scale = if w == 0 { 0.0 } else { 1.0 / (2 * w) as f64 };
        if n <= 2 * reach {
            // A line shorter than the kernel wraps around itself: cell by cell.
            let (n, g, w) = (n as isize, g as isize, w as isize);
            floor.extend((0..n).map(|i| {
                let mut s = 0.0f64;
                for o in g + 1..=g + w {
                    s += f64::from(x[(i - o).rem_euclid(n) as usize]) + f64::from(x[(i + o).rem_euclid(n) as usize]);
                }
                (s * scale) as f32
            }));
            return;
        }
        // Running sums over the line extended by `reach` cells on each side (wrapping): each
        // cell's two noise windows are two differences.
        sums.clear();
        sums.push(0.0);
        let mut acc = 0.0f64;
        for k in 0..n + 2 * reach {
            acc += f64::from(x[(k + n - reach) % n]);
            sums.push(acc);
        }
        floor.extend((0..n).map(|i| {
            let c = i + reach;
            let left = sums[c - g] - sums[c - reach];
            let right = sums[c + reach + 1] - sums[c + g + 1];
            ((left + right) * scale) as f32
        }));
    }

    /// Whether each cell of `x` is detected, with the floors, into `mask` and `floor`.
    pub fn detect(&self, x: &[f32], floor: &mut Vec<f32>, mask: &mut Vec<bool>) {
        self.detect_with(x, floor, mask, &mut Vec::new());
    }

    fn detect_with(&self, x: &[f32], floor: &mut Vec<f32>, mask: &mut Vec<bool>, sums: &mut Vec<f64>) {
        self.noise_floor_with(x, floor, sums);
        mask.clear();
        mask.extend(x.iter().zip(floor.iter()).map(|(&v, &f)| v > f + self.lower_bound));
    }
}

/// Which map the CFAR runs on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Detection {
    /// OpenRadar's: the range–Doppler map, then the angle of each detection.
    RangeDoppler,
    /// The zero-Doppler range–azimuth map: detections are (range, angle) cells.
    #[default]
    RangeAzimuth,
}

/// How the range–Doppler path finds a detection's angle from its virtual-antenna vector.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum AngleEstimator {
    /// Peak of the zero-padded FFT (OpenRadar's `naive_xyz` for azimuth).
    #[default]
    Fft,
    /// Peak of the Bartlett (delay-and-sum) spectrum on a 1° grid over ±90°.
    Bartlett,
    /// Peak of the Capon (MVDR) spectrum on a 1° grid, the loops as snapshots, diagonal loading.
    Capon,
}

/// Point-cloud settings; the defaults are OpenRadar's, on the range–azimuth map.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PointCloudOptions {
    /// Detection map.
    pub detection: Detection,
    /// Angle estimator of the range–Doppler path.
    pub angle_estimator: AngleEstimator,
    /// Angle FFT size (zero padding of the virtual antennas).
    pub angle_bins: usize,
    /// Subtract each antenna's mean over the loops before the Doppler FFT (OpenRadar's clutter
    /// removal). Off by default: it removes every static object, which is all place recognition
    /// sees — and with 2 loops it leaves only their difference.
    pub clutter_removal: bool,
    /// CFAR along range.
    pub range_cfar: Cfar,
    /// CFAR along Doppler (range–Doppler path).
    pub doppler_cfar: Cfar,
    /// CFAR along azimuth (range–azimuth path).
    pub azimuth_cfar: Cfar,
    /// Nearer detections are dropped (TX→RX leakage; OpenRadar's `range_based_pruning` 0.5 m).
    pub min_range_m: f64,
    /// Farther detections are dropped; `None`: every usable range bin.
    pub max_range_m: Option<f64>,
}

impl Default for PointCloudOptions {
    fn default() -> Self {
        PointCloudOptions {
            detection: Detection::RangeAzimuth,
            angle_estimator: AngleEstimator::Fft,
            angle_bins: 64,
            clutter_removal: false,
            range_cfar: Cfar::OPENRADAR_RANGE,
            doppler_cfar: Cfar::OPENRADAR_DOPPLER,
            azimuth_cfar: Cfar { guard: 4, noise: 16, lower_bound: 1.5 },
            min_range_m: 0.5,
            max_range_m: None,
        }
    }
}

/// Why a point cloud cannot be made.
#[derive(Debug, Clone, PartialEq, Error)]
#[non_exhaustive]
pub enum PointCloudError {
    /// Options that do not fit the radar configuration.
    #[error("point-cloud options: {0}")]
    Options(String),
    /// The heatmap stage refused (range–azimuth path).
    #[error(transparent)]
    Heatmap(#[from] crate::heatmap::HeatmapError),
    /// A frame of the wrong size.
    #[error("frame has {got} words, the configuration needs {expected}")]
    FrameSize {
        /// Words given.
        got: usize,
        /// Words expected.
        expected: usize,
    },
}

/// Smallest magnitude taken before log2, so an empty cell is very low rather than −∞.
const MAGNITUDE_FLOOR: f32 = 1e-12;

/// Plans and buffers of one configuration; computing a frame allocates only its points.
pub struct PointCloudPlan {
    options: PointCloudOptions,
    layout: FrameLayout,
    range_fft_size: usize,
    range_bins: usize,
    range_spacing_m: f64,
    velocity_resolution: f64,
    kind: Kind,
    /// CFAR scratch: one line, its floors, mask and running sums; the 2-D pass's masks.
    scratch: Scratch,
}

#[derive(Default)]
struct Scratch {
    line: Vec<f32>,
    floor: Vec<f32>,
    mask: Vec<bool>,
    sums: Vec<f64>,
    pass: Vec<bool>,
    snr_floor: Vec<f32>,
}

enum Kind {
    RangeAzimuth { plan: Box<HeatmapPlan>, heatmap: Heatmap, log: Vec<f32> },
    RangeDoppler(Box<RangeDoppler>),
}

/// The range–Doppler path's FFT plans and cube.
struct RangeDoppler {
    nfft: usize,
    range_fft: Arc<dyn Fft<f32>>,
    doppler_fft: Arc<dyn Fft<f32>>,
    angle_fft: Arc<dyn Fft<f32>>,
    range_window: Vec<f32>,
    doppler_window: Vec<f32>,
    chirp: Vec<Complex32>,
    /// Range spectra `[loop][virtual antenna][range FFT bin]`.
    cube: Vec<Complex32>,
    /// Doppler spectra `[virtual antenna][range bin][Doppler bin]`.
    doppler: Vec<Complex32>,
    /// Detection matrix `[range bin][Doppler bin]`.
    det: Vec<f32>,
    line_c: Vec<Complex32>,
    scratch: Vec<Complex32>,
}

impl std::fmt::Debug for PointCloudPlan {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("PointCloudPlan").field("options", &self.options).finish_non_exhaustive()
    }
}

impl PointCloudPlan {
    /// Plan point clouds of `options` for captures made with `config`.
    pub fn new(config: &RadarConfig, options: &PointCloudOptions) -> Result<Self, PointCloudError> {
        let layout = FrameLayout::new(config).map_err(|e| PointCloudError::Options(e.to_string()))?;
        let o = options;
        let bad = |m: String| Err(PointCloudError::Options(m));
        if !(o.min_range_m.is_finite() && o.min_range_m >= 0.0)
            || o.max_range_m.is_some_and(|m| !m.is_finite() || m <= o.min_range_m)
        {
            return bad(format!("range limits {} – {:?} m", o.min_range_m, o.max_range_m));
        }
        let v = layout.virtual_antennas();
        if o.angle_bins < v || !o.angle_bins.is_multiple_of(2) || o.angle_bins > 4096 {
            return bad(format!(
                "{} angle bins: need an even number ≥ the {v} virtual antennas (and ≤ 4096)",
                o.angle_bins
            ));
        }
        for (name, c) in [("range", o.range_cfar), ("Doppler", o.doppler_cfar), ("azimuth", o.azimuth_cfar)] {
            if c.noise == 0 || c.guard > Cfar::MAX_CELLS || c.noise > Cfar::MAX_CELLS || !c.lower_bound.is_finite() {
                return bad(format!(
                    "{name} CFAR: {} guard, {} noise cells, bound {}: need ≥ 1 noise cell and a finite bound",
                    c.guard, c.noise, c.lower_bound
                ));
            }
        }
        let nfft = layout.samples().next_power_of_two();
        let spacing = config.range_bin_spacing_m(nfft);
        let usable = config.usable_range_bins(nfft);
        let range_bins = match o.max_range_m {
            Some(m) => ((m / spacing).floor() as usize + 1).min(usable),
            None => usable,
        };
        let kind = match o.detection {
            Detection::RangeAzimuth => {
                let heatmap_options = HeatmapOptions {
                    angle_bins: o.angle_bins,
                    range_bins,
                    window: Window::Blackman,
                    ..HeatmapOptions::default()
                };
                let plan = HeatmapPlan::new(config, &heatmap_options)?;
                let heatmap = plan.new_heatmap();
                Kind::RangeAzimuth { plan: Box::new(plan), heatmap, log: vec![0.0; o.angle_bins * range_bins] }
            }
            Detection::RangeDoppler => {
                // The same array checks as the heatmap's (a uniform λ/2 virtual array).
                HeatmapPlan::new(
                    config,
                    &HeatmapOptions { angle_bins: o.angle_bins, range_bins, ..HeatmapOptions::default() },
                )?;
                let loops = layout.loops();
                let mut planner = FftPlanner::<f32>::new();
                let range_fft = planner.plan_fft_forward(nfft);
                let doppler_fft = planner.plan_fft_forward(loops);
                let angle_fft = planner.plan_fft_forward(o.angle_bins);
                let scratch = range_fft
                    .get_inplace_scratch_len()
                    .max(doppler_fft.get_inplace_scratch_len())
                    .max(angle_fft.get_inplace_scratch_len());
                Kind::RangeDoppler(Box::new(RangeDoppler {
                    nfft,
                    range_window: Window::Blackman.coefficients(layout.samples()),
                    doppler_window: hamming(loops),
                    chirp: vec![Complex32::default(); layout.rx() * layout.samples()],
                    cube: vec![Complex32::default(); loops * v * nfft],
                    doppler: vec![Complex32::default(); v * range_bins * loops],
                    det: vec![0.0; range_bins * loops],
                    line_c: vec![Complex32::default(); o.angle_bins.max(loops)],
                    scratch: vec![Complex32::default(); scratch],
                    range_fft,
                    doppler_fft,
                    angle_fft,
                }))
            }
        };
        Ok(PointCloudPlan {
            options: o.clone(),
            layout,
            range_fft_size: nfft,
            range_bins,
            range_spacing_m: spacing,
            velocity_resolution: config.velocity_resolution_m_per_s(),
            kind,
            scratch: Scratch::default(),
        })
    }

    /// The options in use.
    pub fn options(&self) -> &PointCloudOptions {
        &self.options
    }
    /// Range FFT size.
    pub fn range_fft_size(&self) -> usize {
        self.range_fft_size
    }
    /// Range bins searched.
    pub fn range_bins(&self) -> usize {
        self.range_bins
    }
    /// Range of the farthest bin searched, m.
    pub fn max_range_m(&self) -> f64 {
        (self.range_bins - 1) as f64 * self.range_spacing_m
    }

    /// The points of `frame` into `out` (cleared first): by angle row, then range, on the
    /// range–azimuth path; by range, then Doppler bin, on the range–Doppler path.
    pub fn compute(&mut self, frame: &RawFrame, out: &mut Vec<Point>) -> Result<(), PointCloudError> {
        if frame.words.len() != self.layout.frame_words() {
            return Err(PointCloudError::FrameSize { got: frame.words.len(), expected: self.layout.frame_words() });
        }
        out.clear();
        match &mut self.kind {
            Kind::RangeAzimuth { plan, heatmap, log } => {
                plan.compute(frame, heatmap)?;
                for (l, &h) in log.iter_mut().zip(&heatmap.values) {
                    *l = h.max(MAGNITUDE_FLOOR).log2();
                }
                let (a, r) = (self.options.angle_bins, self.range_bins);
                let axes = plan.axes();
                detect_2d(
                    log,
                    (a, r),
                    self.options.azimuth_cfar,
                    self.options.range_cfar,
                    false,
                    &mut self.scratch,
                    &mut |row, col, snr| {
                        let range = axes.range_m[col];
                        if range < self.options.min_range_m {
                            return;
                        }
                        let s = axes.azimuth_sin[row].clamp(-1.0, 1.0);
                        let c = (1.0 - s * s).sqrt();
                        out.push(Point {
                            x_m: (range * c) as f32,
                            y_m: (range * s) as f32,
                            velocity_m_per_s: 0.0,
                            snr,
                        });
                    },
                );
            }
            Kind::RangeDoppler(rd) => {
                rd.spectra(&self.layout, frame, self.range_bins, self.options.clutter_removal);
                let (loops, r) = (self.layout.loops(), self.range_bins);
                let mut cells = Vec::new();
                detect_2d(
                    &rd.det,
                    (r, loops),
                    self.options.range_cfar,
                    self.options.doppler_cfar,
                    true,
                    &mut self.scratch,
                    &mut |range_bin, doppler_bin, snr| cells.push((range_bin, doppler_bin, snr)),
                );
                cells.sort_by_key(|c| (c.0, c.1));
                for (range_bin, doppler_bin, snr) in cells {
                    let range = range_bin as f64 * self.range_spacing_m;
                    if range < self.options.min_range_m {
                        continue;
                    }
                    let s = rd
                        .sin_theta(&self.layout, range_bin, doppler_bin, r, self.options.angle_estimator)
                        .clamp(-1.0, 1.0);
                    let c = (1.0 - s * s).sqrt();
                    // Doppler bins are not shifted: bin k ≥ L/2 is the negative speed k − L.
                    let k = if doppler_bin >= loops.div_ceil(2) {
                        doppler_bin as f64 - loops as f64
                    } else {
                        doppler_bin as f64
                    };
                    out.push(Point {
                        x_m: (range * c) as f32,
                        y_m: (range * s) as f32,
                        velocity_m_per_s: (k * self.velocity_resolution) as f32,
                        snr,
                    });
                }
            }
        }
        Ok(())
    }
}

/// Symmetric Hamming window (numpy's `hamming`): 0.54 − 0.46·cos(2πn/(M−1)); 1 for M = 1.
fn hamming(m: usize) -> Vec<f32> {
    if m == 1 {
        return vec![1.0];
    }
    (0..m).map(|n| (0.54 - 0.46 * (2.0 * std::f64::consts::PI * n as f64 / (m - 1) as f64).cos()) as f32).collect()
}

/// CFAR of a `rows × cols` map along both axes (the first CFAR down each column, i.e. along
/// rows; the second along each row); a cell passing both that is also a local peak of its 3 × 3
/// neighbourhood (both axes wrapping) is reported with its value above the range CFAR's floor
/// (OpenRadar's SNR): the first CFAR's when `snr_along_rows`, else the second's.
fn detect_2d(
    map: &[f32],
    (rows, cols): (usize, usize),
    along_rows: Cfar,
    along_cols: Cfar,
    snr_along_rows: bool,
    scratch: &mut Scratch,
    found: &mut dyn FnMut(usize, usize, f32),
) {
    let Scratch { line, floor, mask, sums, pass, snr_floor } = scratch;
    pass.clear();
    pass.resize(rows * cols, false);
    snr_floor.clear();
    snr_floor.resize(rows * cols, 0.0);
    for c in 0..cols {
        line.clear();
        line.extend((0..rows).map(|r| map[r * cols + c]));
        along_rows.detect_with(line, floor, mask, sums);
        for (r, &m) in mask.iter().enumerate() {
            pass[r * cols + c] = m;
            if snr_along_rows {
                snr_floor[r * cols + c] = floor[r];
            }
        }
    }
    for r in 0..rows {
        let row = &map[r * cols..(r + 1) * cols];
        along_cols.detect_with(row, floor, mask, sums);
        for c in 0..cols {
            pass[r * cols + c] &= mask[c];
            if !snr_along_rows {
                snr_floor[r * cols + c] = floor[c];
            }
        }
    }
    for r in 0..rows {
        for c in 0..cols {
            let i = r * cols + c;
            if !pass[i] {
                continue;
            }
            let v = map[i];
            let peak = [rows - 1, 0, 1].iter().all(|&dr| {
                [cols - 1, 0, 1].iter().all(|&dc| {
                    let (rr, cc) = ((r + dr) % rows, (c + dc) % cols);
                    (rr == r && cc == c) || map[rr * cols + cc] < v || (map[rr * cols + cc] == v && rr * cols + cc > i)
                })
            });
            if peak {
                found(r, c, v - snr_floor[i]);
            }
        }
    }
}

impl RangeDoppler {
    /// Range FFTs of every chirp, Doppler FFTs over the loops, the detection matrix.
    fn spectra(&mut self, layout: &FrameLayout, frame: &RawFrame, range_bins: usize, clutter_removal: bool) {
        let (n, rx, v, loops, nfft) =
            (layout.samples(), layout.rx(), layout.virtual_antennas(), layout.loops(), self.nfft);
        self.cube.fill(Complex32::default());
        for lp in 0..loops {
            for slot in 0..layout.chirps_per_loop() {
                layout.decode_chirp(frame.chirp(layout, lp, slot), f32::from, &mut self.chirp);
                let t = layout.slot_tx_rank(slot);
                for r in 0..rx {
                    let dst = &mut self.cube[(lp * v + t * rx + r) * nfft..(lp * v + t * rx + r + 1) * nfft];
                    for ((d, &s), &w) in dst.iter_mut().zip(&self.chirp[r * n..(r + 1) * n]).zip(&self.range_window) {
                        *d += s * w;
                    }
                }
            }
            let block = &mut self.cube[lp * v * nfft..(lp + 1) * v * nfft];
            self.range_fft.process_with_scratch(block, &mut self.scratch);
        }
        self.det.fill(0.0);
        for ant in 0..v {
            for k in 0..range_bins {
                let line = &mut self.line_c[..loops];
                for (lp, slot) in line.iter_mut().enumerate() {
                    *slot = self.cube[(lp * v + ant) * nfft + k];
                }
                if clutter_removal {
                    let mean = line.iter().sum::<Complex32>() / loops as f32;
                    line.iter_mut().for_each(|z| *z -= mean);
                }
                for (z, &w) in line.iter_mut().zip(&self.doppler_window) {
                    *z *= w;
                }
                self.doppler_fft.process_with_scratch(line, &mut self.scratch);
                let dst = &mut self.doppler[(ant * range_bins + k) * loops..(ant * range_bins + k + 1) * loops];
                dst.copy_from_slice(line);
                for (d, z) in self.det[k * loops..(k + 1) * loops].iter_mut().zip(dst.iter()) {
                    *d += z.norm().max(MAGNITUDE_FLOOR).log2();
                }
            }
        }
    }

    /// sin θ of the detection at (range bin, Doppler bin).
    fn sin_theta(
        &mut self,
        layout: &FrameLayout,
        range_bin: usize,
        doppler_bin: usize,
        range_bins: usize,
        estimator: AngleEstimator,
    ) -> f64 {
        let (v, loops) = (layout.virtual_antennas(), layout.loops());
        let x: Vec<Complex32> =
            (0..v).map(|ant| self.doppler[(ant * range_bins + range_bin) * loops + doppler_bin]).collect();
        match estimator {
            AngleEstimator::Fft => {
                let a = self.angle_fft.len();
                let line = &mut self.line_c[..a];
                line.fill(Complex32::default());
                line[..v].copy_from_slice(&x);
                self.angle_fft.process_with_scratch(line, &mut self.scratch);
                let k = line
                    .iter()
                    .enumerate()
                    .max_by(|p, q| p.1.norm_sqr().total_cmp(&q.1.norm_sqr()))
                    .map_or(0, |(k, _)| k);
                let k = if k >= a / 2 { k as f64 - a as f64 } else { k as f64 };
                -2.0 * k / a as f64
            }
            AngleEstimator::Bartlett => grid_peak(|s| {
                let p: Complex32 = x.iter().enumerate().map(|(i, &xi)| xi * steering(i, s).conj()).sum();
                f64::from(p.norm_sqr())
            }),
            AngleEstimator::Capon => {
                // Snapshots: the range spectrum of each loop at this range bin.
                let nfft = self.nfft;
                let mut r = DMatrix::<nalgebra::Complex<f64>>::zeros(v, v);
                for lp in 0..loops {
                    let s = DVector::from_iterator(
                        v,
                        (0..v).map(|ant| {
                            let z = self.cube[(lp * v + ant) * nfft + range_bin];
                            nalgebra::Complex::new(f64::from(z.re), f64::from(z.im))
                        }),
                    );
                    r += &s * s.adjoint();
                }
                r /= nalgebra::Complex::from(loops as f64);
                let trace: f64 = (0..v).map(|i| r[(i, i)].re).sum();
                let loading = 0.01 * trace / v as f64 + 1e-12;
                for i in 0..v {
                    r[(i, i)] += nalgebra::Complex::from(loading);
                }
                let Some(inv) = r.try_inverse() else { return 0.0 };
                grid_peak(|s| {
                    let a = DVector::from_iterator(
                        v,
                        (0..v).map(|i| {
                            let z = steering(i, s);
                            nalgebra::Complex::new(f64::from(z.re), f64::from(z.im))
                        }),
                    );
                    let d = (a.adjoint() * &inv * &a)[(0, 0)].re;
                    if d > 0.0 { 1.0 / d } else { 0.0 }
                })
            }
        }
    }
}

/// Element `i`'s phase for a target at sin θ = `s`: e^{−jπ·i·s}.
fn steering(i: usize, s: f64) -> Complex32 {
    let phase = -std::f64::consts::PI * i as f64 * s;
    Complex32::new(phase.cos() as f32, phase.sin() as f32)
}

/// sin θ of the largest value of `spectrum` on a 1° grid over −90°…90°.
fn grid_peak(spectrum: impl Fn(f64) -> f64) -> f64 {
    (-90..=90)
        .map(|d| f64::from(d).to_radians().sin())
        .map(|s| (s, spectrum(s)))
        .max_by(|a, b| a.1.total_cmp(&b.1))
        .map_or(0.0, |p| p.0)
}

/// The points of several frames, each seen from its radar pose, moved into the coordinates of
/// the radar at `into` (OpenRadar-style accumulation with the odometry for density).
pub fn accumulate<'a>(frames: impl IntoIterator<Item = (Pose, &'a [Point])>, into: Pose, out: &mut Vec<Point>) {
    out.clear();
    let (ts, tc) = into.yaw_deg.to_radians().sin_cos();
    for (pose, points) in frames {
        let (s, c) = pose.yaw_deg.to_radians().sin_cos();
        for p in points {
            let (x, y) = (f64::from(p.x_m), f64::from(p.y_m));
            let wx = pose.x_m + x * c - y * s - into.x_m;
            let wy = pose.y_m + x * s + y * c - into.y_m;
            out.push(Point { x_m: (wx * tc + wy * ts) as f32, y_m: (-wx * ts + wy * tc) as f32, ..*p });
        }
    }
}
