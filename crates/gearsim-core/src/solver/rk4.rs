//! The cross-check integrator: classical fourth-order Runge-Kutta on the paper's equations
//! (15)-(18) written directly in absolute coordinates (every tooth a body with displacement
//! `q`, every hub an angle `phi`), sharing nothing with [`super::exact`] but the contact law.
//!
//! It damps fast tooth oscillations numerically and is only conditionally stable with stiff
//! shaft damping (`|lambda dt| < 2.78`), so it needs a small dt; it exists to check the default
//! integrator, not to replace it.

use super::contact::{self, ContactState, MAX_CONTACTS, PairMemory};
use super::{Integrator, SolverStats, StateView};
use crate::error::SimError;
use crate::fe;
use crate::model::{Model, Warning};

struct ChainIx {
    /// Offset of the chain's angles in the state; velocities follow after `n`.
    off: usize,
    n: usize,
    minv: Vec<f64>,
}

/// The flanks in contact of one mesh at the latest right-hand side of the current state.
#[derive(Clone, Copy)]
struct MeshContacts {
    list: [ContactState; MAX_CONTACTS],
    n: usize,
}

/// The RK4 integrator.
pub struct Rk4<'m> {
    model: &'m Model,
    chains: Vec<ChainIx>,
    /// State: chains `\[phi, omega\]`, motor torque, teeth `q`, teeth `q'`.
    y: Vec<f64>,
    /// Stage derivatives; `k\[0\]` is always the right-hand side at the current state.
    k: [Vec<f64>; 4],
    stage: Vec<f64>,
    /// Per-tooth contact force of the latest right-hand side \[N\].
    tooth_force: Vec<f64>,
    gear_torque: Vec<f64>,
    /// The contacts' torques on each hub (relief, friction, damper) of the latest
    /// right-hand side \[N m\].
    contact_torque: Vec<f64>,
    flank_scratch: Vec<[Option<contact::FlankState>; MAX_CONTACTS]>,
    seen_scratch: Vec<(usize, contact::FlankState)>,
    forces_gen: Vec<f64>,
    memory: Vec<PairMemory>,
    frozen: Vec<Option<(i64, i64)>>,
    /// Contacts of the right-hand side at the current state (what samples read).
    contacts: Vec<MeshContacts>,
    /// The same for the right-hand side being evaluated.
    contacts_scratch: Vec<MeshContacts>,
    first_tooth: Vec<usize>,
    motor_ix: usize,
    teeth: usize,
    dt: f64,
    step: u64,
    stats: SolverStats,
}

/// RK4's warning about the time step: its stability region ends at `|lambda dt| ~ 2.78` for
/// the fastest linear rate of a chain (stiffness damping `w^2 beta` or the frequency `w`).
pub fn dt_warnings(model: &Model) -> Vec<Warning> {
    let dt = model.dt_s();
    let beta = model.config.shafts.iter().map(|s| s.rayleigh_beta).fold(0.0, f64::max);
    let mut out = Vec::new();
    for (i, c) in model.chains.iter().enumerate() {
        let w = fe::natural_frequencies(&c.mass, &c.stiffness).last().copied().unwrap_or(0.0);
        let lam = (w * w * beta).max(w);
        if lam * dt > 2.5 {
            out.push(Warning {
                code: "dt-rk4",
                field: "sim.dt_s".into(),
                message: format!(
                    "rk4 on chain {i}: fastest linear rate {lam:.3e} 1/s gives |lambda dt| = {:.2} > 2.5; RK4 will blow up: reduce dt_s or shaft elements/beta, or use exact-split",
                    lam * dt
                ),
            });
        }
    }
    out
}

impl<'m> Rk4<'m> {
    /// Lays out the state and factorises each chain's mass matrix once.
    pub fn new(model: &'m Model) -> Self {
        let mut off = 0;
        let mut chains = Vec::new();
        for ch in &model.chains {
            let n = ch.dofs();
            let minv =
                ch.mass.clone().cholesky().expect("mass matrix is positive definite").inverse();
            chains.push(ChainIx { off, n, minv: minv.transpose().as_slice().to_vec() });
            off += 2 * n;
        }
        let motor_ix = off;
        let first_tooth: Vec<usize> =
            (0..model.gears.len()).map(|g| super::first_tooth(model, g)).collect();
        let teeth = model.teeth();
        let len = motor_ix + 1 + 2 * teeth;
        let mut y = vec![0.0; len];
        for (c, ci) in model.chains.iter().zip(&chains) {
            for i in 0..ci.n {
                y[ci.off + ci.n + i] = c.initial_omega_rad_s;
            }
        }
        let mo = &model.motor;
        if mo.enabled {
            y[motor_ix] = mo.steady_torque_n_m(model.chains[mo.chain].initial_omega_rad_s);
        }
        for (gi, g) in model.gears.iter().enumerate() {
            let w = model.chains[g.chain].initial_omega_rad_s;
            for t in 0..g.teeth() {
                y[motor_ix + 1 + teeth + first_tooth[gi] + t] = g.base_radius_m * w;
            }
        }
        let empty = MeshContacts { list: [ContactState::default(); MAX_CONTACTS], n: 0 };
        let mut s = Self {
            model,
            chains,
            k: std::array::from_fn(|_| vec![0.0; len]),
            stage: vec![0.0; len],
            y,
            tooth_force: vec![0.0; teeth],
            gear_torque: vec![0.0; model.gears.len()],
            contact_torque: vec![0.0; model.gears.len()],
            flank_scratch: vec![[None; MAX_CONTACTS]; model.meshes.len()],
            seen_scratch: Vec::new(),
            forces_gen: vec![0.0; model.chains.iter().map(|c| c.dofs()).max().unwrap_or(0)],
            memory: vec![PairMemory::default(); model.meshes.len()],
            frozen: vec![None; model.meshes.len()],
            contacts: vec![empty; model.meshes.len()],
            contacts_scratch: vec![empty; model.meshes.len()],
            first_tooth,
            motor_ix,
            teeth,
            dt: model.dt_s(),
            step: 0,
            stats: SolverStats::default(),
        };
        if model.config.sim.freeze_pairs {
            for (i, mesh) in model.meshes.iter().enumerate() {
                s.frozen[i] = Some(contact::zone(s.mesh_position(&s.y, i), mesh.contact_ratio));
            }
        }
        s.settle();
        s
    }

    fn gear_angle(&self, y: &[f64], g: usize) -> (f64, f64) {
        let gear = &self.model.gears[g];
        let c = &self.chains[gear.chain];
        (y[c.off + gear.dof], y[c.off + c.n + gear.dof])
    }

    fn mesh_position(&self, y: &[f64], mi: usize) -> f64 {
        let mesh = &self.model.meshes[mi];
        contact::position(self.model, mesh, self.gear_angle(y, mesh.driving).0)
    }

    fn q(&self, y: &[f64], t: usize) -> (f64, f64) {
        let base = self.motor_ix + 1;
        (y[base + t], y[base + self.teeth + t])
    }

    /// Calls `f(mesh, flank)` for every flank of every pair in every mesh's contact zone.
    fn for_each_flank(&self, y: &[f64], mut f: impl FnMut(usize, contact::FlankState)) {
        for (mi, mesh) in self.model.meshes.iter().enumerate() {
            let pos = contact::MeshPosition::new(
                self.model,
                mesh,
                self.gear_angle(y, mesh.driving),
                self.gear_angle(y, mesh.driven),
                self.frozen[mi],
            );
            let first = (self.first_tooth[mesh.driving], self.first_tooth[mesh.driven]);
            contact::for_each_flank(
                self.model,
                mesh,
                pos,
                first,
                |_, t| self.q(y, t),
                |fl| f(mi, fl),
            );
        }
    }

    /// After the state changed: record contact onsets, then evaluate the right-hand side at
    /// the state (the next step's first stage and what samples read).
    fn settle(&mut self) {
        let mut seen = std::mem::take(&mut self.seen_scratch);
        seen.clear();
        self.for_each_flank(&self.y, |mi, fl| seen.push((mi, fl)));
        for &(mi, fl) in &seen {
            self.memory[mi].update(fl.m, fl.flank, fl.delta > 0.0, fl.rate, fl.impact_rate);
            if fl.flank == contact::Flank::Coast || self.model.meshes[mi].coast_gap_m.is_none() {
                self.memory[mi].seen(fl.m);
            }
        }
        self.seen_scratch = seen;
        self.rhs(self.time_s(), Source::State, 0);
    }

    /// Right-hand side `dy = f(t, y)`; also leaves forces in the scratch, and the contact list
    /// when evaluated at the state.
    fn rhs(&mut self, t: f64, src: Source, k: usize) {
        let y = match src {
            Source::State => std::mem::take(&mut self.y),
            Source::Stage => std::mem::take(&mut self.stage),
        };
        let mut dy = std::mem::take(&mut self.k[k]);
        let model = self.model;
        self.tooth_force.iter_mut().for_each(|f| *f = 0.0);
        let mut forces = std::mem::take(&mut self.tooth_force);
        let mut contacts = std::mem::take(&mut self.contacts_scratch);
        contacts.iter_mut().for_each(|c| c.n = 0);
        let mut flanks = std::mem::take(&mut self.flank_scratch);
        self.for_each_flank(&y, |mi, fl| {
            if fl.delta <= 0.0 {
                return;
            }
            let mesh = &model.meshes[mi];
            let onset = self.memory[mi].onset(fl.m, fl.flank).unwrap_or(contact::Onset {
                approach_m_s: fl.rate,
                impact_m_s: fl.impact_rate,
                on_entry: false,
                fresh: false,
            });
            let fe = contact::flank_hertz(mesh, fl.delta, fl.pit);
            let f = (fe + contact::ln_coefficient(mesh, fe, onset) * fl.rate).max(0.0);
            forces[fl.a] -= fl.sign * f;
            forces[fl.b] += fl.sign * f;
            let c = &mut contacts[mi];
            c.list[c.n] = ContactState {
                a: fl.a,
                b: fl.b,
                sign: fl.sign,
                delta: fl.delta,
                force: f,
                hub_n: 0.0,
                friction_n: 0.0,
                pit: fl.pit,
            };
            flanks[mi][c.n] = Some(fl);
            c.n += 1;
        });
        self.tooth_force = forces;
        self.hub_torques(&y, &mut contacts, &flanks);
        self.flank_scratch = flanks;
        if matches!(src, Source::State) {
            self.stats.contact_evaluations += contacts.iter().map(|c| c.n as u64).sum::<u64>();
            std::mem::swap(&mut self.contacts, &mut contacts);
        }
        self.contacts_scratch = contacts;

        let base = self.motor_ix + 1;
        for (gi, g) in model.gears.iter().enumerate() {
            let (phi, om) = self.gear_angle(&y, gi);
            let r = g.base_radius_m;
            let mut torque = 0.0;
            for ti in 0..g.teeth() {
                let t_ = self.first_tooth[gi] + ti;
                let (q, v) = (y[base + t_], y[base + self.teeth + t_]);
                let spring = g.tooth_stiffness_n_m[ti] * (r * phi - q)
                    + g.tooth_damping_n_s_m * (r * om - v);
                torque -= r * spring;
                dy[base + t_] = v;
                dy[base + self.teeth + t_] = (spring + self.tooth_force[t_]) / g.tooth_mass_kg;
            }
            self.gear_torque[gi] = torque + self.contact_torque[gi];
        }
        self.chain_derivatives(t, &y, &mut dy);
        self.k[k] = dy;
        match src {
            Source::State => self.y = y,
            Source::Stage => self.stage = y,
        }
    }

    /// The contacts' torques on the hubs (relief reaction, friction, mesh damper) into
    /// `contact_torque`, and the damper's share into each contact.
    fn hub_torques(
        &mut self,
        y: &[f64],
        contacts: &mut [MeshContacts],
        flanks: &[[Option<contact::FlankState>; MAX_CONTACTS]],
    ) {
        let model = self.model;
        self.contact_torque.iter_mut().for_each(|t| *t = 0.0);
        for (mi, mesh) in model.meshes.iter().enumerate() {
            let (ga, gb) = (&model.gears[mesh.driving], &model.gears[mesh.driven]);
            let (omega_a, omega_b) =
                (self.gear_angle(y, mesh.driving).1, self.gear_angle(y, mesh.driven).1);
            let c = &mut contacts[mi];
            let mut k = [0.0f64; MAX_CONTACTS];
            for (i, ct) in c.list[..c.n].iter().enumerate() {
                let (ta, tb) =
                    (ct.a - self.first_tooth[mesh.driving], ct.b - self.first_tooth[mesh.driven]);
                let fe = contact::flank_hertz(mesh, ct.delta, ct.pit);
                let kc = contact::contact_stiffness(mesh, ct.delta, ct.pit, fe);
                k[i] = contact::pair_stiffness(
                    ga.tooth_stiffness_n_m[ta],
                    gb.tooth_stiffness_n_m[tb],
                    kc,
                );
            }
            let k_mesh: f64 = k[..c.n].iter().sum();
            let damper = contact::mesh_damper(mesh, k_mesh)
                * (ga.base_radius_m * omega_a - gb.base_radius_m * omega_b);
            for i in 0..c.n {
                let ct = &mut c.list[i];
                let share = if k_mesh > 0.0 { damper * k[i] / k_mesh } else { 0.0 };
                let d = contact::damper_share(ct.sign, ct.force, share);
                ct.hub_n = d;
                let fl = flanks[mi][i].as_ref().expect("a flank per contact");
                // RK4 samples the force at its stages: the plain Coulomb law.
                ct.friction_n =
                    contact::friction_force(mesh, fl, ct.force + ct.sign * d, omega_a, 0.0);
                let (a, b) = contact::hub_torques(model, mesh, fl, ct.force, ct.friction_n);
                self.contact_torque[mesh.driving] += a - ga.base_radius_m * d;
                self.contact_torque[mesh.driven] += b + gb.base_radius_m * d;
            }
        }
    }

    /// The chains' and the motor's part of the right-hand side, given the gear torques.
    fn chain_derivatives(&mut self, t: f64, y: &[f64], dy: &mut [f64]) {
        let model = self.model;
        let load_torque = model.load_torque_n_m(t);
        let supply = model.operating.supply_scale(t);
        for (ci, (ch, ix)) in model.chains.iter().zip(&self.chains).enumerate() {
            let n = ix.n;
            for i in 0..n {
                let mut g = 0.0;
                for j in 0..n {
                    g -= ch.stiffness[(i, j)] * y[ix.off + j]
                        + ch.damping[(i, j)] * y[ix.off + n + j];
                }
                self.forces_gen[i] = g;
            }
            for &gi in &ch.gears {
                self.forces_gen[model.gears[gi].dof] += self.gear_torque[gi];
            }
            if let Some(d) = ch.load_dof {
                self.forces_gen[d] -= load_torque;
            }
            if let Some(d) = ch.motor_dof {
                self.forces_gen[d] += y[self.motor_ix];
            }
            for i in 0..n {
                dy[ix.off + i] = y[ix.off + n + i];
                dy[ix.off + n + i] = (0..n).map(|j| ix.minv[i * n + j] * self.forces_gen[j]).sum();
            }
            if ci == model.motor.chain {
                let mo = &model.motor;
                let d = ch.motor_dof.expect("motor chain has the motor DOF");
                dy[self.motor_ix] = if mo.enabled {
                    (mo.steady_torque_at(y[ix.off + n + d], supply) - y[self.motor_ix]) / mo.d_v
                } else {
                    0.0
                };
            }
        }
    }

    fn set_stage(&mut self, from: usize, h: f64) {
        for ((s, y), k) in self.stage.iter_mut().zip(&self.y).zip(&self.k[from]) {
            *s = y + h * k;
        }
    }
}

#[derive(Clone, Copy)]
enum Source {
    State,
    Stage,
}

impl StateView for Rk4<'_> {
    fn time_s(&self) -> f64 {
        self.step as f64 * self.dt
    }

    fn motor_torque_n_m(&self) -> f64 {
        if self.model.motor.enabled { self.y[self.motor_ix] } else { 0.0 }
    }

    fn dof(&self, chain: usize, dof: usize) -> (f64, f64) {
        let c = &self.chains[chain];
        (self.y[c.off + dof], self.y[c.off + c.n + dof])
    }

    fn gear_alpha(&self, gear: usize) -> f64 {
        let g = &self.model.gears[gear];
        let c = &self.chains[g.chain];
        self.k[0][c.off + c.n + g.dof]
    }

    fn tooth_deflection(&self, t: usize) -> (f64, f64) {
        let g = self.first_tooth.partition_point(|&f| f <= t) - 1;
        let (phi, om) = self.gear_angle(&self.y, g);
        let r = self.model.gears[g].base_radius_m;
        let (q, v) = self.q(&self.y, t);
        (q - r * phi, v - r * om)
    }

    fn contacts(&self, mesh: usize) -> &[ContactState] {
        let c = &self.contacts[mesh];
        &c.list[..c.n]
    }
}

impl Integrator for Rk4<'_> {
    fn model(&self) -> &Model {
        self.model
    }

    fn step(&mut self) -> Result<(), SimError> {
        let (t, h) = (self.time_s(), self.dt);
        // k[0] holds the right-hand side at (t, y) from `settle`.
        self.set_stage(0, 0.5 * h);
        self.rhs(t + 0.5 * h, Source::Stage, 1);
        self.set_stage(1, 0.5 * h);
        self.rhs(t + 0.5 * h, Source::Stage, 2);
        self.set_stage(2, h);
        self.rhs(t + h, Source::Stage, 3);
        for i in 0..self.y.len() {
            self.y[i] +=
                h / 6.0 * (self.k[0][i] + 2.0 * self.k[1][i] + 2.0 * self.k[2][i] + self.k[3][i]);
        }
        self.step += 1;
        self.stats.steps += 1;
        self.stats.substeps += 1;
        self.settle();
        Ok(())
    }

    fn check_state(&self) -> Result<(), SimError> {
        match self.y.iter().position(|v| !v.is_finite()) {
            Some(i) => Err(SimError::Diverged {
                time_s: self.time_s(),
                step: self.step,
                location: format!("rk4 state {i}"),
                detail: format!("value {}", self.y[i]),
            }),
            None => Ok(()),
        }
    }

    fn set_tooth(&mut self, gear: usize, tooth: usize, deflection_m: f64, rate_m_s: f64) {
        let (phi, om) = self.gear_angle(&self.y, gear);
        let r = self.model.gears[gear].base_radius_m;
        let t = self.motor_ix + 1 + self.first_tooth[gear] + tooth;
        self.y[t] = r * phi + deflection_m;
        self.y[t + self.teeth] = r * om + rate_m_s;
        self.settle();
    }

    fn stats(&self) -> SolverStats {
        self.stats
    }
}
