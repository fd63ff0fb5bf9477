//! The on-disk dataset: what a row is, the Parquet schemas, part files, the crash journal,
//! digests, typed manifests, and the one type that owns a dataset directory ([`DatasetDir`]).
//!
//! ```text
//! DIR/_spec.json                         canonical spec (what `merge` re-expands)
//! DIR/_manifest.json                     written last: shards, files, rows, digests
//! DIR/_shards/<I>of<N>.json              one shard's manifest (shards finish independently)
//! DIR/cases/part-<I>of<N>-<seq>.parquet  one row per case, sorted by case_index
//! DIR/cases/.journal-<I>of<N>-<seq>.bin  rows not yet in a part (append-only journal)
//! DIR/_README.md, DIR/.huggingface.yaml   dataset card, Hugging Face configs
//! DIR.waveforms/part-<I>of<N>-<seq>.parquet  optional, a sibling folder: one List<Float32>
//!                                        column per signal (or one row per window)
//! ```
//!
//! Only the cases are inside `DIR`, so every reader pointed at it reads exactly the cases.
//!
//! Every finished case is appended to the journal at once, so a run killed with SIGKILL loses
//! only the cases in flight; the journal becomes a part file when the part is full, at the end
//! of the run, or when the next run of the same shard starts. Part files are written under a
//! temporary name, fsynced and renamed, so a part file that exists is complete.
//!
//! Modules: [`schema`] (columns and Arrow batches), [`parts`] (part files: names, writing,
//! reading), [`journal`], [`digest`] (value digests), [`manifest`] (the JSON files), [`dir`]
//! (paths, preparation, recovery, the index of finished cases).

pub mod baseline;
pub mod card;
pub mod digest;
pub mod dir;
pub mod journal;
pub mod lock;
pub mod manifest;
pub mod parts;
pub mod schema;
pub mod views;

pub use digest::{ValueDigest, case_id_digest};
pub use dir::{DatasetDir, DatasetIndex, IndexEntry, Table};
pub use journal::{Journal, JournalRecord, read_journal};
pub use parts::{PartCursor, PartWriter, open_part, part_kv, read_index, write_atomic};
pub use schema::{LEAD_COLUMNS, Layout, Lead, VOLATILE_COLUMNS};

use crate::value::Value;

/// Version of the gearsim workspace that wrote a dataset.
pub const GEARSIM_VERSION: &str = env!("CARGO_PKG_VERSION");
/// Git commit the binary was built from.
pub const GIT_COMMIT: &str = env!("GEARSIM_GIT_COMMIT");

/// File key-value metadata keys.
pub mod keys {
    /// Canonical spec JSON.
    pub const SPEC: &str = "gearsim.spec";
    /// SHA-256 of the canonical spec JSON.
    pub const SPEC_HASH: &str = "gearsim.spec_hash";
    /// Resolved base config JSON.
    pub const BASE_CONFIG: &str = "gearsim.base_config";
    /// gearsim version.
    pub const VERSION: &str = "gearsim.version";
    /// Model version in the case ids.
    pub const MODEL_VERSION: &str = "gearsim.model_version";
    /// Git commit.
    pub const GIT_COMMIT: &str = "gearsim.git_commit";
    /// Shard (`I/N`, or `merged`).
    pub const SHARD: &str = "gearsim.shard";
    /// JSON object: feature column -> unit.
    pub const FEATURE_UNITS: &str = "gearsim.feature_units";
    /// JSON list of the axes (name, paths, type).
    pub const AXES: &str = "gearsim.axes";
    /// `cases` or `waveforms`.
    pub const TABLE: &str = "gearsim.table";
    /// JSON of the waveform settings (waveform files).
    pub const WAVEFORMS: &str = "gearsim.waveforms";
}

/// How a case ended, as stored in the `status` column.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
#[repr(u8)]
pub enum Status {
    /// Ran to the end; features are set.
    Ok = 0,
    /// An error other than divergence (including a panic).
    Failed = 1,
    /// The solver stopped on a non-finite or unphysical state.
    Diverged = 2,
    /// Over the per-case time limit.
    Timeout = 3,
    /// The motor stalled: the load is above its breakdown torque (`SimError::Stalled`).
    Stalled = 4,
}

impl Status {
    /// Every status, in code order.
    pub const ALL: [Status; 5] =
        [Status::Ok, Status::Failed, Status::Diverged, Status::Timeout, Status::Stalled];

    /// The stored string.
    pub fn as_str(self) -> &'static str {
        match self {
            Status::Ok => "ok",
            Status::Failed => "failed",
            Status::Diverged => "diverged",
            Status::Timeout => "timeout",
            Status::Stalled => "stalled",
        }
    }

    /// Parses a stored string.
    pub fn parse(s: &str) -> Option<Status> {
        Status::ALL.into_iter().find(|x| x.as_str() == s)
    }

    /// The status of code `c` (its `repr(u8)`), as the journal stores it.
    pub fn from_code(c: u8) -> Option<Status> {
        Status::ALL.into_iter().find(|x| *x as u8 == c)
    }
}

/// Where and when a case diverged (columns `diverged_t_s`, `diverged_step`, `diverged_at`).
#[derive(Debug, Clone, PartialEq)]
pub struct Divergence {
    /// Simulated time, s.
    pub time_s: f64,
    /// Solver step.
    pub step: u64,
    /// Which degree of freedom (`mesh1 pair 12 (Drive flank)`).
    pub location: String,
}

/// One row of the cases table.
#[derive(Debug, Clone, PartialEq)]
pub struct CaseRow {
    /// Case index.
    pub index: u64,
    /// Case id.
    pub id: String,
    /// Simulation id: the hash of the physical configuration only; cases that differ only in
    /// their sensor chain, features or noise seed share it (and one simulation).
    pub sim_id: String,
    /// Fault labels from the case's defects.
    pub labels: gearsim_core::model::faults::FaultLabels,
    /// Status.
    pub status: Status,
    /// Error message (not ok).
    pub error: Option<String>,
    /// Wall time of the case, s.
    pub wall_s: f64,
    /// Case seed.
    pub seed: u64,
    /// Repeat number.
    pub repeat: u32,
    /// Time, step and place of a divergence (`None` unless `diverged`).
    pub diverged: Option<Divergence>,
    /// Axis values (`None`: the base value).
    pub axes: Vec<Option<Value>>,
    /// Feature values in column order (`None`: not ok).
    pub features: Option<Vec<f64>>,
}

impl CaseRow {
    /// The row of case `params` before its outcome: status ok, no error, no features.
    pub fn of(
        params: crate::design::CaseParams,
        id: String,
        sim_id: String,
        labels: gearsim_core::model::faults::FaultLabels,
        wall_s: f64,
    ) -> CaseRow {
        CaseRow {
            index: params.index,
            id,
            sim_id,
            labels,
            status: Status::Ok,
            error: None,
            wall_s,
            seed: params.seed,
            repeat: params.repeat,
            diverged: None,
            axes: params.values,
            features: None,
        }
    }
}

impl CaseRow {
    /// The row of a planned case before its outcome: its ids, labels and parameters.
    pub fn of_plan(plan: crate::plan::CasePlan, wall_s: f64) -> CaseRow {
        CaseRow::of(plan.params, plan.id, plan.sim_id, plan.labels, wall_s)
    }
}

/// One row of the waveforms table.
#[derive(Debug, Clone, PartialEq)]
pub struct WaveRow {
    /// Case index.
    pub index: u64,
    /// Case id.
    pub id: String,
    /// One sample list per waveform signal.
    pub waves: Vec<Vec<f32>>,
}

/// Peak resident set size of this process in bytes (Linux), if known.
pub fn peak_rss_bytes() -> Option<u64> {
    let s = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = s.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kb: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb * 1024)
}
