//! `gearsim features`: a dataset's feature table computed again from its stored waveforms
//! (with the sensor chain they were recorded with), into a new dataset, without simulating.
//! The work is in `sweep::runner::refeature`.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{Context, Result};
use clap::Args;

use crate::sweep_cmd::{
    EXIT_INTERRUPTED, EXIT_NOT_OK, ProgressMode, default_threads, progress_display, stop_flag,
    threads_text,
};
use sweep::Sweep;
use sweep::runner::refeature::{RefeatureOptions, refeature};

/// Arguments of `gearsim features`.
#[derive(Args, Debug)]
pub struct FeaturesArgs {
    /// The dataset whose stored waveforms are read (its `[waveforms]` must hold the signals
    /// the features read and the tachometers, from the steady window to the end).
    pub dir: PathBuf,
    /// The new dataset directory (created; rerun the same command to resume it).
    #[arg(long)]
    pub out: PathBuf,
    /// A sweep spec whose `[features]` and `[baseline]` tables replace the dataset's (its
    /// other tables are ignored; its `[sensor]` must be the dataset's: another sensor chain needs new
    /// simulations). Default: the dataset's own settings, which reproduce its table.
    #[arg(long)]
    pub spec: Option<PathBuf>,
    /// Leave out the source's part files that fail their check (named in the output and in
    /// the new dataset's shard manifest; their cases are missing) instead of refusing it.
    #[arg(long)]
    pub skip_damaged: bool,
    /// Compute again the rows of `--out` that are not ok (for example after the source's
    /// waveform parts were restored).
    #[arg(long)]
    pub retry_failed: bool,
    /// Worker threads (default: SLURM_CPUS_PER_TASK, else all cores).
    #[arg(long)]
    pub threads: Option<usize>,
    /// Progress display.
    #[arg(long, value_enum, default_value_t = ProgressMode::Auto)]
    pub progress: ProgressMode,
}

/// Runs `gearsim features`.
pub fn run(args: &FeaturesArgs) -> Result<ExitCode> {
    let (features, baseline) = match &args.spec {
        None => (None, None),
        Some(path) => {
            let spec = Sweep::load(path)?;
            let source = sweep::dataset::DatasetDir::new(&args.dir).load_sweep()?;
            if spec.spec.sensor != source.spec.sensor {
                anyhow::bail!(
                    "{}: its `[sensor]` differs from the dataset's; the stored waveforms were \
                     recorded with the dataset's sensor chain, so another one needs new \
                     simulations (`gearsim sweep`)",
                    path.display()
                );
            }
            (Some(spec.spec.features), Some(spec.spec.baseline))
        }
    };
    let threads = args.threads.unwrap_or_else(default_threads).max(1);
    let stop = stop_flag()?;
    let mut progress = progress_display(args.progress);
    let opts = RefeatureOptions {
        source: args.dir.clone(),
        out: args.out.clone(),
        features,
        baseline,
        threads,
        skip_damaged: args.skip_damaged,
        retry_failed: args.retry_failed,
    };
    let s = refeature(&opts, progress.as_mut(), &stop)
        .with_context(|| format!("gearsim features {}", args.dir.display()))?;
    for n in &s.run.notes {
        say!("features: {n}");
    }
    if !s.damaged_skipped.is_empty() {
        say!(
            "features: {} damaged part(s) of the source left out (--skip-damaged; recorded in \
             the new dataset's shard manifest), their cases are missing:",
            s.damaged_skipped.len()
        );
        for (p, why) in &s.damaged_skipped {
            say!("  {p}: {why}");
        }
    }
    let counts: Vec<String> = s.run.counts.iter().map(|(k, v)| format!("{k} {v}")).collect();
    say!(
        "features: {} cases from stored waveforms (0 simulations) in {:.2} s on {}{}{}",
        s.recomputed,
        s.run.wall_s,
        threads_text(threads),
        if counts.is_empty() { String::new() } else { format!(": {}", counts.join(", ")) },
        if s.run.skipped > 0 { format!("; {} already done", s.run.skipped) } else { String::new() },
    );
    if s.copied > 0 {
        say!("features: {} cases not ok in the source are copied with their status", s.copied);
    }
    if s.missing > 0 && !s.damaged_skipped.is_empty() {
        say!(
            "features: {} cases are missing: in the damaged parts left out, or not in the source \
             dataset yet (repair it with `gearsim sweep --resume`, then run this again)",
            s.missing
        );
    } else if s.missing > 0 {
        say!(
            "features: {} cases are not in the source dataset yet (finish it, then run this again)",
            s.missing
        );
    }
    if !s.bit_exact {
        say!(
            "features: the record was computed in f64 and the waveforms store f32, so the \
             features differ from the source's by that rounding; `[sensor] precision = \"f32\"` \
             makes them equal bit for bit"
        );
    }
    say!("features: dataset {}", args.out.display());
    if s.run.interrupted {
        say!("features: interrupted; the finished cases are saved: rerun to do the rest");
        return Ok(ExitCode::from(EXIT_INTERRUPTED));
    }
    Ok(if s.run.not_ok > 0 || s.missing > 0 {
        ExitCode::from(EXIT_NOT_OK)
    } else {
        ExitCode::SUCCESS
    })
}
