//! `--dry-run`: the case count, the simulations they need, the first cases, a run-time estimate
//! from a short calibration run of the shard's first case, and the memory a case needs; writes
//! nothing. Nothing here walks more than [`SIM_COUNT_MAX`] cases: a 1e8-case spec answers in
//! seconds, in bounded memory.

use std::time::Instant;

use rayon::prelude::*;

use super::Shard;
use crate::error::SweepError;
use crate::exec::{Outcome, Post, Scratch, execute};
use crate::memory::{self, CaseMemory, MemoryError};
use crate::spec::Sweep;

/// Most cases whose step counts are summed exactly; above, a sample of this many spread over
/// the shard gives the mean.
const STEP_SAMPLE: u64 = 10_000;

/// Most cases of a shard whose simulations are counted; above, the estimate counts cases
/// (an upper bound when cases share simulations).
pub const SIM_COUNT_MAX: u64 = 1_000_000;

/// What `--dry-run` shows.
#[derive(Debug, Clone)]
pub struct DryRun {
    /// Cases of the whole sweep.
    pub total: u64,
    /// Cases of the shard.
    pub selected: u64,
    /// The first cases of the shard: index, id, `axis=value` list.
    pub first: Vec<(u64, String, String)>,
    /// Simulations the shard's cases need (cases that differ only in post-processing or their
    /// noise repeat share one); `None` above [`SIM_COUNT_MAX`] cases (then taken as one per
    /// case).
    pub simulations: Option<u64>,
    /// Solver speed measured on a shortened first case, steps/s.
    pub steps_per_s: f64,
    /// Integration steps of the shard's simulations.
    pub total_steps: f64,
    /// `Some(n)`: the step count is extrapolated from `n` cases spread over the shard (the
    /// spec's axes change the run length); `None`: exact.
    pub steps_sampled: Option<u64>,
    /// Estimated wall time of the shard on `threads` workers, s.
    pub estimate_s: f64,
    /// Cases checked before running, and the largest memory estimate among them.
    pub checked: Option<(u64, (u64, CaseMemory))>,
    /// The memory the shard may use, and where the figure comes from.
    pub memory_limit: Option<(u64, String)>,
    /// Whether `threads` workers fit in it.
    pub memory_verdict: Result<(), MemoryError>,
}

/// Number of cases of `shard` among `total`.
pub fn shard_len(shard: Shard, total: u64) -> u64 {
    let (i, n) = (u64::from(shard.index), u64::from(shard.count));
    if total > i { (total - 1 - i) / n + 1 } else { 0 }
}

/// The shard's `k`-th case.
fn shard_case(shard: Shard, k: u64) -> u64 {
    u64::from(shard.index) + k * u64::from(shard.count)
}

/// Integration steps of the shard's cases: exact when no axis changes `sim.*` (every case then
/// runs as long as the base) or the shard is small, else the mean of a spread sample.
fn steps(sweep: &Sweep, shard: Shard, selected: u64) -> (f64, Option<u64>) {
    let count = |cfg: &gearsim_core::ModelConfig| (cfg.sim.t_end_s / cfg.sim.dt_s).round();
    let sim_axes = sweep.spec.axes.iter().any(|a| a.paths.iter().any(|p| p.starts_with("sim.")));
    if !sim_axes {
        return (count(&sweep.spec.base) * selected as f64, None);
    }
    let n = selected.min(STEP_SAMPLE);
    let ks: Vec<u64> =
        (0..n).map(|j| if n > 1 { j * (selected - 1) / (n - 1) } else { 0 }).collect();
    let sum: f64 = ks
        .par_iter()
        .map(|&k| sweep.case_plan(shard_case(shard, k)).map(|c| count(&c.config)).unwrap_or(0.0))
        .sum();
    let mean = sum / n.max(1) as f64;
    (mean * selected as f64, (n < selected).then_some(n))
}

/// Calibrates on a short run of the shard's first case and estimates the run time.
pub fn dry_run(
    sweep: &Sweep,
    shard: Shard,
    threads: usize,
    show: usize,
) -> Result<DryRun, SweepError> {
    let selected = shard_len(shard, sweep.plan.len());
    let mut first = Vec::new();
    for k in 0..selected.min(show as u64) {
        let i = shard_case(shard, k);
        let c = sweep
            .case_plan(i)
            .map_err(|e| SweepError::Case { index: i, message: e.to_string() })?;
        first.push((i, c.id, sweep.describe(&c.params)));
    }
    let simulations = (selected <= SIM_COUNT_MAX).then(|| {
        let input = sweep.split_input();
        crate::spec::split::count_simulations(&input, (0..selected).map(|k| shard_case(shard, k)))
    });
    let (case_steps, steps_sampled) = steps(sweep, shard, selected);
    // The mean steps per case times the simulations (the cases of one simulation share it).
    let runs = simulations.unwrap_or(selected);
    let total_steps = case_steps / selected.max(1) as f64 * runs as f64;
    let mut steps_per_s = f64::NAN;
    if selected > 0 {
        let i = shard_case(shard, 0);
        let mut cfg = sweep
            .case_plan(i)
            .map_err(|e| SweepError::Case { index: i, message: e.to_string() })?
            .config;
        // About 100 000 steps (0.2 s of wall time at the paper preset's speed), on whole samples.
        let interval = 1.0 / cfg.sim.output_rate_hz;
        let t = ((100_000.0 * cfg.sim.dt_s / interval).ceil() * interval).min(cfg.sim.t_end_s);
        cfg.sim.t_end_s = t;
        cfg.sim.steady_start_s = 0.0;
        let t0 = Instant::now();
        let post = Post { sensor: &sweep.spec.sensor, features: &sweep.spec.features, seed: 0 };
        let out = execute(&cfg, post, None, &|| false, &mut Scratch::default());
        let wall = t0.elapsed().as_secs_f64();
        if matches!(out, Outcome::Ok { .. }) {
            steps_per_s = (cfg.sim.t_end_s / cfg.sim.dt_s).round() / wall.max(1e-9);
        }
    }
    let workers = threads.clamp(1, runs.max(1) as usize);
    let estimate_s = total_steps / steps_per_s / workers as f64;
    let memory_limit = memory::limit(sweep.run.memory_limit_gb);
    let memory_verdict = match sweep.checked {
        Some((_, (case, largest))) => memory::check(largest, case, workers, memory_limit.clone()),
        None => Ok(()),
    };
    Ok(DryRun {
        total: sweep.plan.len(),
        selected,
        first,
        simulations,
        steps_per_s,
        total_steps,
        steps_sampled,
        estimate_s,
        checked: sweep.checked,
        memory_limit,
        memory_verdict,
    })
}
