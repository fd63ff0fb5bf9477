//! The sensor chain (`[sensor]`): what a data-acquisition system records of the simulated
//! signals. One chain, applied once per case to the whole record; the features and the stored
//! waveforms are both cuts of its output, so they see the same numbers.
//!
//! Stages, in the order a real front end applies them to an analog channel:
//! 1. anti-alias low-pass and sampling at `rate_hz` ([`Resampler`]: Kaiser-windowed sinc,
//!    80 dB stop band from the output Nyquist frequency on), or plain decimation when
//!    `anti_alias = false` (an explicit opt-in, whole ratios only);
//! 2. additive white Gaussian noise, at `noise_snr_db` relative to the channel's variance over
//!    the steady window or at a channel's `noise_rms` in its physical unit, seeded by the case
//!    seed and the signal name;
//! 3. the ADC: clipping to the channel's range and rounding to `adc_bits` bits;
//! 4. the record's precision (`f64`, or `f32` as the dataset stores waveforms).
//!
//! Tachometer and encoder channels are digital inputs: their 0/5 V level or their count is
//! read at each sample instant (the last solver sample at or before it), with no filter, noise
//! or ADC, as a counter input sees a TTL pulse train. Angles that serve as an ideal encoder (the TSA's `angle`
//! reference) are interpolated linearly at the sample instants by [`FrontEnd::encoder`].

use std::borrow::Cow;

use serde::{Deserialize, Serialize};

use crate::features::sensor::{add_white_noise, interpolate_linear};
use crate::features::time_domain::time_stats;
use crate::features::{FeatureError, ResampleGrid, Resampler};
use crate::model::SignalSpec;
use crate::rng::stream_seed;
use crate::signals::{SignalBuffer, glob_match};

/// Physical settings of the channels whose names match a pattern.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ChannelSettings {
    /// Signal name or `*` pattern (`housing_accel_*`). The first matching entry applies.
    pub signals: String,
    /// Noise standard deviation in the signal's unit (e.g. m/s^2 for an accelerometer);
    /// replaces `noise_snr_db` for these channels. `None`: `noise_snr_db` applies.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub noise_rms: Option<f64>,
    /// ADC full scale, +-range in the signal's unit: values beyond are clipped. `None`: the
    /// ADC auto-ranges to the 1-2-5 step at or above 1.25 x the channel's steady-state peak.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub range: Option<f64>,
}

/// Precision of the sensor record.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum Precision {
    /// Double precision: the features see every bit the chain computes.
    #[default]
    F64,
    /// Single precision, as the dataset stores waveforms: the features are computed from
    /// exactly the numbers a reader of the waveforms gets (`gearsim features` then reproduces
    /// them bit for bit).
    F32,
}

/// `[sensor]`: the acquisition chain. Every field has a default; the default chain records
/// the solver's output as it is (no resampling, noise or ADC).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SensorChain {
    /// Acquisition rate in Hz (e.g. 20000, or 66666.67 as the PHM 2009 gearbox data);
    /// `None`: the solver's output rate. Allowed 100 to 1e7.
    pub rate_hz: Option<f64>,
    /// Anti-alias low-pass before sampling at `rate_hz`. Default `true`; `false` is plain
    /// decimation (every k-th solver sample, k whole), which folds everything above the new
    /// Nyquist frequency into the band.
    pub anti_alias: bool,
    /// White Gaussian noise at this signal-to-noise ratio in dB (the channel's variance over
    /// the steady window over the noise variance); `None`: no noise. Allowed -20 to 200.
    pub noise_snr_db: Option<f64>,
    /// ADC resolution in bits; `None`: no quantisation (nor clipping). Allowed 4 to 32.
    pub adc_bits: Option<u32>,
    /// Per-channel noise and range, first match wins.
    pub channels: Vec<ChannelSettings>,
    /// Precision of the record. Default `f64`.
    pub precision: Precision,
}

impl Default for SensorChain {
    fn default() -> Self {
        Self {
            rate_hz: None,
            anti_alias: true,
            noise_snr_db: None,
            adc_bits: None,
            channels: Vec::new(),
            precision: Precision::F64,
        }
    }
}

fn check(field: &str, v: f64, ok: bool, allowed: &str) -> Result<(), FeatureError> {
    if ok { Ok(()) } else { Err(FeatureError::range(format!("sensor.{field}"), v, allowed)) }
}

impl SensorChain {
    /// Checks every value; errors name the field (`sensor.rate_hz`), the value and the range.
    pub fn validate(&self) -> Result<(), FeatureError> {
        if let Some(r) = self.rate_hz {
            check("rate_hz", r, r.is_finite() && (100.0..=1e7).contains(&r), "100 to 1e7 Hz")?;
        }
        if let Some(s) = self.noise_snr_db {
            check(
                "noise_snr_db",
                s,
                s.is_finite() && (-20.0..=200.0).contains(&s),
                "-20 to 200 dB",
            )?;
        }
        if let Some(b) = self.adc_bits {
            check("adc_bits", f64::from(b), (4..=32).contains(&b), "4 to 32 bits")?;
        }
        for (i, c) in self.channels.iter().enumerate() {
            if c.signals.is_empty() {
                return Err(FeatureError::range(
                    format!("sensor.channels.{i}.signals"),
                    "\"\"",
                    "a signal name or `*` pattern",
                ));
            }
            if let Some(n) = c.noise_rms {
                let f = format!("channels.{i}.noise_rms");
                check(
                    &f,
                    n,
                    n.is_finite() && n >= 0.0,
                    "a finite value >= 0 in the signal's unit",
                )?;
            }
            if let Some(r) = c.range {
                let f = format!("channels.{i}.range");
                check(
                    &f,
                    r,
                    r.is_finite() && r > 0.0,
                    "a finite full scale > 0 in the signal's unit",
                )?;
            }
        }
        Ok(())
    }

    /// Whether the chain records the solver output unchanged.
    pub fn is_identity(&self) -> bool {
        self.rate_hz.is_none()
            && self.noise_snr_db.is_none()
            && self.adc_bits.is_none()
            && self.precision == Precision::F64
            && self.channels.iter().all(|c| c.noise_rms.is_none())
    }

    fn channel(&self, name: &str) -> Option<&ChannelSettings> {
        self.channels.iter().find(|c| glob_match(&c.signals, name))
    }
}

/// How the record's samples sit on the solver's: sample j is at input position
/// `offset + j step` (in solver samples).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Timing {
    /// Record rate in Hz.
    pub rate_hz: f64,
    /// Position of the first record sample in solver samples.
    pub offset: f64,
    /// Solver samples per record sample.
    pub step: f64,
    /// Record samples.
    pub len: usize,
}

impl Timing {
    /// Time of record sample `j`, for a solver record whose first sample is at `t0_s` with
    /// rate `fs_in_hz`.
    pub fn time_s(&self, t0_s: f64, fs_in_hz: f64, j: usize) -> f64 {
        t0_s + (self.offset + j as f64 * self.step) / fs_in_hz
    }

    /// Whether record sample j is solver sample j (no decimation, no filter delay): then a
    /// channel or an encoder is a copy.
    pub fn at_solver_instants(&self) -> bool {
        self.offset == 0.0 && self.step == 1.0
    }
}

/// The chain at work: its settings and the filter designed for the case's rate (reused from
/// case to case).
#[derive(Debug, Clone)]
pub struct FrontEnd {
    chain: SensorChain,
    resampler: Option<Resampler>,
}

impl FrontEnd {
    /// A front end for `chain` (validated here).
    pub fn new(chain: SensorChain) -> Result<Self, FeatureError> {
        chain.validate()?;
        Ok(Self { chain, resampler: None })
    }

    /// The settings.
    pub fn chain(&self) -> &SensorChain {
        &self.chain
    }

    /// Where the record's samples fall for a solver record of `n_in` samples at `fs_in_hz`,
    /// with the anti-alias filter designed for that rate (reused while the rate stays).
    pub fn timing(&mut self, fs_in_hz: f64, n_in: usize) -> Result<Timing, FeatureError> {
        let timing = self.layout(fs_in_hz, n_in)?;
        if let (Some(fs_out), true) = (self.chain.rate_hz, self.chain.anti_alias)
            && self.resampler.as_ref().is_none_or(|r| r.fs_in() != fs_in_hz)
        {
            self.resampler = Some(Resampler::new(fs_in_hz, fs_out)?);
        }
        Ok(timing)
    }

    /// [`Self::timing`] without designing the filter: where the samples fall and the errors
    /// of the rates, as a check of a case needs them.
    pub fn layout(&self, fs_in_hz: f64, n_in: usize) -> Result<Timing, FeatureError> {
        if !(fs_in_hz.is_finite() && fs_in_hz > 0.0) {
            return Err(FeatureError::range("sample_rate_hz", fs_in_hz, "a finite rate > 0 Hz"));
        }
        let Some(fs_out) = self.chain.rate_hz else {
            return Ok(Timing { rate_hz: fs_in_hz, offset: 0.0, step: 1.0, len: n_in });
        };
        if !self.chain.anti_alias {
            let k = fs_in_hz / fs_out;
            if !(k >= 1.0 - 1e-9 && (k - k.round()).abs() <= 1e-6 * k) {
                return Err(FeatureError::range(
                    "sensor.rate_hz",
                    fs_out,
                    format!(
                        "with anti_alias = false, the solver output rate {fs_in_hz} Hz divided by a whole number"
                    ),
                ));
            }
            let k = k.round();
            let len = if n_in == 0 { 0 } else { (n_in - 1) / k as usize + 1 };
            return Ok(Timing { rate_hz: fs_out, offset: 0.0, step: k, len });
        }
        let grid = ResampleGrid::new(fs_in_hz, fs_out)?;
        Ok(Timing {
            rate_hz: fs_out,
            offset: grid.position(0),
            step: grid.step(),
            len: grid.output_len(n_in),
        })
    }

    /// Records the signals `which` (indices into `raw`, sampled at `fs_in_hz`) of a solver
    /// record: `out` gets their
    /// specs, the record's sample times and one column each. `steady_start_s` starts the
    /// window whose variance sets the noise at `noise_snr_db` and whose peak sets an
    /// auto-ranged ADC; `seed` is the case seed.
    pub fn record(
        &mut self,
        raw: &SignalBuffer,
        fs_in_hz: f64,
        which: &[usize],
        steady_start_s: f64,
        seed: u64,
        out: &mut SignalBuffer,
    ) -> Result<Timing, FeatureError> {
        let timing = self.record_layout(raw, fs_in_hz, which, out)?;
        out.columns.resize_with(which.len(), Vec::new);
        let steady = out.index_at(steady_start_s).min(timing.len);
        for (col, &i) in out.columns.iter_mut().zip(which) {
            let spec = &raw.signals[i];
            self.channel(spec, &raw.columns[i], &timing, steady, seed, col);
        }
        Ok(timing)
    }

    /// The signal specs and sample times of [`Self::record`] into `out`, not its columns (which
    /// `out` keeps as they were): all a chain that [records the solver output
    /// unchanged](SensorChain::is_identity) adds to the solver's own columns.
    pub fn record_layout(
        &mut self,
        raw: &SignalBuffer,
        fs_in_hz: f64,
        which: &[usize],
        out: &mut SignalBuffer,
    ) -> Result<Timing, FeatureError> {
        let timing = self.timing(fs_in_hz, raw.t_s.len())?;
        let t0 = raw.t_s.first().copied().unwrap_or(0.0);
        out.signals = which.iter().map(|&i| raw.signals[i].clone()).collect();
        // Into `out`'s allocations: a buffer reused from case to case keeps its pages.
        out.t_s.clear();
        out.t_s.extend((0..timing.len).map(|j| timing.time_s(t0, fs_in_hz, j)));
        Ok(timing)
    }

    /// One channel through the chain into `out`.
    fn channel(
        &mut self,
        spec: &SignalSpec,
        x: &[f64],
        timing: &Timing,
        steady: usize,
        seed: u64,
        out: &mut Vec<f64>,
    ) {
        out.clear();
        if spec.source.digital() {
            // A digital input: the level or count at the last solver sample at or before the
            // instant.
            out.extend(
                (0..timing.len).map(|j| x[(timing.offset + j as f64 * timing.step) as usize]),
            );
            // A count is a number like any other in the record (a 0/5 V level is exact in
            // either precision).
            if self.chain.precision == Precision::F32 {
                out.iter_mut().for_each(|v| *v = f64::from(*v as f32));
            }
            return;
        }
        match (self.chain.rate_hz, self.chain.anti_alias, &self.resampler) {
            (Some(_), true, Some(r)) => r.process(x, out),
            // A copy at the solver's rate goes as one block (the strided iterator does not).
            _ if timing.at_solver_instants() => out.extend_from_slice(x),
            _ => out.extend(x.iter().step_by(timing.step as usize).copied()),
        }
        let ch = self.chain.channel(&spec.name);
        let steady_part = &out[steady.min(out.len())..];
        let sigma = match (ch.and_then(|c| c.noise_rms), self.chain.noise_snr_db) {
            (Some(rms), _) => rms,
            (None, Some(snr)) => time_stats(steady_part).std * 10f64.powf(-snr / 20.0),
            (None, None) => 0.0,
        };
        let range = self
            .chain
            .adc_bits
            .map(|_| ch.and_then(|c| c.range).unwrap_or_else(|| auto_range(steady_part)));
        add_white_noise(out, sigma, stream_seed(seed, &spec.name));
        if let (Some(bits), Some(range)) = (self.chain.adc_bits, range) {
            // Mid-tread quantiser over +-range: 2^bits codes, one LSB = 2 range / 2^bits.
            let lsb = 2.0 * range / 2f64.powi(bits as i32);
            let top = (2f64.powi(bits as i32 - 1) - 1.0) * lsb;
            let bottom = -(2f64.powi(bits as i32 - 1)) * lsb;
            out.iter_mut().for_each(|v| *v = ((*v / lsb).round() * lsb).clamp(bottom, top));
        }
        if self.chain.precision == Precision::F32 {
            out.iter_mut().for_each(|v| *v = f64::from(*v as f32));
        }
    }

    /// An ideal encoder: the angle `angle_rad` of a solver record interpolated linearly at the
    /// record's sample instants (its steps are smooth at the solver rate), from the record's
    /// sample `from` on. At the solver's instants that is the angle itself, borrowed.
    pub fn encoder<'a>(
        &self,
        angle_rad: &'a [f64],
        timing: &Timing,
        from: usize,
    ) -> Cow<'a, [f64]> {
        if timing.at_solver_instants() {
            // The interpolation is the angle itself: `x_j + 0 (x_j+1 - x_j)` is `x_j` for every
            // finite sample (-0 aside, which the TSA grid reads as 0 alike), and a non-finite
            // sample, kept here, discards the grid either way. Borrowed, not copied: the four
            // hub angles of a 5 s case at 100 kHz (4 s analysed) are 13 MB of fresh pages.
            let end = timing.len.min(angle_rad.len());
            return Cow::Borrowed(&angle_rad[from.min(end)..end]);
        }
        let mut out = Vec::new();
        interpolate_linear(
            angle_rad,
            (from.min(timing.len)..timing.len).map(|j| timing.offset + j as f64 * timing.step),
            &mut out,
        );
        Cow::Owned(out)
    }
}

/// The full scale an auto-ranging input picks: the 1-2-5 step at or above 1.25 x the peak.
pub fn auto_range(x: &[f64]) -> f64 {
    let peak = x.iter().fold(0.0f64, |m, v| m.max(v.abs())) * 1.25;
    if !(peak > 0.0 && peak.is_finite()) {
        return 1.0;
    }
    let decade = 10f64.powf(peak.log10().floor());
    [1.0, 2.0, 5.0, 10.0].iter().map(|m| m * decade).find(|&r| r >= peak).unwrap_or(10.0 * decade)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::Source;
    use std::f64::consts::PI;

    /// A test signal: name, source, value at time t.
    type TestSignal<'a> = (&'a str, Source, fn(f64) -> f64);

    fn buffer(fs: f64, n: usize, signals: &[TestSignal<'_>]) -> SignalBuffer {
        let t_s: Vec<f64> = (0..n).map(|i| i as f64 / fs).collect();
        SignalBuffer {
            signals: signals
                .iter()
                .map(|(name, source, _)| SignalSpec {
                    name: name.to_string(),
                    unit: "m/s^2",
                    source: *source,
                })
                .collect(),
            columns: signals.iter().map(|(_, _, f)| t_s.iter().map(|&t| f(t)).collect()).collect(),
            t_s,
        }
    }

    /// The (whole-hertz) rate of a test buffer.
    fn rate(b: &SignalBuffer) -> f64 {
        (1.0 / (b.t_s[1] - b.t_s[0])).round()
    }

    const ACCEL: Source = Source::MotorTorque;

    #[test]
    fn the_default_chain_records_the_solver_output_unchanged() {
        let raw = buffer(1000.0, 300, &[("a", ACCEL, |t| (2.0 * PI * 50.0 * t).sin())]);
        let mut fe = FrontEnd::new(SensorChain::default()).unwrap();
        let mut out = SignalBuffer::default();
        fe.record(&raw, rate(&raw), &[0], 0.0, 1, &mut out).unwrap();
        assert!(SensorChain::default().is_identity());
        assert_eq!(out.t_s, raw.t_s);
        assert_eq!(out.columns[0], raw.columns[0]);
    }

    /// An encoder at the solver's instants reads the angle itself, from sample `from` on:
    /// what the linear interpolation gives there, to the bit; and the decimating chain's
    /// encoder interpolates at its instants from `from` on.
    #[test]
    fn an_encoder_reads_the_angle_at_the_record_instants() {
        let angle: Vec<f64> =
            (0..400).map(|i| 0.3 * i as f64 + (i as f64 * 0.05).sin() * 1e-3).collect();
        let mut fe = FrontEnd::new(SensorChain::default()).unwrap();
        let timing = fe.timing(1000.0, angle.len()).unwrap();
        let out = fe.encoder(&angle, &timing, 100);
        assert!(matches!(out, Cow::Borrowed(_)), "at the solver's instants the angle is borrowed");
        let mut interpolated = Vec::new();
        interpolate_linear(&angle, (100..400).map(|j| j as f64), &mut interpolated);
        assert_eq!(out.len(), 300);
        assert!(out.iter().zip(&interpolated).all(|(a, b)| a.to_bits() == b.to_bits()));
        assert_eq!(out[..], angle[100..]);
        let chain = SensorChain { rate_hz: Some(250.0), anti_alias: false, ..Default::default() };
        let mut fe = FrontEnd::new(chain).unwrap();
        let timing = fe.timing(1000.0, angle.len()).unwrap();
        let out = fe.encoder(&angle, &timing, 10);
        assert_eq!(out.len(), 90);
        assert_eq!(out[0], angle[40]);
        assert_eq!(out[89], angle[396]);
    }

    /// A tone above the new Nyquist frequency: plain decimation folds it into the band at
    /// full amplitude (fs_out - f), the anti-aliased chain keeps it below -80 dB; a tone in the
    /// pass band comes through both at its amplitude.
    #[test]
    fn anti_alias_filter_removes_what_decimation_folds_in() {
        let fs = 100_000.0;
        let raw = buffer(
            fs,
            50_000,
            &[
                ("alias", ACCEL, |t| (2.0 * PI * 13_000.0 * t).sin()),
                ("pass", ACCEL, |t| (2.0 * PI * 3_000.0 * t).sin()),
            ],
        );
        let rms = |x: &[f64]| (x.iter().map(|v| v * v).sum::<f64>() / x.len() as f64).sqrt();
        for (anti_alias, alias_rms) in [(true, 1e-4), (false, 0.70)] {
            let chain = SensorChain { rate_hz: Some(20_000.0), anti_alias, ..Default::default() };
            let mut fe = FrontEnd::new(chain).unwrap();
            let mut out = SignalBuffer::default();
            let timing = fe.record(&raw, rate(&raw), &[0, 1], 0.0, 1, &mut out).unwrap();
            assert_eq!(timing.rate_hz, 20_000.0);
            let folded = rms(&out.columns[0]);
            if anti_alias {
                assert!(folded < alias_rms, "anti-aliased: {folded}");
            } else {
                assert!((folded - alias_rms).abs() < 0.01, "decimated: {folded}");
            }
            assert!((rms(&out.columns[1]) - 0.5f64.sqrt()).abs() < 1e-3);
            // Sample times follow the filter's delay: the pass-band tone is in phase with
            // sin(2 pi f t) at the recorded instants.
            let err = out
                .t_s
                .iter()
                .zip(&out.columns[1])
                .map(|(t, v)| (v - (2.0 * PI * 3_000.0 * t).sin()).abs())
                .fold(0.0, f64::max);
            assert!(err < 1e-3, "phase error {err}");
        }
    }

    #[test]
    fn noise_follows_the_snr_or_the_physical_rms_and_the_seed() {
        let raw = buffer(
            10_000.0,
            20_000,
            &[
                ("housing_accel_top", ACCEL, |t| 3.0 * (2.0 * PI * 100.0 * t).sin()),
                ("motor_torque", ACCEL, |t| 2.0 * (2.0 * PI * 100.0 * t).sin()),
            ],
        );
        let chain = SensorChain {
            noise_snr_db: Some(20.0),
            channels: vec![ChannelSettings {
                signals: "housing_*".into(),
                noise_rms: Some(0.5),
                range: None,
            }],
            ..Default::default()
        };
        let mut fe = FrontEnd::new(chain).unwrap();
        let (mut a, mut b) = (SignalBuffer::default(), SignalBuffer::default());
        fe.record(&raw, rate(&raw), &[0, 1], 0.0, 7, &mut a).unwrap();
        let noise_std = |k: usize, out: &SignalBuffer| {
            let d: Vec<f64> =
                out.columns[k].iter().zip(&raw.columns[k]).map(|(m, r)| m - r).collect();
            time_stats(&d).std
        };
        assert!((noise_std(0, &a) / 0.5 - 1.0).abs() < 0.03, "{}", noise_std(0, &a));
        let expected = 2.0 / 2f64.sqrt() * 0.1;
        assert!((noise_std(1, &a) / expected - 1.0).abs() < 0.03, "{}", noise_std(1, &a));
        fe.record(&raw, rate(&raw), &[0, 1], 0.0, 7, &mut b).unwrap();
        assert_eq!(a.columns, b.columns, "same seed, same record");
        fe.record(&raw, rate(&raw), &[0, 1], 0.0, 8, &mut b).unwrap();
        assert_ne!(a.columns[0], b.columns[0], "another seed, another noise");
    }

    #[test]
    fn the_adc_clips_to_its_range_and_rounds_to_its_bits() {
        let raw = buffer(1000.0, 1000, &[("a", ACCEL, |t| 1.5 * (2.0 * PI * 7.0 * t).sin())]);
        let channels =
            vec![ChannelSettings { signals: "a".into(), noise_rms: None, range: Some(1.0) }];
        let chain = SensorChain { adc_bits: Some(8), channels, ..Default::default() };
        let mut fe = FrontEnd::new(chain).unwrap();
        let mut out = SignalBuffer::default();
        fe.record(&raw, rate(&raw), &[0], 0.0, 1, &mut out).unwrap();
        let lsb = 2.0 / 256.0;
        for (m, r) in out.columns[0].iter().zip(&raw.columns[0]) {
            let code = m / lsb;
            assert_eq!(code, code.round(), "{m} is a whole number of LSBs");
            assert!((-128.0..=127.0).contains(&code));
            if r.abs() < 1.0 - lsb {
                assert!((m - r).abs() <= 0.5 * lsb + 1e-15);
            }
        }
        assert_eq!(out.columns[0].iter().fold(0.0f64, |a, &v| a.max(v)), 127.0 * lsb);
        assert_eq!(auto_range(&[0.3, -0.7]), 1.0);
        assert_eq!(auto_range(&[1.7]), 5.0);
        assert_eq!(auto_range(&[120.0]), 200.0);
    }

    #[test]
    fn a_tacho_is_read_as_a_digital_input() {
        let raw = buffer(
            100_000.0,
            20_000,
            &[("tacho_gear1", Source::Tacho { gear: 0, pulses: 1 }, |t| {
                if (t * 50.0).fract() < 0.5 { 5.0 } else { 0.0 }
            })],
        );
        let chain = SensorChain {
            rate_hz: Some(20_000.0),
            noise_snr_db: Some(0.0),
            adc_bits: Some(4),
            ..Default::default()
        };
        let mut fe = FrontEnd::new(chain).unwrap();
        let mut out = SignalBuffer::default();
        fe.record(&raw, rate(&raw), &[0], 0.0, 1, &mut out).unwrap();
        assert!(out.columns[0].iter().all(|&v| v == 0.0 || v == 5.0));
        assert!(out.columns[0].contains(&5.0) && out.columns[0].contains(&0.0));
    }

    #[test]
    fn an_encoder_count_is_latched_like_a_tacho_and_kept_in_the_record_precision() {
        // An encoder's angle (whole counts of 2 pi / 20000) and a transmission error: through a
        // chain with a rate change, noise and a 4-bit ADC, each record sample is the solver
        // sample at or before its instant, untouched but for the record's f32 precision.
        let step = std::f64::consts::TAU / 20_000.0;
        let raw = buffer(
            100_000.0,
            20_000,
            &[
                ("encoder_gear1", Source::Encoder(0), |t| {
                    (2.0 * PI * 44.1 * t / (std::f64::consts::TAU / 20_000.0)).floor()
                        * (std::f64::consts::TAU / 20_000.0)
                }),
                ("encoder_te_gear1_gear2", Source::EncoderTe(0), |t| 1e-5 * (9e3 * t).sin()),
            ],
        );
        for precision in [Precision::F64, Precision::F32] {
            let chain = SensorChain {
                rate_hz: Some(20_000.0),
                noise_snr_db: Some(0.0),
                adc_bits: Some(4),
                precision,
                ..Default::default()
            };
            let mut fe = FrontEnd::new(chain).unwrap();
            let mut out = SignalBuffer::default();
            let timing = fe.record(&raw, rate(&raw), &[0, 1], 0.0, 1, &mut out).unwrap();
            for (c, column) in out.columns.iter().enumerate() {
                for (j, &v) in column.iter().enumerate() {
                    let x = raw.columns[c][(timing.offset + j as f64 * timing.step) as usize];
                    let expected = match precision {
                        Precision::F64 => x,
                        Precision::F32 => f64::from(x as f32),
                    };
                    assert_eq!(v.to_bits(), expected.to_bits(), "{precision:?} {c} {j}");
                }
            }
            if precision == Precision::F64 {
                assert!(
                    out.columns[0].iter().all(|v| ((v / step) - (v / step).round()).abs() < 1e-6)
                );
            }
        }
    }

    #[test]
    fn a_decimal_time_step_records_at_the_solver_instants() {
        // dt = 1e-5 s gives a solver rate of 1 / 1e-5 = 99,999.99999999999 Hz in binary: the
        // 20 kHz record must still sit on every fifth solver sample, to the end of a 3 s case
        // (a tacho read one sample early would show an odd sample below).
        let (dt, n) = (1e-5, 300_001);
        let fs = 1.0 / dt;
        assert_ne!(fs, 100_000.0);
        let mut raw =
            buffer(fs, 0, &[("tacho_gear1", Source::Tacho { gear: 0, pulses: 1 }, |_| 0.0)]);
        raw.t_s = (0..n).map(|i| i as f64 * dt).collect();
        raw.columns[0] = (0..n).map(|i| if i % 2 == 1 { 5.0 } else { 0.0 }).collect();
        let chain = SensorChain { rate_hz: Some(20_000.0), ..Default::default() };
        let mut fe = FrontEnd::new(chain).unwrap();
        let mut out = SignalBuffer::default();
        let timing = fe.record(&raw, fs, &[0], 0.0, 1, &mut out).unwrap();
        assert!(timing.len > 59_900, "{}", timing.len);
        for (j, (&level, &t)) in out.columns[0].iter().zip(&out.t_s).enumerate() {
            let i = timing.offset as usize + 5 * j;
            assert_eq!(level, raw.columns[0][i], "record sample {j}");
            assert!((t - raw.t_s[i]).abs() <= 1e-12 * raw.t_s[i], "record sample {j}: {t} s");
        }
        assert_eq!((timing.step, timing.offset.fract()), (5.0, 0.0));
    }

    /// The layout a case's check computes without designing the filter is the timing of the
    /// designed filter, at whole and fractional rate ratios, and so are its errors.
    #[test]
    fn the_layout_is_the_designed_filters_timing() {
        for (fs_in, rate) in [(100_000.0, 20_000.0), (300_000.0, 20_000.0), (100_000.0, 12_800.0)] {
            for anti_alias in [true, false] {
                let chain = SensorChain { rate_hz: Some(rate), anti_alias, ..Default::default() };
                let mut fe = FrontEnd::new(chain).unwrap();
                let layout = fe.layout(fs_in, 50_000).map_err(|e| e.to_string());
                assert_eq!(layout, fe.timing(fs_in, 50_000).map_err(|e| e.to_string()));
                // Only a fractional ratio without the filter is refused.
                assert_eq!(layout.is_err(), !anti_alias && rate == 12_800.0, "{layout:?}");
            }
        }
    }

    #[test]
    fn bad_settings_name_the_field() {
        let e =
            FrontEnd::new(SensorChain { rate_hz: Some(10.0), ..Default::default() }).unwrap_err();
        assert!(e.to_string().contains("sensor.rate_hz"), "{e}");
        let chain = SensorChain {
            channels: vec![ChannelSettings {
                signals: "x".into(),
                noise_rms: Some(-1.0),
                range: None,
            }],
            ..Default::default()
        };
        let e = FrontEnd::new(chain).unwrap_err();
        assert!(e.to_string().contains("sensor.channels.0.noise_rms"), "{e}");
        let mut fe = FrontEnd::new(SensorChain {
            rate_hz: Some(30_000.0),
            anti_alias: false,
            ..Default::default()
        })
        .unwrap();
        let e = fe.timing(100_000.0, 1000).unwrap_err();
        assert!(e.to_string().contains("whole number"), "{e}");
    }
}
