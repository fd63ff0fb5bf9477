//! The Python package (`python/`, installed with `pip install ./python`) tested from Python:
//! `python/tests` (pytest) checks that `gearsim.simulate` equals `gearsim simulate --out` of
//! this binary to the bit, that `gearsim.sweep` writes this binary's dataset cell by cell,
//! that bad input raises the named exception with this binary's message, and the dataset
//! views (windows, torch, Hugging Face). Skipped with a message when python3, pytest or the
//! installed package is missing, unless `GEARSIM_REQUIRE_PY=1` (as in `.ci/run`, which
//! installs them); then no pytest test may skip either.

use std::path::Path;
use std::process::Command;

#[test]
fn the_python_package_passes_its_pytest_suite() {
    let require = std::env::var("GEARSIM_REQUIRE_PY").is_ok_and(|v| v == "1");
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    // From the repository root: a Python started in python/ would import the sources.
    let probe = Command::new("python3")
        .args(["-c", "import gearsim, pytest; print(gearsim.__file__)"])
        .current_dir(&root)
        .output();
    let probe = match probe {
        Ok(o) => o,
        Err(e) if !require => {
            eprintln!("skipped: no python3 ({e})");
            return;
        }
        Err(e) => panic!("python3: {e}"),
    };
    if !probe.status.success() {
        let why = String::from_utf8_lossy(&probe.stderr);
        assert!(
            !require,
            "GEARSIM_REQUIRE_PY=1 but the gearsim package or pytest is missing: {why}"
        );
        eprintln!(
            "skipped: the gearsim Python package is not installed (pip install ./python): {why}"
        );
        return;
    }
    let o = Command::new("python3")
        .args(["-m", "pytest", "-q", "-p", "no:cacheprovider", "-rs", "python/tests"])
        .current_dir(&root)
        .env("GEARSIM_BIN", env!("CARGO_BIN_EXE_gearsim"))
        .output()
        .expect("python3 -m pytest");
    let text =
        format!("{}{}", String::from_utf8_lossy(&o.stdout), String::from_utf8_lossy(&o.stderr));
    assert!(
        o.status.success(),
        "pytest failed (is the installed package, {}, built from this tree? pip install ./python):\n{text}",
        String::from_utf8_lossy(&probe.stdout).trim()
    );
    let summary = text.lines().rev().find(|l| l.contains(" passed")).unwrap_or_default();
    assert!(summary.contains(" passed"), "{text}");
    assert!(
        !require || !summary.contains("skipped"),
        "GEARSIM_REQUIRE_PY=1 but tests skipped:\n{text}"
    );
    eprintln!("{summary}");
}
