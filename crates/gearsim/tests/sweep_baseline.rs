//! `[baseline]` end to end on the real binary: `DIR.baseline/cases.parquet` appears once every
//! case has its row, its columns are the unit's healthy history's statistics (a healthy record
//! judged without itself, a case that is not ok neither judged nor in any history), and they
//! are the same whatever the threads or the sharding.

mod sweep_common;

use std::collections::HashMap;
use std::path::Path;

use sweep::arrow_array::cast::AsArray;
use sweep::arrow_array::types::{Float64Type, UInt32Type, UInt64Type};
use sweep::arrow_array::{Array, RecordBatch};
use sweep_common::*;

/// Two rig units, five cases each: four healthy at four loads (one of them past the motor's
/// breakdown torque, so `stalled`), one with a soft tooth.
fn spec() -> String {
    spec_with("")
}

/// [`spec`] with `extra` lines in its `[baseline]` table.
fn spec_with(extra: &str) -> String {
    format!(
        "master_seed = 3\n[base]\npreset = \"rig\"\n[sim]\nt_end_s = 0.25\nsteady_start_s = 0.1\n\
     [sensor]\nrate_hz = 20000\nchannels = [{{ signals = \"housing_accel_*\", noise_rms = 0.5 }}]\n\
     [baseline]\nmin_records = 3\n{extra}\
     [[design]]\nkind = \"grid\"\naxes.scatter_seed = [1, 2]\n\
     [[design]]\nkind = \"list\"\ncases = [\n\
       {{ load_torque = 30.0, defect_size = 0.0 }},\n\
       {{ load_torque = 40.0, defect_size = 0.0 }},\n\
       {{ load_torque = 200.0, defect_size = 0.0 }},\n\
       {{ load_torque = 35.0, defect_size = 0.5 }},\n\
       {{ load_torque = 45.0, defect_size = 0.0 }},\n\
       {{ load_torque = 50.0, defect_size = 0.0 }},\n]\n"
    )
}

fn read(path: &Path) -> RecordBatch {
    let b = sweep::dataset::open_part(path).unwrap();
    let mut batches: Vec<RecordBatch> = b.build().unwrap().map(Result::unwrap).collect();
    assert_eq!(batches.len(), 1, "a dozen rows are one batch");
    batches.remove(0)
}

fn f64s(b: &RecordBatch, name: &str) -> Vec<Option<f64>> {
    let c = b.column_by_name(name).unwrap_or_else(|| panic!("no column {name}"));
    let a = c.as_primitive::<Float64Type>();
    (0..a.len()).map(|i| (!a.is_null(i)).then(|| a.value(i))).collect()
}

/// Sample mean and standard deviation.
fn mean_std(x: &[f64]) -> (f64, f64) {
    let m = x.iter().sum::<f64>() / x.len() as f64;
    let v = x.iter().map(|v| (v - m).powi(2)).sum::<f64>() / (x.len() - 1) as f64;
    (m, v.sqrt())
}

#[test]
fn baseline_columns_judge_each_case_against_its_own_units_healthy_history() {
    let d = scratch("baseline");
    let spec = write_spec(&d, "b.toml", &spec());
    let out = d.join("ds");
    let (c, e) = sweep(&spec, &out, &["--threads", "2"]);
    assert_eq!(c, 1, "one case stalls (exit 1: not every case ok): {e}");
    let view = d.join("ds.baseline").join("cases.parquet");
    let b = read(&view);
    assert_eq!(b.num_rows(), 12);
    let idx = b.column_by_name("case_index").unwrap().as_primitive::<UInt64Type>().clone();
    assert_eq!(idx.values().to_vec(), (0..12).collect::<Vec<u64>>(), "sorted by case index");
    let status: Vec<String> = {
        let s = b.column_by_name("status").unwrap().as_string::<i32>().clone();
        (0..12).map(|i| s.value(i).to_string()).collect()
    };
    assert_eq!(status[2], "stalled", "{status:?}");
    assert_eq!(status[8], "stalled", "{status:?}");
    let healthy = b.column_by_name("healthy").unwrap().as_boolean().clone();
    let records = b.column_by_name("baseline_records").unwrap().as_primitive::<UInt32Type>();
    let rms = f64s(&b, "housing_accel_top__rms");
    let z = f64s(&b, "housing_accel_top__rms_base_z");
    let (na4, var) =
        (f64s(&b, "housing_accel_top__na4"), f64s(&b, "housing_accel_top__tsa_residual_var"));
    let na4_star = f64s(&b, "housing_accel_top__na4_star");
    for i in 0..12 {
        let unit: Vec<usize> = if i < 6 { (0..6).collect() } else { (6..12).collect() };
        if status[i] != "ok" {
            assert!(records.is_null(i) && z[i].is_none() && na4_star[i].is_none(), "row {i}");
            continue;
        }
        // The history: the unit's healthy ok rows, this one left out.
        let hist: Vec<usize> =
            unit.into_iter().filter(|&j| j != i && status[j] == "ok" && healthy.value(j)).collect();
        assert_eq!(records.value(i) as usize, hist.len(), "row {i}");
        assert_eq!(hist.len(), if healthy.value(i) { 3 } else { 4 }, "row {i}");
        let (m, s) = mean_std(&hist.iter().map(|&j| rms[j].unwrap()).collect::<Vec<_>>());
        let want = (rms[i].unwrap() - m) / s;
        let got = z[i].unwrap();
        assert!((got - want).abs() <= 1e-9 * want.abs().max(1.0), "row {i}: {got} vs {want}");
        let mean_var = hist.iter().map(|&j| var[j].unwrap()).sum::<f64>() / hist.len() as f64;
        let want = na4[i].unwrap() * (var[i].unwrap() / mean_var).powi(2);
        let got = na4_star[i].unwrap();
        assert!((got - want).abs() <= 1e-9 * want.abs(), "row {i}: NA4* {got} vs {want}");
    }
    let card = std::fs::read_to_string(out.join(".huggingface.yaml")).unwrap();
    assert!(card.contains("config_name: baseline") && card.contains("ds.baseline/cases.parquet"));

    // One thread, and two shards (the view appears only when the second completes the
    // dataset): the same values, bit for bit.
    let (c, e) = sweep(&spec, &d.join("t1"), &["--threads", "1"]);
    assert_eq!(c, 1, "{e}");
    let (c, e) = sweep(&spec, &d.join("sh"), &["--threads", "1", "--shard", "0/2"]);
    assert!(c <= 1, "{e}");
    assert!(!d.join("sh.baseline").exists(), "no baseline view before every case has its row");
    let (c, e) = sweep(&spec, &d.join("sh"), &["--threads", "1", "--shard", "1/2"]);
    assert!(c <= 1, "{e}");
    let bits = |b: &RecordBatch| -> HashMap<String, Vec<Option<u64>>> {
        let s = b.schema();
        s.fields()
            .iter()
            .filter(|f| f.name().ends_with("_base_z") || f.name().ends_with("_star"))
            .map(|f| {
                let v = f64s(b, f.name()).into_iter().map(|x| x.map(f64::to_bits)).collect();
                (f.name().clone(), v)
            })
            .collect()
    };
    let first = bits(&b);
    assert!(first.len() > 100, "a z-score per measured feature: {}", first.len());
    assert_eq!(first, bits(&read(&d.join("t1.baseline").join("cases.parquet"))), "1 vs 2 threads");
    assert_eq!(first, bits(&read(&d.join("sh.baseline").join("cases.parquet"))), "2 shards");
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn with_a_condition_the_level_is_the_nearest_healthy_record_and_the_spread_the_units() {
    let d = scratch("baseline-condition");
    let spec = write_spec(&d, "c.toml", &spec_with("condition = [\"load_torque\"]\n"));
    let (c, e) = sweep(&spec, &d.join("ds"), &["--threads", "2"]);
    assert_eq!(c, 1, "{e}");
    let b = read(&d.join("ds.baseline").join("cases.parquet"));
    let status = b.column_by_name("status").unwrap().as_string::<i32>().clone();
    let healthy = b.column_by_name("healthy").unwrap().as_boolean().clone();
    let load = f64s(&b, "load_torque");
    let rms = f64s(&b, "housing_accel_top__rms");
    let z = f64s(&b, "housing_accel_top__rms_base_z");
    for i in (0..12).filter(|&i| status.value(i) == "ok") {
        let unit = if i < 6 { 0..6 } else { 6..12 };
        let hist: Vec<usize> =
            unit.filter(|&j| j != i && status.value(j) == "ok" && healthy.value(j)).collect();
        let nearest = *hist
            .iter()
            .min_by(|&&a, &&b| {
                let da = (load[a].unwrap() - load[i].unwrap()).abs();
                da.total_cmp(&(load[b].unwrap() - load[i].unwrap()).abs())
            })
            .unwrap();
        let (_, s) = mean_std(&hist.iter().map(|&j| rms[j].unwrap()).collect::<Vec<_>>());
        let want = (rms[i].unwrap() - rms[nearest].unwrap()) / s;
        let got = z[i].unwrap();
        assert!((got - want).abs() <= 1e-9 * want.abs().max(1.0), "row {i}: {got} vs {want}");
    }
    let _ = std::fs::remove_dir_all(&d);
}

/// The shipped 8-unit study, cut to 32 cases of 0.25 s: every unit gets its own draws (4 each,
/// no load twice), and the view is written.
#[test]
fn the_shipped_unit_study_gives_each_unit_draws_of_its_own() {
    let d = scratch("baseline-shipped");
    let text = std::fs::read_to_string(root().join("sweeps/rig-baseline-units.toml"))
        .unwrap()
        .replace("n = 960", "n = 32")
        .replace("t_end_s = 1.5", "t_end_s = 0.25")
        .replace("steady_start_s = 0.5", "steady_start_s = 0.1");
    let spec = write_spec(&d, "units.toml", &text);
    let (c, e) = sweep(&spec, &d.join("ds"), &[]);
    assert_eq!(c, 0, "{e}");
    let b = read(&d.join("ds.baseline").join("cases.parquet"));
    assert_eq!(b.num_rows(), 32);
    let unit = b
        .column_by_name("scatter_seed")
        .unwrap()
        .as_primitive::<sweep::arrow_array::types::Int64Type>()
        .clone();
    let mut per_unit = [0; 8];
    (0..32).for_each(|i| per_unit[unit.value(i) as usize - 1] += 1);
    assert_eq!(per_unit, [4; 8], "a Latin hypercube over the unit: equal shares");
    let mut loads: Vec<f64> = f64s(&b, "load_torque").into_iter().map(Option::unwrap).collect();
    loads.sort_by(f64::total_cmp);
    loads.dedup();
    assert_eq!(loads.len(), 32, "no load repeats across units or cases");
    // `min_records = 5`: a unit of fewer healthy records (besides the case) gets NaN.
    let records = b.column_by_name("baseline_records").unwrap().as_primitive::<UInt32Type>();
    let z = f64s(&b, "housing_accel_top__rms_base_z");
    for i in 0..32 {
        let enough = records.value(i) >= 5;
        assert_eq!(z[i].unwrap().is_finite(), enough, "row {i}: {} records", records.value(i));
    }
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn bad_baseline_settings_name_the_field_and_what_is_allowed() {
    let d = scratch("baseline-bad");
    let cases = [
        (
            "[baseline]\nmin_records = 1\n",
            "`baseline.min_records`: 1: must be an integer in [2, 1000000]",
        ),
        ("[baseline]\nrecords = 3\n", "unknown field `records`, expected one of `min_records`"),
        ("baseline = 3\n", "expected a table: [baseline]"),
        (
            "[baseline]\ncondition = [\"load_torque\"]\n",
            "`baseline.condition.0`: `load_torque` is not an axis of the spec (it has none)",
        ),
        (
            "[baseline]\nneighbours = 2\n",
            "`baseline.neighbours`: needs `condition`: the neighbours are the nearest",
        ),
    ];
    for (k, (extra, want)) in cases.iter().enumerate() {
        // A top-level key goes before the first table.
        let text = if extra.starts_with('[') {
            format!("{}{extra}", head(0.02))
        } else {
            format!("{extra}{}", head(0.02))
        };
        let spec = write_spec(&d, &format!("b{k}.toml"), &text);
        let (c, e) = sweep(&spec, &d.join(format!("o{k}")), &[]);
        assert_eq!(c, 2, "{extra}: {e}");
        assert!(e.contains(want), "{extra}: {e}");
        assert!(!d.join(format!("o{k}")).exists(), "nothing written for a refused spec");
    }
    let _ = std::fs::remove_dir_all(&d);
}

/// `gearsim features --spec F` takes F's `[baseline]`: a dataset made without one gets its view
/// from its stored waveforms, over the recomputed rows (equal to the source's with an f32
/// record).
#[test]
fn features_from_waveforms_take_the_baseline_of_the_spec_given() {
    let d = scratch("baseline-features");
    let src = "master_seed = 3\n[base]\npreset = \"rig\"\n[sim]\nt_end_s = 0.3\nsteady_start_s = 0.1\n\
         [sensor]\nrate_hz = 20000\nprecision = \"f32\"\n\
         channels = [{ signals = \"housing_accel_*\", noise_rms = 0.5 }]\n\
         [waveforms]\nsignals = [\"housing_accel_*\", \"motor_*\", \"tacho_*\"]\n";
    let design = "[[design]]\nkind = \"grid\"\naxes.scatter_seed = [1, 2]\n\
         [[design]]\nkind = \"list\"\ncases = [\n\
           { load_torque = 30.0, defect_size = 0.0 },\n\
           { load_torque = 40.0, defect_size = 0.0 },\n\
           { load_torque = 35.0, defect_size = 0.5 },\n\
           { load_torque = 45.0, defect_size = 0.0 },\n]\n";
    let plain = write_spec(&d, "src.toml", &format!("{src}{design}"));
    let with = write_spec(
        &d,
        "with.toml",
        &format!("{src}[baseline]\nmin_records = 2\ncondition = [\"load_torque\"]\n{design}"),
    );
    let (c, e) = sweep(&plain, &d.join("src"), &[]);
    assert_eq!(c, 0, "{e}");
    assert!(!d.join("src.baseline").exists(), "no [baseline], no view");
    let (src_dir, new_dir) = (d.join("src"), d.join("new"));
    let out = gearsim(&[
        "features",
        src_dir.to_str().unwrap(),
        "--out",
        new_dir.to_str().unwrap(),
        "--spec",
        with.to_str().unwrap(),
        "--progress",
        "none",
    ]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let b = read(&d.join("new.baseline").join("cases.parquet"));
    assert_eq!(b.num_rows(), 8);
    let z = f64s(&b, "housing_accel_top__rms_base_z");
    assert!(z.iter().all(|v| v.is_some_and(f64::is_finite)), "{z:?}");
    let card = std::fs::read_to_string(new_dir.join(".huggingface.yaml")).unwrap();
    assert!(card.contains("config_name: baseline"), "{card}");
    let _ = std::fs::remove_dir_all(&d);
}
