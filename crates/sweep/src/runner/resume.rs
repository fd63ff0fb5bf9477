//! Getting a shard ready to run: the shard's lock, a compaction left half done, the shard's
//! journals, parts that fail their digest check, and the list of cases to run: the missing
//! ones, with `--retry-failed` the ones not ok, and any case whose waveform row does not follow
//! it (an ok case without one, or with two). Waveform rows of every case that runs again are
//! dropped first, so a rerun case replaces its waveform row instead of adding one.

use std::collections::BTreeMap;
use std::path::PathBuf;

use super::{RunOptions, Shard};
use crate::dataset::lock::Lock;
use crate::dataset::parts::MERGED_LABEL;
use crate::dataset::{DatasetDir, DatasetIndex, Layout, Status, Table};
use crate::error::SweepError;
use crate::spec::Sweep;

/// A shard ready to run.
pub(crate) struct Ready {
    /// The shard's lock, held for the whole run.
    pub lock: Lock,
    /// Cases of the shard.
    pub selected: u64,
    /// Cases to run, in case order.
    pub todo: Vec<u64>,
    /// Cases of the shard present, kept, and not ok.
    pub prior_not_ok: u64,
    /// What was found and done, in words.
    pub notes: Vec<String>,
}

/// The merge lock, for rewriting parts all shards share; refused while a merge runs.
fn merge_lock(dir: &DatasetDir, shard: Shard, notes: &mut Vec<String>) -> Result<Lock, SweepError> {
    let (lock, taken) =
        dir.lock("merge", &format!("sweep shard {shard} (rewriting compacted parts)"), false)?;
    notes.extend(taken.note("merge"));
    Ok(lock)
}

/// Locks the shard, finishes a pending compaction, recovers the shard's journals and moves its
/// damaged parts aside; then lists what to run.
pub(crate) fn ready(
    dir: &DatasetDir,
    sweep: &Sweep,
    layout: &Layout,
    opts: &RunOptions,
) -> Result<Ready, SweepError> {
    let label = opts.shard.label();
    let (lock, taken) =
        dir.lock(&label, &format!("sweep shard {}", opts.shard), opts.break_lock)?;
    let mut notes: Vec<String> = taken.note("shard").into_iter().collect();
    // A merge takes its lock before it looks at shard locks, and we took ours before looking at
    // its lock: of a merge and a shard starting together, at least one sees the other.
    if let Some((_, holder)) = dir.live_locks().into_iter().find(|(l, _)| l == "merge") {
        return Err(SweepError::Locked {
            lock: dir.lock_path("merge"),
            holder,
            advice: "start the sweep when the merge has finished".into(),
        });
    }
    if dir.compaction_path().exists() {
        let _merge = merge_lock(dir, opts.shard, &mut notes)?;
        notes.extend(crate::compact::resolve_pending(dir, sweep)?);
    }
    let rec = dir.recover(sweep, layout, &|l| l == label)?;
    notes.extend(rec.notes);
    quarantine(dir, opts.shard, &label, &mut notes)?;
    let index = dir.index(&sweep.hash, &[])?;
    let (todo, prior_not_ok, selected) = plan(dir, sweep, opts, &index, &mut notes)?;
    Ok(Ready { lock, selected, todo, prior_not_ok, notes })
}

/// Moves the shard's damaged parts (and damaged compacted parts) aside; their cases run again.
fn quarantine(
    dir: &DatasetDir,
    shard: Shard,
    label: &str,
    notes: &mut Vec<String>,
) -> Result<(), SweepError> {
    let damaged = dir.check_parts(&|l| l == label || l == MERGED_LABEL)?;
    let mut merge = None;
    for d in &damaged {
        if d.label == MERGED_LABEL && merge.is_none() {
            merge = Some(merge_lock(dir, shard, notes)?);
        }
        let to = dir.quarantine(d)?;
        notes.push(format!(
            "{} is damaged ({}): moved to {}; its cases run again",
            dir.rel(&d.path),
            d.reason,
            dir.rel(&to)
        ));
        if d.label == MERGED_LABEL {
            notes.push("it held cases of every shard: run each shard with --resume".into());
        }
    }
    Ok(())
}

/// The cases to run: `(todo, prior_not_ok, selected)`. Drops the rows that rerun cases
/// replace (case rows for `--retry-failed` and inconsistent cases; waveform rows of every
/// case that runs).
fn plan(
    dir: &DatasetDir,
    sweep: &Sweep,
    opts: &RunOptions,
    index: &DatasetIndex,
    notes: &mut Vec<String>,
) -> Result<(Vec<u64>, u64, u64), SweepError> {
    let selected: Vec<u64> = (0..sweep.plan.len()).filter(|&i| opts.shard.contains(i)).collect();
    let present = |i: &u64| index.cases.contains_key(i);
    let held = selected.iter().filter(|i| present(i)).count() as u64;
    if !opts.resume && held > 0 {
        return Err(SweepError::AlreadyHolds {
            dir: dir.root().to_path_buf(),
            held,
            selected: selected.len() as u64,
            shard: opts.shard.to_string(),
        });
    }
    let waves = match sweep.spec.waveforms {
        Some(_) => Some(dir.wave_index(&sweep.hash, &[])?),
        None => None,
    };
    let wave_count = |i: u64| waves.as_ref().map_or(0, |w| w.rows.get(&i).map_or(0, Vec::len));
    let mut rerun: Vec<u64> = Vec::new();
    let mut inconsistent = 0;
    for &i in &selected {
        let Some(e) = index.cases.get(&i) else { continue };
        if opts.retry_failed && e.status != Status::Ok {
            rerun.push(i);
        } else if waves.is_some() && e.status == Status::Ok && wave_count(i) != 1 {
            rerun.push(i);
            inconsistent += 1;
        }
    }
    if inconsistent > 0 {
        notes.push(format!(
            "{inconsistent} ok cases had no waveform row (or more than one): they run again"
        ));
    }
    let todo: Vec<u64> = selected
        .iter()
        .copied()
        .filter(|i| !present(i) || rerun.binary_search(i).is_ok())
        .collect();
    // Waveform rows to drop: those of every case that runs, and of kept cases that are not ok.
    let drop_waves: Vec<u64> = selected
        .iter()
        .copied()
        .filter(|&i| wave_count(i) > 0)
        .filter(|i| {
            todo.binary_search(i).is_ok()
                || index.cases.get(i).is_some_and(|e| e.status != Status::Ok)
        })
        .collect();
    if !drop_waves.is_empty() && !todo.is_empty() {
        notes.push(format!(
            "dropped {} waveform rows of cases that run again or are not ok",
            drop_waves.len()
        ));
    }
    let mut by_part: BTreeMap<(bool, PathBuf), ()> = BTreeMap::new();
    for i in &rerun {
        by_part.insert((true, index.parts[index.cases[i].part].clone()), ());
    }
    if let Some(w) = &waves {
        for i in &drop_waves {
            for &k in &w.rows[i] {
                by_part.insert((false, w.parts[k].clone()), ());
            }
        }
    }
    drop_rows(dir, sweep, opts.shard, by_part.into_keys().collect(), &rerun, &drop_waves, notes)?;
    let prior_not_ok = selected
        .iter()
        .filter(|i| {
            rerun.binary_search(i).is_err()
                && index.cases.get(i).is_some_and(|e| e.status != Status::Ok)
        })
        .count() as u64;
    Ok((todo, prior_not_ok, selected.len() as u64))
}

/// Drops `case_rows` from the cases parts and `wave_rows` from the waveform parts listed,
/// taking the merge lock when a compacted part must be rewritten. Waveform rows go first: a
/// run killed in between leaves cases that run again, never a case row without its waveform.
fn drop_rows(
    dir: &DatasetDir,
    sweep: &Sweep,
    shard: Shard,
    parts: Vec<(bool, PathBuf)>,
    case_rows: &[u64],
    wave_rows: &[u64],
    notes: &mut Vec<String>,
) -> Result<(), SweepError> {
    let shared =
        |p: &PathBuf| p.file_name().is_some_and(|n| n.to_string_lossy().contains(MERGED_LABEL));
    let _merge = match parts.iter().any(|(_, p)| shared(p)) {
        true => Some(merge_lock(dir, shard, notes)?),
        false => None,
    };
    let (cases, waves): (Vec<_>, Vec<_>) = parts.into_iter().partition(|(c, _)| *c);
    let waves: Vec<PathBuf> = waves.into_iter().map(|(_, p)| p).collect();
    let cases: Vec<PathBuf> = cases.into_iter().map(|(_, p)| p).collect();
    debug_assert!(waves.iter().all(|p| p.starts_with(dir.table_dir(Table::Waveforms))));
    dir.drop_rows(sweep, &waves, wave_rows)?;
    dir.drop_rows(sweep, &cases, case_rows)
}
