//! The range–azimuth heatmap of mmPlace (paper Eq. 3):
//! H = | Σ_chirps FFT_antennas( FFT_samples( I ) ) |.
//!
//! FFTs are linear, so the chirp sum is taken first, on the raw integer words: one range FFT per
//! virtual antenna and one zero-padded angle FFT per range bin give exactly the same H as the
//! per-chirp formula at a fraction of the cost. A [`HeatmapPlan`] is built once per
//! configuration and reused; computing a frame allocates nothing.
//!
//! # Layout and axes
//! The output is `[angle][range]`, row-major, angle fftshifted so boresight is row `A/2`.
//! Geometry convention: virtual antenna v sits at v·λ/2 along the radar's +y axis (to the
//! left when looking along boresight, x forward, z up), so a target at azimuth θ (positive to
//! the left, counter-clockwise) gives element phases −π·v·sin θ. Row `i` then holds
//! sin θ = 2·(A/2 − i)/A: **row 0 is the far left (+90°), the last row the right**. Column `k`
//! is range k·c·f_s/(2·S·N_fft). Rows are uniform in sin θ, not in θ.

use std::sync::Arc;

use num_complex::Complex32;
use rustfft::{Fft, FftPlanner};
use serde::{Deserialize, Serialize};
use thiserror::Error;

use crate::capture::{FrameLayout, RawFrame};
use crate::config::RadarConfig;

/// Taper applied over the ADC samples before the range FFT.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Window {
    /// No window (the paper's formula).
    #[default]
    None,
    /// Symmetric Hann, 0.5 − 0.5·cos(2πn/(N−1)).
    Hann,
    /// Symmetric Blackman, 0.42 − 0.5·cos(2πn/(N−1)) + 0.08·cos(4πn/(N−1)).
    Blackman,
}

impl Window {
    pub(crate) fn coefficients(self, n: usize) -> Vec<f32> {
        let denom = (n.max(2) - 1) as f64;
        (0..n)
            .map(|i| {
                let x = 2.0 * std::f64::consts::PI * i as f64 / denom;
                (match self {
                    Window::None => 1.0,
                    Window::Hann => 0.5 - 0.5 * x.cos(),
                    Window::Blackman => 0.42 - 0.5 * x.cos() + 0.08 * (2.0 * x).cos(),
                }) as f32
            })
            .collect()
    }
}

/// How the chirps of a frame are combined.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Integration {
    /// |Σ_chirps ·|: the paper's coherent sum (the zero-Doppler bin).
    #[default]
    Coherent,
    /// Σ_chirps |·|: non-coherent, keeps moving targets (an ablation; one FFT set per loop).
    NonCoherent,
}

/// Value scale of the output.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Scale {
    /// Magnitude.
    #[default]
    Linear,
    /// 20·log10(magnitude), dB.
    Decibel,
}

/// Per-frame normalisation.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Normalisation {
    /// Raw values.
    #[default]
    None,
    /// Divide by the frame's maximum (mmPlace's loader); in dB, subtract it.
    FrameMax,
}

/// Heatmap settings. The defaults are the paper's: 64 × 768, no window, coherent, linear.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct HeatmapOptions {
    /// Angle FFT size: the virtual antennas zero-padded to this many bins (even).
    pub angle_bins: usize,
    /// Range bins kept (the first ones, a crop of the range FFT).
    pub range_bins: usize,
    /// Range FFT size; `None` = the ADC sample count rounded up to a power of two.
    pub range_fft_size: Option<usize>,
    /// Window over the samples.
    pub window: Window,
    /// Chirp combination.
    pub integration: Integration,
    /// Subtract each antenna's mean over the samples (removes the DC offset of the IF chain).
    pub remove_dc: bool,
    /// Zero this many nearest range bins (TX→RX leakage sits at about 0 m).
    pub zero_near_range_bins: usize,
    /// Complex gain per virtual antenna applied before the angle FFT (phase/gain calibration).
    pub calibration: Option<Vec<Complex32>>,
    /// Output scale.
    pub scale: Scale,
    /// Output normalisation.
    pub normalisation: Normalisation,
}

impl HeatmapOptions {
    /// The paper's range crop (768 bins), or every usable bin of the range FFT when it has fewer
    /// (the second value is then `true`, for a note to the user).
    pub fn default_range_bins(config: &RadarConfig, range_fft_size: Option<usize>) -> (usize, bool) {
        let nfft = range_fft_size.unwrap_or_else(|| config.adc_samples.next_power_of_two());
        let usable = config.usable_range_bins(nfft);
        (usable.min(768), usable < 768)
    }

    /// The paper's options, with the range crop fitted to `config`.
    pub fn for_config(config: &RadarConfig) -> Self {
        HeatmapOptions { range_bins: Self::default_range_bins(config, None).0, ..HeatmapOptions::default() }
    }
}

impl Default for HeatmapOptions {
    fn default() -> Self {
        HeatmapOptions {
            angle_bins: 64,
            range_bins: 768,
            range_fft_size: None,
            window: Window::None,
            integration: Integration::Coherent,
            remove_dc: false,
            zero_near_range_bins: 0,
            calibration: None,
            scale: Scale::Linear,
            normalisation: Normalisation::None,
        }
    }
}

/// Why a heatmap cannot be made.
#[derive(Debug, Clone, PartialEq, Error)]
#[non_exhaustive]
pub enum HeatmapError {
    /// Options that do not fit the radar configuration.
    #[error("heatmap options: {0}")]
    Options(String),
    /// The configuration is invalid.
    #[error(transparent)]
    Config(#[from] crate::config::ConfigError),
    /// A frame of the wrong size.
    #[error("frame has {got} words, the configuration needs {expected}")]
    FrameSize {
        /// Words given.
        got: usize,
        /// Words expected.
        expected: usize,
    },
    /// An output buffer of the wrong shape.
    #[error("output heatmap is {got_angle}×{got_range}, the plan makes {angle}×{range}")]
    OutputShape {
        /// Rows given.
        got_angle: usize,
        /// Columns given.
        got_range: usize,
        /// Rows expected.
        angle: usize,
        /// Columns expected.
        range: usize,
    },
    /// Input data that are not finite.
    #[error("{what} is not finite at index {index}")]
    NotFinite {
        /// Which input.
        what: &'static str,
        /// First bad index.
        index: usize,
    },
}

/// Physical coordinates of the heatmap's rows and columns.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct HeatmapAxes {
    /// Range of each column, m.
    pub range_m: Vec<f64>,
    /// sin θ of each row (θ positive to the left), from +1 at row 0 down to −1 + 2/A.
    pub azimuth_sin: Vec<f64>,
}

impl HeatmapAxes {
    /// Azimuth of each row, radians (positive to the left).
    pub fn azimuth_rad(&self) -> Vec<f64> {
        self.azimuth_sin.iter().map(|s| s.clamp(-1.0, 1.0).asin()).collect()
    }
    /// Azimuth of each row, degrees (positive to the left).
    pub fn azimuth_deg(&self) -> Vec<f64> {
        self.azimuth_rad().into_iter().map(f64::to_degrees).collect()
    }
    /// Row whose sin θ is nearest to `sin_theta`.
    pub fn row_of_sin(&self, sin_theta: f64) -> usize {
        let a = self.azimuth_sin.len() as f64;
        ((a / 2.0 - sin_theta * a / 2.0).round().max(0.0) as usize).min(self.azimuth_sin.len() - 1)
    }
    /// Column nearest to `range_m`.
    pub fn column_of_range(&self, range_m: f64) -> usize {
        let spacing = self.range_m.get(1).copied().unwrap_or(1.0);
        ((range_m / spacing).round().max(0.0) as usize).min(self.range_m.len() - 1)
    }
}

/// A range–azimuth heatmap, `[angle][range]` row-major.
#[derive(Debug, Clone, PartialEq)]
pub struct Heatmap {
    /// Rows.
    pub angle_bins: usize,
    /// Columns.
    pub range_bins: usize,
    /// `angle_bins × range_bins` values.
    pub values: Vec<f32>,
}

impl Heatmap {
    /// An all-zero heatmap.
    pub fn zeros(angle_bins: usize, range_bins: usize) -> Self {
        Heatmap { angle_bins, range_bins, values: vec![0.0; angle_bins * range_bins] }
    }
    /// Value at row `angle`, column `range`.
    pub fn get(&self, angle: usize, range: usize) -> f32 {
        self.values[angle * self.range_bins + range]
    }
    /// (row, column) of the largest value.
    pub fn argmax(&self) -> (usize, usize) {
        let i = self.values.iter().enumerate().max_by(|a, b| a.1.total_cmp(b.1)).map_or(0, |(i, _)| i);
        (i / self.range_bins, i % self.range_bins)
    }
    /// Largest value.
    pub fn max(&self) -> f32 {
        self.values.iter().copied().fold(f32::NEG_INFINITY, f32::max)
    }

    /// The heatmap with `angle_bins` rows and the first `range_bins` columns, as a plan with
    /// those sizes would make it from the same frame: a zero-padded angle FFT of A/k bins
    /// samples the same spectrum as every k-th bin of the A-bin FFT, so rows 0, k, 2k, … are
    /// taken (boresight stays the centre row). Exact for unnormalised heatmaps; renormalise
    /// afterwards if the frame maximum matters.
    pub fn resampled(&self, angle_bins: usize, range_bins: usize) -> Result<Heatmap, HeatmapError> {
        let mut values = Vec::with_capacity(angle_bins * range_bins);
        self.resample_into(angle_bins, range_bins, &mut values)?;
        Ok(Heatmap { angle_bins, range_bins, values })
    }

    /// [`Self::resampled`]'s values into a buffer reused from frame to frame.
    pub fn resample_into(&self, angle_bins: usize, range_bins: usize, out: &mut Vec<f32>) -> Result<(), HeatmapError> {
        if angle_bins == 0
            || !self.angle_bins.is_multiple_of(angle_bins)
            || range_bins == 0
            || range_bins > self.range_bins
        {
            return Err(HeatmapError::Options(format!(
                "cannot make {angle_bins}×{range_bins} from {}×{}: angle bins must divide {} and range bins be at most {}",
                self.angle_bins, self.range_bins, self.angle_bins, self.range_bins
            )));
        }
        let k = self.angle_bins / angle_bins;
        out.clear();
        for j in 0..angle_bins {
            let row = j * k * self.range_bins;
            out.extend_from_slice(&self.values[row..row + range_bins]);
        }
        Ok(())
    }
}

/// FFT plans and buffers for one radar configuration and option set.
pub struct HeatmapPlan {
    layout: FrameLayout,
    options: HeatmapOptions,
    axes: HeatmapAxes,
    range_fft_size: usize,
    range_fft: Arc<dyn Fft<f32>>,
    angle_fft: Arc<dyn Fft<f32>>,
    window: Vec<f32>,
    calibration: Vec<Complex32>,
    /// Chirp-summed raw words, one chirp block per transmitter.
    acc: Vec<i32>,
    /// One decoded chirp block, `[rx][sample]`.
    chirp: Vec<Complex32>,
    /// Range spectra, `[virtual antenna][range FFT bin]`.
    range: Vec<Complex32>,
    /// Angle spectra, `[range bin][angle bin]`.
    angle: Vec<Complex32>,
    scratch: Vec<Complex32>,
}

impl std::fmt::Debug for HeatmapPlan {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("HeatmapPlan")
            .field("options", &self.options)
            .field("range_fft_size", &self.range_fft_size)
            .finish_non_exhaustive()
    }
}

impl HeatmapPlan {
    /// Plan heatmaps of `options` for captures made with `config`.
    pub fn new(config: &RadarConfig, options: &HeatmapOptions) -> Result<Self, HeatmapError> {
        let layout = FrameLayout::new(config).map_err(|e| match e {
            crate::capture::CaptureError::Config(c) => HeatmapError::Config(c),
            other => HeatmapError::Options(other.to_string()),
        })?;
        let bad = |m: String| Err(HeatmapError::Options(m));
        // The angle FFT needs a uniform λ/2 array: contiguous receivers, and with two
        // transmitters (2λ apart) all four receivers, so TX2's elements continue TX1's.
        let rx_bits = config.rx_mask >> config.rx_mask.trailing_zeros();
        if rx_bits & (rx_bits + 1) != 0 {
            return bad(format!(
                "RX mask {:#06b} leaves a hole in the array; the angle FFT needs adjacent receivers",
                config.rx_mask
            ));
        }
        if layout.tx_count() > 2 || (layout.tx_count() == 2 && layout.rx() != 4) {
            return bad(format!(
                "{} transmitters with {} receivers do not form a uniform λ/2 array (TDM needs TX 2λ apart and all 4 RX): \
                 use one TX, or two azimuth TX 2λ apart with all 4 RX (TX1+TX2 on xWR16xx, TX1+TX3 on \
                 xWR14xx/18xx/68xx boards)",
                layout.tx_count(),
                layout.rx()
            ));
        }
        let n = layout.samples();
        let v = layout.virtual_antennas();
        let o = options;
        let nfft = o.range_fft_size.unwrap_or_else(|| n.next_power_of_two());
        if nfft < n || nfft > 65536 {
            return bad(format!("range FFT size {nfft} must be between the {n} ADC samples and 65536"));
        }
        let usable = config.usable_range_bins(nfft);
        if o.range_bins == 0 || o.range_bins > usable {
            return bad(format!(
                "{} range bins requested; a {nfft}-point range FFT of {} data gives 1–{usable}",
                o.range_bins,
                if layout.is_complex() { "complex" } else { "real" }
            ));
        }
        if o.angle_bins < v || !o.angle_bins.is_multiple_of(2) || o.angle_bins > 4096 {
            return bad(format!(
                "{} angle bins: need an even number ≥ the {v} virtual antennas (and ≤ 4096)",
                o.angle_bins
            ));
        }
        // Each axis is bounded above; their products size the buffers (angle × range bins,
        // antennas × FFT size), which must stay far inside a 32-bit address space.
        const MAX_CELLS: usize = 1 << 24;
        if o.angle_bins.saturating_mul(o.range_bins) > MAX_CELLS || v.saturating_mul(nfft) > MAX_CELLS {
            return bad(format!(
                "{} angle × {} range bins (range FFT {nfft} × {v} antennas) is more than the {MAX_CELLS} cells a heatmap may have",
                o.angle_bins, o.range_bins
            ));
        }
        if o.zero_near_range_bins > o.range_bins {
            return bad(format!("cannot zero {} of {} range bins", o.zero_near_range_bins, o.range_bins));
        }
        let calibration = match &o.calibration {
            None => vec![Complex32::new(1.0, 0.0); v],
            Some(c) if c.len() != v => {
                return bad(format!("{} calibration coefficients for {v} virtual antennas", c.len()));
            }
            Some(c) => {
                if let Some(index) = c.iter().position(|z| !z.re.is_finite() || !z.im.is_finite()) {
                    return Err(HeatmapError::NotFinite { what: "calibration coefficient", index });
                }
                c.clone()
            }
        };
        // Each word sums loops × (chirps of one TX per loop) int16 values; keep it inside i32.
        let max_slots_per_tx = (0..layout.tx_count())
            .map(|t| (0..layout.chirps_per_loop()).filter(|&s| layout.slot_tx_rank(s) == t).count())
            .max()
            .unwrap_or(1);
        if layout.loops() * max_slots_per_tx > 65536 {
            return bad("too many chirps per transmitter to sum in 32 bits".into());
        }

        let mut planner = FftPlanner::<f32>::new();
        let range_fft = planner.plan_fft_forward(nfft);
        let angle_fft = planner.plan_fft_forward(o.angle_bins);
        let scratch_len = range_fft.get_inplace_scratch_len().max(angle_fft.get_inplace_scratch_len());
        let spacing = config.range_bin_spacing_m(nfft);
        let a = o.angle_bins;
        let axes = HeatmapAxes {
            range_m: (0..o.range_bins).map(|k| k as f64 * spacing).collect(),
            azimuth_sin: (0..a).map(|i| 2.0 * (a as f64 / 2.0 - i as f64) / a as f64).collect(),
        };
        Ok(HeatmapPlan {
            acc: vec![0; layout.tx_count() * layout.chirp_words()],
            chirp: vec![Complex32::default(); layout.rx() * n],
            range: vec![Complex32::default(); v * nfft],
            angle: vec![Complex32::default(); o.range_bins * a],
            scratch: vec![Complex32::default(); scratch_len],
            window: o.window.coefficients(n),
            calibration,
            axes,
            range_fft_size: nfft,
            range_fft,
            angle_fft,
            layout,
            options: o.clone(),
        })
    }

    /// The options this plan was built with.
    pub fn options(&self) -> &HeatmapOptions {
        &self.options
    }
    /// The capture layout.
    pub fn layout(&self) -> &FrameLayout {
        &self.layout
    }
    /// Physical axes of the output.
    pub fn axes(&self) -> &HeatmapAxes {
        &self.axes
    }
    /// Range FFT size in use.
    pub fn range_fft_size(&self) -> usize {
        self.range_fft_size
    }
    /// A zeroed output of the right shape.
    pub fn new_heatmap(&self) -> Heatmap {
        Heatmap::zeros(self.options.angle_bins, self.options.range_bins)
    }

    /// Compute the heatmap of `frame` into `out`.
    pub fn compute(&mut self, frame: &RawFrame, out: &mut Heatmap) -> Result<(), HeatmapError> {
        if frame.words.len() != self.layout.frame_words() {
            return Err(HeatmapError::FrameSize { got: frame.words.len(), expected: self.layout.frame_words() });
        }
        self.check_output(out)?;
        match self.options.integration {
            Integration::Coherent => {
                self.sum_chirps(frame);
                for t in 0..self.layout.tx_count() {
                    let cw = self.layout.chirp_words();
                    let block = &self.acc[t * cw..(t + 1) * cw];
                    self.layout.decode_chirp(block, |w| w as f32, &mut self.chirp);
                    self.load_range_input(t, false);
                }
                self.spectra_to(&mut out.values, false);
            }
            Integration::NonCoherent => {
                out.values.fill(0.0);
                for lp in 0..self.layout.loops() {
                    self.range.fill(Complex32::default());
                    for slot in 0..self.layout.chirps_per_loop() {
                        self.layout.decode_chirp(frame.chirp(&self.layout, lp, slot), f32::from, &mut self.chirp);
                        self.load_range_input(self.layout.slot_tx_rank(slot), true);
                    }
                    self.spectra_to(&mut out.values, true);
                }
            }
        }
        self.finish(out);
        Ok(())
    }

    /// Σ over loops of each transmitter's chirp words, exact in integers.
    fn sum_chirps(&mut self, frame: &RawFrame) {
        self.acc.fill(0);
        let cw = self.layout.chirp_words();
        for lp in 0..self.layout.loops() {
            for slot in 0..self.layout.chirps_per_loop() {
                let t = self.layout.slot_tx_rank(slot);
                let dst = &mut self.acc[t * cw..(t + 1) * cw];
                for (acc, &w) in dst.iter_mut().zip(frame.chirp(&self.layout, lp, slot)) {
                    *acc += i32::from(w);
                }
            }
        }
    }

    /// Put the decoded chirp of transmitter rank `t` into the range FFT input, windowed,
    /// DC-removed and zero-padded; added to what is there when `accumulate` (a TX may fire
    /// several chirps in one loop).
    fn load_range_input(&mut self, t: usize, accumulate: bool) {
        let (n, nfft, rx) = (self.layout.samples(), self.range_fft_size, self.layout.rx());
        for r in 0..rx {
            let v = t * rx + r;
            let src = &self.chirp[r * n..(r + 1) * n];
            let mean =
                if self.options.remove_dc { src.iter().sum::<Complex32>() / n as f32 } else { Complex32::default() };
            let dst = &mut self.range[v * nfft..(v + 1) * nfft];
            for ((d, &s), &w) in dst.iter_mut().zip(src).zip(&self.window) {
                let x = (s - mean) * w;
                *d = if accumulate { *d + x } else { x };
            }
            if !accumulate {
                dst[n..].fill(Complex32::default());
            }
        }
    }

    /// The heatmap of range spectra computed elsewhere — the TI demo's UART TLV 4, the
    /// zero-Doppler range FFT of every virtual antenna — through the same calibration, angle FFT
    /// and conventions as [`Self::compute`]. `spectra` is `[range bin][virtual antenna]` (the
    /// TLV's order) with at least `range_bins` range bins; the first `range_bins` are used.
    pub fn compute_from_range_spectra(&mut self, spectra: &[Complex32], out: &mut Heatmap) -> Result<(), HeatmapError> {
        self.check_output(out)?;
        let (a, r, v) = (self.options.angle_bins, self.options.range_bins, self.layout.virtual_antennas());
        if !spectra.len().is_multiple_of(v) || spectra.len() / v < r {
            return Err(HeatmapError::Options(format!(
                "{} range-spectrum values: need {v} virtual antennas × at least {r} range bins",
                spectra.len()
            )));
        }
        for k in 0..r {
            let row = &mut self.angle[k * a..(k + 1) * a];
            for (ant, slot) in row[..v].iter_mut().enumerate() {
                *slot = spectra[k * v + ant] * self.calibration[ant];
            }
            row[v..].fill(Complex32::default());
        }
        self.angle_to(&mut out.values, false);
        self.finish(out);
        Ok(())
    }

    fn check_output(&self, out: &Heatmap) -> Result<(), HeatmapError> {
        let (a, r) = (self.options.angle_bins, self.options.range_bins);
        if out.angle_bins != a || out.range_bins != r || out.values.len() != a * r {
            return Err(HeatmapError::OutputShape {
                got_angle: out.angle_bins,
                got_range: out.range_bins,
                angle: a,
                range: r,
            });
        }
        Ok(())
    }

    /// Range FFTs, calibration, angle FFTs, magnitude into `out` (`[angle][range]`, fftshifted);
    /// adds to `out` when `accumulate`.
    fn spectra_to(&mut self, out: &mut [f32], accumulate: bool) {
        let (nfft, a, r, v) =
            (self.range_fft_size, self.options.angle_bins, self.options.range_bins, self.layout.virtual_antennas());
        self.range_fft.process_with_scratch(&mut self.range, &mut self.scratch);
        for k in 0..r {
            let row = &mut self.angle[k * a..(k + 1) * a];
            for (ant, slot) in row[..v].iter_mut().enumerate() {
                *slot = self.range[ant * nfft + k] * self.calibration[ant];
            }
            row[v..].fill(Complex32::default());
        }
        self.angle_to(out, accumulate);
    }

    /// Angle FFTs of the loaded rows, magnitude into `out`, fftshifted.
    fn angle_to(&mut self, out: &mut [f32], accumulate: bool) {
        let (a, r) = (self.options.angle_bins, self.options.range_bins);
        self.angle_fft.process_with_scratch(&mut self.angle, &mut self.scratch);
        let half = a / 2;
        for k in 0..r {
            let spectrum = &self.angle[k * a..(k + 1) * a];
            for (i, &z) in spectrum[half..].iter().chain(&spectrum[..half]).enumerate() {
                let m = z.norm_sqr().sqrt();
                let cell = &mut out[i * r + k];
                *cell = if accumulate { *cell + m } else { m };
            }
        }
    }

    fn finish(&self, out: &mut Heatmap) {
        let (r, zero) = (out.range_bins, self.options.zero_near_range_bins);
        if zero > 0 {
            for row in out.values.chunks_exact_mut(r) {
                row[..zero].fill(0.0);
            }
        }
        if self.options.normalisation == Normalisation::FrameMax {
            let max = out.max();
            if max > 0.0 {
                let inv = 1.0 / max;
                out.values.iter_mut().for_each(|x| *x *= inv);
            }
        }
        if self.options.scale == Scale::Decibel {
            out.values.iter_mut().for_each(|x| *x = 20.0 * x.max(f32::MIN_POSITIVE).log10());
        }
    }
}
