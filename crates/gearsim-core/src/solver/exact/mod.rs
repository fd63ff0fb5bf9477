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
//! (Crank-Nicolson, in `mesh`). A tooth ringing freely is reproduced to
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
//!
//! **Parts.** Each file owns one part of the state and its operations; [`ExactSplit`] holds
//! them and orchestrates a step (kick, drift, evaluate, kick):
//!
//! * `train`: the linear train: the chains' exact systems (`chain`: propagators in register
//!   blocks, with an AVX copy), the hubs' and tooth classes' places in them and the teeth's
//!   own states (`teeth`: held or lazy); where a hub or a tooth is, the kicks on them;
//! * `mesh`: each mesh's contacts, their forces, hub torques and impulses;
//! * `fixes`: the manufacturing scatter's stiffness corrections, which ride their teeth's
//!   drift (one pass a sub-step: the kick, the drift, the new corrections);
//! * `drive`: the Kloss motor's rate and the random load;
//! * `sampling`: the step means the samples read; `ledger`: the power ledger;
//! * `subcycling`: the levels, the step's choice of level and the clock;
//! * `build`: the assembly of all of them from the model, once.

mod build;
mod chain;
mod drive;
mod fixes;
mod ledger;
mod mesh;
mod sampling;
mod subcycling;
mod teeth;
mod train;

use super::contact::ContactState;
use super::{EnergyLedger, Integrator, SolverStats, StateView};
use crate::error::SimError;
use crate::model::{Model, Warning};
use drive::Drive;
use fixes::Fixes;
use ledger::Ledger;
use mesh::MeshSys;
use sampling::StepMeans;
use subcycling::Clock;
pub use subcycling::{LEVELS, THETA_MAX, dt_warnings};
use train::Train;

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

impl<'m> ExactSplit<'m> {
    /// Builds the propagators (one matrix exponential per chain and level) and the initial
    /// state.
    pub fn new(model: &'m Model) -> Self {
        let build::Parts { train, meshes, fixes, means, drive } = build::parts(model);
        let mut s = Self {
            model,
            train,
            meshes,
            clock: Clock::new(model.dt_s(), subcycling::theta_max(model)),
            stiffest: 0.0,
            drive,
            hub_torque: vec![0.0; model.gears.len()],
            means,
            fixes,
            ledger: None,
            stats: SolverStats::default(),
        };
        // Validation rejects negative gaps, so nothing overlaps at t = 0 unless the caller
        // sets teeth; a deeper overlap then surfaces at the first step.
        let _ = s.evaluate();
        s
    }

    /// Positions changed: find the pairs in contact, the force each carries over the step and
    /// the torques on the hubs, and the motor's Kloss rate.
    fn evaluate(&mut self) -> Result<(), SimError> {
        self.evaluate_with(FixCorrections::FromState)
    }

    /// [`Self::evaluate`], the fixes' corrections formed as `fixes` says.
    fn evaluate_with(&mut self, fixes: FixCorrections) -> Result<(), SimError> {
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
        // The half step the kicks apply (`half_kick`'s, to the bit).
        let h = 0.5 * self.clock.h;
        match fixes {
            FixCorrections::FromState => {
                self.fixes.evaluate(&self.train, &mut self.hub_torque, h, self.clock.level)
            }
            FixCorrections::Drifted => {
                self.fixes.add_reactions(&self.train, &mut self.hub_torque, h)
            }
        }
        self.drive.evaluate(self.model, &self.train, self.clock.time_s());
        Ok(())
    }

    /// Applies half a step of the impulses found by the latest evaluation: tooth impulses,
    /// hub torques, the Kloss motor rate; and books their dissipative work. Without
    /// `fix_teeth`, the fixes' kicks on their teeth's own states are left to the drift that
    /// follows ([`Self::drift`]).
    fn half_kick(&mut self, fix_teeth: bool) {
        let h = 0.5 * self.clock.h;
        for (ms, mesh) in self.meshes.iter().zip(&self.model.meshes) {
            ms.half_kick(mesh, &mut self.train, h, self.clock.level);
        }
        self.fixes.half_kick(&mut self.train, fix_teeth);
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

    /// A sub-step's drift after a half kick without the fixes' teeth: the chains, then the
    /// fixed teeth with their kicks and new corrections ([`Fixes::kick_drift`]), then the
    /// other held teeth.
    fn drift(&mut self) {
        let level = self.clock.level;
        for ch in &mut self.train.chains {
            ch.drift(level);
        }
        self.fixes.kick_drift(&mut self.train, 0.5 * self.clock.h, level);
        self.train.own.drift_unpinned(level);
    }
}

/// Where an evaluation takes the stiffness fixes' corrections from.
#[derive(Clone, Copy)]
enum FixCorrections {
    /// Formed from the present state.
    FromState,
    /// Formed by the drift that led to the present state ([`Fixes::kick_drift`]).
    Drifted,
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
    /// would make `w_c dt` exceed the threshold ([`THETA_MAX`] unless `sim.contact_theta_max`
    /// sets another), the step is cut into 2^level equal sub-steps
    /// (decided from the state at t_n, so runs stay deterministic).
    fn step(&mut self) -> Result<(), SimError> {
        self.means.remember(&self.train);
        let level = self.clock.level_for(self.stiffest.sqrt() * self.clock.dt);
        if self.clock.set_level(level) {
            // The dampers' share of the impulses depends on the sub-step.
            self.evaluate()?;
        }
        for _ in 0..1u64 << level {
            self.half_kick(false);
            self.drift();
            self.evaluate_with(FixCorrections::Drifted)?;
            self.half_kick(true);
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
        self.train.check(self.model, &self.clock)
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
