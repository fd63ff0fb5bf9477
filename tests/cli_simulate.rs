//! End-to-end runs of the real `gearsim` binary: `simulate` and `preset`.

use std::process::Command;

fn gearsim(args: &[&str]) -> (i32, String, String) {
    let out =
        Command::new(env!("CARGO_BIN_EXE_gearsim")).args(args).output().expect("gearsim runs");
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

#[test]
fn simulate_json_has_the_documented_keys() {
    let (code, out, err) = gearsim(&[
        "simulate",
        "--t-end",
        "0.2",
        "--set",
        "defects.0.size=0.5",
        "--set",
        "sim.output_rate_hz=10000",
        "--json",
    ]);
    assert_eq!(code, 0, "{err}");
    let v: serde_json::Value = serde_json::from_str(&out).expect("stdout is one JSON object");
    for key in
        ["steps", "wall_s", "steps_per_s", "samples", "steady_start_s", "t_end_s", "warnings"]
    {
        assert!(v.get(key).is_some(), "missing {key}");
    }
    assert_eq!(v["steps"], 20_000);
    let names = [
        "motor_torque",
        "motor_omega",
        "gear1_phi",
        "gear4_phi",
        "gear1_omega",
        "gear4_omega",
        "gear1_alpha",
        "gear4_alpha",
        "mesh1_force",
        "mesh2_force",
        "mesh1_te",
        "mesh2_te",
        "defect_tooth_q",
        "defect_tooth_accel",
    ];
    for n in names {
        let s = &v["signals"][n];
        for k in ["mean", "rms", "min", "max"] {
            assert!(s[k].is_number(), "{n}.{k} in {s}");
        }
    }
    assert!(v["signals"]["gear1_omega"]["mean"].as_f64().unwrap() > 100.0);
}

#[test]
fn simulate_text_summary_names_speeds_torque_and_tooth() {
    let (code, out, err) =
        gearsim(&["simulate", "--t-end", "0.1", "--set", "sim.output_rate_hz=10000"]);
    assert_eq!(code, 0, "{err}");
    for needle in [
        "motor speed",
        "gear1 speed",
        "gear4 speed",
        "mean motor torque",
        "peak accel of gear1 tooth 1",
        "steps/s",
    ] {
        assert!(out.contains(needle), "{needle} missing in\n{out}");
    }
    assert!(
        err.contains("base pitches differ"),
        "the preset's pitch mismatch must be warned about: {err}"
    );
}

#[test]
fn preset_round_trips_through_a_config_file() {
    let (code, toml_text, _) = gearsim(&["preset", "paper"]);
    assert_eq!(code, 0);
    assert!(toml_text.contains("# Base radius R [m]"));
    let dir = std::env::temp_dir().join(format!("gearsim-cli-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("paper.toml");
    std::fs::write(&file, &toml_text).unwrap();
    let args = ["--t-end", "0.05", "--set", "sim.output_rate_hz=10000", "--json"];
    let (c1, a, _) =
        gearsim(&[&["simulate", "--config", file.to_str().unwrap()][..], &args[..]].concat());
    let (c2, b, _) = gearsim(&[&["simulate"][..], &args[..]].concat());
    assert_eq!((c1, c2), (0, 0));
    let (a, b): (serde_json::Value, serde_json::Value) =
        (serde_json::from_str(&a).unwrap(), serde_json::from_str(&b).unwrap());
    assert_eq!(a["signals"], b["signals"], "the printed preset must be the preset");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn bad_configs_give_the_documented_errors() {
    let cases: &[(&[&str], &[&str])] = &[
        (&["--set", "defects.0.size=1.5"], &["defects.0.size", "1.5", "[0, 1)"]),
        (&["--set", "meshes.0.gap_m=-5e-6"], &["meshes.0.gap_m", "-0.000005", ">= 0"]),
        (&["--set", "gears.0.teeth=0"], &["gears.0.teeth", "0", "1..=10000"]),
        (&["--set", "sim.dt_s=0"], &["sim.dt_s", "(0, 1e-3]"]),
        (&["--set", "sim.dt_s=-1e-5"], &["sim.dt_s", "-0.00001"]),
        (&["--set", "meshes.0.gapp_m=1e-5"], &["unknown field `gapp_m`", "expected one of"]),
        (&["--set", "defects.2.size=0.1"], &["defects.2.size", "out of range"]),
        (&["--preset", "nope"], &["unknown preset `nope`", "paper"]),
    ];
    for (args, needles) in cases {
        let (code, out, err) = gearsim(&[&["simulate", "--t-end", "0.01"][..], args].concat());
        assert_eq!(code, 2, "{args:?}: {err}");
        assert!(out.is_empty(), "{args:?} printed {out}");
        for n in *needles {
            assert!(err.contains(n), "{args:?}: `{n}` not in: {err}");
        }
        assert!(!err.contains("panicked"), "{err}");
    }
}

#[test]
fn unknown_key_in_a_config_file_names_the_file_and_key() {
    let dir = std::env::temp_dir().join(format!("gearsim-cli-bad-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let (_, toml_text, _) = gearsim(&["preset"]);
    let file = dir.join("bad.toml");
    std::fs::write(&file, toml_text.replace("dt_s = ", "dtt_s = ")).unwrap();
    let (code, _, err) = gearsim(&["simulate", "--config", file.to_str().unwrap()]);
    assert_eq!(code, 2);
    assert!(err.contains("bad.toml") && err.contains("dtt_s"), "{err}");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn reproduce_runs_the_paper_sweep_specs_cases_and_writes_its_report() {
    let out = std::env::temp_dir().join(format!("gearsim-reproduce-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&out);
    let dir = out.to_str().expect("utf-8 temp path");
    let (code, stdout, stderr) =
        gearsim(&["reproduce", "paper", "--t-end", "0.1", "--out", dir, "--threads", "2"]);
    assert_eq!(code, 0, "{stderr}");
    let report = std::fs::read_to_string(out.join("report.md")).expect("report.md written");
    assert_eq!(stdout.trim_end(), report.trim_end());
    // One row per defect size of sweeps/paper-defects.toml, in its order.
    for d in ["0", "0.2", "0.5", "0.8"] {
        assert!(
            report.contains(&format!("tooth 1 dominant spectral line, D = {d} |")),
            "D = {d} missing from\n{report}"
        );
    }
    assert!(out.join("plots").read_dir().expect("plots written").count() >= 4);
    let (code, _, stderr) = gearsim(&["reproduce", "paper", "--t-end=-1", "--out", dir]);
    assert_ne!(code, 0);
    assert!(stderr.contains("--t-end -1: must be a positive duration"), "{stderr}");
    let _ = std::fs::remove_dir_all(&out);
}
