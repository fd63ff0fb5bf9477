//! Pinned datasets: what two reference sweeps write, to the bit. For each spec the snapshot
//! holds the case count, a digest of `(case_index, case_id, sim_id, split)` in case order, the
//! merged dataset's value digests (cases and waveforms tables, every column but `wall_s`), and a
//! digest of both tables' fields with their metadata (names, types, units, waveform rates and
//! lengths). A refactor of how cases are resolved, run or written must leave every line as it
//! is; a change of output is a decision, never an accident.
//!
//! The specs: `sweeps/smoke.toml` (the paper preset, a `[sensor]` rate, waveforms, grid x zip x
//! repeats) and `tests/golden/rig-sensor.toml` (the rig with its scatter under load, a DAQ chain
//! with noise and an ADC, a post-processing axis that shares simulations, repeats).
//!
//! To accept an intended change (say why in the commit message), rewrite the snapshot with
//!
//! ```text
//! GEARSIM_BLESS=1 cargo test --release -p sweep --test golden
//! ```
//!
//! and commit `tests/golden/sweeps.txt`.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;

use parquet::arrow::arrow_reader::ParquetRecordBatchReaderBuilder;
use sweep::arrow_array::cast::AsArray;
use sweep::arrow_array::types::UInt64Type;
use sweep::hash::sha256_hex;
use sweep::runner::NoProgress;
use sweep::{MergeOptions, RunOptions, Shard, Sweep};

fn manifest_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// The reference specs: snapshot name and path.
fn specs() -> Vec<(&'static str, PathBuf)> {
    let root = manifest_dir();
    vec![
        ("smoke", root.join("../../sweeps/smoke.toml")),
        ("rig-sensor", root.join("tests/golden/rig-sensor.toml")),
    ]
}

/// The Parquet files of a folder, sorted by name.
fn parquet_files(dir: &Path) -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(dir)
        .map(|rd| rd.filter_map(|e| e.ok().map(|e| e.path())).collect())
        .unwrap_or_default();
    v.retain(|p| p.extension().is_some_and(|e| e == "parquet"));
    v.sort();
    v
}

/// `name=type{metadata};` for every field of the first file's Arrow schema (sorted metadata).
fn fields_text(files: &[PathBuf]) -> String {
    let Some(first) = files.first() else { return "none".into() };
    let builder =
        ParquetRecordBatchReaderBuilder::try_new(std::fs::File::open(first).unwrap()).unwrap();
    let mut s = String::new();
    for f in builder.schema().fields() {
        let mut meta: Vec<_> = f.metadata().iter().collect();
        meta.sort();
        write!(s, "{}={:?}{:?};", f.name(), f.data_type(), meta).unwrap();
    }
    s
}

/// `index id sim_id split` lines of every case, in case order.
fn id_lines(files: &[PathBuf]) -> String {
    let mut rows: Vec<(u64, String)> = Vec::new();
    for path in files {
        let reader = ParquetRecordBatchReaderBuilder::try_new(std::fs::File::open(path).unwrap())
            .unwrap()
            .build()
            .unwrap();
        for batch in reader {
            let b = batch.unwrap();
            let col = |n: &str| b.column_by_name(n).unwrap_or_else(|| panic!("no column {n}"));
            let index = col("case_index").as_primitive::<UInt64Type>();
            let (id, sim, split) =
                (col("case_id").as_string::<i32>(), col("sim_id").as_string::<i32>(), col("split"));
            let split = split.as_string::<i32>();
            for r in 0..b.num_rows() {
                let line = format!(
                    "{} {} {} {}\n",
                    index.value(r),
                    id.value(r),
                    sim.value(r),
                    split.value(r)
                );
                rows.push((index.value(r), line));
            }
        }
    }
    rows.sort();
    rows.into_iter().map(|(_, l)| l).collect()
}

/// The snapshot line of one spec, run on 2 threads into a fresh folder and merged.
fn snapshot_line(name: &str, spec: &Path) -> String {
    let sweep = Sweep::load(spec).unwrap_or_else(|e| panic!("{name}: {e}"));
    let tmp = std::env::temp_dir().join(format!("gearsim-golden-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&tmp);
    let out = tmp.join("ds");
    let opts = RunOptions {
        out: out.clone(),
        threads: 2,
        shard: Shard::ALL,
        resume: false,
        retry_failed: false,
        break_lock: false,
    };
    let summary = sweep::run(&sweep, &opts, &mut NoProgress, &AtomicBool::new(false))
        .unwrap_or_else(|e| panic!("{name}: {e}"));
    assert_eq!(summary.not_ok, 0, "{name}: every case runs: {:?}", summary.counts);
    let report = sweep::merge(&out, &MergeOptions::default()).unwrap();
    let cases = parquet_files(&out.join("cases"));
    let mut waves_dir = out.clone().into_os_string();
    waves_dir.push(".waveforms");
    let waves = parquet_files(Path::new(&waves_dir));
    let line = format!(
        "{name} cases={} ids={} values={} waveforms={} fields={}",
        report.present,
        &sha256_hex(id_lines(&cases).as_bytes())[..16],
        report.values_digest.as_deref().map_or("none", |d| &d[..16]),
        report.waveforms_digest.as_deref().map_or("none", |d| &d[..16]),
        &sha256_hex(format!("{}|{}", fields_text(&cases), fields_text(&waves)).as_bytes())[..16],
    );
    let _ = std::fs::remove_dir_all(&tmp);
    line
}

#[test]
fn reference_sweeps_are_unchanged() {
    let mut snapshot = String::new();
    for (name, spec) in specs() {
        writeln!(snapshot, "{}", snapshot_line(name, &spec)).unwrap();
    }
    let path = manifest_dir().join("tests/golden/sweeps.txt");
    if std::env::var_os("GEARSIM_BLESS").is_some() {
        std::fs::write(&path, &snapshot).unwrap();
        return;
    }
    let pinned = std::fs::read_to_string(&path)
        .unwrap_or_else(|e| panic!("{}: {e} (GEARSIM_BLESS=1 writes it)", path.display()));
    assert_eq!(
        snapshot, pinned,
        "a reference sweep's dataset changed; if intended, re-bless with GEARSIM_BLESS=1 and say why"
    );
}
