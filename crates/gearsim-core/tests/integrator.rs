//! Tests of the default integrator against independent answers beyond the shared reference
//! problems (`reference.rs`): agreement with RK4 on a start-up, the energy error through
//! backlash impacts against its derived bound, and its convergence rate.

mod common;

use gearsim_core::Model;
use gearsim_core::config::IntegratorKind;
use gearsim_core::solver::{self, Integrator, IntegratorExt};

#[test]
fn rk4_and_exact_split_agree_on_a_start_up() {
    let mut cfg = gearsim_core::presets::paper();
    for s in &mut cfg.shafts {
        s.elements = 2;
    }
    // The two integrators treat the Lankarani-Nikravesh damper differently at coarse dt (see
    // `exact::impulse_force`); compare them on the elastic Hertz law.
    for m in &mut cfg.meshes {
        m.restitution = 1.0;
    }
    cfg.sim.t_end_s = 0.02;
    cfg.sim.steady_start_s = 0.0;
    // Both at 0.5 us: the two implementations converge on each other as dt falls (max speed
    // difference 1.6e-2, 1.6e-3, 2.7e-4 of full scale at 10, 1, 0.5 us).
    cfg.sim.dt_s = 0.5e-6;
    let (m1, _) = Model::new(&cfg).unwrap();
    let mut cfg2 = cfg.clone();
    cfg2.sim.integrator = IntegratorKind::Rk4;
    cfg2.sim.dt_s = 0.5e-6;
    cfg2.sim.output_rate_hz = 100_000.0;
    let (m2, w) = Model::new(&cfg2).unwrap();
    assert!(w.iter().all(|w| !w.message.contains("rk4")), "{w:?}");
    let mut a = gearsim_core::signals::SignalBuffer::default();
    let mut b = gearsim_core::signals::SignalBuffer::default();
    solver::simulate(&m1, &mut a).unwrap();
    solver::simulate(&m2, &mut b).unwrap();
    for name in
        ["motor_omega", "gear1_omega", "gear2_omega", "gear4_omega", "motor_torque", "mesh1_force"]
    {
        let (x, y) = (a.get(name).unwrap(), b.get(name).unwrap());
        let scale = y.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        let err = x.iter().zip(y).fold(0.0f64, |m, (p, q)| m.max((p - q).abs())) / scale;
        println!("{name}: max |exact-split - rk4| / max = {err:.2e}");
        let tol = if name == "mesh1_force" { 5e-2 } else { 1e-3 };
        assert!(err < tol, "{name}: {err}");
    }
}

/// Backlash impacts with the pairs held fixed: no pair enters or leaves, so the only energy
/// error is the splitting's. Two parts, derived for kick-drift-kick with an exact linear drift:
///
/// * While a contact is smooth, the scheme is Stormer-Verlet at `theta = w_c dt`
///   (`w_c^2 = k_c / mu`, `k_c = n K delta^(n-1)`), whose energy error oscillates within
///   `(theta^2 / 4) / (1 - theta^2 / 4)` of the energy held in the contact, `V_max`.
/// * At an onset or release a time `x dt` before the sample, the kick's impulse `K (v x dt)^n dt`
///   differs from the exact impulse over the step's window, `K v^n dt^(n+1) ((x + 1/2)^(n+1) -
///   max(0, x - 1/2)^(n+1)) / (n + 1)`, by at most `c K v^n dt^(n+1)` with
///   `c = (1/2)^(n+1) / (n+1)` (the worst case, x -> 0; 0.0707 for n = 3/2). Times the approach
///   speed `v` that is an energy error of at most `c K v^(n+1) dt^(n+1)` per event. These do
///   not telescope like the smooth part; in the worst case they add up.
///
/// Bound: `|E(t) - E(0)| <= q / (1 - q) V_max + sum over events of c K v^(n+1) dt^(n+1)`. It
/// is a worst case, loose by one to two orders of magnitude because the event errors partly
/// cancel; the events are detected from the teeth's own states (penetration changing sign),
/// not from the integrator's bookkeeping. The error must also converge as dt falls.
fn impact_energy_error(dt: f64) -> (f64, f64) {
    let mut cfg = common::conservative_paper();
    cfg.sim.freeze_pairs = true;
    cfg.sim.dt_s = dt;
    cfg.sim.output_rate_hz = 1.0 / dt;
    let (model, _) = Model::new(&cfg).unwrap();
    let mut integ = solver::integrator(&model);
    // Pairs 0 and -1 are in mesh at t = 0: gear1 teeth 1 and 30 against gear2 teeth 1 and 20.
    let pairs = [(0usize, 0usize), (29, 19)];
    for (a, _) in pairs {
        integ.set_tooth(0, a, 70e-6, 0.0);
    }
    let mesh = &model.meshes[0];
    let (ra, rb) = (model.gears[0].base_radius_m, model.gears[1].base_radius_m);
    let gap = mesh.gap_m;
    let flanks = |integ: &dyn Integrator| -> [(f64, f64); 4] {
        let ((pa, wa), (pb, wb)) = (integ.gear(0), integ.gear(1));
        let mut out = [(0.0, 0.0); 4];
        for (i, &(a, b)) in pairs.iter().enumerate() {
            let ((ua, va), (ub, vb)) = (integ.tooth(0, a), integ.tooth(1, b));
            let d = ra * pa + ua - rb * pb - ub;
            let r = ra * wa + va - rb * wb - vb;
            out[2 * i] = (d - gap, r);
            out[2 * i + 1] = (-d - gap, -r);
        }
        out
    };
    let mu = 0.5 * model.gears[0].tooth_mass_kg;
    let c = 0.5f64.powf(mesh.exponent + 1.0) / (mesh.exponent + 1.0);
    let e0 = integ.energy_j();
    let (mut worst, mut v_max, mut theta_max, mut events) = (0.0f64, 0.0f64, 0.0f64, 0.0f64);
    let mut prev = flanks(integ.as_ref());
    let steps = (0.1 / dt).round() as u64;
    for _ in 0..steps {
        integ.step().unwrap();
        worst = worst.max((integ.energy_j() - e0).abs());
        let now = flanks(integ.as_ref());
        for (p, n) in prev.iter().zip(&now) {
            if (p.0 > 0.0) != (n.0 > 0.0) {
                let v = 0.5 * (p.1.abs() + n.1.abs());
                events +=
                    c * mesh.hertz_k * v.powf(mesh.exponent + 1.0) * dt.powf(mesh.exponent + 1.0);
            }
            let delta = n.0.max(0.0);
            let kc = mesh.exponent * mesh.hertz_k * delta.powf(mesh.exponent - 1.0);
            theta_max = theta_max.max((kc / mu).sqrt() * dt);
            v_max =
                v_max.max(mesh.hertz_k * delta.powf(mesh.exponent + 1.0) / (mesh.exponent + 1.0));
        }
        prev = now;
    }
    let q = theta_max * theta_max / 4.0;
    let bound = q / (1.0 - q) * v_max + events;
    println!(
        "dt {dt:e}: |dE| max {worst:.3e} J, bound {bound:.3e} J (smooth part {:.3e}, onsets/releases {events:.3e}; theta {theta_max:.3}, E0 {e0:.3e} J)",
        q / (1.0 - q) * v_max
    );
    (worst, bound)
}

#[test]
fn energy_error_through_backlash_impacts_is_bounded_and_converges() {
    let runs: Vec<(f64, f64)> =
        [10e-6, 5e-6, 2.5e-6].iter().map(|&dt| impact_energy_error(dt)).collect();
    for (e, b) in &runs {
        assert!(e <= b, "{e} > bound {b}");
    }
    let order = (runs[0].0 / runs[2].0).log2() / 2.0;
    println!("observed order of the energy error: {order:.2}");
    assert!(order > 1.5, "order {order}");
}
