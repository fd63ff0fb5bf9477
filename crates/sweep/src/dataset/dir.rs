//! [`DatasetDir`]: the one owner of a dataset directory's layout. Every path of a dataset is
//! spelled here; the runner, `merge`, compaction and `verify` ask it for paths and locks, for
//! the index of finished cases, to recover journals into parts, to record parts in their
//! manifest before they become visible, to check parts against their recorded digests, and to
//! read and write the manifests.
//!
//! ```text
//! DIR/_spec.json  _manifest.json  _compaction.json (a compaction in progress)
//! DIR/_shards/<I>of<N>.json  _shards/merged.json       part digests, runs
//! DIR/_locks/<I>of<N>.lock   _locks/merge.lock          holders (host, pid, start)
//! DIR/_damaged/...                                      parts that failed their check
//! DIR/.compact/                                         a compaction's staging directory
//! DIR/_README.md  DIR/.huggingface.yaml                 dataset card, Hugging Face configs
//! DIR/cases/                                            the cases table
//! DIR.waveforms/                                        the waveforms table (a sibling)
//! ```
//!
//! The waveforms table lives *beside* the dataset directory, not in it: every reader pointed
//! at `DIR` (pyarrow's directory discovery, a `DIR/**/*.parquet` glob in Polars or DuckDB,
//! Hugging Face `datasets`) then sees exactly the cases. Manifests name its files
//! `waveforms/<part>` all the same; [`DatasetDir::resolve`] and [`DatasetDir::rel`] translate.

use std::collections::HashMap;
use std::fs;
use std::path::{Path, PathBuf};

use rayon::prelude::*;

use super::journal::{JournalRecord, read_journal};
use super::lock::{Lock, Taken, live_holder};
use super::manifest::{
    DATASET_FORMAT, DatasetManifest, MergeSection, PartEntry, ShardManifest, SpecFile, now_unix,
};
use super::parts::{
    self, MERGED_LABEL, Written, file_sha256, list_files, parse_journal_name, parse_part_name,
    part_name, read_index, unique_tmp, write_atomic,
};
use super::schema::Layout;
use super::{GEARSIM_VERSION, GIT_COMMIT, Status};
use crate::error::{LockHolder, SweepError};
use crate::hash::short;
use crate::spec::Sweep;

/// A table of the dataset: a directory of part files.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Table {
    /// `cases/`: one row per case.
    Cases,
    /// `waveforms/`: raw samples of the ok cases.
    Waveforms,
}

impl Table {
    /// Both tables.
    pub const ALL: [Table; 2] = [Table::Cases, Table::Waveforms];

    /// Directory name, and the `gearsim.table` metadata value.
    pub fn name(self) -> &'static str {
        match self {
            Table::Cases => super::schema::TABLE_CASES,
            Table::Waveforms => super::schema::TABLE_WAVEFORMS,
        }
    }

    /// The table named `name`.
    pub fn from_name(name: &str) -> Option<Table> {
        Table::ALL.into_iter().find(|t| t.name() == name)
    }
}

/// A part file found in a table directory.
#[derive(Debug, Clone, PartialEq, Eq, PartialOrd, Ord)]
pub struct PartFile {
    /// Its path.
    pub path: PathBuf,
    /// Writer label (`0of3`, `merged`).
    pub label: String,
    /// Sequence number.
    pub seq: u64,
}

/// One finished case found in the cases parts.
#[derive(Debug, Clone, PartialEq)]
pub struct IndexEntry {
    /// Case id.
    pub id: String,
    /// Status.
    pub status: Status,
    /// The part holding it (index into [`DatasetIndex::parts`]).
    pub part: usize,
}

/// Where each finished case is. Duplicates are kept apart.
#[derive(Debug, Clone, Default)]
pub struct DatasetIndex {
    /// The cases parts read.
    pub parts: Vec<PathBuf>,
    /// First occurrence of each case index.
    pub cases: HashMap<u64, IndexEntry>,
    /// Further occurrences: (case index, part).
    pub duplicates: Vec<(u64, usize)>,
}

/// Where each waveform row is: case index -> the parts holding a row of it (one per row, or one
/// per run of consecutive windows of the case).
#[derive(Debug, Clone, Default)]
pub struct WaveIndex {
    /// The waveform parts read.
    pub parts: Vec<PathBuf>,
    /// Case index -> parts (indices into `parts`), one entry per row.
    pub rows: HashMap<u64, Vec<usize>>,
}

/// A part that failed its check.
#[derive(Debug, Clone, PartialEq)]
pub struct Damage {
    /// The part.
    pub path: PathBuf,
    /// Its table.
    pub table: Table,
    /// Its writer label.
    pub label: String,
    /// What is wrong.
    pub reason: String,
}

/// What journal recovery did.
#[derive(Debug, Clone, Default)]
pub struct Recovery {
    /// Case rows turned into parts.
    pub rows: usize,
    /// What was dropped or skipped, in words.
    pub notes: Vec<String>,
}

/// A dataset directory.
#[derive(Debug, Clone)]
pub struct DatasetDir {
    root: PathBuf,
    waves: PathBuf,
}

/// The prefix of waveform parts' paths in manifests (`waveforms/<part>`), whatever the name of
/// the sibling directory that holds them.
const WAVES_PREFIX: &str = "waveforms/";

/// `DIR.waveforms`, the sibling of `root` (`results/x/` -> `results/x.waveforms`).
pub fn waveforms_sibling(root: &Path) -> PathBuf {
    sibling(root, "waveforms")
}

/// `DIR.<suffix>`, a folder beside `root` (`results/x/` -> `results/x.<suffix>`).
pub fn sibling(root: &Path, suffix: &str) -> PathBuf {
    let named = if root.file_name().is_some() {
        root.to_path_buf()
    } else {
        fs::canonicalize(root)
            .or_else(|_| std::path::absolute(root))
            .unwrap_or_else(|_| root.to_path_buf())
    };
    let name =
        named.file_name().map_or_else(|| "dataset".into(), |n| n.to_string_lossy().into_owned());
    named.with_file_name(format!("{name}.{suffix}"))
}

/// Entries a dataset directory may hold besides `_spec.json`, which may not exist yet while
/// another writer creates it (names starting with `.` are temporary files): anything else means
/// the directory is not a dataset.
const OWN_ENTRIES: [&str; 8] = [
    "cases",
    "_README.md",
    "_shards",
    "_manifest.json",
    "_locks",
    "_damaged",
    "_compaction.json",
    ".compact",
];

/// The `I/N` (or `merged`) of a writer label `IofN`.
pub fn shard_of_label(label: &str) -> String {
    label.replace("of", "/")
}

impl DatasetDir {
    /// The dataset at `root`.
    pub fn new(root: impl Into<PathBuf>) -> Self {
        let root = root.into();
        let waves = waveforms_sibling(&root);
        DatasetDir { root, waves }
    }

    /// The directory.
    pub fn root(&self) -> &Path {
        &self.root
    }

    /// `_spec.json`.
    pub fn spec_path(&self) -> PathBuf {
        self.root.join("_spec.json")
    }

    /// `_manifest.json`.
    pub fn manifest_path(&self) -> PathBuf {
        self.root.join("_manifest.json")
    }

    /// `_shards/`.
    pub fn shards_dir(&self) -> PathBuf {
        self.root.join("_shards")
    }

    /// `_shards/<label>.json`.
    pub fn shard_manifest_path(&self, label: &str) -> PathBuf {
        self.shards_dir().join(format!("{label}.json"))
    }

    /// `_locks/<label>.lock` (`merge.lock` for merges and shared-part rewrites).
    pub fn lock_path(&self, label: &str) -> PathBuf {
        self.root.join("_locks").join(format!("{label}.lock"))
    }

    /// `_compaction.json`.
    pub fn compaction_path(&self) -> PathBuf {
        self.root.join("_compaction.json")
    }

    /// `.compact/`, the staging directory of a compaction.
    pub fn staging_dir(&self) -> PathBuf {
        self.root.join(".compact")
    }

    /// `_damaged/`.
    pub fn damaged_dir(&self) -> PathBuf {
        self.root.join("_damaged")
    }

    /// `_README.md`, the dataset card (Hugging Face format). Not `README.md`: pyarrow reads
    /// every file of a directory whose name does not start with `_` or `.` as Parquet.
    pub fn card_path(&self) -> PathBuf {
        self.root.join("_README.md")
    }

    /// `.huggingface.yaml`: the card's `configs:`, which Hugging Face `datasets` reads from a
    /// local folder (and the Hub) beside or instead of `README.md`.
    pub fn hf_yaml_path(&self) -> PathBuf {
        self.root.join(".huggingface.yaml")
    }

    /// A table's directory: `DIR/cases`, or the sibling `DIR.waveforms`.
    pub fn table_dir(&self, t: Table) -> PathBuf {
        match t {
            Table::Cases => self.root.join(t.name()),
            Table::Waveforms => self.waves.clone(),
        }
    }

    /// The file a manifest path (as [`DatasetDir::rel`] wrote it) names.
    pub fn resolve(&self, rel: &str) -> PathBuf {
        match rel.strip_prefix(WAVES_PREFIX) {
            Some(rest) => self.waves.join(rest),
            None => self.root.join(rel),
        }
    }

    /// Part `seq` of writer `label` in table `t`.
    pub fn part_path(&self, t: Table, label: &str, seq: u64) -> PathBuf {
        self.table_dir(t).join(part_name(label, seq))
    }

    /// The journal `seq` of writer `label`.
    pub fn journal_path(&self, label: &str, seq: u64) -> PathBuf {
        self.table_dir(Table::Cases).join(parts::journal_name(label, seq))
    }

    /// A path relative to the directory, as manifests store it.
    pub fn rel(&self, path: &Path) -> String {
        if let Ok(rest) = path.strip_prefix(&self.waves) {
            return format!("{WAVES_PREFIX}{}", rest.display());
        }
        path.strip_prefix(&self.root).unwrap_or(path).display().to_string()
    }

    /// The part files of table `t`, sorted by name.
    pub fn parts(&self, t: Table) -> Result<Vec<PartFile>, SweepError> {
        Ok(list_files(&self.table_dir(t), parse_part_name)?
            .into_iter()
            .map(|(path, label, seq)| PartFile { path, label, seq })
            .collect())
    }

    /// The journals in `cases/`.
    pub fn journals(&self) -> Result<Vec<PartFile>, SweepError> {
        Ok(list_files(&self.table_dir(Table::Cases), parse_journal_name)?
            .into_iter()
            .map(|(path, label, seq)| PartFile { path, label, seq })
            .collect())
    }

    /// The next free sequence number of writer `label`: above every part (in both tables),
    /// journal and recorded entry it has, so a new part never takes the name of an old one.
    pub fn next_seq(&self, label: &str) -> Result<u64, SweepError> {
        let mut seq = 0;
        for t in Table::ALL {
            for p in self.parts(t)? {
                if p.label == label {
                    seq = seq.max(p.seq + 1);
                }
            }
        }
        for j in self.journals()? {
            if j.label == label {
                seq = seq.max(j.seq + 1);
            }
        }
        if let Ok(Some(m)) = self.read_shard_manifest(label) {
            for e in m.files.iter().chain(&m.waveform_files) {
                let name = Path::new(&e.path).file_name().map(|n| n.to_string_lossy().into_owned());
                if let Some((l, s)) = name.as_deref().and_then(parse_part_name)
                    && l == label
                {
                    seq = seq.max(s + 1);
                }
            }
        }
        Ok(seq)
    }

    /// Refuses the dataset if any of its own files or folders (spec, manifests, card, locks,
    /// `_damaged`, tables, each shard manifest) is a symbolic link: checked before a command
    /// changes anything, so a dataset someone hands you cannot redirect a write or a move.
    pub fn refuse_links(&self) -> Result<(), SweepError> {
        let mut paths: Vec<PathBuf> = OWN_ENTRIES.iter().map(|n| self.root.join(n)).collect();
        paths.extend([
            self.spec_path(),
            self.hf_yaml_path(),
            self.root.join("_report.html"),
            self.waves.clone(),
            self.damaged_dir().join(Table::Cases.name()),
            self.damaged_dir().join(Table::Waveforms.name()),
        ]);
        for dir in [self.shards_dir(), self.root.join("_locks")] {
            if !fs::symlink_metadata(&dir).is_ok_and(|m| m.is_dir()) {
                continue;
            }
            if let Ok(rd) = fs::read_dir(&dir) {
                paths.extend(rd.flatten().map(|e| e.path()));
            }
        }
        for p in paths {
            crate::safe_io::refuse_link(&p)?;
        }
        Ok(())
    }

    /// Prepares the directory for `sweep`, safely when many writers start at once: refuses a
    /// directory of another spec or one that is not a dataset, creates the layout (idempotent)
    /// and publishes `_spec.json` with a hard link, which fails if another writer published
    /// first; that writer's spec must then be this one.
    pub fn prepare(&self, sweep: &Sweep) -> Result<(), SweepError> {
        self.refuse_links()?;
        // A directory that holds a spec already: its spec is checked before anything is made
        // in it, so a corrupt `_spec.json` or another spec's dataset is refused untouched.
        if fs::symlink_metadata(self.spec_path()).is_ok() {
            self.check_stored_spec(sweep)?;
        }
        if !self.spec_path().exists() && self.root.exists() {
            let rd = fs::read_dir(&self.root).map_err(|e| SweepError::io(&self.root, e))?;
            for e in rd.flatten() {
                let name = e.file_name().to_string_lossy().into_owned();
                if !name.starts_with('.')
                    && !OWN_ENTRIES.contains(&name.as_str())
                    && name != "_spec.json"
                {
                    return Err(SweepError::NotADataset { dir: self.root.clone(), entry: name });
                }
            }
        }
        // Waveforms left by an earlier dataset of this name (its folder deleted, not the sibling).
        if !self.spec_path().exists()
            && let Ok(rd) = fs::read_dir(&self.waves)
            && let Some(name) = rd
                .flatten()
                .map(|e| e.file_name().to_string_lossy().into_owned())
                .find(|n| !n.starts_with('.'))
            && !self.spec_path().exists()
        {
            return Err(SweepError::NotADataset { dir: self.waves.clone(), entry: name });
        }
        let mut dirs = vec![self.table_dir(Table::Cases), self.shards_dir()];
        if sweep.spec.waveforms.is_some() {
            dirs.push(self.table_dir(Table::Waveforms));
        }
        crate::safe_io::ensure_dir(&self.root)?;
        for d in dirs {
            crate::safe_io::ensure_dir(&d)?;
        }
        if fs::symlink_metadata(self.spec_path()).is_err() {
            self.publish_spec(sweep)?;
        }
        // Published by us or by a writer that started at the same time: it must be this spec.
        self.check_stored_spec(sweep)
    }

    /// Refuses the directory unless its `_spec.json` is readable and of `sweep`'s spec.
    fn check_stored_spec(&self, sweep: &Sweep) -> Result<(), SweepError> {
        let stored = self.read_spec_file()?;
        if stored.spec_hash != sweep.hash {
            return Err(SweepError::OtherSpec {
                dir: self.root.clone(),
                found_name: stored.spec.name,
                found_hash: stored.spec_hash,
                name: sweep.spec.name.clone(),
                hash: sweep.hash.clone(),
            });
        }
        Ok(())
    }

    /// Writes `_spec.json` unless another writer has: a complete temporary file, linked to the
    /// final name (atomic create-if-absent, unlike a rename, which would replace).
    fn publish_spec(&self, sweep: &Sweep) -> Result<(), SweepError> {
        let path = self.spec_path();
        let doc = SpecFile {
            spec_hash: sweep.hash.clone(),
            spec: sweep.spec.clone(),
            total_cases: sweep.plan.len(),
            gearsim_version: GEARSIM_VERSION.into(),
            git_commit: GIT_COMMIT.into(),
        };
        crate::safe_io::refuse_link(&path)?;
        let tmp = unique_tmp(&path);
        let text = seal(&serde_json::to_string_pretty(&doc).expect("json"));
        {
            use std::io::Write;
            let mut f = crate::safe_io::create_tmp(&tmp)?;
            f.write_all(text.as_bytes())
                .and_then(|_| f.sync_all())
                .map_err(|e| SweepError::io(&tmp, e))?;
        }
        let result = match fs::hard_link(&tmp, &path) {
            Ok(()) => Ok(()),
            // Another writer published first: `prepare` compares its hash with ours.
            Err(_) if path.exists() => Ok(()),
            // A file system without hard links: rename. Two writers of different specs racing
            // into one new directory there could both pass; of the same spec, they write the
            // same bytes.
            Err(_) => fs::rename(&tmp, &path).map_err(|e| SweepError::io(&path, e)),
        };
        let _ = fs::remove_file(&tmp);
        result?;
        parts::sync_dir(&self.root)
    }

    /// `_spec.json`, parsed.
    pub fn read_spec_file(&self) -> Result<SpecFile, SweepError> {
        read_json(&self.spec_path())
    }

    /// The sweep stored in the directory (its `_spec.json`), checked against its hash.
    pub fn load_sweep(&self) -> Result<Sweep, SweepError> {
        let path = self.spec_path();
        let stored = self.read_spec_file()?;
        let sweep = Sweep::from_spec(stored.spec).map_err(|e| SweepError::data(&path, e))?;
        if stored.spec_hash != sweep.hash {
            return Err(SweepError::data(
                &path,
                format!(
                    "stored spec hash {} but the spec hashes to {}",
                    stored.spec_hash, sweep.hash
                ),
            ));
        }
        Ok(sweep)
    }

    /// Takes the lock of writer `label` (`merge` for the merge lock).
    pub fn lock(
        &self,
        label: &str,
        what: &str,
        break_lock: bool,
    ) -> Result<(Lock, Taken), SweepError> {
        Lock::acquire(&self.lock_path(label), what, break_lock)
    }

    /// The writers whose locks are live: (label, holder).
    pub fn live_locks(&self) -> Vec<(String, LockHolder)> {
        let Ok(rd) = fs::read_dir(self.root.join("_locks")) else { return Vec::new() };
        let mut out: Vec<(String, LockHolder)> = rd
            .flatten()
            .filter_map(|e| {
                let name = e.file_name().to_string_lossy().into_owned();
                let label = name.strip_suffix(".lock")?.to_string();
                live_holder(&e.path()).map(|h| (label, h))
            })
            .collect();
        out.sort_by(|a, b| a.0.cmp(&b.0));
        out
    }

    /// Deletes temporary part files and turns journals into parts, for the writers `include`
    /// accepts; returns the rows recovered and what was dropped.
    pub fn recover(
        &self,
        sweep: &Sweep,
        layout: &Layout,
        include: &dyn Fn(&str) -> bool,
    ) -> Result<Recovery, SweepError> {
        for t in Table::ALL {
            let Ok(rd) = fs::read_dir(self.table_dir(t)) else { continue };
            for e in rd.flatten() {
                let n = e.file_name().to_string_lossy().into_owned();
                let label =
                    n.strip_prefix(".part-").and_then(|r| r.rsplit_once('-')).map(|(l, _)| l);
                if n.ends_with(".tmp") && label.is_some_and(include) {
                    fs::remove_file(e.path()).map_err(|err| SweepError::io(&e.path(), err))?;
                }
            }
        }
        let mut out = Recovery::default();
        for j in self.journals()? {
            if include(&j.label) {
                self.recover_journal(sweep, layout, &j, &mut out)?;
            }
        }
        Ok(out)
    }

    fn recover_journal(
        &self,
        sweep: &Sweep,
        layout: &Layout,
        j: &PartFile,
        out: &mut Recovery,
    ) -> Result<(), SweepError> {
        let read = read_journal(&j.path)?;
        let name = self.rel(&j.path);
        for r in &read.damaged {
            out.notes.push(format!(
                "{name}: {} damaged bytes at {}..{} failed their check and were dropped: the cases they held run again",
                r.len(),
                r.start,
                r.end
            ));
        }
        if let Some(r) = &read.torn {
            out.notes.push(format!(
                "{name}: the last record was cut short at byte {} (a killed run): dropped",
                r.start
            ));
        }
        let (mut cases, mut waves) = (Vec::new(), Vec::new());
        for rec in read.records {
            match rec {
                JournalRecord::Case(r) => cases.push(r),
                JournalRecord::Wave(w) => waves.push(w),
            }
        }
        // Waveforms follow their case: an ok case whose waveform record was lost runs again, and
        // a waveform without its case row is dropped.
        if layout.waves.is_some() {
            let with_wave: std::collections::HashSet<u64> = waves.iter().map(|w| w.index).collect();
            let before = cases.len();
            cases.retain(|r| r.status != Status::Ok || with_wave.contains(&r.index));
            if cases.len() < before {
                out.notes.push(format!(
                    "{name}: {} ok cases lost their waveform record: they run again",
                    before - cases.len()
                ));
            }
        }
        let done: std::collections::HashSet<u64> = cases.iter().map(|r| r.index).collect();
        waves.retain(|w| done.contains(&w.index));
        let shard = shard_of_label(&j.label);
        let mut written = Vec::new();
        // Names are never reused (`next_seq`), so an existing part of this name was written from
        // this very journal before the run died: keep it.
        let wpath = self.part_path(Table::Waveforms, &j.label, j.seq);
        let row_group = sweep.run.row_group_cases;
        if layout.waves.is_some() && !waves.is_empty() && !wpath.exists() {
            crate::safe_io::ensure_dir(&self.table_dir(Table::Waveforms))?;
            written.push((
                Table::Waveforms,
                parts::write_wave_part(&wpath, layout, &mut waves, &shard, row_group)?,
            ));
        }
        let cpath = self.part_path(Table::Cases, &j.label, j.seq);
        if !cases.is_empty() && !cpath.exists() {
            out.rows += cases.len();
            written.push((
                Table::Cases,
                parts::write_case_part(&cpath, layout, &mut cases, &shard, row_group)?,
            ));
        }
        self.commit_parts(sweep, &j.label, written)?;
        fs::remove_file(&j.path).map_err(|e| SweepError::io(&j.path, e))
    }

    /// Records written parts in writer `label`'s manifest, then publishes them in order: a part
    /// that is visible is always recorded (with its digest).
    pub fn commit_parts(
        &self,
        sweep: &Sweep,
        label: &str,
        written: Vec<(Table, Written)>,
    ) -> Result<(), SweepError> {
        if written.is_empty() {
            return Ok(());
        }
        let mut m = self.read_shard_manifest(label).ok().flatten().unwrap_or_else(|| {
            ShardManifest::empty(&shard_of_label(label), &sweep.hash, &sweep.spec.model_version)
        });
        for (t, w) in &written {
            let entry = PartEntry {
                path: self.rel(&w.path),
                rows: w.rows,
                bytes: w.bytes,
                sha256: w.sha256.clone(),
            };
            let list = if *t == Table::Cases { &mut m.files } else { &mut m.waveform_files };
            list.retain(|e| e.path != entry.path);
            list.push(entry);
            list.sort_by(|a, b| a.path.cmp(&b.path));
        }
        // `case_id_digest` describes the files at the end of the last run: until the next end
        // it is unknown (empty), never the digest of other files (`verify` checks a non-empty
        // one against the files).
        m.case_id_digest.clear();
        self.write_shard_manifest(label, &m)?;
        for (_, w) in written {
            w.publish()?;
        }
        Ok(())
    }

    /// Removes the entries of `paths` (relative) from writer `label`'s manifest.
    pub fn forget_parts(&self, label: &str, paths: &[String]) -> Result<(), SweepError> {
        let Ok(Some(mut m)) = self.read_shard_manifest(label) else { return Ok(()) };
        let before = m.files.len();
        m.files.retain(|e| !paths.contains(&e.path));
        m.waveform_files.retain(|e| !paths.contains(&e.path));
        if m.files.len() != before {
            m.case_id_digest.clear();
        }
        self.write_shard_manifest(label, &m)
    }

    /// Checks every part (of the writers `include` accepts) against the digest recorded when it
    /// was written. Parts are listed before manifests are read: a part recorded and published
    /// after the listing is simply not checked this time.
    pub fn check_parts(&self, include: &dyn Fn(&str) -> bool) -> Result<Vec<Damage>, SweepError> {
        let mut all = Vec::new();
        for t in Table::ALL {
            all.extend(self.parts(t)?.into_iter().filter(|p| include(&p.label)).map(|p| (t, p)));
        }
        let mut manifests: HashMap<String, Result<ShardManifest, String>> = HashMap::new();
        for (_, p) in &all {
            manifests.entry(p.label.clone()).or_insert_with(|| {
                match self.read_shard_manifest(&p.label) {
                    Ok(Some(m)) => Ok(m),
                    Ok(None) => Err(format!(
                        "{} does not exist",
                        self.rel(&self.shard_manifest_path(&p.label))
                    )),
                    Err(e) => Err(e.to_string()),
                }
            });
        }
        let checked: Vec<Option<Damage>> = all
            .par_iter()
            .map(|(t, p)| {
                let rel = self.rel(&p.path);
                // A FIFO, device or link named like a part is refused by what it is, unopened.
                let reason = match (crate::safe_io::irregular(&p.path), &manifests[&p.label]) {
                    (Some(why), _) => Some(why),
                    (None, Err(e)) => Some(format!("cannot be checked: {e}")),
                    (None, Ok(m)) => match m.entry(&rel) {
                        None => Some(format!("not recorded in {}: cannot be checked", self.rel(&self.shard_manifest_path(&p.label)))),
                        Some(e) => match file_sha256(&p.path) {
                            Err(err) => Some(err.to_string()),
                            Ok(got) if got != e.sha256 => Some(format!(
                                "its content digest {} is not the {} recorded when it was written: the file changed on disk",
                                short(&got),
                                short(&e.sha256)
                            )),
                            Ok(_) => None,
                        },
                    },
                };
                reason.map(|reason| Damage { path: p.path.clone(), table: *t, label: p.label.clone(), reason })
            })
            .collect();
        Ok(checked.into_iter().flatten().collect())
    }

    /// The one check of a dataset a command reads as its source (`report`, `features`): every
    /// part against its recorded digest (what `verify` and `merge` check, with the same
    /// reasons). A damaged part refuses the source ([`SweepError::Damaged`], naming each part
    /// and why) unless `skip_damaged`; then the damaged parts are returned, for the caller to
    /// leave out and to say so in its output.
    pub fn check_source(&self, skip_damaged: bool, flag: &str) -> Result<Vec<Damage>, SweepError> {
        // A folder or file of the dataset that is a link may lead out of it: refused by name.
        self.refuse_links()?;
        // The merge record is no input of these commands, but a record changed on disk means
        // the dataset was: refused, with or without the flag (merge writes it again).
        if let Err(e) = self.read_manifest() {
            let why = match e {
                SweepError::Data { message, .. } => message,
                other => other.to_string(),
            };
            return Err(SweepError::Damaged {
                dir: self.root.clone(),
                parts: vec![(self.manifest_path(), why)],
                advice: ", or `gearsim merge` writes the record again from the data".into(),
            });
        }
        let damaged = self.check_parts(&|_| true)?;
        if !damaged.is_empty() && !skip_damaged {
            return Err(SweepError::Damaged {
                dir: self.root.clone(),
                parts: damaged.iter().map(|d| (d.path.clone(), d.reason.clone())).collect(),
                advice: format!(
                    ", or pass {flag} to leave the cases of the damaged parts out (the output then says which)"
                ),
            });
        }
        Ok(damaged)
    }

    /// Moves a damaged part out of its table into `_damaged/` and forgets its manifest entry:
    /// its cases are then missing and run again.
    ///
    /// Nothing is moved through a symbolic link: `_damaged/`, its table folder and the part's
    /// own folder must be real folders of the dataset, and the destination must not exist.
    pub fn quarantine(&self, d: &Damage) -> Result<PathBuf, SweepError> {
        let dir = self.damaged_dir().join(d.table.name());
        crate::safe_io::ensure_dir(&self.damaged_dir())?;
        crate::safe_io::ensure_dir(&dir)?;
        if let Some(parent) = d.path.parent() {
            crate::safe_io::refuse_link(parent)?;
        }
        let name = d.path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
        let to = dir.join(format!("{name}.{}", (now_unix() * 1e3) as u64));
        if fs::symlink_metadata(&to).is_ok() {
            return Err(SweepError::data(&to, "already exists: not replaced"));
        }
        fs::rename(&d.path, &to).map_err(|e| SweepError::io(&d.path, e))?;
        self.forget_parts(&d.label, &[self.rel(&d.path)])?;
        Ok(to)
    }

    /// The index of every cases part not in `skip`, checking each part's spec hash.
    pub fn index(&self, spec_hash: &str, skip: &[PathBuf]) -> Result<DatasetIndex, SweepError> {
        let mut index = DatasetIndex::default();
        for p in self.parts(Table::Cases)? {
            if skip.contains(&p.path) {
                continue;
            }
            let (rows, hash) = read_index(&p.path)?;
            if hash.as_deref() != Some(spec_hash) {
                return Err(SweepError::PartOfAnotherSpec {
                    path: p.path,
                    found: hash,
                    expected: spec_hash.to_string(),
                });
            }
            let k = index.parts.len();
            index.parts.push(p.path.clone());
            for r in rows {
                let status =
                    r.status.ok_or_else(|| SweepError::data(&p.path, "no status column"))?;
                match index.cases.entry(r.index) {
                    std::collections::hash_map::Entry::Occupied(_) => {
                        index.duplicates.push((r.index, k))
                    }
                    std::collections::hash_map::Entry::Vacant(v) => {
                        v.insert(IndexEntry { id: r.id, status, part: k });
                    }
                }
            }
        }
        Ok(index)
    }

    /// The index of every waveform part not in `skip`.
    pub fn wave_index(&self, spec_hash: &str, skip: &[PathBuf]) -> Result<WaveIndex, SweepError> {
        let mut index = WaveIndex::default();
        for p in self.parts(Table::Waveforms)? {
            if skip.contains(&p.path) {
                continue;
            }
            let (rows, hash) = read_index(&p.path)?;
            if hash.as_deref() != Some(spec_hash) {
                return Err(SweepError::PartOfAnotherSpec {
                    path: p.path,
                    found: hash,
                    expected: spec_hash.to_string(),
                });
            }
            let k = index.parts.len();
            index.parts.push(p.path.clone());
            // A windowed table holds one row per window: the consecutive rows of a case (a part
            // is sorted by case index, the windows of a case are written together) are one.
            let mut last = None;
            for r in rows {
                if last != Some(r.index) {
                    index.rows.entry(r.index).or_default().push(k);
                }
                last = Some(r.index);
            }
        }
        Ok(index)
    }

    /// Removes the rows of `indices` (sorted) from the parts of table `t` that hold them: each
    /// part is rewritten, recorded and published atomically, or forgotten and deleted when no
    /// row is left.
    pub fn drop_rows(
        &self,
        sweep: &Sweep,
        parts: &[PathBuf],
        indices: &[u64],
    ) -> Result<(), SweepError> {
        for path in parts {
            let label = path
                .file_name()
                .and_then(|n| parse_part_name(&n.to_string_lossy()))
                .map(|(l, _)| l)
                .ok_or_else(|| SweepError::data(path, "not a part file name"))?;
            match parts::filter_part(path, indices, sweep.run.row_group_cases)? {
                Some(w) => {
                    let t = if path.starts_with(self.table_dir(Table::Cases)) {
                        Table::Cases
                    } else {
                        Table::Waveforms
                    };
                    self.commit_parts(sweep, &label, vec![(t, w)])?;
                }
                None => {
                    self.forget_parts(&label, &[self.rel(path)])?;
                    fs::remove_file(path).map_err(|e| SweepError::io(path, e))?;
                }
            }
        }
        Ok(())
    }

    /// The manifest of writer `label`, if it exists.
    pub fn read_shard_manifest(&self, label: &str) -> Result<Option<ShardManifest>, SweepError> {
        let path = self.shard_manifest_path(label);
        if !path.exists() {
            return Ok(None);
        }
        read_json(&path).map(Some)
    }

    /// Writes the manifest of writer `label`.
    pub fn write_shard_manifest(&self, label: &str, m: &ShardManifest) -> Result<(), SweepError> {
        crate::safe_io::ensure_dir(&self.shards_dir())?;
        write_json(&self.shard_manifest_path(label), m)
    }

    /// `_manifest.json`, if it exists.
    pub fn read_manifest(&self) -> Result<Option<DatasetManifest>, SweepError> {
        let path = self.manifest_path();
        if !path.exists() {
            return Ok(None);
        }
        read_json(&path).map(Some)
    }

    /// Writes `_manifest.json` from the writer manifests, plus the merge report if given.
    pub fn write_manifest(
        &self,
        sweep: &Sweep,
        merge: Option<MergeSection>,
    ) -> Result<(), SweepError> {
        let mut shards = std::collections::BTreeMap::new();
        let dir = self.shards_dir();
        for e in fs::read_dir(&dir).map_err(|e| SweepError::io(&dir, e))?.flatten() {
            let name = e.file_name().to_string_lossy().into_owned();
            if let Some(label) = name.strip_suffix(".json").filter(|_| !name.starts_with('.'))
                && let Ok(Some(m)) = self.read_shard_manifest(label)
            {
                shards.insert(m.shard.clone(), m);
            }
        }
        let doc = DatasetManifest {
            format: DATASET_FORMAT.into(),
            name: sweep.spec.name.clone(),
            spec_hash: sweep.hash.clone(),
            total_cases: sweep.plan.len(),
            gearsim_version: GEARSIM_VERSION.into(),
            model_version: sweep.spec.model_version.clone(),
            git_commit: GIT_COMMIT.into(),
            updated_unix: now_unix(),
            shards,
            merged: merge.is_some(),
            merge,
        };
        write_json(&self.manifest_path(), &doc)
    }
}

/// Whether writer `label` is the compacted generation.
pub fn is_merged(label: &str) -> bool {
    label == MERGED_LABEL
}

/// The member every JSON file of a dataset ends with: the SHA-256 of the file's own bytes with
/// this value written as zeros. The parts' digests in the manifests cover the data; this covers
/// the manifests themselves, so a changed byte in a field nothing else checks (a timing, a
/// version, a path of a run) is found too. Inside the file, not beside it, so a file and its
/// digest are replaced by one rename.
pub const SEAL_KEY: &str = "file_sha256";

/// `text`, a pretty-printed JSON object, with its [`SEAL_KEY`] member appended.
pub fn seal(text: &str) -> String {
    let open = text.trim_end().strip_suffix('}').expect("a JSON object").trim_end();
    let comma = if open.ends_with('{') { "" } else { "," };
    let zeros = "0".repeat(64);
    let sealed = format!("{open}{comma}\n  \"{SEAL_KEY}\": \"{zeros}\"\n}}\n");
    let digest = crate::hash::sha256_hex(sealed.as_bytes());
    let at = sealed.rfind(&zeros).expect("the seal just written");
    format!("{}{digest}{}", &sealed[..at], &sealed[at + zeros.len()..])
}

/// The JSON object in `bytes` (read from `path`) with its seal checked and removed. A file
/// without a seal (written before datasets sealed their manifests) is taken as it is; a seal that
/// is not 64 hex digits or does not match is damage, named like a damaged part's.
pub fn unseal(path: &Path, bytes: &[u8]) -> Result<serde_json::Value, SweepError> {
    let mut v: serde_json::Value = serde_json::from_slice(bytes)
        .map_err(|e| SweepError::data(path, format!("not a valid gearsim file: {e}")))?;
    let Some(recorded) = v.as_object_mut().and_then(|o| o.remove(SEAL_KEY)) else {
        return Ok(v);
    };
    let recorded = recorded.as_str().unwrap_or_default().to_string();
    let quoted = format!("\"{recorded}\"");
    let at = (recorded.len() == 64 && recorded.bytes().all(|b| b.is_ascii_hexdigit()))
        .then(|| bytes.windows(quoted.len()).rposition(|w| w == quoted.as_bytes()))
        .flatten();
    let actual = at.map(|at| {
        let mut zeroed = bytes.to_vec();
        zeroed[at + 1..at + 65].fill(b'0');
        crate::hash::sha256_hex(&zeroed)
    });
    if actual.as_deref() != Some(recorded.as_str()) {
        return Err(SweepError::data(
            path,
            format!(
                "its bytes do not match the digest recorded when it was written (`{SEAL_KEY}` \
                 {}, the file digests to {})",
                short(&recorded),
                actual.as_deref().map_or("nothing: the seal is not a SHA-256".into(), short)
            ),
        ));
    }
    Ok(v)
}

/// Reads a sealed JSON file ([`unseal`]) into `T`; a file that does not parse is named with
/// the reason.
pub fn read_json<T: serde::de::DeserializeOwned>(path: &Path) -> Result<T, SweepError> {
    let bytes = crate::safe_io::read_regular(path)?;
    serde_json::from_value(unseal(path, &bytes)?)
        .map_err(|e| SweepError::data(path, format!("not a valid gearsim file: {e}")))
}

/// Writes `v` as pretty JSON with its seal ([`seal`]), atomically.
pub fn write_json<T: serde::Serialize>(path: &Path, v: &T) -> Result<(), SweepError> {
    write_atomic(path, seal(&serde_json::to_string_pretty(v).expect("json")).as_bytes())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(Debug, PartialEq, serde::Serialize, serde::Deserialize)]
    #[serde(deny_unknown_fields)]
    struct Doc {
        name: String,
        wall_s: f64,
        rows: Vec<u64>,
    }

    fn doc() -> Doc {
        Doc { name: "a sweep".into(), wall_s: 12.5, rows: vec![3, 1, 4] }
    }

    #[test]
    fn a_sealed_file_reads_back_and_an_unsealed_one_is_taken_as_it_is() {
        let text = serde_json::to_string_pretty(&doc()).unwrap();
        let sealed = seal(&text);
        assert!(sealed.ends_with("\"\n}\n") && sealed.contains(SEAL_KEY), "{sealed}");
        let p = Path::new("x.json");
        let back: Doc = serde_json::from_value(unseal(p, sealed.as_bytes()).unwrap()).unwrap();
        assert_eq!(back, doc());
        let old: Doc = serde_json::from_value(unseal(p, text.as_bytes()).unwrap()).unwrap();
        assert_eq!(old, doc());
        assert_eq!(seal("{}"), seal("{\n}"), "an empty object takes the seal alone");
        assert!(unseal(p, seal("{}").as_bytes()).unwrap().as_object().unwrap().is_empty());
    }

    /// Every byte of a sealed file, each flipped by several masks: the typed read refuses every
    /// one (a flip in the seal's key leaves an unknown field, which the manifests deny).
    #[test]
    fn every_single_byte_flip_of_a_sealed_file_is_refused() {
        let sealed = seal(&serde_json::to_string_pretty(&doc()).unwrap()).into_bytes();
        let p = Path::new("x.json");
        let mut damage_named = 0;
        for at in 0..sealed.len() {
            for mask in [0x01u8, 0x20, 0x29, 0x80] {
                let mut b = sealed.clone();
                b[at] ^= mask;
                let read = unseal(p, &b).and_then(|v| {
                    serde_json::from_value::<Doc>(v)
                        .map_err(|e| SweepError::data(p, format!("not a valid gearsim file: {e}")))
                });
                let e = read.expect_err(&format!("byte {at} ^ {mask:#04x} passed")).to_string();
                damage_named += usize::from(e.contains("recorded when it was written"));
            }
        }
        // Most flips keep the JSON valid and are found by the digest alone.
        assert!(damage_named > sealed.len(), "{damage_named} of {}", 4 * sealed.len());
    }
}
