//! The crash journal: every finished row is appended at once (one `write` per record), so a
//! killed run loses only the cases in flight. The next run of the shard (or `gearsim merge`)
//! turns the journal into a part file.

use std::fs::{self, File};
use std::path::{Path, PathBuf};
use std::time::Instant;

use super::{CaseRow, Divergence, Status, WaveRow};
use crate::error::SweepError;
use crate::value::Value;

/// Marks the start of every journal record.
const JOURNAL_MAGIC: &[u8; 4] = b"GSJ1";

/// One journal record.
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

fn encode(rec: &JournalRecord) -> Vec<u8> {
    let mut p = Vec::with_capacity(256);
    match rec {
        JournalRecord::Case(r) => {
            p.push(1);
            p.extend(r.index.to_le_bytes());
            put_str(&mut p, &r.id);
            p.push(r.status as u8);
            match &r.error {
                None => p.push(0),
                Some(e) => {
                    p.push(1);
                    put_str(&mut p, e);
                }
            }
            p.extend(r.wall_s.to_bits().to_le_bytes());
            p.extend(r.seed.to_le_bytes());
            p.extend(r.repeat.to_le_bytes());
            match &r.diverged {
                None => p.push(0),
                Some(d) => {
                    p.push(1);
                    p.extend(d.time_s.to_bits().to_le_bytes());
                    p.extend(d.step.to_le_bytes());
                    put_str(&mut p, &d.location);
                }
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
                        put_str(&mut p, s);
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
            put_str(&mut p, &w.id);
            p.extend((w.waves.len() as u32).to_le_bytes());
            for l in &w.waves {
                p.extend((l.len() as u32).to_le_bytes());
                for x in l {
                    p.extend(x.to_bits().to_le_bytes());
                }
            }
        }
    }
    let mut out = Vec::with_capacity(p.len() + 8);
    out.extend(JOURNAL_MAGIC);
    out.extend((p.len() as u32).to_le_bytes());
    out.extend(p);
    out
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
    match c.u8()? {
        1 => {
            let index = c.u64()?;
            let id = c.str()?;
            let status = Status::from_code(c.u8()?)?;
            let error = if c.u8()? == 1 { Some(c.str()?) } else { None };
            let wall_s = f64::from_bits(c.u64()?);
            let seed = c.u64()?;
            let repeat = c.u32()?;
            let diverged = match c.u8()? {
                0 => None,
                1 => Some(Divergence {
                    time_s: f64::from_bits(c.u64()?),
                    step: c.u64()?,
                    location: c.str()?,
                }),
                _ => return None,
            };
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
            Some(JournalRecord::Case(CaseRow {
                index,
                id,
                status,
                error,
                wall_s,
                seed,
                repeat,
                diverged,
                axes,
                features,
            }))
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

/// An append-only file of finished rows (`.journal-<shard>-<seq>.bin`): each record is
/// `GSJ1`, a little-endian u32 length and the encoded row.
pub struct Journal {
    path: PathBuf,
    file: File,
    last_sync: Instant,
}

impl Journal {
    /// Creates (truncates) a journal.
    pub fn create(path: &Path) -> Result<Journal, SweepError> {
        let file = File::create(path).map_err(|e| SweepError::io(path, e))?;
        Ok(Journal { path: path.to_path_buf(), file, last_sync: Instant::now() })
    }

    /// Appends a record with one `write` call: it reaches the operating system at once, so a
    /// killed process loses nothing written; it is fsynced at most every 2 s, so a machine crash
    /// loses at most that much.
    pub fn append(&mut self, rec: &JournalRecord) -> Result<(), SweepError> {
        use std::io::Write;
        self.file.write_all(&encode(rec)).map_err(|e| SweepError::io(&self.path, e))?;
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

/// The complete records of a journal, in order; a torn or damaged tail (the process died
/// mid-write) ends the list.
pub fn read_journal(path: &Path) -> Result<Vec<JournalRecord>, SweepError> {
    let bytes = fs::read(path).map_err(|e| SweepError::io(path, e))?;
    let mut out = Vec::new();
    let mut rest = &bytes[..];
    while rest.len() >= 8 && &rest[..4] == JOURNAL_MAGIC {
        let n = u32::from_le_bytes(rest[4..8].try_into().expect("4 bytes")) as usize;
        let Some(payload) = rest.get(8..8 + n) else { break };
        match decode(payload) {
            Some(r) => out.push(r),
            None => break,
        }
        rest = &rest[8 + n..];
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn journal_round_trip_and_torn_tail() {
        let dir = std::env::temp_dir().join(format!("gearsim-journal-test-{}", std::process::id()));
        fs::create_dir_all(&dir).unwrap();
        let path = dir.join(super::super::parts::journal_name("0of1", 0));
        let case = CaseRow {
            index: 7,
            id: "abc".into(),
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
        j.append(&JournalRecord::Case(CaseRow { index: 8, ..case.clone() })).unwrap();
        drop(j);
        let back = read_journal(&path).unwrap();
        assert_eq!(back.len(), 3);
        assert_eq!(back[0], JournalRecord::Wave(wave));
        match &back[1] {
            JournalRecord::Case(r) => {
                assert_eq!(r.axes, case.axes);
                let f = r.features.as_ref().unwrap();
                assert!(f[1].is_nan() && f[2].to_bits() == (-0.0f64).to_bits());
            }
            other => panic!("{other:?}"),
        }
        // A torn last record is dropped, the others are kept.
        let bytes = fs::read(&path).unwrap();
        fs::write(&path, &bytes[..bytes.len() - 5]).unwrap();
        assert_eq!(read_journal(&path).unwrap().len(), 2);
        fs::remove_dir_all(&dir).unwrap();
    }
}
