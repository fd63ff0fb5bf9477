//! The `phm2009` preset against the layout it mirrors (the PHM 2009 challenge's spur gearbox):
//! its speeds in the ratio its teeth give, the tachometer's ten pulses a turn, the challenge's
//! record rate a whole divisor of the solver's, its torsional modes damped as the rig's, and
//! its power ledger closed.

use gearsim_core::presets;
use gearsim_core::signals::SignalBuffer;
use gearsim_core::solver;

#[test]
fn the_phm2009_layout_turns_at_its_teeth_ratio_and_counts_ten_pulses_a_turn() {
    let mut c = presets::phm2009();
    let teeth: Vec<u32> = c.gears.iter().map(|g| g.teeth).collect();
    assert_eq!(teeth, presets::PHM_TEETH);
    assert_eq!(c.tachos[0].pulses_per_rev, 10);
    let sensors = &c.housing.as_ref().unwrap().sensors;
    assert_eq!(sensors, &["input".to_string(), "output".to_string()]);
    // 66,666.67 samples/s is 200 kHz / 3: a third of the solver's output rate, exactly in f64.
    assert_eq!(c.sim.output_rate_hz / (200_000.0 / 3.0), 3.0);
    // Ideal gears: a unit's run-out turns each gear's centre and so its hub angle by tens of
    // micro-radians once a turn, which a window of a fraction of a turn does not average out.
    c.scatter = None;
    c.sim.t_end_s = 0.8;
    c.sim.steady_start_s = 0.4;
    let (m, _) = gearsim_core::validate(&c).unwrap_or_else(|e| panic!("{e}"));
    let mut buf = SignalBuffer::default();
    let stats = solver::simulate(&m, &mut buf).unwrap();
    let from = buf.index_at(c.sim.steady_start_s);
    let turned = |name: &str| {
        let x = &buf.get(name).unwrap()[from..];
        x[x.len() - 1] - x[0]
    };
    // (96 / 32) (80 / 48) = 5: the hubs' turns over the window keep it, but for the change of
    // the teeth's and the idler shaft's deflections between its ends. Those ripple in steady
    // state by about 1e-3 rad at the input (the meshes' dynamic load, the idler shaft's twist
    // with it), 1e-5 of the window's 120 rad; the next tooth count off would be 3 %.
    let ratio = turned("gear1_phi") / turned("gear4_phi");
    assert!((ratio - 5.0).abs() < 5e-5, "input / output turns {ratio}");
    let ratio = turned("gear1_phi") / turned("gear2_phi");
    assert!((ratio - 3.0).abs() < 3e-5, "input / idler turns {ratio}");
    // Rising edges of the tachometer against the turns of the input shaft over the window.
    let tacho = &buf.get("tacho_gear1").unwrap()[from..];
    let (lo, hi) = tacho.iter().fold((f64::MAX, f64::MIN), |(a, b), &x| (a.min(x), b.max(x)));
    let mid = 0.5 * (lo + hi);
    let edges = tacho.windows(2).filter(|w| w[0] < mid && w[1] >= mid).count() as f64;
    let turns = turned("gear1_phi") / (2.0 * std::f64::consts::PI);
    assert!((edges - 10.0 * turns).abs() <= 1.0, "{edges} edges over {turns} turns");
    let p = stats.power.expect("a ledger");
    assert!(p.residual_w.abs() < 1e-4 * p.input_w, "{p:?}");
}

#[test]
fn the_phm2009_modes_are_underdamped_as_a_gear_rig_s() {
    let (m, _) = gearsim_core::validate(&presets::phm2009()).unwrap();
    let modes = gearsim_core::modes::modes(&m);
    let below = |f: f64| modes.modes.iter().filter(move |md| md.frequency_hz < f);
    // Gear rigs damp their torsional modes by 1-5 % (docs/model.md, "Damping by mode"); the
    // mesh modes carry the rig's mesh damper of 7 % on top of the teeth's and shafts' share.
    assert!(below(2500.0).count() >= 4);
    for md in below(2500.0) {
        assert!((0.009..0.1).contains(&md.damping_ratio), "{md:?}");
    }
    // The mode with most of its strain energy in mesh 1 lies above mesh 1's frequency at the
    // top speed (32 x 50 Hz): the train runs below its mesh resonance.
    let mesh1 = modes.parts.iter().position(|p| p == "mesh1").unwrap();
    let top = modes
        .modes
        .iter()
        .max_by(|a, b| a.energy_share[mesh1].total_cmp(&b.energy_share[mesh1]))
        .unwrap();
    assert!(top.frequency_hz > 32.0 * 50.0, "{top:?}");
}

#[test]
fn a_soft_pinion_tooth_closes_the_ledger_at_the_preset_step() {
    // Softened by D = 0.2-0.3, the pinion's 116 kHz tooth rings at 92-104 kHz, half a cycle
    // per 5 us step. Kicked once a step, unit 1 diverged (D = 0.25, 0.3) or its tooth damper
    // "dissipated" 1475 W of a 1583 W input (D = 0.2); cutting the steps in which such a tooth
    // is in contact (docs/model.md, "A tooth the step must resolve") closes the ledger as a
    // healthy case's.
    for d in [0.2, 0.25, 0.3] {
        let mut c = presets::phm2009();
        c.defects[0].size = Some(d);
        c.sim.t_end_s = 0.3;
        c.sim.steady_start_s = 0.15;
        let (m, _) = gearsim_core::validate(&c).unwrap_or_else(|e| panic!("{e}"));
        let stats = solver::simulate(&m, &mut SignalBuffer::default())
            .unwrap_or_else(|e| panic!("D = {d}: {e}"));
        let p = stats.power.expect("a ledger");
        assert!(p.residual_w.abs() < 1e-4 * p.input_w, "D = {d}: {p:?}");
        assert!(p.dissipated_w.tooth < 1.0, "D = {d}: {p:?}");
    }
}
