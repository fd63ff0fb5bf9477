//! The `scatter_seed` axis (docs/sweeps.md, "Axes"; docs/model.md, "Manufacturing scatter"): a
//! physical axis, so each value is another unit with a simulation of its own (`sim_id`), while
//! the noise repeats of one unit share its simulation; on a base without `[scatter]` it is an
//! error naming the axis.

use std::path::Path;

use sweep::Sweep;

const HEAD: &str = "master_seed = 3\nrepeats = 2\n[base]\npreset = \"rig\"\n[sim]\nt_end_s = 0.02\nsteady_start_s = 0.01\noutput_rate_hz = 10000\n";

#[test]
fn each_scatter_seed_is_a_unit_and_repeats_share_it() {
    let text = format!("{HEAD}[[design]]\nkind = \"grid\"\naxes.scatter_seed = [1, 2]\n");
    let s = Sweep::parse(&text, "t.toml", Path::new("."), "t").unwrap();
    assert_eq!(s.plan.len(), 4);
    let axis = &s.spec.axes[0];
    assert_eq!(
        (axis.name.as_str(), axis.paths.as_slice()),
        ("scatter_seed", &["scatter.seed".to_string()][..])
    );
    let cases: Vec<_> = (0..4).map(|i| s.case_plan(i).unwrap()).collect();
    let seeds: Vec<u64> = cases.iter().map(|c| c.config.scatter.as_ref().unwrap().seed).collect();
    assert_eq!(seeds, [1, 1, 2, 2], "repeats vary fastest");
    let sim: Vec<String> = cases.iter().map(|c| c.sim_id.clone()).collect();
    assert_eq!(sim[0], sim[1], "noise repeats of one unit share a simulation");
    assert_ne!(sim[0], sim[2], "another unit is another simulation");
    assert!(cases.iter().all(|c| gearsim_core::validate(&c.config).is_ok()));
    let paper = text.replace("preset = \"rig\"", "preset = \"paper\"");
    let e =
        Sweep::parse(&paper, "t.toml", Path::new("."), "t").map(|_| ()).unwrap_err().to_string();
    assert!(e.contains("scatter_seed"), "{e}");
}
