//! The dataset as other tools see it: `tests/python/check_dataset.py` reads a sharded dataset
//! (and its compacted form) with pyarrow and DuckDB and checks the documented columns, types,
//! row count and metadata, the waveform windows, and that every reader pointed at the folder
//! (pyarrow, pandas, Polars, DuckDB, Hugging Face `datasets`) returns exactly the case rows. Skipped when pyarrow or duckdb is missing, unless
//! `GEARSIM_REQUIRE_PY=1` (as in `.ci/run`, which installs them).

mod sweep_common;

use sweep_common::*;

#[test]
fn pyarrow_and_duckdb_read_the_documented_dataset() {
    let d = scratch("python");
    let spec = write_spec(
        &d,
        "py.toml",
        &format!(
            "{}[sensor]\nrate_hz = 10000\n[waveforms]\nsignals = [\"defect_tooth_accel\", \"mesh1_force\"]\nstart_s = 0.03\nduration_s = 0.01\nwindow = {{ length_s = 0.004, hop_s = 0.002 }}\n\
             [[design]]\nkind = \"grid\"\naxes.defect_size = [0.0, 0.5]\naxes.defect_tooth = [1, 2]\naxes.defect_gear = [\"gear1\"]\n\
             [[design]]\nkind = \"list\"\ncases = [{{ \"meshes.0.hertz_k\" = 1.5e10, \"meshes.0.coast_flank\" = true }}, {{ \"meshes.0.hertz_k\" = 1e16 }}]\n",
            head(0.05)
        ),
    );
    let out = d.join("out");
    // Odd case indices have hertz_k = 1e16 and diverge: shard 1/2 exits 1.
    for (shard, code) in [("0/2", 0), ("1/2", 1)] {
        let (c, e) = sweep(&spec, &out, &["--shard", shard]);
        assert_eq!(c, code, "{e}");
    }
    let m = merge(&out, &[]);
    assert!(m.complete && m.status_counts["diverged"] == 4 && m.status_counts["ok"] == 4, "{m:?}");
    let script = root().join("tests/python/check_dataset.py");
    for stage in ["sharded", "compacted"] {
        if stage == "compacted" {
            assert!(merge(&out, &["--compact"]).complete);
        }
        let Some((o, text)) = python_check(&script, &[&out]) else { return };
        assert!(o.status.success(), "{stage}: {text}");
        assert!(text.contains(" passed, 0 failed"), "{text}");
    }
    let _ = std::fs::remove_dir_all(&d);
}
