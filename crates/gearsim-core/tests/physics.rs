//! Physics of the paper preset and of the contact law, each against an independent answer.

mod common;

use gearsim_core::signals::SignalBuffer;
use gearsim_core::solver;
use gearsim_core::{Model, ModelConfig, presets};

fn run(cfg: &ModelConfig) -> SignalBuffer {
    let (model, _) = Model::new(cfg).unwrap();
    let mut buf = SignalBuffer::default();
    solver::simulate(&model, &mut buf).unwrap();
    buf
}

#[test]
fn paper_preset_idles_at_synchronous_speed_with_base_radius_ratios() {
    let mut cfg = presets::paper();
    cfg.sim.t_end_s = 1.0;
    cfg.sim.output_rate_hz = 10_000.0;
    cfg.sim.steady_start_s = 0.6;
    let buf = run(&cfg);
    let from = buf.index_at(0.6);
    let w0 = presets::W0_2POLE_50HZ;
    let g1 = &buf.get("gear1_omega").unwrap()[from..];
    let worst = g1.iter().fold(0.0f64, |m, w| m.max((w - w0).abs() / w0));
    println!("gear1 after 0.6 s: worst deviation from 314.16 rad/s: {:.3} %", worst * 100.0);
    assert!(worst < 0.01, "{worst}");
    let mean = |n: &str| {
        let c = &buf.get(n).unwrap()[from..];
        c.iter().sum::<f64>() / c.len() as f64
    };
    for (driving, driven, ra, rb) in
        [("gear1", "gear2", 65.5e-3, 45.5e-3), ("gear3", "gear4", 65.5e-3, 45.5e-3)]
    {
        let ratio = mean(&format!("{driven}_omega")) / mean(&format!("{driving}_omega"));
        let err = (ratio / (ra / rb) - 1.0).abs();
        println!(
            "{driven}/{driving} = {ratio:.6}, base-radius ratio {:.6}, error {:.2e}",
            ra / rb,
            err
        );
        assert!(err < 1e-3, "{err}");
    }
    let shaft = (mean("gear3_omega") / mean("gear2_omega") - 1.0).abs();
    assert!(shaft < 1e-3, "gears 2 and 3 share a shaft: {shaft}");
}

/// A smooth case: elastic contact (e = 1) with no gap on either flank, so the pair never
/// separates, and 5 ms of start-up so no pair enters or leaves. Errors against a run at a
/// 64 times finer step must fall at second order.
#[test]
fn halving_dt_converges_at_second_order() {
    let at = |dt: f64| {
        let mut cfg = presets::paper();
        for m in &mut cfg.meshes {
            m.restitution = 1.0;
            m.gap_m = 0.0;
            m.coast_gap_m = 0.0;
        }
        cfg.load.torque_n_m = 50.0;
        cfg.sim.dt_s = dt;
        cfg.sim.t_end_s = 5e-3;
        cfg.sim.output_rate_hz = 1.0 / 0.5e-3;
        cfg.sim.steady_start_s = 0.0;
        let buf = run(&cfg);
        ["gear1_omega", "gear2_omega", "gear4_omega", "mesh1_force", "defect_tooth_q"]
            .map(|n| *buf.get(n).unwrap().last().unwrap())
    };
    // Errors against a run at 1/64 of the coarsest step.
    let dts = [4e-6, 2e-6, 1e-6, 0.5e-6];
    let reference = at(4e-6 / 64.0);
    let runs: Vec<[f64; 5]> = dts.iter().map(|&dt| at(dt)).collect();
    for k in 0..5 {
        let e: Vec<f64> = runs.iter().map(|r| (r[k] - reference[k]).abs()).collect();
        // The order is the slope of log |error| against log dt over the sequence.
        let xs: Vec<f64> = dts.iter().map(|h| h.ln()).collect();
        let ys: Vec<f64> = e.iter().map(|e| e.ln()).collect();
        let (mx, my) = (xs.iter().sum::<f64>() / 4.0, ys.iter().sum::<f64>() / 4.0);
        let order = xs.iter().zip(&ys).map(|(x, y)| (x - mx) * (y - my)).sum::<f64>()
            / xs.iter().map(|x| (x - mx).powi(2)).sum::<f64>();
        println!("signal {k}: errors {e:?}, fitted order {order:.2}");
        assert!(order > 1.7, "signal {k}: order {order}, errors {e:?}");
    }
}

#[test]
fn contact_pushes_and_never_pulls_during_start_up() {
    let mut cfg = presets::paper();
    cfg.sim.t_end_s = 0.3;
    cfg.sim.steady_start_s = 0.0;
    let (model, _) = Model::new(&cfg).unwrap();
    let mut integ = solver::integrator(&model);
    let every = solver::Recording::everything(&model).signals;
    let mut row = vec![0.0; every.len()];
    let (f1, te1, w2) = (
        model.signal_index("mesh1_force").unwrap(),
        model.signal_index("mesh1_te").unwrap(),
        model.signal_index("gear2_omega").unwrap(),
    );
    let (mut impulse, mut te_sum, mut n, mut last_w2) = (0.0, 0.0, 0u64, 0.0);
    let mut min_w2_gain = f64::INFINITY;
    for k in 0..model.steps {
        integ.step().unwrap();
        integ.write_sample(&every, &mut row).unwrap();
        impulse += row[f1] * model.dt_s();
        te_sum += row[te1];
        n += 1;
        if k % 1000 == 999 {
            min_w2_gain = f64::min(min_w2_gain, row[w2] - last_w2);
            last_w2 = row[w2];
        }
    }
    println!(
        "mesh1 net impulse over start-up {impulse:.3} N s, mean TE {:.3e} m, smallest 10 ms speed gain of gear2 {min_w2_gain:.3}",
        te_sum / n as f64
    );
    // The driving gear leads (drive flank closed) and the net mesh impulse accelerates gear 2.
    assert!(te_sum / n as f64 > model.meshes[0].gap_m, "mean TE must exceed the drive gap");
    assert!(impulse > 0.0);
    assert!(min_w2_gain > 0.0, "gear 2 must speed up throughout the start-up");
}

#[test]
fn two_runs_are_bit_identical() {
    let mut cfg = presets::paper();
    cfg.sim.t_end_s = 0.05;
    cfg.sim.steady_start_s = 0.0;
    cfg.defects[0].size = Some(0.5);
    let a = run(&cfg);
    let cfg2 = cfg.clone();
    let b = std::thread::spawn(move || run(&cfg2)).join().unwrap();
    assert_eq!(a.columns.len(), b.columns.len());
    for (x, y) in a.columns.iter().zip(&b.columns) {
        assert!(x.iter().zip(y).all(|(p, q)| p.to_bits() == q.to_bits()));
    }
}

#[test]
fn divergence_is_an_error_that_says_when_and_where() {
    let mut cfg = presets::paper();
    cfg.meshes[0].hertz_k = Some(1e16);
    cfg.sim.t_end_s = 0.05;
    cfg.sim.steady_start_s = 0.0;
    let (model, warnings) = gearsim_core::validate(&cfg).unwrap();
    assert!(
        warnings.iter().any(|w| w.code == "dt-contact" && w.field == "sim.dt_s"),
        "{warnings:?}"
    );
    let err = solver::simulate(&model, &mut SignalBuffer::default()).unwrap_err();
    let text = err.to_string();
    println!("{text}");
    assert!(matches!(err, gearsim_core::SimError::Diverged { .. }));
    assert!(text.contains("t = ") && text.contains("mesh1"), "{text}");
}

/// With D = 0.8 the soft tooth lets the next pair enter about 1 mm deep during start-up; the
/// contact impulses are then sub-cycled. The run must stay stable and agree with one at a
/// quarter of the step.
#[test]
fn violent_mesh_in_of_a_soft_tooth_is_sub_cycled_and_converges() {
    let at = |dt: f64| {
        let mut cfg = presets::paper();
        cfg.defects[0].size = Some(0.8);
        cfg.sim.dt_s = dt;
        cfg.sim.t_end_s = 0.05;
        cfg.sim.output_rate_hz = 1000.0;
        cfg.sim.steady_start_s = 0.0;
        let buf = run(&cfg);
        ["gear1_omega", "gear2_omega", "gear4_omega"].map(|n| *buf.get(n).unwrap().last().unwrap())
    };
    let (coarse, fine) = (at(10e-6), at(2.5e-6));
    for (c, f) in coarse.iter().zip(&fine) {
        println!("speed at 50 ms: dt 10 us {c:.4}, dt 2.5 us {f:.4} rad/s");
        assert!((c - f).abs() / f < 0.02, "{c} vs {f}");
    }
}
