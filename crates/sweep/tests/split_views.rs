//! The split views (docs/dataset.md, "Splits"): once every case has its row, `DIR.splits/` holds
//! the case rows cut by side, one folder per split column, and the card maps them to Hugging
//! Face `train`/`validation`/`test`. Checked against the spec's own assignment: every row on the
//! side its column says, no simulation and no unit on two sides, no case lost or doubled; a
//! dataset missing a shard has no views and a card of one `all_rows` split.

use std::collections::{BTreeMap, HashMap};
use std::path::Path;
use std::sync::atomic::AtomicBool;

use sweep::arrow_array::Array;
use sweep::arrow_array::cast::AsArray;
use sweep::arrow_array::types::UInt64Type;
use sweep::dataset::open_part;
use sweep::runner::NoProgress;
use sweep::spec::split::SPLITS;
use sweep::{RunOptions, Shard, Sweep};

const SPEC: &str = "master_seed = 3\n[base]\npreset = \"rig\"\n[sim]\nt_end_s = 0.02\nsteady_start_s = 0.01\noutput_rate_hz = 10000\n\
     [[design]]\nkind = \"grid\"\naxes.scatter_seed = [1, 2, 3, 4, 5]\naxes.defect_size = [0.0, 0.5]\naxes.noise_snr_db = [20.0, 40.0]\n";

/// `(case_index, sim_id, side column)` of every row of a view file.
fn view_rows(path: &Path, column: &str) -> Vec<(u64, String, Option<String>)> {
    let reader = open_part(path).unwrap().build().unwrap();
    let mut out = Vec::new();
    for batch in reader {
        let b = batch.unwrap();
        let idx = b.column_by_name("case_index").unwrap().as_primitive::<UInt64Type>().clone();
        let sim = b.column_by_name("sim_id").unwrap().as_string::<i32>().clone();
        let side = b.column_by_name(column).unwrap().as_string::<i32>().clone();
        for i in 0..b.num_rows() {
            out.push((
                idx.value(i),
                sim.value(i).to_string(),
                side.is_valid(i).then(|| side.value(i).to_string()),
            ));
        }
    }
    out
}

fn run(sweep: &Sweep, out: &Path, shard: Shard) {
    let opts = RunOptions {
        out: out.to_path_buf(),
        threads: 2,
        shard,
        resume: false,
        retry_failed: false,
        break_lock: false,
    };
    let s = sweep::run(sweep, &opts, &mut NoProgress, &AtomicBool::new(false)).unwrap();
    assert_eq!(s.not_ok, 0, "{:?}", s.counts);
}

#[test]
fn a_complete_dataset_has_hugging_face_splits_that_keep_simulations_and_units_apart() {
    let sweep = Sweep::parse(SPEC, "t.toml", Path::new("."), "t").unwrap();
    let n = sweep.plan.len();
    assert_eq!(n, 20);
    let plans: Vec<_> = (0..n).map(|i| sweep.case_plan(i).unwrap()).collect();
    let tmp = std::env::temp_dir().join(format!("gearsim-split-views-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&tmp);
    let out = tmp.join("ds");
    let views = tmp.join("ds.splits");

    // Half the shards: no views, and the card's one config reads every row.
    run(&sweep, &out, Shard { index: 0, count: 2 });
    assert!(!views.exists(), "views of an incomplete dataset");
    let yaml = std::fs::read_to_string(out.join(".huggingface.yaml")).unwrap();
    assert!(yaml.contains("- split: all_rows\n    path: \"cases/*.parquet\""), "{yaml}");
    assert!(!yaml.contains("ds.splits"), "{yaml}");

    run(&sweep, &out, Shard { index: 1, count: 2 });
    let yaml = std::fs::read_to_string(out.join(".huggingface.yaml")).unwrap();
    let card = std::fs::read_to_string(out.join("_README.md")).unwrap();
    assert!(card.contains(&yaml), "the card's front matter is the YAML:\n{card}");
    let mut columns = vec![("cases".to_string(), "split".to_string(), sweep.splits())];
    for (scheme, sides) in sweep.scheme_splits() {
        columns.push((scheme.name().to_string(), scheme.column(), sides));
    }
    assert!(columns.len() >= 3, "random, unit and severity apply: {}", columns.len());
    for (config, column, sides) in &columns {
        let folder = if config == "cases" { "split" } else { config.as_str() };
        let mut side_of_sim: HashMap<String, String> = HashMap::new();
        let mut side_of_unit: HashMap<u64, String> = HashMap::new();
        let mut seen: BTreeMap<u64, usize> = BTreeMap::new();
        for (k, hf) in ["train", "validation", "test"].into_iter().enumerate() {
            let path = views.join(folder).join(format!("{hf}.parquet"));
            let expected = sides.iter().filter(|s| **s == Some(k as u8)).count();
            let entry =
                format!("  - split: {hf}\n    path: \"../ds.splits/{folder}/{hf}.parquet\"");
            if expected == 0 {
                assert!(!path.exists() && !yaml.contains(&entry), "{config}: empty {hf} listed");
                continue;
            }
            assert!(yaml.contains(&entry), "{config}: no `{entry}` in\n{yaml}");
            let rows = view_rows(&path, column);
            assert_eq!(rows.len(), expected, "{config}/{hf}");
            for (index, sim, side) in rows {
                assert_eq!(side.as_deref(), Some(SPLITS[k]), "{config}/{hf}: case {index}");
                assert_eq!(sides[index as usize], Some(k as u8), "{config}: case {index}");
                let plan = &plans[index as usize];
                assert_eq!(plan.sim_id, sim, "case {index}");
                let unit = plan.config.scatter.as_ref().unwrap().seed;
                let s = side_of_sim.entry(sim.clone()).or_insert_with(|| hf.to_string());
                assert_eq!(s, hf, "{config}: simulation {sim} on two sides");
                let u = side_of_unit.entry(unit).or_insert_with(|| hf.to_string());
                assert_eq!(u, hf, "{config}: unit {unit} on two sides");
                *seen.entry(index).or_default() += 1;
            }
        }
        let kept = sides.iter().filter(|s| s.is_some()).count();
        assert_eq!(seen.len(), kept, "{config}: every case with a side, once");
        assert!(seen.values().all(|&c| c == 1), "{config}: a case twice");
    }
    assert!(yaml.contains("- config_name: cases\n  default: true\n"), "{yaml}");
    assert!(yaml.contains("- config_name: all\n  data_files:\n  - split: all_rows"), "{yaml}");
    let _ = std::fs::remove_dir_all(&tmp);
}
