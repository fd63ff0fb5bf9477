//! `gearsim sweep` and `gearsim merge`: argument parsing, shard detection, Ctrl-C, progress
//! display and the final report. The work is in the `sweep` crate.

use std::io::IsTerminal;
use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::Arc;
use std::sync::atomic::AtomicBool;
use std::time::Instant;

use anyhow::{Context, Result, bail};
use clap::{Args, ValueEnum};
use indicatif::{ProgressBar, ProgressStyle};

use sweep::runner::CaseReport;
use sweep::{MergeOptions, Progress, RunOptions, Shard, Status, Sweep};

/// Exit code of a run stopped by Ctrl-C or SIGTERM (128 + SIGINT).
pub(crate) const EXIT_INTERRUPTED: u8 = 130;
/// Exit code of a run in which some case is not `ok`, or of an incomplete merge.
pub(crate) const EXIT_NOT_OK: u8 = 1;

/// How progress is shown.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum ProgressMode {
    /// A bar when stderr is a terminal, log lines otherwise.
    Auto,
    /// A progress bar.
    Bar,
    /// A log line every 10 s.
    Log,
    /// Nothing but the final report.
    None,
}

/// Arguments of `gearsim sweep`.
#[derive(Args, Debug)]
pub struct SweepArgs {
    /// Sweep spec (TOML, see docs/sweeps.md).
    pub spec: PathBuf,
    /// Dataset directory (created; shards of one sweep share it).
    #[arg(long, required_unless_present = "dry_run")]
    pub out: Option<PathBuf>,
    /// Worker threads (default: SLURM_CPUS_PER_TASK, else all cores).
    #[arg(long)]
    pub threads: Option<usize>,
    /// Run shard I of N: the cases with case_index % N == I [default: from
    /// SLURM_ARRAY_TASK_ID/_COUNT/_MIN, JOB_COMPLETION_INDEX or AWS_BATCH_JOB_ARRAY_INDEX].
    #[arg(long, value_name = "I/N")]
    pub shard: Option<String>,
    /// Number of shards when the index comes from JOB_COMPLETION_INDEX or
    /// AWS_BATCH_JOB_ARRAY_INDEX.
    #[arg(long, value_name = "N")]
    pub shards: Option<u32>,
    /// Run only the cases the directory does not hold yet.
    #[arg(long)]
    pub resume: bool,
    /// Also rerun cases whose status is not `ok` (implies --resume).
    #[arg(long)]
    pub retry_failed: bool,
    /// Print the case count, the first cases and a run-time estimate; write nothing.
    #[arg(long)]
    pub dry_run: bool,
    /// Progress display.
    #[arg(long, value_enum, default_value_t = ProgressMode::Auto)]
    pub progress: ProgressMode,
    /// Take over the shard's lock even if its holder looks alive (a run on a node that died
    /// less than 10 minutes ago; see docs/sweeps.md, "Locks").
    #[arg(long)]
    pub break_lock: bool,
    /// Do not print warnings of this code (e.g. `base-pitch-mismatch`); repeatable.
    #[arg(long = "allow-warning", value_name = "CODE")]
    pub allow_warnings: Vec<String>,
}

/// Arguments of `gearsim merge`.
#[derive(Args, Debug)]
pub struct MergeArgs {
    /// Dataset directory.
    pub dir: PathBuf,
    /// Rewrite all parts into few files sorted by case_index (`part-merged-*.parquet`).
    #[arg(long)]
    pub compact: bool,
    /// Rows per compacted file.
    #[arg(long, default_value_t = 1_000_000)]
    pub rows_per_file: usize,
    /// Take over the merge lock even if its holder looks alive.
    #[arg(long)]
    pub break_lock: bool,
}

pub(crate) fn default_threads() -> usize {
    std::env::var("SLURM_CPUS_PER_TASK")
        .ok()
        .and_then(|v| v.trim().parse().ok())
        .filter(|&n: &usize| n > 0)
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()))
}

fn shard_of(args: &SweepArgs) -> Result<(Shard, String)> {
    if let Some(s) = &args.shard {
        return Ok((
            Shard::parse(s).map_err(anyhow::Error::msg).context("--shard")?,
            "--shard".into(),
        ));
    }
    let env = |k: &str| std::env::var(k).ok().filter(|v| !v.trim().is_empty());
    match Shard::from_env(&env, args.shards).map_err(anyhow::Error::msg)? {
        Some(found) => Ok(found),
        None if args.shards.is_some() => {
            bail!(
                "--shards N needs JOB_COMPLETION_INDEX or AWS_BATCH_JOB_ARRAY_INDEX; or give --shard I/N"
            )
        }
        None => Ok((Shard::ALL, "default".into())),
    }
}

fn fmt_duration(s: f64) -> String {
    if !s.is_finite() {
        return "?".into();
    }
    if s < 10.0 {
        return format!("{s:.1}s");
    }
    let s = s.round() as u64;
    match s {
        0..60 => format!("{s}s"),
        60..3600 => format!("{}m{:02}s", s / 60, s % 60),
        _ => format!("{}h{:02}m", s / 3600, (s % 3600) / 60),
    }
}

pub(crate) fn threads_text(n: usize) -> String {
    if n == 1 { "1 thread".into() } else { format!("{n} threads") }
}

/// Reports a failed case once (the first few only).
fn failure_line(r: &CaseReport) -> String {
    format!("case {}: {}: {}", r.index, r.status.as_str(), r.error.as_deref().unwrap_or(""))
}

const MAX_FAILURE_LINES: u64 = 20;

struct BarProgress {
    bar: ProgressBar,
    not_ok: u64,
}

impl Progress for BarProgress {
    fn start(&mut self, todo: u64, _selected: u64) {
        self.bar.set_length(todo);
    }

    fn case_done(&mut self, r: &CaseReport) {
        if r.status != Status::Ok {
            self.not_ok += 1;
            if self.not_ok <= MAX_FAILURE_LINES {
                self.bar.println(failure_line(r));
            }
            self.bar.set_message(format!("{} not ok", self.not_ok));
        }
        self.bar.inc(1);
    }

    fn finish(&mut self) {
        self.bar.finish();
    }
}

struct LogProgress {
    todo: u64,
    done: u64,
    not_ok: u64,
    started: Instant,
    last: Instant,
}

impl LogProgress {
    fn line(&self) {
        let t = self.started.elapsed().as_secs_f64();
        let rate = self.done as f64 / t.max(1e-9);
        let eta = (self.todo - self.done) as f64 / rate;
        say!(
            "sweep: {}/{} cases ({:.1} %), {:.2} cases/s, elapsed {}, ETA {}, {} not ok",
            self.done,
            self.todo,
            100.0 * self.done as f64 / self.todo.max(1) as f64,
            rate,
            fmt_duration(t),
            if self.done == 0 { "?".into() } else { fmt_duration(eta) },
            self.not_ok
        );
    }
}

impl Progress for LogProgress {
    fn start(&mut self, todo: u64, selected: u64) {
        self.todo = todo;
        say!("sweep: running {todo} of the shard's {selected} cases");
    }

    fn case_done(&mut self, r: &CaseReport) {
        self.done += 1;
        if r.status != Status::Ok {
            self.not_ok += 1;
            if self.not_ok <= MAX_FAILURE_LINES {
                say!("sweep: {}", failure_line(r));
            }
        }
        if self.last.elapsed().as_secs_f64() >= 10.0 {
            self.last = Instant::now();
            self.line();
        }
    }

    fn finish(&mut self) {
        self.line();
    }
}

/// A flag Ctrl-C or SIGTERM sets: the first stops the run cleanly (finished cases are saved),
/// a second one exits at once.
pub(crate) fn stop_flag() -> Result<Arc<AtomicBool>> {
    let stop = Arc::new(AtomicBool::new(false));
    for sig in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        signal_hook::flag::register_conditional_shutdown(
            sig,
            i32::from(EXIT_INTERRUPTED),
            stop.clone(),
        )?;
        signal_hook::flag::register(sig, stop.clone())?;
    }
    Ok(stop)
}

/// The progress display `mode` asks for.
pub(crate) fn progress_display(mode: ProgressMode) -> Box<dyn Progress> {
    let mode = match mode {
        ProgressMode::Auto if std::io::stderr().is_terminal() => ProgressMode::Bar,
        ProgressMode::Auto => ProgressMode::Log,
        m => m,
    };
    match mode {
        ProgressMode::Bar => {
            let bar = ProgressBar::new(0);
            bar.set_style(
                ProgressStyle::with_template(
                    "{spinner} [{elapsed_precise}] {wide_bar} {pos}/{len} cases  {per_sec}  ETA {eta}  {msg}",
                )
                .expect("valid template"),
            );
            Box::new(BarProgress { bar, not_ok: 0 })
        }
        ProgressMode::Log => {
            let now = Instant::now();
            Box::new(LogProgress { todo: 0, done: 0, not_ok: 0, started: now, last: now })
        }
        _ => Box::new(sweep::runner::NoProgress),
    }
}

/// Runs `gearsim sweep`.
pub fn run_sweep(args: &SweepArgs) -> Result<ExitCode> {
    for code in &args.allow_warnings {
        sweep::spec::check_warning_code(code)
            .map_err(anyhow::Error::msg)
            .context("--allow-warning")?;
    }
    let threads = args.threads.unwrap_or_else(default_threads).max(1);
    // The up-front check builds every case's model in parallel: on as many threads as the run
    // will use, so that `--threads 1` on a shared node never takes every core for it. (More
    // than the runner allows is refused by the runner, with its message.)
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads.min(sweep::runner::MAX_THREADS))
        .build()
        .context("starting the thread pool")?;
    let sweep = pool.install(|| Sweep::load(&args.spec))?;
    for w in sweep.shown_warnings(&args.allow_warnings) {
        say!("warning: {w} (silence with --allow-warning {} or [run] allow_warnings)", w.code);
    }
    let (shard, source) = shard_of(args)?;
    if args.dry_run {
        return pool.install(|| dry_run(&sweep, shard, &source, threads));
    }
    // The run starts its own workers.
    drop(pool);
    let out = args.out.clone().expect("clap requires --out without --dry-run");

    let stop = stop_flag()?;
    let mut progress = progress_display(args.progress);
    say!(
        "sweep `{}`: {} cases, shard {shard} ({source}), {}, spec hash {}",
        sweep.spec.name,
        sweep.plan.len(),
        threads_text(threads),
        &sweep.hash[..12]
    );
    let opts = RunOptions {
        out: out.clone(),
        threads,
        shard,
        resume: args.resume || args.retry_failed,
        retry_failed: args.retry_failed,
        break_lock: args.break_lock,
    };
    let s = sweep::run(&sweep, &opts, progress.as_mut(), &stop)?;
    for n in &s.notes {
        say!("sweep: {n}");
    }
    let counts: Vec<String> = s.counts.iter().map(|(k, v)| format!("{k} {v}")).collect();
    say!(
        "sweep: ran {} cases ({} simulation{} for {} cases) in {:.2} s ({:.3} cases/s on {}; writer {:.2} % of wall){}{}",
        s.ran,
        s.simulations,
        if s.simulations == 1 { "" } else { "s" },
        s.ran,
        s.wall_s,
        s.cases_per_s(),
        threads_text(s.threads),
        100.0 * s.writer_s / s.wall_s.max(1e-9),
        if counts.is_empty() { String::new() } else { format!(": {}", counts.join(", ")) },
        if s.skipped > 0 { format!("; {} already done", s.skipped) } else { String::new() },
    );
    say!("sweep: dataset {}", out.display());
    if s.interrupted {
        say!(
            "sweep: interrupted; the finished cases are saved: rerun with --resume to run the rest"
        );
        return Ok(ExitCode::from(EXIT_INTERRUPTED));
    }
    if s.not_ok > 0 {
        say!(
            "sweep: {} cases of this shard are not ok (see the status and error columns; --retry-failed reruns them)",
            s.not_ok
        );
        return Ok(ExitCode::from(EXIT_NOT_OK));
    }
    Ok(ExitCode::SUCCESS)
}

fn dry_run(sweep: &Sweep, shard: Shard, source: &str, threads: usize) -> Result<ExitCode> {
    let d = sweep::dry_run(sweep, shard, threads, 10)?;
    outln!("spec `{}` (hash {}): {} cases", sweep.spec.name, &sweep.hash[..12], d.total)?;
    let sims = match d.simulations {
        Some(n) => format!(
            ", {n} simulations (cases that differ only in post-processing or their repeat share one)"
        ),
        None => format!(
            ", simulations not counted (over {} cases): the estimate takes one per case",
            sweep::runner::SIM_COUNT_MAX
        ),
    };
    outln!("shard {shard} ({source}): {} cases{sims}", d.selected)?;
    let names: Vec<&str> = sweep.spec.axes.iter().map(|a| a.name.as_str()).collect();
    outln!("axes: {}", if names.is_empty() { "(none)".into() } else { names.join(", ") })?;
    outln!("feature columns: {}", sweep.schema.feature_columns.len())?;
    if let Some(w) = &sweep.spec.waveforms {
        outln!(
            "waveforms: {} from {} s for {} s at {} Hz",
            w.signals.join(", "),
            w.start_s,
            w.duration_s,
            w.rate_hz
        )?;
    }
    outln!("first cases:")?;
    for (i, id, desc) in &d.first {
        outln!("  case {i:>6}  {id}  {desc}")?;
    }
    if d.selected > d.first.len() as u64 {
        outln!("  ... {} more", d.selected - d.first.len() as u64)?;
    }
    if let Some((checked, (case, m))) = d.checked {
        outln!("checked before running: {checked} of {} cases", d.total)?;
        outln!(
            "memory: about {} per case (case {case}, the largest checked: {} samples x {} columns), {} for {}",
            sweep::memory::gb(m.bytes),
            m.samples,
            m.columns,
            sweep::memory::gb(
                m.bytes * threads.min(d.selected.max(1) as usize) as u64
                    + sweep::memory::BASE_BYTES
            ),
            threads_text(threads.min(d.selected.max(1) as usize))
        )?;
    }
    if let Some((limit, from)) = &d.memory_limit {
        outln!("memory allowed: {} ({from})", sweep::memory::gb(*limit))?;
    }
    if let Err(e) = &d.memory_verdict {
        outln!("a run would be refused: {e}")?;
    }
    let sampled = match d.steps_sampled {
        Some(n) => format!(" (the mean run length of {n} cases spread over the shard)"),
        None => String::new(),
    };
    if d.steps_per_s.is_finite() {
        outln!(
            "calibration: {:.0} steps/s on one thread (a short run of the shard's first case)",
            d.steps_per_s
        )?;
        outln!(
            "estimate: {:.3e} steps in all{sampled} -> about {} on {} (solver time; features and I/O add little)",
            d.total_steps,
            fmt_duration(d.estimate_s),
            threads_text(threads.min(d.selected.max(1) as usize))
        )?;
    } else {
        outln!(
            "calibration: the first case did not run to the end (diverged or failed): no estimate"
        )?;
    }
    let rss = sweep::dataset::peak_rss_bytes().map_or("?".into(), sweep::memory::gb);
    outln!("dry run: nothing written (peak memory of this process: {rss})")?;
    Ok(ExitCode::SUCCESS)
}

/// Runs `gearsim merge`.
pub fn run_merge(args: &MergeArgs) -> Result<ExitCode> {
    let opts = MergeOptions {
        compact: args.compact,
        rows_per_file: args.rows_per_file.max(1),
        break_lock: args.break_lock,
    };
    let r = sweep::merge(&args.dir, &opts)?;
    let sweep = sweep::merge::dataset_sweep(&args.dir)?;
    outln!("merge {}: {} of {} cases present", args.dir.display(), r.present, r.total)?;
    if r.recovered > 0 {
        outln!("recovered {} rows from the journals of interrupted runs", r.recovered)?;
    }
    for n in &r.notes {
        outln!("note: {n}")?;
    }
    let counts: Vec<String> = r.status_counts.iter().map(|(k, v)| format!("{k} {v}")).collect();
    if !counts.is_empty() {
        outln!("status: {}", counts.join(", "))?;
    }
    let show = |what: &str, list: Vec<String>| -> std::io::Result<()> {
        if !list.is_empty() {
            outln!("{what}: {}", list.len())?;
            for l in list.iter().take(20) {
                outln!("  {l}")?;
            }
            if list.len() > 20 {
                outln!("  ... {} more (all in _manifest.json)", list.len() - 20)?;
            }
        }
        Ok(())
    };
    show(
        "missing cases",
        r.missing
            .iter()
            .map(|&i| format!("case {i}: {}", sweep.describe(&sweep.plan.case(i))))
            .collect(),
    )?;
    show(
        "duplicate cases",
        r.duplicates
            .iter()
            .map(|(i, files)| {
                let names: Vec<String> = files.iter().map(|f| f.display().to_string()).collect();
                format!("case {i} in {}", names.join(", "))
            })
            .collect(),
    )?;
    show(
        "unexpected rows (case id not of this spec)",
        r.unexpected.iter().map(|(i, id)| format!("case {i}: id {id}")).collect(),
    )?;
    show(
        "damaged parts (left in place; `gearsim sweep SPEC --out DIR --resume` reruns their cases)",
        r.damaged.iter().map(|(p, why)| format!("{}: {why}", p.display())).collect(),
    )?;
    show(
        "running shards (incomplete: merge again when they have finished)",
        r.running.iter().map(|(l, h)| format!("{l}: {h}")).collect(),
    )?;
    if !r.waveforms.clean() {
        let w = &r.waveforms;
        show(
            &format!(
                "waveform rows that do not follow their case ({} orphans, {} missing, {} duplicated; --resume fixes them)",
                w.orphans, w.missing, w.duplicates
            ),
            w.examples.clone(),
        )?;
    }
    if let Some(d) = &r.values_digest {
        outln!("values digest: {d}")?;
    }
    if let Some(d) = &r.waveforms_digest {
        outln!("waveforms digest: {d} ({} rows)", r.waveform_rows)?;
    }
    outln!("case id digest: {}", r.case_id_digest)?;
    if r.compacted {
        outln!("compacted: {} files", r.files.len())?;
    }
    outln!("manifest: {}", args.dir.join("_manifest.json").display())?;
    Ok(if r.complete() { ExitCode::SUCCESS } else { ExitCode::from(EXIT_NOT_OK) })
}
