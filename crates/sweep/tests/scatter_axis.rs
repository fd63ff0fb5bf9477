//! The `scatter_seed` axis (docs/sweeps.md, "Axes"; docs/model.md, "Manufacturing scatter"): a
//! physical axis, so each value is another unit with a simulation of its own (`sim_id`), while
//! the noise repeats of one unit share its simulation; on a base without `[scatter]` it is an
//! error naming the axis.

use std::collections::HashMap;
use std::path::Path;

use sweep::Sweep;
use sweep::spec::SplitSpec;
use sweep::spec::split::Scheme;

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

/// docs/dataset.md, "Splits": with several units, a noise axis and repeats, no simulation and
/// no unit sits on two sides under any scheme, and every scheme has a test side.
#[test]
fn no_simulation_and_no_unit_spans_two_sides_under_any_scheme() {
    let spec = format!(
        "{HEAD}[[design]]\nkind = \"grid\"\naxes.scatter_seed = [1, 2, 3, 4]\naxes.load_torque = [20.0, 35.0, 50.0]\n\
         [[design]]\nkind = \"list\"\ncases = [{{ defect_size = 0.0 }}, {{ defect_size = 0.5 }}, {{ defect_kind = \"crack\", crack_depth = 0.3 }}]\n\
         [[design]]\nkind = \"grid\"\naxes.noise_snr_db = [20.0, 40.0]\n"
    );
    let base = Sweep::parse(&spec, "t.toml", Path::new("."), "t").unwrap();
    assert_eq!(base.plan.len(), 4 * 3 * 3 * 2 * 2);
    let plans: Vec<_> = (0..base.plan.len()).map(|i| base.case_plan(i).unwrap()).collect();
    let check = |what: &str, sides: &[Option<u8>], may_leave_out: bool| {
        let mut of_sim: HashMap<&str, u8> = HashMap::new();
        let mut of_unit: HashMap<u64, u8> = HashMap::new();
        let mut n = [0usize; 3];
        for (c, side) in plans.iter().zip(sides) {
            let Some(side) = *side else {
                assert!(may_leave_out, "{what}: case {} left out", c.params.index);
                continue;
            };
            n[side as usize] += 1;
            let unit = c.config.scatter.as_ref().unwrap().seed;
            assert_eq!(*of_sim.entry(&c.sim_id).or_insert(side), side, "{what}: sim {}", c.sim_id);
            assert_eq!(*of_unit.entry(unit).or_insert(side), side, "{what}: unit {unit}");
        }
        assert!(n.iter().all(|&k| k > 0), "{what}: cases per side {n:?}");
    };
    // The `[split]` of each scheme, set on the parsed sweep (parsing again builds every model).
    let with = |split: SplitSpec| {
        let mut s = base.clone();
        s.spec.split = Some(split);
        s.splits()
    };
    for scheme in Scheme::ALL {
        let split = SplitSpec { scheme: Some(scheme), ..SplitSpec::default() };
        check(scheme.name(), &with(split), matches!(scheme, Scheme::Condition | Scheme::Severity));
    }
    let columns = base.scheme_splits();
    let names: Vec<String> = columns.iter().map(|(s, _)| s.column()).collect();
    assert_eq!(names, ["split_random", "split_unit", "split_condition", "split_severity"]);
    for (scheme, sides) in &columns {
        check(&scheme.column(), sides, true);
    }
    assert_eq!(base.splits(), columns[0].1, "the default is `random`");
    assert_eq!(columns[0].1, columns[1].1, "with units, `random` holds out units");
    // A grouping of one's own that would split simulations (the noise level) is joined.
    let by = vec!["noise_snr_db".to_string(), "load_torque".to_string()];
    check("by noise and load", &with(SplitSpec { scheme: None, by, ..SplitSpec::default() }), true);
}
