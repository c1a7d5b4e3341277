//! TI mmWave CLI `.cfg` files (SDK 2.x/3.x for xWR16xx, SDK 1.x for xWR14xx): read into a
//! [`RadarConfig`] and write back.
//!
//! Field order follows the SDK user guide. Conventions that the files leave open:
//! - `adcbufCfg` SampleSwap 0 → I first, 1 → Q first; no `adcbufCfg` line → I first (mmWave Studio).
//! - No `adcCfg` line → 16-bit complex1x, the value every TI profile uses (recorded in
//!   [`ParsedCfg::assumptions`]).
//! - The lane layout is not in the file: it is [`LvdsLanes::Two`] (xWR16xx) unless the caller
//!   overrides it.

use std::collections::BTreeMap;

use num_complex::Complex64;

use super::{AdcFormat, ConfigError, IqOrder, LvdsLanes, RadarConfig};

/// A command the reader kept without interpreting.
#[derive(Debug, Clone, PartialEq)]
pub struct OtherCommand {
    /// 1-based line number.
    pub line: usize,
    /// The command word.
    pub command: String,
    /// Its arguments as written.
    pub args: Vec<String>,
}

/// Per-virtual-antenna calibration from `compRangeBiasAndRxChanPhase`.
#[derive(Debug, Clone, PartialEq)]
pub struct RxChannelCalibration {
    /// Range bias, m.
    pub range_bias_m: f64,
    /// One complex coefficient per virtual antenna (tx·N_rx + rx order), multiplied before the angle FFT.
    pub coefficients: Vec<Complex64>,
}

/// The result of reading a `.cfg` file.
#[derive(Debug, Clone, PartialEq)]
pub struct ParsedCfg {
    /// The radar configuration, validated.
    pub config: RadarConfig,
    /// Phase/gain calibration if the file has one.
    pub calibration: Option<RxChannelCalibration>,
    /// Commands kept but not interpreted (`sensorStart`, `cfarCfg`, unknown ones…).
    pub other_commands: Vec<OtherCommand>,
    /// Defaults the reader filled in because the file was silent.
    pub assumptions: Vec<String>,
}

struct Line<'a> {
    number: usize,
    command: &'a str,
    args: Vec<&'a str>,
}

impl Line<'_> {
    fn expect_fields(&self, allowed: &[usize], expected: &'static str) -> Result<(), ConfigError> {
        if allowed.contains(&self.args.len()) {
            Ok(())
        } else {
            Err(ConfigError::FieldCount {
                line: self.number,
                command: self.command.to_string(),
                got: self.args.len(),
                expected,
            })
        }
    }

    fn error(&self, field: usize, field_name: &'static str, reason: impl Into<String>) -> ConfigError {
        ConfigError::Field {
            line: self.number,
            command: self.command.to_string(),
            field: field + 1,
            field_name,
            reason: reason.into(),
        }
    }

    fn float(&self, field: usize, name: &'static str) -> Result<f64, ConfigError> {
        let text = self.args[field];
        match text.parse::<f64>() {
            Ok(v) if v.is_finite() => Ok(v),
            _ => Err(self.error(field, name, format!("`{text}` is not a finite number"))),
        }
    }

    fn int(&self, field: usize, name: &'static str) -> Result<i64, ConfigError> {
        let text = self.args[field];
        text.parse::<i64>().map_err(|_| self.error(field, name, format!("`{text}` is not an integer")))
    }

    fn int_in(&self, field: usize, name: &'static str, lo: i64, hi: i64) -> Result<i64, ConfigError> {
        let v = self.int(field, name)?;
        if (lo..=hi).contains(&v) { Ok(v) } else { Err(self.error(field, name, format!("{v} is outside {lo}..={hi}"))) }
    }
}

#[derive(Clone)]
struct Profile {
    line: usize,
    start_freq_ghz: f64,
    idle_us: f64,
    adc_start_us: f64,
    ramp_end_us: f64,
    slope_mhz_per_us: f64,
    adc_samples: usize,
    sample_rate_ksps: f64,
    hpf1: i64,
    hpf2: i64,
    rx_gain_db: f64,
}

struct Chirp {
    line: usize,
    start: i64,
    end: i64,
    profile: i64,
    tx_mask: i64,
}

struct Frame {
    line: usize,
    chirp_start: i64,
    chirp_end: i64,
    loops: i64,
    frames: i64,
    period_ms: f64,
}

const HPF1_HZ: [f64; 4] = [175e3, 235e3, 350e3, 700e3];
const HPF2_HZ: [f64; 4] = [350e3, 700e3, 1.4e6, 2.8e6];

/// Commands of the SDK demo that the reader recognises but does not need.
const KNOWN_UNUSED: &[&str] = &[
    "sensorStop",
    "sensorStart",
    "flushCfg",
    "lowPower",
    "guiMonitor",
    "cfarCfg",
    "cfarFovCfg",
    "peakGrouping",
    "multiObjBeamForming",
    "clutterRemoval",
    "calibDcRangeSig",
    "extendedMaxVelocity",
    "bpmCfg",
    "lvdsStreamCfg",
    "measureRangeBiasAndRxChanPhase",
    "CQRxSatMonitor",
    "CQSigImgMonitor",
    "analogMonitor",
    "aoaFovCfg",
    "nearFieldCfg",
    "compRangeBiasAndRxChanPhase",
    "calibData",
];

/// Read a `.cfg` file with the default lane layout ([`LvdsLanes::Two`]).
pub fn parse_ti_cfg(text: &str) -> Result<ParsedCfg, ConfigError> {
    parse_ti_cfg_with_lanes(text, LvdsLanes::Two)
}

/// Read a `.cfg` file for a capture recorded with the given lane layout.
pub fn parse_ti_cfg_with_lanes(text: &str, lanes: LvdsLanes) -> Result<ParsedCfg, ConfigError> {
    let mut profiles: BTreeMap<i64, Profile> = BTreeMap::new();
    let mut chirps: Vec<Chirp> = Vec::new();
    let mut frame: Option<Frame> = None;
    let mut channel: Option<(i64, i64)> = None;
    let mut adc: Option<(u8, AdcFormat)> = None;
    let mut adcbuf: Option<(usize, bool, IqOrder)> = None;
    let mut calibration_line: Option<Line> = None;
    let mut other_commands = Vec::new();
    let mut assumptions = Vec::new();

    for (index, raw) in text.lines().enumerate() {
        let content = raw.split('%').next().unwrap_or("");
        let mut words = content.split_whitespace();
        let Some(command) = words.next() else { continue };
        let line = Line { number: index + 1, command, args: words.collect() };
        match command {
            "dfeDataOutputMode" => {
                line.expect_fields(&[1], "1")?;
                let mode = line.int(0, "modeType")?;
                if mode != 1 {
                    return Err(line.error(
                        0,
                        "modeType",
                        format!("mode {mode} is not supported: only frame mode (1) gives a fixed frame layout"),
                    ));
                }
            }
            "channelCfg" => {
                line.expect_fields(&[3], "3")?;
                let rx = line.int_in(0, "rxChannelEn", 1, 15)?;
                let tx = line.int_in(1, "txChannelEn", 1, 7)?;
                channel = Some((rx, tx));
            }
            "adcCfg" => {
                line.expect_fields(&[2], "2")?;
                let bits = match line.int_in(0, "numADCBits", 0, 2)? {
                    0 => 12,
                    1 => 14,
                    _ => 16,
                };
                let fmt = match line.int_in(1, "adcOutputFmt", 0, 2)? {
                    0 => AdcFormat::Real,
                    1 => AdcFormat::Complex1x,
                    _ => AdcFormat::Complex2x,
                };
                adc = Some((bits, fmt));
            }
            "adcbufCfg" => {
                // xWR16xx SDK ≥ 2 has a subFrameIdx first; xWR14xx SDK 1.x does not.
                line.expect_fields(&[4, 5], "4 or 5")?;
                let o = line.args.len() - 4;
                if o == 0 && lanes == LvdsLanes::Two {
                    assumptions.push(format!(
                        "line {}: adcbufCfg without subFrameIdx is the xWR14xx SDK 1.x form; \
                         a capture from a 4-lane device needs the 4-lane layout (--lanes 4)",
                        line.number
                    ));
                }
                let real = line.int_in(o, "adcOutputFmt", 0, 1)? == 1;
                let iq = match line.int_in(o + 1, "SampleSwap", 0, 1)? {
                    0 => IqOrder::IFirst,
                    _ => IqOrder::QFirst,
                };
                if line.int_in(o + 2, "ChanInterleave", 0, 1)? == 0 {
                    return Err(line.error(
                        o + 2,
                        "ChanInterleave",
                        "interleaved channels (0) are not supported; use 1",
                    ));
                }
                line.int(o + 3, "ChirpThreshold")?;
                adcbuf = Some((line.number, real, iq));
            }
            "profileCfg" => {
                line.expect_fields(&[14], "14")?;
                let id = line.int_in(0, "profileId", 0, 3)?;
                let adc_samples = line.int_in(9, "numAdcSamples", 1, 8192)? as usize;
                let p = Profile {
                    line: line.number,
                    start_freq_ghz: line.float(1, "startFreq")?,
                    idle_us: line.float(2, "idleTime")?,
                    adc_start_us: line.float(3, "adcStartTime")?,
                    ramp_end_us: line.float(4, "rampEndTime")?,
                    slope_mhz_per_us: line.float(7, "freqSlopeConst")?,
                    adc_samples,
                    sample_rate_ksps: line.float(10, "digOutSampleRate")?,
                    hpf1: line.int_in(11, "hpfCornerFreq1", 0, 3)?,
                    hpf2: line.int_in(12, "hpfCornerFreq2", 0, 3)?,
                    rx_gain_db: line.float(13, "rxGain")?,
                };
                line.float(5, "txOutPower")?;
                line.float(6, "txPhaseShifter")?;
                line.float(8, "txStartTime")?;
                if profiles.insert(id, p).is_some() {
                    return Err(line.error(0, "profileId", format!("profile {id} is defined twice")));
                }
            }
            "chirpCfg" => {
                line.expect_fields(&[8], "8")?;
                let start = line.int_in(0, "startIdx", 0, 511)?;
                let end = line.int_in(1, "endIdx", 0, 511)?;
                if end < start {
                    return Err(line.error(1, "endIdx", format!("{end} is before startIdx {start}")));
                }
                let profile = line.int_in(2, "profileId", 0, 3)?;
                for (field, name) in
                    [(3, "startFreqVar"), (4, "freqSlopeVar"), (5, "idleTimeVar"), (6, "adcStartTimeVar")]
                {
                    line.float(field, name)?;
                }
                let tx_mask = line.int_in(7, "txEnable", 0, 7)?;
                chirps.push(Chirp { line: line.number, start, end, profile, tx_mask });
            }
            "frameCfg" => {
                line.expect_fields(&[7], "7")?;
                let chirp_start = line.int_in(0, "chirpStartIdx", 0, 511)?;
                let chirp_end = line.int_in(1, "chirpEndIdx", 0, 511)?;
                if chirp_end < chirp_start {
                    return Err(line.error(
                        1,
                        "chirpEndIdx",
                        format!("{chirp_end} is before chirpStartIdx {chirp_start}"),
                    ));
                }
                let loops = line.int_in(2, "numLoops", 1, 1024)?;
                let frames = line.int_in(3, "numFrames", 0, u32::MAX as i64)?;
                let period_ms = line.float(4, "framePeriodicity")?;
                if period_ms <= 0.0 {
                    return Err(line.error(4, "framePeriodicity", format!("{period_ms} ms must be positive")));
                }
                line.int(5, "triggerSelect")?;
                line.float(6, "frameTriggerDelay")?;
                if frame.is_some() {
                    return Err(line.error(0, "chirpStartIdx", "a second frameCfg line"));
                }
                frame = Some(Frame { line: line.number, chirp_start, chirp_end, loops, frames, period_ms });
            }
            "compRangeBiasAndRxChanPhase" => calibration_line = Some(line),
            "lvdsStreamCfg" => {
                // The DCA1000 reader expects plain ADC samples: no per-chirp HSI header (52 bytes
                // and padding to 256), no CP/CQ data, no software data.
                line.expect_fields(&[4], "4")?;
                if line.int_in(1, "enableHeader", 0, 1)? == 1 {
                    return Err(line.error(
                        1,
                        "enableHeader",
                        "the HSI header is on; record raw ADC with `lvdsStreamCfg -1 0 1 0`",
                    ));
                }
                let fmt = line.int_in(2, "dataFmt", 0, 4)?;
                if fmt > 1 {
                    return Err(line.error(
                        2,
                        "dataFmt",
                        format!("format {fmt} mixes CP/CQ data into the stream; only 1 (ADC) is plain raw data"),
                    ));
                }
                if fmt == 0 {
                    assumptions.push(format!(
                        "line {}: lvdsStreamCfg streams no ADC data (dataFmt 0); a capture must come from another tool",
                        line.number
                    ));
                }
                if line.int_in(3, "enableSW", 0, 1)? == 1 {
                    return Err(line.error(
                        3,
                        "enableSW",
                        "software (processed) data is interleaved with the ADC data; disable it",
                    ));
                }
                other_commands.push(OtherCommand {
                    line: line.number,
                    command: command.to_string(),
                    args: line.args.iter().map(|s| s.to_string()).collect(),
                });
            }
            _ => {
                if !KNOWN_UNUSED.contains(&command) && !command.chars().all(|c| c.is_ascii_alphanumeric() || c == '_') {
                    return Err(ConfigError::Field {
                        line: line.number,
                        command: command.to_string(),
                        field: 0,
                        field_name: "command",
                        reason: "not a CLI command word".into(),
                    });
                }
                other_commands.push(OtherCommand {
                    line: line.number,
                    command: command.to_string(),
                    args: line.args.iter().map(|s| s.to_string()).collect(),
                });
            }
        }
    }

    let (rx_mask, tx_mask) = channel.ok_or(ConfigError::Missing("channelCfg"))?;
    let frame = frame.ok_or(ConfigError::Missing("frameCfg"))?;
    if profiles.is_empty() {
        return Err(ConfigError::Missing("profileCfg"));
    }
    if chirps.is_empty() {
        return Err(ConfigError::Missing("chirpCfg"));
    }
    let (adc_bits, adc_format) = adc.unwrap_or_else(|| {
        assumptions.push("no adcCfg line: assuming 16-bit complex1x (adcCfg 2 1)".into());
        (16, AdcFormat::Complex1x)
    });
    let iq_order = match adcbuf {
        Some((line, real, iq)) => {
            if real == adc_format.is_complex() {
                return Err(ConfigError::Inconsistent(format!(
                    "line {line}: adcbufCfg says {} output but adcCfg says {}",
                    if real { "real" } else { "complex" },
                    if adc_format.is_complex() { "complex" } else { "real" }
                )));
            }
            iq
        }
        None => {
            assumptions.push("no adcbufCfg line: assuming I first (mmWave Studio default)".into());
            IqOrder::IFirst
        }
    };

    // Resolve the frame's chirp slots to TX antennas and one profile.
    let mut chirp_tx = Vec::new();
    let mut profile_id = None;
    for slot in frame.chirp_start..=frame.chirp_end {
        let chirp = chirps.iter().rev().find(|c| (c.start..=c.end).contains(&slot)).ok_or_else(|| {
            ConfigError::Inconsistent(format!(
                "line {}: frameCfg uses chirp {slot}, which no chirpCfg line defines",
                frame.line
            ))
        })?;
        if chirp.tx_mask.count_ones() != 1 {
            return Err(ConfigError::Inconsistent(format!(
                "line {}: chirp {slot} has TX mask {}; time-division MIMO needs exactly one TX per chirp",
                chirp.line, chirp.tx_mask
            )));
        }
        if *profile_id.get_or_insert(chirp.profile) != chirp.profile {
            return Err(ConfigError::Inconsistent(format!(
                "line {}: the frame mixes profiles; every chirp of a frame must use one profile",
                chirp.line
            )));
        }
        chirp_tx.push(chirp.tx_mask.trailing_zeros() as u8);
    }
    let profile_id = profile_id.unwrap_or(0);
    let profile = profiles.get(&profile_id).cloned().ok_or_else(|| {
        ConfigError::Inconsistent(format!("the frame's chirps use profile {profile_id}, which no profileCfg defines"))
    })?;

    let config = RadarConfig {
        start_freq_hz: profile.start_freq_ghz * 1e9,
        slope_hz_per_s: profile.slope_mhz_per_us * 1e12,
        sample_rate_hz: profile.sample_rate_ksps * 1e3,
        adc_samples: profile.adc_samples,
        idle_time_s: profile.idle_us * 1e-6,
        adc_start_time_s: profile.adc_start_us * 1e-6,
        ramp_end_time_s: profile.ramp_end_us * 1e-6,
        loops_per_frame: frame.loops as usize,
        rx_mask: rx_mask as u8,
        tx_mask: tx_mask as u8,
        chirp_tx,
        frame_period_s: frame.period_ms * 1e-3,
        num_frames: frame.frames as u32,
        iq_order,
        adc_format,
        adc_bits,
        lanes,
        hpf1_corner_hz: HPF1_HZ[profile.hpf1 as usize],
        hpf2_corner_hz: HPF2_HZ[profile.hpf2 as usize],
        rx_gain_db: profile.rx_gain_db,
    };
    config.validate().map_err(|e| match e {
        ConfigError::Inconsistent(msg) => ConfigError::Inconsistent(format!("profile on line {}: {msg}", profile.line)),
        other => other,
    })?;

    // A calibration line that does not fit is reported, not fatal: it only matters when the
    // caller asks for calibration.
    let calibration = match calibration_line.map(|line| parse_calibration(&line, &config)) {
        Some(Ok(c)) => Some(c),
        Some(Err(e)) => {
            assumptions.push(format!("calibration ignored: {e}"));
            None
        }
        None => None,
    };
    Ok(ParsedCfg { config, calibration, other_commands, assumptions })
}

fn parse_calibration(line: &Line, config: &RadarConfig) -> Result<RxChannelCalibration, ConfigError> {
    let n_virtual = config.num_virtual_antennas();
    // The SDK lists 2 values per TX·RX pair for every TX the device has; accept any complete set
    // that covers the antennas this frame uses.
    if line.args.len() < 1 + 2 * n_virtual || !(line.args.len() - 1).is_multiple_of(2) {
        return Err(ConfigError::FieldCount {
            line: line.number,
            command: line.command.to_string(),
            got: line.args.len(),
            expected: "1 + 2 per virtual antenna",
        });
    }
    let range_bias_m = line.float(0, "rangeBias")?;
    let coefficients = (0..n_virtual)
        .map(|v| Ok(Complex64::new(line.float(1 + 2 * v, "re")?, line.float(2 + 2 * v, "im")?)))
        .collect::<Result<Vec<_>, ConfigError>>()?;
    Ok(RxChannelCalibration { range_bias_m, coefficients })
}

/// Write `config` as a complete SDK-style `.cfg` (the commands this reader interprets, plus the
/// start/stop and LVDS-streaming lines a radar needs to produce a plain raw capture). The lane
/// layout is not part of the format. Refuses a configuration that does not validate.
pub fn write_ti_cfg(config: &RadarConfig) -> Result<String, ConfigError> {
    config.validate()?;
    fn nearest(table: &[f64; 4], value: f64) -> usize {
        (0..4).min_by(|&a, &b| (table[a] - value).abs().total_cmp(&(table[b] - value).abs())).unwrap_or(0)
    }
    let bits = match config.adc_bits {
        12 => 0,
        14 => 1,
        _ => 2,
    };
    let fmt = match config.adc_format {
        AdcFormat::Real => 0,
        AdcFormat::Complex1x => 1,
        AdcFormat::Complex2x => 2,
    };
    let swap = match config.iq_order {
        IqOrder::IFirst => 0,
        IqOrder::QFirst => 1,
    };
    let mut out = String::new();
    out.push_str("% mmplace radar configuration (TI mmWave SDK CLI format)\n");
    out.push_str("sensorStop\nflushCfg\ndfeDataOutputMode 1\n");
    out.push_str(&format!("channelCfg {} {} 0\n", config.rx_mask, config.tx_mask));
    out.push_str(&format!("adcCfg {bits} {fmt}\n"));
    out.push_str(&format!("adcbufCfg -1 {} {swap} 1 1\n", u8::from(!config.adc_format.is_complex())));
    out.push_str(&format!(
        "profileCfg 0 {} {} {} {} 0 0 {} 1 {} {} {} {} {}\n",
        fmt_num(config.start_freq_hz / 1e9),
        fmt_num(config.idle_time_s * 1e6),
        fmt_num(config.adc_start_time_s * 1e6),
        fmt_num(config.ramp_end_time_s * 1e6),
        fmt_num(config.slope_hz_per_s / 1e12),
        config.adc_samples,
        fmt_num(config.sample_rate_hz / 1e3),
        nearest(&HPF1_HZ, config.hpf1_corner_hz),
        nearest(&HPF2_HZ, config.hpf2_corner_hz),
        fmt_num(config.rx_gain_db),
    ));
    for (slot, tx) in config.chirp_tx.iter().enumerate() {
        out.push_str(&format!("chirpCfg {slot} {slot} 0 0 0 0 0 {}\n", 1u32 << tx));
    }
    out.push_str(&format!(
        "frameCfg 0 {} {} {} {} 1 0\n",
        config.chirp_tx.len() - 1,
        config.loops_per_frame,
        config.num_frames,
        fmt_num(config.frame_period_s * 1e3)
    ));
    out.push_str("lvdsStreamCfg -1 0 1 0\nsensorStart\n");
    Ok(out)
}

/// Shortest decimal that reads back to the same f64.
fn fmt_num(v: f64) -> String {
    format!("{v}")
}
