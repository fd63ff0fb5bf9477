//! The indices against an independent implementation: SALib recomputes them from the same
//! sample and outputs (`tests/python/crosscheck_salib.py`), to 1e-10; scipy regenerates the
//! plain Sobol' sequence, bit for bit.
//!
//! The test writes little-endian f64 files of the sample matrices and outputs and a manifest
//! with the Rust indices into a temporary directory, then runs the script on it. Without
//! SALib (or python3) it passes with a "skipped" message, unless `GEARSIM_REQUIRE_PY=1` (set by
//! CI, which installs `tests/python/requirements.txt`), when it fails.

use std::fmt::Write as _;
use std::fs;
use std::path::{Path, PathBuf};
use std::process::Command;

use sensitivity::functions::{g_function, ishigami};
use sensitivity::morris::Design;
use sensitivity::saltelli::Sample;
use sensitivity::sequence::SobolSequence;
use sensitivity::{Options, morris_indices, sobol_indices};

/// Exit status of the script when SALib, scipy or numpy cannot be imported.
const SKIP_STATUS: i32 = 3;

fn write_f64(path: &Path, data: &[f64]) {
    let bytes: Vec<u8> = data.iter().flat_map(|v| v.to_le_bytes()).collect();
    fs::write(path, bytes).expect("write data file");
}

fn scratch_dir() -> PathBuf {
    let dir = std::env::temp_dir().join(format!("gearsim-salib-crosscheck-{}", std::process::id()));
    let _ = fs::remove_dir_all(&dir);
    fs::create_dir_all(&dir).expect("create scratch dir");
    dir
}

/// A JSON number, `null` for NaN (JSON has no NaN); `{:?}` prints the shortest round trip.
fn num(x: f64) -> String {
    if x.is_finite() { format!("{x:?}") } else { "null".into() }
}

fn list(xs: impl Iterator<Item = f64>) -> String {
    format!("[{}]", xs.map(num).collect::<Vec<_>>().join(", "))
}

fn ints(xs: &[usize]) -> String {
    format!("{xs:?}")
}

/// A Sobol' case: the Saltelli sample of `f`, its outputs and the Rust indices.
fn sobol_case(
    dir: &Path,
    name: &str,
    n: u64,
    groups: &[usize],
    second: bool,
    f: &dyn Fn(&[f64]) -> f64,
) -> String {
    let s = Sample::new(n, groups.to_vec(), second, 17).unwrap();
    let mut x = vec![0.0; groups.len()];
    let y: Vec<f64> = (0..s.layout.len())
        .map(|r| {
            s.unit_row_into(r, &mut x);
            f(&x)
        })
        .collect();
    write_f64(&dir.join(format!("{name}_y.f64")), &y);
    let r = sobol_indices(&s.layout, &y, &Options { resamples: 20, ..Options::default() }).unwrap();
    let mut s2 = String::new();
    for ((g, h), e) in &r.s2 {
        let _ = write!(s2, "{}[{g}, {h}, {}]", if s2.is_empty() { "" } else { ", " }, num(e.value));
    }
    format!(
        r#"{{"kind": "sobol", "name": "{name}", "d": {}, "groups": {}, "n": {n}, "second_order": {second}, "y": "{name}_y.f64",
           "rust": {{"S1": {}, "ST": {}, "S2": [{s2}]}}}}"#,
        groups.len(),
        ints(groups),
        list(r.s1.iter().map(|e| e.value)),
        list(r.st.iter().map(|e| e.value)),
    )
}

/// A Morris case: the trajectories of `f`, its outputs and the Rust indices.
fn morris_case(
    dir: &Path,
    name: &str,
    r: u64,
    levels: u32,
    groups: &[usize],
    f: &dyn Fn(&[f64]) -> f64,
) -> String {
    let d = Design::new(r, levels, groups.to_vec(), 23).unwrap();
    let mut row = vec![0.0; groups.len()];
    let (mut x, mut y) = (Vec::new(), Vec::new());
    for i in 0..d.len() {
        d.unit_row_into(i, &mut row);
        x.extend_from_slice(&row);
        y.push(f(&row));
    }
    write_f64(&dir.join(format!("{name}_x.f64")), &x);
    write_f64(&dir.join(format!("{name}_y.f64")), &y);
    let m = morris_indices(&d, &y, &Options { resamples: 20, ..Options::default() }).unwrap();
    format!(
        r#"{{"kind": "morris", "name": "{name}", "d": {}, "groups": {}, "r": {r}, "levels": {levels}, "x": "{name}_x.f64", "y": "{name}_y.f64",
           "rust": {{"mu_star": {}, "mu": {}, "sigma": {}}}}}"#,
        groups.len(),
        ints(groups),
        list(m.mu_star.iter().map(|e| e.value)),
        list(m.mu.iter().copied()),
        list(m.sigma.iter().copied()),
    )
}

#[test]
fn indices_agree_with_salib_and_the_sequence_with_scipy() {
    let dir = scratch_dir();
    let a = [0.0, 1.0, 4.5, 9.0, 99.0, 99.0, 99.0, 99.0];
    let g = |x: &[f64]| g_function(&a, x);
    let (d, n) = (20, 1024);
    let seq = SobolSequence::new(d).unwrap();
    let mut pts = vec![0.0; d * n];
    for (i, p) in pts.chunks_mut(d).enumerate() {
        seq.point_into(i as u64, p);
    }
    write_f64(&dir.join("sequence.f64"), &pts);
    let cases = [
        sobol_case(&dir, "ishigami", 4096, &[0, 1, 2], true, &ishigami),
        sobol_case(&dir, "g8", 1024, &[0, 1, 2, 3, 4, 5, 6, 7], false, &g),
        sobol_case(&dir, "g8_grouped", 512, &[0, 0, 1, 1, 2, 2, 3, 3], true, &g),
        morris_case(&dir, "ishigami_morris", 40, 4, &[0, 1, 2], &ishigami),
        morris_case(&dir, "g8_morris_grouped", 30, 6, &[0, 1, 1, 2, 2, 2, 3, 3], &g),
        format!(
            r#"{{"kind": "sequence", "name": "sobol_plain_20d", "d": {d}, "n": {n}, "x": "sequence.f64"}}"#
        ),
    ];
    fs::write(dir.join("manifest.json"), format!("{{\"cases\": [{}]}}", cases.join(",\n")))
        .unwrap();

    let script =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../../tests/python/crosscheck_salib.py");
    let require = std::env::var("GEARSIM_REQUIRE_PY").is_ok_and(|v| v == "1");
    let out = match Command::new("python3").arg(&script).arg(&dir).output() {
        Ok(o) => o,
        Err(e) if !require => {
            eprintln!("skipped: no python3 ({e})");
            return;
        }
        Err(e) => panic!("python3: {e}"),
    };
    let text =
        format!("{}{}", String::from_utf8_lossy(&out.stdout), String::from_utf8_lossy(&out.stderr));
    if out.status.code() == Some(SKIP_STATUS) && !require {
        eprintln!("{text}");
        return;
    }
    assert!(out.status.success(), "the SALib cross-check failed:\n{text}");
    assert!(text.contains(" passed, 0 failed") && !text.contains("BAD"), "{text}");
    eprintln!("{text}");
    let _ = fs::remove_dir_all(&dir);
}
