//! `gearsim report` on the smoke sweep (24 cases: defect size 0, 0.5, 0.8 x gap x tooth, with
//! noise repeats): the HTML exists, holds its figures, and its detectability table names the
//! best feature and its AUC for each severity; a partial dataset (one shard of two) says so.
//! Then `examples/train_classifier.py` trains a scikit-learn classifier on it with the `split`
//! column and prints its scores (skipped without the Python modules unless
//! `GEARSIM_REQUIRE_PY=1`, as in `.ci/run`).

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
