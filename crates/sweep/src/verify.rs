//! `gearsim verify DIR`: checks a dataset without changing it: the spec and manifests parse,
//! every part matches the digest recorded when it was written, every journal record checks,
//! every case is present exactly once, waveform rows follow their cases, and no compaction is
//! left half done. It takes no lock and writes nothing, so it may run beside a sweep (whose
//! shard is then reported as running).
//!
//! Every manifest is checked against the spec and the data ([`check_manifests`]): each shard
//! manifest's `shard`, `spec_hash` and (when the run that wrote it ended) `case_id_digest`,
//! `rows` and `status_counts` against the parts it records; `_manifest.json`'s `format`,
//! `spec_hash`, `total_cases` and, when nothing changed since the merge that wrote it, its
//! `values_digest`, `waveforms_digest`, `case_id_digest` and counts against the data. Each
//! problem names the file and the field.

use std::path::{Path, PathBuf};

use std::collections::BTreeMap;

use crate::dataset::dir::shard_of_label;
use crate::dataset::manifest::{DATASET_FORMAT, ShardManifest};
use crate::dataset::{DatasetDir, Layout, Status, read_index, read_journal};
use crate::error::SweepError;
use crate::hash::short;
use crate::merge::{MergeReport, census};
use crate::spec::Sweep;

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
    /// Manifests that do not parse or do not match the spec or the data: file, field, values.
    pub bad_manifests: Vec<String>,
    /// What the checks could not check, and why (a merge record older than the data).
    pub notes: Vec<String>,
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
    // What every command refuses: a file or folder of the dataset that is a link.
    dir.refuse_links()?;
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
    let damaged = dir.check_parts(&|l| !live(l))?;
    let skip: Vec<PathBuf> = damaged.iter().map(|d| d.path.clone()).collect();
    r.census.damaged = damaged.into_iter().map(|d| (d.path, d.reason)).collect();
    r.census.running = running;
    census(&dir, &sweep, &skip, &mut r.census)?;
    let running: Vec<String> = r.census.running.iter().map(|(l, _)| l.clone()).collect();
    check_manifests(&dir, &sweep, &skip, &|l| running.iter().any(|r| r == l), &mut r)?;
    Ok(r)
}

/// The shard manifests in `_shards/`, by label: parsed, or why not.
fn shard_manifests(dir: &DatasetDir) -> Vec<(String, Result<ShardManifest, SweepError>)> {
    let mut out = Vec::new();
    if let Ok(rd) = std::fs::read_dir(dir.shards_dir()) {
        for e in rd.flatten() {
            let name = e.file_name().to_string_lossy().into_owned();
            if let Some(label) = name.strip_suffix(".json").filter(|_| !name.starts_with('.')) {
                let m = dir.read_shard_manifest(label).and_then(|m| {
                    m.ok_or_else(|| SweepError::data(dir.shard_manifest_path(label), "vanished"))
                });
                out.push((label.to_string(), m));
            }
        }
    }
    out.sort_by(|a, b| a.0.cmp(&b.0));
    out
}

/// Checks every manifest against the spec and the data (the census in `r`, parts in `skip`
/// already found damaged), adding each problem to `r.bad_manifests`.
pub fn check_manifests(
    dir: &DatasetDir,
    sweep: &Sweep,
    skip: &[PathBuf],
    live: &dyn Fn(&str) -> bool,
    r: &mut VerifyReport,
) -> Result<(), SweepError> {
    let shards = shard_manifests(dir);
    for (label, m) in &shards {
        match m {
            Err(e) => r.bad_manifests.push(e.to_string()),
            Ok(m) => check_shard(dir, sweep, label, m, skip, live(label), &mut r.bad_manifests),
        }
    }
    let path = dir.manifest_path();
    if std::fs::symlink_metadata(&path).is_err() {
        return Ok(()); // a dataset whose first run has not ended
    }
    let m = match dir.read_manifest() {
        Ok(Some(m)) => m,
        Ok(None) => return Ok(()),
        Err(e) => {
            r.bad_manifests.push(e.to_string());
            return Ok(());
        }
    };
    let p = path.display();
    let bad = &mut r.bad_manifests;
    if m.format != DATASET_FORMAT {
        bad.push(format!("{p}: field `format` is `{}`, not `{DATASET_FORMAT}`", m.format));
    }
    if m.spec_hash != sweep.hash {
        bad.push(format!(
            "{p}: field `spec_hash` is `{}`, not the dataset's spec hash {} (_spec.json)",
            m.spec_hash, sweep.hash
        ));
    }
    if m.total_cases != sweep.plan.len() {
        bad.push(format!(
            "{p}: field `total_cases` is {}, but the spec has {} cases",
            m.total_cases,
            sweep.plan.len()
        ));
    }
    for (k, s) in &m.shards {
        if s.spec_hash != sweep.hash {
            bad.push(format!(
                "{p}: field `shards.{k}.spec_hash` is `{}`, not the dataset's spec hash {}",
                s.spec_hash, sweep.hash
            ));
        }
    }
    if m.merged != m.merge.is_some() {
        bad.push(format!(
            "{p}: field `merged` is {} but the file {} a `merge` section",
            m.merged,
            if m.merge.is_some() { "has" } else { "has no" }
        ));
    }
    let Some(g) = &m.merge else { return Ok(()) };
    if g.total_cases != sweep.plan.len() {
        bad.push(format!(
            "{p}: field `merge.total_cases` is {}, but the spec has {} cases",
            g.total_cases,
            sweep.plan.len()
        ));
    }
    // The merge record describes the data as it was when `merge` wrote it, with the shard
    // manifests of then: any run since changed a shard manifest, and then the record is old,
    // not wrong. When they are the same, every part checks against the digest recorded in
    // them, so the data is the one merged and the record must match it.
    let now: BTreeMap<String, ShardManifest> = shards
        .iter()
        .filter_map(|(_, m)| m.as_ref().ok())
        .map(|m| (m.shard.clone(), m.clone()))
        .collect();
    if now != m.shards {
        r.notes.push(format!(
            "{p}: its merge record predates the last change to the dataset (a run since the \
             merge): its digests were not compared with the data; `gearsim merge` records them \
             again"
        ));
        return Ok(());
    }
    if !r.census.damaged.is_empty() || !r.census.running.is_empty() {
        return Ok(()); // already damaged, or changing now: the digests say nothing more
    }
    let c = &r.census;
    if g.case_id_digest != c.case_id_digest {
        bad.push(format!(
            "{p}: field `merge.case_id_digest` is {}, but the case ids present digest to {}",
            short(&g.case_id_digest),
            short(&c.case_id_digest)
        ));
    }
    if g.cases_present != c.present || g.missing_count != c.missing.len() as u64 {
        bad.push(format!(
            "{p}: fields `merge.cases_present` and `merge.missing_count` are {} and {}, but {} \
             cases are present and {} missing",
            g.cases_present,
            g.missing_count,
            c.present,
            c.missing.len()
        ));
    }
    let counts: BTreeMap<String, u64> =
        c.status_counts.iter().map(|(k, v)| (k.to_string(), *v)).collect();
    if g.status_counts != counts {
        bad.push(format!(
            "{p}: field `merge.status_counts` is {:?}, but the rows present count {:?}",
            g.status_counts, counts
        ));
    }
    if g.values_digest.is_some() || g.waveforms_digest.is_some() {
        let mut now = MergeReport::default();
        crate::merge::digest(dir, &Layout::new(sweep), skip, &mut now)?;
        for (field, recorded, found) in [
            ("values_digest", &g.values_digest, &now.values_digest),
            ("waveforms_digest", &g.waveforms_digest, &now.waveforms_digest),
        ] {
            if let Some(v) = recorded
                && Some(v) != found.as_ref()
            {
                bad.push(format!(
                    "{p}: field `merge.{field}` is {}, but the data digests to {}: the \
                     manifest or the data changed after the merge",
                    short(v),
                    found.as_deref().map_or_else(|| "nothing".into(), short)
                ));
            }
        }
    }
    Ok(())
}

/// Checks the shard manifest `m` of writer `label` against the spec and, when the run that
/// wrote it ended (a non-empty `case_id_digest`) and it is not running, against its parts.
fn check_shard(
    dir: &DatasetDir,
    sweep: &Sweep,
    label: &str,
    m: &ShardManifest,
    skip: &[PathBuf],
    live: bool,
    bad: &mut Vec<String>,
) {
    let path = dir.shard_manifest_path(label);
    let p = path.display();
    if m.shard != shard_of_label(label) {
        bad.push(format!(
            "{p}: field `shard` is `{}`, but the file is the manifest of {}",
            m.shard,
            shard_of_label(label)
        ));
    }
    if m.spec_hash != sweep.hash {
        bad.push(format!(
            "{p}: field `spec_hash` is `{}`, not the dataset's spec hash {} (_spec.json)",
            m.spec_hash, sweep.hash
        ));
    }
    if live || m.case_id_digest.is_empty() {
        return; // running, or files recorded since its last run ended: no digest to check
    }
    let mut ids = Vec::new();
    let mut counts: BTreeMap<String, u64> = BTreeMap::new();
    for f in &m.files {
        let part = dir.resolve(&f.path);
        if skip.contains(&part) {
            return; // a damaged part, listed as such: its ids cannot be trusted
        }
        if std::fs::symlink_metadata(&part).is_err() {
            bad.push(format!(
                "{p}: field `files` records {} ({} rows), which does not exist",
                f.path, f.rows
            ));
            return;
        }
        match read_index(&part) {
            Ok((rows, _)) => {
                for r in rows {
                    *counts.entry(r.status.map_or("?", Status::as_str).into()).or_default() += 1;
                    ids.push(r.id);
                }
            }
            Err(e) => {
                bad.push(format!("{p}: its part {} cannot be read: {e}", f.path));
                return;
            }
        }
    }
    let digest = crate::dataset::case_id_digest(ids.iter().map(String::as_str));
    if digest != m.case_id_digest {
        bad.push(format!(
            "{p}: field `case_id_digest` is {}, but the case ids of its {} recorded parts digest \
             to {}",
            short(&m.case_id_digest),
            m.files.len(),
            short(&digest)
        ));
    }
    if m.rows != ids.len() as u64 {
        bad.push(format!(
            "{p}: field `rows` is {}, but its recorded parts hold {} rows",
            m.rows,
            ids.len()
        ));
    }
    if m.status_counts != counts {
        bad.push(format!(
            "{p}: field `status_counts` is {:?}, but its recorded parts count {:?}",
            m.status_counts, counts
        ));
    }
}
