//! `--dry-run`: the case count, the first cases and a run-time estimate from a short
//! calibration run of the shard's first case; writes nothing.

use std::time::Instant;

use rayon::prelude::*;

use super::Shard;
use crate::error::SweepError;
use crate::exec::{Outcome, Scratch, execute};
use crate::spec::Sweep;

/// What `--dry-run` shows.
#[derive(Debug, Clone)]
pub struct DryRun {
    /// Cases of the whole sweep.
    pub total: u64,
    /// Cases of the shard.
    pub selected: u64,
    /// The first cases of the shard: index, id, `axis=value` list.
    pub first: Vec<(u64, String, String)>,
    /// Solver speed measured on a shortened first case \[steps/s\].
    pub steps_per_s: f64,
    /// Integration steps of the shard's cases.
    pub total_steps: f64,
    /// Estimated wall time of the shard on `threads` workers \[s\].
    pub estimate_s: f64,
}

/// Calibrates on a short run of the shard's first case and estimates the run time.
pub fn dry_run(
    sweep: &Sweep,
    shard: Shard,
    threads: usize,
    show: usize,
) -> Result<DryRun, SweepError> {
    let selected: Vec<u64> = (0..sweep.plan.len()).filter(|&i| shard.contains(i)).collect();
    let mut first = Vec::new();
    for &i in selected.iter().take(show) {
        let c = sweep.case(i).map_err(|message| SweepError::Case { index: i, message })?;
        first.push((i, c.id, sweep.describe(&c.params)));
    }
    let step_count = |cfg: &gearsim_core::ModelConfig| (cfg.sim.t_end_s / cfg.sim.dt_s).round();
    let total_steps: f64 = selected
        .par_iter()
        .map(|&i| sweep.case(i).map(|c| step_count(&c.config)).unwrap_or(0.0))
        .sum();
    let mut steps_per_s = f64::NAN;
    if let Some(&i) = selected.first() {
        let mut cfg =
            sweep.case(i).map_err(|message| SweepError::Case { index: i, message })?.config;
        // About 100 000 steps (0.2 s of wall time at the paper preset's speed), on whole samples.
        let interval = 1.0 / cfg.sim.output_rate_hz;
        let t = ((100_000.0 * cfg.sim.dt_s / interval).ceil() * interval).min(cfg.sim.t_end_s);
        cfg.sim.t_end_s = t;
        cfg.sim.steady_start_s = 0.0;
        let t0 = Instant::now();
        let out = execute(
            &cfg,
            &sweep.spec.features,
            &sweep.feature_columns,
            0,
            None,
            &|| false,
            &mut Scratch::default(),
        );
        let wall = t0.elapsed().as_secs_f64();
        if matches!(out, Outcome::Ok { .. }) {
            steps_per_s = step_count(&cfg) / wall.max(1e-9);
        }
    }
    let workers = threads.clamp(1, selected.len().max(1)) as f64;
    let estimate_s = total_steps / steps_per_s / workers;
    Ok(DryRun {
        total: sweep.plan.len(),
        selected: selected.len() as u64,
        first,
        steps_per_s,
        total_steps,
        estimate_s,
    })
}
