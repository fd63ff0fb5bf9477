//! End-to-end tests of `gearsim sweep` and `gearsim merge` on the real binary: determinism across
//! threads and shards, resume after SIGKILL and Ctrl-C, failure isolation, time limits, bad
//! input, and bounded memory.

mod sweep_common;

use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use sweep_common::*;

/// 16 cases: grid x lhs x 2 repeats, with sensor noise (so the per-case seeds matter) and
/// waveforms.
fn mixed_spec() -> String {
    format!(
        "repeats = 2\n{}[sensor]\nrate_hz = 10000\nnoise_snr_db = 40.0\n\
         [waveforms]\nsignals = [\"defect_tooth_accel\"]\nstart_s = 0.03\nduration_s = 0.01\n\
         [[design]]\nkind = \"grid\"\naxes.defect_size = [0.0, 0.6]\naxes.gap_m = [3e-5, 5e-5]\n\
         [[design]]\nkind = \"lhs\"\nn = 2\naxes.restitution = {{ uniform = [0.5, 0.9] }}\n",
        head(0.05)
    )
}

#[test]
fn one_thread_two_threads_and_three_shards_give_identical_values() {
    let d = scratch("determinism");
    let spec = write_spec(&d, "mixed.toml", &mixed_spec());
    let (c1, e1) = sweep(&spec, &d.join("t1"), &["--threads", "1"]);
    assert_eq!(c1, 0, "{e1}");
    let (c2, e2) = sweep(&spec, &d.join("t2"), &["--threads", "2"]);
    assert_eq!(c2, 0, "{e2}");
    for i in 0..3 {
        let shard = format!("{i}/3");
        let (c, e) = sweep(&spec, &d.join("sh"), &["--threads", "1", "--shard", &shard]);
        assert_eq!(c, 0, "shard {shard}: {e}");
    }
    assert_eq!(files(&d.join("sh"), "cases").iter().filter(|f| f.starts_with("part-")).count(), 3);
    let m1 = merge(&d.join("t1"), &[]);
    let m2 = merge(&d.join("t2"), &[]);
    let m3 = merge(&d.join("sh"), &[]);
    for m in [&m1, &m2, &m3] {
        assert!(m.complete && m.exit == 0, "{m:?}");
        assert_eq!((m.present, m.missing, m.duplicates), (16, 0, 0));
        assert_eq!(m.status_counts["ok"], 16, "{m:?}");
    }
    assert!(m1.values_digest.is_some() && m1.waveforms_digest.is_some());
    assert_eq!(m1.values_digest, m2.values_digest, "1 vs 2 threads");
    assert_eq!(m1.values_digest, m3.values_digest, "1 thread vs 3 shards");
    assert_eq!(m1.waveforms_digest, m2.waveforms_digest);
    assert_eq!(m1.waveforms_digest, m3.waveforms_digest);
    // Compaction keeps the values and leaves one sorted file per table.
    let mc = merge(&d.join("sh"), &["--compact"]);
    assert!(mc.complete, "{mc:?}");
    assert_eq!(mc.values_digest, m1.values_digest);
    assert_eq!(mc.waveforms_digest, m1.waveforms_digest);
    assert_eq!(files(&d.join("sh"), "cases"), vec!["part-merged-00000.parquet".to_string()]);
    let idx: Vec<u64> = rows(&d.join("sh")).into_iter().map(|r| r.0).collect();
    assert_eq!(idx, (0..16).collect::<Vec<_>>());
    // A complete dataset is not run again without --resume; with it, nothing is left to run.
    let (c, e) = sweep(&spec, &d.join("t1"), &[]);
    assert_eq!(c, 2, "{e}");
    assert!(e.contains("already holds 16 of the 16 cases") && e.contains("--resume"), "{e}");
    let (c, e) = sweep(&spec, &d.join("t1"), &["--resume"]);
    assert_eq!(c, 0, "{e}");
    assert!(e.contains("ran 0 cases") && e.contains("16 already done"), "{e}");
    let _ = std::fs::remove_dir_all(&d);
}

/// 48 cases of 0.2 s simulated time: a few seconds of work to interrupt.
fn long_spec() -> String {
    format!(
        "{}[[design]]\nkind = \"grid\"\naxes.defect_size = {{ linspace = [0.0, 0.7, 8] }}\naxes.gap_m = {{ linspace = [2e-5, 7e-5, 6] }}\n",
        head(0.2)
    )
}

/// Rows already in the journal(s) of a running sweep.
fn journal_rows(out: &std::path::Path) -> usize {
    files(out, "cases")
        .iter()
        .filter(|f| f.starts_with(".journal-"))
        .map(|f| {
            sweep::dataset::read_journal(&out.join("cases").join(f)).map_or(0, |recs| {
                recs.records
                    .iter()
                    .filter(|r| matches!(r, sweep::dataset::JournalRecord::Case(_)))
                    .count()
            })
        })
        .sum()
}

fn spawn_sweep(spec: &std::path::Path, out: &std::path::Path) -> std::process::Child {
    Command::new(bin())
        .args([
            "sweep",
            spec.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--threads",
            "2",
            "--progress",
            "none",
        ])
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("spawn gearsim")
}

fn wait_for_rows(out: &std::path::Path, n: usize) {
    let t0 = Instant::now();
    while journal_rows(out) < n {
        assert!(t0.elapsed() < Duration::from_secs(60), "the sweep never wrote {n} rows");
        std::thread::sleep(Duration::from_millis(20));
    }
}

#[test]
fn resume_after_sigkill_and_ctrl_c_gives_exactly_the_uninterrupted_cases() {
    let d = scratch("resume");
    let spec = write_spec(&d, "long.toml", &long_spec());
    let (c, e) = sweep(&spec, &d.join("ref"), &["--threads", "2"]);
    assert_eq!(c, 0, "{e}");
    let reference = merge(&d.join("ref"), &[]);
    assert!(reference.complete);

    // SIGKILL mid-run: the finished cases are in the journal; nothing is lost but the cases in
    // flight, and resuming runs exactly the rest.
    let out = d.join("killed");
    let mut child = spawn_sweep(&spec, &out);
    wait_for_rows(&out, 6);
    child.kill().expect("SIGKILL");
    child.wait().unwrap();
    let saved = journal_rows(&out);
    assert!((6..48).contains(&saved), "{saved} rows saved: the run must be killed mid-way");
    let (c, e) = sweep(&spec, &out, &["--resume", "--threads", "2"]);
    assert_eq!(c, 0, "{e}");
    let ran: u64 = e
        .split("ran ")
        .nth(1)
        .and_then(|s| s.split(' ').next())
        .and_then(|s| s.parse().ok())
        .expect(&e);
    assert_eq!(ran, 48 - saved as u64, "{e}");
    let m = merge(&out, &[]);
    assert!(m.complete && m.duplicates == 0, "{m:?}");
    assert_eq!(m.values_digest, reference.values_digest);
    assert_eq!(rows(&out).len(), 48);

    // Ctrl-C: the finished cases are flushed into a part file and the exit is clean (130).
    let out = d.join("interrupted");
    let child = spawn_sweep(&spec, &out);
    wait_for_rows(&out, 4);
    let st = Command::new("kill").args(["-INT", &child.id().to_string()]).status().unwrap();
    assert!(st.success());
    let o = child.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(130), "{stderr}");
    assert!(stderr.contains("interrupted"), "{stderr}");
    assert!(
        files(&out, "cases").iter().all(|f| !f.starts_with(".journal-")),
        "journal left behind"
    );
    let done = rows(&out).len();
    assert!((4..48).contains(&done), "{done}");
    let (c, e) = sweep(&spec, &out, &["--resume"]);
    assert_eq!(c, 0, "{e}");
    let m = merge(&out, &[]);
    assert!(m.complete && m.duplicates == 0, "{m:?}");
    assert_eq!(m.values_digest, reference.values_digest);
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn a_diverging_case_is_a_row_and_the_others_finish() {
    let d = scratch("diverge");
    let spec = write_spec(
        &d,
        "div.toml",
        &format!(
            "{}[[design]]\nkind = \"list\"\ncases = [{{ \"meshes.0.hertz_k\" = 1.5e10 }}, {{ \"meshes.0.hertz_k\" = 1e16 }}, {{ \"meshes.0.hertz_k\" = 2e10 }}]\n",
            head(0.05)
        ),
    );
    let (c, e) = sweep(&spec, &d.join("out"), &[]);
    assert_eq!(c, 1, "exit 1 when some case is not ok: {e}");
    assert!(e.contains("case 1: diverged"), "{e}");
    let r = rows(&d.join("out"));
    assert_eq!(r, vec![(0, "ok".into()), (1, "diverged".into()), (2, "ok".into())]);
    // Where and when it diverged are columns, null on the other rows.
    for (i, status, error, t, step, at) in divergence_rows(&d.join("out")) {
        if status == "diverged" {
            let (t, step, at, error) = (t.unwrap(), step.unwrap(), at.unwrap(), error.unwrap());
            assert!(
                t > 0.0 && t <= 0.05 && step > 0 && !at.is_empty(),
                "case {i}: {t} {step} {at}"
            );
            assert!(error.contains(&format!("(step {step})")) && error.contains(&at), "{error}");
        } else {
            assert_eq!((t, step, at), (None, None, None), "case {i}");
        }
    }
    let m = merge(&d.join("out"), &[]);
    assert!(m.complete, "a diverged case is present: {m:?}");
    assert_eq!(m.status_counts["diverged"], 1);
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn time_limit_gives_timeout_rows_and_retry_failed_reruns_them() {
    let d = scratch("timeout");
    let body =
        format!("{}[[design]]\nkind = \"grid\"\naxes.defect_size = [0.0, 0.3, 0.6]\n", head(0.1));
    let spec = write_spec(&d, "t.toml", &format!("{body}[run]\ncase_timeout_s = 0.0005\n"));
    let (c, e) = sweep(&spec, &d.join("out"), &[]);
    assert_eq!(c, 1, "{e}");
    assert!(e.contains("timeout 3"), "{e}");
    assert!(rows(&d.join("out")).iter().all(|r| r.1 == "timeout"));
    // `[run]` is not part of the spec hash: lift the limit and rerun the failed cases.
    let spec = write_spec(&d, "t.toml", &body);
    let (c, e) = sweep(&spec, &d.join("out"), &["--resume"]);
    assert_eq!(c, 1, "--resume alone keeps the timeout rows: {e}");
    let (c, e) = sweep(&spec, &d.join("out"), &["--retry-failed"]);
    assert_eq!(c, 0, "{e}");
    assert_eq!(rows(&d.join("out")), vec![(0, "ok".into()), (1, "ok".into()), (2, "ok".into())]);
    let m = merge(&d.join("out"), &[]);
    assert!(m.complete && m.duplicates == 0, "{m:?}");
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn each_bad_input_class_gives_its_error_and_writes_nothing() {
    let d = scratch("bad");
    let h = head(0.05);
    let grid = |axes: &str| format!("{h}[[design]]\nkind = \"grid\"\n{axes}");
    let cases: Vec<(&str, String, Vec<&str>)> = vec![
        (
            "unknown key",
            format!("bogus = 1\n{h}"),
            vec!["spec.toml:1:1:", "unknown field `bogus`", "master_seed"],
        ),
        (
            "unknown sim key",
            h.replace("[sim]\n", "[sim]\ndt = 1e-5\n"),
            vec!["spec.toml:5:1:", "sim.dt", "unknown field `dt`", "dt_s"],
        ),
        (
            "wrong type",
            grid("axes.defect_size = [\"big\"]\n"),
            vec!["spec.toml:10:", "design.0.axes.defect_size", "expected a number"],
        ),
        (
            "wrong type in sim",
            h.replace("t_end_s = 0.05", "t_end_s = \"long\""),
            vec!["spec.toml:5:", "sim.t_end_s", "invalid type"],
        ),
        (
            "out of range",
            grid("axes.defect_size = [0.2, 1.5]\n"),
            vec!["spec.toml:10:", "defect_size", "1.5", "[0, 1)"],
        ),
        (
            "out of range tooth",
            grid("axes.defect_tooth = [1, 31]\n"),
            vec!["spec.toml:10:", "defects.0.tooth", "1..=30"],
        ),
        ("empty axis", grid("axes.gap_m = []\n"), vec!["spec.toml:10:", "empty axis"]),
        (
            "duplicate axis",
            format!(
                "{}[[design]]\nkind = \"zip\"\naxes.gap_m = [1e-5]\n",
                grid("axes.gap_m = [2e-5]\n")
            ),
            vec!["spec.toml:13:", "duplicate axis `gap_m` (first given on line 10)"],
        ),
        (
            "unknown axis",
            grid("axes.gapp = [1e-5]\n"),
            vec!["spec.toml:10:", "unknown axis `gapp`", "defect_size", "dotted config path"],
        ),
        (
            "override that does not resolve",
            h.replace(
                "preset = \"paper\"\n",
                "preset = \"paper\"\nset = { \"meshes.0.gapp_m\" = 1e-5 }\n",
            ),
            vec!["spec.toml:4:", "base.set.meshes.0.gapp_m", "unknown field `gapp_m`"],
        ),
        (
            "axis path that does not resolve",
            grid("axes.\"motor.rotor.inertia\" = [1.0]\n"),
            vec!["spec.toml:10:", "does not resolve to a config field"],
        ),
        (
            "unknown design kind",
            format!("{h}[[design]]\nkind = \"cube\"\n"),
            vec!["spec.toml:9:", "unknown design kind `cube`", "lhs"],
        ),
        (
            "bad feature setting",
            format!("{h}[features]\npeaks = 0\n"),
            vec!["spec.toml:", "features", "peaks"],
        ),
        // Issue 32's probes, on the paper preset at its own 100 kHz: an axis that would change
        // the waveform rate, or the feature columns, of the dataset.
        (
            "sensor rate axis with waveforms",
            "[base]\npreset = \"paper\"\n[sim]\nt_end_s = 0.3\nsteady_start_s = 0.15\n\
                 [waveforms]\nsignals = [\"mesh1_force\"]\n\
                 [[design]]\nkind = \"grid\"\naxes.sensor_rate_hz = [20000.0, 50000.0]\n"
                .to_string(),
            vec![
                "spec.toml:10:",
                "design.0.axes.sensor_rate_hz",
                "`sensor_rate_hz` = 20000.0 changes the waveform rate of the dataset (100000 Hz) to 20000 Hz",
            ],
        ),
        (
            "feature column axis",
            "[base]\npreset = \"paper\"\n[sim]\nt_end_s = 0.3\nsteady_start_s = 0.15\n\
                 [[design]]\nkind = \"grid\"\naxes.\"features.peaks\" = [3, 5]\n"
                .to_string(),
            vec![
                "spec.toml:8:",
                "design.0.axes.features.peaks",
                "`features.peaks` = 3 changes the feature columns of the dataset",
            ],
        ),
    ];
    for (what, text, want) in cases {
        let spec = write_spec(&d, "spec.toml", &text);
        let out = d.join("out");
        let o = gearsim(&["sweep", spec.to_str().unwrap(), "--out", out.to_str().unwrap()]);
        let e = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{what}: {e}");
        for w in want {
            assert!(e.contains(w), "{what}: expected `{w}` in: {e}");
        }
        assert!(!out.exists(), "{what}: the output directory was created");
    }
    // A spec that refers to a model file resolves it relative to the spec.
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn resuming_into_a_directory_of_another_spec_is_refused_and_dry_run_writes_nothing() {
    let d = scratch("other");
    let a = write_spec(
        &d,
        "a.toml",
        &format!("{}[[design]]\nkind = \"grid\"\naxes.defect_size = [0.0, 0.4]\n", head(0.05)),
    );
    let b = write_spec(
        &d,
        "b.toml",
        &format!("{}[[design]]\nkind = \"grid\"\naxes.defect_size = [0.0, 0.5]\n", head(0.05)),
    );
    let (c, e) = sweep(&a, &d.join("out"), &[]);
    assert_eq!(c, 0, "{e}");
    let before = files(&d.join("out"), "cases");
    for extra in [&["--resume"][..], &[][..]] {
        let (c, e) = sweep(&b, &d.join("out"), extra);
        assert_eq!(c, 2, "{e}");
        assert!(e.contains("holds the dataset of another spec"), "{e}");
    }
    assert_eq!(files(&d.join("out"), "cases"), before);

    let o = gearsim(&["sweep", b.to_str().unwrap(), "--dry-run", "--threads", "2"]);
    let s = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(
        s.contains(": 2 cases")
            && s.contains("case      1")
            && s.contains("estimate:")
            && s.contains("nothing written"),
        "{s}"
    );
    // Cases that differ only in a noise level or their repeat share a simulation: the dry run
    // counts 2 simulations for 12 cases, and estimates the steps of b's 2 cases.
    let c = write_spec(
        &d,
        "c.toml",
        &format!(
            "repeats = 2\n{}[[design]]\nkind = \"grid\"\naxes.defect_size = [0.0, 0.5]\naxes.noise_snr_db = [20.0, 30.0, 40.0]\n",
            head(0.05)
        ),
    );
    let o = gearsim(&["sweep", c.to_str().unwrap(), "--dry-run", "--threads", "2"]);
    let sc = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success() && sc.contains(": 12 cases, 2 simulations"), "{sc}");
    let steps = |t: &str| {
        t.split("estimate: ").nth(1).and_then(|r| r.split(' ').next()).map(str::to_string)
    };
    assert!(s.contains(": 2 cases, 2 simulations"), "{s}");
    assert_eq!(steps(&sc), steps(&s), "12 cases of 2 simulations: {sc}");
    let o = gearsim(&[
        "sweep",
        b.to_str().unwrap(),
        "--dry-run",
        "--out",
        d.join("dry").to_str().unwrap(),
    ]);
    assert!(o.status.success());
    assert!(!d.join("dry").exists(), "--dry-run wrote the output directory");
    let _ = std::fs::remove_dir_all(&d);
}

fn peak_rss(out: &std::path::Path) -> u64 {
    let text = std::fs::read_to_string(out.join("_shards/0of1.json")).unwrap();
    let v: serde_json::Value = serde_json::from_str(&text).unwrap();
    v["runs"][0]["peak_rss_bytes"].as_u64().expect("peak RSS is recorded on Linux")
}

#[test]
fn peak_memory_does_not_grow_with_the_number_of_cases() {
    let d = scratch("memory");
    let spec_of = |n: usize| {
        format!(
            "{}[run]\nrows_per_part = 32\n[[design]]\nkind = \"random\"\nn = {n}\naxes.defect_size = {{ uniform = [0.0, 0.8] }}\n",
            head(0.01)
        )
    };
    let small = write_spec(&d, "small.toml", &spec_of(40));
    let large = write_spec(&d, "large.toml", &spec_of(400));
    let (c, e) = sweep(&small, &d.join("small"), &["--threads", "2"]);
    assert_eq!(c, 0, "{e}");
    let (c, e) = sweep(&large, &d.join("large"), &["--threads", "2"]);
    assert_eq!(c, 0, "{e}");
    let (a, b) = (peak_rss(&d.join("small")), peak_rss(&d.join("large")));
    assert!(b < a + (16 << 20), "peak RSS {a} B for 40 cases, {b} B for 400");
    assert!(
        files(&d.join("large"), "cases").iter().filter(|f| f.starts_with("part-")).count() >= 12
    );
    let _ = std::fs::remove_dir_all(&d);
}

/// `(case_index, sim_id, value of `feature`)` of every row, sorted by case index.
fn sim_rows(dir: &std::path::Path, feature: &str) -> Vec<(u64, String, f64)> {
    use sweep::arrow_array::cast::AsArray;
    use sweep::arrow_array::types::{Float64Type, UInt64Type};
    let mut out = Vec::new();
    for name in files(dir, "cases") {
        if !name.ends_with(".parquet") || name.starts_with('.') {
            continue;
        }
        for batch in
            sweep::dataset::open_part(&dir.join("cases").join(&name)).unwrap().build().unwrap()
        {
            let b = batch.unwrap();
            let col = |n: &str| b.column(b.schema().index_of(n).unwrap()).clone();
            let (idx, sim, f) = (col("case_index"), col("sim_id"), col(feature));
            for i in 0..b.num_rows() {
                out.push((
                    idx.as_primitive::<UInt64Type>().value(i),
                    sim.as_string::<i32>().value(i).to_string(),
                    f.as_primitive::<Float64Type>().value(i),
                ));
            }
        }
    }
    out.sort_by_key(|r| r.0);
    out
}

/// Issue 10: an axis that changes only the sensor chain, and noise repeats, reuse one
/// simulation: 3 SNR values x 2 repeats are 6 cases of one physical case, run as 1 simulation;
/// the rows share `sim_id`, their noisy features differ, and the values are the same for 1 and
/// 2 threads and for 3 shards.
#[test]
fn post_processing_axes_and_repeats_share_one_simulation() {
    let d = scratch("postaxes");
    let spec = write_spec(
        &d,
        "p.toml",
        &format!(
            "repeats = 2\n{}[sensor]\nrate_hz = 10000\n[[design]]\nkind = \"grid\"\naxes.noise_snr_db = [10.0, 20.0, 30.0]\n",
            head(0.05)
        ),
    );
    let mut digests = Vec::new();
    for (dir, args) in [
        ("t1", vec!["--threads", "1"]),
        ("t2", vec!["--threads", "2"]),
        ("sh", vec!["--threads", "1", "--shard", "0/3"]),
    ] {
        let out = d.join(dir);
        let (c, e) = sweep(&spec, &out, &args);
        assert_eq!(c, 0, "{e}");
        if dir == "sh" {
            assert!(e.contains("1 simulation for 2 cases"), "{e}");
            for shard in ["1/3", "2/3"] {
                let (c, e) = sweep(&spec, &out, &["--threads", "1", "--shard", shard]);
                assert_eq!(c, 0, "{e}");
            }
        } else {
            assert!(e.contains("1 simulation for 6 cases"), "{e}");
        }
        let m = merge(&out, &[]);
        assert!(m.complete, "{m:?}");
        digests.push(m.values_digest.clone());
    }
    assert!(digests.iter().all(|x| *x == digests[0] && x.is_some()), "{digests:?}");
    let rows = sim_rows(&d.join("t1"), "motor_torque__std");
    assert_eq!(rows.len(), 6);
    assert!(rows.iter().all(|r| r.1 == rows[0].1), "one sim_id: {rows:?}");
    // Noise raises the standard deviation, more at a lower SNR; repeats differ in noise only.
    let std: Vec<f64> = rows.iter().map(|r| r.2).collect();
    let distinct: std::collections::BTreeSet<u64> = std.iter().map(|v| v.to_bits()).collect();
    assert_eq!(distinct.len(), 6, "{std:?}");
    let _ = std::fs::remove_dir_all(&d);
}

/// The feature columns of a dataset, by name, in case order.
fn feature_table(dir: &std::path::Path) -> Vec<(String, Vec<f64>)> {
    let t = sweep::table::CaseTable::load(dir).unwrap();
    assert!(t.index.windows(2).all(|w| w[0] < w[1]), "case order");
    t.features.into_iter().map(|f| (f.name, f.values)).collect()
}

/// `gearsim features` recomputes a dataset's feature table from its stored waveforms (an f32
/// record, so the features saw exactly the stored numbers) bit for bit, with no simulation; a
/// spec with other `[features]` gives its columns; a dataset whose waveforms lack a signal the
/// features read is refused with the names of the missing signals.
#[test]
fn features_recomputes_a_datasets_table_from_its_waveforms_bit_for_bit() {
    let d = scratch("refeature");
    let body = "master_seed = 5\nrepeats = 2\n[base]\npreset = \"rig\"\nset = { load_torque = 50.0 }\n\
         [sim]\nt_end_s = 0.4\nsteady_start_s = 0.2\noutput_rate_hz = 100000\n\
         [sensor]\nrate_hz = 20000\nprecision = \"f32\"\n\
         channels = [{ signals = \"housing_accel_*\", noise_rms = 0.5 }]\n";
    let design = "[[design]]\nkind = \"grid\"\naxes.defect_size = [0.0, 0.5]\n";
    let spec = write_spec(
        &d,
        "s.toml",
        &format!(
            "{body}[waveforms]\nsignals = [\"housing_accel_*\", \"motor_*\", \"tacho_*\"]\n{design}"
        ),
    );
    let src = d.join("src");
    let (c, e) = sweep(&spec, &src, &["--threads", "2"]);
    assert_eq!(c, 0, "{e}");
    let again = d.join("again");
    let run = |args: &[&str]| {
        let o = gearsim(args);
        (o.status.code().unwrap_or(-1), String::from_utf8_lossy(&o.stderr).into_owned())
    };
    let (c, e) = run(&["features", src.to_str().unwrap(), "--out", again.to_str().unwrap()]);
    assert_eq!(c, 0, "{e}");
    assert!(e.contains("4 cases from stored waveforms (0 simulations)"), "{e}");
    assert!(!e.contains("differ from the source"), "{e}");
    let (a, b) = (feature_table(&src), feature_table(&again));
    assert_eq!(a.len(), b.len());
    assert!(a.len() > 100, "{} columns", a.len());
    for ((na, va), (nb, vb)) in a.iter().zip(&b) {
        assert_eq!(na, nb);
        let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(va), bits(vb), "{na}: {va:?} vs {vb:?}");
    }
    assert!(merge(&again, &[]).complete);
    // Rerunning it resumes: nothing left to do.
    let (c, e) = run(&["features", src.to_str().unwrap(), "--out", again.to_str().unwrap()]);
    assert_eq!(c, 0, "{e}");
    assert!(e.contains("4 already done"), "{e}");

    // Other feature settings: the spec's columns, same values where the settings agree.
    let other = write_spec(
        &d,
        "f.toml",
        &format!("{body}[features]\nsignals = [\"housing_accel_top\"]\npeaks = 3\n{design}"),
    );
    let top = d.join("top");
    let (c, e) = run(&[
        "features",
        src.to_str().unwrap(),
        "--out",
        top.to_str().unwrap(),
        "--spec",
        other.to_str().unwrap(),
    ]);
    assert_eq!(c, 0, "{e}");
    let t = feature_table(&top);
    assert!(t.len() < a.len() && t.iter().all(|(n, _)| n.starts_with("housing_accel_top__")));
    assert!(t.iter().any(|(n, _)| n == "housing_accel_top__peak3_hz"));
    assert!(!t.iter().any(|(n, _)| n == "housing_accel_top__peak4_hz"));
    let rms = |tab: &[(String, Vec<f64>)]| {
        tab.iter().find(|(n, _)| n == "housing_accel_top__rms").unwrap().1.clone()
    };
    assert_eq!(rms(&t), rms(&a));

    // Waveforms without the tachometer: refused, naming it.
    let bare = write_spec(
        &d,
        "b.toml",
        &format!("{body}[waveforms]\nsignals = [\"housing_accel_*\", \"motor_*\"]\n{design}"),
    );
    let src2 = d.join("src2");
    let (c, e) = sweep(&bare, &src2, &[]);
    assert_eq!(c, 0, "{e}");
    let (c, e) = run(&["features", src2.to_str().unwrap(), "--out", d.join("x").to_str().unwrap()]);
    assert_eq!(c, 2, "{e}");
    assert!(e.contains("lack tacho_gear1"), "{e}");
    let _ = std::fs::remove_dir_all(&d);
}
