//! A sweep builds each case's model once at run time: the cases of one simulation (equal
//! `sim_id`: they differ only in their sensor chain, features or noise seed) share one build
//! (`gearsim_core::model::builds` counts `Model::new` calls). Its own test binary, so that no
//! other test builds models while it counts.

use std::sync::atomic::AtomicBool;

use sweep::runner::NoProgress;
use sweep::{RunOptions, Shard, Sweep};

#[test]
fn a_run_builds_one_model_per_simulation() {
    let text = "master_seed = 5\nrepeats = 2\n[base]\npreset = \"paper\"\n[sim]\nt_end_s = 0.04\n\
                steady_start_s = 0.02\noutput_rate_hz = 20000\n[[design]]\nkind = \"grid\"\n\
                axes.defect_size = [0.0, 0.5, 0.8]\naxes.noise_snr_db = [20.0, 40.0]\n";
    let sweep = Sweep::parse(text, "builds.toml", std::path::Path::new("."), "builds").unwrap();
    assert_eq!(sweep.plan.len(), 12);
    // The dataset in a folder of its own: its split views land beside it, inside `tmp`.
    let tmp = std::env::temp_dir().join(format!("gearsim-model-builds-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&tmp);
    let out = tmp.join("out");
    let opts = RunOptions {
        out: out.clone(),
        threads: 2,
        shard: Shard::ALL,
        resume: false,
        retry_failed: false,
        break_lock: false,
    };
    let before = gearsim_core::model::builds();
    let summary = sweep::run(&sweep, &opts, &mut NoProgress, &AtomicBool::new(false)).unwrap();
    let built = gearsim_core::model::builds() - before;
    let _ = std::fs::remove_dir_all(&tmp);
    // 3 defect sizes: 3 simulations, each serving 2 noise levels x 2 repeats.
    assert_eq!((summary.ran, summary.simulations), (12, 3));
    assert_eq!(built, summary.simulations, "Model::new calls during the run");
}
