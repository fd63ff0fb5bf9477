//! `gearsim merge`: check that a dataset holds every case of its spec exactly once, digest its
//! values in canonical order, optionally compact the parts, and write the final manifest.

use std::cmp::Reverse;
use std::collections::{BTreeMap, BinaryHeap, HashMap};
use std::fs;
use std::path::{Path, PathBuf};

use arrow_array::RecordBatch;
use arrow_schema::SchemaRef;

use crate::dataset::manifest::{Compaction, Duplicate, MergeSection, Unexpected};
use crate::dataset::parts::{MERGED_LABEL, part_name};
use crate::dataset::schema::{TABLE_CASES, TABLE_WAVEFORMS};
use crate::dataset::{self, DatasetDir, Layout, PartCursor, PartWriter, Table, ValueDigest};
use crate::error::SweepError;
use crate::spec::Sweep;

/// Merge options.
#[derive(Debug, Clone)]
pub struct MergeOptions {
    /// Rewrite all parts into `part-merged-<seq>.parquet` files sorted by `case_index`.
    pub compact: bool,
    /// Rows per compacted file.
    pub rows_per_file: usize,
}

impl Default for MergeOptions {
    fn default() -> Self {
        Self { compact: false, rows_per_file: 1_000_000 }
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
    /// Whether the parts were compacted.
    pub compacted: bool,
}

impl MergeReport {
    /// Every case present exactly once.
    pub fn complete(&self) -> bool {
        self.missing.is_empty() && self.duplicates.is_empty() && self.unexpected.is_empty()
    }
}

/// Where compacted rows go.
struct CompactTo<'a> {
    dir: &'a Path,
    kv: Vec<parquet::file::metadata::KeyValue>,
    row_group: usize,
    rows_per_file: usize,
    seq: u64,
}

/// Receives merged rows in case order, in chunks.
struct Sink<'a> {
    schema: SchemaRef,
    digest: ValueDigest,
    out: Option<CompactTo<'a>>,
    writer: Option<PartWriter>,
    written: Vec<PathBuf>,
}

impl Sink<'_> {
    fn add(&mut self, batch: &RecordBatch) -> Result<(), SweepError> {
        self.digest.add(batch);
        let Some(out) = self.out.as_mut() else { return Ok(()) };
        if self.writer.is_none() {
            let path = out.dir.join(part_name(MERGED_LABEL, out.seq));
            out.seq += 1;
            self.written.push(path.clone());
            self.writer = Some(PartWriter::create(
                &path,
                self.schema.clone(),
                out.kv.clone(),
                out.row_group,
            )?);
        }
        let w = self.writer.as_mut().expect("writer");
        w.write(batch)?;
        if w.rows() >= out.rows_per_file as u64 {
            self.writer.take().expect("writer").finish()?;
        }
        Ok(())
    }
}

/// Reads parts in case order (a k-way merge of parts that are each sorted), digesting the
/// values and, with `out`, writing them to compacted files.
fn stream_sorted(
    parts: &[PathBuf],
    schema: &SchemaRef,
    out: Option<CompactTo<'_>>,
) -> Result<(String, u64, Vec<PathBuf>), SweepError> {
    const CHUNK: usize = 1024;
    let mut cursors = Vec::new();
    for p in parts {
        let (c, s) = PartCursor::open(p, CHUNK)?;
        let names = |s: &SchemaRef| {
            s.fields().iter().map(|f| (f.name().clone(), f.data_type().clone())).collect::<Vec<_>>()
        };
        if names(&s) != names(schema) {
            return Err(SweepError::data(p, "its columns differ from the spec's dataset schema"));
        }
        cursors.push(c);
    }
    let mut heap: BinaryHeap<Reverse<(u64, usize)>> =
        cursors.iter().enumerate().filter_map(|(k, c)| c.head().map(|h| Reverse((h, k)))).collect();
    let mut sink = Sink {
        schema: schema.clone(),
        digest: ValueDigest::new(schema),
        out,
        writer: None,
        written: Vec::new(),
    };
    // The batches rows are picked from in the current chunk, keyed by (cursor, batch number).
    let mut sources: Vec<RecordBatch> = Vec::new();
    let mut source_of: HashMap<(usize, u64), usize> = HashMap::new();
    let mut picks: Vec<(usize, usize)> = Vec::with_capacity(CHUNK);
    loop {
        let next = heap.pop();
        if let Some(Reverse((_, k))) = next {
            let c = &mut cursors[k];
            let batch = c.batch.as_ref().expect("cursor has a row");
            let s = *source_of.entry((k, c.generation)).or_insert_with(|| {
                sources.push(batch.clone());
                sources.len() - 1
            });
            picks.push((s, c.row));
            c.advance()?;
            if let Some(h) = c.head() {
                heap.push(Reverse((h, k)));
            }
        }
        if (next.is_none() && !picks.is_empty()) || picks.len() >= CHUNK {
            let refs: Vec<&RecordBatch> = sources.iter().collect();
            let batch = arrow_select::interleave::interleave_record_batch(&refs, &picks)
                .map_err(|e| SweepError::data("merge", e))?;
            sink.add(&batch)?;
            sources.clear();
            source_of.clear();
            picks.clear();
        }
        if next.is_none() {
            break;
        }
    }
    if let Some(w) = sink.writer.take() {
        w.finish()?;
    }
    let rows = sink.digest.rows;
    Ok((sink.digest.finish(), rows, sink.written))
}

/// Finishes a compaction an earlier merge recorded but did not complete: when every new part
/// exists, the replaced parts are deleted.
fn finish_compaction(dir: &DatasetDir) -> Result<(), SweepError> {
    let Ok(Some(m)) = dir.read_manifest() else { return Ok(()) };
    let Some(c) = m.merge.and_then(|g| g.compaction).filter(|c| !c.done) else { return Ok(()) };
    if c.new.iter().all(|p| dir.root().join(p).exists()) {
        for p in &c.replaced {
            let _ = fs::remove_file(dir.root().join(p));
        }
    }
    Ok(())
}

/// Which cases are present, missing, duplicated or of another spec.
fn census(dir: &DatasetDir, sweep: &Sweep, report: &mut MergeReport) -> Result<(), SweepError> {
    let index = dir.index(&sweep.hash)?;
    let mut dup: BTreeMap<u64, Vec<PathBuf>> = BTreeMap::new();
    for (i, k) in &index.duplicates {
        dup.entry(*i)
            .or_insert_with(|| vec![index.parts[index.cases[i].part].clone()])
            .push(index.parts[*k].clone());
    }
    report.duplicates = dup.into_iter().collect();
    let expected: Vec<(u64, String)> = {
        use rayon::prelude::*;
        (0..sweep.plan.len())
            .into_par_iter()
            .map(|i| {
                sweep
                    .case(i)
                    .map(|c| (i, c.id))
                    .map_err(|message| SweepError::Case { index: i, message })
            })
            .collect::<Result<_, _>>()?
    };
    for (i, id) in &expected {
        match index.cases.get(i) {
            None => report.missing.push(*i),
            Some(e) if e.id != *id => report.unexpected.push((*i, e.id.clone())),
            Some(e) => {
                report.present += 1;
                *report.status_counts.entry(e.status.as_str()).or_default() += 1;
            }
        }
    }
    for (i, e) in &index.cases {
        if *i >= sweep.plan.len() {
            report.unexpected.push((*i, e.id.clone()));
        }
    }
    report.unexpected.sort();
    report.case_id_digest = dataset::case_id_digest(index.cases.values().map(|v| v.id.as_str()));
    Ok(())
}

/// Checks, digests and optionally compacts the dataset in `dir`. Assumes no sweep is writing
/// to it.
pub fn merge(dir: &Path, opts: &MergeOptions) -> Result<MergeReport, SweepError> {
    let dir = DatasetDir::new(dir);
    let sweep = dir.load_sweep()?;
    let layout = Layout::new(&sweep);
    let row_group = sweep.run.row_group_cases;
    let mut report = MergeReport { total: sweep.plan.len(), ..Default::default() };
    finish_compaction(&dir)?;
    report.recovered = dir.recover(&layout, None, row_group)?;
    census(&dir, &sweep, &mut report)?;
    if opts.compact && !(report.duplicates.is_empty() && report.unexpected.is_empty()) {
        return Err(SweepError::CompactRefused {
            dir: dir.root().to_path_buf(),
            duplicates: report.duplicates.len(),
            unexpected: report.unexpected.len(),
        });
    }
    let case_parts: Vec<PathBuf> = dir.parts(Table::Cases)?.into_iter().map(|p| p.path).collect();
    let wave_parts: Vec<PathBuf> =
        dir.parts(Table::Waveforms)?.into_iter().map(|p| p.path).collect();
    let next_seq = |t: Table| -> Result<u64, SweepError> {
        Ok(dir
            .parts(t)?
            .iter()
            .filter(|p| p.label == MERGED_LABEL)
            .map(|p| p.seq + 1)
            .max()
            .unwrap_or(0))
    };
    let mut new_files: Vec<PathBuf> = Vec::new();
    if report.duplicates.is_empty() && report.unexpected.is_empty() {
        let cases_dir = dir.table_dir(Table::Cases);
        let out = match opts.compact {
            true => Some(CompactTo {
                dir: &cases_dir,
                kv: layout.key_values(TABLE_CASES, MERGED_LABEL),
                row_group,
                rows_per_file: opts.rows_per_file,
                seq: next_seq(Table::Cases)?,
            }),
            false => None,
        };
        let (d, _, written) = stream_sorted(&case_parts, &layout.cases, out)?;
        report.values_digest = Some(d);
        new_files.extend(written);
        if let Some(ws) = &layout.waves {
            let waves_dir = dir.table_dir(Table::Waveforms);
            let out = match opts.compact {
                true => Some(CompactTo {
                    dir: &waves_dir,
                    kv: layout.key_values(TABLE_WAVEFORMS, MERGED_LABEL),
                    row_group,
                    rows_per_file: opts.rows_per_file,
                    seq: next_seq(Table::Waveforms)?,
                }),
                false => None,
            };
            let (d, rows, written) = stream_sorted(&wave_parts, ws, out)?;
            report.waveforms_digest = Some(d);
            report.waveform_rows = rows;
            new_files.extend(written);
        }
    }
    let mut doc = report.section(&dir);
    if opts.compact {
        // Record the swap before deleting, so an interrupted merge can finish it.
        let replaced: Vec<PathBuf> = case_parts
            .iter()
            .chain(&wave_parts)
            .filter(|p| !new_files.contains(p))
            .cloned()
            .collect();
        doc.compaction = Some(Compaction {
            new: new_files.iter().map(|p| dir.rel(p)).collect(),
            replaced: replaced.iter().map(|p| dir.rel(p)).collect(),
            done: false,
        });
        dir.write_manifest(&sweep, Some(doc.clone()))?;
        for p in &replaced {
            fs::remove_file(p).map_err(|e| SweepError::io(p, e))?;
        }
        if let Some(c) = doc.compaction.as_mut() {
            c.done = true;
        }
        report.compacted = true;
    }
    report.files = dir.parts(Table::Cases)?.into_iter().map(|p| p.path).collect();
    doc.files = report.files.iter().map(|p| dir.rel(p)).collect();
    doc.waveform_files = dir.parts(Table::Waveforms)?.iter().map(|p| dir.rel(&p.path)).collect();
    dir.write_manifest(&sweep, Some(doc))?;
    Ok(report)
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
            compaction: None,
        }
    }
}

/// The sweep stored in a dataset directory.
pub fn dataset_sweep(dir: &Path) -> Result<Sweep, SweepError> {
    DatasetDir::new(dir).load_sweep()
}
