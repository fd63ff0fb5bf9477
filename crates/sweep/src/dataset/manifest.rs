//! The JSON files of a dataset as typed serde structs (docs/dataset.md, "Manifests"):
//! `_spec.json` ([`SpecFile`]), `_shards/<I>of<N>.json` ([`ShardManifest`]) and
//! `_manifest.json` ([`DatasetManifest`] with its [`MergeSection`]).

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use crate::spec::Spec;

/// Format tag of `_manifest.json`.
pub const DATASET_FORMAT: &str = "gearsim-dataset/2";

/// `_spec.json`: the canonical spec of the dataset.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SpecFile {
    /// The spec hash.
    pub spec_hash: String,
    /// The canonical spec.
    pub spec: Spec,
    /// Cases of the spec.
    pub total_cases: u64,
    /// gearsim version that created the dataset.
    pub gearsim_version: String,
    /// Its git commit.
    pub git_commit: String,
}

/// A part file as a manifest lists it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PartEntry {
    /// Path relative to the dataset directory (`cases/part-0of1-00000.parquet`).
    pub path: String,
    /// Rows.
    pub rows: u64,
    /// Size in bytes.
    pub bytes: u64,
    /// SHA-256 of the file's bytes, recorded before the part became visible; `merge`,
    /// `--resume` and `verify` check it.
    pub sha256: String,
}

/// One run of a shard.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RunRecord {
    /// Start, seconds since 1970.
    pub started_unix: f64,
    /// End, seconds since 1970.
    pub finished_unix: f64,
    /// Wall time, s.
    pub wall_s: f64,
    /// Worker threads.
    pub threads: usize,
    /// Cases run.
    pub cases_run: u64,
    /// Cases already present (resume).
    pub cases_skipped: u64,
    /// Throughput.
    pub cases_per_s: f64,
    /// Time the writer was busy, s.
    pub writer_s: f64,
    /// `writer_s / wall_s`.
    pub writer_share: f64,
    /// Statuses of the cases run.
    pub status_counts: BTreeMap<String, u64>,
    /// Stopped before all cases ran.
    pub interrupted: bool,
    /// Peak resident set size of the process, bytes (Linux).
    pub peak_rss_bytes: Option<u64>,
    /// gearsim version.
    pub gearsim_version: String,
    /// Git commit.
    pub git_commit: String,
    /// Parts of the source dataset this run left out because they failed their check
    /// (`gearsim features --skip-damaged`): their cases are not in this dataset.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub skipped_damaged: Vec<DamagedPart>,
}

/// `_shards/<I>of<N>.json`: what one shard holds, rewritten by every run of it
/// (`_shards/merged.json` for the parts of `gearsim merge --compact`). `files` and
/// `waveform_files` are updated each time a part is written, before it becomes visible.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ShardManifest {
    /// `I/N`.
    pub shard: String,
    /// The spec hash.
    pub spec_hash: String,
    /// Cases of the shard.
    pub selected_cases: u64,
    /// Rows present.
    pub rows: u64,
    /// Every case of the shard present.
    pub complete: bool,
    /// Statuses of the rows present.
    pub status_counts: BTreeMap<String, u64>,
    /// SHA-256 over the shard's sorted case ids, one per line.
    pub case_id_digest: String,
    /// Cases parts.
    pub files: Vec<PartEntry>,
    /// Waveform parts.
    pub waveform_files: Vec<PartEntry>,
    /// gearsim version of the last run.
    pub gearsim_version: String,
    /// Model version in the case ids.
    pub model_version: String,
    /// Git commit of the last run.
    pub git_commit: String,
    /// Every run, oldest first.
    pub runs: Vec<RunRecord>,
}

impl ShardManifest {
    /// The manifest of a writer that has recorded nothing yet.
    pub fn empty(shard: &str, spec_hash: &str, model_version: &str) -> Self {
        ShardManifest {
            shard: shard.to_string(),
            spec_hash: spec_hash.to_string(),
            selected_cases: 0,
            rows: 0,
            complete: false,
            status_counts: BTreeMap::new(),
            case_id_digest: String::new(),
            files: Vec::new(),
            waveform_files: Vec::new(),
            gearsim_version: super::GEARSIM_VERSION.into(),
            model_version: model_version.to_string(),
            git_commit: super::GIT_COMMIT.into(),
            runs: Vec::new(),
        }
    }

    /// The recorded entry of part `path` (relative), in either table.
    pub fn entry(&self, path: &str) -> Option<&PartEntry> {
        self.files.iter().chain(&self.waveform_files).find(|e| e.path == path)
    }
}

/// A part that failed its check.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DamagedPart {
    /// Path relative to the dataset directory.
    pub path: String,
    /// What is wrong.
    pub reason: String,
}

/// How the waveforms table agrees with the cases table.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WaveformCheck {
    /// Waveform rows of a case that is missing or not ok.
    pub orphans: u64,
    /// Ok cases without a waveform row.
    pub missing: u64,
    /// Cases with more than one waveform row.
    pub duplicates: u64,
    /// The first few problems, in words.
    pub examples: Vec<String>,
}

impl WaveformCheck {
    /// No problem found.
    pub fn clean(&self) -> bool {
        self.orphans == 0 && self.missing == 0 && self.duplicates == 0
    }
}

/// A case present more than once.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Duplicate {
    /// Case index.
    pub case_index: u64,
    /// The parts holding it.
    pub files: Vec<String>,
}

/// A row whose id is not the spec's id for its index (or whose index is beyond the spec).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Unexpected {
    /// Case index.
    pub case_index: u64,
    /// Its case id.
    pub case_id: String,
}

/// The state of a compaction in `_compaction.json` (see `crate::compact`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum CompactState {
    /// New parts are being written into the staging directory: an interrupted compaction is
    /// rolled back (the staging directory deleted).
    Writing,
    /// Every new part is written and recorded: an interrupted compaction is rolled forward
    /// (the table directories switched, then the old generation deleted).
    Switching,
}

/// A part of one table, as a compaction records it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TablePart {
    /// `cases` or `waveforms`.
    pub table: String,
    /// The part; `path` is where it lives once the compaction is done.
    pub entry: PartEntry,
}

/// `_compaction.json`: the intent record of a compaction in progress.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CompactionIntent {
    /// Where it got to.
    pub state: CompactState,
    /// When it started, seconds since 1970.
    pub started_unix: f64,
    /// The parts it replaces.
    pub old: Vec<TablePart>,
    /// The parts it wrote (set when `state` is `switching`).
    pub new: Vec<TablePart>,
}

/// What `gearsim merge` found (the `merge` object of `_manifest.json`).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MergeSection {
    /// Every case present exactly once.
    pub complete: bool,
    /// Cases of the spec.
    pub total_cases: u64,
    /// Distinct cases present.
    pub cases_present: u64,
    /// Missing case indices (the first 10 000).
    pub missing: Vec<u64>,
    /// Number of missing cases.
    pub missing_count: u64,
    /// Duplicates (the first 10 000).
    pub duplicates: Vec<Duplicate>,
    /// Number of duplicate cases.
    pub duplicate_count: u64,
    /// Rows of another spec (the first 10 000).
    pub unexpected: Vec<Unexpected>,
    /// Statuses of the cases present.
    pub status_counts: BTreeMap<String, u64>,
    /// SHA-256 over all rows in case order, all columns but `wall_s`.
    pub values_digest: Option<String>,
    /// The same for the waveforms table.
    pub waveforms_digest: Option<String>,
    /// Waveform rows.
    pub waveform_rows: u64,
    /// Rows recovered from journals of interrupted runs.
    pub recovered_rows: u64,
    /// SHA-256 over the sorted case ids present.
    pub case_id_digest: String,
    /// Cases parts after the merge.
    pub files: Vec<String>,
    /// Waveform parts after the merge.
    pub waveform_files: Vec<String>,
    /// Parts that failed their check (left in place; `--resume` reruns their cases).
    pub damaged: Vec<DamagedPart>,
    /// Shards running during the merge (their journals were not touched).
    pub running: Vec<String>,
    /// The waveforms table against the cases table.
    pub waveforms: WaveformCheck,
    /// What `--compact` did (`compacted into 2 files`, `already compacted`, ...).
    pub compaction: Option<String>,
    /// What recovery and checks found, in words.
    pub notes: Vec<String>,
}

/// `_manifest.json`: the dataset as a whole, written last.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DatasetManifest {
    /// [`DATASET_FORMAT`].
    pub format: String,
    /// Sweep name.
    pub name: String,
    /// The spec hash.
    pub spec_hash: String,
    /// Cases of the spec.
    pub total_cases: u64,
    /// gearsim version.
    pub gearsim_version: String,
    /// Model version.
    pub model_version: String,
    /// Git commit.
    pub git_commit: String,
    /// When written, seconds since 1970.
    pub updated_unix: f64,
    /// The shard manifests, by shard.
    pub shards: BTreeMap<String, ShardManifest>,
    /// Whether `merge` wrote it (and `merge` is set).
    pub merged: bool,
    /// The merge report.
    pub merge: Option<MergeSection>,
}

/// Seconds since 1970.
pub fn now_unix() -> f64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0.0, |d| d.as_secs_f64())
}
