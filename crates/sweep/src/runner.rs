//! Running a sweep: shard selection, resume, the rayon worker pool, the single writer thread,
//! failure isolation, and the shard manifest.

use std::collections::{BTreeMap, HashMap};
use std::fs;
use std::panic::{AssertUnwindSafe, catch_unwind};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{RecvTimeoutError, sync_channel};
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

use arrow_array::cast::AsArray;
use arrow_array::types::UInt64Type;
use arrow_array::{BooleanArray, RecordBatch};
use rayon::prelude::*;

use crate::SweepError;
use crate::dataset::{
    self, CaseRow, Journal, JournalRecord, Layout, Status, WaveRow, journal_name, list_files,
    parse_journal_name, parse_part_name, part_name,
};
use crate::exec::{Outcome, Scratch, execute};
use crate::spec::Sweep;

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
        dataset::shard_label(self.index, self.count)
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
}

/// A finished case, as the progress display sees it.
#[derive(Debug, Clone)]
pub struct CaseReport {
    /// Case index.
    pub index: u64,
    /// Status.
    pub status: Status,
    /// Wall time [s].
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
    /// Statuses of the cases run now.
    pub counts: BTreeMap<&'static str, u64>,
    /// Cases of the shard not `ok` in the dataset after the run.
    pub not_ok: u64,
    /// Stopped by the caller before all cases ran.
    pub interrupted: bool,
    /// Wall time of the run [s].
    pub wall_s: f64,
    /// Time the writer spent writing [s].
    pub writer_s: f64,
    /// Worker threads.
    pub threads: usize,
    /// Part files written now.
    pub parts_written: usize,
}

impl RunSummary {
    /// Cases per second of this run.
    pub fn cases_per_s(&self) -> f64 {
        self.ran as f64 / self.wall_s.max(1e-9)
    }
}

fn now_unix() -> f64 {
    SystemTime::now().duration_since(UNIX_EPOCH).map_or(0.0, |d| d.as_secs_f64())
}

enum Msg {
    Row(Box<CaseRow>, Option<Box<WaveRow>>),
}

/// The single writer: journal every row at once, write a sorted part when it is full.
struct Writer<'a> {
    layout: &'a Layout,
    cases_dir: PathBuf,
    waves_dir: PathBuf,
    label: String,
    shard: String,
    seq: u64,
    row_group: usize,
    rows_per_part: usize,
    part_interval: Duration,
    rows: Vec<CaseRow>,
    waves: Vec<WaveRow>,
    wave_bytes: usize,
    journal: Option<Journal>,
    first_at: Option<Instant>,
    busy: Duration,
    parts: usize,
}

/// Most waveform bytes held before a part is closed.
const MAX_WAVE_BYTES: usize = 256 << 20;

impl Writer<'_> {
    fn push(&mut self, row: CaseRow, wave: Option<WaveRow>) -> Result<(), SweepError> {
        let t0 = Instant::now();
        if self.journal.is_none() {
            self.journal =
                Some(Journal::create(&self.cases_dir.join(journal_name(&self.label, self.seq)))?);
            self.first_at = Some(Instant::now());
        }
        let journal = self.journal.as_mut().expect("journal");
        // The waveform row first: a case row in the journal means the case is complete.
        if let Some(w) = wave {
            self.wave_bytes += w.waves.iter().map(|x| x.len() * 4).sum::<usize>();
            let rec = JournalRecord::Wave(w);
            journal.append(&rec)?;
            let JournalRecord::Wave(w) = rec else { unreachable!() };
            self.waves.push(w);
        }
        let rec = JournalRecord::Case(row);
        journal.append(&rec)?;
        let JournalRecord::Case(row) = rec else { unreachable!() };
        self.rows.push(row);
        if self.rows.len() >= self.rows_per_part || self.wave_bytes >= MAX_WAVE_BYTES {
            self.roll()?;
        }
        self.busy += t0.elapsed();
        Ok(())
    }

    fn tick(&mut self) -> Result<(), SweepError> {
        if self.first_at.is_some_and(|t| t.elapsed() >= self.part_interval) {
            let t0 = Instant::now();
            self.roll()?;
            self.busy += t0.elapsed();
        }
        Ok(())
    }

    /// Writes the buffered rows as part `seq` (waveforms first, cases last), then drops the
    /// journal.
    fn roll(&mut self) -> Result<(), SweepError> {
        if self.rows.is_empty() {
            return Ok(());
        }
        let name = part_name(&self.label, self.seq);
        if self.layout.waves.is_some() {
            dataset::write_wave_part(
                &self.waves_dir.join(&name),
                self.layout,
                &mut self.waves,
                &self.shard,
                self.row_group,
            )?;
        }
        dataset::write_case_part(
            &self.cases_dir.join(&name),
            self.layout,
            &mut self.rows,
            &self.shard,
            self.row_group,
        )?;
        if let Some(j) = self.journal.take() {
            let p = j.path().to_path_buf();
            drop(j);
            fs::remove_file(&p).map_err(|e| SweepError::io(&p, e))?;
        }
        self.rows.clear();
        self.waves.clear();
        self.wave_bytes = 0;
        self.first_at = None;
        self.seq += 1;
        self.parts += 1;
        Ok(())
    }
}

/// Deletes temporary files of `label` and turns its journals into parts.
pub fn recover(
    dir: &Path,
    layout: &Layout,
    label: Option<&str>,
    row_group: usize,
) -> Result<usize, SweepError> {
    let cases_dir = dir.join("cases");
    let waves_dir = dir.join("waveforms");
    for d in [&cases_dir, &waves_dir] {
        if let Ok(rd) = fs::read_dir(d) {
            for e in rd.flatten() {
                let n = e.file_name().to_string_lossy().into_owned();
                if n.starts_with(".part-")
                    && n.ends_with(".tmp")
                    && label.is_none_or(|l| n.starts_with(&format!(".part-{l}-")))
                {
                    fs::remove_file(e.path()).map_err(|err| SweepError::io(&e.path(), err))?;
                }
            }
        }
    }
    let mut recovered = 0;
    for (jpath, jlabel, seq) in list_files(&cases_dir, parse_journal_name)? {
        if label.is_some_and(|l| l != jlabel) {
            continue;
        }
        let name = part_name(&jlabel, seq);
        let shard = jlabel.replace("of", "/");
        let mut cases = Vec::new();
        let mut waves = Vec::new();
        for rec in dataset::read_journal(&jpath)? {
            match rec {
                JournalRecord::Case(r) => cases.push(r),
                JournalRecord::Wave(w) => waves.push(w),
            }
        }
        // Keep only the waveforms of cases whose row made it into the journal.
        let done: std::collections::HashSet<u64> = cases.iter().map(|r| r.index).collect();
        waves.retain(|w| done.contains(&w.index));
        if !cases.is_empty() {
            if layout.waves.is_some() && !waves.is_empty() && !waves_dir.join(&name).exists() {
                fs::create_dir_all(&waves_dir).map_err(|e| SweepError::io(&waves_dir, e))?;
                dataset::write_wave_part(
                    &waves_dir.join(&name),
                    layout,
                    &mut waves,
                    &shard,
                    row_group,
                )?;
            }
            if !cases_dir.join(&name).exists() {
                recovered += cases.len();
                dataset::write_case_part(
                    &cases_dir.join(&name),
                    layout,
                    &mut cases,
                    &shard,
                    row_group,
                )?;
            }
        }
        fs::remove_file(&jpath).map_err(|e| SweepError::io(&jpath, e))?;
    }
    Ok(recovered)
}

/// Where each finished case is: index -> (id, status, part path). Duplicates are kept in the
/// second map.
pub struct DatasetIndex {
    /// First occurrence of each case index.
    pub cases: HashMap<u64, (String, Status, PathBuf)>,
    /// Further occurrences: (index, part path).
    pub duplicates: Vec<(u64, PathBuf)>,
}

/// Reads the index of every cases part in `dir`, checking each part's spec hash.
pub fn read_dataset_index(dir: &Path, spec_hash: &str) -> Result<DatasetIndex, SweepError> {
    let mut cases = HashMap::new();
    let mut duplicates = Vec::new();
    for (path, _, _) in list_files(&dir.join("cases"), parse_part_name)? {
        let (entries, hash) = dataset::read_index(&path)?;
        if hash.as_deref() != Some(spec_hash) {
            return Err(SweepError::Refused(format!(
                "{} was written by another spec (spec hash {}, this spec {spec_hash})",
                path.display(),
                hash.as_deref().unwrap_or("none")
            )));
        }
        for e in entries {
            match cases.entry(e.index) {
                std::collections::hash_map::Entry::Occupied(_) => {
                    duplicates.push((e.index, path.clone()))
                }
                std::collections::hash_map::Entry::Vacant(v) => {
                    v.insert((e.id, e.status, path.clone()));
                }
            }
        }
    }
    Ok(DatasetIndex { cases, duplicates })
}

/// Prepares `dir` for `sweep`: refuses a directory of another spec, creates the layout and
/// writes `_spec.json`.
pub fn prepare_dir(dir: &Path, sweep: &Sweep) -> Result<(), SweepError> {
    let spec_path = dir.join("_spec.json");
    if spec_path.exists() {
        let text = fs::read_to_string(&spec_path).map_err(|e| SweepError::io(&spec_path, e))?;
        let v: serde_json::Value =
            serde_json::from_str(&text).map_err(|e| SweepError::data(&spec_path, e))?;
        let hash = v.get("spec_hash").and_then(|h| h.as_str()).unwrap_or("");
        if hash != sweep.hash {
            let name = v.pointer("/spec/name").and_then(|n| n.as_str()).unwrap_or("?");
            return Err(SweepError::Refused(format!(
                "{} holds the dataset of another spec (`{name}`, spec hash {hash}); this spec (`{}`) hashes to {}: use another --out directory",
                dir.display(),
                sweep.spec.name,
                sweep.hash
            )));
        }
    } else if dir.exists() {
        let foreign = fs::read_dir(dir).map_err(|e| SweepError::io(dir, e))?.flatten().any(|e| {
            !matches!(
                e.file_name().to_str(),
                Some("cases" | "waveforms" | "_shards" | "_manifest.json")
            )
        });
        if foreign {
            return Err(SweepError::Refused(format!(
                "{} is not empty and holds no gearsim dataset (no _spec.json): use an empty or new --out directory",
                dir.display()
            )));
        }
    }
    for sub in ["cases", "_shards"] {
        fs::create_dir_all(dir.join(sub)).map_err(|e| SweepError::io(&dir.join(sub), e))?;
    }
    if sweep.spec.waveforms.is_some() {
        fs::create_dir_all(dir.join("waveforms"))
            .map_err(|e| SweepError::io(&dir.join("waveforms"), e))?;
    }
    if !spec_path.exists() {
        let spec: serde_json::Value =
            serde_json::from_str(&sweep.canonical_json).expect("canonical JSON parses");
        let doc = serde_json::json!({
            "spec_hash": sweep.hash,
            "spec": spec,
            "total_cases": sweep.plan.len(),
            "gearsim_version": dataset::GEARSIM_VERSION,
            "git_commit": dataset::GIT_COMMIT,
        });
        dataset::write_atomic(
            &spec_path,
            serde_json::to_string_pretty(&doc).expect("json").as_bytes(),
        )?;
    }
    Ok(())
}

/// Reads the canonical spec stored in a dataset directory.
pub fn load_dataset_spec(dir: &Path) -> Result<Sweep, SweepError> {
    let spec_path = dir.join("_spec.json");
    let text = fs::read_to_string(&spec_path).map_err(|e| SweepError::io(&spec_path, e))?;
    let v: serde_json::Value =
        serde_json::from_str(&text).map_err(|e| SweepError::data(&spec_path, e))?;
    let spec = v.get("spec").ok_or_else(|| SweepError::data(&spec_path, "no `spec`"))?;
    let sweep = Sweep::from_canonical_json(&spec.to_string())
        .map_err(|e| SweepError::data(&spec_path, e))?;
    let stored = v.get("spec_hash").and_then(|h| h.as_str()).unwrap_or("");
    if stored != sweep.hash {
        return Err(SweepError::data(
            &spec_path,
            format!("stored spec hash {stored} but the spec hashes to {}", sweep.hash),
        ));
    }
    Ok(sweep)
}

/// Removes the rows of `indices` from the cases parts that hold them (for `--retry-failed`).
fn drop_rows(
    parts: &[PathBuf],
    indices: &[u64],
    layout: &Layout,
    row_group: usize,
) -> Result<(), SweepError> {
    for path in parts {
        let b = dataset::open_part(path)?;
        let kv = dataset::part_kv(&b);
        let reader = b.with_batch_size(8192).build().map_err(|e| SweepError::data(path, e))?;
        let mut keep = Vec::new();
        for batch in reader {
            let batch = batch.map_err(|e| SweepError::data(path, e))?;
            let idx = batch.column(0).as_primitive::<UInt64Type>();
            let mask: BooleanArray =
                idx.values().iter().map(|i| Some(indices.binary_search(i).is_err())).collect();
            keep.push(
                arrow_select::filter::filter_record_batch(&batch, &mask)
                    .map_err(|e| SweepError::data(path, e))?,
            );
        }
        if keep.iter().map(RecordBatch::num_rows).sum::<usize>() == 0 {
            fs::remove_file(path).map_err(|e| SweepError::io(path, e))?;
            continue;
        }
        let kv: Vec<_> =
            kv.into_iter().map(|(k, v)| parquet::file::metadata::KeyValue::new(k, v)).collect();
        dataset::write_part(path, layout.cases.clone(), &keep, kv, row_group)?;
    }
    Ok(())
}

/// Runs `opts.shard` of `sweep` into `opts.out`.
pub fn run(
    sweep: &Sweep,
    opts: &RunOptions,
    progress: &mut dyn Progress,
    stop: &AtomicBool,
) -> Result<RunSummary, SweepError> {
    let started = Instant::now();
    let started_unix = now_unix();
    let dir = &opts.out;
    let layout = Layout::new(sweep);
    let label = opts.shard.label();
    let row_group = sweep.run.row_group_cases;
    prepare_dir(dir, sweep)?;
    recover(dir, &layout, Some(&label), row_group)?;
    let index = read_dataset_index(dir, &sweep.hash)?;

    let selected: Vec<u64> = (0..sweep.plan.len()).filter(|&i| opts.shard.contains(i)).collect();
    let already: Vec<u64> =
        selected.iter().copied().filter(|i| index.cases.contains_key(i)).collect();
    if !opts.resume && !already.is_empty() {
        return Err(SweepError::Refused(format!(
            "{} already holds {} of the {} cases of shard {}: pass --resume to run only the rest, or use another --out",
            dir.display(),
            already.len(),
            selected.len(),
            opts.shard
        )));
    }
    let mut rerun: Vec<u64> = Vec::new();
    if opts.retry_failed {
        rerun = already.iter().copied().filter(|i| index.cases[i].1 != Status::Ok).collect();
        rerun.sort_unstable();
        let mut parts: Vec<PathBuf> = rerun.iter().map(|i| index.cases[i].2.clone()).collect();
        parts.sort();
        parts.dedup();
        drop_rows(&parts, &rerun, &layout, row_group)?;
    }
    let todo: Vec<u64> = selected
        .iter()
        .copied()
        .filter(|i| !index.cases.contains_key(i) || rerun.binary_search(i).is_ok())
        .collect();
    let prior_not_ok = already
        .iter()
        .filter(|i| rerun.binary_search(i).is_err() && index.cases[i].1 != Status::Ok)
        .count() as u64;

    let mut seq = 0;
    for (_, l, s) in list_files(&dir.join("cases"), parse_part_name)? {
        if l == label {
            seq = seq.max(s + 1);
        }
    }
    let threads = opts.threads.max(1);
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .thread_name(|i| format!("sweep-worker-{i}"))
        .build()
        .map_err(|e| SweepError::Refused(format!("cannot start {threads} worker threads: {e}")))?;
    let mut writer = Writer {
        layout: &layout,
        cases_dir: dir.join("cases"),
        waves_dir: dir.join("waveforms"),
        label: label.clone(),
        shard: opts.shard.to_string(),
        seq,
        row_group,
        rows_per_part: sweep.run.rows_per_part,
        part_interval: Duration::from_secs_f64(sweep.run.part_interval_s),
        rows: Vec::new(),
        waves: Vec::new(),
        wave_bytes: 0,
        journal: None,
        first_at: None,
        busy: Duration::ZERO,
        parts: 0,
    };
    progress.start(todo.len() as u64, selected.len() as u64);
    let (tx, rx) = sync_channel::<Msg>(2 * threads);
    let window = sweep.waveform_window();
    let timeout = sweep.run.case_timeout_s.map(Duration::from_secs_f64);
    let writer_failed = AtomicBool::new(false);
    let mut counts: BTreeMap<&'static str, u64> = BTreeMap::new();
    let mut ran = 0u64;
    let mut not_ok_now = 0u64;
    let write_result: Result<(), SweepError> = std::thread::scope(|scope| {
        let workers = scope.spawn(|| {
            let tx = tx;
            pool.install(|| {
                todo.iter().par_bridge().for_each_init(Scratch::default, |scratch, &i| {
                    if stop.load(Ordering::Relaxed) || writer_failed.load(Ordering::Relaxed) {
                        return;
                    }
                    if let Some(msg) = run_one(sweep, i, window.as_ref(), timeout, stop, scratch) {
                        // A closed channel means the writer failed: stop quietly.
                        let _ = tx.send(msg);
                    }
                });
            });
        });
        let mut result = Ok(());
        loop {
            match rx.recv_timeout(Duration::from_millis(500)) {
                Ok(Msg::Row(row, wave)) => {
                    let report = CaseReport {
                        index: row.index,
                        status: row.status,
                        wall_s: row.wall_s,
                        error: row.error.clone(),
                    };
                    *counts.entry(row.status.as_str()).or_default() += 1;
                    ran += 1;
                    if row.status != Status::Ok {
                        not_ok_now += 1;
                    }
                    if result.is_ok() {
                        result = writer.push(*row, wave.map(|w| *w));
                        if result.is_err() {
                            writer_failed.store(true, Ordering::Relaxed);
                        }
                    }
                    progress.case_done(&report);
                }
                Err(RecvTimeoutError::Timeout) => {
                    if result.is_ok() {
                        result = writer.tick();
                    }
                }
                Err(RecvTimeoutError::Disconnected) => break,
            }
        }
        workers.join().expect("worker pool does not panic");
        result
    });
    let t_final = Instant::now();
    let write_result = write_result.and_then(|_| writer.roll());
    writer.busy += t_final.elapsed();
    progress.finish();
    write_result?;
    let interrupted = stop.load(Ordering::Relaxed) && ran < todo.len() as u64;
    let summary = RunSummary {
        selected: selected.len() as u64,
        skipped: (selected.len() - todo.len()) as u64,
        ran,
        counts,
        not_ok: prior_not_ok + not_ok_now,
        interrupted,
        wall_s: started.elapsed().as_secs_f64(),
        writer_s: writer.busy.as_secs_f64(),
        threads,
        parts_written: writer.parts,
    };
    write_shard_manifest(dir, sweep, opts.shard, &summary, started_unix)?;
    Ok(summary)
}

/// Runs case `i`; `None` when it was interrupted (not a result).
fn run_one(
    sweep: &Sweep,
    i: u64,
    window: Option<&crate::exec::WaveformWindow>,
    timeout: Option<Duration>,
    stop: &AtomicBool,
    scratch: &mut Scratch,
) -> Option<Msg> {
    let started = Instant::now();
    let case = match sweep.case(i) {
        Ok(c) => c,
        Err(e) => {
            // Cannot happen after validation; kept as a row rather than a crash.
            let p = sweep.plan.case(i);
            return Some(Msg::Row(
                Box::new(CaseRow {
                    index: i,
                    id: format!("invalid-{i}"),
                    status: Status::Failed,
                    error: Some(e),
                    wall_s: 0.0,
                    seed: p.seed,
                    repeat: p.repeat,
                    axes: p.values,
                    features: None,
                }),
                None,
            ));
        }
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
    let outcome = catch_unwind(AssertUnwindSafe(|| {
        execute(
            &case.config,
            &sweep.spec.features,
            &sweep.feature_columns,
            case.params.seed,
            window,
            &cancel,
            scratch,
        )
    }));
    let wall_s = started.elapsed().as_secs_f64();
    let (status, error, features, waves) = match outcome {
        Ok(Outcome::Ok { features, waveforms }) => {
            (Status::Ok, None, Some(features), window.map(|_| waveforms))
        }
        Ok(Outcome::Diverged { message, .. }) => (Status::Diverged, Some(message), None, None),
        Ok(Outcome::Failed(m)) => (Status::Failed, Some(m), None, None),
        Ok(Outcome::Cancelled) if timed_out.load(Ordering::Relaxed) => (
            Status::Timeout,
            Some(format!(
                "exceeded the per-case time limit of {} s",
                timeout.map_or(0.0, |t| t.as_secs_f64())
            )),
            None,
            None,
        ),
        Ok(Outcome::Cancelled) => return None,
        Err(panic) => {
            *scratch = Scratch::default();
            let msg = panic
                .downcast_ref::<&str>()
                .map(|s| s.to_string())
                .or_else(|| panic.downcast_ref::<String>().cloned())
                .unwrap_or_else(|| "unknown panic payload".into());
            (Status::Failed, Some(format!("panic: {msg}")), None, None)
        }
    };
    let wave = waves.map(|w| Box::new(WaveRow { index: i, id: case.id.clone(), waves: w }));
    Some(Msg::Row(
        Box::new(CaseRow {
            index: i,
            id: case.id,
            status,
            error,
            wall_s,
            seed: case.params.seed,
            repeat: case.params.repeat,
            axes: case.params.values,
            features,
        }),
        wave,
    ))
}

/// Files of one shard, with row counts and bytes.
fn shard_files(dir: &Path, table: &str, label: &str) -> Result<Vec<serde_json::Value>, SweepError> {
    let mut out = Vec::new();
    for (path, l, _) in list_files(&dir.join(table), parse_part_name)? {
        if l != label {
            continue;
        }
        let b = dataset::open_part(&path)?;
        let rows = b.metadata().file_metadata().num_rows();
        let bytes = fs::metadata(&path).map(|m| m.len()).unwrap_or(0);
        out.push(
            serde_json::json!({"path": crate::spec::rel(dir, &path), "rows": rows, "bytes": bytes}),
        );
    }
    Ok(out)
}

fn write_shard_manifest(
    dir: &Path,
    sweep: &Sweep,
    shard: Shard,
    s: &RunSummary,
    started_unix: f64,
) -> Result<(), SweepError> {
    let label = shard.label();
    let files = shard_files(dir, "cases", &label)?;
    let wave_files = shard_files(dir, "waveforms", &label)?;
    let mut ids = Vec::new();
    let mut status_counts: BTreeMap<&'static str, u64> = BTreeMap::new();
    for f in &files {
        let p = dir.join(f["path"].as_str().unwrap_or_default());
        for e in dataset::read_index(&p)?.0 {
            *status_counts.entry(e.status.as_str()).or_default() += 1;
            ids.push(e.id);
        }
    }
    let path = dir.join("_shards").join(format!("{label}.json"));
    let mut runs: Vec<serde_json::Value> = fs::read_to_string(&path)
        .ok()
        .and_then(|t| serde_json::from_str::<serde_json::Value>(&t).ok())
        .and_then(|v| v.get("runs").and_then(|r| r.as_array()).cloned())
        .unwrap_or_default();
    runs.push(serde_json::json!({
        "started_unix": started_unix,
        "finished_unix": now_unix(),
        "wall_s": s.wall_s,
        "threads": s.threads,
        "cases_run": s.ran,
        "cases_skipped": s.skipped,
        "cases_per_s": s.cases_per_s(),
        "writer_s": s.writer_s,
        "writer_share": s.writer_s / s.wall_s.max(1e-9),
        "status_counts": s.counts,
        "interrupted": s.interrupted,
        "peak_rss_bytes": dataset::peak_rss_bytes(),
        "gearsim_version": dataset::GEARSIM_VERSION,
        "git_commit": dataset::GIT_COMMIT,
    }));
    let doc = serde_json::json!({
        "shard": shard.to_string(),
        "spec_hash": sweep.hash,
        "selected_cases": s.selected,
        "rows": ids.len(),
        "complete": ids.len() as u64 == s.selected,
        "status_counts": status_counts,
        "case_id_digest": dataset::case_id_digest(ids.iter().map(String::as_str)),
        "files": files,
        "waveform_files": wave_files,
        "gearsim_version": dataset::GEARSIM_VERSION,
        "model_version": sweep.spec.model_version,
        "git_commit": dataset::GIT_COMMIT,
        "runs": runs,
    });
    dataset::write_atomic(&path, serde_json::to_string_pretty(&doc).expect("json").as_bytes())?;
    write_manifest(dir, sweep, None)
}

/// Writes `_manifest.json` from the shard manifests, plus `merge` (the merge report) if given.
pub fn write_manifest(
    dir: &Path,
    sweep: &Sweep,
    merge: Option<serde_json::Value>,
) -> Result<(), SweepError> {
    let mut shards = serde_json::Map::new();
    for e in fs::read_dir(dir.join("_shards"))
        .map_err(|e| SweepError::io(&dir.join("_shards"), e))?
        .flatten()
    {
        let p = e.path();
        if p.extension().is_some_and(|x| x == "json")
            && let Ok(t) = fs::read_to_string(&p)
            && let Ok(v) = serde_json::from_str::<serde_json::Value>(&t)
        {
            let key = v.get("shard").and_then(|s| s.as_str()).unwrap_or_default().to_string();
            shards.insert(key, v);
        }
    }
    let mut doc = serde_json::json!({
        "format": "gearsim-dataset/1",
        "name": sweep.spec.name,
        "spec_hash": sweep.hash,
        "total_cases": sweep.plan.len(),
        "gearsim_version": dataset::GEARSIM_VERSION,
        "model_version": sweep.spec.model_version,
        "git_commit": dataset::GIT_COMMIT,
        "updated_unix": now_unix(),
        "shards": shards,
        "merged": merge.is_some(),
    });
    if let Some(m) = merge {
        doc["merge"] = m;
    }
    dataset::write_atomic(
        &dir.join("_manifest.json"),
        serde_json::to_string_pretty(&doc).expect("json").as_bytes(),
    )
}

/// What `--dry-run` shows.
#[derive(Debug, Clone)]
pub struct DryRun {
    /// Cases of the whole sweep.
    pub total: u64,
    /// Cases of the shard.
    pub selected: u64,
    /// The first cases of the shard: index, id, `axis=value` list.
    pub first: Vec<(u64, String, String)>,
    /// Solver speed measured on a shortened first case [steps/s].
    pub steps_per_s: f64,
    /// Integration steps of the shard's cases.
    pub total_steps: f64,
    /// Estimated wall time of the shard on `threads` workers [s].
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
        let c = sweep.case(i).map_err(SweepError::Refused)?;
        first.push((i, c.id, sweep.describe(&c.params)));
    }
    let step_count = |cfg: &gearsim_core::ModelConfig| (cfg.sim.t_end_s / cfg.sim.dt_s).round();
    let total_steps: f64 = selected
        .par_iter()
        .map(|&i| sweep.case(i).map(|c| step_count(&c.config)).unwrap_or(0.0))
        .sum();
    let mut steps_per_s = f64::NAN;
    if let Some(&i) = selected.first() {
        let mut cfg = sweep.case(i).map_err(SweepError::Refused)?.config;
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
