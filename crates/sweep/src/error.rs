//! The sweep crate's errors: [`SpecError`] for a spec that cannot be used (file, line, column,
//! field and what is allowed) and [`SweepError`] for everything that can go wrong while running,
//! merging or verifying a dataset. Variants carry the paths and numbers that explain them; the
//! messages say what to do.

use std::path::{Path, PathBuf};

/// A spec that cannot be used, with where and why. Nothing has been written when it is returned.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{}", self.render())]
pub struct SpecError {
    /// Spec file.
    pub file: String,
    /// 1-based line (0: no position).
    pub line: usize,
    /// 1-based column.
    pub col: usize,
    /// The field concerned as a dotted path (`design.0.axes.defect_size`, `sim.dt_s`).
    pub field: String,
    /// What is wrong and what is allowed.
    pub message: String,
}

impl SpecError {
    fn render(&self) -> String {
        let place = if self.line > 0 {
            format!("{}:{}:{}", self.file, self.line, self.col)
        } else {
            self.file.clone()
        };
        if self.field.is_empty() {
            format!("{place}: {}", self.message)
        } else {
            format!("{place}: `{}`: {}", self.field, self.message)
        }
    }
}

/// `YYYY-MM-DD HH:MM:SS UTC` of seconds since 1970.
pub(crate) fn format_unix(t: u64) -> String {
    let (days, secs) = (t / 86_400, t % 86_400);
    // Civil from days (Howard Hinnant's algorithm), proleptic Gregorian, UTC.
    let z = days as i64 + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z.rem_euclid(146_097);
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    let y = yoe + era * 400 + i64::from(m <= 2);
    format!("{y:04}-{m:02}-{d:02} {:02}:{:02}:{:02} UTC", secs / 3600, secs % 3600 / 60, secs % 60)
}

/// Who holds a lock of a dataset directory (the content of its lock file).
#[derive(Debug, Clone, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LockHolder {
    /// Host name of the holder.
    pub host: String,
    /// Process id on that host.
    pub pid: u32,
    /// When it took the lock (seconds since 1970).
    pub started_unix: u64,
    /// Start time of the process on its host (Linux clock ticks since boot; 0 when unknown),
    /// so a reused pid is not mistaken for the holder.
    pub process_start: u64,
    /// What it is doing (`sweep shard 0/4`, `merge`).
    pub what: String,
}

impl std::fmt::Display for LockHolder {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "{} (pid {} on host {}, since {})",
            self.what,
            self.pid,
            self.host,
            format_unix(self.started_unix)
        )
    }
}

/// Errors of the sweep crate.
#[derive(Debug, thiserror::Error)]
pub enum SweepError {
    /// The spec is invalid (nothing was written).
    #[error(transparent)]
    Spec(#[from] SpecError),
    /// A file could not be read or written.
    #[error("{}: {error}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The error (in the message, not a `source`, so that a chain prints it once).
        error: std::io::Error,
    },
    /// A file's contents are not what the dataset format expects.
    #[error("{what}: {message}")]
    Data {
        /// The file or step.
        what: String,
        /// What is wrong.
        message: String,
    },
    /// `--out` holds the dataset of another spec.
    #[error(
        "{} holds the dataset of another spec (`{found_name}`, spec hash {found_hash}); this spec (`{name}`) hashes to {hash}: use another --out directory",
        dir.display()
    )]
    OtherSpec {
        /// The dataset directory.
        dir: PathBuf,
        /// Name of the spec stored there.
        found_name: String,
        /// Its hash.
        found_hash: String,
        /// Name of this spec.
        name: String,
        /// Hash of this spec.
        hash: String,
    },
    /// A part file carries another spec hash than the dataset's.
    #[error(
        "{} was written by another spec (spec hash {}, this spec {expected})",
        path.display(),
        found.as_deref().unwrap_or("none")
    )]
    PartOfAnotherSpec {
        /// The part.
        path: PathBuf,
        /// Its spec hash, if any.
        found: Option<String>,
        /// The dataset's.
        expected: String,
    },
    /// `--out` is a non-empty directory that is not a gearsim dataset.
    #[error(
        "{} is not empty and holds no gearsim dataset (no _spec.json; found `{entry}`): use an empty or new --out directory",
        dir.display()
    )]
    NotADataset {
        /// The directory.
        dir: PathBuf,
        /// One entry that is not part of a dataset.
        entry: String,
    },
    /// The shard already has rows and `--resume` was not given.
    #[error(
        "{} already holds {held} of the {selected} cases of shard {shard}: pass --resume to run only the rest, or use another --out",
        dir.display()
    )]
    AlreadyHolds {
        /// The dataset directory.
        dir: PathBuf,
        /// Cases of the shard present.
        held: u64,
        /// Cases of the shard.
        selected: u64,
        /// The shard (`I/N`).
        shard: String,
    },
    /// `--threads` out of range.
    #[error("--threads {requested}: must be in 1..={max}")]
    Threads {
        /// As given.
        requested: usize,
        /// Most allowed.
        max: usize,
    },
    /// The worker pool could not start.
    #[error("cannot start {threads} worker threads: {message}")]
    ThreadPool {
        /// Threads asked for.
        threads: usize,
        /// Why.
        message: String,
    },
    /// Compaction refused: the dataset is not clean.
    #[error(
        "cannot compact {}: {duplicates} duplicate and {unexpected} unexpected cases, {damaged} damaged parts, {running} running shards, {waveform_problems} waveform rows that do not follow their case (see `gearsim merge` without --compact)",
        dir.display()
    )]
    CompactRefused {
        /// The dataset directory.
        dir: PathBuf,
        /// Duplicate cases.
        duplicates: usize,
        /// Rows of another spec or index.
        unexpected: usize,
        /// Parts that fail their digest check.
        damaged: usize,
        /// Shards running now.
        running: usize,
        /// Orphan, missing or duplicate waveform rows.
        waveform_problems: usize,
    },
    /// Another process holds a lock of the dataset.
    #[error("{} is held by {holder}: {advice}", lock.display())]
    Locked {
        /// The lock file.
        lock: PathBuf,
        /// Its holder.
        holder: LockHolder,
        /// What to do.
        advice: String,
    },
    /// The cases need more memory than the machine (or `[run] memory_limit_gb`) allows.
    #[error(transparent)]
    Memory(#[from] crate::memory::MemoryError),
    /// `gearsim features`: the source dataset cannot give its features again from its stored
    /// waveforms.
    #[error("cannot recompute features from {}: {message}", dir.display())]
    Refeature {
        /// The source dataset.
        dir: PathBuf,
        /// Why, and what would make it possible.
        message: String,
    },
    /// A symbolic link where gearsim writes, moves or reads a file or folder of its own.
    #[error(
        "{} is a symbolic link{}: gearsim never writes, moves or reads through one; remove the link or choose another path",
        path.display(),
        target.as_ref().map(|t| format!(" (to {})", t.display())).unwrap_or_default()
    )]
    Link {
        /// The link.
        path: PathBuf,
        /// Where it points, if readable.
        target: Option<PathBuf>,
    },
    /// Something other than a regular file (a FIFO, a device, a folder) where a file is expected.
    #[error("{} is {kind}, not {expected}: refused without opening it", path.display())]
    NotRegular {
        /// The path.
        path: PathBuf,
        /// What it is.
        kind: &'static str,
        /// What was expected.
        expected: &'static str,
    },
    /// A dataset whose parts or manifests fail their check (named, with why), read by a command
    /// that would otherwise give output computed from changed data.
    #[error(
        "{} is damaged: {}{}; `gearsim verify` lists the damage, `gearsim sweep --resume` reruns the cases{}",
        dir.display(),
        parts.iter().take(5).map(|(p, why)| format!("{}: {why}", p.display())).collect::<Vec<_>>().join("; "),
        if parts.len() > 5 { format!("; ... {} more", parts.len() - 5) } else { String::new() },
        advice
    )]
    Damaged {
        /// The dataset.
        dir: PathBuf,
        /// The damaged files and why.
        parts: Vec<(PathBuf, String)>,
        /// What else the command offers (`, or pass --skip-damaged ...`).
        advice: String,
    },
    /// A case could not be resolved from the spec (cannot happen after validation).
    #[error("case {index}: {message}")]
    Case {
        /// Case index.
        index: u64,
        /// Why.
        message: String,
    },
}

impl SweepError {
    /// An I/O error on `path`.
    pub fn io(path: &Path, source: std::io::Error) -> Self {
        SweepError::Io { path: path.to_path_buf(), error: source }
    }

    /// A data error about `what` (a path or a step).
    pub fn data(what: impl AsRef<Path>, message: impl std::fmt::Display) -> Self {
        SweepError::Data { what: what.as_ref().display().to_string(), message: message.to_string() }
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn unix_times_read_as_utc_dates() {
        assert_eq!(super::format_unix(0), "1970-01-01 00:00:00 UTC");
        assert_eq!(super::format_unix(1_700_000_000), "2023-11-14 22:13:20 UTC");
    }
}
