//! `gearsim report` on the smoke sweep (24 cases: defect size 0, 0.5, 0.8 x gap x tooth, with
//! noise repeats): the HTML exists, holds its figures, and its detectability table names the
//! best feature and its AUC for each severity; a partial dataset (one shard of two) says so.
//! Then `examples/train_classifier.py` trains a scikit-learn classifier on it with the `split`
//! column and prints its scores (skipped without the Python modules unless
//! `GEARSIM_REQUIRE_PY=1`, as in `.ci/run`). And on a fault-kind study of two units: every kind
//! and severity against healthy, and every pair of kinds, with its n and intervals.

mod sweep_common;

use std::process::Command;

use sweep_common::*;

fn report(out: &std::path::Path, html: &std::path::Path, figs: &std::path::Path) -> String {
    let o = gearsim(&[
        "report",
        out.to_str().unwrap(),
        "--out",
        html.to_str().unwrap(),
        "--svg-dir",
        figs.to_str().unwrap(),
    ]);
    let text = String::from_utf8_lossy(&o.stdout).into_owned();
    assert!(o.status.success(), "{text}{}", String::from_utf8_lossy(&o.stderr));
    std::fs::read_to_string(html).expect("report html")
}

/// Runs a Python script on `dir`: its output, or `None` (skipped) when python3 or a module is
/// missing and `GEARSIM_REQUIRE_PY` is not 1.
fn python(script: &std::path::Path, dir: &std::path::Path) -> Option<String> {
    let require = std::env::var("GEARSIM_REQUIRE_PY").is_ok_and(|v| v == "1");
    let o = match Command::new("python3").arg(script).arg(dir).output() {
        Ok(o) => o,
        Err(e) if !require => {
            eprintln!("skipped {}: no python3 ({e})", script.display());
            return None;
        }
        Err(e) => panic!("python3: {e}"),
    };
    let text =
        format!("{}{}", String::from_utf8_lossy(&o.stdout), String::from_utf8_lossy(&o.stderr));
    if o.status.code() == Some(3) && !require {
        eprintln!("skipped {}: {text}", script.display());
        return None;
    }
    assert!(o.status.success(), "{}: {text}", script.display());
    Some(text)
}

#[test]
fn report_and_classifier_on_the_smoke_sweep() {
    let d = scratch("report");
    let spec = root().join("sweeps/smoke.toml");
    let out = d.join("smoke");
    // One shard of two first: a partial dataset.
    let (c, e) = sweep(&spec, &out, &["--shard", "0/2"]);
    assert!(c == 0 || c == 1, "{e}");
    let partial = report(&out, &d.join("partial.html"), &d.join("figs-partial"));
    assert!(
        partial.contains("id=\"partial\"") && partial.contains("12 of 24 cases present"),
        "{partial}"
    );
    let (c, e) = sweep(&spec, &out, &["--shard", "1/2"]);
    assert!(c == 0 || c == 1, "{e}");
    assert!(merge(&out, &[]).complete);

    let html = report(&out, &d.join("report.html"), &d.join("figs"));
    assert!(!html.contains("id=\"partial\""), "a complete dataset is not called partial");
    assert!(html.starts_with("<!DOCTYPE html>"));
    assert!(
        !html.contains("<script") && !html.contains("src=\""),
        "self-contained: no scripts, no external files"
    );
    let n_svg = html.matches("<svg").count();
    assert!(n_svg >= 5, "{n_svg} figures");
    let figs: Vec<_> = std::fs::read_dir(d.join("figs")).unwrap().flatten().collect();
    assert_eq!(figs.len(), n_svg, "every figure is also an SVG file");
    assert!(figs.iter().any(|f| f.file_name().to_string_lossy() == "detectability.svg"));
    assert!(
        figs.iter().any(|f| f.file_name().to_string_lossy().starts_with("response-defect_size-"))
    );
    // The best feature per severity, with its AUC.
    let best = &html[html.find("id=\"best-per-severity\"").expect("best-per-severity table")..];
    let best = &best[..best.find("</table>").unwrap()];
    for sev in ["0.5000", "0.8000"] {
        let row = best
            .split("<tr>")
            .find(|r| r.contains(&format!(">{sev}<")))
            .unwrap_or_else(|| panic!("severity {sev}: {best}"));
        assert!(row.contains("<code>") && row.contains("__"), "{row}");
        let auc: f64 = row
            .split("<td class=\"num\">")
            .nth(2)
            .unwrap()
            .split('<')
            .next()
            .unwrap()
            .parse()
            .unwrap();
        assert!(
            (0.0..=1.0).contains(&auc) && (auc - 0.5).abs() > 0.25,
            "severity {sev}: AUC {auc} (a defect of 0.5 is easy to see)"
        );
    }
    assert!(html.contains("id=\"detectability-table\"") && html.contains("<th>monotone</th>"));
    assert!(html.contains("id=\"failures\"") && html.contains("id=\"timings\""));

    // The dataset as the Python readers see it (no windows here: one waveform row per case).
    if let Some(text) = python(&root().join("tests/python/check_dataset.py"), &out) {
        assert!(text.contains(" passed, 0 failed"), "{text}");
    }
    // The end-to-end Python example.
    let Some(text) = python(&root().join("examples/train_classifier.py"), &out) else { return };
    for s in ["train accuracy: ", "val accuracy: ", "test accuracy: ", "most important features: "]
    {
        assert!(text.contains(s), "`{s}` in {text}");
    }
    let _ = std::fs::remove_dir_all(&d);
}

/// The cells of the rows of table `id` in `html` (tags stripped).
fn table_rows(html: &str, id: &str) -> Vec<Vec<String>> {
    let at = html.find(&format!("id=\"{id}\"")).unwrap_or_else(|| panic!("no table {id}"));
    let table = &html[at..at + html[at..].find("</table>").unwrap()];
    table
        .split("<tr>")
        .skip(2)
        .map(|row| {
            row.split("<td")
                .skip(1)
                .map(|cell| {
                    let inner = &cell[cell.find('>').unwrap() + 1..];
                    let mut text = String::new();
                    let mut tag = false;
                    for c in inner.split("</td>").next().unwrap().chars() {
                        match c {
                            '<' => tag = true,
                            '>' => tag = false,
                            c if !tag => text.push(c),
                            _ => {}
                        }
                    }
                    text
                })
                .collect()
        })
        .collect()
}

/// An interval cell `v [lo, hi]`: the three numbers, each in [0, 1], lo <= v <= hi.
fn interval(cell: &str) -> (f64, f64, f64) {
    let (v, rest) = cell.split_once(" [").unwrap_or_else(|| panic!("no interval in `{cell}`"));
    let (lo, hi) = rest.trim_end_matches(']').split_once(", ").unwrap();
    let p = |x: &str| x.parse::<f64>().unwrap_or_else(|_| panic!("`{x}` in `{cell}`"));
    let (v, lo, hi) = (p(v), p(lo), p(hi));
    assert!((0.0..=1.0).contains(&v) && lo <= v && v <= hi && (0.0..=1.0).contains(&hi), "{cell}");
    (v, lo, hi)
}

#[test]
fn the_report_of_a_kinds_study_shows_every_kind_with_n_and_an_interval() {
    let d = scratch("report-kinds");
    let text = shortened_rig_spec("rig-scatter-faults");
    let spec = write_spec(&d, "k.toml", &text);
    let out = d.join("out");
    let (c, e) = sweep(&spec, &out, &[]);
    assert_eq!(c, 0, "{e}");
    let html = report(&out, &d.join("report.html"), &d.join("figs"));
    // 2 units x (1 healthy + 13 fault points): each point has 2 cases, 2 healthy.
    let rows = table_rows(&html, "kinds-vs-healthy");
    let kinds = ["broken", "crack", "missing", "pitting", "stiffness"];
    for kind in kinds {
        let of: Vec<_> = rows.iter().filter(|r| r[0] == kind).collect();
        assert!(!of.is_empty(), "{kind}: {rows:?}");
        for r in &of {
            let n_fault = if r[1] == "all" { 2 * (of.len() - 1) } else { 2 };
            assert_eq!((r[2].as_str(), r[3].parse::<usize>().unwrap()), ("2", n_fault), "{r:?}");
            assert!(r[4].contains("__"), "a feature column: {r:?}");
            interval(&r[5]);
            // Two units: leave-one-unit-out scores every case, or says it cannot.
            if r[7] != "-" {
                interval(&r[7]);
                assert_eq!(r[8], (2 + n_fault).to_string(), "{r:?}");
            }
        }
    }
    assert_eq!(rows.len(), 13 + 4, "13 fault points and 4 kinds with several severities");
    let pairs = table_rows(&html, "kinds-vs-kinds");
    assert_eq!(pairs.len(), kinds.len() * (kinds.len() - 1) / 2, "{pairs:?}");
    for r in &pairs {
        interval(&r[5]);
    }
    assert!(html.contains("other scatter_seeds"), "grouped by unit");
    assert!(
        html.contains("<div class=\"wide\"><table id=\"kinds-vs-healthy\">"),
        "scrolls, not overflows"
    );
    let _ = std::fs::remove_dir_all(&d);
}
