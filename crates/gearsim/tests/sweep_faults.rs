//! Issue 13 end to end, on the real binary: many writers (shards started at the same instant
//! into a new folder, a second writer of a shard, merge during a run), damaged files (a byte
//! flipped at every 1 % of a part and of a journal), crashes at every step of compaction and
//! of `--retry-failed`, and huge or oversized specs refused or answered up front. Cases are tiny
//! (0.02 s of simulated time) so that the whole file runs in about a minute on 2 cores.

mod sweep_common;

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use sweep_common::*;

/// 8 cases of 0.02 s with waveforms.
fn tiny_spec(extra: &str) -> String {
    format!(
        "{}{extra}[sensor]\nrate_hz = 10000\n[waveforms]\nsignals = [\"defect_tooth_accel\"]\nstart_s = 0.01\nduration_s = 0.005\n\
         [[design]]\nkind = \"grid\"\naxes.defect_size = [0.0, 0.2, 0.4, 0.6]\naxes.gap_m = [3e-5, 5e-5]\n",
        head(0.02)
    )
}

fn cmd(args: &[&str]) -> Command {
    let mut c = Command::new(bin());
    c.args(args).env_remove("SLURM_ARRAY_TASK_ID").env_remove("GEARSIM_FAULT");
    c
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// Copies a dataset directory (a template for one trial).
/// Copies a dataset folder and its sibling `DIR.waveforms/` (when it has one).
fn copy_dir(from: &Path, to: &Path) {
    let sibling = |p: &Path| {
        p.with_file_name(format!("{}.waveforms", p.file_name().unwrap().to_str().unwrap()))
    };
    for (a, b) in [(from.to_path_buf(), to.to_path_buf()), (sibling(from), sibling(to))] {
        let _ = std::fs::remove_dir_all(&b);
        if a.exists() {
            let st = Command::new("cp").args(["-a", s(&a), s(&b)]).status().unwrap();
            assert!(st.success());
        }
    }
}

/// Runs with `GEARSIM_FAULT` set; returns the exit code (None: killed by a signal).
fn with_fault(fault: &str, args: &[&str]) -> Option<i32> {
    cmd(args)
        .env("GEARSIM_FAULT", fault)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .status()
        .unwrap()
        .code()
}

fn reference(d: &Path, spec: &Path) -> Merged {
    let (c, e) = sweep(spec, &d.join("ref"), &["--threads", "2"]);
    assert_eq!(c, 0, "{e}");
    let m = merge(&d.join("ref"), &[]);
    assert!(m.complete && m.present == 8, "{m:?}");
    assert!(m.values_digest.is_some() && m.waveforms_digest.is_some());
    m
}

#[test]
fn four_shards_started_at_once_into_a_new_folder_twenty_times() {
    let d = scratch("array");
    let spec = write_spec(&d, "s.toml", &tiny_spec(""));
    let r = reference(&d, &spec);
    for trial in 0..20 {
        let out = d.join(format!("t{trial}"));
        let children: Vec<_> = (0..4)
            .map(|i| {
                let shard = format!("{i}/4");
                cmd(&[
                    "sweep",
                    s(&spec),
                    "--out",
                    s(&out),
                    "--shard",
                    &shard,
                    "--threads",
                    "1",
                    "--progress",
                    "none",
                ])
                .stdout(Stdio::null())
                .stderr(Stdio::piped())
                .spawn()
                .unwrap()
            })
            .collect();
        for (i, c) in children.into_iter().enumerate() {
            let o = c.wait_with_output().unwrap();
            assert!(
                o.status.success(),
                "trial {trial} shard {i}: {}",
                String::from_utf8_lossy(&o.stderr)
            );
        }
        let m = merge(&out, &[]);
        assert!(m.complete && m.exit == 0, "trial {trial}: {m:?}");
        assert_eq!((m.present, m.duplicates), (8, 0), "trial {trial}");
        assert_eq!(m.values_digest, r.values_digest, "trial {trial}");
        assert_eq!(m.waveforms_digest, r.waveforms_digest, "trial {trial}");
        let _ = std::fs::remove_dir_all(&out);
    }
    let _ = std::fs::remove_dir_all(&d);
}

fn journals(out: &Path) -> Vec<String> {
    files(out, "cases").into_iter().filter(|f| f.starts_with(".journal-")).collect()
}

#[test]
fn a_second_writer_of_a_shard_refuses_and_merge_during_a_run_breaks_nothing() {
    let d = scratch("lock");
    // 24 cases of 0.5 s on one thread: several seconds of work.
    let spec = write_spec(
        &d,
        "long.toml",
        &format!(
            "{}[[design]]\nkind = \"grid\"\naxes.defect_size = {{ linspace = [0.0, 0.7, 6] }}\naxes.gap_m = {{ linspace = [2e-5, 7e-5, 4] }}\n",
            head(0.5)
        ),
    );
    let out = d.join("out");
    let first = cmd(&["sweep", s(&spec), "--out", s(&out), "--threads", "1", "--progress", "none"])
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let t0 = Instant::now();
    while journals(&out).is_empty() {
        assert!(t0.elapsed() < Duration::from_secs(60), "the first run never started its journal");
        std::thread::sleep(Duration::from_millis(20));
    }
    let pid = first.id().to_string();
    for extra in [&[][..], &["--resume"][..], &["--retry-failed"][..]] {
        let (c, e) = sweep(&spec, &out, extra);
        assert_eq!(c, 2, "{extra:?}: {e}");
        assert!(
            e.contains("is held by") && e.contains(&pid) && e.contains("--break-lock"),
            "{extra:?}: {e}"
        );
    }
    // Merge while the shard runs: incomplete, names the running shard, leaves its journal.
    let m = merge(&out, &[]);
    assert!(!m.complete && m.exit != 0, "{m:?}");
    assert!(m.stdout.contains("running shards"), "{}", m.stdout);
    // Its lock names it while it runs.
    let held = std::fs::read_to_string(out.join("_locks/0of1.lock")).unwrap_or_default();
    assert!(held.contains(&pid), "lock file: {held}");
    let o = first.wait_with_output().unwrap();
    assert!(o.status.success(), "the run broke: {}", String::from_utf8_lossy(&o.stderr));
    let m = merge(&out, &[]);
    assert!(m.complete && m.exit == 0, "{m:?}");
    assert_eq!((m.present, m.duplicates), (24, 0));
    assert_eq!(rows(&out).len(), 24);
    let _ = std::fs::remove_dir_all(&d);
}

fn flip(path: &Path, at: usize) {
    let mut b = std::fs::read(path).unwrap();
    b[at] ^= 0x20;
    std::fs::write(path, b).unwrap();
}

fn case_parts(out: &Path) -> Vec<PathBuf> {
    files(out, "cases")
        .into_iter()
        .filter(|f| f.starts_with("part-") && f.ends_with(".parquet"))
        .map(|f| out.join("cases").join(f))
        .collect()
}

#[test]
fn a_byte_flipped_anywhere_in_a_part_or_a_journal_never_gives_exit_0_with_changed_values() {
    let d = scratch("flip");
    let spec = write_spec(&d, "s.toml", &tiny_spec(""));
    let r = reference(&d, &spec);
    // A part: a flip at every 1 % of the file. merge and verify must never accept changed values.
    let out = d.join("ref");
    let part = case_parts(&out).remove(0);
    let len = std::fs::metadata(&part).unwrap().len() as usize;
    let (mut caught, mut harmless) = (0, 0);
    for k in 0..100 {
        let at = k * len / 100;
        flip(&part, at);
        let v = cmd(&["verify", s(&out)]).output().unwrap();
        assert_eq!(v.status.code(), Some(1), "verify missed a flip at byte {at} of {len}");
        let m = merge(&out, &[]);
        if m.exit == 0 {
            assert_eq!(
                m.values_digest, r.values_digest,
                "flip at byte {at}: exit 0 with changed values"
            );
            harmless += 1;
        } else {
            caught += 1;
        }
        flip(&part, at);
    }
    eprintln!("part of {len} bytes, 100 flips: {caught} refused by merge, {harmless} harmless");
    let m = merge(&out, &[]);
    assert!(m.complete && m.values_digest == r.values_digest, "{m:?}");

    // A journal (a run that died before closing its part): a flip at every 1 % of it, then
    // --resume and merge give the reference values, or fail.
    let crashed = d.join("crashed");
    let code = with_fault(
        "writer.before-commit",
        &["sweep", s(&spec), "--out", s(&crashed), "--threads", "1"],
    );
    assert_eq!(code, None, "the fault point must abort the run");
    let journal = crashed.join("cases").join(journals(&crashed).remove(0));
    let jlen = std::fs::metadata(&journal).unwrap().len() as usize;
    let (mut same, mut failed) = (0, 0);
    for k in 0..100 {
        let at = k * jlen / 100;
        let trial = d.join("trial");
        copy_dir(&crashed, &trial);
        flip(&trial.join("cases").join(journal.file_name().unwrap()), at);
        let (c, e) = sweep(&spec, &trial, &["--resume", "--threads", "1"]);
        if c == 0 {
            let m = merge(&trial, &[]);
            assert!(m.complete, "journal flip at {at}: {m:?}");
            assert_eq!(
                m.values_digest, r.values_digest,
                "journal flip at {at}: changed values ({e})"
            );
            assert_eq!(
                m.waveforms_digest, r.waveforms_digest,
                "journal flip at {at}: changed waveforms"
            );
            same += 1;
        } else {
            failed += 1;
        }
    }
    eprintln!(
        "journal of {jlen} bytes, 100 flips: {same} resumed to the reference values, {failed} refused"
    );
    assert!(same > 0, "a damaged record is dropped and its case rerun, not a failed resume");
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn compaction_killed_at_every_step_ends_with_exactly_the_right_rows() {
    let d = scratch("compact");
    let spec = write_spec(&d, "s.toml", &tiny_spec(""));
    let r = reference(&d, &spec);
    let template = d.join("sharded");
    for i in 0..3 {
        let shard = format!("{i}/3");
        let (c, e) = sweep(&spec, &template, &["--shard", &shard, "--threads", "1"]);
        assert_eq!(c, 0, "{e}");
    }
    let mut points: Vec<String> = (1..=6).map(|n| format!("compact.part:{n}")).collect();
    for p in [
        "compact.intent",
        "compact.staged",
        "compact.switching",
        "compact.manifests",
        "compact.cleaned",
    ] {
        points.push(p.into());
    }
    for n in 1..=2 {
        points.push(format!("compact.table-moved:{n}"));
        points.push(format!("compact.table-switched:{n}"));
    }
    let mut aborted = 0;
    for p in &points {
        let out = d.join("trial");
        copy_dir(&template, &out);
        let code = with_fault(p, &["merge", s(&out), "--compact", "--rows-per-file", "3"]);
        aborted += usize::from(code.is_none());
        // Readers never see both generations in cases/.
        let seen = rows(&out).len();
        assert!(seen == 8 || seen == 0, "{p}: {seen} rows visible after the crash");
        let m = merge(&out, &[]);
        assert!(m.complete && m.exit == 0, "{p}: {m:?}");
        assert_eq!((m.present, m.duplicates), (8, 0), "{p}");
        assert_eq!(m.values_digest, r.values_digest, "{p}");
        assert_eq!(m.waveforms_digest, r.waveforms_digest, "{p}");
        let idx: Vec<u64> = rows(&out).into_iter().map(|r| r.0).collect();
        assert_eq!(idx, (0..8).collect::<Vec<_>>(), "{p}");
        let m = merge(&out, &["--compact", "--rows-per-file", "3"]);
        assert!(m.complete && m.values_digest == r.values_digest, "{p}: {m:?}");
        let parts = case_parts(&out);
        assert_eq!(parts.len(), 3, "{p}: {parts:?}");
    }
    assert!(aborted >= 12, "only {aborted} of {} fault points were reached", points.len());
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn retry_failed_and_resume_killed_at_each_step_never_lose_a_row_or_a_waveform() {
    let d = scratch("retry");
    let spec = write_spec(&d, "s.toml", &tiny_spec("[run]\nrows_per_part = 2\n"));
    let r = reference(&d, &spec);
    // The same file name (the spec's default name is part of its hash); [run] is not hashed.
    std::fs::create_dir_all(d.join("timed")).unwrap();
    let timed = write_spec(
        &d.join("timed"),
        "s.toml",
        &tiny_spec("[run]\nrows_per_part = 2\ncase_timeout_s = 0.0005\n"),
    );
    let template = d.join("timeouts");
    let (c, e) = sweep(&timed, &template, &["--threads", "1"]);
    assert_eq!(c, 1, "{e}");
    assert!(rows(&template).iter().all(|r| r.1 == "timeout"), "{:?}", rows(&template));
    for (mode, fault) in [
        ("--retry-failed", "writer.before-commit:1"),
        ("--retry-failed", "writer.before-commit:3"),
        ("--retry-failed", "writer.before-journal-removal:1"),
        ("--retry-failed", "writer.before-journal-removal:2"),
        ("--resume", "writer.before-commit:2"),
        ("--resume", "writer.before-journal-removal:3"),
    ] {
        let out = d.join("trial");
        copy_dir(&template, &out);
        // The first kill is of --retry-failed; then the given mode is killed too, then finishes.
        let code = with_fault(
            fault,
            &["sweep", s(&spec), "--out", s(&out), "--retry-failed", "--threads", "1"],
        );
        assert_eq!(code, None, "{fault}: not reached");
        let code =
            with_fault(fault, &["sweep", s(&spec), "--out", s(&out), mode, "--threads", "1"]);
        assert!(matches!(code, None | Some(0) | Some(1)), "{mode} {fault}: exit {code:?}");
        let (c, e) = sweep(&spec, &out, &["--retry-failed", "--threads", "1"]);
        assert_eq!(c, 0, "{mode} {fault}: {e}");
        let m = merge(&out, &[]);
        assert!(m.complete && m.exit == 0, "{mode} {fault}: {m:?}");
        assert_eq!((m.present, m.duplicates), (8, 0), "{mode} {fault}");
        assert_eq!(m.status_counts["ok"], 8, "{mode} {fault}: {m:?}");
        assert_eq!(m.values_digest, r.values_digest, "{mode} {fault}");
        assert_eq!(m.waveforms_digest, r.waveforms_digest, "{mode} {fault}: a waveform was lost");
    }
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn a_huge_dry_run_answers_and_oversized_runs_are_refused_before_writing() {
    let d = scratch("huge");
    // 1e8 cases: four axes of 100 values.
    let spec = write_spec(
        &d,
        "huge.toml",
        &format!(
            "{}[[design]]\nkind = \"grid\"\naxes.defect_size = {{ linspace = [0.0, 0.9, 100] }}\naxes.gap_m = {{ linspace = [2e-5, 7e-5, 100] }}\n\
             axes.restitution = {{ linspace = [0.3, 0.9, 100] }}\naxes.\"load.torque_n_m\" = {{ linspace = [0.0, 10.0, 100] }}\n",
            head(0.02)
        ),
    );
    let mut child =
        cmd(&["sweep", s(&spec), "--dry-run", "--threads", "2", "--out", s(&d.join("out"))])
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
    let t0 = Instant::now();
    while child.try_wait().unwrap().is_none() {
        if t0.elapsed() > Duration::from_secs(120) {
            child.kill().unwrap();
            panic!("a 1e8-case --dry-run did not finish in 120 s");
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    let o = child.wait_with_output().unwrap();
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    for w in [
        ": 100000000 cases",
        "case      0",
        "case      1",
        "estimate:",
        "memory:",
        "nothing written",
    ] {
        assert!(out.contains(w), "`{w}` missing in:\n{out}");
    }
    eprintln!("1e8-case dry run: {:.1} s\n{out}", t0.elapsed().as_secs_f64());
    // Constant memory in the case count: the process's own peak, as it reports it.
    let peak = out.split("peak memory of this process: ").nth(1).expect("peak memory line");
    let mb: f64 = peak.split(' ').next().unwrap().parse().expect(peak);
    assert!(peak.contains(" MB") && mb < 200.0, "peak memory {peak}");
    assert!(!d.join("out").exists(), "--dry-run wrote the output directory");

    // Memory: a case too large for the machine, and a limit set in the spec.
    let long = write_spec(
        &d,
        "long.toml",
        "[base]\npreset = \"paper\"\n[sim]\nt_end_s = 1e5\nsteady_start_s = 1.0\n[[design]]\nkind = \"grid\"\naxes.defect_size = [0.0, 0.5]\n",
    );
    let (c, e) = sweep(&long, &d.join("out"), &[]);
    assert_eq!(c, 2, "{e}");
    assert!(e.contains("needs about") && e.contains("samples") && e.contains("sim.t_end_s"), "{e}");
    assert!(!d.join("out").exists(), "a refused run wrote files");
    let limited = write_spec(&d, "lim.toml", &tiny_spec("[run]\nmemory_limit_gb = 0.01\n"));
    let (c, e) = sweep(&limited, &d.join("out"), &[]);
    assert_eq!(c, 2, "{e}");
    assert!(e.contains("memory_limit_gb = 0.01"), "{e}");
    assert!(!d.join("out").exists(), "a refused run wrote files");
    // Too many threads: refused before anything is written.
    let small = write_spec(&d, "small.toml", &tiny_spec(""));
    let (c, e) = sweep(&small, &d.join("out"), &["--threads", "100000"]);
    assert_eq!(c, 2, "{e}");
    assert!(e.contains("--threads 100000"), "{e}");
    assert!(!d.join("out").exists(), "--threads 100000 wrote files");
    // A named warning silenced on the command line.
    let o = cmd(&["sweep", s(&small), "--dry-run"]).output().unwrap();
    assert!(String::from_utf8_lossy(&o.stderr).contains("base-pitch-mismatch"));
    let o = cmd(&["sweep", s(&small), "--dry-run", "--allow-warning", "base-pitch-mismatch"])
        .output()
        .unwrap();
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success() && !e.contains("base-pitch-mismatch"), "{e}");
    let o = cmd(&["sweep", s(&small), "--dry-run", "--allow-warning", "no-such-warning"])
        .output()
        .unwrap();
    let e = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{e}");
    assert!(e.contains("no-such-warning") && e.contains("base-pitch-mismatch"), "{e}");
    let _ = std::fs::remove_dir_all(&d);
}
