//! Radar configuration: one [`RadarConfig`] for every consumer (capture decoding, heatmaps,
//! simulation), read from TI mmWave CLI `.cfg` files ([`ti_cfg`]) or JSON.

pub mod load;
pub mod ti_cfg;

pub use load::{ConfigFormat, ConfigOverrides, LoadedConfig, load_radar_config};

use serde::{Deserialize, Serialize};
use thiserror::Error;

/// Speed of light in vacuum, m/s.
pub const SPEED_OF_LIGHT_M_PER_S: f64 = 299_792_458.0;

/// Which of the two 16-bit words of an I/Q pair comes first in the DCA1000 stream.
///
/// mmWave Studio (`IQSwap = 0`) writes I first; the mmWave SDK demo with LVDS streaming
/// (`adcbufCfg … SampleSwap = 1`) writes Q first.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum IqOrder {
    /// I0 I1 Q0 Q1 … (2-lane) or all-RX I then all-RX Q (4-lane).
    IFirst,
    /// Q0 Q1 I0 I1 … (2-lane) or all-RX Q then all-RX I (4-lane).
    QFirst,
}

/// ADC output format (`adcCfg` second field).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum AdcFormat {
    /// Real samples only: one int16 per sample.
    Real,
    /// Complex baseband (`complex1x`): an I and a Q int16 per sample.
    Complex1x,
    /// Complex with image-band rejection (`complex2x`); the stored layout is the same as 1x.
    Complex2x,
}

impl AdcFormat {
    /// True for both complex formats.
    pub fn is_complex(self) -> bool {
        !matches!(self, AdcFormat::Real)
    }
    /// int16 words per ADC sample.
    pub fn words_per_sample(self) -> usize {
        if self.is_complex() { 2 } else { 1 }
    }
}

/// How the DCA1000 interleaves the LVDS lanes into the file.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum LvdsLanes {
    /// xWR16xx / xWR18xx (AWR1642): per RX block, samples in groups of two I and two Q words.
    Two,
    /// xWR12xx / xWR14xx: per sample time, the I words of all RX, then their Q words.
    Four,
}

/// What the mmWave SDK sends over LVDS with each chirp (`lvdsStreamCfg`). A DCA1000 capture can be
/// decoded only when it holds plain ADC samples: no HSI header, no CP/CQ words, no software data.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LvdsStream {
    /// `enableHeader`: each chirp starts with an HSI header and is padded.
    pub hsi_header: bool,
    /// `dataFmt`: 0 no ADC data (a capture then comes from another tool, e.g. mmWave Studio),
    /// 1 ADC, 2 CP_ADC, 3 ADC_CP, 4 CP_ADC_CQ.
    pub data_format: u8,
    /// `enableSW`: the demo's processed data is streamed after the ADC data.
    pub software: bool,
}

impl Default for LvdsStream {
    /// Plain ADC samples (`lvdsStreamCfg -1 0 1 0`), which is also what mmWave Studio records.
    fn default() -> Self {
        LvdsStream { hsi_header: false, data_format: 1, software: false }
    }
}

/// Everything about the radar's chirps and frames that decoding and processing depend on.
///
/// Units are SI throughout (Hz, Hz/s, s); the `.cfg` reader converts from TI's GHz, MHz/µs, µs, ksps.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RadarConfig {
    /// Chirp start frequency f0, Hz.
    pub start_freq_hz: f64,
    /// Frequency slope S, Hz/s.
    pub slope_hz_per_s: f64,
    /// ADC sample rate, samples/s.
    pub sample_rate_hz: f64,
    /// ADC samples per chirp.
    pub adc_samples: usize,
    /// Idle time before each chirp ramp, s.
    pub idle_time_s: f64,
    /// Delay from ramp start to the first ADC sample, s.
    pub adc_start_time_s: f64,
    /// Ramp duration, s.
    pub ramp_end_time_s: f64,
    /// Loops (chirp sequences) per frame.
    pub loops_per_frame: usize,
    /// Enabled receivers, bit n = RX n+1.
    pub rx_mask: u8,
    /// Enabled transmitters, bit n = TX n+1.
    pub tx_mask: u8,
    /// TX antenna (0-based) fired by each chirp of one loop, in transmission order.
    pub chirp_tx: Vec<u8>,
    /// Frame period, s.
    pub frame_period_s: f64,
    /// Frames to send; 0 means until stopped.
    pub num_frames: u32,
    /// Word order of I and Q in the capture.
    pub iq_order: IqOrder,
    /// Real or complex ADC output.
    pub adc_format: AdcFormat,
    /// ADC resolution in bits: 12, 14 or 16.
    pub adc_bits: u8,
    /// LVDS lane layout of the capture file.
    pub lanes: LvdsLanes,
    /// First IF high-pass corner, Hz (`profileCfg` hpfCornerFreq1).
    pub hpf1_corner_hz: f64,
    /// Second IF high-pass corner, Hz (`profileCfg` hpfCornerFreq2).
    pub hpf2_corner_hz: f64,
    /// RX gain, dB.
    pub rx_gain_db: f64,
    /// What the SDK streams over LVDS besides the ADC samples (absent in older JSON: plain ADC).
    #[serde(default)]
    pub lvds_stream: LvdsStream,
}

/// Why a configuration is refused.
#[derive(Debug, Clone, PartialEq, Error)]
#[non_exhaustive]
pub enum ConfigError {
    /// A line of a `.cfg` file could not be read.
    #[error("line {line}: `{command}` field {field} ({field_name}): {reason}")]
    Field {
        /// 1-based line number.
        line: usize,
        /// The CLI command on that line.
        command: String,
        /// 1-based field position after the command.
        field: usize,
        /// The field's name in TI's documentation.
        field_name: &'static str,
        /// What is wrong with it.
        reason: String,
    },
    /// A line has the wrong number of fields.
    #[error("line {line}: `{command}` has {got} fields, expected {expected}")]
    FieldCount {
        /// 1-based line number.
        line: usize,
        /// The CLI command on that line.
        command: String,
        /// Fields present.
        got: usize,
        /// Fields required (a description, e.g. "14" or "4 or 5").
        expected: &'static str,
    },
    /// A command needed to describe the radar is missing.
    #[error("the configuration has no `{0}` line")]
    Missing(&'static str),
    /// The values are individually readable but do not describe a radar that can run.
    #[error("inconsistent configuration: {0}")]
    Inconsistent(String),
    /// The JSON form could not be read.
    #[error("radar configuration JSON: {0}")]
    Json(String),
    /// The radar runs this configuration, but a raw capture of it cannot be decoded.
    #[error("a raw capture of this configuration cannot be decoded: {0}")]
    NotDecodable(String),
}

impl RadarConfig {
    /// The AWR1642 configuration used for the paper's 64 × 768 heatmap: 1024 complex samples at
    /// 10 Msps, 30 MHz/µs (4.9 cm bins, 37 m over 768 bins), 64 loops of TX1, TX2, 4 RX, 10 Hz.
    pub fn awr1642_paper() -> Self {
        RadarConfig {
            start_freq_hz: 77e9,
            slope_hz_per_s: 30e12,
            sample_rate_hz: 10e6,
            adc_samples: 1024,
            idle_time_s: 7e-6,
            adc_start_time_s: 6e-6,
            ramp_end_time_s: 110e-6,
            loops_per_frame: 64,
            rx_mask: 0b1111,
            tx_mask: 0b11,
            chirp_tx: vec![0, 1],
            frame_period_s: 0.1,
            num_frames: 0,
            iq_order: IqOrder::IFirst,
            adc_format: AdcFormat::Complex1x,
            adc_bits: 16,
            lanes: LvdsLanes::Two,
            hpf1_corner_hz: 175e3,
            hpf2_corner_hz: 350e3,
            rx_gain_db: 30.0,
            lvds_stream: LvdsStream::default(),
        }
    }

    /// A typical mmWave SDK profile: 256 complex samples, 128 loops, TX1 and TX2, 4 RX.
    pub fn awr1642_sdk_default() -> Self {
        RadarConfig {
            slope_hz_per_s: 70e12,
            sample_rate_hz: 5.209e6,
            adc_samples: 256,
            idle_time_s: 7e-6,
            adc_start_time_s: 6e-6,
            ramp_end_time_s: 57.14e-6,
            loops_per_frame: 128,
            ..Self::awr1642_paper()
        }
    }

    /// Read the JSON form written by [`RadarConfig::to_json`], and validate it.
    pub fn from_json(text: &str) -> Result<Self, ConfigError> {
        let cfg: RadarConfig = serde_json::from_str(text).map_err(|e| ConfigError::Json(e.to_string()))?;
        cfg.validate()?;
        Ok(cfg)
    }

    /// Pretty-printed JSON.
    pub fn to_json(&self) -> String {
        // Serialising plain numbers, strings and enums cannot fail.
        serde_json::to_string_pretty(self).unwrap_or_default()
    }

    /// Refuse configurations that no radar runs or that this crate cannot decode.
    pub fn validate(&self) -> Result<(), ConfigError> {
        let bad = |msg: String| Err(ConfigError::Inconsistent(msg));
        let finite = [
            ("start frequency", self.start_freq_hz),
            ("slope", self.slope_hz_per_s),
            ("sample rate", self.sample_rate_hz),
            ("idle time", self.idle_time_s),
            ("ADC start time", self.adc_start_time_s),
            ("ramp end time", self.ramp_end_time_s),
            ("frame period", self.frame_period_s),
            ("HPF1 corner", self.hpf1_corner_hz),
            ("HPF2 corner", self.hpf2_corner_hz),
            ("RX gain", self.rx_gain_db),
        ];
        for (name, v) in finite {
            if !v.is_finite() {
                return bad(format!("{name} is {v}"));
            }
        }
        // TI's bands: 57–64 GHz (xWR6x) and 76–81 GHz (xWR1x); the whole ramp must stay inside.
        let ramp_top = self.start_freq_hz + self.slope_hz_per_s.max(0.0) * self.ramp_end_time_s.max(0.0);
        let in_band = |lo: f64, hi: f64| self.start_freq_hz >= lo * 0.999 && ramp_top <= hi * 1.001;
        if !(in_band(57e9, 64e9) || in_band(76e9, 81e9)) {
            return bad(format!(
                "the ramp runs from {:.3} to {:.3} GHz, outside the 57–64 and 76–81 GHz bands",
                self.start_freq_hz / 1e9,
                ramp_top / 1e9
            ));
        }
        if !(self.slope_hz_per_s > 0.0 && self.slope_hz_per_s <= 300e12) {
            return bad(format!("slope {:.3} MHz/µs must be in (0, 300]", self.slope_hz_per_s / 1e12));
        }
        if !(self.sample_rate_hz > 0.0 && self.sample_rate_hz <= 25e6) {
            return bad(format!("sample rate {:.1} ksps must be in (0, 25000]", self.sample_rate_hz / 1e3));
        }
        if self.adc_samples == 0 || self.adc_samples > 8192 {
            return bad(format!("{} ADC samples per chirp (must be 1–8192)", self.adc_samples));
        }
        if self.lvds_stream.data_format > 4 {
            return bad(format!(
                "LVDS data format {} (lvdsStreamCfg dataFmt must be 0–4)",
                self.lvds_stream.data_format
            ));
        }
        if self.idle_time_s < 0.0 || self.adc_start_time_s < 0.0 || self.ramp_end_time_s <= 0.0 {
            return bad("idle, ADC start and ramp end times must be non-negative (ramp end > 0)".into());
        }
        let window_end = self.adc_start_time_s + self.adc_window_s();
        if window_end > self.ramp_end_time_s * (1.0 + 1e-9) {
            return bad(format!(
                "ADC window ends at {:.2} µs (start {:.2} µs + {} samples at {:.1} ksps) after the ramp ends at {:.2} µs",
                window_end * 1e6,
                self.adc_start_time_s * 1e6,
                self.adc_samples,
                self.sample_rate_hz / 1e3,
                self.ramp_end_time_s * 1e6
            ));
        }
        let sweep = self.slope_hz_per_s * self.ramp_end_time_s;
        if sweep > 4e9 * 1.001 {
            return bad(format!("the ramp sweeps {:.2} GHz, more than the devices' 4 GHz", sweep / 1e9));
        }
        if self.rx_mask == 0 || self.rx_mask > 0b1111 {
            return bad(format!("RX mask {} must enable 1–4 receivers (1–15)", self.rx_mask));
        }
        if self.tx_mask == 0 || self.tx_mask > 0b111 {
            return bad(format!("TX mask {} enables no transmitter or one that does not exist", self.tx_mask));
        }
        if self.chirp_tx.is_empty() {
            return bad("a loop has no chirps".into());
        }
        for (slot, &tx) in self.chirp_tx.iter().enumerate() {
            if tx > 2 || self.tx_mask & (1 << tx) == 0 {
                return bad(format!(
                    "chirp {slot} fires TX{} which channelCfg's TX mask {} does not enable",
                    tx + 1,
                    self.tx_mask
                ));
            }
        }
        if self.loops_per_frame == 0 || self.loops_per_frame > 1024 {
            return bad(format!("{} loops per frame (must be 1–1024)", self.loops_per_frame));
        }
        if !matches!(self.adc_bits, 12 | 14 | 16) {
            return bad(format!("{} ADC bits (must be 12, 14 or 16)", self.adc_bits));
        }
        // In 64 bits: on wasm32 `usize` is 32 bits, and a wrapped product would pass this check.
        let frame_bytes = [
            self.num_rx(),
            self.adc_samples,
            self.adc_format.words_per_sample(),
            self.chirps_per_loop(),
            self.loops_per_frame,
            2,
        ]
        .iter()
        .fold(1u64, |acc, &f| acc.saturating_mul(f as u64));
        if frame_bytes > 256 << 20 {
            return bad(format!("a frame would take {frame_bytes} bytes, more than 256 MiB"));
        }
        if self.frame_period_s < self.active_frame_time_s() * (1.0 - 1e-9) {
            return bad(format!(
                "frame period {:.3} ms is shorter than the {:.3} ms of chirps in a frame",
                self.frame_period_s * 1e3,
                self.active_frame_time_s() * 1e3
            ));
        }
        Ok(())
    }

    /// Refuse what a DCA1000 raw capture of this configuration cannot be decoded from: an odd
    /// sample count on 2 lanes (the card interleaves complex samples in pairs; what it does with
    /// a lone last one is not documented), and LVDS streams that mix other words into the ADC
    /// samples (`lvdsStreamCfg`). Only raw captures need this; heatmaps of simulated frames and
    /// the UART path do not.
    pub fn check_raw_capture(&self) -> Result<(), ConfigError> {
        if self.lanes == LvdsLanes::Two && self.adc_format.is_complex() && !self.adc_samples.is_multiple_of(2) {
            return Err(ConfigError::NotDecodable(format!(
                "{} ADC samples per chirp is odd, and the 2-lane layout of xWR16xx/18xx/68xx captures carries \
                 complex samples in pairs",
                self.adc_samples
            )));
        }
        let s = self.lvds_stream;
        let fix = "record with `lvdsStreamCfg -1 0 1 0` (ADC only, no header, no software data)";
        if s.hsi_header {
            return Err(ConfigError::NotDecodable(format!(
                "lvdsStreamCfg enableHeader is 1: each chirp starts with an HSI header that this reader does not strip; {fix}"
            )));
        }
        if s.data_format >= 2 {
            return Err(ConfigError::NotDecodable(format!(
                "lvdsStreamCfg dataFmt is {}: chirp-profile (CP) and chirp-quality (CQ) words are mixed into the ADC \
                 samples; {fix}",
                s.data_format
            )));
        }
        if s.software {
            return Err(ConfigError::NotDecodable(format!(
                "lvdsStreamCfg enableSW is 1: the demo's processed data is interleaved with the ADC data; {fix}"
            )));
        }
        Ok(())
    }

    /// ADC sampling window T_s = N / f_s, s.
    pub fn adc_window_s(&self) -> f64 {
        self.adc_samples as f64 / self.sample_rate_hz
    }
    /// Bandwidth swept while sampling, B = S·T_s, Hz.
    pub fn sampled_bandwidth_hz(&self) -> f64 {
        self.slope_hz_per_s * self.adc_window_s()
    }
    /// Range resolution c / (2B), m.
    pub fn range_resolution_m(&self) -> f64 {
        SPEED_OF_LIGHT_M_PER_S / (2.0 * self.sampled_bandwidth_hz())
    }
    /// Range covered by one bin of an `fft_size`-point range FFT, c·f_s / (2·S·N_fft), m.
    pub fn range_bin_spacing_m(&self, fft_size: usize) -> f64 {
        SPEED_OF_LIGHT_M_PER_S * self.sample_rate_hz / (2.0 * self.slope_hz_per_s * fft_size as f64)
    }
    /// Range at the IF-bandwidth limit (TI's formula, 90 % of the IF band: f_s complex, f_s/2 real), m.
    pub fn max_range_m(&self) -> f64 {
        let if_band = if self.adc_format.is_complex() { self.sample_rate_hz } else { self.sample_rate_hz / 2.0 };
        0.9 * SPEED_OF_LIGHT_M_PER_S * if_band / (2.0 * self.slope_hz_per_s)
    }
    /// Wavelength at the centre of the ADC window, m.
    pub fn wavelength_m(&self) -> f64 {
        SPEED_OF_LIGHT_M_PER_S / self.centre_freq_hz()
    }
    /// Carrier frequency at the centre of the ADC window, Hz.
    pub fn centre_freq_hz(&self) -> f64 {
        self.start_freq_hz + self.slope_hz_per_s * (self.adc_start_time_s + self.adc_window_s() / 2.0)
    }
    /// Chirp repetition time T_c = idle + ramp, s.
    pub fn chirp_time_s(&self) -> f64 {
        self.idle_time_s + self.ramp_end_time_s
    }
    /// Time one loop takes (all its chirps), s.
    pub fn loop_time_s(&self) -> f64 {
        self.chirp_time_s() * self.chirp_tx.len() as f64
    }
    /// Time the chirps of one frame take, s.
    pub fn active_frame_time_s(&self) -> f64 {
        self.loop_time_s() * self.loops_per_frame as f64
    }
    /// Largest unambiguous radial speed λ / (4·T_loop), m/s.
    pub fn max_velocity_m_per_s(&self) -> f64 {
        self.wavelength_m() / (4.0 * self.loop_time_s())
    }
    /// Radial speed resolution λ / (2·N_loops·T_loop), m/s.
    pub fn velocity_resolution_m_per_s(&self) -> f64 {
        self.wavelength_m() / (2.0 * self.loops_per_frame as f64 * self.loop_time_s())
    }
    /// Enabled receivers.
    pub fn num_rx(&self) -> usize {
        self.rx_mask.count_ones() as usize
    }
    /// Distinct transmitters the chirps of a loop use, in antenna order.
    pub fn tx_used(&self) -> Vec<u8> {
        let mut txs: Vec<u8> = self.chirp_tx.clone();
        txs.sort_unstable();
        txs.dedup();
        txs
    }
    /// Virtual antennas = receivers × distinct transmitters; antenna v = tx_rank·N_rx + rx_rank.
    pub fn num_virtual_antennas(&self) -> usize {
        self.num_rx() * self.tx_used().len()
    }
    /// Chirps per loop.
    pub fn chirps_per_loop(&self) -> usize {
        self.chirp_tx.len()
    }
    /// int16 words one chirp occupies in the capture (all receivers).
    pub fn words_per_chirp(&self) -> usize {
        self.num_rx() * self.adc_samples * self.adc_format.words_per_sample()
    }
    /// int16 words one frame occupies in the capture.
    pub fn words_per_frame(&self) -> usize {
        self.words_per_chirp() * self.chirps_per_loop() * self.loops_per_frame
    }
    /// Bytes one frame occupies in the capture.
    pub fn frame_bytes(&self) -> usize {
        self.words_per_frame() * 2
    }
    /// Usable range bins of an `fft_size`-point range FFT: all of them for complex IF, the
    /// positive half for real IF (its spectrum is symmetric).
    pub fn usable_range_bins(&self, fft_size: usize) -> usize {
        if self.adc_format.is_complex() { fft_size } else { fft_size / 2 }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn presets_are_valid() {
        RadarConfig::awr1642_paper().validate().unwrap();
        RadarConfig::awr1642_sdk_default().validate().unwrap();
    }

    #[test]
    fn paper_preset_matches_the_design_numbers() {
        let c = RadarConfig::awr1642_paper();
        // c·fs/(2·S·N) with fs = 10 Msps, S = 30 MHz/µs, N = 1024 → 4.88 cm, 768 bins → 37.5 m.
        let spacing = c.range_bin_spacing_m(1024);
        assert!((spacing - 0.048_795).abs() < 1e-5, "{spacing}");
        assert!((spacing * 768.0 - 37.47).abs() < 0.01);
        assert_eq!(c.num_virtual_antennas(), 8);
        assert_eq!(c.frame_bytes(), 1024 * 64 * 2 * 4 * 4);
    }

    #[test]
    fn json_round_trip() {
        let c = RadarConfig::awr1642_sdk_default();
        assert_eq!(RadarConfig::from_json(&c.to_json()).unwrap(), c);
    }

    #[test]
    fn json_rejects_unknown_field_and_invalid_values() {
        let mut v: serde_json::Value = serde_json::from_str(&RadarConfig::awr1642_paper().to_json()).unwrap();
        v["bogus"] = serde_json::json!(1);
        assert!(matches!(RadarConfig::from_json(&v.to_string()), Err(ConfigError::Json(_))));
        let mut c = RadarConfig::awr1642_paper();
        c.tx_mask = 0;
        assert!(matches!(RadarConfig::from_json(&c.to_json()), Err(ConfigError::Inconsistent(_))));
    }
}
