//! Sensitivity studies end to end, on the real binary (issue 39): a
//! `sobol` and a `morris` study of tiny cases run, sharded and merged, resumed, analysed by
//! `gearsim sensitivity` (text, CSV, JSON; failed cases dropped by block and counted; a grid
//! dataset refused naming why), cross-checked against SALib on the dataset's own table
//! (`tests/python/crosscheck_salib.py --dataset`, skipped without SALib unless
//! `GEARSIM_REQUIRE_PY=1`), and reported.

mod sweep_common;

use std::path::Path;

use sweep_common::*;

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// A `sobol` study of 8 base points over 2 factors (32 cases of 0.02 s) with a third factor,
/// the Hertz constant up to 3e13, that makes some cases diverge (6 of 40, in 3 blocks).
fn sobol_spec() -> String {
    format!(
        "{}[[design]]\nkind = \"sobol\"\nn = 8\nseed = 3\naxes.defect_size = {{ uniform = [0.0, 0.6] }}\naxes.gap_m = {{ uniform = [3e-5, 7e-5] }}\naxes.\"meshes.0.hertz_k\" = {{ loguniform = [1e9, 3e13] }}\naxes.coast_gap_m = {{ truncnormal = [5e-5, 1e-5, 3e-5, 7e-5] }}\ngroups.backlash = [\"gap_m\", \"coast_gap_m\"]\n",
        head(0.02)
    )
}

fn json(dir: &Path, extra: &[&str]) -> serde_json::Value {
    let mut args = vec!["sensitivity", s(dir), "--json"];
    args.extend_from_slice(extra);
    let o = gearsim(&args);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    serde_json::from_slice(&o.stdout).expect("JSON")
}

/// Runs the SALib cross-check of a dataset against its `gearsim sensitivity --json`.
fn salib_agrees(dir: &Path, indices: &serde_json::Value) {
    let file = dir.with_extension("indices.json");
    std::fs::write(&file, indices.to_string()).unwrap();
    let script = root().join("tests/python/crosscheck_salib.py");
    let Some((o, text)) = python_check(&script, &[Path::new("--dataset"), dir, &file]) else {
        return;
    };
    assert!(o.status.success() && text.contains(" passed, 0 failed"), "{text}");
}

#[test]
fn a_sobol_study_runs_shards_resumes_and_gives_indices_with_failed_blocks_dropped() {
    let d = scratch("sobol");
    let spec = write_spec(&d, "sobol.toml", &sobol_spec());
    let o = gearsim(&["sweep", s(&spec), "--dry-run"]);
    let dry = String::from_utf8_lossy(&o.stdout);
    assert!(dry.contains(": 40 cases") && dry.contains("estimate:"), "{dry}");
    // 8 x (3 factors + 2) = 40 cases, in two shards; some diverge (exit 1).
    let out = d.join("out");
    for shard in ["0/2", "1/2"] {
        let (c, e) = sweep(&spec, &out, &["--shard", shard, "--threads", "2"]);
        assert!(c == 0 || c == 1, "{e}");
    }
    let m = merge(&out, &[]);
    assert!(m.complete && m.present == 40, "{m:?}");
    let not_ok: Vec<u64> =
        rows(&out).into_iter().filter(|(_, st)| st != "ok").map(|(i, _)| i).collect();
    assert!(!not_ok.is_empty() && not_ok.len() < 30, "not ok: {not_ok:?}");
    let mut blocks: Vec<u64> = not_ok.iter().map(|i| i / 5).collect();
    blocks.dedup();

    let j = json(&out, &[]);
    assert_eq!(j["design"]["kind"], "sobol");
    assert_eq!(j["design"]["n"], 8);
    let names: Vec<&str> = j["design"]["factors"]
        .as_array()
        .unwrap()
        .iter()
        .map(|f| f["name"].as_str().unwrap())
        .collect();
    assert_eq!(names, ["defect_size", "backlash", "meshes.0.hertz_k"]);
    assert_eq!(j["cases"]["not_ok"], not_ok.len());
    let outputs = j["outputs"].as_array().unwrap();
    assert!(outputs.len() > 20, "{}", outputs.len());
    for o in outputs {
        // Every output drops exactly the blocks with a case not ok (and any with a NaN).
        let dropped = o["points_dropped"].as_u64().unwrap();
        assert!(dropped >= blocks.len() as u64, "{}: {dropped} < {}", o["name"], blocks.len());
        assert_eq!(o["points_used"].as_u64().unwrap() + dropped, 8);
        if o["constant"] == false && o["points_used"].as_u64().unwrap() >= 2 {
            for e in o["ST"].as_array().unwrap() {
                let (v, lo, hi) = (&e["value"], &e["lo"], &e["hi"]);
                assert!(v.is_f64() && lo.as_f64() <= hi.as_f64(), "{o}");
            }
        }
    }
    // The same study in one run gives the same indices, bit for bit.
    let one = d.join("one");
    let (c, e) = sweep(&spec, &one, &["--threads", "1"]);
    assert!(c == 0 || c == 1, "{e}");
    let mut j1 = json(&one, &[]);
    j1["dataset"] = j["dataset"].clone();
    assert_eq!(j1, j, "1 run and 2 shards give other indices");
    // A resume runs nothing more and changes nothing.
    let (c, e) = sweep(&spec, &one, &["--resume"]);
    assert!((c == 0 || c == 1) && e.contains("40 already done"), "{e}");
    salib_agrees(&out, &j);

    // Text and CSV say the same, and name the dropped blocks.
    let o = gearsim(&["sensitivity", s(&out), "--outputs", "motor_torque__rms"]);
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{text}");
    assert!(
        text.contains(&format!("{} dropped: a case missing or not ok", blocks.len())),
        "{text}"
    );
    assert!(text.contains("backlash (gap_m, coast_gap_m)"), "{text}");
    let o = gearsim(&["sensitivity", s(&out), "--csv", "--outputs", "motor_torque__rms"]);
    let csv = String::from_utf8_lossy(&o.stdout);
    let lines: Vec<&str> = csv.lines().collect();
    assert_eq!(
        lines[0],
        "output,unit,index,factor,value,lo,hi,converged,blocks_used,blocks_dropped"
    );
    assert_eq!(lines.len(), 1 + 2 * 3, "{csv}");
    let st0 = j["outputs"]
        .as_array()
        .unwrap()
        .iter()
        .find(|o| o["name"] == "motor_torque__rms")
        .map(|o| o["ST"][0]["value"].as_f64().unwrap())
        .unwrap();
    let row =
        lines.iter().find(|l| l.starts_with("motor_torque__rms,N m,ST,defect_size,")).expect(&csv);
    assert_eq!(row.split(',').nth(4).unwrap().parse::<f64>().unwrap(), st0, "{csv}");

    // A pattern that matches nothing names the columns; bad settings name the setting.
    let o = gearsim(&["sensitivity", s(&out), "--outputs", "nothing_*"]);
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(
        o.status.code() == Some(2) && e.contains("--outputs nothing_*: no feature column matches"),
        "{e}"
    );
    let o = gearsim(&["sensitivity", s(&out), "--confidence", "1.5"]);
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.code() == Some(2) && e.contains("confidence = 1.5: must be in (0, 1)"), "{e}");

    // The report has the section, and no response per axis over 2N values.
    let o = gearsim(&["report", s(&out), "--out", s(&d.join("r.html"))]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let html = std::fs::read_to_string(d.join("r.html")).unwrap();
    for w in [
        "<h2 id=\"sensitivity\">",
        "Total index ST per feature and factor",
        "S1 against ST",
        "id=\"sensitivity-table\"",
        "dropped for that output, never filled",
    ] {
        assert!(html.contains(w), "`{w}` not in the report");
    }
    assert!(!html.contains("id=\"response\""));
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn a_morris_study_gives_mu_star_and_a_grid_dataset_is_refused_naming_why() {
    let d = scratch("morris");
    let spec = write_spec(
        &d,
        "morris.toml",
        &format!(
            "{}[[design]]\nkind = \"morris\"\nr = 4\nlevels = 4\nseed = 2\naxes.defect_size = {{ uniform = [0.0, 0.6] }}\naxes.gap_m = {{ uniform = [3e-5, 7e-5] }}\naxes.restitution = {{ uniform = [0.5, 0.9] }}\n",
            head(0.02)
        ),
    );
    let out = d.join("out");
    let (c, e) = sweep(&spec, &out, &["--threads", "2"]);
    assert_eq!(c, 0, "{e}");
    let j = json(&out, &["--outputs", "motor_torque__*"]);
    assert_eq!(
        (j["design"]["kind"].as_str(), j["design"]["r"].as_u64()),
        (Some("morris"), Some(4))
    );
    // Every case is ok: a trajectory is dropped only where a feature is NaN (a sideband the
    // 0.02 s record cannot resolve), and then in all of them, as the feature is undefined.
    let outputs = j["outputs"].as_array().unwrap();
    let used = |o: &serde_json::Value| o["trajectories_used"].as_u64().unwrap();
    assert!(outputs.iter().any(|o| o["name"] == "motor_torque__rms" && used(o) == 4));
    for o in outputs {
        assert_eq!(used(o) + o["trajectories_dropped"].as_u64().unwrap(), 4, "{o}");
        assert!(used(o) == 0 || used(o) == 4, "{o}");
        if used(o) == 0 {
            continue;
        }
        for f in o["factors"].as_array().unwrap() {
            let (ms, mu) = (f["value"].as_f64().unwrap(), f["mu"].as_f64().unwrap());
            assert!(ms >= mu.abs() - 1e-12 * ms.abs(), "mu* < |mu|: {o}");
        }
    }
    salib_agrees(&out, &j);
    let o = gearsim(&["report", s(&out), "--out", s(&d.join("r.html"))]);
    assert!(o.status.success());
    let html = std::fs::read_to_string(d.join("r.html")).unwrap();
    assert!(html.contains("mu* per feature and factor") && html.contains("id=\"response\""));

    // A grid dataset: refused, naming its design and why.
    let g = write_spec(
        &d,
        "grid.toml",
        &format!("{}[[design]]\nkind = \"grid\"\naxes.defect_size = [0.0, 0.3]\n", head(0.02)),
    );
    let gout = d.join("grid");
    assert_eq!(sweep(&g, &gout, &[]).0, 0);
    let o = gearsim(&["sensitivity", s(&gout)]);
    let e = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{e}");
    assert!(
        e.contains("cannot analyse this dataset: its design is one block (`grid`), not one `sobol` or `morris` block"),
        "{e}"
    );
    let o = gearsim(&["report", s(&gout), "--out", s(&d.join("g.html"))]);
    assert!(o.status.success());
    assert!(!std::fs::read_to_string(d.join("g.html")).unwrap().contains("id=\"sensitivity\""));
    let _ = std::fs::remove_dir_all(&d);
}
