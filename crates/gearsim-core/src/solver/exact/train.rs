//! The linear train that exact-split advances exactly: each rotor chain's exact system
//! ([`ChainSys`]), the hubs' and the tooth classes' places in it, and the teeth's own states
//! ([`OwnStates`]). It answers where a hub or a tooth is (a tooth's `u_i = y + w_i` from its
//! class's `y` in the chain state and its own `w_i`), takes the kicks on a tooth or a hub, and
//! checks its state for divergence. Its parts drift on their own, in the order of
//! `ExactSplit::drift`, which the stiffness fixes join. The other parts read and kick it; none
//! holds a piece of it.

use super::chain::ChainSys;
use super::subcycling::Clock;
use super::teeth::OwnStates;
use crate::error::SimError;
use crate::model::Model;

/// Teeth of one gear sharing (m, k, c).
pub(super) struct Class {
    /// The gear's index.
    pub gear: usize,
    /// The gear's chain.
    pub chain: usize,
    /// Bending stiffness of the class's teeth \[N/m\].
    pub k: f64,
    /// Number of teeth in the class.
    pub count: usize,
    /// Index of `y` in the chain state; `y'`, `W`, `W'` follow.
    pub base: usize,
}

/// A gear's hub in its chain's state, and what a kick on its teeth or its hub needs.
pub(super) struct GearIx {
    /// The hub's chain and DOF.
    pub chain: usize,
    pub dof: usize,
    /// Base radius \[m\].
    pub r: f64,
    /// The global index of its tooth 0.
    pub first_tooth: usize,
    /// Tooth mass \[kg\].
    pub m: f64,
    /// Change of the chain state per unit angular impulse on this hub \[1 / (kg m^2)\]: the
    /// column of `M^-1` in the speeds, and `-R_g` times it in each class's `y'`.
    pub kick: Vec<f64>,
}

/// The linear train's state (see the module doc). Teeth are numbered globally.
pub(super) struct Train {
    pub chains: Vec<ChainSys>,
    pub classes: Vec<Class>,
    pub gears: Vec<GearIx>,
    /// Each global tooth's class.
    pub tooth_class: Vec<usize>,
    /// The teeth's own states `w_i`, held or lazy (`teeth`).
    pub own: OwnStates,
    /// Each global tooth's bending compliance `1 / k` \[m/N\].
    pub compliance: Vec<f64>,
    /// Where a tooth rings too fast for the step (`w dt > MAX_TOOTH_OMEGA_DT`, `w^2 = k / m`),
    /// each global tooth's `w^2` scaled so that the sub-step criterion on `k_c / mu` also
    /// keeps `w h` within that bound while the tooth is in contact; `None` where every tooth
    /// is slow enough (the paper's and the rig's, 8.7 kHz), at no cost.
    pub ringing: Option<Vec<f64>>,
}

impl Train {
    /// Angle \[rad\] and speed \[rad/s\] of DOF `dof` of chain `chain`.
    #[inline]
    pub fn dof(&self, chain: usize, dof: usize) -> (f64, f64) {
        let ch = &self.chains[chain];
        (ch.x[dof], ch.x[ch.dofs + dof])
    }

    /// Angle \[rad\] and speed \[rad/s\] of gear `g`'s hub.
    #[inline]
    pub fn hub(&self, g: usize) -> (f64, f64) {
        let gear = &self.gears[g];
        self.dof(gear.chain, gear.dof)
    }

    /// The motor torque \[N m\] in the state of chain `chain` (0 without a motor state).
    pub fn motor_torque_n_m(&self, chain: usize) -> f64 {
        let ch = &self.chains[chain];
        ch.motor.map_or(0.0, |i| ch.x[i])
    }

    /// The class of global tooth `t`.
    #[inline]
    pub fn class_of(&self, t: usize) -> &Class {
        &self.classes[self.tooth_class[t]]
    }

    /// Absolute displacement and velocity of global tooth `t` of gear `g` along the line of
    /// action.
    #[inline]
    pub fn tooth_abs(&self, g: usize, t: usize) -> (f64, f64) {
        let gear = &self.gears[g];
        let ch = &self.chains[gear.chain];
        let n = ch.dofs;
        let b = self.classes[self.tooth_class[t]].base;
        let (w, wd) = self.own.state(t);
        (gear.r * ch.x[gear.dof] + ch.x[b] + w, gear.r * ch.x[n + gear.dof] + ch.x[b + 1] + wd)
    }

    /// Deflection `u = y + w_t` \[m\] and its rate \[m/s\] of global tooth `t`.
    #[inline]
    pub fn tooth_deflection(&self, t: usize) -> (f64, f64) {
        let c = self.class_of(t);
        let x = &self.chains[c.chain].x;
        let (w, wd) = self.own.state(t);
        (x[c.base] + w, x[c.base + 1] + wd)
    }

    /// An impulse `j` \[N s\] on held tooth `t` of gear `g`: on its own state through its
    /// impulse filter at sub-cycling `level`, plainly on its class's `W'`.
    #[inline]
    pub fn tooth_impulse(&mut self, g: usize, t: usize, j: f64, level: usize) {
        let dv = j / self.gears[g].m;
        let c = &self.classes[self.tooth_class[t]];
        self.own.kick(t, dv, level);
        self.chains[c.chain].x[c.base + 3] += dv;
    }

    /// A torque `torque` \[N m\] on gear `g`'s hub over `h` \[s\].
    #[inline]
    pub fn kick_hub(&mut self, g: usize, torque: f64, h: f64) {
        let gear = &self.gears[g];
        let x = &mut self.chains[gear.chain].x;
        for (xi, ki) in x.iter_mut().zip(&gear.kick) {
            *xi += torque * h * ki;
        }
    }

    /// Moves tooth `t`'s deflection and rate by `(du, dv)`: its own state, and its class's
    /// `W, W'` that the hub sees.
    pub fn shift_tooth(&mut self, t: usize, du: f64, dv: f64) {
        self.own.shift(t, du, dv);
        let c = &self.classes[self.tooth_class[t]];
        let x = &mut self.chains[c.chain].x;
        x[c.base + 2] += du;
        x[c.base + 3] += dv;
    }

    /// The divergence check of the whole state at the present step of `clock`: every tooth's
    /// deflection below 1 cm, every chain state finite.
    pub fn check(&self, model: &Model, clock: &Clock) -> Result<(), SimError> {
        for (gi, g) in model.gears.iter().enumerate() {
            let first = self.gears[gi].first_tooth;
            for t in 0..g.teeth() {
                let c = &self.classes[self.tooth_class[first + t]];
                let y = self.chains[c.chain].x[c.base];
                // The free ringing's bound spares most lazy teeth their closed form; a tooth
                // it cannot clear is checked at its present deflection, as before.
                if y.abs() < 0.5e-2 && self.own.surely_below(first + t, 0.5e-2) {
                    continue;
                }
                let (u, _) = self.tooth_deflection(first + t);
                if !(u.abs() < 1e-2) {
                    return Err(clock.diverged(
                        format!("{} tooth {}", g.name, t + 1),
                        format!("deflection {u:e} m is beyond any physical size (1 cm)"),
                    ));
                }
            }
        }
        for (ci, ch) in self.chains.iter().enumerate() {
            if let Some(i) = ch.x.iter().position(|v| !v.is_finite()) {
                return Err(
                    clock.diverged(format!("chain {ci} state {i}"), format!("value {}", ch.x[i]))
                );
            }
        }
        Ok(())
    }
}
