//! Issue 33 on the real binary: every command as safe as `sweep`. Outputs never follow a
//! symbolic link (at any output name, at `_damaged`) and a report cut short by the disk leaves
//! nothing behind; the datasets that `report`, `features`,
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

/// A dataset whose features `gearsim features` can compute again from its waveforms (the rig,
/// with tachometers, f32 record): 2 cases, one per part.
fn refeature_spec() -> String {
    "master_seed = 5\n[run]\nrows_per_part = 1\n[base]\npreset = \"rig\"\nset = { load_torque = 50.0 }\n\
     [sim]\nt_end_s = 0.2\nsteady_start_s = 0.1\noutput_rate_hz = 50000\n\
     [sensor]\nrate_hz = 10000\nprecision = \"f32\"\n\
     [features]\nsignals = [\"housing_accel_top\"]\n\
     [waveforms]\nsignals = [\"housing_accel_top\", \"tacho_*\"]\n\
     [[design]]\nkind = \"grid\"\naxes.defect_size = [0.0, 0.5]\n"
        .to_string()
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

/// Runs `gearsim ARGS` with `GEARSIM_FAULT=fault` and checks that the fault point killed it.
fn killed_at(fault: &str, args: &[&str]) {
    let o = Command::new(bin()).args(args).env("GEARSIM_FAULT", fault).output().unwrap();
    assert_eq!(o.status.code(), None, "killed at {fault}: {}", String::from_utf8_lossy(&o.stderr));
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

#[cfg(unix)]
fn mkfifo(at: &Path) {
    let _ = std::fs::remove_file(at);
    assert!(Command::new("mkfifo").arg(at).status().unwrap().success());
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

/// Copies the dataset `ds` and its waveforms folder to `to` (and `to.waveforms`).
fn copy_dataset(ds: &Path, to: &Path) {
    fn copy_dir(from: &Path, to: &Path) {
        std::fs::create_dir_all(to).unwrap();
        for e in std::fs::read_dir(from).unwrap().flatten() {
            let p = e.path();
            if e.file_type().unwrap().is_dir() {
                copy_dir(&p, &to.join(e.file_name()));
            } else {
                std::fs::copy(&p, to.join(e.file_name())).unwrap();
            }
        }
    }
    copy_dir(ds, to);
    if waves_dir(ds).exists() {
        copy_dir(&waves_dir(ds), &waves_dir(to));
    }
}

/// The refeature dataset, made once per test in `d/src`.
fn refeature_source(d: &Path) -> PathBuf {
    let spec = write_spec(d, "r.toml", &refeature_spec());
    let src = d.join("src");
    let (c, e) = sweep(&spec, &src, &[]);
    assert_eq!(c, 0, "{e}");
    assert_eq!(parts(&src.join("cases")).len(), 2, "one case per part");
    assert_eq!(parts(&waves_dir(&src)).len(), 2, "one waveform row per part");
    src
}

fn json(p: &Path) -> serde_json::Value {
    serde_json::from_slice(&std::fs::read(p).unwrap()).unwrap()
}

fn name_of(p: &Path) -> &str {
    p.file_name().unwrap().to_str().unwrap()
}

/// A FIFO named like a part file (beside the parts, or in place of one) is refused by
/// `report`, `features` and `verify` by name, as a FIFO, without opening it: each answers in
/// seconds (a command that opened it would wait forever for a writer). With `--skip-damaged`
/// `report` and `features` leave it out and say so, `features` in the new dataset's manifest.
#[cfg(unix)]
#[test]
fn a_fifo_named_like_a_part_is_refused_by_name_and_never_hangs() {
    let d = scratch("fifo");
    let src = refeature_source(&d);
    let fifo = src.join("cases/part-0of1-00042.parquet");
    mkfifo(&fifo);
    let out = d.join("f");
    for args in [
        vec!["report", s(&src)],
        vec!["features", s(&src), "--out", s(&out)],
        vec!["verify", s(&src)],
    ] {
        let (c, e) = run_for(&args, 20);
        assert_eq!(c, 1, "{args:?}: {e}");
        assert!(e.contains("part-0of1-00042.parquet") && e.contains("FIFO"), "{args:?}: {e}");
    }
    assert!(!out.exists(), "a refused features run made {}", out.display());
    assert!(!src.join("_report.html").exists());

    let (c, e) = run_for(&["report", s(&src), "--skip-damaged"], 20);
    assert_eq!(c, 0, "{e}");
    assert!(e.contains("1 damaged part(s) left out") && e.contains("00042"), "{e}");
    assert!(e.contains("(2 of 2 cases;"), "the FIFO holds no case: {e}");
    let html = std::fs::read_to_string(src.join("_report.html")).unwrap();
    assert!(html.contains("id=\"damaged\"") && html.contains("part-0of1-00042.parquet"));
    std::fs::remove_file(src.join("_report.html")).unwrap();

    // In place of the first waveform part: its case cannot be recomputed and is left out.
    let wave = parts(&waves_dir(&src)).remove(0);
    let saved = std::fs::read(&wave).unwrap();
    mkfifo(&wave);
    let (c, e) = run_for(&["features", s(&src), "--out", s(&out), "--skip-damaged"], 20);
    assert_eq!(c, 1, "a case is missing: {e}");
    assert!(e.contains("2 damaged part(s) of the source left out"), "{e}");
    assert!(e.contains("1 cases are missing"), "{e}");
    let m = json(&out.join("_shards/0of1.json"));
    let skipped: Vec<&str> = m["runs"][0]["skipped_damaged"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x["path"].as_str().unwrap())
        .collect();
    assert_eq!(
        skipped,
        ["cases/part-0of1-00042.parquet", &format!("waveforms/{}", name_of(&wave))],
        "{m}"
    );
    assert_eq!(rows(&out).len(), 1, "the case of the FIFO'd waveform part is missing");
    std::fs::remove_file(&wave).unwrap();
    std::fs::write(&wave, saved).unwrap();
    std::fs::remove_file(&fifo).unwrap();
    let (c, e) = run_for(&["verify", s(&src)], 20);
    assert_eq!(c, 0, "{e}");
    let _ = std::fs::remove_dir_all(&d);
}

/// `report` on a dataset with a flipped byte in a part: refused (exit 1) naming the part, no
/// report written; with `--skip-damaged` the report leaves the part's cases out and lists it
/// at its top and on the terminal.
#[test]
fn report_refuses_a_flipped_part_or_leaves_it_out_and_says_so() {
    let d = scratch("report-flip");
    let spec = write_spec(&d, "s.toml", &tiny_spec());
    let ds = d.join("ds");
    let (c, e) = sweep(&spec, &ds, &[]);
    assert_eq!(c, 0, "{e}");
    let (c, e) = run(&["report", s(&ds)]);
    assert_eq!(c, 0, "{e}");
    assert!(e.contains("(4 of 4 cases;"), "{e}");
    std::fs::remove_file(ds.join("_report.html")).unwrap();
    let part = parts(&ds.join("cases")).remove(1);
    flip(&part, 200);
    let (c, e) = run(&["report", s(&ds)]);
    assert_eq!(c, 1, "{e}");
    assert!(e.contains(name_of(&part)) && e.contains("is damaged"), "{e}");
    assert!(e.contains("--skip-damaged"), "the way out is named: {e}");
    assert!(!ds.join("_report.html").exists(), "a refused report was written");
    let (c, e) = run(&["report", s(&ds), "--skip-damaged"]);
    assert_eq!(c, 0, "{e}");
    assert!(e.contains("(2 of 4 cases, partial;"), "{e}");
    assert!(e.contains("1 damaged part(s) left out") && e.contains(name_of(&part)), "{e}");
    let html = std::fs::read_to_string(ds.join("_report.html")).unwrap();
    let at = html.find("id=\"damaged\"").expect("the damaged parts are listed");
    assert!(html[at..].contains(name_of(&part)));
    let _ = std::fs::remove_dir_all(&d);
}

/// Sets `field` (a `/`-separated JSON pointer) of the JSON file `p` to `v`, and drops the
/// file's seal: a manifest of consistent bytes but wrong values, as an older gearsim (which
/// did not seal its files) or a buggy writer would leave, so that the field checks are reached.
fn set_json(p: &Path, field: &str, v: serde_json::Value) {
    let mut j = json(p);
    j.as_object_mut().unwrap().remove("file_sha256").expect("a sealed manifest");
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

/// `features` reads its source through the one read path: a flipped byte in a waveform part
/// is refused naming the part (nothing made), or left out with `--skip-damaged` and recorded;
/// an `--out` inside the source (or its waveforms folder, or holding the source) is refused;
/// failed rows from missing waveform parts are computed again by `--retry-failed` once the
/// parts are back, to the values of a fresh run; a source that changes while it is read is
/// refused and the rows of that run removed, so a rerun computes them anew.
#[test]
fn features_checks_its_source_retries_failed_rows_and_notices_a_change() {
    let d = scratch("features");
    let src = refeature_source(&d);
    let fresh = d.join("fresh");
    let (c, e) = run(&["features", s(&src), "--out", s(&fresh)]);
    assert_eq!(c, 0, "{e}");
    let want = merge(&fresh, &[]).values_digest.expect("a digest");

    // A flipped byte in a waveform part.
    let wave = parts(&waves_dir(&src)).remove(1);
    let saved = std::fs::read(&wave).unwrap();
    let lost = sweep::dataset::read_index(&wave).unwrap().0[0].index;
    flip(&wave, saved.len() / 2);
    let out = d.join("f1");
    let (c, e) = run(&["features", s(&src), "--out", s(&out)]);
    assert_eq!(c, 1, "{e}");
    assert!(e.contains(name_of(&wave)) && e.contains("is damaged"), "{e}");
    assert!(!out.exists(), "a refused run made {}", out.display());
    let (c, e) = run(&["features", s(&src), "--out", s(&out), "--skip-damaged"]);
    assert_eq!(c, 1, "{e}");
    assert!(e.contains("1 damaged part(s) of the source left out") && e.contains(name_of(&wave)));
    let m = json(&out.join("_shards/0of1.json"));
    assert_eq!(
        m["runs"][0]["skipped_damaged"][0]["path"].as_str(),
        Some(format!("waveforms/{}", name_of(&wave)).as_str()),
        "{m}"
    );
    assert_eq!(rows(&out), [(1 - lost, "ok".to_string())], "only the intact case");
    std::fs::write(&wave, &saved).unwrap();
    let _ = std::fs::remove_dir_all(&out);

    // --out inside the source, inside its waveforms folder, or holding it.
    for (o, says) in [
        (src.join("sub"), "inside the source"),
        (src.clone(), "is the source"),
        (waves_dir(&src).join("x"), "inside the source"),
        (d.clone(), "is inside --out"),
    ] {
        let (c, e) = run(&["features", s(&src), "--out", s(&o)]);
        assert_eq!(c, 2, "{}: {e}", o.display());
        assert!(e.contains(says), "{}: {e}", o.display());
    }
    assert!(!src.join("sub").exists() && !waves_dir(&src).join("x").exists());
    let (c, e) = run(&["verify", s(&src)]);
    assert!(c == 0 && e.contains("2 of 2 cases present"), "{e}");

    // The waveforms folder missing, then restored: --retry-failed computes the failed rows.
    let away = d.join("away");
    std::fs::rename(waves_dir(&src), &away).unwrap();
    let out = d.join("f2");
    let (c, e) = run(&["features", s(&src), "--out", s(&out)]);
    assert_eq!(c, 1, "{e}");
    assert_eq!(rows(&out), [(0, "failed".into()), (1, "failed".into())]);
    std::fs::rename(&away, waves_dir(&src)).unwrap();
    let (c, e) = run(&["features", s(&src), "--out", s(&out)]);
    assert!(c == 1 && e.contains("2 already done"), "without the flag: {e}");
    let (c, e) = run(&["features", s(&src), "--out", s(&out), "--retry-failed"]);
    assert_eq!(c, 0, "{e}");
    assert_eq!(rows(&out), [(0, "ok".into()), (1, "ok".into())]);
    assert_eq!(merge(&out, &[]).values_digest.as_deref(), Some(want.as_str()));

    // The source changes while it is read (the run waits after reading a waveform batch).
    let out = d.join("f3");
    let child = Command::new(bin())
        .args(["features", s(&src), "--out", s(&out)])
        .env("GEARSIM_PAUSE", "refeature.batch:2000")
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let t0 = Instant::now();
    while !out.join("_spec.json").exists() {
        assert!(t0.elapsed() < Duration::from_secs(20), "features never started writing");
        std::thread::sleep(Duration::from_millis(10));
    }
    let part = parts(&src.join("cases")).remove(0);
    // Rows finished before the change are sound and may stay; the flip is meant to land in
    // the first batch's pause, before any row is written, which a test thread starved for
    // the whole pause on a loaded machine can miss.
    let in_time = parts(&out.join("cases")).is_empty();
    flip(&part, 300);
    let o = child.wait_with_output().unwrap();
    let e = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{e}");
    assert!(
        e.contains("the source changed while it was read") && e.contains(name_of(&part)),
        "in time: {in_time}; {e}"
    );
    if in_time {
        assert!(parts(&out.join("cases")).is_empty(), "the rows of the changed source stay");
    }
    flip(&part, 300); // the same bytes again, a new modification time
    let (c, e) = run(&["features", s(&src), "--out", s(&out)]);
    assert_eq!(c, 0, "{e}");
    assert!(!e.contains("already done"), "{e}");
    assert_eq!(merge(&out, &[]).values_digest.as_deref(), Some(want.as_str()));
    let _ = std::fs::remove_dir_all(&d);
}

/// A small xorshift generator: the campaign's positions are the same on every run.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        self.0
    }
}

/// 50 byte flips at seeded random positions across every file of a dataset that holds data or
/// a record of it: its case and waveform parts, `_spec.json`, `_manifest.json`, the shard
/// manifest, and the journal of a run killed before it closed its part. Files are taken in
/// turn (each gets 6 or 7 flips whatever its size), the byte and the mask at random, each flip
/// in a fresh copy. Every flip is found by `verify` (nonzero exit, naming the file as damaged
/// or unreadable; a journal's damaged bytes or torn record listed), and `report` and `features`
/// refuse every flipped finished dataset (nonzero exit, naming the file, no output written);
/// `report --skip-damaged` leaves a flipped part out and names it. No flip is excused: a
/// part's SHA-256 and a manifest's own seal cover every byte of the file, a journal record's
/// check its length and payload.
#[test]
fn fifty_random_byte_flips_across_parts_manifests_and_journals_are_each_found() {
    let d = scratch("campaign");
    let src = refeature_source(&d);
    // A run of the same spec killed before it turned its journal into a part.
    let crashed = d.join("crashed");
    killed_at(
        "writer.before-commit",
        &["sweep", s(&d.join("r.toml")), "--out", s(&crashed), "--threads", "1"],
    );
    let journal = std::fs::read_dir(crashed.join("cases"))
        .unwrap()
        .flatten()
        .map(|e| e.path())
        .find(|p| name_of(p).starts_with(".journal-"))
        .expect("the killed run left its journal");
    let mut all = parts(&src.join("cases"));
    all.extend(parts(&waves_dir(&src)));
    all.extend(["_spec.json", "_manifest.json", "_shards/0of1.json"].map(|f| src.join(f)));
    all.push(journal.clone());
    let mut rng = Rng(0x9e37_79b9_7f4a_7c15);
    let t0 = Instant::now();
    let mut by_file = vec![0usize; all.len()];
    for k in 0..50 {
        let i = k % all.len();
        let len = std::fs::metadata(&all[i]).unwrap().len();
        let at = (rng.next() % len) as usize;
        let mask = (rng.next() % 255 + 1) as u8;
        by_file[i] += 1;
        let in_journal = all[i] == journal;
        let (from, ds) = (if in_journal { &crashed } else { &src }, d.join(format!("c{k}")));
        copy_dataset(from, &ds);
        let target = if all[i].starts_with(waves_dir(from)) {
            waves_dir(&ds).join(name_of(&all[i]))
        } else {
            ds.join(all[i].strip_prefix(from).unwrap())
        };
        let mut b = std::fs::read(&target).unwrap();
        b[at] ^= mask;
        std::fs::write(&target, b).unwrap();
        let name = name_of(&target);
        let what = format!("flip {k}: byte {at} of {name} ^ {mask:#04x}");
        let damaged = |e: &str| {
            let line = e.lines().find(|l| l.contains(name)).unwrap_or("");
            ["recorded when it was written", "cannot be", "not a valid gearsim file"]
                .iter()
                .any(|w| line.contains(w))
        };
        let (c, e) = run_for(&["verify", s(&ds)], 30);
        if in_journal {
            let line = e.lines().find(|l| l.contains(name)).unwrap_or("");
            assert!(
                c == 1 && (line.contains("damaged bytes") || line.contains("torn")),
                "{what}: verify does not list the journal's damage: {e}"
            );
        } else {
            assert!(c != 0 && damaged(&e), "{what}: verify gave exit {c}: {e}");
            let out = d.join(format!("f{k}"));
            for args in [vec!["report", s(&ds)], vec!["features", s(&ds), "--out", s(&out)]] {
                let (c, e) = run_for(&args, 30);
                assert!(c != 0 && damaged(&e), "{what}: {} gave exit {c}: {e}", args[0]);
            }
            assert!(!ds.join("_report.html").exists() && !out.exists(), "{what}: output written");
            if i < 2 {
                let (c, e) = run_for(&["report", s(&ds), "--skip-damaged"], 30);
                assert!(c == 0 && e.contains("1 damaged part(s) left out"), "{what}: {e}");
                assert!(e.contains("(1 of 2 cases, partial;"), "{what}: {e}");
            }
        }
        let _ = std::fs::remove_dir_all(&ds);
        let _ = std::fs::remove_dir_all(waves_dir(&ds));
    }
    assert!(by_file.iter().all(|&n| n >= 6), "every file got its flips: {by_file:?}");
    eprintln!("50 flips, by file {by_file:?}, in {:.1} s", t0.elapsed().as_secs_f64());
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
    killed_at(
        "writer.before-journal-removal",
        &["sweep", s(&spec), "--out", s(&ds), "--resume", "--retry-failed"],
    );
    let (c, e) = run(&["verify", s(&ds)]);
    assert_eq!(c, 1, "a journal is left to recover: {e}");
    assert!(!e.contains("manifest problems"), "{e}");
    assert!(e.contains("merge record predates the last change"), "{e}");
    assert!(e.contains("verdict: intact, incomplete"), "{e}");
    let _ = std::fs::remove_dir_all(&d);
}

/// A table folder of the source that is a link (`cases/`, or the waveforms folder beside the
/// dataset) may lead out of it: `features` and `report` refuse it by name (exit 2) and write
/// nothing; the same dataset with real folders reads.
#[cfg(unix)]
#[test]
fn features_and_report_refuse_a_linked_table_folder() {
    let d = scratch("linked-table");
    let src = refeature_source(&d);
    let out = d.join("o");
    for linked in [src.join("cases"), waves_dir(&src)] {
        let moved = d.join("elsewhere");
        std::fs::rename(&linked, &moved).unwrap();
        std::os::unix::fs::symlink(&moved, &linked).unwrap();
        for args in [vec!["features", s(&src), "--out", s(&out)], vec!["report", s(&src)]] {
            let (c, e) = run(&args);
            assert_eq!(c, 2, "{} with {} linked: {e}", args[0], name_of(&linked));
            assert!(e.contains(&format!("{} is a symbolic link", s(&linked))), "{e}");
        }
        assert!(!out.exists() && !src.join("_report.html").exists(), "nothing written");
        std::fs::remove_file(&linked).unwrap();
        std::fs::rename(&moved, &linked).unwrap();
    }
    let (c, e) = run(&["features", s(&src), "--out", s(&out)]);
    assert_eq!(c, 0, "{e}");
    let _ = std::fs::remove_dir_all(&d);
}

/// A report that cannot be written whole (the file-size limit of `ulimit -f`, as a full disk
/// would stop it, with SIGXFSZ ignored so the write fails instead of killing the process)
/// leaves no `_report.html` and no temporary file: exit 2, naming the error.
#[cfg(unix)]
#[test]
fn a_report_cut_short_by_the_disk_leaves_no_half_written_file() {
    let d = scratch("full-disk");
    let src = refeature_source(&d);
    let o = Command::new("sh")
        .arg("-c")
        .arg("trap '' XFSZ; ulimit -f 4 && exec \"$0\" \"$@\"")
        .arg(bin())
        .args(["report", s(&src)])
        .env_remove("SLURM_ARRAY_TASK_ID")
        .output()
        .unwrap();
    let e = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{e}");
    assert!(e.contains("File too large"), "{e}");
    let left: Vec<String> = std::fs::read_dir(&src)
        .unwrap()
        .flatten()
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|n| n.contains("report"))
        .collect();
    assert!(left.is_empty(), "left behind: {left:?}");
    let _ = std::fs::remove_dir_all(&d);
}
