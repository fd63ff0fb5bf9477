//! Running a sweep: shard selection, resume, the rayon worker pool feeding the single
//! `writer` thread, failure isolation, and the shard manifest. [`dry_run()`] estimates a run
//! without writing.

mod dry_run;
pub mod refeature;
mod resume;
mod writer;

use std::collections::BTreeMap;
use std::panic::{AssertUnwindSafe, catch_unwind};
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{RecvTimeoutError, sync_channel};
use std::time::{Duration, Instant};

use rayon::prelude::*;

pub use dry_run::{DryRun, SIM_COUNT_MAX, dry_run, shard_len};

use crate::dataset::manifest::{RunRecord, ShardManifest, now_unix};
use crate::dataset::{self, CaseRow, DatasetDir, Divergence, Layout, Status, WaveRow};
use crate::error::SweepError;
use crate::exec::{
    FeatureConfig, Outcome, Post, Scratch, WaveformWindow, WorkerScratch, keep, process,
    simulate_model,
};
use crate::plan::PlanError;
use crate::spec::Sweep;
use writer::Writer;

/// One shard of a sweep: the cases with `case_index % count == index`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Shard {
    /// 0-based shard number.
    pub index: u32,
    /// Number of shards.
    pub count: u32,
}

impl Shard {
    /// The whole sweep.
    pub const ALL: Shard = Shard { index: 0, count: 1 };

    /// Parses `I/N`.
    pub fn parse(s: &str) -> Result<Shard, String> {
        let (i, n) = s.split_once('/').ok_or_else(|| format!("`{s}`: expected I/N, e.g. 0/4"))?;
        let i: u32 = i.trim().parse().map_err(|_| format!("`{s}`: I must be a whole number"))?;
        let n: u32 = n.trim().parse().map_err(|_| format!("`{s}`: N must be a whole number"))?;
        Shard::new(i, n).map_err(|e| format!("`{s}`: {e}"))
    }

    /// Checks `index < count`.
    pub fn new(index: u32, count: u32) -> Result<Shard, String> {
        if count == 0 || index >= count {
            return Err(format!("shard {index} of {count}: needs 0 <= I < N"));
        }
        Ok(Shard { index, count })
    }

    /// The shard a batch scheduler gives this process, read through `env`:
    /// `SLURM_ARRAY_TASK_ID - SLURM_ARRAY_TASK_MIN` of `SLURM_ARRAY_TASK_COUNT`; else
    /// `JOB_COMPLETION_INDEX` (Kubernetes Indexed Job) or `AWS_BATCH_JOB_ARRAY_INDEX` of
    /// `shards`. `None` when none is set.
    pub fn from_env(
        env: &dyn Fn(&str) -> Option<String>,
        shards: Option<u32>,
    ) -> Result<Option<(Shard, String)>, String> {
        let num = |k: &str| -> Result<Option<u32>, String> {
            match env(k) {
                None => Ok(None),
                Some(v) => {
                    v.trim().parse().map(Some).map_err(|_| format!("{k}={v}: not a whole number"))
                }
            }
        };
        if let Some(id) = num("SLURM_ARRAY_TASK_ID")? {
            let min = num("SLURM_ARRAY_TASK_MIN")?.unwrap_or(0);
            let count = match (num("SLURM_ARRAY_TASK_COUNT")?, shards) {
                (Some(c), _) => c,
                (None, Some(n)) => n,
                (None, None) => return Err(
                    "SLURM_ARRAY_TASK_ID is set but SLURM_ARRAY_TASK_COUNT is not: pass --shards N"
                        .into(),
                ),
            };
            let i = id.checked_sub(min).ok_or("SLURM_ARRAY_TASK_ID < SLURM_ARRAY_TASK_MIN")?;
            let s = Shard::new(i, count).map_err(|e| format!("{e} (from SLURM_ARRAY_TASK_ID={id}, _MIN={min}, _COUNT={count}; the array must be contiguous, e.g. --array=0-7)"))?;
            return Ok(Some((s, "SLURM_ARRAY_TASK_ID".into())));
        }
        for k in ["JOB_COMPLETION_INDEX", "AWS_BATCH_JOB_ARRAY_INDEX"] {
            if let Some(i) = num(k)? {
                let n = shards.ok_or_else(|| {
                    format!("{k} is set: pass --shards N (the number of indices)")
                })?;
                return Ok(Some((Shard::new(i, n)?, k.to_string())));
            }
        }
        Ok(None)
    }

    /// File-name label (`0of3`).
    pub fn label(self) -> String {
        crate::dataset::parts::shard_label(self.index, self.count)
    }

    /// Whether case `i` belongs to this shard.
    pub fn contains(self, i: u64) -> bool {
        i % u64::from(self.count) == u64::from(self.index)
    }
}

impl std::fmt::Display for Shard {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}/{}", self.index, self.count)
    }
}

/// How to run.
#[derive(Debug, Clone)]
pub struct RunOptions {
    /// Dataset directory.
    pub out: PathBuf,
    /// Worker threads.
    pub threads: usize,
    /// Shard to run.
    pub shard: Shard,
    /// Run only the cases the directory does not hold yet.
    pub resume: bool,
    /// With resume: also rerun cases whose status is not `ok`.
    pub retry_failed: bool,
    /// Take over the shard's lock even if its holder looks alive.
    pub break_lock: bool,
}

/// A finished case, as the progress display sees it.
#[derive(Debug, Clone)]
pub struct CaseReport {
    /// Case index.
    pub index: u64,
    /// Status.
    pub status: Status,
    /// Wall time, s.
    pub wall_s: f64,
    /// Error message.
    pub error: Option<String>,
}

/// Receives progress from the writer thread.
pub trait Progress: Send {
    /// Before the first case: cases to run now, and of how many selected.
    fn start(&mut self, todo: u64, selected: u64);
    /// After each case.
    fn case_done(&mut self, report: &CaseReport);
    /// After the last case.
    fn finish(&mut self);
}

/// A progress sink that ignores everything.
pub struct NoProgress;

impl Progress for NoProgress {
    fn start(&mut self, _: u64, _: u64) {}
    fn case_done(&mut self, _: &CaseReport) {}
    fn finish(&mut self) {}
}

/// What a run did.
#[derive(Debug, Clone, Default)]
pub struct RunSummary {
    /// Cases of the shard.
    pub selected: u64,
    /// Already in the directory (resume).
    pub skipped: u64,
    /// Run now.
    pub ran: u64,
    /// Simulations the cases of this run needed (cases that share a `sim_id` share one).
    pub simulations: u64,
    /// Statuses of the cases run now.
    pub counts: BTreeMap<&'static str, u64>,
    /// Cases of the shard not `ok` in the dataset after the run.
    pub not_ok: u64,
    /// Stopped by the caller before all cases ran.
    pub interrupted: bool,
    /// Wall time of the run, s.
    pub wall_s: f64,
    /// Time the writer spent writing, s.
    pub writer_s: f64,
    /// Worker threads.
    pub threads: usize,
    /// Part files written now.
    pub parts_written: usize,
    /// What recovery and the checks found and did (locks taken over, damaged journal
    /// records or parts, waveform rows dropped), in words.
    pub notes: Vec<String>,
    /// Parts of the source left out because they failed their check (`gearsim features
    /// --skip-damaged`): path and why; recorded in the run's record of the shard manifest.
    pub damaged_skipped: Vec<(String, String)>,
}

impl RunSummary {
    /// Cases per second of this run.
    pub fn cases_per_s(&self) -> f64 {
        self.ran as f64 / self.wall_s.max(1e-9)
    }
}

/// Most worker threads a run may ask for.
pub const MAX_THREADS: usize = 4096;

/// Runs `opts.shard` of `sweep` into `opts.out`.
pub fn run(
    sweep: &Sweep,
    opts: &RunOptions,
    progress: &mut dyn Progress,
    stop: &AtomicBool,
) -> Result<RunSummary, SweepError> {
    let started = Instant::now();
    let started_unix = now_unix();
    let threads = opts.threads;
    if !(1..=MAX_THREADS).contains(&threads) {
        return Err(SweepError::Threads { requested: threads, max: MAX_THREADS });
    }
    // Memory next, then the pool: a case too large or a pool that cannot start must leave
    // nothing written.
    if let Some((_, (case, largest))) = sweep.checked {
        let workers = threads.min(shard_len(opts.shard, sweep.plan.len()).max(1) as usize);
        crate::memory::check(
            largest,
            case,
            workers,
            crate::memory::limit(sweep.run.memory_limit_gb),
        )?;
    }
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .thread_name(|i| format!("sweep-worker-{i}"))
        .build()
        .map_err(|e| SweepError::ThreadPool { threads, message: e.to_string() })?;
    let dir = DatasetDir::new(&opts.out);
    let layout = Layout::new(sweep);
    let label = opts.shard.label();
    dir.prepare(sweep)?;
    crate::dataset::card::write_card(&dir, sweep, &[])?;
    let ready = resume::ready(&dir, sweep, &layout, opts)?;
    let seq = dir.next_seq(&label)?;
    let mut writer = Writer::new(sweep, &layout, &dir, label, opts.shard.to_string(), seq);
    progress.start(ready.todo.len() as u64, ready.selected);
    let groups = pool.install(|| sim_groups(sweep, &ready.todo));
    let pooled = run_pool(sweep, &pool, &groups, &mut writer, progress, stop);
    let t_final = Instant::now();
    let result = pooled.result.and_then(|_| writer.roll());
    writer.busy += t_final.elapsed();
    progress.finish();
    result?;
    let interrupted = stop.load(Ordering::Relaxed) && pooled.ran < ready.todo.len() as u64;
    let summary = RunSummary {
        selected: ready.selected,
        skipped: ready.selected - ready.todo.len() as u64,
        ran: pooled.ran,
        simulations: groups.len() as u64,
        counts: pooled.counts,
        not_ok: ready.prior_not_ok + pooled.not_ok,
        interrupted,
        wall_s: started.elapsed().as_secs_f64(),
        writer_s: writer.busy.as_secs_f64(),
        threads,
        parts_written: writer.parts,
        notes: ready.notes,
        damaged_skipped: Vec::new(),
    };
    write_shard_manifest(&dir, sweep, opts.shard, &summary, started_unix)?;
    drop(ready.lock);
    Ok(summary)
}

/// What the pool and the writer did.
struct Pooled {
    result: Result<(), SweepError>,
    ran: u64,
    not_ok: u64,
    counts: BTreeMap<&'static str, u64>,
}

enum Msg {
    Row(Box<CaseRow>, Option<Box<WaveRow>>),
}

/// Runs `todo` on the pool; this thread is the writer.
fn run_pool(
    sweep: &Sweep,
    pool: &rayon::ThreadPool,
    groups: &[SimGroup],
    writer: &mut Writer<'_>,
    progress: &mut dyn Progress,
    stop: &AtomicBool,
) -> Pooled {
    let (tx, rx) = sync_channel::<Msg>(2 * pool.current_num_threads());
    let window = sweep.waveform_window();
    let timeout = sweep.run.case_timeout_s.map(Duration::from_secs_f64);
    let writer_failed = AtomicBool::new(false);
    let mut out = Pooled { result: Ok(()), ran: 0, not_ok: 0, counts: BTreeMap::new() };
    // Each group is its own rayon job (`with_max_len(1)`): by default rayon cuts a slice into a
    // few runs of consecutive items that a worker then works through alone, so near the end
    // one worker could be left with several cases the idle one cannot take; one item per job,
    // an idle worker takes any case not started.
    let scratch = WorkerScratch::for_pool(pool);
    std::thread::scope(|scope| {
        let workers = scope.spawn(|| {
            let tx = tx;
            pool.install(|| {
                groups.par_iter().with_max_len(1).for_each(|group| {
                    if stop.load(Ordering::Relaxed) || writer_failed.load(Ordering::Relaxed) {
                        return;
                    }
                    let send = |msg| {
                        // A closed channel means the writer failed: stop quietly.
                        let _ = tx.send(msg);
                    };
                    scratch.with(|scratch| {
                        run_group(sweep, group, window.as_ref(), timeout, stop, scratch, &send);
                    });
                });
            });
        });
        loop {
            match rx.recv_timeout(Duration::from_millis(500)) {
                Ok(Msg::Row(row, wave)) => {
                    let report = CaseReport {
                        index: row.index,
                        status: row.status,
                        wall_s: row.wall_s,
                        error: row.error.clone(),
                    };
                    *out.counts.entry(row.status.as_str()).or_default() += 1;
                    out.ran += 1;
                    out.not_ok += u64::from(row.status != Status::Ok);
                    if out.result.is_ok() {
                        out.result = writer.push(*row, wave.map(|w| *w));
                        if out.result.is_err() {
                            writer_failed.store(true, Ordering::Relaxed);
                        }
                    }
                    progress.case_done(&report);
                }
                Err(RecvTimeoutError::Timeout) => {
                    if out.result.is_ok() {
                        out.result = writer.tick();
                    }
                }
                Err(RecvTimeoutError::Disconnected) => break,
            }
        }
        workers.join().expect("worker pool does not panic");
    });
    out
}

/// The cases of `todo` grouped by simulation: cases that share a `sim_id` (they differ only in
/// their sensor chain, features or noise seed) run one simulation. Groups keep the order of
/// their first case; a case that does not resolve is a group of its own.
pub(crate) fn sim_groups(sweep: &Sweep, todo: &[u64]) -> Vec<SimGroup> {
    let ids: Vec<Option<String>> =
        todo.par_iter().map(|&i| sweep.case_plan(i).ok().map(|c| c.sim_id)).collect();
    let mut groups: Vec<SimGroup> = Vec::new();
    let mut at: std::collections::HashMap<String, usize> = std::collections::HashMap::new();
    for (&i, id) in todo.iter().zip(ids) {
        match id.as_ref().and_then(|id| at.get(id).copied()) {
            Some(g) => groups[g].cases.push(i),
            None => {
                if let Some(id) = id {
                    at.insert(id, groups.len());
                }
                groups.push(SimGroup { cases: vec![i] });
            }
        }
    }
    groups
}

/// Cases of a shard that share one simulation (one `sim_id`; a case that does not plan is a
/// group of its own).
pub(crate) struct SimGroup {
    /// Case indices, in shard order.
    cases: Vec<u64>,
}

/// The row of a case that did not plan (cannot happen after validation; kept as a row
/// rather than a crash).
fn invalid_row(sweep: &Sweep, i: u64, error: &PlanError) -> Msg {
    let p = sweep.plan.case(i);
    let id = format!("invalid-{i}");
    let mut row = CaseRow::of(p, id.clone(), id, Default::default(), 0.0);
    (row.status, row.error) = (Status::Failed, Some(error.to_string()));
    Msg::Row(Box::new(row), None)
}

/// Runs one simulation group (see [`sim_groups`]): the first case's model is built once (all
/// the group's cases share it), each case's facts are checked against the dataset schema,
/// then the simulation runs and every case is post-processed, each row handed to `send`.
/// Nothing is sent for cases interrupted by `stop` (they are not results). A case's `wall_s`
/// is its own post-processing, plus the simulation for the group's first case.
fn run_group(
    sweep: &Sweep,
    group: &SimGroup,
    window: Option<&WaveformWindow>,
    timeout: Option<Duration>,
    stop: &AtomicBool,
    scratch: &mut Scratch,
    send: &dyn Fn(Msg),
) {
    let started = Instant::now();
    let planned = group.cases.iter().map(|&i| sweep.case_plan(i)).collect::<Result<Vec<_>, _>>();
    let plans = match planned {
        Ok(c) => c,
        Err(e) => return group.cases.iter().for_each(|&i| send(invalid_row(sweep, i, &e))),
    };
    let timed_out = AtomicBool::new(false);
    let calls = std::cell::Cell::new(0u32);
    let cancel = || {
        if stop.load(Ordering::Relaxed) {
            return true;
        }
        let n = calls.get().wrapping_add(1);
        calls.set(n);
        if let Some(t) = timeout
            && n.is_multiple_of(64)
            && started.elapsed() > t
        {
            timed_out.store(true, Ordering::Relaxed);
            return true;
        }
        false
    };
    // One model for the group; each case's facts on it, checked against the schema. A case
    // whose facts differ is a failed row; the others still run.
    let modelled = catch_unwind(AssertUnwindSafe(|| {
        let (model, warnings) = plans[0].model(sweep)?;
        let checked: Vec<Result<(), PlanError>> =
            plans.iter().map(|p| p.facts(sweep, &model, warnings.clone()).map(drop)).collect();
        Ok::<_, PlanError>((model, warnings, checked))
    }));
    let (simulated, checked) = match modelled {
        Ok(Ok((model, warnings, checked))) => {
            // The simulation records only what the group's runnable post-processings read.
            let features: Vec<&FeatureConfig> = plans
                .iter()
                .zip(&checked)
                .filter(|(_, c)| c.is_ok())
                .map(|(p, _)| &p.features)
                .collect();
            let recorded = keep(&features, window);
            let run = catch_unwind(AssertUnwindSafe(|| {
                simulate_model(model, warnings, recorded, &cancel, scratch)
            }));
            (run.map_err(|p| panic_message(p.as_ref())), checked)
        }
        Ok(Err(e)) => (Ok(Err(Outcome::Failed(e.to_string()))), Vec::new()),
        Err(panic) => (Err(panic_message(panic.as_ref())), Vec::new()),
    };
    let sim_s = started.elapsed().as_secs_f64();
    for (k, plan) in plans.into_iter().enumerate() {
        if stop.load(Ordering::Relaxed) {
            return;
        }
        let t0 = Instant::now();
        let outcome = match (&simulated, checked.get(k)) {
            (_, Some(Err(e))) => Ok(Outcome::Failed(e.to_string())),
            (Ok(Ok(sim)), _) => catch_unwind(AssertUnwindSafe(|| {
                let post =
                    Post { sensor: &plan.sensor, features: &plan.features, seed: plan.params.seed };
                process(sim, post, window, scratch)
            }))
            .map_err(|p| panic_message(p.as_ref())),
            (Ok(Err(outcome)), _) => Ok(outcome.clone()),
            (Err(panic), _) => Err(panic.clone()),
        };
        let wall_s = t0.elapsed().as_secs_f64() + if k == 0 { sim_s } else { 0.0 };
        let mut row = CaseRow::of_plan(plan, wall_s);
        let mut wave = None;
        match outcome {
            Ok(Outcome::Ok { features, waveforms }) => {
                row.features = Some(features);
                if window.is_some() {
                    let waves = waveforms;
                    wave = Some(Box::new(WaveRow { index: row.index, id: row.id.clone(), waves }));
                }
            }
            Ok(Outcome::Diverged { time_s, step, location, message }) => {
                row.status = Status::Diverged;
                row.error = Some(message);
                row.diverged = Some(Divergence { time_s, step, location });
            }
            Ok(Outcome::Failed(m)) => (row.status, row.error) = (Status::Failed, Some(m)),
            Ok(Outcome::Stalled { message }) => {
                (row.status, row.error) = (Status::Stalled, Some(message))
            }
            Ok(Outcome::Cancelled) if timed_out.load(Ordering::Relaxed) => {
                row.status = Status::Timeout;
                let limit = timeout.map_or(0.0, |t| t.as_secs_f64());
                row.error = Some(format!("exceeded the per-case time limit of {limit} s"));
            }
            Ok(Outcome::Cancelled) => return,
            Err(msg) => {
                *scratch = Scratch::default();
                (row.status, row.error) = (Status::Failed, Some(format!("panic: {msg}")));
            }
        }
        send(Msg::Row(Box::new(row), wave));
    }
    if let Ok(Ok(sim)) = simulated {
        scratch.recycle(sim.signals);
    }
}

/// The message of a caught panic.
fn panic_message(panic: &(dyn std::any::Any + Send)) -> String {
    panic
        .downcast_ref::<&str>()
        .map(|s| s.to_string())
        .or_else(|| panic.downcast_ref::<String>().cloned())
        .unwrap_or_else(|| "unknown panic payload".into())
}

pub(crate) fn write_shard_manifest(
    dir: &DatasetDir,
    sweep: &Sweep,
    shard: Shard,
    s: &RunSummary,
    started_unix: f64,
) -> Result<(), SweepError> {
    let label = shard.label();
    // The parts were recorded as they were written; forget those no longer there.
    let mut m = dir.read_shard_manifest(&label)?.unwrap_or_else(|| {
        ShardManifest::empty(&shard.to_string(), &sweep.hash, &sweep.spec.model_version)
    });
    m.files.retain(|e| dir.resolve(&e.path).exists());
    m.waveform_files.retain(|e| dir.resolve(&e.path).exists());
    let mut ids = Vec::new();
    let mut status_counts: BTreeMap<String, u64> = BTreeMap::new();
    for f in &m.files {
        for r in dataset::read_index(&dir.resolve(&f.path))?.0 {
            *status_counts.entry(r.status.map_or("?", Status::as_str).to_string()).or_default() +=
                1;
            ids.push(r.id);
        }
    }
    let mut runs = std::mem::take(&mut m.runs);
    runs.push(RunRecord {
        started_unix,
        finished_unix: now_unix(),
        wall_s: s.wall_s,
        threads: s.threads,
        cases_run: s.ran,
        cases_skipped: s.skipped,
        cases_per_s: s.cases_per_s(),
        writer_s: s.writer_s,
        writer_share: s.writer_s / s.wall_s.max(1e-9),
        status_counts: s.counts.iter().map(|(k, v)| (k.to_string(), *v)).collect(),
        interrupted: s.interrupted,
        peak_rss_bytes: dataset::peak_rss_bytes(),
        gearsim_version: dataset::GEARSIM_VERSION.into(),
        git_commit: dataset::GIT_COMMIT.into(),
        skipped_damaged: s
            .damaged_skipped
            .iter()
            .map(|(path, reason)| crate::dataset::manifest::DamagedPart {
                path: path.clone(),
                reason: reason.clone(),
            })
            .collect(),
    });
    m = ShardManifest {
        shard: shard.to_string(),
        spec_hash: sweep.hash.clone(),
        selected_cases: s.selected,
        rows: ids.len() as u64,
        complete: ids.len() as u64 == s.selected,
        status_counts,
        case_id_digest: dataset::case_id_digest(ids.iter().map(String::as_str)),
        runs,
        gearsim_version: dataset::GEARSIM_VERSION.into(),
        model_version: sweep.spec.model_version.clone(),
        git_commit: dataset::GIT_COMMIT.into(),
        ..m
    };
    dir.write_shard_manifest(&label, &m)?;
    dir.write_manifest(sweep, None)?;
    crate::dataset::views::publish(dir, sweep, &[], &label).map(|_| ())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn env<'a>(vars: &'a [(&'a str, &'a str)]) -> impl Fn(&str) -> Option<String> + 'a {
        move |k| vars.iter().find(|(n, _)| *n == k).map(|(_, v)| v.to_string())
    }

    #[test]
    fn shards_from_flags_and_schedulers() {
        assert_eq!(Shard::parse("2/3"), Ok(Shard { index: 2, count: 3 }));
        assert!(
            Shard::parse("3/3").is_err()
                && Shard::parse("1").is_err()
                && Shard::parse("0/0").is_err()
        );
        let s = Shard::from_env(
            &env(&[
                ("SLURM_ARRAY_TASK_ID", "5"),
                ("SLURM_ARRAY_TASK_MIN", "4"),
                ("SLURM_ARRAY_TASK_COUNT", "3"),
            ]),
            None,
        );
        assert_eq!(s.unwrap().unwrap().0, Shard { index: 1, count: 3 });
        let s = Shard::from_env(&env(&[("JOB_COMPLETION_INDEX", "7")]), Some(8));
        assert_eq!(s.unwrap().unwrap().0, Shard { index: 7, count: 8 });
        let s = Shard::from_env(&env(&[("AWS_BATCH_JOB_ARRAY_INDEX", "0")]), Some(2));
        assert_eq!(s.unwrap().unwrap().0, Shard { index: 0, count: 2 });
        let e = Shard::from_env(&env(&[("JOB_COMPLETION_INDEX", "1")]), None).unwrap_err();
        assert!(e.contains("--shards"), "{e}");
        let e = Shard::from_env(
            &env(&[("SLURM_ARRAY_TASK_ID", "9"), ("SLURM_ARRAY_TASK_COUNT", "4")]),
            None,
        )
        .unwrap_err();
        assert!(e.contains("contiguous"), "{e}");
        assert_eq!(Shard::from_env(&env(&[]), None), Ok(None));
        let sel: Vec<u64> = (0..10).filter(|&i| Shard { index: 1, count: 3 }.contains(i)).collect();
        assert_eq!(sel, [1, 4, 7]);
    }
}
