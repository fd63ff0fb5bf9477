//! `gearsim features`: a dataset's features computed again from its stored waveforms, with no
//! simulation, into a new dataset.
//!
//! The stored waveforms are the sensor record (`[sensor]`: rate, filter, noise, ADC) cut to the
//! `[waveforms]` window, so when that window holds every signal the features read (the
//! featurised signals and the tachometers) from the steady window's start to the record's end,
//! the features are a function of stored numbers only. With `[sensor] precision = "f32"` those
//! numbers are exactly what the features saw, and the recomputed table equals the original bit
//! for bit; with `f64` it differs by the f32 rounding of the stored samples.
//!
//! The new dataset is an ordinary dataset of one shard: the source's spec with the new
//! `[features]` (if given), no waveforms, and `features_from` naming the source's spec hash. It
//! is written through the same journal and parts as a sweep, so an interrupted run resumes.

use std::collections::{HashMap, HashSet};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

use arrow_array::RecordBatch;
use arrow_array::cast::AsArray;
use arrow_array::types::{Float32Type, UInt64Type};
use gearsim_core::acquisition::Precision;
use gearsim_core::case::recorded_signals;
use gearsim_core::features::TsaReference;
use gearsim_core::signals::SignalBuffer;
use rayon::prelude::*;

use super::resume;
use super::writer::Writer;
use super::{Progress, RunOptions, RunSummary, Shard, write_shard_manifest};
use crate::dataset::manifest::now_unix;
use crate::dataset::parts::open_part;
use crate::dataset::{CaseRow, DatasetDir, Layout, Status, Table};
use crate::error::SweepError;
use crate::exec::{FeatureConfig, Outcome, Post, Scratch, WorkerScratch};
use crate::spec::{Spec, Sweep, WaveformSpec};

/// What `gearsim features` is asked to do.
#[derive(Debug, Clone)]
pub struct RefeatureOptions {
    /// The dataset whose waveforms are read.
    pub source: PathBuf,
    /// The new dataset.
    pub out: PathBuf,
    /// New feature settings (`None`: the source's own, which reproduces its table).
    pub features: Option<FeatureConfig>,
    /// A new `[baseline]` table (`Some(None)`: none); `None` keeps the source's.
    pub baseline: Option<Option<crate::spec::BaselineSpec>>,
    /// Worker threads.
    pub threads: usize,
    /// Leave out the source's parts that fail their check (recorded in the new dataset's shard
    /// manifest) instead of refusing the source.
    pub skip_damaged: bool,
    /// Compute again the rows of the new dataset that are not ok (a source whose waveform
    /// parts were missing and are restored), as `gearsim sweep --retry-failed`.
    pub retry_failed: bool,
}

/// What a run of `gearsim features` did.
#[derive(Debug, Clone)]
pub struct RefeatureSummary {
    /// The run as a sweep run (cases, statuses, wall time; no simulations).
    pub run: RunSummary,
    /// Cases whose features were computed from their waveforms.
    pub recomputed: u64,
    /// Cases not ok in the source, copied with their status.
    pub copied: u64,
    /// Cases of the spec the source does not hold yet (left out; run the source to the end
    /// and `gearsim features` again to add them).
    pub missing: u64,
    /// Whether the recomputed features equal what a simulation gives bit for bit (the record
    /// was stored at the precision it was computed in, `[sensor] precision = "f32"`).
    pub bit_exact: bool,
    /// Source parts left out because they failed their check (`skip_damaged`): path and why.
    pub damaged_skipped: Vec<(String, String)>,
}

fn refused(dir: &std::path::Path, message: impl Into<String>) -> SweepError {
    SweepError::Refeature { dir: dir.to_path_buf(), message: message.into() }
}

/// `p` made absolute with its links resolved; a path that does not exist yet is resolved
/// through its nearest existing ancestor.
fn resolved(p: &Path) -> PathBuf {
    let abs = std::path::absolute(p).unwrap_or_else(|_| p.to_path_buf());
    let mut rest = Vec::new();
    let mut cur = abs.as_path();
    loop {
        if let Ok(c) = std::fs::canonicalize(cur) {
            return rest.iter().rev().fold(c, |acc: PathBuf, n| acc.join(n));
        }
        match (cur.parent(), cur.file_name()) {
            (Some(parent), Some(name)) => {
                rest.push(name.to_os_string());
                cur = parent;
            }
            _ => return abs,
        }
    }
}

/// Refuses an `--out` that is the source, inside it (or its waveforms folder), or holds it.
fn check_out(source: &Path, out: &Path) -> Result<(), SweepError> {
    let (src, dst) = (resolved(source), resolved(out));
    let waves = resolved(&crate::dataset::dir::waveforms_sibling(source));
    let why = if dst == src {
        Some("--out is the source dataset".to_string())
    } else if dst.starts_with(&src) || dst.starts_with(&waves) {
        Some(format!(
            "--out {} is inside the source dataset ({}): its parts would be read as the source's",
            dst.display(),
            src.display()
        ))
    } else if src.starts_with(&dst) {
        Some(format!("the source dataset {} is inside --out {}", src.display(), dst.display()))
    } else {
        None
    };
    match why {
        Some(w) => Err(refused(source, format!("{w}: give a directory outside it"))),
        None => Ok(()),
    }
}

/// What identifies the source's files on disk (path, size, modification time): taken before
/// and after a run, a difference means the source changed while it was read.
type Fingerprint = Vec<(PathBuf, u64, Option<std::time::SystemTime>)>;

fn fingerprint(dir: &DatasetDir) -> Result<Fingerprint, SweepError> {
    let mut paths = vec![dir.spec_path()];
    for t in Table::ALL {
        paths.extend(dir.parts(t)?.into_iter().map(|p| p.path));
    }
    if let Ok(rd) = std::fs::read_dir(dir.shards_dir()) {
        paths.extend(rd.flatten().map(|e| e.path()));
    }
    paths.sort();
    Ok(paths
        .into_iter()
        .map(|p| {
            let m = std::fs::symlink_metadata(&p).ok();
            let (len, mtime) = m.map_or((0, None), |m| (m.len(), m.modified().ok()));
            (p, len, mtime)
        })
        .collect())
}

/// The first difference between two fingerprints, in words.
fn changed(before: &Fingerprint, after: &Fingerprint) -> Option<String> {
    for (p, len, t) in before {
        match after.iter().find(|a| &a.0 == p) {
            None => return Some(format!("{} was removed", p.display())),
            Some(a) if (a.1, a.2) != (*len, *t) => {
                return Some(format!(
                    "{} changed ({len} bytes before, {} after, or a new modification time)",
                    p.display(),
                    a.1
                ));
            }
            Some(_) => {}
        }
    }
    after
        .iter()
        .find(|a| !before.iter().any(|b| b.0 == a.0))
        .map(|a| format!("{} appeared", a.0.display()))
}

/// The spec of the recomputed dataset: `source`'s, with `features` and `baseline` if given, no
/// waveforms.
pub fn derived_spec(
    source: &Sweep,
    features: Option<FeatureConfig>,
    baseline: Option<Option<crate::spec::BaselineSpec>>,
) -> Spec {
    let mut spec = source.spec.clone();
    if let Some(f) = features {
        spec.features = f;
    }
    if let Some(b) = baseline {
        spec.baseline = b;
    }
    spec.waveforms = None;
    spec.features_from = Some(source.hash.clone());
    spec
}

/// Why the source cannot give the features of `sweep` from its waveforms `wave`, checked on
/// the base case (each case is checked again when it runs, axes may change its signals).
fn check_source(
    dir: &std::path::Path,
    sweep: &Sweep,
    wave: &WaveformSpec,
) -> Result<(), SweepError> {
    if wave.window.is_some() {
        return Err(refused(
            dir,
            "its waveforms are cut into windows (`[waveforms] window`); the features need the \
             whole steady window of each case in one row",
        ));
    }
    let case = sweep.case_plan(0).map_err(|e| refused(dir, e.to_string()))?;
    let (model, _) = case.model(sweep).map_err(|e| refused(dir, e.to_string()))?;
    let needs_angle = match case.features.tsa_reference {
        TsaReference::Angle => true,
        TsaReference::Auto => model.tachos.is_empty(),
        TsaReference::Tacho => false,
    };
    if needs_angle {
        return Err(refused(
            dir,
            "its features take the shaft angles from the simulation (`tsa_reference` `angle`, or \
             `auto` on a model without `[[tachos]]`); recomputing them from stored waveforms \
             needs a tachometer reference: add `[[tachos]]` to the model",
        ));
    }
    let missing: Vec<&str> = recorded_signals(&model, &case.features, &[])
        .into_iter()
        .map(|i| model.signals[i].name.as_str())
        .filter(|n| !wave.signals.iter().any(|s| s == n))
        .collect();
    if !missing.is_empty() {
        return Err(refused(
            dir,
            format!(
                "its waveforms lack {} that the features read; store them (`[waveforms] signals`)",
                missing.join(", ")
            ),
        ));
    }
    Ok(())
}

/// Case `index`'s features from its stored waveform samples `waves` (in `wave.signals`
/// order).
fn replay(
    sweep: &Sweep,
    wave: &WaveformSpec,
    index: u64,
    waves: &[Vec<f32>],
    scratch: &mut Scratch,
) -> Outcome {
    let built = match sweep.case_plan(index).and_then(|p| p.build(sweep)) {
        Ok(b) => b,
        Err(e) => return Outcome::Failed(e.to_string()),
    };
    let (case, model, record_at) = (&built.plan, &built.model, built.facts.record);
    let post = Post { sensor: &case.sensor, features: &case.features, seed: case.params.seed };
    let processor = match scratch.processor(post) {
        Ok(p) => p,
        Err(outcome) => return outcome,
    };
    let start = record_at.index_at(wave.start_s);
    let count = waves.first().map_or(0, Vec::len);
    if start + count != record_at.samples() {
        return Outcome::Failed(format!(
            "the stored waveforms cover record samples {start}..{} of {}: the features need \
             the record to its end",
            start + count,
            record_at.samples()
        ));
    }
    let steady_s = model.config.sim.steady_start_s;
    if wave.start_s > steady_s + 1e-12 {
        return Outcome::Failed(format!(
            "the stored waveforms start at {} s, after the steady window's start {steady_s} s",
            wave.start_s
        ));
    }
    let t_s = (start..record_at.samples()).map(|j| record_at.time_s(j)).collect();
    let mut record = SignalBuffer { t_s, ..Default::default() };
    for i in recorded_signals(model, processor.extractor.settings(), &[]) {
        let spec = &model.signals[i];
        let Some(k) = wave.signals.iter().position(|s| *s == spec.name) else {
            return Outcome::Failed(format!(
                "signal `{}` is not in the stored waveforms",
                spec.name
            ));
        };
        record.signals.push(spec.clone());
        record.columns.push(waves[k].iter().map(|&v| f64::from(v)).collect());
    }
    match processor.features_of_record(model, &record, record_at.rate_hz()) {
        Ok(features) => Outcome::Ok { features, waveforms: Vec::new() },
        Err(e) => Outcome::Failed(format!("features: {e}")),
    }
}

/// One stored waveform row: its case index and its samples, one list per signal.
type StoredRow = (u64, Vec<Vec<f32>>);

/// The waveform rows of a batch of a waveform part, for the cases `wanted` keeps, in the
/// spec's signal order.
fn wave_rows(
    batch: &RecordBatch,
    wave: &WaveformSpec,
    path: &std::path::Path,
    wanted: &mut dyn FnMut(u64) -> bool,
) -> Result<Vec<StoredRow>, SweepError> {
    let schema = batch.schema();
    let cols: Vec<usize> = wave
        .signals
        .iter()
        .map(|s| schema.index_of(s).map_err(|e| SweepError::data(path, e)))
        .collect::<Result<_, _>>()?;
    let index = batch.column(0).as_primitive::<UInt64Type>();
    let mut out = Vec::new();
    for r in 0..batch.num_rows() {
        let i = index.value(r);
        if !wanted(i) {
            continue;
        }
        let waves = cols
            .iter()
            .map(|&c| {
                let list = batch.column(c).as_list::<i32>().value(r);
                list.as_primitive::<Float32Type>().values().to_vec()
            })
            .collect();
        out.push((i, waves));
    }
    Ok(out)
}

/// Computes the features of the dataset at `opts.source` again from its stored waveforms into
/// the new dataset `opts.out` (resuming it if it holds some of them already).
pub fn refeature(
    opts: &RefeatureOptions,
    progress: &mut dyn Progress,
    stop: &AtomicBool,
) -> Result<RefeatureSummary, SweepError> {
    let started = Instant::now();
    let started_unix = now_unix();
    let src_dir = DatasetDir::new(&opts.source);
    if !src_dir.spec_path().is_file() {
        return Err(refused(&opts.source, "it is not a gearsim dataset (it has no _spec.json)"));
    }
    check_out(&opts.source, &opts.out)?;
    let source = src_dir.load_sweep()?;
    let wave = source.spec.waveforms.clone().ok_or_else(|| {
        refused(&opts.source, "it stores no waveforms (its spec has no `[waveforms]` table)")
    })?;
    let sweep =
        Sweep::from_spec(derived_spec(&source, opts.features.clone(), opts.baseline.clone()))
            .map_err(|e| refused(&opts.source, e))?;
    check_source(&opts.source, &sweep, &wave)?;
    // The one read path: every part of the source against its recorded digest, before
    // anything is written; a damaged source is refused unless its damaged parts are skipped.
    let before = fingerprint(&src_dir)?;
    let damaged = src_dir.check_source(opts.skip_damaged, "--skip-damaged")?;
    let skip: Vec<PathBuf> = damaged.iter().map(|d| d.path.clone()).collect();
    let damaged_skipped: Vec<(String, String)> =
        damaged.iter().map(|d| (src_dir.rel(&d.path), d.reason.clone())).collect();
    let waves_skipped = damaged.iter().any(|d| d.table == Table::Waveforms);
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(opts.threads)
        .build()
        .map_err(|e| SweepError::ThreadPool { threads: opts.threads, message: e.to_string() })?;
    let scratch = WorkerScratch::for_pool(&pool);
    let shard = Shard { index: 0, count: 1 };
    let run_opts = RunOptions {
        out: opts.out.clone(),
        threads: opts.threads,
        shard,
        resume: true,
        retry_failed: opts.retry_failed,
        break_lock: false,
    };
    let dir = DatasetDir::new(&opts.out);
    let layout = Layout::new(&sweep);
    dir.prepare(&sweep)?;
    crate::dataset::card::write_card(&dir, &sweep, &[])?;
    let ready = resume::ready(&dir, &sweep, &layout, &run_opts)?;
    let status: HashMap<u64, Status> =
        src_dir.index(&source.hash, &skip)?.cases.into_iter().map(|(i, e)| (i, e.status)).collect();
    let todo: HashSet<u64> = ready.todo.iter().copied().collect();
    progress.start(todo.len() as u64, ready.selected);
    let label = shard.label();
    let seq = dir.next_seq(&label)?;
    let mut writer = Writer::new(&sweep, &layout, &dir, label.clone(), shard.to_string(), seq);
    let mut summary = RefeatureSummary {
        run: RunSummary { selected: ready.selected, threads: opts.threads, ..Default::default() },
        recomputed: 0,
        copied: 0,
        missing: 0,
        bit_exact: sweep.spec.sensor.precision == Precision::F32,
        damaged_skipped: damaged_skipped.clone(),
    };
    let mut done: HashSet<u64> = HashSet::new();
    let mut push = |writer: &mut Writer<'_>,
                    s: &mut RefeatureSummary,
                    row: CaseRow|
     -> Result<(), SweepError> {
        *s.run.counts.entry(row.status.as_str()).or_default() += 1;
        s.run.ran += 1;
        s.run.not_ok += u64::from(row.status != Status::Ok);
        progress.case_done(&super::CaseReport {
            index: row.index,
            status: row.status,
            wall_s: row.wall_s,
            error: row.error.clone(),
        });
        writer.push(row, None)?;
        writer.tick()
    };
    let batch_size = 4 * opts.threads.max(1);
    'parts: for part in
        src_dir.parts(Table::Waveforms)?.into_iter().filter(|p| !skip.contains(&p.path))
    {
        let reader = open_part(&part.path)?
            .with_batch_size(batch_size)
            .build()
            .map_err(|e| SweepError::data(&part.path, e))?;
        for batch in reader {
            if stop.load(Ordering::Relaxed) {
                break 'parts;
            }
            let batch = batch.map_err(|e| SweepError::data(&part.path, e))?;
            crate::fault::pause("refeature.batch");
            let mut wanted =
                |i: u64| todo.contains(&i) && status.get(&i) == Some(&Status::Ok) && done.insert(i);
            let rows = wave_rows(&batch, &wave, &part.path, &mut wanted)?;
            let results: Vec<CaseRow> = pool.install(|| {
                rows.par_iter()
                    .with_max_len(1)
                    .map(|(i, waves)| {
                        let t0 = Instant::now();
                        let outcome = scratch.with(|s| replay(&sweep, &wave, *i, waves, s));
                        row_of(&sweep, *i, outcome, t0.elapsed().as_secs_f64())
                    })
                    .collect()
            });
            for row in results {
                summary.recomputed += u64::from(row.status == Status::Ok);
                push(&mut writer, &mut summary, row)?;
            }
        }
    }
    let interrupted = stop.load(Ordering::Relaxed);
    if !interrupted {
        let mut rest: Vec<u64> = todo.iter().copied().filter(|i| !done.contains(i)).collect();
        rest.sort_unstable();
        for i in rest {
            let (st, message) = match status.get(&i) {
                None => {
                    summary.missing += 1;
                    continue;
                }
                // Its waveform row may be in a damaged part left out: left out too.
                Some(Status::Ok) if waves_skipped => {
                    summary.missing += 1;
                    continue;
                }
                Some(Status::Ok) => (
                    Status::Failed,
                    "the source dataset holds no waveform row for this case".into(),
                ),
                Some(&st) => {
                    summary.copied += 1;
                    (
                        st,
                        format!(
                            "not recomputed: the case is `{}` in the source dataset",
                            st.as_str()
                        ),
                    )
                }
            };
            let mut row = row_of(&sweep, i, Outcome::Failed(message), 0.0);
            row.status = st;
            push(&mut writer, &mut summary, row)?;
        }
    }
    writer.roll()?;
    progress.finish();
    summary.run.interrupted = interrupted;
    summary.run.skipped = ready.selected - todo.len() as u64;
    summary.run.not_ok += ready.prior_not_ok;
    summary.run.wall_s = started.elapsed().as_secs_f64();
    summary.run.writer_s = writer.busy.as_secs_f64();
    summary.run.parts_written = writer.parts;
    summary.run.notes = ready.notes;
    summary.run.damaged_skipped = damaged_skipped;
    // A source that changed while it was read may have given rows from the changed files:
    // the parts this run wrote go again (with their manifest entries), so a later run
    // computes those cases anew instead of taking them as done.
    if let Some(what) = changed(&before, &fingerprint(&src_dir)?) {
        let mine: Vec<PathBuf> = Table::ALL
            .into_iter()
            .map(|t| dir.parts(t))
            .collect::<Result<Vec<_>, _>>()?
            .into_iter()
            .flatten()
            .filter(|p| p.label == label && p.seq >= seq)
            .map(|p| p.path)
            .collect();
        let rel: Vec<String> = mine.iter().map(|p| dir.rel(p)).collect();
        dir.forget_parts(&label, &rel)?;
        for p in &mine {
            std::fs::remove_file(p).map_err(|e| SweepError::io(p, e))?;
        }
        return Err(refused(
            &opts.source,
            format!(
                "the source changed while it was read: {what}; the {} part(s) this run wrote \
                 into {} were removed again: run again once the source is still (`gearsim \
                 verify` it first)",
                mine.len(),
                opts.out.display()
            ),
        ));
    }
    write_shard_manifest(&dir, &sweep, shard, &summary.run, started_unix)?;
    drop(ready.lock);
    Ok(summary)
}

/// The dataset row of case `index` with its recomputed `outcome`.
fn row_of(sweep: &Sweep, index: u64, outcome: Outcome, wall_s: f64) -> CaseRow {
    let mut row = match sweep.case_plan(index) {
        Ok(plan) => CaseRow::of_plan(plan, wall_s),
        Err(_) => {
            let id = format!("invalid-{index}");
            CaseRow::of(sweep.plan.case(index), id.clone(), id, Default::default(), wall_s)
        }
    };
    match outcome {
        Outcome::Ok { features, .. } => row.features = Some(features),
        Outcome::Failed(m) => (row.status, row.error) = (Status::Failed, Some(m)),
        other => (row.status, row.error) = (Status::Failed, Some(format!("{other:?}"))),
    }
    row
}
