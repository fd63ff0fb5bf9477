//! The shipped benchmark's small sibling end to end (docs/benchmark.md): `sweeps/bench-mini.toml`
//! runs, every side of every scheme has cases and the Hugging Face views exist; then
//! `examples/benchmark.py` trains the random forest and the 1D-CNN under the `unit` and
//! `condition` splits and prints its table, each row with cases per side and scores in [0, 1].
//! The Python half is skipped without python3, numpy, scikit-learn, torch and the gearsim
//! package, unless `GEARSIM_REQUIRE_PY=1` (as in `.ci/run`).

mod sweep_common;

use std::path::Path;

use sweep_common::*;

#[test]
fn bench_mini_runs_and_the_benchmark_prints_its_table() {
    let d = scratch("bench-mini");
    let out = d.join("bench-mini");
    let (c, e) = sweep(&root().join("sweeps/bench-mini.toml"), &out, &[]);
    assert_eq!(c, 0, "{e}");
    let card = std::fs::read_to_string(out.join("_README.md")).unwrap();
    for config in ["cases", "random", "unit", "condition", "severity"] {
        let row = card
            .lines()
            .find(|l| l.starts_with(&format!("| `{config}` |")))
            .unwrap_or_else(|| panic!("no split view `{config}` in the card"));
        let n: Vec<usize> =
            row.split('|').skip(2).take(3).map(|x| x.trim().parse().unwrap()).collect();
        assert!(n.iter().all(|&k| k > 0), "{config}: cases per side {n:?}");
    }
    let script = root().join("examples/benchmark.py");
    let args = [
        out.as_path(),
        Path::new("--seeds"),
        Path::new("2"),
        Path::new("--epochs"),
        Path::new("1"),
    ];
    let Some((o, text)) = python_check(&script, &args) else { return };
    assert!(o.status.success(), "{text}");
    let rows: Vec<Vec<&str>> = text
        .lines()
        .filter(|l| l.starts_with("| random forest") || l.starts_with("| 1D-CNN"))
        .map(|l| l.split('|').map(str::trim).collect())
        .collect();
    assert_eq!(rows.len(), 4, "two models x two schemes:\n{text}");
    for scheme in ["unit", "condition"] {
        assert_eq!(rows.iter().filter(|r| r[3] == scheme).count(), 2, "{text}");
    }
    for r in &rows {
        let (train, test): (usize, usize) = (r[4].parse().unwrap(), r[5].parse().unwrap());
        assert!(train > test && test > 0, "{r:?}");
        for cell in [r[6], r[7]] {
            let (m, sd) = cell.split_once(" +- ").unwrap_or_else(|| panic!("{cell}"));
            let (m, sd): (f64, f64) = (m.parse().unwrap(), sd.parse().unwrap());
            assert!((0.0..=1.0).contains(&m) && sd >= 0.0, "{r:?}");
        }
        let chance: f64 = r[8].parse().unwrap();
        assert!(chance > 0.0 && chance < 1.0, "{r:?}");
    }
    let _ = std::fs::remove_dir_all(&d);
}
