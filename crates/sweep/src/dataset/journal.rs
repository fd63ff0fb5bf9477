//! The crash journal: every finished row is appended at once (one `write` per record), so a
//! killed run loses only the cases in flight. The next run of the shard (or `gearsim merge`)
//! turns the journal into a part file.
//!
//! A record is `GSJ4`, a little-endian u32 payload length, the payload, and the first 8 bytes
//! of SHA-256 over length and payload. A case's payload is its lead columns in
//! [`Lead::ALL`] order (the derived `healthy` left out), each encoded by its Arrow type (a
//! nullable one behind a presence byte), then its axis values and its features: the row is
//! described once, by [`Lead`], for the Parquet batches and for the journal. A record of an
//! older format (another magic) does not check: its case runs again. A record whose check fails is dropped (its case is then
//! missing and runs again) and reading resumes at the next record that checks; a record cut
//! short at the end of the file is the torn write of a killed run.

use std::fs::File;
use std::path::{Path, PathBuf};
use std::time::Instant;

use arrow_schema::DataType;

use super::schema::{Cell, Lead};
use super::{CaseRow, Status, WaveRow};
use crate::error::SweepError;
use crate::value::Value;

/// Marks the start of every journal record.
const JOURNAL_MAGIC: &[u8; 4] = b"GSJ4";
/// Bytes of the record check.
const CHECK_LEN: usize = 8;

/// One journal record.
// A record lives for one append or one read, never in bulk: boxing the larger variant would
// only add an allocation per case.
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Clone, PartialEq)]
pub enum JournalRecord {
    /// A finished case (written after its waveform row, if any: it marks the case complete).
    Case(CaseRow),
    /// The waveforms of a case.
    Wave(WaveRow),
}

fn put_str(out: &mut Vec<u8>, s: &str) {
    out.extend((s.len() as u32).to_le_bytes());
    out.extend(s.as_bytes());
}

/// Appends `cell`, the value of column `lead`: a presence byte if the column is nullable,
/// then the value by its type (little-endian; a string as u32 length and bytes).
fn put_cell(p: &mut Vec<u8>, lead: Lead, cell: Cell<'_>) {
    if lead.data_type().1 {
        p.push(u8::from(cell != Cell::Null));
    }
    match cell {
        Cell::Null => {}
        Cell::U64(v) => p.extend(v.to_le_bytes()),
        Cell::U32(v) => p.extend(v.to_le_bytes()),
        Cell::I64(v) => p.extend(v.to_le_bytes()),
        Cell::F64(v) => p.extend(v.to_bits().to_le_bytes()),
        Cell::Bool(v) => p.push(u8::from(v)),
        Cell::Str(s) => put_str(p, s),
    }
}

/// The check of a record: SHA-256 over its length field and payload, first 8 bytes.
fn check(len_and_payload: &[u8]) -> [u8; CHECK_LEN] {
    use sha2::Digest;
    let d = sha2::Sha256::digest(len_and_payload);
    d[..CHECK_LEN].try_into().expect("8 bytes")
}

/// Encodes `rec` into `out` (cleared first): magic, length, payload, check.
fn encode(rec: &JournalRecord, out: &mut Vec<u8>) {
    out.clear();
    out.extend(JOURNAL_MAGIC);
    out.extend([0u8; 4]);
    let p = out;
    match rec {
        JournalRecord::Case(r) => {
            p.push(1);
            for lead in Lead::ALL.into_iter().filter(|l| !l.derived()) {
                put_cell(p, lead, lead.cell(r));
            }
            p.extend((r.axes.len() as u32).to_le_bytes());
            for v in &r.axes {
                match v {
                    None => p.push(0),
                    Some(Value::Bool(b)) => p.extend([1, u8::from(*b)]),
                    Some(Value::Int(i)) => {
                        p.push(2);
                        p.extend(i.to_le_bytes());
                    }
                    Some(Value::Float(f)) => {
                        p.push(3);
                        p.extend(f.to_bits().to_le_bytes());
                    }
                    Some(Value::Str(s)) => {
                        p.push(4);
                        put_str(p, s);
                    }
                }
            }
            match &r.features {
                None => p.push(0),
                Some(f) => {
                    p.push(1);
                    p.extend((f.len() as u32).to_le_bytes());
                    for x in f {
                        p.extend(x.to_bits().to_le_bytes());
                    }
                }
            }
        }
        JournalRecord::Wave(w) => {
            p.push(2);
            p.extend(w.index.to_le_bytes());
            put_str(p, &w.id);
            p.extend((w.waves.len() as u32).to_le_bytes());
            for l in &w.waves {
                p.extend((l.len() as u32).to_le_bytes());
                for x in l {
                    p.extend(x.to_bits().to_le_bytes());
                }
            }
        }
    }
    let n = (p.len() - 8) as u32;
    p[4..8].copy_from_slice(&n.to_le_bytes());
    let c = check(&p[4..]);
    p.extend(c);
}

/// Reads little-endian values from a record; `None` on a short record.
struct Cursor<'a>(&'a [u8]);

impl<'a> Cursor<'a> {
    fn take(&mut self, n: usize) -> Option<&'a [u8]> {
        if self.0.len() < n {
            return None;
        }
        let (a, b) = self.0.split_at(n);
        self.0 = b;
        Some(a)
    }
    fn u8(&mut self) -> Option<u8> {
        self.take(1).map(|b| b[0])
    }
    fn u32(&mut self) -> Option<u32> {
        self.take(4).map(|b| u32::from_le_bytes(b.try_into().expect("4 bytes")))
    }
    fn u64(&mut self) -> Option<u64> {
        self.take(8).map(|b| u64::from_le_bytes(b.try_into().expect("8 bytes")))
    }
    fn str(&mut self) -> Option<String> {
        let n = self.u32()? as usize;
        self.take(n).and_then(|b| String::from_utf8(b.to_vec()).ok())
    }
}

fn decode(p: &[u8]) -> Option<JournalRecord> {
    let mut c = Cursor(p);
    let rec = decode_from(&mut c)?;
    // The whole payload, and nothing more, is the record.
    c.0.is_empty().then_some(rec)
}

fn decode_from(c: &mut Cursor<'_>) -> Option<JournalRecord> {
    match c.u8()? {
        1 => {
            let mut row = CaseRow {
                index: 0,
                id: String::new(),
                sim_id: String::new(),
                labels: Default::default(),
                status: Status::Ok,
                error: None,
                wall_s: 0.0,
                seed: 0,
                repeat: 0,
                diverged: None,
                axes: Vec::new(),
                features: None,
            };
            for lead in Lead::ALL.into_iter().filter(|l| !l.derived()) {
                let (ty, nullable) = lead.data_type();
                if nullable && c.u8()? == 0 {
                    lead.set(&mut row, Cell::Null)?;
                    continue;
                }
                let text;
                let cell = match ty {
                    DataType::UInt64 => Cell::U64(c.u64()?),
                    DataType::UInt32 => Cell::U32(c.u32()?),
                    DataType::Int64 => Cell::I64(c.u64()? as i64),
                    DataType::Float64 => Cell::F64(f64::from_bits(c.u64()?)),
                    DataType::Boolean => Cell::Bool(c.u8()? != 0),
                    _ => {
                        text = c.str()?;
                        Cell::Str(&text)
                    }
                };
                lead.set(&mut row, cell)?;
            }
            let n = c.u32()? as usize;
            let mut axes = Vec::with_capacity(n);
            for _ in 0..n {
                axes.push(match c.u8()? {
                    0 => None,
                    1 => Some(Value::Bool(c.u8()? != 0)),
                    2 => Some(Value::Int(c.u64()? as i64)),
                    3 => Some(Value::Float(f64::from_bits(c.u64()?))),
                    4 => Some(Value::Str(c.str()?)),
                    _ => return None,
                });
            }
            let features = if c.u8()? == 1 {
                let n = c.u32()? as usize;
                Some((0..n).map(|_| c.u64().map(f64::from_bits)).collect::<Option<Vec<_>>>()?)
            } else {
                None
            };
            (row.axes, row.features) = (axes, features);
            Some(JournalRecord::Case(row))
        }
        2 => {
            let index = c.u64()?;
            let id = c.str()?;
            let n = c.u32()? as usize;
            let mut waves = Vec::with_capacity(n);
            for _ in 0..n {
                let len = c.u32()? as usize;
                waves.push(
                    (0..len).map(|_| c.u32().map(f32::from_bits)).collect::<Option<Vec<_>>>()?,
                );
            }
            Some(JournalRecord::Wave(WaveRow { index, id, waves }))
        }
        _ => None,
    }
}

/// An append-only file of finished rows (`.journal-<shard>-<seq>.bin`), records as in the
/// module documentation.
pub struct Journal {
    path: PathBuf,
    file: File,
    last_sync: Instant,
    buf: Vec<u8>,
}

impl Journal {
    /// Creates (truncates) a journal.
    pub fn create(path: &Path) -> Result<Journal, SweepError> {
        // A fresh name (`DatasetDir::next_seq`): whatever is there (a link someone planted) is
        // removed and the journal created new, never written through.
        let file = crate::safe_io::create_tmp(path)?;
        Ok(Journal { path: path.to_path_buf(), file, last_sync: Instant::now(), buf: Vec::new() })
    }

    /// Appends a record with one `write` call: it reaches the operating system at once, so a
    /// killed process loses nothing written; it is fsynced at most every 2 s, so a machine crash
    /// loses at most that much.
    pub fn append(&mut self, rec: &JournalRecord) -> Result<(), SweepError> {
        use std::io::Write;
        encode(rec, &mut self.buf);
        self.file.write_all(&self.buf).map_err(|e| SweepError::io(&self.path, e))?;
        if self.last_sync.elapsed().as_secs_f64() > 2.0 {
            self.file.sync_data().map_err(|e| SweepError::io(&self.path, e))?;
            self.last_sync = Instant::now();
        }
        Ok(())
    }

    /// The journal's path.
    pub fn path(&self) -> &Path {
        &self.path
    }
}

/// What a journal holds: its good records, and the byte ranges of what was dropped.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct JournalRead {
    /// Records whose check passed, in order.
    pub records: Vec<JournalRecord>,
    /// Byte ranges dropped because their check failed (damaged, not torn).
    pub damaged: Vec<std::ops::Range<usize>>,
    /// Bytes of a record cut short at the end (the write of a killed run).
    pub torn: Option<std::ops::Range<usize>>,
}

/// The record at `pos`, and where the next one starts, if it is whole and checks.
fn record_at(bytes: &[u8], pos: usize) -> Option<(JournalRecord, usize)> {
    let head = bytes.get(pos..pos + 8)?;
    if &head[..4] != JOURNAL_MAGIC {
        return None;
    }
    let n = u32::from_le_bytes(head[4..8].try_into().expect("4 bytes")) as usize;
    let end = pos.checked_add(8 + n + CHECK_LEN).filter(|&e| e <= bytes.len())?;
    let body = &bytes[pos + 4..end - CHECK_LEN];
    if check(body) != bytes[end - CHECK_LEN..end] {
        return None;
    }
    Some((decode(&body[4..])?, end))
}

/// Whether the bytes from `pos` are the start of one record cut short by the end of the file.
fn torn_at(bytes: &[u8], pos: usize) -> bool {
    let rest = &bytes[pos..];
    if rest.len() < 8 {
        return JOURNAL_MAGIC.starts_with(&rest[..rest.len().min(4)]);
    }
    let n = u32::from_le_bytes(rest[4..8].try_into().expect("4 bytes")) as usize;
    &rest[..4] == JOURNAL_MAGIC && 8 + n + CHECK_LEN > rest.len()
}

/// Reads a journal: every record that checks, in order; damaged stretches are skipped to the
/// next record that checks.
pub fn read_journal(path: &Path) -> Result<JournalRead, SweepError> {
    let bytes = crate::safe_io::read_regular(path)?;
    let mut out = JournalRead::default();
    let mut pos = 0;
    while pos < bytes.len() {
        if let Some((rec, next)) = record_at(&bytes, pos) {
            out.records.push(rec);
            pos = next;
            continue;
        }
        let resync = (pos + 1..bytes.len())
            .filter(|&q| bytes[q..].starts_with(JOURNAL_MAGIC))
            .find(|&q| record_at(&bytes, q).is_some());
        match resync {
            Some(q) => {
                out.damaged.push(pos..q);
                pos = q;
            }
            None if torn_at(&bytes, pos) => {
                out.torn = Some(pos..bytes.len());
                break;
            }
            None => {
                out.damaged.push(pos..bytes.len());
                break;
            }
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dataset::Divergence;
    use gearsim_core::model::faults::FaultLabels;
    use std::fs;

    #[test]
    fn journal_round_trip_and_torn_tail() {
        let dir = std::env::temp_dir().join(format!("gearsim-journal-test-{}", std::process::id()));
        fs::create_dir_all(&dir).unwrap();
        let path = dir.join(super::super::parts::journal_name("0of1", 0));
        let case = CaseRow {
            index: 7,
            id: "abc".into(),
            sim_id: "def".into(),
            labels: FaultLabels {
                kind: Some("crack".into()),
                gear: Some("gear1".into()),
                tooth: Some(3),
                severity: Some(0.25),
            },
            status: Status::Diverged,
            error: Some("boom".into()),
            wall_s: 0.25,
            seed: 99,
            repeat: 1,
            diverged: Some(Divergence { time_s: 1e-3, step: 100, location: "mesh1 pair 3".into() }),
            axes: vec![
                None,
                Some(Value::Float(1.5)),
                Some(Value::Int(-3)),
                Some(Value::Str("g".into())),
                Some(Value::Bool(true)),
            ],
            features: Some(vec![1.0, f64::NAN, -0.0]),
        };
        let wave = WaveRow { index: 7, id: "abc".into(), waves: vec![vec![1.0, 2.5], vec![]] };
        let mut j = Journal::create(&path).unwrap();
        j.append(&JournalRecord::Wave(wave.clone())).unwrap();
        j.append(&JournalRecord::Case(case.clone())).unwrap();
        let healthy = CaseRow {
            index: 8,
            labels: FaultLabels::default(),
            status: Status::Ok,
            error: None,
            diverged: None,
            ..case.clone()
        };
        j.append(&JournalRecord::Case(healthy.clone())).unwrap();
        drop(j);
        let back = read_journal(&path).unwrap();
        assert!(back.damaged.is_empty() && back.torn.is_none());
        let back = back.records;
        assert_eq!(back.len(), 3);
        assert_eq!(back[0], JournalRecord::Wave(wave));
        // Every column comes back (the features compared by bits: one is NaN).
        let no_features = |r: &CaseRow| CaseRow { features: None, ..r.clone() };
        for (rec, want) in back[1..].iter().zip([&case, &healthy]) {
            let JournalRecord::Case(r) = rec else { panic!("{rec:?}") };
            assert_eq!(no_features(r), no_features(want));
            let bits =
                |r: &CaseRow| r.features.iter().flatten().map(|v| v.to_bits()).collect::<Vec<_>>();
            assert_eq!(bits(r), bits(want));
        }
        // A torn last record is dropped, the others are kept.
        let bytes = fs::read(&path).unwrap();
        fs::write(&path, &bytes[..bytes.len() - 5]).unwrap();
        let r = read_journal(&path).unwrap();
        assert_eq!((r.records.len(), r.damaged.len()), (2, 0));
        assert!(r.torn.is_some());
        // A flipped byte anywhere in a record drops that record only; reading goes on after it.
        let first = record_at(&bytes, 0).unwrap().1;
        for k in 0..first {
            let mut b = bytes.clone();
            b[k] ^= 0x5a;
            fs::write(&path, &b).unwrap();
            let r = read_journal(&path).unwrap();
            assert_eq!(r.records.len(), 2, "flip at byte {k}");
            assert_eq!(format!("{:?}", r.records[0]), format!("{:?}", back[1]), "flip at byte {k}");
            assert_eq!(r.damaged, vec![0..first], "flip at byte {k}");
        }
        fs::remove_dir_all(&dir).unwrap();
    }
}
