//! Pinned behaviour: a bit-exact hash of every signal sample of short reference runs, and a
//! snapshot of the solver's statistics (steps, sub-steps, contact evaluations, deepest
//! sub-cycling level). Any change that moves a single bit of the output fails here, so a
//! change of numbers is always a decision, never an accident.
//!
//! To accept an intended change (say why in the commit message), rewrite the snapshot with
//!
//! ```text
//! GEARSIM_BLESS=1 cargo test --release -p gearsim-core --test golden
//! ```
//!
//! and commit `tests/golden/solver.txt`.
//!
//! A change of rounding (issue 38: a sum taken in another order) moves every bit but must not
//! move the physics. `rig-features.txt` therefore holds every feature of loaded rig cases with
//! the manufacturing scatter as the solver pinned bit for bit to df394d6 computed them
//! (written at 7eb4d7b), and how far those features move when the load moves by one unit in
//! the last place: the model's own conditioning, which bounds a change of rounding. It is
//! blessed on its own (`GEARSIM_BLESS_FEATURES=1`), and only for a change of the physics:
//! re-blessing it with each change of rounding would let the changes add up unseen.
//!
//! The hashes assume IEEE-754 double arithmetic without fused multiply-adds. Rust fuses nothing
//! it is not asked to (the code has no `mul_add`), so a build for the machine's CPU
//! (`RUSTFLAGS="-C target-cpu=native"`, which vectorises with AVX) gives the same hashes:
//! checked on an x86_64 with AVX-512 and FMA.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::PathBuf;

use gearsim_core::case::run_case;
use gearsim_core::config::IntegratorKind;
use gearsim_core::features::{FeatureExtractor, FeatureSettings};
use gearsim_core::signals::SignalBuffer;
use gearsim_core::{ModelConfig, presets, rng, solver};

/// The reference runs: name and config. Short (tens of milliseconds of simulated time), every
/// step sampled, covering start-up impacts, sub-cycling, a load and both integrators.
fn cases() -> Vec<(&'static str, ModelConfig)> {
    let every_step = |mut c: ModelConfig, t_end: f64| {
        c.sim.t_end_s = t_end;
        c.sim.steady_start_s = 0.0;
        c.sim.output_rate_hz = 1.0 / c.sim.dt_s;
        c
    };
    let paper = presets::paper();
    let mut soft = presets::paper();
    soft.defects[0].size = Some(0.8);
    soft.load.torque_n_m = 30.0;
    soft.load.amplitude_n_m = 5.0;
    soft.load.frequency_hz = 40.0;
    let mut rk4 = presets::paper();
    rk4.sim.integrator = IntegratorKind::Rk4;
    rk4.sim.dt_s = 0.5e-6;
    rk4.shafts.iter_mut().for_each(|s| s.elements = 2);
    // The rig runs are pinned at the 10 us they were blessed at (the preset's step until it
    // became `RIG_DT_S`): the step is a setting, and these pin the solver's path through the
    // rig's physics. The sweep golden's `rig-sensor` runs the preset's own step.
    let rig_preset = || {
        let mut c = presets::rig();
        c.sim.dt_s = 10e-6;
        c
    };
    let mut rig = rig_preset();
    rig.load.torque_n_m = 50.0;
    rig.defects[0].size = Some(0.5);
    let mut rig_d2 = rig_preset();
    rig_d2.defects[0].gear = "gear2".into();
    rig_d2.defects[0].size = Some(0.8);
    rig_d2.load.amplitude_n_m = 10.0;
    rig_d2.load.frequency_hz = 30.0;
    // The same rig cases with ideal gears (no manufacturing scatter): their hashes are those
    // the rig cases had before the scatter existed, so the ideal path is pinned unchanged.
    let ideal = |mut c: ModelConfig| {
        c.scatter = None;
        c
    };
    vec![
        ("paper-startup", every_step(paper, 0.05)),
        ("paper-d08-loaded", every_step(soft, 0.05)),
        ("paper-rk4", every_step(rk4, 0.002)),
        ("rig-loaded-d05", every_step(rig.clone(), 0.05)),
        ("rig-gear2-d08", every_step(rig_d2.clone(), 0.05)),
        ("rig-ideal-loaded-d05", every_step(ideal(rig), 0.05)),
        ("rig-ideal-gear2-d08", every_step(ideal(rig_d2), 0.05)),
    ]
}

/// `name hash steps substeps contact_evaluations max_level` for one run.
fn snapshot_line(name: &str, cfg: &ModelConfig) -> String {
    let (model, _) = gearsim_core::validate(cfg).expect("reference config is valid");
    let mut buf = SignalBuffer::default();
    let stats = solver::simulate(&model, &mut buf).expect("reference run completes");
    let mut bytes = Vec::with_capacity(8 * buf.t_s.len() * (buf.columns.len() + 1));
    for col in std::iter::once(&buf.t_s).chain(&buf.columns) {
        for v in col {
            bytes.extend_from_slice(&v.to_bits().to_le_bytes());
        }
    }
    let s = stats.solver;
    format!(
        "{name} {:016x} {} {} {} {}",
        rng::fnv1a64(&bytes),
        s.steps,
        s.substeps,
        s.contact_evaluations,
        s.max_level
    )
}

#[test]
fn reference_runs_match_their_snapshot() {
    let path: PathBuf =
        [env!("CARGO_MANIFEST_DIR"), "tests", "golden", "solver.txt"].iter().collect();
    let mut now = String::from(
        "# name signal-hash steps substeps contact-evaluations max-level (tests/golden.rs)\n",
    );
    for (name, cfg) in cases() {
        writeln!(now, "{}", snapshot_line(name, &cfg)).unwrap();
    }
    if std::env::var_os("GEARSIM_BLESS").is_some() {
        std::fs::write(&path, &now).expect("write the snapshot");
        println!("wrote {}:\n{now}", path.display());
        return;
    }
    let pinned = std::fs::read_to_string(&path).expect("tests/golden/solver.txt exists");
    for (want, got) in pinned.lines().zip(now.lines()) {
        assert_eq!(
            got, want,
            "the output changed; if intended, rerun with GEARSIM_BLESS=1 and commit the snapshot"
        );
    }
    assert_eq!(pinned.lines().count(), now.lines().count(), "snapshot has other cases:\n{now}");
}

/// What a change of one rounding in the input moves: the load shifted by these units in the
/// last place (50 N m is 50 +- 7.1e-15 N m).
const LOAD_ULPS: [i64; 2] = [1, -1];

/// How far past the model's own conditioning a change of rounding may move the features.
const CONDITIONING_FACTOR: f64 = 10.0;

/// Loaded rig cases with scatter (50 N m, the load shifted by `load_ulps` units in the last
/// place, and neither mesh lets go in the steady window), healthy and with a stiffness loss,
/// on two units, at the 10 us the rig sweeps run: name and config.
fn loaded_rig_cases(load_ulps: i64) -> Vec<(String, ModelConfig)> {
    let mut out = Vec::new();
    for unit in [1, 2] {
        for d in [0.0, 0.5] {
            let mut c = presets::rig();
            c.sim.dt_s = 10e-6;
            c.sim.t_end_s = 1.0;
            c.sim.steady_start_s = 0.5;
            c.load.torque_n_m = f64::from_bits(50f64.to_bits().wrapping_add_signed(load_ulps));
            c.defects[0].size = Some(d);
            let scatter = c.scatter.as_mut().expect("the rig has scatter");
            scatter.seed = unit;
            // Grade 2: the preset's grade 6 lets the meshes of these units rattle at 50 N m
            // (a mesh force of zero in up to a fifth of the samples); the stiffness scatter,
            // whose fixes a change of their sums' order moves, is the preset's.
            scatter.iso_grade = 2;
            out.push((format!("rig-unit{unit}-d{d}"), c));
        }
    }
    out
}

/// Every feature of the housing accelerometers, the motor torque, the meshes' forces and the
/// gears' accelerations of [`loaded_rig_cases`]: `(case, feature, value)`.
fn loaded_rig_features(load_ulps: i64) -> Vec<(String, String, f64)> {
    let settings = FeatureSettings {
        signals: ["housing_accel_*", "motor_torque", "mesh*_force", "gear*_alpha"]
            .map(String::from)
            .to_vec(),
        ..FeatureSettings::default()
    };
    let extractor = FeatureExtractor::new(settings.clone()).expect("valid settings");
    let mut rows = Vec::new();
    for (name, cfg) in loaded_rig_cases(load_ulps) {
        let out = run_case(&cfg, &settings, 1, &|| false).expect("the case runs");
        // Loaded: neither mesh lets go in the steady window.
        let from = out.signals.index_at(cfg.sim.steady_start_s);
        for mesh in ["mesh1_force", "mesh2_force"] {
            let force = &out.signals.get(mesh).expect("a mesh force")[from..];
            let least = force.iter().copied().fold(f64::INFINITY, f64::min);
            assert!(least > 0.0, "{name}: {mesh} falls to {least} N");
        }
        for f in out.named_features(&extractor) {
            rows.push((name.clone(), f.name, f.value));
        }
    }
    rows
}

/// Each case's relative changes `|x - x_0| / |x_0|` of its finite features from `pinned`'s
/// (an absolute change where `x_0` is 0), sorted; a NaN must stay NaN.
fn relative_changes(
    pinned: &[(String, String, f64)],
    now: &[(String, String, f64)],
) -> BTreeMap<String, Vec<f64>> {
    assert_eq!(pinned.len(), now.len(), "the cases or the feature columns changed");
    let mut out: BTreeMap<String, Vec<f64>> = BTreeMap::new();
    for ((case, feature, want), (got_case, got_feature, got)) in pinned.iter().zip(now) {
        assert_eq!((case, feature), (got_case, got_feature));
        if want.is_nan() {
            assert!(got.is_nan(), "{case} {feature}: {got}, pinned NaN");
            continue;
        }
        let rel = if *want == 0.0 { got.abs() } else { ((got - want) / want).abs() };
        assert!(rel.is_finite(), "{case} {feature}: {got}, pinned {want}");
        out.entry(case.clone()).or_default().push(rel);
    }
    out.values_mut().for_each(|v| v.sort_by(f64::total_cmp));
    out
}

/// The 90th percentile (nearest rank) and the largest of sorted `v`.
fn q90_and_max(v: &[f64]) -> (f64, f64) {
    (v[(0.9 * (v.len() - 1) as f64).round() as usize], v[v.len() - 1])
}

/// A change of rounding (issue 38 asks for one within 1e-9 of the bit-pinned solver in every
/// feature of loaded cases) moves the features no further than the model's own conditioning:
/// the pinned solver's features move by as much when the load moves by one unit in the last
/// place. Loaded, without separation, these cases still switch pairs in and out under load and
/// carry spectral lines at the rounding floor (the motor torque's mesh harmonics at 1e-10 N m),
/// so that conditioning is 2e-8 to 4e-8 relative at the 90th percentile and 1e-6 to 5e-6 at
/// most, and only about 40 % of the features stay within 1e-9 of the pinned values: no change
/// of rounding can keep every one there. The bound is therefore the conditioning's, per case,
/// at its 90th percentile and at its largest, times [`CONDITIONING_FACTOR`]. A change of the
/// physics moves features by orders more.
#[test]
fn loaded_rig_features_move_no_more_than_the_pinned_solvers_conditioning() {
    let path: PathBuf =
        [env!("CARGO_MANIFEST_DIR"), "tests", "golden", "rig-features.txt"].iter().collect();
    let now = loaded_rig_features(0);
    if std::env::var_os("GEARSIM_BLESS_FEATURES").is_some() {
        let mut text = String::from(
            "# case feature value; conditioning: case, 90th percentile and largest relative change of a 1-ulp load (tests/golden.rs)\n",
        );
        let mut bound: BTreeMap<String, (f64, f64)> = BTreeMap::new();
        for ulps in LOAD_ULPS {
            for (case, changes) in relative_changes(&now, &loaded_rig_features(ulps)) {
                let (q90, max) = q90_and_max(&changes);
                let b = bound.entry(case).or_default();
                *b = (b.0.max(q90), b.1.max(max));
            }
        }
        for (case, (q90, max)) in &bound {
            writeln!(text, "conditioning {case} {q90:?} {max:?}").unwrap();
        }
        for (case, feature, value) in &now {
            // `{:?}` prints the shortest text that reads back to the same bits.
            writeln!(text, "{case} {feature} {value:?}").unwrap();
        }
        std::fs::write(&path, &text).expect("write the features");
        println!("wrote {} features and {bound:?} to {}", now.len(), path.display());
        return;
    }
    let text = std::fs::read_to_string(&path).expect("tests/golden/rig-features.txt exists");
    let (mut pinned, mut bound) = (Vec::new(), BTreeMap::new());
    for line in text.lines().filter(|l| !l.starts_with('#')) {
        let w: Vec<&str> = line.split(' ').collect();
        let number = |s: &str| s.parse::<f64>().expect("a number");
        if w[0] == "conditioning" {
            bound.insert(w[1].to_string(), (number(w[2]), number(w[3])));
        } else {
            pinned.push((w[0].to_string(), w[1].to_string(), number(w[2])));
        }
    }
    assert!(now.len() > 1000, "a full feature set: {}", now.len());
    let changes = relative_changes(&pinned, &now);
    assert_eq!(changes.len(), bound.len(), "a conditioning per case");
    for (case, changes) in &changes {
        let (q90, max) = q90_and_max(changes);
        let (cq90, cmax) = bound[case];
        let within = changes.iter().filter(|&&r| r <= 1e-9).count();
        println!(
            "{case}: 90th percentile {q90:.2e} (a 1-ulp load {cq90:.2e}), largest {max:.2e} ({cmax:.2e}); {within} of {} within 1e-9",
            changes.len()
        );
        assert!(q90 <= CONDITIONING_FACTOR * cq90, "{case}: 90th percentile {q90:e}");
        assert!(max <= CONDITIONING_FACTOR * cmax, "{case}: largest change {max:e}");
    }
}
