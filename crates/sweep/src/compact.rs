//! Crash-safe compaction (`gearsim merge --compact`), a transaction in four steps:
//!
//! 1. *intent*: `_compaction.json` records the parts it replaces (state `writing`);
//! 2. *new parts*: written, sorted by case index, into the staging directory `.compact/`
//!    (invisible to readers, who read `cases/*.parquet`);
//! 3. *switch*: the intent records the new parts and their digests (state `switching`: from
//!    here the compaction only goes forward); each table directory is renamed away and the
//!    staged one renamed into its place, so `cases/` never holds both generations;
//! 4. *cleanup*: `_shards/merged.json` records the new parts, the shard manifests forget the
//!    old ones, the old generation and the intent are deleted.
//!
//! [`resolve_pending`] finishes what an interrupted compaction left: it rolls a `writing`
//! compaction back (the old parts were never touched) and a `switching` one forward. Every step
//! is idempotent, so a compaction interrupted again while being resolved is resolved by the
//! next merge (or sweep) just the same. The caller holds the merge lock.

use std::fs;
use std::path::{Path, PathBuf};

use crate::dataset::dir::read_json;
use crate::dataset::manifest::{
    CompactState, CompactionIntent, ShardManifest, TablePart, now_unix,
};
use crate::dataset::parts::MERGED_LABEL;
use crate::dataset::schema::{TABLE_CASES, TABLE_WAVEFORMS};
use crate::dataset::{DatasetDir, Layout, Table};
use crate::error::SweepError;
use crate::fault;
use crate::sorted::{CompactTo, stream_sorted};
use crate::spec::Sweep;

/// What a compaction did: digests of the tables as written, and a sentence.
pub(crate) struct Compacted {
    pub values_digest: String,
    pub waveforms_digest: Option<String>,
    pub waveform_rows: u64,
    pub note: String,
}

fn remove_dir(p: &Path) -> Result<(), SweepError> {
    match fs::remove_dir_all(p) {
        Err(e) if e.kind() != std::io::ErrorKind::NotFound => Err(SweepError::io(p, e)),
        _ => Ok(()),
    }
}

fn write_intent(dir: &DatasetDir, intent: &CompactionIntent) -> Result<(), SweepError> {
    crate::dataset::dir::write_json(&dir.compaction_path(), intent)
}

/// The parts of table `t` as the manifests record them.
fn recorded(dir: &DatasetDir, t: Table) -> Result<Vec<TablePart>, SweepError> {
    let mut out = Vec::new();
    for p in dir.parts(t)? {
        let rel = dir.rel(&p.path);
        let entry =
            dir.read_shard_manifest(&p.label)?.and_then(|m| m.entry(&rel).cloned()).ok_or_else(
                || SweepError::data(&p.path, "not recorded in its manifest: run `gearsim verify`"),
            )?;
        out.push(TablePart { table: t.name().into(), entry });
    }
    Ok(out)
}

/// Whether the parts already are what a compaction would write: merged parts only, each full
/// but the last (a second `--compact` then changes nothing, not even names).
fn already_compacted(parts: &[TablePart], rows_per_file: u64) -> bool {
    let full = |v: &[&TablePart]| {
        v.iter().all(|p| p.entry.path.contains(&format!("part-{MERGED_LABEL}-")))
            && v.split_last()
                .is_none_or(|(_, rest)| rest.iter().all(|p| p.entry.rows == rows_per_file))
            && v.iter()
                .enumerate()
                .all(|(i, p)| p.entry.path.ends_with(&format!("-{i:05}.parquet")))
    };
    [TABLE_CASES, TABLE_WAVEFORMS].iter().all(|t| {
        let v: Vec<&TablePart> = parts.iter().filter(|p| p.table == *t).collect();
        full(&v)
    })
}

/// Compacts the dataset (the merge lock held, no shard running, the dataset clean).
pub(crate) fn compact(
    dir: &DatasetDir,
    sweep: &Sweep,
    layout: &Layout,
    rows_per_file: usize,
) -> Result<Compacted, SweepError> {
    let mut old = recorded(dir, Table::Cases)?;
    old.extend(recorded(dir, Table::Waveforms)?);
    let list = |t: &str| -> Vec<PathBuf> {
        old.iter().filter(|p| p.table == t).map(|p| dir.resolve(&p.entry.path)).collect()
    };
    let (old_cases, old_waves) = (list(TABLE_CASES), list(TABLE_WAVEFORMS));
    let paths = |t: &str| if t == TABLE_CASES { old_cases.clone() } else { old_waves.clone() };
    if already_compacted(&old, rows_per_file as u64) {
        let (values_digest, _, _) = stream_sorted(&paths(TABLE_CASES), &layout.cases, None)?;
        let (waveforms_digest, waveform_rows) = match &layout.waves {
            Some(ws) => {
                let (d, rows, _) = stream_sorted(&paths(TABLE_WAVEFORMS), ws, None)?;
                (Some(d), rows)
            }
            None => (None, 0),
        };
        let note = "already compacted: nothing rewritten".into();
        return Ok(Compacted { values_digest, waveforms_digest, waveform_rows, note });
    }
    let mut intent = CompactionIntent {
        state: CompactState::Writing,
        started_unix: now_unix(),
        old,
        new: Vec::new(),
    };
    remove_dir(&dir.staging_dir())?;
    write_intent(dir, &intent)?;
    fault::point("compact.intent");
    let row_group = sweep.run.row_group_cases;
    let stage = |t: Table| -> Result<(String, u64, Vec<TablePart>), SweepError> {
        let staged = dir.staging_dir().join(t.name());
        fs::create_dir_all(&staged).map_err(|e| SweepError::io(&staged, e))?;
        let schema = if t == Table::Cases {
            layout.cases.clone()
        } else {
            layout.waves.clone().expect("waveforms")
        };
        let out = CompactTo {
            dir: &staged,
            kv: layout.key_values(t.name(), MERGED_LABEL),
            row_group,
            rows_per_file,
            seq: 0,
        };
        let (digest, rows, written) = stream_sorted(&paths(t.name()), &schema, Some(out))?;
        let parts = written
            .into_iter()
            .map(|w| {
                let name = w.path.file_name().expect("name").to_string_lossy().into_owned();
                let entry = crate::dataset::manifest::PartEntry {
                    path: format!("{}/{name}", t.name()),
                    rows: w.rows,
                    bytes: w.bytes,
                    sha256: w.sha256,
                };
                TablePart { table: t.name().into(), entry }
            })
            .collect();
        Ok((digest, rows, parts))
    };
    let (values_digest, _, new_cases) = stage(Table::Cases)?;
    intent.new.extend(new_cases);
    let (mut waveforms_digest, mut waveform_rows) = (None, 0);
    if layout.waves.is_some() {
        let (d, rows, new_waves) = stage(Table::Waveforms)?;
        (waveforms_digest, waveform_rows) = (Some(d), rows);
        intent.new.extend(new_waves);
    }
    fault::point("compact.staged");
    intent.state = CompactState::Switching;
    write_intent(dir, &intent)?;
    fault::point("compact.switching");
    roll_forward(dir, sweep, &intent)?;
    let n = intent.new.iter().filter(|p| p.table == TABLE_CASES).count();
    let note = format!("compacted into {n} files");
    Ok(Compacted { values_digest, waveforms_digest, waveform_rows, note })
}

/// Steps 3 and 4 of a `switching` compaction; each is a no-op if already done.
fn roll_forward(
    dir: &DatasetDir,
    sweep: &Sweep,
    intent: &CompactionIntent,
) -> Result<(), SweepError> {
    for t in Table::ALL {
        let staged = dir.staging_dir().join(t.name());
        if !staged.exists() {
            continue;
        }
        let live = dir.table_dir(t);
        let old = dir.staging_dir().join(format!("old-{}", t.name()));
        if live.exists() && !old.exists() {
            fs::rename(&live, &old).map_err(|e| SweepError::io(&live, e))?;
            fault::point("compact.table-moved");
        }
        // `rename` replaces an empty directory (one a refused sweep may have recreated).
        fs::rename(&staged, &live).map_err(|e| SweepError::io(&staged, e))?;
        fault::point("compact.table-switched");
    }
    crate::dataset::parts::sync_dir(dir.root())?;
    let mut merged = ShardManifest::empty(MERGED_LABEL, &sweep.hash, &sweep.spec.model_version);
    for p in &intent.new {
        let list =
            if p.table == TABLE_CASES { &mut merged.files } else { &mut merged.waveform_files };
        list.push(p.entry.clone());
    }
    merged.rows = merged.files.iter().map(|e| e.rows).sum();
    merged.selected_cases = sweep.plan.len();
    merged.complete = merged.rows == merged.selected_cases;
    // The ids and statuses of the new parts, as the end of a run records them for a shard.
    let mut ids = Vec::new();
    for e in &merged.files {
        for r in crate::dataset::read_index(&dir.resolve(&e.path))?.0 {
            let status = r.status.map_or("?", crate::dataset::Status::as_str).to_string();
            *merged.status_counts.entry(status).or_default() += 1;
            ids.push(r.id);
        }
    }
    merged.case_id_digest = crate::dataset::case_id_digest(ids.iter().map(String::as_str));
    dir.write_shard_manifest(MERGED_LABEL, &merged)?;
    let gone: Vec<String> = intent
        .old
        .iter()
        .map(|p| p.entry.path.clone())
        .filter(|p| !intent.new.iter().any(|n| &n.entry.path == p))
        .collect();
    for label in shard_labels(dir)? {
        if label != MERGED_LABEL {
            dir.forget_parts(&label, &gone)?;
        }
    }
    fault::point("compact.manifests");
    remove_dir(&dir.staging_dir())?;
    fault::point("compact.cleaned");
    match fs::remove_file(dir.compaction_path()) {
        Err(e) if e.kind() != std::io::ErrorKind::NotFound => {
            Err(SweepError::io(&dir.compaction_path(), e))
        }
        _ => Ok(()),
    }
}

/// The writer labels that have a manifest.
fn shard_labels(dir: &DatasetDir) -> Result<Vec<String>, SweepError> {
    let d = dir.shards_dir();
    let rd = fs::read_dir(&d).map_err(|e| SweepError::io(&d, e))?;
    Ok(rd
        .flatten()
        .filter_map(|e| {
            let n = e.file_name().to_string_lossy().into_owned();
            (!n.starts_with('.')).then(|| n.strip_suffix(".json").map(str::to_string)).flatten()
        })
        .collect())
}

/// Finishes or rolls back a compaction an interrupted process left (the merge lock held);
/// returns what it did, in words.
pub fn resolve_pending(dir: &DatasetDir, sweep: &Sweep) -> Result<Vec<String>, SweepError> {
    if !dir.compaction_path().exists() {
        return Ok(Vec::new());
    }
    let intent: CompactionIntent = read_json(&dir.compaction_path())?;
    match intent.state {
        CompactState::Writing => {
            remove_dir(&dir.staging_dir())?;
            fs::remove_file(dir.compaction_path())
                .map_err(|e| SweepError::io(&dir.compaction_path(), e))?;
            Ok(vec!["rolled back a compaction interrupted while writing its new parts (the old parts were untouched)".into()])
        }
        CompactState::Switching => {
            roll_forward(dir, sweep, &intent)?;
            Ok(vec!["finished a compaction interrupted while switching to its new parts".into()])
        }
    }
}
