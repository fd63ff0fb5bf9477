//! The one way every command writes a file, and the one way it opens a file of a dataset.
//!
//! Writing ([`write_atomic`], [`create_tmp`] then [`publish`]): the bytes go to a temporary
//! file beside the target (a name no other process uses, created new: never an existing file
//! or link), are fsynced, then renamed over the target and the folder fsynced, so a reader
//! sees the old file or the new one and a full disk leaves no half-written file. A target that
//! is a symbolic link is refused, naming it: a dataset someone hands you cannot make gearsim
//! overwrite a file outside it. Folders of a dataset are made by [`ensure_dir`], which refuses
//! a link where a folder is expected, so nothing is moved or written through one either.
//!
//! Reading ([`open_regular`], [`read_regular`]): the path's own metadata is looked at *before*
//! it is opened (`symlink_metadata`, which does not follow a link): a symbolic link, a FIFO, a
//! device, a socket or a folder where a file of the dataset is expected is refused by name
//! (opening a FIFO would wait forever for a writer). The file opened is checked again to be a
//! regular file.

use std::fs::{self, File, OpenOptions};
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

use crate::error::SweepError;

/// What a file system entry is, in words, when it is not a regular file.
fn kind_of(ft: fs::FileType) -> &'static str {
    #[cfg(unix)]
    {
        use std::os::unix::fs::FileTypeExt;
        if ft.is_fifo() {
            return "a FIFO (named pipe)";
        }
        if ft.is_block_device() || ft.is_char_device() {
            return "a device";
        }
        if ft.is_socket() {
            return "a socket";
        }
    }
    if ft.is_symlink() {
        "a symbolic link"
    } else if ft.is_dir() {
        "a folder"
    } else {
        "not a regular file"
    }
}

/// Refuses `path` if it is a symbolic link (an absent path is fine).
pub fn refuse_link(path: &Path) -> Result<(), SweepError> {
    match fs::symlink_metadata(path) {
        Ok(m) if m.file_type().is_symlink() => {
            Err(SweepError::Link { path: path.to_path_buf(), target: fs::read_link(path).ok() })
        }
        _ => Ok(()),
    }
}

/// Creates the folder `dir` (one level; its parent must exist, or be made by an earlier call)
/// unless it is one already; refuses a symbolic link or a file in its place.
pub fn ensure_dir(dir: &Path) -> Result<(), SweepError> {
    match fs::symlink_metadata(dir) {
        Ok(m) if m.file_type().is_symlink() => {
            Err(SweepError::Link { path: dir.to_path_buf(), target: fs::read_link(dir).ok() })
        }
        Ok(m) if m.is_dir() => Ok(()),
        Ok(m) => Err(SweepError::NotRegular {
            path: dir.to_path_buf(),
            kind: kind_of(m.file_type()),
            expected: "a folder",
        }),
        Err(_) => match fs::create_dir_all(dir) {
            Ok(()) => refuse_link(dir),
            Err(e) => Err(SweepError::io(dir, e)),
        },
    }
}

/// This machine's host name (for temporary file names and lock holders).
pub fn host_name() -> String {
    fs::read_to_string("/proc/sys/kernel/hostname")
        .ok()
        .map(|s| s.trim().to_string())
        .filter(|s| !s.is_empty())
        .or_else(|| std::env::var("HOSTNAME").ok())
        .unwrap_or_else(|| "localhost".into())
}

/// A temporary name beside `path` that no other process (on any host) uses.
pub fn unique_tmp(path: &Path) -> PathBuf {
    static COUNTER: AtomicU64 = AtomicU64::new(0);
    let dir = path.parent().unwrap_or(Path::new("."));
    let n = COUNTER.fetch_add(1, Ordering::Relaxed);
    dir.join(format!(
        ".{}.{}.{}.{n}.tmp",
        path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default(),
        host_name(),
        std::process::id()
    ))
}

/// Fsyncs a directory so a rename in it is durable.
pub fn sync_dir(dir: &Path) -> Result<(), SweepError> {
    File::open(dir).and_then(|f| f.sync_all()).map_err(|e| SweepError::io(dir, e))
}

/// Creates the temporary file `tmp` new: whatever is at that name first (a file left by a
/// killed run, a link someone planted) is removed, never written through.
pub fn create_tmp(tmp: &Path) -> Result<File, SweepError> {
    match fs::symlink_metadata(tmp) {
        Ok(m) if m.is_dir() => {
            return Err(SweepError::NotRegular {
                path: tmp.to_path_buf(),
                kind: "a folder",
                expected: "a temporary file",
            });
        }
        Ok(_) => fs::remove_file(tmp).map_err(|e| SweepError::io(tmp, e))?,
        Err(_) => {}
    }
    OpenOptions::new().write(true).create_new(true).open(tmp).map_err(|e| SweepError::io(tmp, e))
}

/// Renames the complete, fsynced temporary file `tmp` over `path` (refused, and `tmp`
/// removed, when `path` is a symbolic link) and fsyncs the folder.
pub fn publish(tmp: &Path, path: &Path) -> Result<(), SweepError> {
    if let Err(e) = refuse_link(path) {
        let _ = fs::remove_file(tmp);
        return Err(e);
    }
    fs::rename(tmp, path).map_err(|e| {
        let _ = fs::remove_file(tmp);
        SweepError::io(path, e)
    })?;
    sync_dir(path.parent().filter(|p| !p.as_os_str().is_empty()).unwrap_or(Path::new(".")))
}

/// Fsyncs a temporary file another library wrote (a figure's encoder), then [`publish`]es it.
pub fn sync_and_publish(tmp: &Path, path: &Path) -> Result<(), SweepError> {
    File::open(tmp).and_then(|f| f.sync_all()).map_err(|e| SweepError::io(tmp, e))?;
    publish(tmp, path)
}

/// Writes `bytes` to `path` atomically: a new temporary file beside it, fsync, rename, fsync of
/// the folder. A `path` that is a symbolic link is refused, naming it.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), SweepError> {
    refuse_link(path)?;
    let tmp = unique_tmp(path);
    {
        let mut f = create_tmp(&tmp)?;
        if let Err(e) = f.write_all(bytes).and_then(|_| f.sync_all()) {
            drop(f);
            let _ = fs::remove_file(&tmp);
            return Err(SweepError::io(&tmp, e));
        }
    }
    publish(&tmp, path)
}

/// Why `path` is not a file a dataset may hold, in words without the path (`None`: a regular
/// file, or absent), looked at without opening it.
pub fn irregular(path: &Path) -> Option<String> {
    let m = fs::symlink_metadata(path).ok()?;
    if m.file_type().is_symlink() {
        let to = fs::read_link(path).map(|t| format!(" (to {})", t.display())).unwrap_or_default();
        return Some(format!("a symbolic link{to}, not a regular file: never followed"));
    }
    (!m.is_file()).then(|| {
        format!("{}, not a regular file: refused without opening it", kind_of(m.file_type()))
    })
}

/// Refuses `path`, by name and without opening it, unless it is a regular file (not a link,
/// FIFO, device, socket or folder; an absent path is an I/O error naming it).
pub fn check_regular(path: &Path) -> Result<(), SweepError> {
    let m = fs::symlink_metadata(path).map_err(|e| SweepError::io(path, e))?;
    if m.file_type().is_symlink() {
        return Err(SweepError::Link {
            path: path.to_path_buf(),
            target: fs::read_link(path).ok(),
        });
    }
    if !m.is_file() {
        return Err(SweepError::NotRegular {
            path: path.to_path_buf(),
            kind: kind_of(m.file_type()),
            expected: "a regular file",
        });
    }
    Ok(())
}

/// Opens a file of a dataset for reading: refused, by name and without opening it, unless it
/// is a regular file ([`check_regular`]).
pub fn open_regular(path: &Path) -> Result<File, SweepError> {
    check_regular(path)?;
    let f = File::open(path).map_err(|e| SweepError::io(path, e))?;
    // Swapped between the look and the open: refuse what was opened.
    let m = f.metadata().map_err(|e| SweepError::io(path, e))?;
    if !m.is_file() {
        return Err(SweepError::NotRegular {
            path: path.to_path_buf(),
            kind: kind_of(m.file_type()),
            expected: "a regular file",
        });
    }
    Ok(f)
}

/// A dataset file's bytes, read through [`open_regular`].
pub fn read_regular(path: &Path) -> Result<Vec<u8>, SweepError> {
    use std::io::Read;
    let mut f = open_regular(path)?;
    let mut out = Vec::new();
    f.read_to_end(&mut out).map_err(|e| SweepError::io(path, e))?;
    Ok(out)
}

#[cfg(all(test, unix))]
mod tests {
    use super::*;

    #[test]
    fn links_are_refused_and_never_written_through() {
        let d = std::env::temp_dir().join(format!("gearsim-safe-io-{}", std::process::id()));
        let _ = fs::remove_dir_all(&d);
        fs::create_dir_all(&d).unwrap();
        let victim = d.join("victim.txt");
        fs::write(&victim, "precious").unwrap();
        let link = d.join("out.html");
        std::os::unix::fs::symlink(&victim, &link).unwrap();
        let e = write_atomic(&link, b"x").unwrap_err().to_string();
        assert!(e.contains("out.html") && e.contains("symbolic link"), "{e}");
        assert_eq!(fs::read_to_string(&victim).unwrap(), "precious");
        assert!(open_regular(&link).unwrap_err().to_string().contains("symbolic link"));
        assert!(ensure_dir(&link).is_err());
        // A planted temporary name is removed, not written through.
        let tmp = d.join(".t.tmp");
        std::os::unix::fs::symlink(&victim, &tmp).unwrap();
        drop(create_tmp(&tmp).unwrap());
        assert_eq!(fs::read_to_string(&victim).unwrap(), "precious");
        write_atomic(&d.join("new.txt"), b"ok").unwrap();
        assert_eq!(read_regular(&d.join("new.txt")).unwrap(), b"ok");
        assert!(open_regular(&d).unwrap_err().to_string().contains("a folder"));
        fs::remove_dir_all(&d).unwrap();
    }
}
