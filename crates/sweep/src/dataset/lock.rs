//! Locks of a dataset directory, safe on a shared file system: a lock is a file created with
//! `O_CREAT | O_EXCL` (`create_new`, atomic on local file systems and NFSv3+) that names its
//! holder (host, pid, process start time, start time, what it does). No `flock`: it is not
//! honoured across the nodes of many shared file systems.
//!
//! * `_locks/<I>of<N>.lock`: the one writer of shard I/N (a second run of the shard refuses);
//! * `_locks/merge.lock`: `gearsim merge`, and anything that rewrites parts shared by all
//!   shards (compaction, `--retry-failed` on compacted parts).
//!
//! A holder refreshes its lock's modification time every [`HEARTBEAT`]. A lock is stale, and
//! is taken over with a message, when its holder is on this host and its process is gone (or
//! the pid now belongs to another process), or when its heartbeat is older than
//! [`STALE_AFTER`] (a holder on a node that died). `--break-lock` takes over any lock.

use std::fs::{self, File, OpenOptions};
use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::{Duration, SystemTime, UNIX_EPOCH};

use super::parts::{host_name, unique_tmp};
use crate::error::{LockHolder, SweepError};

/// How often a holder refreshes its lock.
pub const HEARTBEAT: Duration = Duration::from_secs(30);
/// A lock whose heartbeat is older than this is stale (its holder died on another node).
pub const STALE_AFTER: Duration = Duration::from_secs(600);

/// A held lock; a thread refreshes its heartbeat; dropping it removes the lock file (if it is
/// still ours).
#[derive(Debug)]
pub struct Lock {
    path: PathBuf,
    holder: LockHolder,
    beat: Option<std::sync::mpsc::Sender<()>>,
}

/// How a lock was taken.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Taken {
    /// The lock was free.
    Free,
    /// A stale lock of this holder was taken over (say why).
    Stale(LockHolder, String),
    /// `--break-lock` took over this holder's lock.
    Broken(LockHolder),
}

impl Taken {
    /// A sentence on how the `what` lock was taken, unless it was free.
    pub fn note(&self, what: &str) -> Option<String> {
        match self {
            Taken::Free => None,
            Taken::Stale(h, why) => Some(format!("took over the stale {what} lock of {h}: {why}")),
            Taken::Broken(h) => Some(format!("--break-lock: took over the {what} lock of {h}")),
        }
    }
}

fn now_secs() -> u64 {
    SystemTime::now().duration_since(UNIX_EPOCH).map_or(0, |d| d.as_secs())
}

/// The start time of process `pid` on this host (clock ticks since boot), if it exists.
fn process_start(pid: u32) -> Option<u64> {
    let stat = fs::read_to_string(format!("/proc/{pid}/stat")).ok()?;
    // Fields after the command name, which is in parentheses and may hold spaces.
    let rest = &stat[stat.rfind(')')? + 1..];
    rest.split_whitespace().nth(19)?.parse().ok()
}

/// Why a lock of `holder` whose file was last touched at `mtime` is stale, if it is.
fn stale_reason(holder: &LockHolder, mtime: Option<SystemTime>) -> Option<String> {
    if holder.host == host_name() {
        match process_start(holder.pid) {
            None => {
                return Some(format!("process {} no longer runs on {}", holder.pid, holder.host));
            }
            Some(s) if holder.process_start != 0 && s != holder.process_start => {
                return Some(format!(
                    "pid {} on {} is now another process",
                    holder.pid, holder.host
                ));
            }
            // On this host the process is alive: trust it over an old heartbeat.
            Some(_) => return None,
        }
    }
    let age = mtime.and_then(|t| SystemTime::now().duration_since(t).ok())?;
    (age > STALE_AFTER).then(|| {
        format!(
            "its last heartbeat is {} s old (more than {} s)",
            age.as_secs(),
            STALE_AFTER.as_secs()
        )
    })
}

/// The holder recorded in a lock file; `None` while its creator has not written it yet.
fn read_holder(path: &Path) -> Option<LockHolder> {
    serde_json::from_str(&fs::read_to_string(path).ok()?).ok()
}

impl Lock {
    /// Takes the lock at `path` for `what`; `break_lock` takes over a live lock too.
    pub fn acquire(path: &Path, what: &str, break_lock: bool) -> Result<(Lock, Taken), SweepError> {
        if let Some(d) = path.parent() {
            crate::safe_io::ensure_dir(d)?;
        }
        let me = LockHolder {
            host: host_name(),
            pid: std::process::id(),
            started_unix: now_secs(),
            process_start: process_start(std::process::id()).unwrap_or(0),
            what: what.to_string(),
        };
        let mut taken = Taken::Free;
        for _ in 0..20 {
            match OpenOptions::new().write(true).create_new(true).open(path) {
                Ok(mut file) => {
                    let text = serde_json::to_string_pretty(&me).expect("holder serialises");
                    file.write_all(text.as_bytes())
                        .and_then(|_| file.sync_all())
                        .map_err(|e| SweepError::io(path, e))?;
                    let beat = heartbeat(file);
                    return Ok((
                        Lock { path: path.to_path_buf(), holder: me, beat: Some(beat) },
                        taken,
                    ));
                }
                Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => {}
                Err(e) => return Err(SweepError::io(path, e)),
            }
            let mtime = fs::metadata(path).and_then(|m| m.modified()).ok();
            let Some(holder) = read_holder(path) else {
                // Created an instant ago and not written yet, or written by a dead process.
                let age = mtime.and_then(|t| SystemTime::now().duration_since(t).ok());
                if age.is_some_and(|a| a > Duration::from_secs(5)) || break_lock {
                    take_over(path, None)?;
                } else {
                    std::thread::sleep(Duration::from_millis(50));
                }
                continue;
            };
            let reason = stale_reason(&holder, mtime);
            match (reason, break_lock) {
                (Some(why), _) => taken = Taken::Stale(holder.clone(), why),
                (None, true) => taken = Taken::Broken(holder.clone()),
                (None, false) => {
                    return Err(SweepError::Locked {
                        lock: path.to_path_buf(),
                        advice: format!(
                            "it is running now. If it is not (its node died), its lock goes stale {} s after its last heartbeat, or rerun with --break-lock",
                            STALE_AFTER.as_secs()
                        ),
                        holder,
                    });
                }
            }
            take_over(path, Some(&holder))?;
        }
        Err(SweepError::data(path, "could not take the lock: it keeps changing hands"))
    }

    /// The lock file.
    pub fn path(&self) -> &Path {
        &self.path
    }
}

/// A thread that refreshes the lock file's modification time every [`HEARTBEAT`] until the
/// returned sender is dropped.
fn heartbeat(file: File) -> std::sync::mpsc::Sender<()> {
    let (tx, rx) = std::sync::mpsc::channel::<()>();
    std::thread::Builder::new()
        .name("lock-heartbeat".into())
        .spawn(move || {
            while let Err(std::sync::mpsc::RecvTimeoutError::Timeout) = rx.recv_timeout(HEARTBEAT) {
                // A failed heartbeat only shortens the time before others may call the lock stale.
                let _ = file.set_modified(SystemTime::now());
            }
        })
        .expect("spawn the lock heartbeat thread");
    tx
}

impl Drop for Lock {
    fn drop(&mut self) {
        self.beat.take();
        // Only our own lock: after a takeover by --break-lock the file is someone else's.
        if read_holder(&self.path).as_ref() == Some(&self.holder) {
            let _ = fs::remove_file(&self.path);
        }
    }
}

/// Removes the lock at `path` if it still holds `judged` (the holder found stale or broken):
/// it is first renamed to a unique name, so of two processes taking over at once only one
/// removes it, and a lock that changed hands in between is put back.
fn take_over(path: &Path, judged: Option<&LockHolder>) -> Result<(), SweepError> {
    let tomb = unique_tmp(path);
    match fs::rename(path, &tomb) {
        Ok(()) => {}
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(()),
        Err(e) => return Err(SweepError::io(path, e)),
    }
    if read_holder(&tomb).as_ref() != judged {
        // Not the lock we judged: restore it unless a new one is already in place.
        let _ = fs::hard_link(&tomb, path);
    }
    let _ = fs::remove_file(&tomb);
    Ok(())
}

/// The holder of the lock at `path` if the lock is live (exists and is not stale).
pub fn live_holder(path: &Path) -> Option<LockHolder> {
    let holder = read_holder(path)?;
    let mtime = fs::metadata(path).and_then(|m| m.modified()).ok();
    stale_reason(&holder, mtime).is_none().then_some(holder)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn one_holder_at_a_time_and_stale_locks_are_taken_over() {
        let dir = std::env::temp_dir().join(format!("gearsim-lock-test-{}", std::process::id()));
        let _ = fs::remove_dir_all(&dir);
        let path = dir.join("_locks/0of1.lock");
        let (a, taken) = Lock::acquire(&path, "sweep shard 0/1", false).unwrap();
        assert_eq!(taken, Taken::Free);
        let e = Lock::acquire(&path, "sweep shard 0/1", false).unwrap_err().to_string();
        assert!(
            e.contains("sweep shard 0/1") && e.contains(&format!("pid {}", std::process::id())),
            "{e}"
        );
        assert!(e.contains("--break-lock") && e.contains("600 s"), "{e}");
        assert_eq!(live_holder(&path).unwrap().pid, std::process::id());
        drop(a);
        assert!(!path.exists(), "dropping the lock removes it");
        // A lock of a process that no longer exists on this host is stale.
        let dead = LockHolder {
            host: host_name(),
            pid: u32::MAX - 7,
            started_unix: 0,
            process_start: 1,
            what: "sweep shard 0/1".into(),
        };
        fs::write(&path, serde_json::to_string(&dead).unwrap()).unwrap();
        assert!(live_holder(&path).is_none());
        let (b, taken) = Lock::acquire(&path, "sweep shard 0/1", false).unwrap();
        assert!(
            matches!(&taken, Taken::Stale(h, why) if h.pid == dead.pid && why.contains("no longer runs")),
            "{taken:?}"
        );
        // --break-lock takes over a live lock.
        let (c, taken) = Lock::acquire(&path, "merge", true).unwrap();
        assert!(matches!(taken, Taken::Broken(_)), "{taken:?}");
        drop(b);
        assert!(path.exists(), "the old holder does not remove the new holder's lock");
        drop(c);
        assert!(!path.exists());
        fs::remove_dir_all(&dir).unwrap();
    }
}
