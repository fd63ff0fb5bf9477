//! Records the git commit the crate is built from (`GEARSIM_GIT_COMMIT`, "unknown" outside a
//! checkout); datasets carry it in their metadata.
//!
//! Cargo reruns a build script when a path it was told to watch changes *or is missing*, so
//! this script only names files that exist: the checkout's `HEAD`, the loose ref `HEAD` points
//! to (or `packed-refs` when the ref is packed) and the `refs/heads` directory (a new loose ref).
//! A plain clone, a worktree (whose `.git` is a file naming its git directory) and a tarball
//! without git then build once and stay fresh until the commit changes. A commit given by the
//! environment (`GEARSIM_GIT_COMMIT`, as CI sets it) is used as is and watches no file.

use std::path::{Path, PathBuf};
use std::process::Command;

fn git(args: &[&str]) -> Option<String> {
    let out = Command::new("git").args(args).output().ok()?;
    out.status.success().then(|| String::from_utf8_lossy(&out.stdout).trim().to_string())
}

/// The files whose change means another commit is checked out, all existing.
fn watched(git_dir: &Path, common_dir: &Path) -> Vec<PathBuf> {
    let mut out = vec![git_dir.join("HEAD")];
    let head = std::fs::read_to_string(git_dir.join("HEAD")).unwrap_or_default();
    if let Some(r) = head.strip_prefix("ref:").map(str::trim) {
        // A branch's ref is in the common directory (shared by all worktrees), loose or packed.
        out.push(common_dir.join(r));
        out.push(common_dir.join("packed-refs"));
        out.push(common_dir.join("refs/heads"));
    }
    out.retain(|p| p.exists());
    out
}

fn main() {
    println!("cargo:rerun-if-changed=build.rs");
    println!("cargo:rerun-if-env-changed=GEARSIM_GIT_COMMIT");
    if let Ok(commit) = std::env::var("GEARSIM_GIT_COMMIT") {
        println!("cargo:rustc-env=GEARSIM_GIT_COMMIT={commit}");
        return;
    }
    let commit = git(&["rev-parse", "HEAD"]).unwrap_or_else(|| "unknown".into());
    println!("cargo:rustc-env=GEARSIM_GIT_COMMIT={commit}");
    let dirs = git(&["rev-parse", "--absolute-git-dir"]).zip(git(&[
        "rev-parse",
        "--path-format=absolute",
        "--git-common-dir",
    ]));
    if let Some((git_dir, common_dir)) = dirs {
        for p in watched(Path::new(&git_dir), Path::new(&common_dir)) {
            println!("cargo:rerun-if-changed={}", p.display());
        }
    }
}
