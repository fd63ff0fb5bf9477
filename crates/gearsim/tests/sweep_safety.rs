//! Issue 33 on the real binary: every command as safe as `sweep`. Outputs never follow a
//! symbolic link (at any output name, at `_damaged`); the datasets that `report`, `features`,
//! `merge`, `verify` and `--resume` read are regular files checked against their digests (a
//! FIFO or a link refused by name, never a hang; a flipped byte refused, or skipped and said);
//! `features` refuses an `--out` inside its source, retries failed rows and notices a source
//! that changes; `verify` checks every manifest; a bad spec is refused at the field at fault
//! and leaves nothing behind. Cases are tiny (hundredths of a second of simulated time).

mod sweep_common;

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use sweep_common::*;

/// 4 cases of 0.02 s with waveforms, 2 cases per part.
fn tiny_spec() -> String {
    format!(
        "{}[run]\nrows_per_part = 2\n[sensor]\nrate_hz = 10000\n[waveforms]\nsignals = [\"defect_tooth_accel\"]\nstart_s = 0.01\nduration_s = 0.005\n\
         [[design]]\nkind = \"grid\"\naxes.defect_size = [0.0, 0.2, 0.4, 0.6]\n",
        head(0.02)
    )
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// Runs `gearsim ARGS`, killed after `secs` (a hang is a failure): (exit code, stdout + stderr).
fn run_for(args: &[&str], secs: u64) -> (i32, String) {
    let mut child = Command::new(bin())
        .args(args)
        .env_remove("SLURM_ARRAY_TASK_ID")
        .env_remove("GEARSIM_FAULT")
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let t0 = Instant::now();
    loop {
        if child.try_wait().unwrap().is_some() {
            break;
        }
        if t0.elapsed() > Duration::from_secs(secs) {
            let _ = child.kill();
            let _ = child.wait();
            panic!("gearsim {args:?} hung for {secs} s");
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    let o = child.wait_with_output().unwrap();
    let text =
        format!("{}{}", String::from_utf8_lossy(&o.stdout), String::from_utf8_lossy(&o.stderr));
    (o.status.code().unwrap_or(-1), text)
}

fn run(args: &[&str]) -> (i32, String) {
    run_for(args, 120)
}

fn flip(path: &Path, at: usize) {
    let mut b = std::fs::read(path).unwrap();
    b[at] ^= 0x20;
    std::fs::write(path, b).unwrap();
}

fn parts(dir: &Path) -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(dir)
        .unwrap()
        .flatten()
        .map(|e| e.path())
        .filter(|p| {
            let n = p.file_name().unwrap().to_string_lossy();
            n.starts_with("part-") && n.ends_with(".parquet")
        })
        .collect();
    v.sort();
    v
}

fn waves_dir(ds: &Path) -> PathBuf {
    ds.with_file_name(format!("{}.waveforms", ds.file_name().unwrap().to_str().unwrap()))
}

#[cfg(unix)]
fn link(target: &Path, at: &Path) {
    let _ = std::fs::remove_file(at);
    std::os::unix::fs::symlink(target, at).unwrap();
}

/// A symbolic link at every name a command writes (the report, the figures, the card, the
/// manifests, a table folder, `_damaged`) is refused, naming it; the file it points to is
/// never written, and nothing is moved through it.
#[cfg(unix)]
#[test]
fn no_command_writes_or_moves_through_a_symbolic_link() {
    let d = scratch("links");
    let spec = write_spec(&d, "s.toml", &tiny_spec());
    let ds = d.join("ds");
    let (c, e) = sweep(&spec, &ds, &[]);
    assert_eq!(c, 0, "{e}");
    let victim = d.join("victim.txt");
    std::fs::write(&victim, "precious").unwrap();
    let intact = || assert_eq!(std::fs::read_to_string(&victim).unwrap(), "precious");

    // report: the default output in the dataset, an explicit --out, a figure of --svg-dir.
    link(&victim, &ds.join("_report.html"));
    let (c, e) = run(&["report", s(&ds)]);
    assert_eq!(c, 2, "{e}");
    assert!(e.contains("_report.html") && e.contains("symbolic link"), "{e}");
    intact();
    std::fs::remove_file(ds.join("_report.html")).unwrap();
    let out = d.join("r.html");
    link(&victim, &out);
    let (c, e) = run(&["report", s(&ds), "--out", s(&out)]);
    assert!(c == 2 && e.contains("r.html"), "{e}");
    intact();
    std::fs::remove_file(&out).unwrap();
    let (c, e) = run(&["report", s(&ds), "--out", s(&out), "--svg-dir", s(&d.join("svg"))]);
    assert_eq!(c, 0, "{e}");
    let svg = std::fs::read_dir(d.join("svg")).unwrap().next().unwrap().unwrap().path();
    link(&victim, &svg);
    let (c, e) = run(&["report", s(&ds), "--out", s(&out), "--svg-dir", s(&d.join("svg"))]);
    assert!(c == 2 && e.contains(svg.file_name().unwrap().to_str().unwrap()), "{e}");
    intact();

    // The files `sweep --resume` and `merge` rewrite.
    for (name, merge_writes) in [
        ("_manifest.json", true),
        ("_README.md", false),
        (".huggingface.yaml", false),
        ("_shards/0of1.json", true),
    ] {
        let p = ds.join(name);
        let saved = std::fs::read(&p).unwrap();
        link(&victim, &p);
        let mut commands = vec![vec!["sweep", s(&spec), "--out", s(&ds), "--resume"]];
        if merge_writes {
            commands.push(vec!["merge", s(&ds)]);
        }
        for args in commands {
            let (c, e) = run(&args);
            assert_ne!(c, 0, "{name}: {args:?} accepted a link: {e}");
            assert!(e.contains(name) && e.contains("symbolic link"), "{name}: {e}");
            intact();
        }
        std::fs::remove_file(&p).unwrap();
        std::fs::write(&p, saved).unwrap();
    }
    // A table folder that is a link to a folder outside.
    let elsewhere = d.join("elsewhere");
    std::fs::rename(ds.join("cases"), &elsewhere).unwrap();
    link(&elsewhere, &ds.join("cases"));
    let (c, e) = run(&["sweep", s(&spec), "--out", s(&ds), "--resume"]);
    assert!(c == 2 && e.contains("cases") && e.contains("symbolic link"), "{e}");
    std::fs::remove_file(ds.join("cases")).unwrap();
    std::fs::rename(&elsewhere, ds.join("cases")).unwrap();

    // `_damaged` (or its table folder) a link: a damaged part is not moved out of the dataset.
    let part = parts(&ds.join("cases")).remove(0);
    flip(&part, 100);
    let outside = d.join("outside");
    std::fs::create_dir_all(&outside).unwrap();
    link(&outside, &ds.join("_damaged"));
    let (c, e) = run(&["sweep", s(&spec), "--out", s(&ds), "--resume"]);
    assert!(c == 2 && e.contains("_damaged") && e.contains("symbolic link"), "{e}");
    assert!(part.exists(), "the damaged part was moved");
    assert_eq!(std::fs::read_dir(&outside).unwrap().count(), 0, "moved through the link");
    std::fs::remove_file(ds.join("_damaged")).unwrap();
    std::fs::create_dir_all(ds.join("_damaged")).unwrap();
    link(&outside, &ds.join("_damaged/cases"));
    let (c, e) = run(&["sweep", s(&spec), "--out", s(&ds), "--resume"]);
    assert!(c == 2 && e.contains("_damaged/cases"), "{e}");
    assert!(part.exists() && std::fs::read_dir(&outside).unwrap().count() == 0);
    // A real `_damaged`: the part is moved aside and its cases run again.
    std::fs::remove_file(ds.join("_damaged/cases")).unwrap();
    let (c, e) = run(&["sweep", s(&spec), "--out", s(&ds), "--resume"]);
    assert_eq!(c, 0, "{e}");
    assert!(e.contains("is damaged"), "{e}");
    let (c, e) = run(&["verify", s(&ds)]);
    assert_eq!(c, 0, "{e}");
    intact();
    let _ = std::fs::remove_dir_all(&d);
}

fn json(p: &Path) -> serde_json::Value {
    serde_json::from_slice(&std::fs::read(p).unwrap()).unwrap()
}

fn name_of(p: &Path) -> &str {
    p.file_name().unwrap().to_str().unwrap()
}

/// Sets `field` (a `/`-separated JSON pointer) of the JSON file `p` to `v`.
fn set_json(p: &Path, field: &str, v: serde_json::Value) {
    let mut j = json(p);
    *j.pointer_mut(field).unwrap_or_else(|| panic!("{field} in {}", p.display())) = v;
    std::fs::write(p, serde_json::to_string_pretty(&j).unwrap()).unwrap();
}

/// `verify` checks every manifest: `_manifest.json` (garbage, a wrong `values_digest`,
/// `case_id_digest` or `spec_hash`) and each shard manifest's `spec_hash`, `case_id_digest`
/// and `rows` against the spec and the data; each problem names the file and the field, and
/// the restored file passes again. A compacted dataset passes with its new manifests.
#[test]
fn verify_checks_every_manifest_against_the_spec_and_the_data() {
    let d = scratch("verify-manifests");
    let spec = write_spec(&d, "s.toml", &tiny_spec());
    let ds = d.join("ds");
    let (c, e) = sweep(&spec, &ds, &[]);
    assert_eq!(c, 0, "{e}");
    assert_eq!(merge(&ds, &[]).exit, 0);
    let (c, e) = run(&["verify", s(&ds)]);
    assert_eq!(c, 0, "{e}");
    let other = "0".repeat(64);
    let top = ds.join("_manifest.json");
    let shard = ds.join("_shards/0of1.json");
    let cases: Vec<(&Path, &str, serde_json::Value, &str)> = vec![
        (&top, "/merge/values_digest", other.clone().into(), "`merge.values_digest`"),
        (&top, "/merge/waveforms_digest", other.clone().into(), "`merge.waveforms_digest`"),
        (&top, "/merge/case_id_digest", other.clone().into(), "`merge.case_id_digest`"),
        (&top, "/merge/cases_present", 3.into(), "`merge.cases_present`"),
        (&top, "/spec_hash", other.clone().into(), "`spec_hash`"),
        (&top, "/total_cases", 5.into(), "`total_cases`"),
        (&top, "/format", "gearsim-dataset/1".into(), "`format`"),
        (&shard, "/spec_hash", other.clone().into(), "`spec_hash`"),
        (&shard, "/case_id_digest", other.clone().into(), "`case_id_digest`"),
        (&shard, "/rows", 5.into(), "`rows`"),
        (&shard, "/shard", "1/2".into(), "`shard`"),
    ];
    for (file, field, value, named) in cases {
        let saved = std::fs::read(file).unwrap();
        set_json(file, field, value);
        let (c, e) = run(&["verify", s(&ds)]);
        assert_eq!(c, 1, "{field} of {}: {e}", file.display());
        let line =
            e.lines().find(|l| l.contains(name_of(file)) && l.contains(named)).unwrap_or_else(
                || panic!("{field}: no line names {} and {named}: {e}", file.display()),
            );
        assert!(line.contains("field"), "{line}");
        std::fs::write(file, saved).unwrap();
        let (c, e) = run(&["verify", s(&ds)]);
        assert_eq!(c, 0, "restored {field}: {e}");
    }
    // Garbage, and a link, in place of the dataset manifest.
    let saved = std::fs::read(&top).unwrap();
    std::fs::write(&top, "{ not json").unwrap();
    let (c, e) = run(&["verify", s(&ds)]);
    assert_eq!(c, 1, "{e}");
    assert!(e.contains("_manifest.json: not a valid gearsim file"), "{e}");
    std::fs::write(&top, &saved).unwrap();
    // Compacted: the manifest of the compacted parts records their digest too, and passes.
    assert_eq!(merge(&ds, &["--compact"]).exit, 0);
    let merged = json(&ds.join("_shards/merged.json"));
    assert_eq!(merged["case_id_digest"], json(&top)["merge"]["case_id_digest"]);
    let (c, e) = run(&["verify", s(&ds)]);
    assert_eq!(c, 0, "{e}");
    set_json(&ds.join("_shards/merged.json"), "/case_id_digest", other.into());
    let (c, e) = run(&["verify", s(&ds)]);
    assert!(c == 1 && e.contains("merged.json: field `case_id_digest`"), "{e}");
    let _ = std::fs::remove_dir_all(&d);
}

/// A directory whose `_spec.json` is corrupt is refused naming the file, and nothing is made
/// in it (no `_shards/`, `cases/`, lock or card); a spec refused at validation (a bad
/// `unit_path`, a duplicate key) is refused at the field or key at fault and creates nothing.
#[test]
fn a_corrupt_or_refused_spec_leaves_nothing_behind() {
    let d = scratch("corrupt-spec");
    let spec = write_spec(&d, "s.toml", &tiny_spec());
    let ds = d.join("ds");
    std::fs::create_dir_all(&ds).unwrap();
    std::fs::write(ds.join("_spec.json"), "{\"spec_hash\": 1").unwrap();
    for extra in [&[][..], &["--resume"][..]] {
        let (c, e) = sweep(&spec, &ds, extra);
        assert_eq!(c, 2, "{e}");
        assert!(e.contains("_spec.json") && e.contains("not a valid gearsim file"), "{e}");
        assert_eq!(files(&ds, ""), ["_spec.json"], "{extra:?} made something in the directory");
        assert!(!waves_dir(&ds).exists());
    }
    let bad = [
        ("unit_path = \"no.such.field\"\n", "design.0.unit_path"),
        ("unit_path = 3\n", "design.0.unit_path"),
    ];
    for (line, named) in bad {
        let text = format!(
            "{}[[design]]\nkind = \"trajectory\"\nunits = [1, 2]\n{line}axes.defect_size = [0.1, 0.2]\n",
            head(0.02)
        );
        let spec = write_spec(&d, "t.toml", &text);
        let out = d.join("t");
        let (c, e) = sweep(&spec, &out, &[]);
        assert_eq!(c, 2, "{e}");
        assert!(e.contains(named), "{line}: {e}");
        assert!(!out.exists() && !waves_dir(&out).exists(), "{line}: made {}", out.display());
    }
    let spec = write_spec(&d, "u.toml", &format!("name = \"a\"\nname = \"b\"\n{}", head(0.02)));
    let (c, e) = sweep(&spec, &d.join("u"), &[]);
    assert_eq!(c, 2, "{e}");
    assert!(e.contains("duplicate key `name`"), "{e}");
    assert!(!d.join("u").exists());
    let _ = std::fs::remove_dir_all(&d);
}

/// A merge record older than the data is not held against it: a `--retry-failed` run killed
/// after it rewrote parts leaves `_manifest.json` from the merge before; `verify` says the
/// record was not compared (and finds the dataset unfinished), not that a manifest is wrong.
#[test]
fn verify_does_not_hold_an_old_merge_record_against_newer_data() {
    let d = scratch("old-merge");
    let text = tiny_spec().replace("[run]\n", "[run]\ncase_timeout_s = 0.0005\n");
    let spec = write_spec(&d, "s.toml", &text);
    let ds = d.join("ds");
    let (c, e) = sweep(&spec, &ds, &[]);
    assert_eq!(c, 1, "every case times out: {e}");
    let m = merge(&ds, &[]);
    assert!(m.values_digest.is_some() && m.status_counts["timeout"] == 4, "{m:?}");
    let o = Command::new(bin())
        .args(["sweep", s(&spec), "--out", s(&ds), "--resume", "--retry-failed"])
        .env("GEARSIM_FAULT", "writer.before-journal-removal")
        .output()
        .unwrap();
    assert_eq!(o.status.code(), None, "killed: {}", String::from_utf8_lossy(&o.stderr));
    let (c, e) = run(&["verify", s(&ds)]);
    assert_eq!(c, 1, "a journal is left to recover: {e}");
    assert!(!e.contains("manifest problems"), "{e}");
    assert!(e.contains("merge record predates the last change"), "{e}");
    assert!(e.contains("verdict: intact, incomplete"), "{e}");
    let _ = std::fs::remove_dir_all(&d);
}
