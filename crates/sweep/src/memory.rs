//! Memory a case needs, estimated before anything runs, and what the machine allows: a case
//! too large for the machine (or for `[run] memory_limit_gb`) is refused up front with the
//! numbers, instead of aborting on an allocation after files were written.
//!
//! The estimate follows how a case holds its data (`exec::simulate`): the signals its
//! post-processing reads (`gearsim_core::case::needed_signals`; every signal when a
//! `features.*` axis makes the cases of one simulation read different ones) sampled from t = 0
//! at `output_rate_hz` into one `f64` column each (plus the time column), the sensor record
//! (the featurised signals, the tachometers and the waveform signals from t = 0 at the sensor
//! rate; only its time column where the chain records the solver output unchanged), the
//! feature extractor's scratch over the steady window of one signal at a time, and the
//! waveform window. It is an estimate of the dominant terms (the solver's own state is
//! small beside them), not a bound. A worker keeps its last case's two sample buffers for the
//! next (`exec::Scratch`) and writes into them, so it never holds more than its largest case
//! needs.

use gearsim_core::acquisition::SensorChain;
use gearsim_core::features::FeatureSettings;
use gearsim_core::{Model, ModelConfig};

/// Fixed memory of a process beside its cases: the binary, the model, the pool, the writer's
/// buffers (bytes).
pub const BASE_BYTES: u64 = 64 << 20;

/// Feature scratch per sample of the steady window of one signal, bytes: the window copy,
/// the spectrum (complex), the power spectrum, the noise and resampling copies.
const FEATURE_BYTES_PER_SAMPLE: u64 = 48;

/// What one case needs.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct CaseMemory {
    /// Output samples per signal.
    pub samples: u64,
    /// Columns held (signals plus time).
    pub columns: u64,
    /// Estimated peak bytes.
    pub bytes: u64,
}

/// What decides a case's sensor record: its chain, its features, the waveform signals.
#[derive(Debug, Clone, Copy)]
pub struct Record<'a> {
    /// The sensor chain (its rate).
    pub sensor: &'a SensorChain,
    /// The feature settings (which signals are featurised).
    pub features: &'a FeatureSettings,
    /// The waveform signals.
    pub waveforms: &'a [String],
    /// Whether the spec has a `features.*` axis: one simulation then serves settings that
    /// may read different signals, and is counted as recording every signal.
    pub features_vary: bool,
}

impl CaseMemory {
    /// The estimate for a validated model (`cfg` is its config) recorded as `record` says.
    pub fn of(
        model: &Model,
        cfg: &ModelConfig,
        record: &Record<'_>,
        waveform_samples: u64,
    ) -> CaseMemory {
        let sim = &cfg.sim;
        let samples = (sim.t_end_s * sim.output_rate_hz).floor().max(0.0) as u64 + 1;
        let simulated = if record.features_vary {
            model.signals.len()
        } else {
            gearsim_core::case::needed_signals(model, record.features, record.waveforms).len()
        };
        let columns = simulated as u64 + 1;
        let rate_hz = record.sensor.rate_hz.unwrap_or(sim.output_rate_hz);
        let window = ((sim.t_end_s - sim.steady_start_s) * rate_hz).max(0.0) as u64 + 1;
        let signals = samples.saturating_mul(columns).saturating_mul(8);
        let record_samples = (sim.t_end_s * rate_hz).floor().max(0.0) as u64 + 1;
        // A chain that records the solver output unchanged adds only its times: its columns
        // are the simulation's own (`gearsim_core::case::SensorRecord`).
        let record_columns = if record.sensor.is_identity() {
            1
        } else {
            gearsim_core::case::recorded_signals(model, record.features, record.waveforms).len()
                as u64
                + 1
        };
        let recorded = record_samples.saturating_mul(record_columns).saturating_mul(8);
        let features = window.saturating_mul(FEATURE_BYTES_PER_SAMPLE);
        let waves = waveform_samples.saturating_mul(columns).saturating_mul(4);
        CaseMemory {
            samples,
            columns,
            bytes: signals.saturating_add(recorded).saturating_add(features).saturating_add(waves),
        }
    }
}

/// A shard that does not fit in memory.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum MemoryError {
    /// One case alone needs more than allowed.
    #[error(
        "case {case} needs about {} ({} samples x {} columns x 8 bytes of signals, plus features): more than the {} {limit_from}; shorten sim.t_end_s or lower sim.output_rate_hz",
        gb(*need),
        samples,
        columns,
        gb(*limit)
    )]
    CaseTooLarge {
        /// The case.
        case: u64,
        /// Bytes it needs.
        need: u64,
        /// Samples per signal.
        samples: u64,
        /// Columns.
        columns: u64,
        /// Bytes allowed.
        limit: u64,
        /// Where the limit comes from.
        limit_from: String,
    },
    /// The cases of all workers at once need more than allowed.
    #[error(
        "{threads} workers need about {} at once ({} per case, case {case} the largest): more than the {} {limit_from}; use --threads {fit} or fewer",
        gb(*need),
        gb(*per_case),
        gb(*limit)
    )]
    TooManyWorkers {
        /// Workers asked for.
        threads: usize,
        /// The largest case.
        case: u64,
        /// Its bytes.
        per_case: u64,
        /// Bytes of all workers.
        need: u64,
        /// Bytes allowed.
        limit: u64,
        /// Where the limit comes from.
        limit_from: String,
        /// Workers that fit.
        fit: usize,
    },
}

/// `12.3 GB`, `456 MB`.
pub fn gb(bytes: u64) -> String {
    let b = bytes as f64;
    if b >= 1e12 {
        format!("{:.1} TB", b / 1e12)
    } else if b >= 1e9 {
        format!("{:.1} GB", b / 1e9)
    } else if b >= 1e6 {
        format!("{:.0} MB", b / 1e6)
    } else {
        format!("{:.0} kB", b / 1e3)
    }
}

fn meminfo(key: &str) -> Option<u64> {
    let s = std::fs::read_to_string("/proc/meminfo").ok()?;
    let line = s.lines().find(|l| l.starts_with(key))?;
    Some(line.split_whitespace().nth(1)?.parse::<u64>().ok()? * 1024)
}

/// The memory limit of this process's cgroup (v2 `memory.max`, v1 `memory.limit_in_bytes`),
/// as Slurm and Kubernetes set it, if there is one.
fn cgroup_limit() -> Option<u64> {
    let cg = std::fs::read_to_string("/proc/self/cgroup").ok()?;
    for line in cg.lines() {
        let mut f = line.splitn(3, ':');
        let (_, ctrl, path) = (f.next()?, f.next()?, f.next()?);
        let file = match ctrl {
            "" => format!("/sys/fs/cgroup{path}/memory.max"),
            c if c.split(',').any(|x| x == "memory") => {
                format!("/sys/fs/cgroup/memory{path}/memory.limit_in_bytes")
            }
            _ => continue,
        };
        if let Some(v) =
            std::fs::read_to_string(file).ok().and_then(|s| s.trim().parse::<u64>().ok())
            && v < (1 << 60)
        {
            return Some(v);
        }
    }
    None
}

/// The memory a shard may use: `[run] memory_limit_gb` if set, else what the machine has
/// available (and its cgroup allows); with where the figure comes from.
pub fn limit(memory_limit_gb: Option<f64>) -> Option<(u64, String)> {
    if let Some(g) = memory_limit_gb {
        return Some(((g * 1e9) as u64, format!("[run] memory_limit_gb = {g}")));
    }
    let avail = meminfo("MemAvailable:")?;
    match cgroup_limit() {
        Some(c) if c < avail => Some((c, "memory limit of this job's cgroup".into())),
        _ => Some((avail, "memory available on this machine".into())),
    }
}

/// Checks that `threads` workers running cases of `largest` bytes (case `case`) fit in
/// `limit`.
pub fn check(
    largest: CaseMemory,
    case: u64,
    threads: usize,
    limit: Option<(u64, String)>,
) -> Result<(), MemoryError> {
    let Some((limit, limit_from)) = limit else { return Ok(()) };
    if largest.bytes.saturating_add(BASE_BYTES) > limit {
        return Err(MemoryError::CaseTooLarge {
            case,
            need: largest.bytes,
            samples: largest.samples,
            columns: largest.columns,
            limit,
            limit_from,
        });
    }
    let need = largest.bytes.saturating_mul(threads as u64).saturating_add(BASE_BYTES);
    if need > limit {
        let fit = ((limit - BASE_BYTES) / largest.bytes.max(1)).max(1) as usize;
        return Err(MemoryError::TooManyWorkers {
            threads,
            case,
            per_case: largest.bytes,
            need,
            limit,
            limit_from,
            fit,
        });
    }
    Ok(())
}
