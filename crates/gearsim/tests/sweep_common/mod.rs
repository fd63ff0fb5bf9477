//! Helpers shared by the sweep end-to-end tests: run the real `gearsim` binary on small specs in
//! a scratch directory and read what it wrote.

#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// The binary under test.
pub fn bin() -> &'static str {
    env!("CARGO_BIN_EXE_gearsim")
}

/// The workspace root.
pub fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..").canonicalize().expect("workspace root")
}

/// A fresh, empty scratch directory for one test.
pub fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("gearsim-sweep-test-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).expect("scratch dir");
    d
}

/// A spec header: the paper gearbox run for `t_end` s, features over the second half.
pub fn head(t_end: f64) -> String {
    format!(
        "master_seed = 11\n[base]\npreset = \"paper\"\n[sim]\nt_end_s = {t_end}\nsteady_start_s = {}\noutput_rate_hz = 20000\n",
        t_end / 2.0
    )
}

/// A shipped 3 s rig DAQ spec (`sweeps/NAME.toml`: steady from 0.5 s, waveforms 2.4-2.9 s)
/// cut to 0.06 s, steady from 0.03 s, waveforms 0.03-0.05 s: its cases and labels, in seconds.
pub fn shortened_rig_spec(name: &str) -> String {
    std::fs::read_to_string(root().join(format!("sweeps/{name}.toml")))
        .unwrap()
        .replace("t_end_s = 3.0", "t_end_s = 0.06")
        .replace("steady_start_s = 0.5", "steady_start_s = 0.03")
        .replace("start_s = 2.4\nduration_s = 0.5", "start_s = 0.03\nduration_s = 0.02")
}

/// Writes a spec file.
pub fn write_spec(dir: &Path, name: &str, text: &str) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, text).expect("write spec");
    p
}

/// Runs `gearsim ARGS...` to completion.
pub fn gearsim(args: &[&str]) -> Output {
    Command::new(bin()).args(args).env_remove("SLURM_ARRAY_TASK_ID").output().expect("run gearsim")
}

/// Runs a sweep; returns its exit code and stderr.
pub fn sweep(spec: &Path, out: &Path, extra: &[&str]) -> (i32, String) {
    let mut args =
        vec!["sweep", spec.to_str().unwrap(), "--out", out.to_str().unwrap(), "--progress", "log"];
    args.extend_from_slice(extra);
    let o = gearsim(&args);
    (o.status.code().unwrap_or(-1), String::from_utf8_lossy(&o.stderr).into_owned())
}

/// What `gearsim merge` reports, from the manifest it writes.
#[derive(Debug, Clone, PartialEq)]
pub struct Merged {
    pub exit: i32,
    pub complete: bool,
    pub present: u64,
    pub missing: u64,
    pub duplicates: u64,
    pub values_digest: Option<String>,
    pub waveforms_digest: Option<String>,
    pub status_counts: serde_json::Value,
    pub stdout: String,
}

/// Runs `gearsim merge DIR [extra...]`.
pub fn merge(dir: &Path, extra: &[&str]) -> Merged {
    let mut args = vec!["merge", dir.to_str().unwrap()];
    args.extend_from_slice(extra);
    let o = gearsim(&args);
    let stdout = String::from_utf8_lossy(&o.stdout).into_owned();
    let text = std::fs::read_to_string(dir.join("_manifest.json")).unwrap_or_else(|e| {
        panic!("no manifest after merge ({e}); stderr: {}", String::from_utf8_lossy(&o.stderr))
    });
    let m: serde_json::Value = serde_json::from_str(&text).unwrap();
    let g = &m["merge"];
    Merged {
        exit: o.status.code().unwrap_or(-1),
        complete: g["complete"].as_bool().unwrap(),
        present: g["cases_present"].as_u64().unwrap(),
        missing: g["missing_count"].as_u64().unwrap(),
        duplicates: g["duplicate_count"].as_u64().unwrap(),
        values_digest: g["values_digest"].as_str().map(String::from),
        waveforms_digest: g["waveforms_digest"].as_str().map(String::from),
        status_counts: g["status_counts"].clone(),
        stdout,
    }
}

/// Files in `dir/sub` (names), sorted.
pub fn files(dir: &Path, sub: &str) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir.join(sub))
        .map(|rd| rd.flatten().map(|e| e.file_name().to_string_lossy().into_owned()).collect())
        .unwrap_or_default();
    v.sort();
    v
}

/// `(case_index, status)` of every row in the dataset's case parts, sorted.
pub fn rows(dir: &Path) -> Vec<(u64, String)> {
    let mut out = Vec::new();
    for name in files(dir, "cases") {
        if name.ends_with(".parquet") && !name.starts_with('.') {
            let (entries, _) = sweep::dataset::read_index(&dir.join("cases").join(&name)).unwrap();
            out.extend(
                entries
                    .into_iter()
                    .map(|e| (e.index, e.status.map_or("?", |s| s.as_str()).to_string())),
            );
        }
    }
    out.sort();
    out
}

/// The divergence columns `(case_index, status, error, diverged_t_s, diverged_step,
/// diverged_at)` of every row of the dataset's case parts, sorted by case index.
pub type DivergenceRow = (u64, String, Option<String>, Option<f64>, Option<u64>, Option<String>);

/// Reads [`DivergenceRow`]s.
pub fn divergence_rows(dir: &Path) -> Vec<DivergenceRow> {
    use sweep::arrow_array::Array;
    use sweep::arrow_array::cast::AsArray;
    use sweep::arrow_array::types::{Float64Type, UInt64Type};
    let mut out = Vec::new();
    for name in files(dir, "cases") {
        if !name.ends_with(".parquet") || name.starts_with('.') {
            continue;
        }
        let b = sweep::dataset::open_part(&dir.join("cases").join(&name)).unwrap();
        for batch in b.build().unwrap() {
            let batch = batch.unwrap();
            let col = |n: &str| batch.column(batch.schema().index_of(n).unwrap()).clone();
            let (idx, st, err) = (col("case_index"), col("status"), col("error"));
            let (t, step, at) = (col("diverged_t_s"), col("diverged_step"), col("diverged_at"));
            for i in 0..batch.num_rows() {
                let s = |a: &sweep::arrow_array::ArrayRef| {
                    (!a.is_null(i)).then(|| a.as_string::<i32>().value(i).to_string())
                };
                out.push((
                    idx.as_primitive::<UInt64Type>().value(i),
                    s(&st).unwrap(),
                    s(&err),
                    (!t.is_null(i)).then(|| t.as_primitive::<Float64Type>().value(i)),
                    (!step.is_null(i)).then(|| step.as_primitive::<UInt64Type>().value(i)),
                    s(&at),
                ));
            }
        }
    }
    out.sort_by_key(|r| r.0);
    out
}

/// Runs a Python cross-check `script` with `args`: `Some((output, text))` when it ran (the caller
/// asserts on its status and text), `None` when python3 or the script's packages are missing
/// (its exit status 3) and `GEARSIM_REQUIRE_PY=1` is not set, after saying it skipped.
pub fn python_check(script: &Path, args: &[&Path]) -> Option<(Output, String)> {
    let require = std::env::var("GEARSIM_REQUIRE_PY").is_ok_and(|v| v == "1");
    let o = match Command::new("python3").arg(script).args(args).output() {
        Ok(o) => o,
        Err(e) if !require => {
            eprintln!("skipped: no python3 ({e})");
            return None;
        }
        Err(e) => panic!("python3: {e}"),
    };
    let text =
        format!("{}{}", String::from_utf8_lossy(&o.stdout), String::from_utf8_lossy(&o.stderr));
    if o.status.code() == Some(3) && !require {
        eprintln!("skipped: {text}");
        return None;
    }
    Some((o, text))
}
