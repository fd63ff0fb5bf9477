//! Spec parsing tests: counts, order and ids; reproducible designs; one assertion per class of
//! bad input (file:line:col, field, value, what is allowed).

use std::path::Path;

use super::*;
use crate::value::{ColumnType, Value};

fn parse(text: &str) -> Result<Sweep, SpecError> {
    Sweep::parse(text, "t.toml", Path::new("."), "t")
}

const HEAD: &str = "master_seed = 3\n[base]\npreset = \"paper\"\n[sim]\nt_end_s = 0.02\nsteady_start_s = 0.01\noutput_rate_hz = 10000\n";

#[test]
fn grid_counts_order_and_ids() {
    let s = parse(&format!(
        "{HEAD}[[design]]\nkind = \"grid\"\naxes.gap_m = [3e-5, 5e-5]\naxes.defect_size = {{ linspace = [0.0, 0.5, 3] }}\n\
         [[design]]\nkind = \"zip\"\naxes.defect_tooth = [1, 2]\naxes.restitution = [0.5, 0.7]\n"
    ))
    .unwrap();
    assert_eq!(s.plan.len(), 2 * 3 * 2);
    let names: Vec<&str> = s.spec.axes.iter().map(|a| a.name.as_str()).collect();
    assert_eq!(names, ["gap_m", "defect_size", "defect_tooth", "restitution"]);
    assert_eq!(s.spec.axes[2].ty, ColumnType::Int64);
    assert_eq!(s.spec.axes[0].paths, ["meshes.0.gap_m", "meshes.1.gap_m"]);
    let c = s.case_plan(5).unwrap();
    // index 5: zip row 5 % 2 = 1 (fastest), then grid row 2 = (gap 0, size 2)
    assert_eq!(c.params.values[0], Some(Value::Float(3e-5)));
    assert_eq!(c.params.values[1], Some(Value::Float(0.5)));
    assert_eq!(c.params.values[2], Some(Value::Int(2)));
    assert_eq!(c.config.meshes[1].gap_m, 3e-5);
    assert_eq!(c.config.defects[0].tooth, 2);
    let ids: std::collections::HashSet<String> =
        (0..s.plan.len()).map(|i| s.case_plan(i).unwrap().id).collect();
    assert_eq!(ids.len(), 12);
    // Canonical JSON round trip gives the same hash and ids.
    let back = Sweep::from_canonical_json(&s.canonical_json).unwrap();
    assert_eq!(back.hash, s.hash);
    assert_eq!(back.case_plan(7).unwrap().id, s.case_plan(7).unwrap().id);
}

#[test]
fn designs_reproducible_from_seed() {
    let text = format!(
        "{HEAD}[[design]]\nkind = \"lhs\"\nn = 8\naxes.restitution = {{ uniform = [0.4, 0.9] }}\naxes.hertz_k = {{ loguniform = [1e9, 1e11] }}\n"
    );
    let a = parse(&text).unwrap();
    let b = parse(&text).unwrap();
    assert_eq!(a.hash, b.hash);
    assert_eq!(
        (0..8).map(|i| a.plan.case(i)).collect::<Vec<_>>(),
        (0..8).map(|i| b.plan.case(i)).collect::<Vec<_>>()
    );
    let c = parse(&text.replace("master_seed = 3", "master_seed = 4")).unwrap();
    assert_ne!(a.plan.case(0).values, c.plan.case(0).values);
}

fn err(text: &str) -> String {
    parse(text).map(|_| ()).unwrap_err().to_string()
}

#[test]
fn bad_input_names_file_line_field_and_allowed() {
    let e = err(&format!("{HEAD}[[design]]\nkind = \"grid\"\naxes.defect_size = [0.1, 1.5]\n"));
    assert!(
        e.starts_with("t.toml:10:6: `design.0.axes.defect_size`")
            && e.contains("defect_size")
            && e.contains("1.5")
            && e.contains("[0, 1)"),
        "{e}"
    );
    let e = err(&format!("{HEAD}bogus = 1\n"));
    assert!(
        e.contains("t.toml:8:") && e.contains("`sim.bogus`") && e.contains("unknown field `bogus`"),
        "{e}"
    );
    let e = err(&format!("{HEAD}[features]\npeeks = 3\n"));
    assert!(e.contains("t.toml:9:1: `features.peeks`: unknown field `peeks`"), "{e}");
    let e = err(&format!("{HEAD}[[design]]\nkind = \"grid\"\naxes.gapp = [1]\n"));
    assert!(e.contains("unknown axis `gapp`") && e.contains("gap_m"), "{e}");
    let e = err(&format!("{HEAD}[[design]]\nkind = \"grid\"\naxes.gap_m = []\n"));
    assert!(e.contains("empty axis"), "{e}");
    let e = err(&format!(
        "{HEAD}[[design]]\nkind = \"grid\"\naxes.gap_m = [1e-5]\n[[design]]\nkind = \"grid\"\naxes.gap_m = [2e-5]\n"
    ));
    assert!(e.contains("duplicate axis `gap_m` (first given on line 10)"), "{e}");
    let e = err(&format!(
        "{HEAD}[[design]]\nkind = \"grid\"\naxes.gap_m = [1e-5]\naxes.\"meshes.0.gap_m\" = [2e-5]\n"
    ));
    assert!(e.contains("duplicate axis"), "{e}");
    let e = err(&format!("{HEAD}[[design]]\nkind = \"grid\"\naxes.\"meshes.0.gapp_m\" = [1e-5]\n"));
    assert!(e.contains("unknown field `gapp_m`"), "{e}");
    let e =
        err(&format!("{HEAD}[[design]]\nkind = \"grid\"\naxes.\"motors.inertia_kg_m2\" = [1]\n"));
    assert!(e.contains("does not resolve to a config field"), "{e}");
    let e = err(&format!("{HEAD}[[design]]\nkind = \"grid\"\naxes.defect_tooth = [\"x\"]\n"));
    assert!(e.contains("expected an integer"), "{e}");
    let e = err(&format!("{HEAD}[[design]]\nkind = \"grid\"\naxes.defect_tooth = [1, 31]\n"));
    assert!(e.contains("31") && e.contains("1..=30"), "{e}");
    let e = err(&format!("{HEAD}[[design]]\nkind = \"cube\"\n"));
    assert!(e.contains("unknown design kind `cube`") && e.contains("lhs"), "{e}");
    let e = err(&format!(
        "{HEAD}[[design]]\nkind = \"zip\"\naxes.gap_m = [1e-5, 2e-5]\naxes.defect_size = [0.1]\n"
    ));
    assert!(e.contains("equal lengths"), "{e}");
    let e = err(&format!(
        "{HEAD}[[design]]\nkind = \"random\"\nn = 3\naxes.restitution = {{ uniform = [0.9, 0.1] }}\n"
    ));
    assert!(e.contains("lo < hi"), "{e}");
    let e = err(&HEAD.replace("t_end_s = 0.02", "t_end_s = \"long\""));
    assert!(e.contains("sim.t_end_s") && e.contains("invalid type"), "{e}");
    let e = err(&HEAD.replace("[sim]", "[sim]\ndtt = 1"));
    assert!(e.contains("sim.dtt") && e.contains("unknown field `dtt`"), "{e}");
    let e = err(&HEAD.replace("\"paper\"", "\"papr\""));
    assert!(e.contains("unknown preset `papr`") && e.contains("paper"), "{e}");
    let e = err(&HEAD.replace("steady_start_s = 0.01", "steady_start_s = 0.5"));
    assert!(e.contains("sim.steady_start_s") && e.contains("[0, t_end_s)"), "{e}");
}

#[test]
fn list_design_and_paths() {
    let s = parse(&format!(
        "{HEAD}[[design]]\nkind = \"list\"\ncases = [{{ defect_size = 0.1 }}, {{ defect_size = 0.2, \"meshes.0.coast_flank\" = false }}]\n"
    ))
    .unwrap();
    assert_eq!(s.plan.len(), 2);
    assert_eq!(s.spec.axes[1].ty, ColumnType::Boolean);
    assert_eq!(s.plan.case(0).values[1], None);
    assert!(!s.case_plan(1).unwrap().config.meshes[0].coast_flank);
    assert!(s.case_plan(0).unwrap().config.meshes[0].coast_flank);
}

#[test]
fn model_file_relative_to_the_spec_and_generators() {
    let dir = std::env::temp_dir().join(format!("gearsim-spec-model-{}", std::process::id()));
    std::fs::create_dir_all(dir.join("models")).unwrap();
    let mut cfg = gearsim_core::presets::paper();
    cfg.meshes[0].gap_m = 42e-6;
    std::fs::write(dir.join("models/box.toml"), cfg.to_toml_string()).unwrap();
    let text = "[base]\nmodel = \"models/box.toml\"\n[sim]\nt_end_s = 0.02\nsteady_start_s = 0.01\n\
                [[design]]\nkind = \"grid\"\naxes.defect_tooth = { range = [2, 8, 3] }\n\
                axes.\"load.torque_n_m\" = { range = [0.0, 1.0, 0.5] }\n";
    let s = Sweep::parse(text, "s.toml", &dir, "s").unwrap();
    assert_eq!(s.spec.base_source, "model:models/box.toml");
    assert_eq!(s.spec.base.meshes[0].gap_m, 42e-6);
    assert_eq!(s.plan.len(), 3 * 3);
    assert_eq!(s.case_plan(8).unwrap().config.defects[0].tooth, 8);
    assert_eq!(s.case_plan(8).unwrap().config.load.torque_n_m, 1.0);
    let e = Sweep::parse(&text.replace("box.toml", "nope.toml"), "s.toml", &dir, "s").unwrap_err();
    assert!(e.to_string().starts_with("s.toml:2:9: `base.model`: cannot read"), "{e}");
    std::fs::remove_dir_all(&dir).unwrap();
}

/// Issue 13: every bad value names its field and what is allowed.
#[test]
fn every_bad_value_names_its_field() {
    let grid = |axes: &str| format!("{HEAD}[[design]]\nkind = \"grid\"\n{axes}");
    let cases: Vec<(&str, String, Vec<&str>)> = vec![
        (
            "negative seed",
            HEAD.replace("master_seed = 3", "master_seed = -1"),
            vec!["`master_seed`", "0..="],
        ),
        (
            "seed beyond 64 bits",
            HEAD.replace("master_seed = 3", "master_seed = 99999999999999999999"),
            vec!["`master_seed`", "out of range"],
        ),
        ("fractional repeats", format!("repeats = 2.5\n{HEAD}"), vec!["`repeats`", "whole number"]),
        (
            "[design] instead of [[design]]",
            format!("{HEAD}[design]\nkind = \"grid\"\naxes.gap_m = [1e-5]\n"),
            vec!["`design`", "[[design]]"],
        ),
        (
            "stray key in an axis table",
            grid("axes.gap_m = { linspace = [1e-5, 2e-5, 3], bogus = 1 }\n"),
            vec!["design.0.axes.gap_m", "bogus"],
        ),
        (
            "integer range that overflows",
            grid("axes.defect_tooth = { range = [-9223372036854775808, 9223372036854775807] }\n"),
            vec!["design.0.axes.defect_tooth.range", "more than"],
        ),
        (
            "float range that overflows",
            grid("axes.gap_m = { range = [0.0, 1e300, 1e-300] }\n"),
            vec!["design.0.axes.gap_m.range", "more than"],
        ),
        (
            "wrong type in [run]",
            format!("{HEAD}[run]\nrows_per_part = -1\n"),
            vec!["`run.rows_per_part`"],
        ),
        (
            "string in [run]",
            format!("{HEAD}[run]\ncase_timeout_s = \"10\"\n"),
            vec!["`run.case_timeout_s`", "expected a number"],
        ),
        (
            "NaN in [sim]",
            HEAD.replace("t_end_s = 0.02", "t_end_s = nan"),
            vec!["`sim.t_end_s`", "NaN", "finite"],
        ),
        (
            "inf in [base] set",
            HEAD.replace(
                "preset = \"paper\"",
                "preset = \"paper\"\nset = { \"meshes.0.gap_m\" = inf }",
            ),
            vec!["`base.set.meshes.0.gap_m`", "inf", "finite"],
        ),
        (
            "NaN in an axis",
            grid("axes.gap_m = [1e-5, nan]\n"),
            vec!["`design.0.axes.gap_m.1`", "NaN"],
        ),
        (
            "-inf in a distribution",
            format!(
                "{HEAD}[[design]]\nkind = \"random\"\nn = 2\naxes.gap_m = {{ uniform = [1e-5, -inf] }}\n"
            ),
            vec!["design.0.axes.gap_m.uniform", "inf"],
        ),
        (
            "axis also fixed in [base] set",
            HEAD.replace(
                "preset = \"paper\"",
                "preset = \"paper\"\nset = { \"meshes.0.gap_m\" = 3e-5 }",
            ) + "[[design]]\nkind = \"grid\"\naxes.gap_m = [1e-5, 2e-5]\n",
            vec!["`design.0.axes.gap_m`", "base.set.meshes.0.gap_m", "conflict"],
        ),
        (
            "duplicate values in an axis",
            grid("axes.gap_m = [1e-5, 2e-5, 1e-5]\n"),
            vec!["`design.0.axes.gap_m`", "item 3 (1e-5) repeats item 1", "allow_duplicates"],
        ),
        (
            "typo in [features] signals",
            format!("{HEAD}[features]\nsignals = [\"mesh1_forse\"]\n"),
            vec!["`features.signals.0`", "`mesh1_forse` matches no signal", "mesh1_force"],
        ),
        (
            "short t_end_s without steady_start_s",
            HEAD.replace("t_end_s = 0.02\nsteady_start_s = 0.01\n", "t_end_s = 0.02\n"),
            vec!["t.toml:5:", "`sim.t_end_s`", "steady_start_s"],
        ),
        (
            "unknown warning code",
            format!("{HEAD}[run]\nallow_warnings = [\"base-pitch-mismach\"]\n"),
            vec!["`run.allow_warnings.0`", "base-pitch-mismatch"],
        ),
        (
            "memory limit of zero",
            format!("{HEAD}[run]\nmemory_limit_gb = 0\n"),
            vec!["`run.memory_limit_gb`", "gigabytes > 0"],
        ),
    ];
    let mut failures = Vec::new();
    for (what, text, want) in &cases {
        match parse(text) {
            Ok(_) => failures.push(format!("{what}: accepted")),
            Err(e) => {
                let e = e.to_string();
                for w in want {
                    if !e.contains(w) {
                        failures.push(format!("{what}: expected `{w}` in: {e}"));
                    }
                }
            }
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

/// Duplicate values are allowed, with a warning, under `allow_duplicates = true`; a known
/// warning is silenced by `[run] allow_warnings` and by the CLI's list.
#[test]
fn allow_duplicates_and_allow_warnings() {
    let text = format!(
        "{HEAD}[[design]]\nkind = \"grid\"\nallow_duplicates = true\naxes.gap_m = [1e-5, 2e-5, 1e-5]\n"
    );
    let s = parse(&text).unwrap();
    assert_eq!(s.plan.len(), 3);
    assert!(s.warnings.iter().any(|w| w.code == "duplicate-values"), "{:?}", s.warnings);
    let codes = |s: &Sweep, also: &[String]| -> Vec<String> {
        s.shown_warnings(also).map(|w| w.code.clone()).collect()
    };
    // The paper preset's gears do not share a base pitch: a known warning.
    assert!(codes(&s, &[]).contains(&"base-pitch-mismatch".to_string()));
    assert!(!codes(&s, &["base-pitch-mismatch".into()]).contains(&"base-pitch-mismatch".into()));
    let quiet = parse(&format!(
        "{text}[run]\nallow_warnings = [\"base-pitch-mismatch\", \"duplicate-values\"]\n"
    ))
    .unwrap();
    assert!(
        codes(&quiet, &[]).iter().all(|c| c != "base-pitch-mismatch" && c != "duplicate-values")
    );
    // Silencing is not part of the spec's identity.
    assert_eq!(quiet.hash, s.hash);
}

#[test]
fn sensor_chain_errors_name_their_field_and_the_record_bounds_the_waveforms() {
    let grid = "[[design]]\nkind = \"grid\"\naxes.defect_size = [0.0, 0.5]\n";
    let e = err(&format!("{HEAD}[features]\nnoise_snr_db = 30\n{grid}"));
    assert!(e.contains("`features.noise_snr_db`") && e.contains("[sensor] noise_snr_db"), "{e}");
    let e = err(&format!("{HEAD}[sensor]\nrate_hz = 50\n{grid}"));
    assert!(e.contains("`sensor.rate_hz`") && e.contains("100 to 1e7"), "{e}");
    let e = err(&format!("{HEAD}[sensor]\nrate_hz = 5000\nbits = 12\n{grid}"));
    assert!(e.contains("bits"), "{e}");
    let e = err(&format!(
        "{HEAD}[sensor]\nrate_hz = 5000\n[waveforms]\nsignals = [\"motor_torque\"]\nrate_hz = 2500\n{grid}"
    ));
    assert!(e.contains("`waveforms.rate_hz`") && e.contains("[sensor] rate_hz = 2500"), "{e}");
    // The 5 kHz record of a 0.02 s run ends before 0.02 s: a window to the end does not fit,
    // the default window (to the end of the record) does.
    let e = err(&format!(
        "{HEAD}[sensor]\nrate_hz = 5000\n[waveforms]\nsignals = [\"motor_torque\"]\nstart_s = 0.01\nduration_s = 0.01\n{grid}"
    ));
    assert!(e.contains("`waveforms.duration_s`") && e.contains("sensor record"), "{e}");
    let s = parse(&format!(
        "{HEAD}[sensor]\nrate_hz = 5000\nnoise_snr_db = 20\n[waveforms]\nsignals = [\"motor_torque\"]\nstart_s = 0.01\n{grid}"
    ))
    .unwrap();
    let w = s.spec.waveforms.as_ref().unwrap();
    assert_eq!(w.rate_hz, 5000.0);
    // 10 to 5 kHz: the filter has 102 taps, so the record's samples sit at 5.1 + 0.2 j ms up
    // to 14.9 ms (201 solver samples); from 10 ms on it holds j = 25..49: 25 samples.
    let taps = gearsim_core::features::Resampler::new(10_000.0, 5_000.0).unwrap().taps();
    assert_eq!(taps, 102);
    assert_eq!(w.count(), 25);
    // A default chain keeps the spec hash of a spec without [sensor].
    let plain = parse(&format!("{HEAD}{grid}")).unwrap();
    let explicit = parse(&format!("{HEAD}[sensor]\nanti_alias = true\n{grid}")).unwrap();
    assert_eq!(plain.hash, explicit.hash);
    assert_ne!(plain.hash, s.hash);
}

/// The operating-condition axes: `supply_omega_rad_s` sets the supply and the synchronous
/// speed together; `load_seed` and `load_random_rms` set the random load given in the base.
#[test]
fn operating_condition_axes_set_their_fields() {
    let head = HEAD.replace(
        "preset = \"paper\"\n",
        "preset = \"paper\"\nset = { \"load.random\" = { rms_n_m = 2.0, band_hz = [1.0, 20.0] } }\n",
    );
    let s = parse(&format!(
        "{head}[[design]]\nkind = \"grid\"\naxes.supply_omega_rad_s = [251.2, 376.8]\naxes.load_seed = [1, 2]\naxes.load_random_rms = [0.5]\n"
    ))
    .unwrap();
    assert_eq!(s.spec.axes[0].paths, ["motor.supply_omega_rad_s", "motor.synchronous_omega_rad_s"]);
    let c = s.case_plan(3).unwrap().config;
    assert_eq!((c.motor.supply_omega_rad_s, c.motor.synchronous_omega_rad_s), (376.8, 376.8));
    let r = c.load.random.unwrap();
    assert_eq!((r.seed, r.rms_n_m, r.band_hz), (2, 0.5, [1.0, 20.0]));
    assert_ne!(s.case_plan(0).unwrap().sim_id, s.case_plan(1).unwrap().sim_id);
}

/// A trajectory: unit after unit, each through the zipped severity steps; the unit number goes
/// to `unit_path`, the step is a label; the default split keeps each unit's run whole.
#[test]
fn trajectory_runs_each_unit_through_growing_severity() {
    let head = HEAD.replace(
        "preset = \"paper\"\n",
        "preset = \"paper\"\nset = { \"load.random\" = { rms_n_m = 2.0, band_hz = [1.0, 20.0] } }\n",
    );
    let s = parse(&format!(
        "{head}[[design]]\nkind = \"trajectory\"\nunits = [4, 9, 2]\nunit_path = \"load.random.seed\"\n\
         axes.defect_size = [0.0, 0.2, 0.4, 0.6]\naxes.gap_m = [5e-5, 5e-5, 4e-5, 3e-5]\n"
    ))
    .unwrap();
    let names: Vec<&str> = s.spec.axes.iter().map(|a| a.name.as_str()).collect();
    assert_eq!(names, ["defect_size", "gap_m", "unit", "trajectory_step"]);
    assert_eq!(s.plan.len(), 12);
    let case = |i: u64| s.case_plan(i).unwrap();
    let c5 = case(5);
    assert_eq!(c5.params.values[2..], [Some(Value::Int(9)), Some(Value::Int(1))]);
    assert_eq!(c5.config.load.random.as_ref().unwrap().seed, 9);
    assert_eq!(c5.config.defects[0].size, Some(0.2));
    assert_eq!(c5.config.meshes[1].gap_m, 5e-5);
    assert_eq!(case(11).config.defects[0].size, Some(0.6));
    assert!(s.spec.axes[3].paths.is_empty());
    // Every step of a unit lands in one split.
    let splits = s.splits();
    for u in 0..3 {
        let of: Vec<Option<u8>> = (0..4).map(|k| splits[u * 4 + k]).collect();
        assert!(of.iter().all(|&x| x == of[0]), "unit {u}: {of:?}");
    }
    // Errors name the field.
    let e = err(&format!(
        "{head}[[design]]\nkind = \"trajectory\"\nunits = [1, 1]\nunit_path = \"load.random.seed\"\naxes.defect_size = [0.1]\n"
    ));
    assert!(e.contains("design.0.units") && e.contains("repeats"), "{e}");
    let e = err(&format!(
        "{HEAD}[[design]]\nkind = \"trajectory\"\nunits = [1]\naxes.defect_size = [0.1]\n"
    ));
    assert!(e.contains("design.0.unit_path") && e.contains("scatter.seed"), "{e}");
    let e = err(&format!("{head}[[design]]\nkind = \"trajectory\"\naxes.defect_size = [0.1]\n"));
    assert!(e.contains("needs `units"), "{e}");
}

/// The memory estimate counts the columns a case's simulation records: its featurised signals
/// with the hub angles of the angle reference (plus time), or every signal when a `features.*`
/// axis lets one simulation serve settings that read different signals.
#[test]
fn the_memory_estimate_counts_the_recorded_columns() {
    let columns = |axes: &str| {
        let text = format!(
            "{HEAD}[features]\nsignals = [\"gear*_alpha\"]\n[[design]]\nkind = \"grid\"\n{axes}\n"
        );
        let s = parse(&text).unwrap();
        let (_, (_, memory)) = s.checked.expect("the cases were checked");
        (memory.columns, s)
    };
    let (fixed, s) = columns("axes.defect_size = [0.0, 0.5]");
    // Four hub accelerations, four hub angles, time.
    assert_eq!(fixed, 9);
    let (_, (_, memory)) = s.checked.unwrap();
    assert!(memory.bytes > 9 * memory.samples * 8, "{memory:?}");
    let (varied, s) = columns("axes.\"features.duration_s\" = [0.005, 0.01]");
    let (model, _) = gearsim_core::Model::new(&s.spec.base).unwrap();
    assert_eq!(varied, model.signals.len() as u64 + 1);
}

/// The two probes of issue 32: a post-processing axis that would change a fact every row
/// shares (the waveform rate; the feature columns) is refused before anything is written,
/// naming the axis, its value and the fact; one that changes neither is accepted.
#[test]
fn an_axis_that_changes_the_dataset_schema_is_refused_naming_it() {
    let head = HEAD.replace("t_end_s = 0.02", "t_end_s = 0.05");
    let e = err(&format!(
        "{head}[waveforms]\nsignals = [\"mesh1_force\"]\nstart_s = 0.03\nduration_s = 0.005\n\
         [[design]]\nkind = \"grid\"\naxes.sensor_rate_hz = [2000.0, 5000.0]\n"
    ));
    assert!(
        e.contains("`design.0.axes.sensor_rate_hz`")
            && e.contains("`sensor_rate_hz` = 2000.0 changes the waveform rate of the dataset (10000 Hz) to 2000 Hz"),
        "{e}"
    );
    let e = err(&format!("{head}[[design]]\nkind = \"grid\"\naxes.\"features.peaks\" = [5, 3]\n"));
    assert!(
        e.contains("`design.0.axes.features.peaks`")
            && e.contains("(case 1: features.peaks=3)")
            && e.contains("`features.peaks` = 3 changes the feature columns of the dataset"),
        "{e}"
    );
    // The same rates without waveforms, and the base's peak count, are fine.
    let s = parse(&format!(
        "{head}[[design]]\nkind = \"grid\"\naxes.sensor_rate_hz = [2000.0, 5000.0]\n"
    ))
    .unwrap();
    assert_eq!(s.plan.len(), 2);
    let peaks = FeatureConfig::default().peaks;
    parse(&format!("{head}[[design]]\nkind = \"grid\"\naxes.\"features.peaks\" = [{peaks}]\n"))
        .unwrap();
}

#[test]
fn a_duplicate_key_is_named() {
    let e = parse(&format!("name = \"a\"\nname = \"b\"\n{HEAD}")).unwrap_err().to_string();
    assert!(e.contains("t.toml:2:1") && e.contains("duplicate key `name`"), "{e}");
}

#[test]
fn a_units_grid_times_a_random_block_warns_that_every_unit_repeats_the_draws() {
    let head =
        "master_seed = 3\n[base]\npreset = \"rig\"\n[sim]\nt_end_s = 0.1\nsteady_start_s = 0.05\n";
    let draws = "axes.load_torque = { uniform = [20.0, 50.0] }\n";
    let shared = parse(&format!(
        "{head}[[design]]\nkind = \"grid\"\naxes.scatter_seed = [1, 2]\n\
         [[design]]\nkind = \"random\"\nn = 2\n{draws}"
    ))
    .unwrap();
    let w: Vec<&SpecWarning> =
        shared.warnings.iter().filter(|w| w.code == "draws-shared-by-units").collect();
    assert_eq!(w.len(), 1, "{:?}", shared.warnings);
    assert!(
        w[0].message.contains("`design.1` (random)")
            && w[0].message.contains("load_torque")
            && w[0].message.contains("scatter_seed = { int = [1, N] }"),
        "{}",
        w[0].message
    );
    // The unit drawn in the same block: each unit's own draws, no warning.
    let own = parse(&format!(
        "{head}[[design]]\nkind = \"lhs\"\nn = 4\naxes.scatter_seed = {{ int = [1, 2] }}\n{draws}"
    ))
    .unwrap();
    assert!(own.warnings.iter().all(|w| w.code != "draws-shared-by-units"), "{:?}", own.warnings);
}
