//! The single writer of a run: it journals every finished row at once and writes a sorted part
//! (waveforms first, cases last) when the part is full, old enough, or the run ends.

use std::fs;
use std::time::{Duration, Instant};

use crate::dataset::parts::{write_case_part, write_wave_part};
use crate::dataset::{CaseRow, DatasetDir, Journal, JournalRecord, Layout, Table, WaveRow};
use crate::error::SweepError;
use crate::spec::Sweep;

/// Most waveform bytes held before a part is closed.
const MAX_WAVE_BYTES: usize = 256 << 20;

/// The writer's state.
pub(crate) struct Writer<'a> {
    pub sweep: &'a Sweep,
    pub layout: &'a Layout,
    pub dir: &'a DatasetDir,
    /// File-name label of the shard (`0of3`).
    pub label: String,
    /// The shard as stored in part metadata (`0/3`).
    pub shard: String,
    pub seq: u64,
    pub row_group: usize,
    pub rows_per_part: usize,
    pub part_interval: Duration,
    rows: Vec<CaseRow>,
    waves: Vec<WaveRow>,
    wave_bytes: usize,
    journal: Option<Journal>,
    first_at: Option<Instant>,
    /// Time spent writing.
    pub busy: Duration,
    /// Parts written.
    pub parts: usize,
}

impl<'a> Writer<'a> {
    /// A writer of shard `label` starting at part `seq`.
    pub fn new(
        sweep: &'a Sweep,
        layout: &'a Layout,
        dir: &'a DatasetDir,
        label: String,
        shard: String,
        seq: u64,
    ) -> Self {
        let run = &sweep.run;
        Writer {
            sweep,
            layout,
            dir,
            label,
            shard,
            seq,
            row_group: run.row_group_cases,
            rows_per_part: run.rows_per_part,
            part_interval: Duration::from_secs_f64(run.part_interval_s),
            rows: Vec::new(),
            waves: Vec::new(),
            wave_bytes: 0,
            journal: None,
            first_at: None,
            busy: Duration::ZERO,
            parts: 0,
        }
    }

    /// Journals a finished case and keeps it for the current part.
    pub fn push(&mut self, row: CaseRow, wave: Option<WaveRow>) -> Result<(), SweepError> {
        let t0 = Instant::now();
        if self.journal.is_none() {
            self.journal = Some(Journal::create(&self.dir.journal_path(&self.label, self.seq))?);
            self.first_at = Some(Instant::now());
        }
        let journal = self.journal.as_mut().expect("journal");
        // The waveform row first: a case row in the journal means the case is complete.
        if let Some(w) = wave {
            self.wave_bytes += w.waves.iter().map(|x| x.len() * 4).sum::<usize>();
            let rec = JournalRecord::Wave(w);
            journal.append(&rec)?;
            let JournalRecord::Wave(w) = rec else { unreachable!() };
            self.waves.push(w);
        }
        let rec = JournalRecord::Case(row);
        journal.append(&rec)?;
        let JournalRecord::Case(row) = rec else { unreachable!() };
        self.rows.push(row);
        if self.rows.len() >= self.rows_per_part || self.wave_bytes >= MAX_WAVE_BYTES {
            self.roll()?;
        }
        self.busy += t0.elapsed();
        Ok(())
    }

    /// Closes the part if its first row has waited `part_interval`.
    pub fn tick(&mut self) -> Result<(), SweepError> {
        if self.first_at.is_some_and(|t| t.elapsed() >= self.part_interval) {
            let t0 = Instant::now();
            self.roll()?;
            self.busy += t0.elapsed();
        }
        Ok(())
    }

    /// Writes the buffered rows as part `seq`, records both files (with their digests) in the
    /// shard manifest, publishes them (waveforms first, cases last), then drops the journal.
    pub fn roll(&mut self) -> Result<(), SweepError> {
        if self.rows.is_empty() {
            return Ok(());
        }
        let mut written = Vec::new();
        if self.layout.waves.is_some() && !self.waves.is_empty() {
            let path = self.dir.part_path(Table::Waveforms, &self.label, self.seq);
            let w =
                write_wave_part(&path, self.layout, &mut self.waves, &self.shard, self.row_group)?;
            written.push((Table::Waveforms, w));
        }
        let path = self.dir.part_path(Table::Cases, &self.label, self.seq);
        let w = write_case_part(&path, self.layout, &mut self.rows, &self.shard, self.row_group)?;
        written.push((Table::Cases, w));
        crate::fault::point("writer.before-commit");
        self.dir.commit_parts(self.sweep, &self.label, written)?;
        crate::fault::point("writer.before-journal-removal");
        if let Some(j) = self.journal.take() {
            let p = j.path().to_path_buf();
            drop(j);
            fs::remove_file(&p).map_err(|e| SweepError::io(&p, e))?;
        }
        self.rows.clear();
        self.waves.clear();
        self.wave_bytes = 0;
        self.first_at = None;
        self.seq += 1;
        self.parts += 1;
        Ok(())
    }
}
