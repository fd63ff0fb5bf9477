//! Parts read back in case order: a k-way merge of part files that are each sorted by
//! `case_index`, digesting the values and, when compacting, writing them to new parts. Used by
//! `merge` (digests) and `compact` (rewrites).

use std::cmp::Reverse;
use std::collections::{BinaryHeap, HashMap};
use std::path::{Path, PathBuf};

use arrow_array::RecordBatch;
use arrow_schema::SchemaRef;

use crate::dataset::parts::{MERGED_LABEL, part_name};
use crate::dataset::{PartCursor, PartWriter, ValueDigest};
use crate::error::SweepError;

/// Where compacted rows go.
pub(crate) struct CompactTo<'a> {
    pub dir: &'a Path,
    pub kv: Vec<parquet::file::metadata::KeyValue>,
    pub row_group: usize,
    pub rows_per_file: usize,
    pub seq: u64,
}

/// A compacted part as written (published inside the staging directory).
pub(crate) struct StagedPart {
    pub path: PathBuf,
    pub rows: u64,
    pub bytes: u64,
    pub sha256: String,
}

/// Receives merged rows in case order, in chunks.
struct Sink<'a> {
    schema: SchemaRef,
    digest: ValueDigest,
    out: Option<CompactTo<'a>>,
    writer: Option<PartWriter>,
    written: Vec<StagedPart>,
}

impl Sink<'_> {
    fn close(&mut self) -> Result<(), SweepError> {
        if let Some(w) = self.writer.take() {
            let w = w.finish()?;
            let staged = StagedPart {
                path: w.path.clone(),
                rows: w.rows,
                bytes: w.bytes,
                sha256: w.sha256.clone(),
            };
            w.publish()?;
            self.written.push(staged);
            crate::fault::point("compact.part");
        }
        Ok(())
    }

    /// Digests `batch` and, when compacting, writes it, closing a file at exactly
    /// `rows_per_file` rows (a batch may be split across files).
    fn add(&mut self, batch: &RecordBatch) -> Result<(), SweepError> {
        self.digest.add(batch);
        let mut off = 0;
        while off < batch.num_rows() {
            let Some(out) = self.out.as_mut() else { return Ok(()) };
            let per_file = out.rows_per_file.max(1) as u64;
            if self.writer.is_none() {
                let path = out.dir.join(part_name(MERGED_LABEL, out.seq));
                out.seq += 1;
                self.writer = Some(PartWriter::create(
                    &path,
                    self.schema.clone(),
                    out.kv.clone(),
                    out.row_group,
                )?);
            }
            let w = self.writer.as_mut().expect("writer");
            let room = per_file.saturating_sub(w.rows()).max(1) as usize;
            let n = room.min(batch.num_rows() - off);
            w.write(&batch.slice(off, n))?;
            off += n;
            if w.rows() >= per_file {
                self.close()?;
            }
        }
        Ok(())
    }
}

/// Reads parts in case order (a k-way merge of parts that are each sorted), digesting the
/// values and, with `out`, writing them to compacted files.
pub(crate) fn stream_sorted(
    parts: &[PathBuf],
    schema: &SchemaRef,
    out: Option<CompactTo<'_>>,
) -> Result<(String, u64, Vec<StagedPart>), SweepError> {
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
    sink.close()?;
    let rows = sink.digest.rows;
    Ok((sink.digest.finish(), rows, sink.written))
}
