//! What the samples read besides the present state: hub and tooth accelerations are sampled as
//! the mean over the step that ends at the sample, `(v(t_n) - v(t_n - h)) / h`, so each hub's
//! speed and each sampled tooth's velocity are kept from the previous step boundary. The teeth
//! the model's signals sample are held (see `teeth`): they are read every step.

use super::train::Train;
use crate::model::{Model, Source};

/// A sampled tooth: its absolute velocity at the previous step boundary, for the step mean of
/// its acceleration.
#[derive(Clone, Copy, Default)]
struct Probe {
    tooth: usize,
    gear: usize,
    /// Absolute velocity \[m/s\] at the previous boundary.
    v_prev: f64,
    /// Whether a step has been taken since the probe was set.
    valid: bool,
}

/// The step means' bookkeeping.
pub(super) struct StepMeans {
    /// Each gear's hub speed at the previous step boundary \[rad/s\], valid once a step has
    /// been taken.
    omega_prev: Vec<f64>,
    omega_prev_valid: bool,
    /// The teeth sampled by the model's signals.
    probes: Vec<Probe>,
    /// Probe index of each global tooth.
    probe_of: Vec<Option<usize>>,
}

impl StepMeans {
    /// A probe for every tooth the model's signals sample, its tooth held in `train`.
    pub fn new(model: &Model, train: &mut Train) -> Self {
        let mut s = Self {
            omega_prev: vec![0.0; model.gears.len()],
            omega_prev_valid: false,
            probes: Vec::new(),
            probe_of: vec![None; train.tooth_class.len()],
        };
        for src in model.signals.iter().map(|sig| sig.source) {
            if let Source::ToothDeflection { gear, tooth } | Source::ToothAccel { gear, tooth } =
                src
            {
                let t = train.gears[gear].first_tooth + tooth;
                if s.probe_of[t].is_none() {
                    s.probe_of[t] = Some(s.probes.len());
                    s.probes.push(Probe { tooth: t, gear, ..Probe::default() });
                    // Sampled every step, and for the step-mean acceleration.
                    train.own.hold(t);
                }
            }
        }
        s
    }

    /// Before a step: the boundary state the step means are taken from.
    pub fn remember(&mut self, train: &Train) {
        for (omega, g) in self.omega_prev.iter_mut().zip(&train.gears) {
            let ch = &train.chains[g.chain];
            *omega = ch.x[ch.dofs + g.dof];
        }
        self.omega_prev_valid = true;
        for i in 0..self.probes.len() {
            let p = self.probes[i];
            let (_, v) = train.tooth_abs(p.gear, p.tooth);
            self.probes[i] = Probe { v_prev: v, valid: true, ..p };
        }
    }

    /// The state was set from outside (`Integrator::set_tooth`): no step mean until the next
    /// step.
    pub fn invalidate(&mut self) {
        self.omega_prev_valid = false;
        self.probes.iter_mut().for_each(|p| p.valid = false);
    }

    /// Gear `gear`'s hub acceleration \[rad/s^2\]: the mean over the step of `dt` \[s\] that
    /// ended at the present state; before the first step the instantaneous value, with the
    /// latest evaluation's hub torques `hub_torque` \[N m\].
    pub fn gear_alpha(&self, gear: usize, train: &Train, hub_torque: &[f64], dt: f64) -> f64 {
        let g = &train.gears[gear];
        if self.omega_prev_valid {
            (train.dof(g.chain, g.dof).1 - self.omega_prev[gear]) / dt
        } else {
            let ch = &train.chains[g.chain];
            let linear: f64 =
                ch.acceleration_row(g.dof).iter().zip(&ch.x).map(|(a, b)| a * b).sum();
            // The hub torques of the contacts (relief, friction, damper) act here too.
            let kicks: f64 = hub_torque
                .iter()
                .zip(&train.gears)
                .filter(|(t, other)| **t != 0.0 && other.chain == g.chain)
                .map(|(t, other)| t * other.kick[ch.dofs + g.dof])
                .sum();
            linear + kicks
        }
    }

    /// A sampled tooth's deflection \[m\] and the mean of its absolute acceleration
    /// \[m/s^2\] over the step of `dt` \[s\] that ended at the present state; `None` for a
    /// tooth no signal samples, or before a step.
    pub fn sampled_tooth(&self, tooth: usize, train: &Train, dt: f64) -> Option<(f64, f64)> {
        let p = self.probes[self.probe_of[tooth]?];
        if !p.valid {
            return None;
        }
        let (_, v) = train.tooth_abs(p.gear, tooth);
        Some((train.tooth_deflection(tooth).0, (v - p.v_prev) / dt))
    }
}
