//! The default integrator, `exact-split`: exact propagation of everything linear, with the
//! tooth-contact forces applied as impulses in a kick-drift-kick (Strang) splitting.
//!
//! Why: the model notes rule out each textbook scheme on its own (RK4 damps the teeth, Newmark
//! detunes them, central differences blow up on the stiff shaft damping). Between contact
//! events the whole train is linear and time-invariant, so it can be advanced *exactly*:
//!
//! * A rotor chain (shaft nodes, lumped inertias, motor torque lag, load) is a small linear
//!   system advanced by `x <- exp(A dt) x`, computed once. Rayleigh damping at any stiffness
//!   is then unconditionally stable and exact.
//! * Teeth live in rim coordinates `u = q - R phi`. Teeth of one gear with equal (m, k, c) obey
//!   the same linear operator `m u'' + c u' + k u = -m R phi'' + F`, so by superposition
//!   `u_i = y + w_i`: `y` (one per class) is the response to the rim's acceleration and is
//!   carried inside the chain's exact system; `w_i` is tooth i's own response to its contact
//!   impulses, advanced by an exact 2x2 propagator. The gear sees `sum_i (k u_i + c u_i')`
//!   through `y` and `W = sum_i w_i`, which is also carried in the chain system.
//!
//! Contact impulses change tooth velocities only (`w_i'` and `W'`), never a hub, so the
//! coupling is exact and momentum is conserved. The Lankarani-Nikravesh damping term is taken at
//! the mean of the pair's approach rates before and after the step's impulse (Crank-Nicolson,
//! `impulse_force`). A tooth ringing freely is reproduced to rounding: no numerical damping,
//! no period error. The splitting is second order where contacts are smooth.

use nalgebra::DMatrix;

use super::contact::{self, ContactState, MAX_CONTACTS, PairMemory};
use super::{Integrator, SolverStats, StateView};
use crate::error::SimError;
use crate::model::{Model, Warning};

/// Chain state layout and exact propagator.
struct ChainSys {
    dim: usize,
    /// `exp(A dt / 2^level)` for each sub-cycling level, row-major.
    phi: Vec<Vec<f64>>,
    /// Rows of `A` giving each DOF's angular acceleration, row-major `dofs x dim`.
    acc: Vec<f64>,
    x: Vec<f64>,
    tmp: Vec<f64>,
    dofs: usize,
    motor: Option<usize>,
}

/// Teeth of one gear sharing (m, k, c).
struct Class {
    gear: usize,
    chain: usize,
    /// Bending stiffness of the class's teeth \[N/m\].
    k: f64,
    /// Number of teeth in the class.
    count: usize,
    /// Index of `y` in the chain state; `y'`, `W`, `W'` follow.
    base: usize,
    /// Exact propagator of `m w'' + c w' + k w = 0` over `dt / 2^level`, row-major 2x2.
    prop: [[f64; 4]; LEVELS],
}

struct GearIx {
    chain: usize,
    dof: usize,
    r: f64,
    first_tooth: usize,
    m: f64,
}

/// The contact force for one step of impulses at a pair whose approach rate (after the drift,
/// before any kick) is `rate`: Hertz part `fe` plus the Lankarani-Nikravesh damper `cd`, with
/// the damper taken at the mean of the rates before and after the step's impulse
/// (Crank-Nicolson, so a pair resting in contact transmits exactly `fe`), and capped at the
/// dead-beat value `2 mu / dt` (a damper that would reverse the relative velocity within one
/// step cannot be resolved at this dt and would ring at the Nyquist rate).
#[inline]
fn impulse_force(fe: f64, cd: f64, rate: f64, inv_mu: f64, dt: f64) -> f64 {
    let x = (0.5 * dt * cd * inv_mu).min(1.0);
    let after = (rate * (1.0 - x) - dt * inv_mu * fe) / (1.0 + x);
    ((rate - after) / (dt * inv_mu)).max(0.0)
}

/// Sub-cycling levels: a step may be cut into up to `2^(LEVELS-1)` = 32 sub-steps.
pub const LEVELS: usize = 6;

/// Largest `w_c h` of the stiffest contact for which a (sub-)step is taken as is. The explicit
/// impulses are stable below 2; 0.7 keeps the contact period resolved by about 9 sub-steps.
pub const THETA_MAX: f64 = 0.7;

struct MeshSys {
    memory: PairMemory,
    frozen: Option<(i64, i64)>,
    contacts: [ContactState; MAX_CONTACTS],
    n: usize,
}

/// The exact-split integrator.
pub struct ExactSplit<'m> {
    model: &'m Model,
    chains: Vec<ChainSys>,
    classes: Vec<Class>,
    gears: Vec<GearIx>,
    meshes: Vec<MeshSys>,
    tooth_class: Vec<usize>,
    w: Vec<f64>,
    wd: Vec<f64>,
    dt: f64,
    step: u64,
    /// Sub-step of the current (sub-)step \[s\] and its level.
    h: f64,
    level: usize,
    /// Largest `k_c / mu` of the contacts found by the latest evaluation \[1/s^2\].
    stiffest: f64,
    stats: SolverStats,
}

fn exp_2x2(k: f64, c: f64, m: f64, dt: f64) -> [f64; 4] {
    let a = DMatrix::from_row_slice(2, 2, &[0.0, 1.0, -k / m, -c / m]) * dt;
    let e = a.exp();
    [e[(0, 0)], e[(0, 1)], e[(1, 0)], e[(1, 1)]]
}

/// The exact-split integrator's warning about the time step: when even the deepest
/// sub-cycling of the contact impulses would not resolve a mesh's contact mode at a force of
/// three times the motor's breakdown torque (or the load) over the smallest base radius.
pub fn dt_warnings(model: &Model) -> Vec<Warning> {
    let cfg = &model.config;
    let (m, l) = (&cfg.motor, &cfg.load);
    let rmin = model.gears.iter().map(|g| g.base_radius_m).fold(f64::INFINITY, f64::min);
    let limit = THETA_MAX * (1u64 << (LEVELS - 1)) as f64;
    let mut out = Vec::new();
    for (i, ms) in model.meshes.iter().enumerate() {
        let f_ref = 3.0 * m.breakdown_torque_n_m.max(l.torque_n_m.abs() + l.amplitude_n_m) / rmin;
        let delta = (f_ref / ms.hertz_k).powf(1.0 / ms.exponent);
        let kc = ms.exponent * ms.hertz_k * delta.powf(ms.exponent - 1.0);
        let mu = 1.0
            / (1.0 / model.gears[ms.driving].tooth_mass_kg
                + 1.0 / model.gears[ms.driven].tooth_mass_kg);
        let wdt = (kc / mu).sqrt() * cfg.sim.dt_s;
        if wdt > limit {
            out.push(Warning {
                code: "dt-contact",
                field: "sim.dt_s".into(),
                message: format!(
                    "mesh {} contact mode at {:.0} N: w dt = {wdt:.1}, beyond what sub-cycling the contact impulses covers ({limit:.1}); the run will likely diverge: reduce dt_s",
                    i + 1,
                    f_ref
                ),
            });
        }
    }
    out
}

/// Tooth classes: per gear, teeth with bitwise-equal stiffness share a class. Returns the
/// classes (without their place in the chain state yet) and each global tooth's class.
fn tooth_classes(model: &Model) -> (Vec<Class>, Vec<usize>) {
    let dt = model.dt_s();
    let mut classes: Vec<Class> = Vec::new();
    let mut tooth_class = Vec::new();
    for (gi, g) in model.gears.iter().enumerate() {
        for &k in &g.tooth_stiffness_n_m {
            let ci = match classes.iter().position(|c| c.gear == gi && c.k.to_bits() == k.to_bits())
            {
                Some(ci) => ci,
                None => {
                    classes.push(Class {
                        gear: gi,
                        chain: g.chain,
                        k,
                        count: 0,
                        base: 0,
                        prop: std::array::from_fn(|l| {
                            exp_2x2(
                                k,
                                g.tooth_damping_n_s_m,
                                g.tooth_mass_kg,
                                dt / (1u64 << l) as f64,
                            )
                        }),
                    });
                    classes.len() - 1
                }
            };
            classes[ci].count += 1;
            tooth_class.push(ci);
        }
    }
    (classes, tooth_class)
}

/// Where the extra states of a chain sit after its `2 n` angles and speeds.
struct ChainLayout {
    dim: usize,
    motor: Option<usize>,
    load_sine: Option<usize>,
    one: usize,
}

/// Lays out chain `ci`'s state and gives its classes their place in it.
fn chain_layout(model: &Model, ci: usize, classes: &mut [Class]) -> ChainLayout {
    let ch = &model.chains[ci];
    let mut dim = 2 * ch.dofs();
    for c in classes.iter_mut().filter(|c| c.chain == ci) {
        c.base = dim;
        dim += 4;
    }
    let motor = (model.motor.chain == ci && model.motor.enabled).then(|| {
        dim += 1;
        dim - 1
    });
    let load_sine = (ch.load_dof.is_some() && model.config.load.amplitude_n_m > 0.0).then(|| {
        dim += 2;
        dim - 2
    });
    ChainLayout { dim: dim + 1, motor, load_sine, one: dim }
}

/// The generalised forces on chain `ci`'s DOFs as linear functions of its state (`dofs x dim`),
/// and the rows of `M^-1` times them: each DOF's acceleration.
fn chain_accelerations(
    model: &Model,
    ci: usize,
    lay: &ChainLayout,
    classes: &[Class],
) -> DMatrix<f64> {
    let ch = &model.chains[ci];
    let cfg = &model.config;
    let n = ch.dofs();
    let mut f = DMatrix::<f64>::zeros(n, lay.dim);
    for i in 0..n {
        for j in 0..n {
            f[(i, j)] -= ch.stiffness[(i, j)];
            f[(i, n + j)] -= ch.damping[(i, j)];
        }
    }
    for c in classes.iter().filter(|c| c.chain == ci) {
        let gear = &model.gears[c.gear];
        let (r, damping) = (gear.base_radius_m, gear.tooth_damping_n_s_m);
        let (b, d) = (c.base, gear.dof);
        f[(d, b)] += r * c.count as f64 * c.k;
        f[(d, b + 1)] += r * c.count as f64 * damping;
        f[(d, b + 2)] += r * c.k;
        f[(d, b + 3)] += r * damping;
    }
    if let (Some(mi), Some(d)) = (lay.motor, ch.motor_dof) {
        f[(d, mi)] += 1.0;
    }
    if let Some(d) = ch.load_dof {
        f[(d, lay.one)] -= cfg.load.torque_n_m;
        if let Some(s) = lay.load_sine {
            f[(d, s)] -= cfg.load.amplitude_n_m;
        }
    }
    let minv =
        ch.mass.clone().cholesky().expect("chain mass matrix is positive definite").inverse();
    &minv * &f
}

/// The state matrix `A` of chain `ci` (`x' = A x`), given its accelerations.
fn chain_matrix(
    model: &Model,
    ci: usize,
    lay: &ChainLayout,
    classes: &[Class],
    acc: &DMatrix<f64>,
) -> DMatrix<f64> {
    let n = model.chains[ci].dofs();
    let dim = lay.dim;
    let mut a = DMatrix::<f64>::zeros(dim, dim);
    for i in 0..n {
        a[(i, n + i)] = 1.0;
        for j in 0..dim {
            a[(n + i, j)] = acc[(i, j)];
        }
    }
    for c in classes.iter().filter(|c| c.chain == ci) {
        let gear = &model.gears[c.gear];
        let (m, damping, r) = (gear.tooth_mass_kg, gear.tooth_damping_n_s_m, gear.base_radius_m);
        let b = c.base;
        a[(b, b + 1)] = 1.0;
        for j in 0..dim {
            a[(b + 1, j)] = -r * acc[(gear.dof, j)];
        }
        a[(b + 1, b)] -= c.k / m;
        a[(b + 1, b + 1)] -= damping / m;
        a[(b + 2, b + 3)] = 1.0;
        a[(b + 3, b + 2)] = -c.k / m;
        a[(b + 3, b + 3)] = -damping / m;
    }
    if let (Some(mi), Some(d)) = (lay.motor, model.chains[ci].motor_dof) {
        let mo = &model.motor;
        a[(mi, lay.one)] = mo.c_v * mo.w0_rad_s / mo.d_v;
        a[(mi, n + d)] = -mo.c_v / mo.d_v;
        a[(mi, mi)] = -1.0 / mo.d_v;
    }
    if let Some(s) = lay.load_sine {
        let w = 2.0 * std::f64::consts::PI * model.config.load.frequency_hz;
        a[(s, s + 1)] = w;
        a[(s + 1, s)] = -w;
    }
    a
}

/// Chain `ci`'s exact system: propagators for every sub-cycling level and the initial state.
fn chain_system(model: &Model, ci: usize, classes: &mut [Class]) -> ChainSys {
    let lay = chain_layout(model, ci, classes);
    let acc = chain_accelerations(model, ci, &lay, classes);
    let a = chain_matrix(model, ci, &lay, classes, &acc);
    let dt = model.dt_s();
    let phi = (0..LEVELS)
        .map(|l| (&a * (dt / (1u64 << l) as f64)).exp().transpose().as_slice().to_vec())
        .collect();
    let ch = &model.chains[ci];
    let n = ch.dofs();
    let mut x = vec![0.0; lay.dim];
    for i in 0..n {
        x[n + i] = ch.initial_omega_rad_s;
    }
    if let Some(mi) = lay.motor {
        let mo = &model.motor;
        x[mi] = mo.c_v * (mo.w0_rad_s - ch.initial_omega_rad_s);
    }
    if let Some(s) = lay.load_sine {
        x[s + 1] = 1.0;
    }
    x[lay.one] = 1.0;
    ChainSys {
        dim: lay.dim,
        phi,
        acc: acc.transpose().as_slice().to_vec(),
        x,
        tmp: vec![0.0; lay.dim],
        dofs: n,
        motor: lay.motor,
    }
}

impl<'m> ExactSplit<'m> {
    /// Builds the propagators (one matrix exponential per chain and level) and the initial
    /// state.
    pub fn new(model: &'m Model) -> Self {
        let dt = model.dt_s();
        let (mut classes, tooth_class) = tooth_classes(model);
        let chains =
            (0..model.chains.len()).map(|ci| chain_system(model, ci, &mut classes)).collect();
        let gears = model
            .gears
            .iter()
            .enumerate()
            .map(|(gi, g)| GearIx {
                chain: g.chain,
                dof: g.dof,
                r: g.base_radius_m,
                first_tooth: super::first_tooth(model, gi),
                m: g.tooth_mass_kg,
            })
            .collect();
        let teeth = tooth_class.len();
        let mut s = Self {
            model,
            chains,
            classes,
            gears,
            meshes: Vec::new(),
            tooth_class,
            w: vec![0.0; teeth],
            wd: vec![0.0; teeth],
            dt,
            step: 0,
            h: dt,
            level: 0,
            stiffest: 0.0,
            stats: SolverStats::default(),
        };
        for mesh in &model.meshes {
            let frozen = model
                .config
                .sim
                .freeze_pairs
                .then(|| contact::zone(s.mesh_position(mesh), mesh.contact_ratio));
            s.meshes.push(MeshSys {
                memory: PairMemory::default(),
                frozen,
                contacts: [ContactState::default(); MAX_CONTACTS],
                n: 0,
            });
        }
        // Validation rejects negative gaps, so nothing overlaps at t = 0 unless the caller
        // sets teeth; a deeper overlap then surfaces at the first step.
        let _ = s.evaluate_contacts();
        s
    }

    fn mesh_position(&self, mesh: &crate::model::Mesh) -> f64 {
        let g = &self.gears[mesh.driving];
        contact::position(self.model, mesh, self.chains[g.chain].x[g.dof])
    }

    /// Absolute displacement and velocity of global tooth `t` of gear `g` along the line of
    /// action.
    #[inline]
    fn tooth_abs(&self, g: usize, t: usize) -> (f64, f64) {
        let gear = &self.gears[g];
        let ch = &self.chains[gear.chain];
        let n = ch.dofs;
        let b = self.classes[self.tooth_class[t]].base;
        (
            gear.r * ch.x[gear.dof] + ch.x[b] + self.w[t],
            gear.r * ch.x[n + gear.dof] + ch.x[b + 1] + self.wd[t],
        )
    }

    /// Positions changed: find the pairs in contact and the force each carries over the step.
    fn evaluate_contacts(&mut self) -> Result<(), SimError> {
        self.stiffest = 0.0;
        let model = self.model;
        for (mi, mesh) in model.meshes.iter().enumerate() {
            let zone = self.meshes[mi]
                .frozen
                .unwrap_or_else(|| contact::zone(self.mesh_position(mesh), mesh.contact_ratio));
            let inv_mu = 1.0 / self.gears[mesh.driving].m + 1.0 / self.gears[mesh.driven].m;
            let first = (self.gears[mesh.driving].first_tooth, self.gears[mesh.driven].first_tooth);
            let (mut n, mut stiffest, mut bad) = (0, self.stiffest, None);
            let mut contacts = self.meshes[mi].contacts;
            let mut memory = std::mem::take(&mut self.meshes[mi].memory);
            let h = self.h;
            contact::for_each_flank(
                model,
                mesh,
                zone,
                first,
                |g, t| self.tooth_abs(g, t),
                |fl| {
                    let touching = fl.delta > 0.0;
                    let v_minus = memory.update(
                        fl.m,
                        fl.flank,
                        touching,
                        fl.rate,
                        mesh.approach_velocity_floor_m_s,
                    );
                    if !touching || bad.is_some() {
                        return;
                    }
                    // Half a base pitch deep, the teeth would have passed through each other.
                    if !(fl.delta < 0.5 * mesh.base_pitch_m) {
                        bad = Some(fl);
                        return;
                    }
                    let fe = contact::hertz(mesh, fl.delta);
                    let force =
                        impulse_force(fe, fe * mesh.ln_factor / v_minus, fl.rate, inv_mu, h);
                    // Linearised contact stiffness n K delta^(n-1) = n F / delta.
                    stiffest = stiffest.max(mesh.exponent * fe / fl.delta * inv_mu);
                    contacts[n] =
                        ContactState { a: fl.a, b: fl.b, sign: fl.sign, delta: fl.delta, force };
                    n += 1;
                },
            );
            self.meshes[mi].memory = memory;
            if let Some(fl) = bad {
                return Err(self.diverged(
                    format!("mesh{} pair {} ({:?} flank)", mi + 1, fl.m, fl.flank),
                    format!(
                        "penetration {:.3e} m exceeds half the base pitch ({:.3e} m)",
                        fl.delta,
                        0.5 * mesh.base_pitch_m
                    ),
                ));
            }
            self.stiffest = stiffest;
            self.stats.contact_evaluations += n as u64;
            self.meshes[mi].contacts = contacts;
            self.meshes[mi].n = n;
        }
        Ok(())
    }

    /// Applies half a step of the contact impulses found by the latest evaluation.
    fn half_kick(&mut self) {
        let h = 0.5 * self.h;
        for mi in 0..self.meshes.len() {
            let (ga, gb) = (self.model.meshes[mi].driving, self.model.meshes[mi].driven);
            for ci in 0..self.meshes[mi].n {
                let c = self.meshes[mi].contacts[ci];
                let j = c.sign * c.force * h;
                self.apply_impulse(ga, c.a, -j);
                self.apply_impulse(gb, c.b, j);
            }
        }
    }

    #[inline]
    fn apply_impulse(&mut self, g: usize, t: usize, j: f64) {
        let dv = j / self.gears[g].m;
        self.wd[t] += dv;
        let c = &self.classes[self.tooth_class[t]];
        self.chains[c.chain].x[c.base + 3] += dv;
    }

    fn drift(&mut self) {
        for ch in &mut self.chains {
            let d = ch.dim;
            for (i, out) in ch.tmp.iter_mut().enumerate() {
                let row = &ch.phi[self.level][i * d..(i + 1) * d];
                *out = row.iter().zip(&ch.x).map(|(a, b)| a * b).sum();
            }
            std::mem::swap(&mut ch.x, &mut ch.tmp);
        }
        for t in 0..self.w.len() {
            let p = &self.classes[self.tooth_class[t]].prop[self.level];
            let (w, v) = (self.w[t], self.wd[t]);
            self.w[t] = p[0] * w + p[1] * v;
            self.wd[t] = p[2] * w + p[3] * v;
        }
    }

    fn diverged(&self, location: String, detail: String) -> SimError {
        SimError::Diverged { time_s: self.time_s(), step: self.step, location, detail }
    }
}

impl StateView for ExactSplit<'_> {
    fn time_s(&self) -> f64 {
        self.step as f64 * self.dt
    }

    fn motor_torque_n_m(&self) -> f64 {
        let ch = &self.chains[self.model.motor.chain];
        ch.motor.map_or(0.0, |i| ch.x[i])
    }

    fn dof(&self, chain: usize, dof: usize) -> (f64, f64) {
        let ch = &self.chains[chain];
        (ch.x[dof], ch.x[ch.dofs + dof])
    }

    fn gear_alpha(&self, gear: usize) -> f64 {
        let g = &self.gears[gear];
        let ch = &self.chains[g.chain];
        let row = &ch.acc[g.dof * ch.dim..(g.dof + 1) * ch.dim];
        row.iter().zip(&ch.x).map(|(a, b)| a * b).sum()
    }

    #[inline]
    fn tooth_deflection(&self, t: usize) -> (f64, f64) {
        let c = &self.classes[self.tooth_class[t]];
        let x = &self.chains[c.chain].x;
        (x[c.base] + self.w[t], x[c.base + 1] + self.wd[t])
    }

    fn contacts(&self, mesh: usize) -> &[ContactState] {
        let m = &self.meshes[mesh];
        &m.contacts[..m.n]
    }
}

impl Integrator for ExactSplit<'_> {
    fn model(&self) -> &Model {
        self.model
    }

    /// Kick (h/2) at t_n, exact drift over h, kick (h/2) at t_n+1. The state after the second
    /// kick is the synchronised state at t_n+1 that samples read. When the stiffest contact
    /// would make `w_c dt` exceed [`THETA_MAX`], the step is cut into 2^level equal sub-steps
    /// (decided from the state at t_n, so runs stay deterministic).
    fn step(&mut self) -> Result<(), SimError> {
        let theta = self.stiffest.sqrt() * self.dt;
        let level =
            (0..LEVELS).find(|&l| theta <= THETA_MAX * (1u64 << l) as f64).unwrap_or(LEVELS - 1);
        if level != self.level {
            self.level = level;
            self.h = self.dt / (1u64 << level) as f64;
            // The damper's share of the impulses depends on the sub-step.
            self.evaluate_contacts()?;
        }
        for _ in 0..1u64 << level {
            self.half_kick();
            self.drift();
            self.evaluate_contacts()?;
            self.half_kick();
        }
        self.step += 1;
        self.stats.steps += 1;
        self.stats.substeps += 1 << level;
        self.stats.max_level = self.stats.max_level.max(level as u32);
        Ok(())
    }

    fn check_state(&self) -> Result<(), SimError> {
        for (gi, g) in self.model.gears.iter().enumerate() {
            let first = self.gears[gi].first_tooth;
            for t in 0..g.teeth() {
                let (u, _) = self.tooth_deflection(first + t);
                if !(u.abs() < 1e-2) {
                    return Err(self.diverged(
                        format!("{} tooth {}", g.name, t + 1),
                        format!("deflection {u:e} m is beyond any physical size (1 cm)"),
                    ));
                }
            }
        }
        for (ci, ch) in self.chains.iter().enumerate() {
            if let Some(i) = ch.x.iter().position(|v| !v.is_finite()) {
                return Err(
                    self.diverged(format!("chain {ci} state {i}"), format!("value {}", ch.x[i]))
                );
            }
        }
        Ok(())
    }

    fn set_tooth(&mut self, gear: usize, tooth: usize, deflection_m: f64, rate_m_s: f64) {
        let t = self.gears[gear].first_tooth + tooth;
        let (u, ud) = self.tooth_deflection(t);
        let (du, dv) = (deflection_m - u, rate_m_s - ud);
        self.w[t] += du;
        self.wd[t] += dv;
        let c = &self.classes[self.tooth_class[t]];
        let x = &mut self.chains[c.chain].x;
        x[c.base + 2] += du;
        x[c.base + 3] += dv;
        let _ = self.evaluate_contacts();
    }

    fn stats(&self) -> SolverStats {
        self.stats
    }
}
