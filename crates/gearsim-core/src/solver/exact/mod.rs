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
//!   impulses, advanced by an exact 2x2 propagator (`teeth`: every sub-step while a zone, a
//!   probe or a stiffness fix holds the tooth, in closed form when it is next needed
//!   otherwise). The gear sees `sum_i (k u_i + c u_i')`
//!   through `y` and `W = sum_i w_i`, which is also carried in the chain system.
//!
//! Contact impulses change tooth velocities (`w_i'` and `W'`); the forces a contact exerts on
//! hubs (the tip relief's reaction, flank friction, the mesh damper) and the Kloss motor law
//! are kicks on the chain state through precomputed columns of `M^-1`. The Lankarani-Nikravesh
//! and mesh dampers are taken at the mean of the rates before and after the step's impulse
//! (Crank-Nicolson, `impulse_force`, `damper_force`). A tooth ringing freely is reproduced to
//! rounding: no numerical damping, no period error. The splitting is second order where
//! contacts are smooth.
//!
//! **Loaded teeth without bias.** Between kicks a loaded tooth rings about its load (the
//! impulses come at the step's ends), so under a constant force `F` kick-drift-kick holds it
//! at `F/k (x cot x)` at the step boundaries, `x = w h / 2`: 2.5 % short for the paper's tooth
//! at 10 us, which biases every penetration, the transmission error and the deflections read
//! from the boundary state. Two things fix it without losing what the scheme gets exactly:
//!
//! * the impulse on a tooth's own state `w_i` is scaled by the factor that puts the discrete
//!   fixed point at `F/k` (`tan(x) / x` undamped; computed from the class's propagator), so
//!   penetrations and deflections at the boundaries are right under load; the class sum `W`
//!   that the hub sees keeps the plain impulse, so over every step the hub receives exactly the
//!   contact's momentum (the tooth's `w_i` and the hub's `W` then differ by O(h^2), only in
//!   how the tooth rings within a step);
//! * hub and tooth accelerations are sampled as the mean over the step that ends at the
//!   sample, `(v(t_n) - v(t_n - h)) / h`, which telescopes to the exact mean whatever the load
//!   (at the price of the step's boxcar, `sinc(pi f h)`: -0.1 dB at 8.7 kHz, -0.6 dB at
//!   20 kHz at 10 us, and a half-step delay).

mod chain;
mod drive;
mod fixes;
mod ledger;
mod mesh;
mod sampling;
mod subcycling;
mod teeth;
mod train;

use nalgebra::DMatrix;

use super::contact::ContactState;
use super::{EnergyLedger, Integrator, SolverStats, StateView};
use crate::config::MotorLaw;
use crate::error::SimError;
use crate::model::{Model, Warning};
use chain::ChainSys;
use drive::Drive;
use fixes::Fixes;
use ledger::Ledger;
use mesh::MeshSys;
use sampling::StepMeans;
use subcycling::Clock;
pub use subcycling::{LEVELS, THETA_MAX, dt_warnings};
use teeth::{OwnStates, ToothProp};
use train::{Class, GearIx, Train};

/// The exact-split integrator.
pub struct ExactSplit<'m> {
    model: &'m Model,
    /// The linear train: chains, hubs, tooth classes, the teeth's own states.
    train: Train,
    meshes: Vec<MeshSys>,
    /// The step count and the current sub-step.
    clock: Clock,
    /// Largest `k_c / mu` of the contacts found by the latest evaluation \[1/s^2\].
    stiffest: f64,
    /// The motor's and the random load's kicks.
    drive: Drive,
    /// Hub torque per gear, summed over meshes, at the latest evaluation \[N m\].
    hub_torque: Vec<f64>,
    /// The boundary state of the samples' step means.
    means: StepMeans,
    /// Teeth whose stiffness the scatter moved off their class's.
    fixes: Fixes,
    /// The power ledger, once started.
    ledger: Option<Ledger>,
    stats: SolverStats,
}

/// Tooth classes: per gear, teeth with bitwise-equal stiffness before the manufacturing
/// scatter share a class (so that the scatter does not give every tooth a class of its own
/// and the chain systems four states per tooth; see [`StiffnessFix`]). Returns the classes
/// (without their place in the chain state yet), each global tooth's class, and the teeth's
/// own states, whose propagator is their class's or, when the scatter moved a tooth's
/// stiffness, its own.
fn tooth_classes(model: &Model) -> (Vec<Class>, Vec<usize>, OwnStates) {
    let dt = model.dt_s();
    let mut classes: Vec<Class> = Vec::new();
    let (mut tooth_class, mut props, mut class_prop, mut prop_of) =
        (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    for (gi, g) in model.gears.iter().enumerate() {
        let (m, c) = (g.tooth_mass_kg, g.tooth_damping_n_s_m);
        for (&k, &k_own) in g.unscattered_stiffness_n_m().iter().zip(&g.tooth_stiffness_n_m) {
            let same = |c: &Class| c.gear == gi && c.k.to_bits() == k.to_bits();
            let ci = match classes.iter().position(same) {
                Some(ci) => ci,
                None => {
                    classes.push(Class { gear: gi, chain: g.chain, k, count: 0, base: 0 });
                    props.push(ToothProp::new(k, c, m, dt));
                    class_prop.push(props.len() - 1);
                    classes.len() - 1
                }
            };
            classes[ci].count += 1;
            tooth_class.push(ci);
            if k_own == k {
                prop_of.push(class_prop[ci]);
            } else {
                props.push(ToothProp::new(k_own, c, m, dt));
                prop_of.push(props.len() - 1);
            }
        }
    }
    let own = OwnStates::new(props, prop_of, tooth_class.clone(), class_prop, dt);
    (classes, tooth_class, own)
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
/// and `M^-1` times them: each DOF's acceleration. Also returns `M^-1`.
fn chain_accelerations(
    model: &Model,
    ci: usize,
    lay: &ChainLayout,
    classes: &[Class],
) -> (DMatrix<f64>, DMatrix<f64>) {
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
    (&minv * &f, minv)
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
        a[(mi, mi)] = -1.0 / mo.d_v;
        // The linear law is linear in the speed: inside the exact system. The Kloss law's
        // M_s(omega) / d_v is a kick (`motor_rate`).
        if mo.law == MotorLaw::Linear {
            a[(mi, lay.one)] = mo.c_v * mo.w0_rad_s / mo.d_v;
            a[(mi, n + d)] = -mo.c_v / mo.d_v;
        }
    }
    if let Some(s) = lay.load_sine {
        let w = 2.0 * std::f64::consts::PI * model.config.load.frequency_hz;
        a[(s, s + 1)] = w;
        a[(s + 1, s)] = -w;
    }
    a
}

/// Chain `ci`'s exact system: propagators for every sub-cycling level and the initial state,
/// and `M^-1`.
fn chain_system(model: &Model, ci: usize, classes: &mut [Class]) -> (ChainSys, DMatrix<f64>) {
    let lay = chain_layout(model, ci, classes);
    let (acc, minv) = chain_accelerations(model, ci, &lay, classes);
    let a = chain_matrix(model, ci, &lay, classes, &acc);
    let ch = &model.chains[ci];
    let n = ch.dofs();
    let mut x = vec![0.0; lay.dim];
    for i in 0..n {
        x[n + i] = ch.initial_omega_rad_s;
    }
    if let Some(mi) = lay.motor {
        x[mi] = model.motor.steady_torque_n_m(ch.initial_omega_rad_s);
    }
    if let Some(s) = lay.load_sine {
        x[s + 1] = 1.0;
    }
    x[lay.one] = 1.0;
    let sys = ChainSys::new(&a, model.dt_s(), &acc, &ch.damping, lay.motor, &x);
    (sys, minv)
}

/// The hub-kick column of gear `g` (see [`GearIx::kick`]).
fn hub_kick(
    model: &Model,
    g: usize,
    classes: &[Class],
    dim: usize,
    minv: &DMatrix<f64>,
) -> Vec<f64> {
    let gear = &model.gears[g];
    dof_kick(model, gear.chain, gear.dof, classes, dim, minv)
}

/// The state change of chain `ci` per unit angular impulse on its DOF `dof`: the speeds by
/// `M^-1`, and the rim-following tooth states of the chain's gears by their hubs' share.
fn dof_kick(
    model: &Model,
    ci: usize,
    dof: usize,
    classes: &[Class],
    dim: usize,
    minv: &DMatrix<f64>,
) -> Vec<f64> {
    let n = minv.nrows();
    let mut kick = vec![0.0; dim];
    for j in 0..n {
        kick[n + j] = minv[(j, dof)];
    }
    for c in classes.iter().filter(|c| c.chain == ci) {
        let owner = &model.gears[c.gear];
        kick[c.base + 1] = -owner.base_radius_m * minv[(owner.dof, dof)];
    }
    kick
}

impl<'m> ExactSplit<'m> {
    /// Builds the propagators (one matrix exponential per chain and level) and the initial
    /// state.
    pub fn new(model: &'m Model) -> Self {
        let dt = model.dt_s();
        let (mut classes, tooth_class, own) = tooth_classes(model);
        let (chains, minvs): (Vec<ChainSys>, Vec<DMatrix<f64>>) =
            (0..model.chains.len()).map(|ci| chain_system(model, ci, &mut classes)).unzip();
        let fixes = Fixes::new(model, &tooth_class, &own);
        let gears: Vec<GearIx> = model
            .gears
            .iter()
            .enumerate()
            .map(|(gi, g)| GearIx {
                chain: g.chain,
                dof: g.dof,
                r: g.base_radius_m,
                first_tooth: super::first_tooth(model, gi),
                m: g.tooth_mass_kg,
                kick: hub_kick(model, gi, &classes, chains[g.chain].dim, &minvs[g.chain]),
            })
            .collect();
        let compliance = model
            .gears
            .iter()
            .flat_map(|g| g.tooth_stiffness_n_m.iter().map(|k| 1.0 / k))
            .collect();
        let mut train = Train { chains, classes, gears, tooth_class, own, compliance };
        let means = StepMeans::new(model, &mut train);
        let mut s = Self {
            model,
            train,
            meshes: Vec::new(),
            clock: Clock::new(dt),
            stiffest: 0.0,
            drive: Drive::new(None),
            hub_torque: vec![0.0; model.gears.len()],
            means,
            fixes,
            ledger: None,
            stats: SolverStats::default(),
        };
        if model.operating.random_load.is_some() {
            let ci = model.chains.iter().position(|c| c.load_dof.is_some()).expect("a load DOF");
            let dof = model.chains[ci].load_dof.expect("load DOF");
            let column =
                dof_kick(model, ci, dof, &s.train.classes, s.train.chains[ci].dim, &minvs[ci]);
            s.drive = Drive::new(Some((ci, column)));
        }
        for mesh in &model.meshes {
            let (ga, gb) = (&model.gears[mesh.driving], &model.gears[mesh.driven]);
            let mut mobility = ga.base_radius_m.powi(2) * minvs[ga.chain][(ga.dof, ga.dof)]
                + gb.base_radius_m.powi(2) * minvs[gb.chain][(gb.dof, gb.dof)];
            if ga.chain == gb.chain {
                mobility -=
                    2.0 * ga.base_radius_m * gb.base_radius_m * minvs[ga.chain][(ga.dof, gb.dof)];
            }
            let frozen = model
                .config
                .sim
                .freeze_pairs
                .then(|| mesh::position(model, mesh, &s.train, None, None).zone);
            let inv_mu = 1.0 / ga.tooth_mass_kg + 1.0 / gb.tooth_mass_kg;
            s.meshes.push(MeshSys::new(mobility, inv_mu, frozen));
        }
        s.fixes.hold(&mut s.train.own);
        // Validation rejects negative gaps, so nothing overlaps at t = 0 unless the caller
        // sets teeth; a deeper overlap then surfaces at the first step.
        let _ = s.evaluate();
        s
    }

    /// Positions changed: find the pairs in contact, the force each carries over the step and
    /// the torques on the hubs, and the motor's Kloss rate.
    fn evaluate(&mut self) -> Result<(), SimError> {
        self.stiffest = 0.0;
        self.hub_torque.iter_mut().for_each(|t| *t = 0.0);
        for (mi, mesh) in self.model.meshes.iter().enumerate() {
            let ms = &mut self.meshes[mi];
            ms.evaluate(self.model, mi, &mut self.train, &self.clock, &mut self.stiffest)?;
            let (ta, tb) = ms.hub_torques();
            self.hub_torque[mesh.driving] += ta;
            self.hub_torque[mesh.driven] += tb;
            self.stats.contact_evaluations += ms.contacts().len() as u64;
        }
        self.fixes.evaluate(&self.train, &mut self.hub_torque);
        self.drive.evaluate(self.model, &self.train, self.clock.time_s());
        Ok(())
    }

    /// Applies half a step of the impulses found by the latest evaluation: tooth impulses,
    /// hub torques, the Kloss motor rate; and books their dissipative work.
    fn half_kick(&mut self) {
        let h = 0.5 * self.clock.h;
        for (ms, mesh) in self.meshes.iter().zip(&self.model.meshes) {
            ms.half_kick(mesh, &mut self.train, h, self.clock.level);
        }
        self.fixes.half_kick(&mut self.train, h, self.clock.level);
        for g in 0..self.train.gears.len() {
            let torque = self.hub_torque[g];
            if torque != 0.0 {
                self.train.kick_hub(g, torque, h);
            }
        }
        self.drive.half_kick(self.model, &mut self.train, h);
        if let Some(ledger) = &mut self.ledger {
            for ms in &self.meshes {
                ms.book_work(h, &mut ledger.totals);
            }
        }
    }

    fn diverged(&self, location: String, detail: String) -> SimError {
        self.clock.diverged(location, detail)
    }
}

impl StateView for ExactSplit<'_> {
    fn time_s(&self) -> f64 {
        self.clock.time_s()
    }

    fn motor_torque_n_m(&self) -> f64 {
        self.train.motor_torque_n_m(self.model.motor.chain)
    }

    fn dof(&self, chain: usize, dof: usize) -> (f64, f64) {
        self.train.dof(chain, dof)
    }

    /// The mean over the step that ended at the current state (see the module doc); at
    /// t = 0 the instantaneous value.
    fn gear_alpha(&self, gear: usize) -> f64 {
        self.means.gear_alpha(gear, &self.train, &self.hub_torque, self.clock.dt)
    }

    fn sampled_tooth(&self, tooth: usize) -> Option<(f64, f64)> {
        self.means.sampled_tooth(tooth, &self.train, self.clock.dt)
    }

    #[inline]
    fn tooth_deflection(&self, t: usize) -> (f64, f64) {
        self.train.tooth_deflection(t)
    }

    fn contacts(&self, mesh: usize) -> &[ContactState] {
        self.meshes[mesh].contacts()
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
        self.means.remember(&self.train);
        let level = subcycling::level_for(self.stiffest.sqrt() * self.clock.dt);
        if self.clock.set_level(level) {
            // The dampers' share of the impulses depends on the sub-step.
            self.evaluate()?;
        }
        for _ in 0..1u64 << level {
            self.half_kick();
            self.train.drift(self.clock.level);
            self.evaluate()?;
            self.half_kick();
        }
        self.clock.step += 1;
        self.stats.steps += 1;
        self.stats.substeps += 1 << level;
        self.stats.max_level = self.stats.max_level.max(level as u32);
        if let Some(ledger) = &mut self.ledger {
            ledger.close_step(self.model, &self.train, self.clock.time_s(), self.clock.dt);
        }
        Ok(())
    }

    fn check_state(&self) -> Result<(), SimError> {
        for (gi, g) in self.model.gears.iter().enumerate() {
            let first = self.train.gears[gi].first_tooth;
            for t in 0..g.teeth() {
                let c = &self.train.classes[self.train.tooth_class[first + t]];
                let y = self.train.chains[c.chain].x[c.base];
                // The free ringing's bound spares most lazy teeth their closed form; a tooth
                // it cannot clear is checked at its present deflection, as before.
                if y.abs() < 0.5e-2 && self.train.own.surely_below(first + t, 0.5e-2) {
                    continue;
                }
                let (u, _) = self.tooth_deflection(first + t);
                if !(u.abs() < 1e-2) {
                    return Err(self.diverged(
                        format!("{} tooth {}", g.name, t + 1),
                        format!("deflection {u:e} m is beyond any physical size (1 cm)"),
                    ));
                }
            }
        }
        for (ci, ch) in self.train.chains.iter().enumerate() {
            if let Some(i) = ch.x.iter().position(|v| !v.is_finite()) {
                return Err(
                    self.diverged(format!("chain {ci} state {i}"), format!("value {}", ch.x[i]))
                );
            }
        }
        super::check_stall(self.model, self)
    }

    fn set_tooth(&mut self, gear: usize, tooth: usize, deflection_m: f64, rate_m_s: f64) {
        let t = self.train.gears[gear].first_tooth + tooth;
        let (u, ud) = self.tooth_deflection(t);
        let (du, dv) = (deflection_m - u, rate_m_s - ud);
        self.train.shift_tooth(t, du, dv);
        self.means.invalidate();
        let _ = self.evaluate();
    }

    fn stats(&self) -> SolverStats {
        self.stats
    }

    fn start_ledger(&mut self) -> bool {
        if !self.train.own.keeps_moments() {
            return false;
        }
        let t = self.clock.time_s();
        match &mut self.ledger {
            Some(ledger) => ledger.restart(self.model, &self.train, t),
            None => self.ledger = Some(Ledger::new(self.model, &self.train, t)),
        }
        true
    }

    /// The lazy teeth's moments are the ledger's alone (its tooth dissipation): a run
    /// without a ledger drops them (half the instructions of the teeth's drift in a sweep case).
    fn forgo_ledger(&mut self) {
        self.train.own.forgo_moments();
    }

    fn ledger(&self) -> Option<EnergyLedger> {
        self.ledger.as_ref().map(|l| l.totals)
    }

    fn run_warnings(&self) -> Vec<Warning> {
        let mut out = Vec::new();
        for (mi, ms) in self.meshes.iter().enumerate() {
            ms.warnings(self.model, mi, self.clock.dt, &mut out);
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::chain::AVX_ROW_MID;
    use super::*;

    /// The scatter's fixes are cut into runs that cover them in order, each of one gear and
    /// one tooth class: the condition for a run's register-held sums to make the additions of
    /// the fixes one by one. A defect in the middle of a gear (its own class) splits that
    /// gear's fixes into three runs.
    #[test]
    fn fix_runs_cover_the_fixes_by_gear_and_class() {
        let mut cfg = crate::presets::rig();
        cfg.defects[0].gear = "gear1".into();
        cfg.defects[0].tooth = 12;
        cfg.defects[0].size = Some(0.5);
        let model = Model::new(&cfg).expect("valid").0;
        let s = ExactSplit::new(&model);
        assert_eq!(s.fixes.count(), 100, "the preset's scatter gives every tooth its own k");
        let mut next = 0;
        for run in s.fixes.runs() {
            assert_eq!(run.fixes().start, next);
            assert!(!run.fixes().is_empty());
            assert_eq!(run.teeth.len(), run.fixes().len());
            next = run.fixes().end;
            for t in run.teeth.clone() {
                assert_eq!(s.train.tooth_class[t], run.class);
            }
            for t in run.teeth.start..run.teeth.end - 1 {
                assert!(s.train.own.props_follow(t), "tooth {t}");
            }
        }
        assert_eq!(next, s.fixes.count());
        let runs_of =
            |g: usize| s.fixes.runs().iter().filter(|r| s.train.classes[r.class].gear == g).count();
        assert_eq!([runs_of(0), runs_of(1), runs_of(2), runs_of(3)], [3, 1, 1, 1]);
    }

    /// A chain's drift (dense rows in register blocks, the sparse rows after them over their
    /// nonzeros) gives the row-by-row dense product `exp(A h) x` to the bit, at every
    /// sub-cycling level, for states with zeros of both signs and of every magnitude, in the
    /// portable copy and (where the CPU has it) the AVX copy; and the paper's middle chain
    /// has sparse rows to skip.
    #[test]
    fn the_split_propagator_is_the_dense_product() {
        let mut cfg = crate::presets::paper();
        cfg.defects[0].size = Some(0.5);
        cfg.load.torque_n_m = 20.0;
        cfg.load.amplitude_n_m = 5.0;
        cfg.load.frequency_hz = 30.0;
        let (mut skipped, mut wide) = (0, 0);
        for cfg in [cfg, crate::presets::rig()] {
            let model = Model::new(&cfg).expect("valid").0;
            let (mut classes, _, _) = tooth_classes(&model);
            for ci in 0..model.chains.len() {
                let (mut sys, _) = chain_system(&model, ci, &mut classes);
                let lay = chain_layout(&model, ci, &mut classes);
                let (acc, _) = chain_accelerations(&model, ci, &lay, &classes);
                let a = chain_matrix(&model, ci, &lay, &classes, &acc);
                #[cfg(target_arch = "x86_64")]
                let copies = [false, std::arch::is_x86_feature_detected!("avx")];
                #[cfg(not(target_arch = "x86_64"))]
                let copies = [false];
                for (level, avx) in (0..LEVELS).flat_map(|l| copies.map(|c| (l, c))) {
                    sys.use_avx(avx);
                    let e = (&a * (model.dt_s() / (1u64 << level) as f64)).exp();
                    let x: Vec<f64> = (0..sys.dim)
                        .map(|i| match i % 5 {
                            0 => 0.0,
                            1 => -0.0,
                            _ => (i as f64 * 1.3).sin() * 10f64.powi(i as i32 % 7 - 3),
                        })
                        .collect();
                    sys.x[..sys.dim].copy_from_slice(&x);
                    sys.drift(level);
                    for i in 0..sys.dim {
                        let dense = (0..sys.dim).fold(0.0, |sum, j| sum + e[(i, j)] * x[j]);
                        assert_eq!(
                            sys.x[i].to_bits(),
                            dense.to_bits(),
                            "chain {ci} level {level} avx {avx} row {i}: {} vs {dense}",
                            sys.x[i]
                        );
                    }
                    assert!(sys.x[sys.dim..].iter().all(|&v| v == 0.0), "padding stays zero");
                    skipped += sys.dim.saturating_sub(sys.dense_rows(level));
                    wide += usize::from(sys.dense_rows(level) >= AVX_ROW_MID);
                }
            }
        }
        assert!(skipped > 0, "no sparse row was skipped");
        assert!(wide > 0, "no chain has the AVX copy's blocks of 24 rows or more");
    }
}
