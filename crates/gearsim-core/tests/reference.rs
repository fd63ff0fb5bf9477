//! Reference problems with independent answers, run by every integrator: one checker, one
//! table of (integrator, time step, tolerance). A new integrator adds its row here.
//!
//! * a lone tooth rings at `sqrt((1 - D) k / m) / 2 pi` and, undamped, keeps its amplitude;
//! * without contact (gaps wider than any motion) and without dissipation, energy is
//!   conserved;
//! * a Lankarani-Nikravesh impact of two free bodies rebounds with the law's effective
//!   restitution, from an independent fine-step integration of the law itself.

mod common;

use gearsim_core::config::IntegratorKind;
use gearsim_core::solver::{self, IntegratorExt};
use gearsim_core::{Model, ModelConfig, presets};

/// An integrator with the time step and tolerances it is held to on each problem.
struct Row {
    kind: IntegratorKind,
    /// Time step for the lone tooth and the conservation problems [s].
    dt_s: f64,
    /// Largest relative frequency error of the lone tooth.
    frequency_tol: f64,
    /// Largest relative change of the undamped tooth's amplitude over the run.
    amplitude_tol: f64,
    /// Largest relative energy drift without contact.
    energy_tol: f64,
    /// Largest relative error of the effective restitution.
    restitution_tol: f64,
}

/// exact-split at the paper's dt: exact linear propagation, so only rounding remains. RK4 at a
/// step small enough for its numerical dissipation (`(w dt)^6 / 144` per step) to stay small.
const ROWS: [Row; 2] = [
    Row {
        kind: IntegratorKind::ExactSplit,
        dt_s: 10e-6,
        frequency_tol: 1e-6,
        amplitude_tol: 1e-5,
        energy_tol: 1e-6,
        restitution_tol: 5e-3,
    },
    Row {
        kind: IntegratorKind::Rk4,
        dt_s: 1e-6,
        frequency_tol: 1e-6,
        amplitude_tol: 1e-3,
        energy_tol: 1e-4,
        restitution_tol: 5e-3,
    },
];

fn with_integrator(mut cfg: ModelConfig, kind: IntegratorKind, dt_s: f64) -> ModelConfig {
    cfg.sim.integrator = kind;
    cfg.sim.dt_s = dt_s;
    cfg.sim.output_rate_hz = 1.0 / dt_s;
    cfg
}

/// Upward zero crossings of tooth 0's deflection (linearly interpolated), and its peak
/// amplitude over the first and the last 10 ms.
fn ring(cfg: &ModelConfig, seconds: f64) -> (Vec<f64>, f64, f64) {
    let (model, _) = Model::new(cfg).unwrap();
    let mut integ = solver::integrator(&model);
    integ.set_tooth(0, 0, 1e-6, 0.0);
    let dt = model.dt_s();
    let steps = (seconds / dt).round() as u64;
    let (mut crossings, mut prev) = (Vec::new(), integ.tooth(0, 0).0);
    let (mut peak_first, mut peak_last) = (0.0f64, 0.0f64);
    for i in 1..=steps {
        integ.step().unwrap();
        let u = integ.tooth(0, 0).0;
        if prev < 0.0 && u >= 0.0 {
            crossings.push((i as f64 - u / (u - prev)) * dt);
        }
        let t = i as f64 * dt;
        if t < 0.01 {
            peak_first = peak_first.max(u.abs());
        }
        if t > seconds - 0.01 {
            peak_last = peak_last.max(u.abs());
        }
        prev = u;
    }
    (crossings, peak_first, peak_last)
}

#[test]
fn every_integrator_rings_a_lone_tooth_at_its_natural_frequency() {
    for row in &ROWS {
        // RK4 at its small step: a shorter run keeps the test quick (still 870 cycles).
        let seconds = if row.kind == IntegratorKind::Rk4 { 0.1 } else { 1.0 };
        for d in [0.0, 0.2, 0.5, 0.8] {
            let cfg = with_integrator(common::lone_tooth(d, 0.0), row.kind, row.dt_s);
            let (c, first, last) = ring(&cfg, seconds);
            let f = (c.len() - 1) as f64 / (c[c.len() - 1] - c[0]);
            let exact = ((1.0 - d) * 150e6 / 50e-3_f64).sqrt() / (2.0 * std::f64::consts::PI);
            let err = (f - exact) / exact;
            println!(
                "{:?} D = {d}: f = {f:.4} Hz (exact {exact:.4}), error {err:.2e}; amplitude kept {:.8}",
                row.kind,
                last / first
            );
            assert!(err.abs() < row.frequency_tol, "{:?}: frequency error {err}", row.kind);
            assert!((last / first - 1.0).abs() < row.amplitude_tol, "{:?}: amplitude", row.kind);
        }
    }
}

#[test]
fn every_integrator_conserves_energy_without_contact() {
    for row in &ROWS {
        let mut cfg = common::conservative_paper();
        for m in &mut cfg.meshes {
            m.gap_m = 1.0;
            m.coast_gap_m = 1.0;
        }
        if row.kind == IntegratorKind::Rk4 {
            // RK4 is only conditionally stable on the stiff shaft modes of 8 elements.
            cfg.shafts.iter_mut().for_each(|s| s.elements = 2);
        }
        cfg.motor.initial_omega_rad_s = 300.0;
        let cfg = with_integrator(cfg, row.kind, row.dt_s);
        let (model, _) = Model::new(&cfg).unwrap();
        let mut integ = solver::integrator(&model);
        integ.set_tooth(0, 0, 2e-6, 0.01);
        integ.set_tooth(1, 3, -1e-6, 0.0);
        let e0 = integ.energy_j();
        let steps = (0.1 / row.dt_s).round() as u64;
        let mut worst = 0.0f64;
        for _ in 0..steps {
            integ.step().unwrap();
            worst = worst.max(((integ.energy_j() - e0) / e0).abs());
        }
        println!("{:?}: energy drift over 0.1 s without contact {worst:.3e}", row.kind);
        assert!(worst < row.energy_tol, "{:?}: relative energy error {worst}", row.kind);
    }
}

/// Effective restitution of a Lankarani-Nikravesh impact of two free bodies, from an
/// independent fine-step RK4 of `mu d'' = -K d^n (1 + chi d' / v0)`. Scale-free: depends on
/// `e` (through chi) and n only.
fn reference_restitution(e: f64, n: f64) -> f64 {
    let chi = 0.75 * (1.0 - e * e);
    let f = |d: f64, v: f64| if d > 0.0 { -(d.powf(n) * (1.0 + chi * v)).max(0.0) } else { 0.0 };
    let (mut d, mut v, h) = (0.0f64, 1.0f64, 1e-5);
    loop {
        let (k1d, k1v) = (v, f(d, v));
        let (k2d, k2v) = (v + 0.5 * h * k1v, f(d + 0.5 * h * k1d, v + 0.5 * h * k1v));
        let (k3d, k3v) = (v + 0.5 * h * k2v, f(d + 0.5 * h * k2d, v + 0.5 * h * k2v));
        let (k4d, k4v) = (v + h * k3v, f(d + h * k3d, v + h * k3v));
        d += h / 6.0 * (k1d + 2.0 * k2d + 2.0 * k3d + k4d);
        v += h / 6.0 * (k1v + 2.0 * k2v + 2.0 * k3v + k4v);
        if d <= 0.0 && v < 0.0 {
            return -v;
        }
    }
}

/// Two gears of 3 teeth with immovable hubs and nearly free teeth (k = 1 N/m): tooth 1 of the
/// driving gear thrown at 1 m/s against tooth 1 of the driven gear.
fn simulated_restitution(kind: IntegratorKind, e: f64) -> f64 {
    let mut c = presets::paper();
    c.gears.truncate(2);
    for g in &mut c.gears {
        g.teeth = 3;
        g.inertia_kg_m2 = 1e12;
        g.tooth_stiffness_n_m = 1.0;
        g.tooth_damping_n_s_m = Some(0.0);
    }
    c.shafts.clear();
    c.meshes.truncate(1);
    c.meshes[0].gap_m = 0.0;
    c.meshes[0].coast_flank = false;
    c.meshes[0].restitution = e;
    c.meshes[0].contact_ratio = Some(1.5);
    c.defects.clear();
    c.motor.enabled = false;
    let c = with_integrator(c, kind, 0.05e-6);
    let (model, _) = Model::new(&c).unwrap();
    let mut integ = solver::integrator(&model);
    let v0 = 1.0;
    integ.set_tooth(0, 0, 0.0, v0);
    for _ in 0..40_000 {
        integ.step().unwrap();
    }
    let rel = integ.tooth(0, 0).1 - integ.tooth(1, 0).1;
    -rel / v0
}

#[test]
fn every_integrator_rebounds_with_the_lankarani_nikravesh_restitution() {
    for (e, quoted) in [(0.9, 0.913), (0.5, 0.725)] {
        let reference = reference_restitution(e, 1.5);
        assert!((reference - quoted).abs() < 5e-3, "reference {reference} vs quoted {quoted}");
        for row in &ROWS {
            let sim = simulated_restitution(row.kind, e);
            println!("{:?} e = {e}: reference {reference:.4}, simulated {sim:.4}", row.kind);
            assert!(
                (sim - reference).abs() / reference < row.restitution_tol,
                "{:?}: simulated {sim} vs reference {reference}",
                row.kind
            );
        }
    }
}
