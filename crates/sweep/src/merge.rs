//! `gearsim merge`: check that a dataset holds every case of its spec exactly once, with every
//! part intact and every waveform row beside its ok case; digest its values in canonical order;
//! optionally compact the parts ([`crate::compact`]); write the final manifest.
//!
//! It holds the merge lock. The journals of a shard whose lock is live are not touched (that
//! shard is running: the merge reports the dataset incomplete); damaged parts are named and left
//! in place for `--resume` to rerun; nothing is ever reported complete with a part that fails
//! its digest.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use rayon::prelude::*;

use crate::dataset::manifest::{DamagedPart, Duplicate, MergeSection, Unexpected, WaveformCheck};
use crate::dataset::{self, DatasetDir, Layout, Status, Table};
use crate::error::SweepError;
use crate::sorted::stream_sorted;
use crate::spec::Sweep;

/// Merge options.
#[derive(Debug, Clone)]
pub struct MergeOptions {
    /// Rewrite all parts into `part-merged-<seq>.parquet` files sorted by `case_index`.
    pub compact: bool,
    /// Rows per compacted file.
    pub rows_per_file: usize,
    /// Take over the merge lock even if its holder looks alive.
    pub break_lock: bool,
}

impl Default for MergeOptions {
    fn default() -> Self {
        Self { compact: false, rows_per_file: 1_000_000, break_lock: false }
    }
}

/// What `merge` found.
#[derive(Debug, Clone, Default)]
pub struct MergeReport {
    /// Cases of the spec.
    pub total: u64,
    /// Distinct cases present.
    pub present: u64,
    /// Case indices missing.
    pub missing: Vec<u64>,
    /// Case indices present more than once, with the files holding them.
    pub duplicates: Vec<(u64, Vec<PathBuf>)>,
    /// Rows whose case id is not the spec's id for their index.
    pub unexpected: Vec<(u64, String)>,
    /// Rows recovered from journals of interrupted runs.
    pub recovered: usize,
    /// Status counts.
    pub status_counts: BTreeMap<&'static str, u64>,
    /// Digest of the cases table's values in case order (all columns but `wall_s`).
    pub values_digest: Option<String>,
    /// Digest of the waveforms table.
    pub waveforms_digest: Option<String>,
    /// Waveform rows.
    pub waveform_rows: u64,
    /// SHA-256 over the sorted ids of the cases present.
    pub case_id_digest: String,
    /// Case files after the merge.
    pub files: Vec<PathBuf>,
    /// Whether the parts were compacted (or already were).
    pub compacted: bool,
    /// Parts that failed their check: (path, reason).
    pub damaged: Vec<(PathBuf, String)>,
    /// Shards running during the merge: (shard label, holder).
    pub running: Vec<(String, String)>,
    /// The waveforms table against the cases table.
    pub waveforms: WaveformCheck,
    /// What recovery, the lock and compaction did, in words.
    pub notes: Vec<String>,
}

impl MergeReport {
    /// Every case present exactly once, every part intact, the waveforms consistent, and no
    /// shard running.
    pub fn complete(&self) -> bool {
        self.missing.is_empty()
            && self.duplicates.is_empty()
            && self.unexpected.is_empty()
            && self.damaged.is_empty()
            && self.running.is_empty()
            && self.waveforms.clean()
    }
}

/// Which cases are present, missing, duplicated or of another spec (parts in `skip` left out);
/// then how the waveforms follow them.
pub(crate) fn census(
    dir: &DatasetDir,
    sweep: &Sweep,
    skip: &[PathBuf],
    r: &mut MergeReport,
) -> Result<(), SweepError> {
    let index = dir.index(&sweep.hash, skip)?;
    let mut dup: BTreeMap<u64, Vec<PathBuf>> = BTreeMap::new();
    for (i, k) in &index.duplicates {
        dup.entry(*i)
            .or_insert_with(|| vec![index.parts[index.cases[i].part].clone()])
            .push(index.parts[*k].clone());
    }
    r.duplicates = dup.into_iter().collect();
    // Streamed over the case list: memory does not grow with the number of cases of the spec.
    type Found = (Vec<u64>, Vec<(u64, String)>, BTreeMap<&'static str, u64>, u64);
    let (missing, unexpected, counts, present) = (0..sweep.plan.len())
        .into_par_iter()
        .try_fold(
            || (Vec::new(), Vec::new(), BTreeMap::new(), 0u64),
            |mut acc: Found, i| {
                let id = sweep
                    .case_plan(i)
                    .map_err(|e| SweepError::Case { index: i, message: e.to_string() })?
                    .id;
                match index.cases.get(&i) {
                    None => acc.0.push(i),
                    Some(e) if e.id != id => acc.1.push((i, e.id.clone())),
                    Some(e) => {
                        acc.3 += 1;
                        *acc.2.entry(e.status.as_str()).or_default() += 1;
                    }
                }
                Ok::<Found, SweepError>(acc)
            },
        )
        .try_reduce(
            || (Vec::new(), Vec::new(), BTreeMap::new(), 0u64),
            |mut a, b| {
                a.0.extend(b.0);
                a.1.extend(b.1);
                for (k, v) in b.2 {
                    *a.2.entry(k).or_default() += v;
                }
                a.3 += b.3;
                Ok(a)
            },
        )?;
    r.missing = missing;
    r.missing.sort_unstable();
    r.unexpected = unexpected;
    r.status_counts = counts;
    r.present = present;
    for (i, e) in &index.cases {
        if *i >= sweep.plan.len() {
            r.unexpected.push((*i, e.id.clone()));
        }
    }
    r.unexpected.sort();
    r.case_id_digest = dataset::case_id_digest(index.cases.values().map(|v| v.id.as_str()));
    if sweep.spec.waveforms.is_some() {
        r.waveforms = wave_census(dir, sweep, skip, &index)?;
    }
    Ok(())
}

/// Waveform rows of missing or not-ok cases (orphans), ok cases without one, and duplicates.
fn wave_census(
    dir: &DatasetDir,
    sweep: &Sweep,
    skip: &[PathBuf],
    index: &dataset::DatasetIndex,
) -> Result<WaveformCheck, SweepError> {
    let waves = dir.wave_index(&sweep.hash, skip)?;
    let mut c = WaveformCheck::default();
    let say = |c: &mut WaveformCheck, s: String| {
        if c.examples.len() < 20 {
            c.examples.push(s);
        }
    };
    let mut idx: Vec<&u64> = waves.rows.keys().collect();
    idx.sort_unstable();
    for i in idx {
        let n = waves.rows[i].len() as u64;
        match index.cases.get(i) {
            Some(e) if e.status == Status::Ok => {
                if n > 1 {
                    c.duplicates += 1;
                    say(&mut c, format!("case {i}: {n} waveform rows"));
                }
            }
            Some(e) => {
                c.orphans += n;
                say(&mut c, format!("case {i}: a waveform row but status {}", e.status.as_str()));
            }
            None => {
                c.orphans += n;
                say(&mut c, format!("case {i}: a waveform row but no case row"));
            }
        }
    }
    let mut lacking: Vec<u64> = index
        .cases
        .iter()
        .filter(|(i, e)| e.status == Status::Ok && !waves.rows.contains_key(i))
        .map(|(i, _)| *i)
        .collect();
    lacking.sort_unstable();
    c.missing = lacking.len() as u64;
    for i in lacking.iter().take(5) {
        say(&mut c, format!("case {i}: ok but no waveform row"));
    }
    Ok(c)
}

/// Checks, digests and optionally compacts the dataset in `dir`.
pub fn merge(dir: &Path, opts: &MergeOptions) -> Result<MergeReport, SweepError> {
    let dir = DatasetDir::new(dir);
    dir.refuse_links()?;
    let sweep = dir.load_sweep()?;
    let layout = Layout::new(&sweep);
    let (_lock, taken) = dir.lock("merge", "merge", opts.break_lock)?;
    let mut report = MergeReport { total: sweep.plan.len(), ..Default::default() };
    report.notes.extend(taken.note("merge"));
    report.notes.extend(crate::compact::resolve_pending(&dir, &sweep)?);
    // Shards that run now: their journals and parts are theirs, the dataset is incomplete.
    let running: Vec<(String, String)> = dir
        .live_locks()
        .into_iter()
        .filter(|(l, _)| l != "merge")
        .map(|(l, h)| (l, h.to_string()))
        .collect();
    let idle = |l: &str| !running.iter().any(|(r, _)| r == l);
    let rec = dir.recover(&sweep, &layout, &idle)?;
    report.recovered = rec.rows;
    report.notes.extend(rec.notes);
    let damaged = dir.check_parts(&idle)?;
    let skip: Vec<PathBuf> = damaged.iter().map(|d| d.path.clone()).collect();
    report.damaged = damaged.into_iter().map(|d| (d.path, d.reason)).collect();
    report.running = running;
    census(&dir, &sweep, &skip, &mut report)?;
    let clean =
        report.duplicates.is_empty() && report.unexpected.is_empty() && report.damaged.is_empty();
    if opts.compact && !(clean && report.running.is_empty() && report.waveforms.clean()) {
        return Err(SweepError::CompactRefused {
            dir: dir.root().to_path_buf(),
            duplicates: report.duplicates.len(),
            unexpected: report.unexpected.len(),
            damaged: report.damaged.len(),
            running: report.running.len(),
            waveform_problems: (report.waveforms.orphans
                + report.waveforms.missing
                + report.waveforms.duplicates) as usize,
        });
    }
    let mut compaction = None;
    if opts.compact {
        let c = crate::compact::compact(&dir, &sweep, &layout, opts.rows_per_file.max(1))?;
        report.values_digest = Some(c.values_digest);
        report.waveforms_digest = c.waveforms_digest;
        report.waveform_rows = c.waveform_rows;
        report.compacted = true;
        compaction = Some(c.note);
    } else if clean {
        digest(&dir, &layout, &skip, &mut report)?;
    }
    let mut doc = report.section(&dir);
    doc.compaction = compaction;
    report.files = dir.parts(Table::Cases)?.into_iter().map(|p| p.path).collect();
    doc.files = report.files.iter().map(|p| dir.rel(p)).collect();
    doc.waveform_files = dir.parts(Table::Waveforms)?.iter().map(|p| dir.rel(&p.path)).collect();
    dir.write_manifest(&sweep, Some(doc))?;
    crate::dataset::views::publish(&dir, &sweep, &skip, "merge")?;
    Ok(report)
}

/// The values and waveforms digests of the parts (those in `skip` left out).
pub(crate) fn digest(
    dir: &DatasetDir,
    layout: &Layout,
    skip: &[PathBuf],
    r: &mut MergeReport,
) -> Result<(), SweepError> {
    let list = |t: Table| -> Result<Vec<PathBuf>, SweepError> {
        Ok(dir.parts(t)?.into_iter().map(|p| p.path).filter(|p| !skip.contains(p)).collect())
    };
    r.values_digest = Some(stream_sorted(&list(Table::Cases)?, &layout.cases, None)?.0);
    if let Some(ws) = &layout.waves {
        let (d, rows, _) = stream_sorted(&list(Table::Waveforms)?, ws, None)?;
        r.waveforms_digest = Some(d);
        r.waveform_rows = rows;
    }
    Ok(())
}

impl MergeReport {
    /// The report as `_manifest.json` stores it (lists cut at 10 000 entries).
    fn section(&self, dir: &DatasetDir) -> MergeSection {
        const SHOWN: usize = 10_000;
        MergeSection {
            complete: self.complete(),
            total_cases: self.total,
            cases_present: self.present,
            missing: self.missing.iter().take(SHOWN).copied().collect(),
            missing_count: self.missing.len() as u64,
            duplicates: self
                .duplicates
                .iter()
                .take(SHOWN)
                .map(|(i, ps)| Duplicate {
                    case_index: *i,
                    files: ps.iter().map(|p| dir.rel(p)).collect(),
                })
                .collect(),
            duplicate_count: self.duplicates.len() as u64,
            unexpected: self
                .unexpected
                .iter()
                .take(SHOWN)
                .map(|(i, id)| Unexpected { case_index: *i, case_id: id.clone() })
                .collect(),
            status_counts: self.status_counts.iter().map(|(k, v)| (k.to_string(), *v)).collect(),
            values_digest: self.values_digest.clone(),
            waveforms_digest: self.waveforms_digest.clone(),
            waveform_rows: self.waveform_rows,
            recovered_rows: self.recovered as u64,
            case_id_digest: self.case_id_digest.clone(),
            files: Vec::new(),
            waveform_files: Vec::new(),
            damaged: self
                .damaged
                .iter()
                .map(|(p, reason)| DamagedPart { path: dir.rel(p), reason: reason.clone() })
                .collect(),
            running: self.running.iter().map(|(l, h)| format!("{l}: {h}")).collect(),
            waveforms: self.waveforms.clone(),
            compaction: None,
            notes: self.notes.clone(),
        }
    }
}

/// The sweep stored in a dataset directory.
pub fn dataset_sweep(dir: &Path) -> Result<Sweep, SweepError> {
    DatasetDir::new(dir).load_sweep()
}
