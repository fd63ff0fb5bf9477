//! Part files: their names, atomic writing (temporary name, fsync, rename), and reading them
//! back (the index columns, or row by row in case order).

use std::collections::HashMap;
use std::fs::{self, File};
use std::path::{Path, PathBuf};

use arrow_array::cast::AsArray;
use arrow_array::types::UInt64Type;
use arrow_array::{RecordBatch, UInt32Array};
use arrow_schema::SchemaRef;
use parquet::arrow::arrow_reader::{ParquetRecordBatchReader, ParquetRecordBatchReaderBuilder};
use parquet::arrow::{ArrowWriter, ProjectionMask};
use parquet::basic::{Compression, ZstdLevel};
use parquet::file::metadata::KeyValue;
use parquet::file::properties::WriterProperties;

use super::schema::{Layout, Lead, TABLE_CASES, TABLE_WAVEFORMS};
use super::{CaseRow, GEARSIM_VERSION, Status, WaveRow, keys};
use crate::error::SweepError;

/// Label of shard `i` of `n` in file names: `0of3`.
pub fn shard_label(i: u32, n: u32) -> String {
    format!("{i}of{n}")
}

/// The label of compacted parts.
pub const MERGED_LABEL: &str = "merged";

/// Part file name.
pub fn part_name(label: &str, seq: u64) -> String {
    format!("part-{label}-{seq:05}.parquet")
}

/// Journal file name.
pub fn journal_name(label: &str, seq: u64) -> String {
    format!(".journal-{label}-{seq:05}.bin")
}

fn split_label_seq(stem: &str) -> Option<(String, u64)> {
    let (label, seq) = stem.rsplit_once('-')?;
    Some((label.to_string(), seq.parse().ok()?))
}

/// `(label, seq)` of a part file name.
pub fn parse_part_name(name: &str) -> Option<(String, u64)> {
    split_label_seq(name.strip_prefix("part-")?.strip_suffix(".parquet")?)
}

/// `(label, seq)` of a journal file name.
pub fn parse_journal_name(name: &str) -> Option<(String, u64)> {
    split_label_seq(name.strip_prefix(".journal-")?.strip_suffix(".bin")?)
}

/// Files of a table directory whose names `parse` accepts, sorted by name.
pub fn list_files(
    dir: &Path,
    parse: fn(&str) -> Option<(String, u64)>,
) -> Result<Vec<(PathBuf, String, u64)>, SweepError> {
    let mut out = Vec::new();
    let rd = match fs::read_dir(dir) {
        Ok(rd) => rd,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(out),
        Err(e) => return Err(SweepError::io(dir, e)),
    };
    for entry in rd {
        let entry = entry.map_err(|e| SweepError::io(dir, e))?;
        let name = entry.file_name().to_string_lossy().into_owned();
        if let Some((label, seq)) = parse(&name) {
            out.push((entry.path(), label, seq));
        }
    }
    out.sort();
    Ok(out)
}

pub use crate::safe_io::{host_name, sync_dir, unique_tmp, write_atomic};

/// Compression of the parts a running sweep writes (see [`PartWriter::create_with`]).
pub const RUN_COMPRESSION: Compression = Compression::SNAPPY;

/// A file that hashes (SHA-256) and counts what is written to it: a part's content digest
/// costs no second read.
struct HashingFile {
    file: File,
    hasher: sha2::Sha256,
    bytes: u64,
}

impl std::io::Write for HashingFile {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        use sha2::Digest;
        let n = self.file.write(buf)?;
        self.hasher.update(&buf[..n]);
        self.bytes += n as u64;
        Ok(n)
    }

    fn flush(&mut self) -> std::io::Result<()> {
        self.file.flush()
    }
}

/// A part file being written under a temporary name.
pub struct PartWriter {
    tmp: PathBuf,
    path: PathBuf,
    writer: ArrowWriter<HashingFile>,
    rows: u64,
}

/// A complete part under its temporary name, fsynced, with its digest: record it in a
/// manifest, then [`Written::publish`] it, so a part that is visible is always recorded.
#[derive(Debug)]
#[must_use = "a written part is invisible until published"]
pub struct Written {
    tmp: PathBuf,
    /// Where it goes.
    pub path: PathBuf,
    /// Rows.
    pub rows: u64,
    /// Size in bytes.
    pub bytes: u64,
    /// SHA-256 of its bytes, hex.
    pub sha256: String,
}

impl Written {
    /// Renames it into place and fsyncs the directory.
    pub fn publish(self) -> Result<(), SweepError> {
        crate::safe_io::publish(&self.tmp, &self.path)
    }
}

impl PartWriter {
    /// Starts `path` (written as `.<name>.tmp` beside it) with ZSTD compression and row groups of
    /// `row_group` rows.
    pub fn create(
        path: &Path,
        schema: SchemaRef,
        kv: Vec<KeyValue>,
        row_group: usize,
    ) -> Result<PartWriter, SweepError> {
        Self::create_with(path, schema, kv, row_group, Compression::ZSTD(ZstdLevel::default()))
    }

    /// [`PartWriter::create`] with another compression. The parts a running sweep writes use
    /// Snappy: with hundreds of feature columns, ZSTD's per-page setup costs several times more
    /// wall time for little gain on small parts; `gearsim merge --compact` rewrites with ZSTD.
    pub fn create_with(
        path: &Path,
        schema: SchemaRef,
        kv: Vec<KeyValue>,
        row_group: usize,
        compression: Compression,
    ) -> Result<PartWriter, SweepError> {
        let dir = path.parent().unwrap_or(Path::new("."));
        let tmp =
            dir.join(format!(".{}.tmp", path.file_name().expect("file name").to_string_lossy()));
        crate::safe_io::refuse_link(path)?;
        let file = crate::safe_io::create_tmp(&tmp)?;
        let props = WriterProperties::builder()
            .set_compression(compression)
            // Feature values rarely repeat: dictionary pages would cost time and save nothing.
            .set_dictionary_enabled(false)
            .set_statistics_enabled(parquet::file::properties::EnabledStatistics::Chunk)
            .set_max_row_group_row_count(Some(row_group.max(1)))
            .set_key_value_metadata(Some(kv))
            .set_created_by(format!("gearsim {GEARSIM_VERSION} (parquet-rs)"))
            .build();
        let sink = HashingFile { file, hasher: sha2::Sha256::default(), bytes: 0 };
        let writer = ArrowWriter::try_new(sink, schema, Some(props))
            .map_err(|e| SweepError::data(&tmp, e))?;
        Ok(PartWriter { tmp, path: path.to_path_buf(), writer, rows: 0 })
    }

    /// Appends rows.
    pub fn write(&mut self, batch: &RecordBatch) -> Result<(), SweepError> {
        self.rows += batch.num_rows() as u64;
        self.writer.write(batch).map_err(|e| SweepError::data(&self.tmp, e))
    }

    /// Rows written so far.
    pub fn rows(&self) -> u64 {
        self.rows
    }

    /// Closes and fsyncs the temporary file; it is not visible until [`Written::publish`].
    pub fn finish(self) -> Result<Written, SweepError> {
        use sha2::Digest;
        let sink = self.writer.into_inner().map_err(|e| SweepError::data(&self.tmp, e))?;
        sink.file.sync_all().map_err(|e| SweepError::io(&self.tmp, e))?;
        let sha256 = crate::hash::hex(&sink.hasher.finalize());
        Ok(Written { tmp: self.tmp, path: self.path, rows: self.rows, bytes: sink.bytes, sha256 })
    }

    /// [`PartWriter::finish`] and [`Written::publish`], for files no manifest records (a
    /// single case's files); returns `(rows, bytes)`.
    pub fn finish_and_publish(self) -> Result<(u64, u64), SweepError> {
        let w = self.finish()?;
        let out = (w.rows, w.bytes);
        w.publish()?;
        Ok(out)
    }
}

/// SHA-256 of a file's bytes, hex.
pub fn file_sha256(path: &Path) -> Result<String, SweepError> {
    use sha2::Digest;
    use std::io::Read;
    let mut f = crate::safe_io::open_regular(path)?;
    let mut h = sha2::Sha256::default();
    let mut buf = vec![0u8; 1 << 20];
    loop {
        let n = f.read(&mut buf).map_err(|e| SweepError::io(path, e))?;
        if n == 0 {
            break;
        }
        h.update(&buf[..n]);
    }
    Ok(crate::hash::hex(&h.finalize()))
}

/// Sorts a batch by its first column (`case_index`).
pub fn sort_by_index(batch: &RecordBatch) -> Result<RecordBatch, SweepError> {
    let idx = batch.column(0).as_primitive::<UInt64Type>();
    let mut perm: Vec<u32> = (0..batch.num_rows() as u32).collect();
    perm.sort_by_key(|&i| idx.value(i as usize));
    if perm.windows(2).all(|w| w[0] < w[1]) {
        return Ok(batch.clone());
    }
    arrow_select::take::take_record_batch(batch, &UInt32Array::from(perm))
        .map_err(|e| SweepError::data("sort", e))
}

/// Writes one part from rows (any order; the part is sorted by case index).
pub fn write_case_part(
    path: &Path,
    layout: &Layout,
    rows: &mut [CaseRow],
    shard: &str,
    row_group: usize,
) -> Result<Written, SweepError> {
    rows.sort_by_key(|r| r.index);
    let kv = layout.key_values(TABLE_CASES, shard);
    let mut w =
        PartWriter::create_with(path, layout.cases.clone(), kv, row_group, RUN_COMPRESSION)?;
    for chunk in rows.chunks(row_group.max(1)) {
        w.write(&layout.case_batch(chunk)?)?;
    }
    w.finish()
}

/// Writes one waveform part from rows (any order; sorted by case index).
pub fn write_wave_part(
    path: &Path,
    layout: &Layout,
    rows: &mut [WaveRow],
    shard: &str,
    row_group: usize,
) -> Result<Written, SweepError> {
    rows.sort_by_key(|r| r.index);
    let schema = layout.waves.clone().expect("the spec has waveforms");
    let kv = layout.key_values(TABLE_WAVEFORMS, shard);
    let mut w = PartWriter::create_with(path, schema, kv, row_group, RUN_COMPRESSION)?;
    for chunk in rows.chunks(row_group.max(1)) {
        w.write(&layout.wave_batch(chunk)?)?;
    }
    w.finish()
}

/// Writes one sorted part from batches (any order).
pub fn write_part(
    path: &Path,
    schema: SchemaRef,
    batches: &[RecordBatch],
    kv: Vec<KeyValue>,
    row_group: usize,
) -> Result<Written, SweepError> {
    let all = arrow_select::concat::concat_batches(&schema, batches)
        .map_err(|e| SweepError::data(path, e))?;
    let sorted = sort_by_index(&all)?;
    let mut w = PartWriter::create_with(path, schema, kv, row_group, RUN_COMPRESSION)?;
    w.write(&sorted)?;
    w.finish()
}

/// Part `path` without the rows of `indices` (sorted), written under its temporary name with
/// the same metadata; `None` when no row is left.
pub fn filter_part(
    path: &Path,
    indices: &[u64],
    row_group: usize,
) -> Result<Option<Written>, SweepError> {
    let b = open_part(path)?;
    let kv: Vec<KeyValue> = part_kv(&b).into_iter().map(|(k, v)| KeyValue::new(k, v)).collect();
    let schema = b.schema().clone();
    let reader = b.with_batch_size(8192).build().map_err(|e| SweepError::data(path, e))?;
    let mut keep = Vec::new();
    for batch in reader {
        let batch = batch.map_err(|e| SweepError::data(path, e))?;
        let idx = batch.column(0).as_primitive::<UInt64Type>();
        let mask: arrow_array::BooleanArray =
            idx.values().iter().map(|i| Some(indices.binary_search(i).is_err())).collect();
        keep.push(
            arrow_select::filter::filter_record_batch(&batch, &mask)
                .map_err(|e| SweepError::data(path, e))?,
        );
    }
    if keep.iter().map(RecordBatch::num_rows).sum::<usize>() == 0 {
        return Ok(None);
    }
    write_part(path, schema, &keep, kv, row_group).map(Some)
}

/// Opens a Parquet file for reading.
pub fn open_part(path: &Path) -> Result<ParquetRecordBatchReaderBuilder<File>, SweepError> {
    let f = crate::safe_io::open_regular(path)?;
    ParquetRecordBatchReaderBuilder::try_new(f).map_err(|e| SweepError::data(path, e))
}

/// File key-value metadata of a part.
pub fn part_kv(builder: &ParquetRecordBatchReaderBuilder<File>) -> HashMap<String, String> {
    builder
        .metadata()
        .file_metadata()
        .key_value_metadata()
        .map(|kv| kv.iter().filter_map(|k| Some((k.key.clone(), k.value.clone()?))).collect())
        .unwrap_or_default()
}

/// One row's index columns, as read from a part.
#[derive(Debug, Clone, PartialEq)]
pub struct IndexRow {
    /// Case index.
    pub index: u64,
    /// Case id.
    pub id: String,
    /// Status (`None` in a waveform part, which has no status).
    pub status: Option<Status>,
}

/// The `(case_index, case_id, status)` of every row of a part (cases or waveforms), and its
/// spec hash.
pub fn read_index(path: &Path) -> Result<(Vec<IndexRow>, Option<String>), SweepError> {
    let b = open_part(path)?;
    let hash = part_kv(&b).remove(keys::SPEC_HASH);
    let schema = b.schema().clone();
    let mut names = vec![Lead::CaseIndex.name(), Lead::CaseId.name()];
    let has_status = schema.index_of(Lead::Status.name()).is_ok();
    if has_status {
        names.push(Lead::Status.name());
    }
    let roots: Vec<usize> = names
        .iter()
        .map(|n| schema.index_of(n).map_err(|e| SweepError::data(path, e)))
        .collect::<Result<_, _>>()?;
    let mask = ProjectionMask::roots(b.parquet_schema(), roots);
    let reader = b
        .with_projection(mask)
        .with_batch_size(8192)
        .build()
        .map_err(|e| SweepError::data(path, e))?;
    let mut out = Vec::new();
    for batch in reader {
        let batch = batch.map_err(|e| SweepError::data(path, e))?;
        let idx = batch.column(0).as_primitive::<UInt64Type>();
        let ids = batch.column(1).as_string::<i32>();
        for i in 0..batch.num_rows() {
            let status = if has_status {
                let st = batch.column(2).as_string::<i32>().value(i);
                Some(
                    Status::parse(st)
                        .ok_or_else(|| SweepError::data(path, format!("unknown status `{st}`")))?,
                )
            } else {
                None
            };
            out.push(IndexRow { index: idx.value(i), id: ids.value(i).to_string(), status });
        }
    }
    Ok((out, hash))
}

/// A part read batch by batch, with a cursor on its current row.
pub struct PartCursor {
    reader: ParquetRecordBatchReader,
    /// Current batch.
    pub batch: Option<RecordBatch>,
    /// Row within the current batch.
    pub row: usize,
    /// Number of the current batch (counts refills).
    pub generation: u64,
    path: PathBuf,
}

impl PartCursor {
    /// Opens a part.
    pub fn open(path: &Path, batch_size: usize) -> Result<(PartCursor, SchemaRef), SweepError> {
        let b = open_part(path)?;
        let schema = b.schema().clone();
        let reader =
            b.with_batch_size(batch_size).build().map_err(|e| SweepError::data(path, e))?;
        let mut c =
            PartCursor { reader, batch: None, row: 0, generation: 0, path: path.to_path_buf() };
        c.refill()?;
        Ok((c, schema))
    }

    fn refill(&mut self) -> Result<(), SweepError> {
        self.row = 0;
        self.generation += 1;
        self.batch = match self.reader.next() {
            None => None,
            Some(b) => Some(b.map_err(|e| SweepError::data(&self.path, e))?),
        };
        Ok(())
    }

    /// The case index of the current row.
    pub fn head(&self) -> Option<u64> {
        self.batch.as_ref().map(|b| b.column(0).as_primitive::<UInt64Type>().value(self.row))
    }

    /// Moves to the next row.
    pub fn advance(&mut self) -> Result<(), SweepError> {
        self.row += 1;
        if self.batch.as_ref().is_some_and(|b| self.row >= b.num_rows()) {
            self.refill()?;
        }
        Ok(())
    }

    /// The file.
    pub fn path(&self) -> &Path {
        &self.path
    }
}
