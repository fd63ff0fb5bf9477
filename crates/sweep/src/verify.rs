//! `gearsim verify DIR`: checks a dataset without changing it: the spec and manifests parse,
//! every part matches the digest recorded when it was written, every journal record checks,
//! every case is present exactly once, waveform rows follow their cases, and no compaction is
//! left half done. It takes no lock and writes nothing, so it may run beside a sweep (whose
//! shard is then reported as running).

use std::path::{Path, PathBuf};

use crate::dataset::{DatasetDir, read_journal};
use crate::error::SweepError;
use crate::merge::{MergeReport, census};

/// A journal as verify found it.
#[derive(Debug, Clone)]
pub struct JournalState {
    /// The journal.
    pub path: PathBuf,
    /// Records that check.
    pub records: usize,
    /// Bytes that fail their check.
    pub damaged_bytes: usize,
    /// A record cut short at the end.
    pub torn: bool,
    /// Its shard is running.
    pub live: bool,
}

/// What `verify` found.
#[derive(Debug, Clone, Default)]
pub struct VerifyReport {
    /// The census: present, missing, duplicates, damaged parts, waveforms, status counts.
    pub census: MergeReport,
    /// Journals of running or killed runs.
    pub journals: Vec<JournalState>,
    /// A compaction left half done: its state.
    pub pending_compaction: Option<String>,
    /// Manifests that do not parse.
    pub bad_manifests: Vec<String>,
}

impl VerifyReport {
    /// Intact: no damaged part, journal record or manifest, no duplicate or foreign row,
    /// waveforms consistent, no compaction pending.
    pub fn intact(&self) -> bool {
        let c = &self.census;
        c.damaged.is_empty()
            && c.duplicates.is_empty()
            && c.unexpected.is_empty()
            && c.waveforms.clean()
            && self.journals.iter().all(|j| j.damaged_bytes == 0)
            && self.pending_compaction.is_none()
            && self.bad_manifests.is_empty()
    }

    /// Intact, every case present, nothing running, no journal left to recover.
    pub fn complete(&self) -> bool {
        self.intact()
            && self.census.missing.is_empty()
            && self.census.running.is_empty()
            && self.journals.is_empty()
    }
}

/// Checks the dataset in `dir` without writing anything.
pub fn verify(dir: &Path) -> Result<VerifyReport, SweepError> {
    let dir = DatasetDir::new(dir);
    let sweep = dir.load_sweep()?;
    let mut r = VerifyReport::default();
    r.census.total = sweep.plan.len();
    if dir.compaction_path().exists() {
        let intent: Result<crate::dataset::manifest::CompactionIntent, _> =
            crate::dataset::dir::read_json(&dir.compaction_path());
        r.pending_compaction = Some(match intent {
            Ok(i) => format!("{:?}", i.state).to_lowercase(),
            Err(e) => format!("unreadable ({e})"),
        });
    }
    let running: Vec<(String, String)> = dir
        .live_locks()
        .into_iter()
        .filter(|(l, _)| l != "merge")
        .map(|(l, h)| (l, h.to_string()))
        .collect();
    let live = |l: &str| running.iter().any(|(r, _)| r == l);
    for j in dir.journals()? {
        let read = read_journal(&j.path)?;
        r.journals.push(JournalState {
            path: j.path.clone(),
            records: read.records.len(),
            damaged_bytes: read.damaged.iter().map(|d| d.len()).sum(),
            torn: read.torn.is_some(),
            live: live(&j.label),
        });
    }
    if let Ok(rd) = std::fs::read_dir(dir.shards_dir()) {
        for e in rd.flatten() {
            let name = e.file_name().to_string_lossy().into_owned();
            if let Some(label) = name.strip_suffix(".json").filter(|_| !name.starts_with('.'))
                && let Err(err) = dir.read_shard_manifest(label)
            {
                r.bad_manifests.push(err.to_string());
            }
        }
    }
    let damaged = dir.check_parts(&|l| !live(l))?;
    let skip: Vec<PathBuf> = damaged.iter().map(|d| d.path.clone()).collect();
    r.census.damaged = damaged.into_iter().map(|d| (d.path, d.reason)).collect();
    r.census.running = running;
    census(&dir, &sweep, &skip, &mut r.census)?;
    Ok(r)
}
