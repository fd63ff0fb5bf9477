//! Physical outcomes a sweep must keep apart from tool errors: a defect that would drift
//! against its own gear is refused before anything runs (it would mislabel every
//! gear-synchronous feature), and a load above the motor's breakdown torque gives the status
//! `stalled` with its message, not a silent run or a `failed` row.

mod sweep_common;

use sweep_common::*;

/// Every record batch of the case parts of the dataset at `out`.
fn case_batches(out: &std::path::Path) -> Vec<sweep::arrow_array::RecordBatch> {
    files(out, "cases")
        .into_iter()
        .filter(|n| n.ends_with(".parquet") && !n.starts_with('.'))
        .flat_map(|n| {
            sweep::dataset::open_part(&out.join("cases").join(n)).unwrap().build().unwrap()
        })
        .map(|b| b.unwrap())
        .collect()
}

#[test]
fn a_defect_on_a_driven_gear_with_unequal_base_pitches_is_a_sweep_error() {
    let d = scratch("driven-drift");
    // The paper's radii do not mesh with its teeth counts: gear 2 is driven through unequal
    // base pitches.
    let spec = write_spec(
        &d,
        "s.toml",
        &format!(
            "{}[[design]]\nkind = \"grid\"\naxes.defect_gear = [\"gear1\", \"gear2\"]\n",
            head(0.01)
        ),
    );
    let out = d.join("out");
    let (code, err) = sweep(&spec, &out, &[]);
    assert_ne!(code, 0, "a drifting defect must be refused");
    for needle in ["defect_gear", "gear2", "defects.0.gear", "base radii", "rig"] {
        assert!(err.contains(needle), "`{needle}` missing from: {err}");
    }
    assert!(!out.join("_spec.json").exists(), "nothing may be written: {err}");
    // The same axis on the `rig` preset (equal base pitches) runs.
    let spec = write_spec(
        &d,
        "r.toml",
        "master_seed = 1\n[base]\npreset = \"rig\"\n[sim]\nt_end_s = 0.02\nsteady_start_s = 0.01\noutput_rate_hz = 20000\n[[design]]\nkind = \"grid\"\naxes.defect_gear = [\"gear1\", \"gear2\"]\n",
    );
    let (code, err) = sweep(&spec, &d.join("rig"), &[]);
    assert_eq!(code, 0, "{err}");
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn a_load_above_breakdown_gives_the_stalled_status() {
    let d = scratch("stall");
    // Output torque x (30/20)^2 at the motor: 30 N m is 67.5 N m, 100 N m is 225 N m, over the
    // 130 N m breakdown torque.
    let spec = write_spec(
        &d,
        "s.toml",
        "master_seed = 1\n[base]\npreset = \"rig\"\n[sim]\nt_end_s = 1.0\nsteady_start_s = 0.5\noutput_rate_hz = 20000\n[[design]]\nkind = \"grid\"\naxes.load_torque = [30.0, 100.0]\n",
    );
    let out = d.join("out");
    let (code, err) = sweep(&spec, &out, &[]);
    let rows = rows(&out);
    assert_eq!(rows.len(), 2, "{err}");
    let status = |i: u64| rows.iter().find(|r| r.0 == i).map(|r| r.1.clone()).unwrap();
    assert_eq!(status(0), "ok", "{err}");
    assert_eq!(status(1), "stalled", "{err}");
    assert!(err.contains("stalled"), "the summary must count it: {err}");
    // A stalled case is an outcome of the physics, reported by the exit code like any case
    // that did not end ok.
    assert_ne!(code, 0);
    let _ = std::fs::remove_dir_all(&d);
}

/// Issue 11: a sweep over fault kinds and severities (the cases of sweeps/rig-faults.toml,
/// shortened) runs, and every row carries its labels as typed columns; healthy rows have nulls.
#[test]
fn fault_kind_sweeps_label_every_row() {
    use sweep::arrow_array::Array;
    use sweep::arrow_array::cast::AsArray;
    use sweep::arrow_array::types::{Float64Type, Int64Type};
    let d = scratch("labels");
    let text = shortened_rig_spec("rig-faults");
    let spec = write_spec(&d, "f.toml", &text);
    let out = d.join("out");
    let (code, err) = sweep(&spec, &out, &[]);
    assert_eq!(code, 0, "{err}");
    let mut labels = Vec::new();
    for b in case_batches(&out) {
        let col = |n: &str| b.column(b.schema().index_of(n).unwrap()).clone();
        let (h, k, g, t, s) = (
            col("healthy"),
            col("fault_kind"),
            col("fault_gear"),
            col("fault_tooth"),
            col("fault_severity"),
        );
        for i in 0..b.num_rows() {
            let text = |a: &sweep::arrow_array::ArrayRef| {
                (!a.is_null(i)).then(|| a.as_string::<i32>().value(i).to_string())
            };
            labels.push((
                h.as_boolean().value(i),
                text(&k),
                text(&g),
                (!t.is_null(i)).then(|| t.as_primitive::<Int64Type>().value(i)),
                (!s.is_null(i)).then(|| s.as_primitive::<Float64Type>().value(i)),
            ));
        }
    }
    assert_eq!(labels.len(), 14);
    let healthy: Vec<_> = labels.iter().filter(|l| l.0).collect();
    assert_eq!(healthy, [&(true, None, None, None, None)]);
    for kind in ["stiffness", "crack", "pitting", "broken", "missing"] {
        let of: Vec<_> = labels.iter().filter(|l| l.1.as_deref() == Some(kind)).collect();
        assert!(!of.is_empty(), "{kind}");
        for l in of {
            assert_eq!((l.2.as_deref(), l.3), (Some("gear1"), Some(1)), "{kind}");
            assert!(l.4.is_some_and(|s| s > 0.0 && s <= 1.0), "{kind}: {l:?}");
        }
    }
    let _ = std::fs::remove_dir_all(&d);
}

/// Issue 36: `sweeps/phm2009.toml`, shortened, writes the PHM 2009 challenge's record shape:
/// the input and output accelerometers and the 10-pulse tachometer as three waveforms at
/// 200 kHz / 3, every case labelled, the eccentric gear with its offset as severity.
#[test]
fn the_phm2009_spec_writes_the_challenge_s_channels_and_labels() {
    use sweep::arrow_array::Array;
    use sweep::arrow_array::cast::AsArray;
    use sweep::arrow_array::types::Float64Type;
    let d = scratch("phm2009");
    let text = std::fs::read_to_string(root().join("sweeps/phm2009.toml"))
        .unwrap()
        .replace("t_end_s = 1.505", "t_end_s = 0.1")
        .replace("steady_start_s = 0.5", "steady_start_s = 0.05")
        .replace("start_s = 0.5\nduration_s = 1.0", "start_s = 0.05\nduration_s = 0.04")
        .replace("axes.scatter_seed = [1, 2, 3, 4]", "axes.scatter_seed = [1, 2]")
        .replace(
            "[188.49555921538757, 219.9114857512855, 251.32741228718345, 282.7433388230814, 314.1592653589793]",
            "[188.49555921538757, 314.1592653589793]",
        );
    assert!(text.contains("t_end_s = 0.1") && text.contains("[1, 2]\n"), "spec changed: {text}");
    let spec = write_spec(&d, "phm.toml", &text);
    let out = d.join("out");
    let (code, err) = sweep(&spec, &out, &[]);
    assert_eq!(code, 0, "{err}");
    let mut labels = Vec::new();
    for b in case_batches(&out) {
        let col = |n: &str| b.column(b.schema().index_of(n).unwrap()).clone();
        let (k, g, s) = (col("fault_kind"), col("fault_gear"), col("fault_severity"));
        for i in 0..b.num_rows() {
            let text = |a: &sweep::arrow_array::ArrayRef| {
                (!a.is_null(i)).then(|| a.as_string::<i32>().value(i).to_string())
            };
            let sev = (!s.is_null(i)).then(|| s.as_primitive::<Float64Type>().value(i));
            labels.push((text(&k), text(&g), sev));
        }
    }
    assert_eq!(labels.len(), 2 * 2 * 2 * 5);
    let count = |kind: Option<&str>, gear: Option<&str>, sev: Option<f64>| {
        labels.iter().filter(|l| (l.0.as_deref(), l.1.as_deref(), l.2) == (kind, gear, sev)).count()
    };
    assert_eq!(count(None, None, None), 8);
    assert_eq!(count(Some("broken"), Some("gear1"), Some(0.25)), 8);
    assert_eq!(count(Some("broken"), Some("gear4"), Some(0.7)), 8);
    assert_eq!(count(Some("missing"), Some("gear3"), Some(1.0)), 8);
    assert_eq!(count(Some("eccentric"), Some("gear2"), Some(5e-5)), 8);
    let waves = d.join("out.waveforms");
    let part = files(&waves, "").into_iter().find(|n| n.ends_with(".parquet")).unwrap();
    let mut rows = 0;
    for batch in sweep::dataset::open_part(&waves.join(part)).unwrap().build().unwrap() {
        let b = batch.unwrap();
        for signal in ["housing_accel_input", "housing_accel_output", "tacho_gear1"] {
            let field = b.schema().field_with_name(signal).unwrap().clone();
            let rate: f64 = field.metadata()["rate_hz"].parse().unwrap();
            assert_eq!(rate, 200_000.0 / 3.0, "{signal}");
            let list = b.column(b.schema().index_of(signal).unwrap()).as_list::<i32>().clone();
            for i in 0..b.num_rows() {
                // 0.04 s at 66,666.67 samples/s, both ends included.
                assert_eq!(list.value(i).len(), 2667, "{signal}");
            }
        }
        rows += b.num_rows();
    }
    assert_eq!(rows, 40);
    let _ = std::fs::remove_dir_all(&d);
}
