//! `[waveforms]`: which signals a dataset keeps, over which window. They are cut from the
//! sensor record (`[sensor]`), so they have its rate, filter, noise and ADC: what the
//! features saw.

use gearsim_core::Model;
use gearsim_core::acquisition::{FrontEnd, SensorChain};
use gearsim_core::config::SimConfig;
use serde::{Deserialize, Serialize};

use super::raw::{self, Cx, Node};
use crate::error::SpecError;
use crate::exec::WaveformWindow;

/// Most samples per signal and case a waveform window may hold.
pub const MAX_WAVEFORM_SAMPLES: f64 = 1e8;

/// Waveform output: which signals, which window, at which rate.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WaveformSpec {
    /// Signal names, in output order.
    pub signals: Vec<String>,
    /// Start of the window, s.
    pub start_s: f64,
    /// Length of the window, s.
    pub duration_s: f64,
    /// Sample rate, Hz: the sensor record's (`[sensor] rate_hz`, else the solver output
    /// rate).
    pub rate_hz: f64,
    /// Cut into fixed-length windows, one row each (`window = { length_s, hop_s }`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub window: Option<WindowSpec>,
}

/// Fixed-length windows of the waveforms, one row each (for deep-learning loaders).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WindowSpec {
    /// Window length, s.
    pub length_s: f64,
    /// Start-to-start distance of consecutive windows, s (default: `length_s`, no overlap).
    pub hop_s: f64,
}

impl WaveformSpec {
    /// Samples per window and hop, and windows per case (`None` without windows).
    pub fn windows(&self) -> Option<(usize, usize, usize)> {
        let w = self.window.as_ref()?;
        let len = (w.length_s * self.rate_hz).round().max(1.0) as usize;
        let hop = (w.hop_s * self.rate_hz).round().max(1.0) as usize;
        let n = self.count();
        Some((len, hop, if n < len { 0 } else { (n - len) / hop + 1 }))
    }
}

impl WaveformSpec {
    /// The window in samples.
    pub fn window(&self) -> WaveformWindow {
        WaveformWindow {
            signals: self.signals.clone(),
            start_s: self.start_s,
            count: self.count(),
            rate_hz: self.rate_hz,
        }
    }

    /// Samples per signal and case.
    pub fn count(&self) -> usize {
        (self.duration_s * self.rate_hz).round().max(1.0) as usize
    }
}

/// The signal names the patterns select, in pattern then model order, each once.
fn signals(cx: &Cx<'_>, node: &Node<'_>, model: &Model) -> Result<Vec<String>, SpecError> {
    let pats = raw::strings(cx, node, "waveforms.signals")?;
    let items = raw::array(cx, node, "waveforms.signals")?;
    let mut out = Vec::new();
    for (i, pat) in pats.iter().enumerate() {
        let hits = crate::exec::select_signals(model, std::slice::from_ref(pat));
        if hits.is_empty() {
            let names: Vec<&str> = model.signals.iter().map(|s| s.name.as_str()).collect();
            return Err(cx.at(
                &items[i],
                &format!("waveforms.signals.{i}"),
                format!("`{pat}` matches no signal; signals are: {}", names.join(", ")),
            ));
        }
        for k in hits {
            let n = model.signals[k].name.clone();
            if !out.contains(&n) {
                out.push(n);
            }
        }
    }
    if out.is_empty() {
        return Err(cx.at(node, "waveforms.signals", "give at least one signal"));
    }
    Ok(out)
}

/// Reads `[waveforms]` against the base model and its `[sim]` settings.
pub(crate) fn resolve(
    cx: &Cx<'_>,
    node: &Node<'_>,
    model: &Model,
    sim: &SimConfig,
    sensor: &SensorChain,
) -> Result<WaveformSpec, SpecError> {
    let timing = FrontEnd::new(sensor.clone())
        .and_then(|f| f.layout(1.0 / model.sample_interval_s(), model.samples()))
        .map_err(|e| cx.at(node, "sensor", e.to_string()))?;
    let t = raw::table(cx, node, "waveforms", "a table: [waveforms]")?;
    raw::check_keys(
        cx,
        t,
        "waveforms",
        &["signals", "start_s", "duration_s", "rate_hz", "window"],
    )?;
    let (_, sig) = raw::get(t, "signals")
        .ok_or_else(|| cx.at(node, "waveforms.signals", "missing: name the signals to keep"))?;
    let signals = signals(cx, sig, model)?;
    let num = |key: &str| -> Result<Option<(f64, &Node<'_>)>, SpecError> {
        raw::get(t, key)
            .map(|(_, v)| raw::number(cx, v, &format!("waveforms.{key}")).map(|x| (x, v)))
            .transpose()
    };
    let at = |n: Option<(f64, &Node<'_>)>| n.map_or(node.span(), |(_, v)| v.span());
    let start = num("start_s")?;
    let start_s = start.map_or(sim.steady_start_s, |s| s.0);
    if !(start_s >= 0.0 && start_s < sim.t_end_s) {
        return Err(cx.err(
            Some(at(start)),
            "waveforms.start_s",
            format!("{start_s}: must be in [0, sim.t_end_s = {})", sim.t_end_s),
        ));
    }
    let rate = num("rate_hz")?;
    let record_rate_hz = timing.rate_hz;
    let rate_hz = rate.map_or(record_rate_hz, |s| s.0);
    if (rate_hz - record_rate_hz).abs() > 1e-9 * record_rate_hz {
        return Err(cx.err(
            Some(at(rate)),
            "waveforms.rate_hz",
            format!(
                "{rate_hz}: waveforms are cut from the sensor record, whose rate is {record_rate_hz} Hz; set `[sensor] rate_hz = {rate_hz}` (anti-aliased) instead, or leave waveforms.rate_hz out"
            ),
        ));
    }
    // The record's sample times, as `exec` cuts the window from them.
    let fs_in = 1.0 / model.sample_interval_s();
    let time = |j: usize| timing.time_s(0.0, fs_in, j);
    let first = (0..timing.len).find(|&j| time(j) >= start_s - 1e-12).unwrap_or(timing.len);
    let left = timing.len - first;
    let record_end_s = if timing.len > 0 { time(timing.len - 1) } else { 0.0 };
    let dur = num("duration_s")?;
    let duration_s = dur.map_or(left as f64 / rate_hz, |s| s.0);
    if !(duration_s > 0.0 && (duration_s * rate_hz).round() as usize <= left) {
        return Err(cx.err(
            Some(at(dur)),
            "waveforms.duration_s",
            format!(
                "{duration_s}: must be > 0 and fit in the sensor record, which ends at {record_end_s} s ({left} samples at {rate_hz} Hz from start_s = {start_s}; an anti-alias filter needs signal after the last sample, so the record ends before sim.t_end_s = {})",
                sim.t_end_s
            ),
        ));
    }
    let count = (duration_s * rate_hz).round();
    if count > MAX_WAVEFORM_SAMPLES {
        return Err(cx.err(
            Some(at(dur)),
            "waveforms.duration_s",
            format!("{count} samples per signal is more than {MAX_WAVEFORM_SAMPLES:e}"),
        ));
    }
    let window =
        raw::get(t, "window").map(|(_, v)| window(cx, v, duration_s, rate_hz)).transpose()?;
    Ok(WaveformSpec { signals, start_s, duration_s, rate_hz, window })
}

/// Reads `waveforms.window = { length_s, hop_s }`.
fn window(
    cx: &Cx<'_>,
    node: &Node<'_>,
    duration_s: f64,
    rate_hz: f64,
) -> Result<WindowSpec, SpecError> {
    let t = raw::table(cx, node, "waveforms.window", "a table: { length_s = .., hop_s = .. }")?;
    raw::check_keys(cx, t, "waveforms.window", &["length_s", "hop_s"])?;
    let (_, l) = raw::get(t, "length_s").ok_or_else(|| {
        cx.at(node, "waveforms.window.length_s", "missing: the window length in s")
    })?;
    let length_s = raw::number(cx, l, "waveforms.window.length_s")?;
    if !(length_s * rate_hz >= 1.0 && length_s <= duration_s * (1.0 + 1e-9)) {
        return Err(cx.at(
            l,
            "waveforms.window.length_s",
            format!("{length_s}: must hold at least one sample at {rate_hz} Hz and be <= waveforms.duration_s = {duration_s}"),
        ));
    }
    let hop_s = match raw::get(t, "hop_s") {
        None => length_s,
        Some((_, h)) => {
            let hop_s = raw::number(cx, h, "waveforms.window.hop_s")?;
            if !(hop_s * rate_hz >= 1.0) {
                return Err(cx.at(
                    h,
                    "waveforms.window.hop_s",
                    format!("{hop_s}: must be at least one sample (1 / {rate_hz} s)"),
                ));
            }
            hop_s
        }
    };
    Ok(WindowSpec { length_s, hop_s })
}
