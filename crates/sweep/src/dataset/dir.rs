//! [`DatasetDir`]: the one owner of a dataset directory's layout. Every path of a dataset is
//! spelled here; the runner, `merge` and `verify` ask it for paths, for the index of finished
//! cases, to recover journals into parts, and to read and write the manifests.

use std::collections::HashMap;
use std::fs;
use std::path::{Path, PathBuf};

use arrow_array::cast::AsArray;
use arrow_array::types::UInt64Type;
use arrow_array::{BooleanArray, RecordBatch};
use parquet::file::metadata::KeyValue;

use super::journal::{JournalRecord, read_journal};
use super::manifest::{
    DATASET_FORMAT, DatasetManifest, MergeSection, ShardManifest, SpecFile, now_unix,
};
use super::parts::{
    self, list_files, parse_journal_name, parse_part_name, part_name, read_index, write_atomic,
};
use super::schema::Layout;
use super::{GEARSIM_VERSION, GIT_COMMIT, Status};
use crate::error::SweepError;
use crate::spec::Sweep;

/// A table of the dataset: a directory of part files.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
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

/// A dataset directory.
#[derive(Debug, Clone)]
pub struct DatasetDir {
    root: PathBuf,
}

/// Entries a dataset directory may hold before its `_spec.json` exists (another writer may be
/// creating it): anything else means the directory is not ours.
const OWN_ENTRIES: [&str; 4] = ["cases", "waveforms", "_shards", "_manifest.json"];

impl DatasetDir {
    /// The dataset at `root`.
    pub fn new(root: impl Into<PathBuf>) -> Self {
        DatasetDir { root: root.into() }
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

    /// A table's directory.
    pub fn table_dir(&self, t: Table) -> PathBuf {
        self.root.join(t.name())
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
        path.strip_prefix(&self.root).unwrap_or(path).display().to_string()
    }

    /// The part files of table `t`, sorted by name.
    pub fn parts(&self, t: Table) -> Result<Vec<PartFile>, SweepError> {
        Ok(list_files(&self.table_dir(t), parse_part_name)?
            .into_iter()
            .map(|(path, label, seq)| PartFile { path, label, seq })
            .collect())
    }

    /// The journals in `cases/`: (path, label, seq).
    pub fn journals(&self) -> Result<Vec<PartFile>, SweepError> {
        Ok(list_files(&self.table_dir(Table::Cases), parse_journal_name)?
            .into_iter()
            .map(|(path, label, seq)| PartFile { path, label, seq })
            .collect())
    }

    /// The next free sequence number of writer `label`: above every part (in both tables) and
    /// journal it has, so a new part never takes the name of an old one.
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
        Ok(seq)
    }

    /// Prepares the directory for `sweep`: refuses a directory of another spec or one that is
    /// not a dataset, creates the layout and writes `_spec.json`.
    pub fn prepare(&self, sweep: &Sweep) -> Result<(), SweepError> {
        let spec_path = self.spec_path();
        if spec_path.exists() {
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
        } else if self.root.exists() {
            let rd = fs::read_dir(&self.root).map_err(|e| SweepError::io(&self.root, e))?;
            for e in rd.flatten() {
                let name = e.file_name().to_string_lossy().into_owned();
                if !OWN_ENTRIES.contains(&name.as_str()) {
                    return Err(SweepError::NotADataset { dir: self.root.clone(), entry: name });
                }
            }
        }
        let mut dirs = vec![self.table_dir(Table::Cases), self.shards_dir()];
        if sweep.spec.waveforms.is_some() {
            dirs.push(self.table_dir(Table::Waveforms));
        }
        for d in dirs {
            fs::create_dir_all(&d).map_err(|e| SweepError::io(&d, e))?;
        }
        if !spec_path.exists() {
            let doc = SpecFile {
                spec_hash: sweep.hash.clone(),
                spec: sweep.spec.clone(),
                total_cases: sweep.plan.len(),
                gearsim_version: GEARSIM_VERSION.into(),
                git_commit: GIT_COMMIT.into(),
            };
            write_json(&spec_path, &doc)?;
        }
        Ok(())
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

    /// Deletes temporary part files of `label` (all labels: `None`) and turns its journals into
    /// parts; returns the rows recovered.
    pub fn recover(
        &self,
        layout: &Layout,
        label: Option<&str>,
        row_group: usize,
    ) -> Result<usize, SweepError> {
        for t in Table::ALL {
            let Ok(rd) = fs::read_dir(self.table_dir(t)) else { continue };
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
        let mut recovered = 0;
        for j in self.journals()? {
            if label.is_none_or(|l| l == j.label) {
                recovered += self.recover_journal(layout, &j, row_group)?;
            }
        }
        Ok(recovered)
    }

    fn recover_journal(
        &self,
        layout: &Layout,
        j: &PartFile,
        row_group: usize,
    ) -> Result<usize, SweepError> {
        let shard = j.label.replace("of", "/");
        let mut cases = Vec::new();
        let mut waves = Vec::new();
        for rec in read_journal(&j.path)? {
            match rec {
                JournalRecord::Case(r) => cases.push(r),
                JournalRecord::Wave(w) => waves.push(w),
            }
        }
        // Keep only the waveforms of cases whose row made it into the journal.
        let done: std::collections::HashSet<u64> = cases.iter().map(|r| r.index).collect();
        waves.retain(|w| done.contains(&w.index));
        let mut recovered = 0;
        if !cases.is_empty() {
            // Names are never reused (`next_seq`), so an existing part of this name was written
            // from this very journal before the run died: keep it.
            let wpath = self.part_path(Table::Waveforms, &j.label, j.seq);
            if layout.waves.is_some() && !waves.is_empty() && !wpath.exists() {
                let d = self.table_dir(Table::Waveforms);
                fs::create_dir_all(&d).map_err(|e| SweepError::io(&d, e))?;
                parts::write_wave_part(&wpath, layout, &mut waves, &shard, row_group)?;
            }
            let cpath = self.part_path(Table::Cases, &j.label, j.seq);
            if !cpath.exists() {
                recovered = cases.len();
                parts::write_case_part(&cpath, layout, &mut cases, &shard, row_group)?;
            }
        }
        fs::remove_file(&j.path).map_err(|e| SweepError::io(&j.path, e))?;
        Ok(recovered)
    }

    /// Reads the index of every cases part, checking each part's spec hash.
    pub fn index(&self, spec_hash: &str) -> Result<DatasetIndex, SweepError> {
        let mut index = DatasetIndex::default();
        for p in self.parts(Table::Cases)? {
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

    /// Removes the rows of `indices` (sorted) from the parts that hold them, rewriting each part
    /// atomically (deleting it when no row is left).
    pub fn drop_rows(
        &self,
        parts: &[PathBuf],
        indices: &[u64],
        row_group: usize,
    ) -> Result<(), SweepError> {
        for path in parts {
            let b = parts::open_part(path)?;
            let kv = parts::part_kv(&b);
            let schema = b.schema().clone();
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
            let kv: Vec<_> = kv.into_iter().map(|(k, v)| KeyValue::new(k, v)).collect();
            parts::write_part(path, schema, &keep, kv, row_group)?;
        }
        Ok(())
    }

    /// The manifest of shard `label`, if it exists and parses.
    pub fn read_shard_manifest(&self, label: &str) -> Result<Option<ShardManifest>, SweepError> {
        let path = self.shard_manifest_path(label);
        if !path.exists() {
            return Ok(None);
        }
        read_json(&path).map(Some)
    }

    /// Writes the manifest of shard `label`.
    pub fn write_shard_manifest(&self, label: &str, m: &ShardManifest) -> Result<(), SweepError> {
        write_json(&self.shard_manifest_path(label), m)
    }

    /// `_manifest.json`, if it exists and parses.
    pub fn read_manifest(&self) -> Result<Option<DatasetManifest>, SweepError> {
        let path = self.manifest_path();
        if !path.exists() {
            return Ok(None);
        }
        read_json(&path).map(Some)
    }

    /// Writes `_manifest.json` from the shard manifests, plus the merge report if given.
    pub fn write_manifest(
        &self,
        sweep: &Sweep,
        merge: Option<MergeSection>,
    ) -> Result<(), SweepError> {
        let mut shards = std::collections::BTreeMap::new();
        let dir = self.shards_dir();
        for e in fs::read_dir(&dir).map_err(|e| SweepError::io(&dir, e))?.flatten() {
            let p = e.path();
            let name = e.file_name().to_string_lossy().into_owned();
            if !name.starts_with('.') && p.extension().is_some_and(|x| x == "json") {
                let m: ShardManifest = read_json(&p)?;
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

/// Reads a JSON file into `T`; a file that does not parse is named with the reason.
pub fn read_json<T: serde::de::DeserializeOwned>(path: &Path) -> Result<T, SweepError> {
    let text = fs::read_to_string(path).map_err(|e| SweepError::io(path, e))?;
    serde_json::from_str(&text)
        .map_err(|e| SweepError::data(path, format!("not a valid gearsim file: {e}")))
}

/// Writes `v` as pretty JSON, atomically.
pub fn write_json<T: serde::Serialize>(path: &Path, v: &T) -> Result<(), SweepError> {
    write_atomic(path, serde_json::to_string_pretty(v).expect("json").as_bytes())
}
