//! Sub-cycling of exact-split's contact impulses: how finely a step may be cut, which cut a
//! step takes (from the stiffest contact at its start, so runs stay deterministic), the clock
//! of steps and sub-steps, and the time-step warning for a mesh that even the finest cut would
//! not resolve.

use crate::error::SimError;
use crate::model::{Model, Warning};

/// Sub-cycling levels: a step may be cut into up to `2^(LEVELS-1)` = 32 sub-steps.
pub const LEVELS: usize = 6;

/// Largest `w_c h` of the stiffest contact for which a (sub-)step is taken as is, unless
/// `sim.contact_theta_max` sets another. The explicit impulses are stable below 2; 0.7 keeps
/// the contact period resolved by about 9 sub-steps.
pub const THETA_MAX: f64 = 0.7;

/// The model's threshold: `sim.contact_theta_max`, else [`THETA_MAX`].
pub fn theta_max(model: &Model) -> f64 {
    model.config.sim.contact_theta_max.unwrap_or(THETA_MAX)
}

/// Where the integrator stands in time: the step count and the current sub-step.
#[derive(Clone, Copy)]
pub(super) struct Clock {
    /// The time step \[s\].
    pub dt: f64,
    /// Steps taken.
    pub step: u64,
    /// The current sub-step `dt / 2^level` \[s\] and its level.
    pub h: f64,
    pub level: usize,
    /// Largest `w_c h` taken without a finer cut (see [`theta_max`]).
    theta_max: f64,
}

impl Clock {
    /// At t = 0, with whole steps, cutting steps where `w_c h` would exceed `theta_max`.
    pub fn new(dt: f64, theta_max: f64) -> Self {
        Self { dt, step: 0, h: dt, level: 0, theta_max }
    }

    /// The sub-cycling level of a step whose stiffest contact has `w_c dt = theta`: the
    /// coarsest that keeps each sub-step's `w_c h` within the threshold, the finest when none
    /// does.
    #[inline]
    pub fn level_for(&self, theta: f64) -> usize {
        (0..LEVELS).find(|&l| theta <= self.theta_max * (1u64 << l) as f64).unwrap_or(LEVELS - 1)
    }

    /// Simulated time of the last step boundary \[s\].
    #[inline]
    pub fn time_s(&self) -> f64 {
        self.step as f64 * self.dt
    }

    /// Cuts the coming steps into `2^level` sub-steps; whether that changed the cut.
    pub fn set_level(&mut self, level: usize) -> bool {
        if level == self.level {
            return false;
        }
        self.level = level;
        self.h = self.dt / (1u64 << level) as f64;
        true
    }

    /// The divergence at the present step, at `location`, for the reason `detail`.
    pub fn diverged(&self, location: String, detail: String) -> SimError {
        SimError::Diverged { time_s: self.time_s(), step: self.step, location, detail }
    }
}

/// The exact-split integrator's warning about the time step: when even the deepest
/// sub-cycling of the contact impulses would not resolve a mesh's contact mode at a force of
/// three times the motor's breakdown torque (or the load) over the smallest base radius.
pub fn dt_warnings(model: &Model) -> Vec<Warning> {
    let cfg = &model.config;
    let (m, l) = (&cfg.motor, &cfg.load);
    let rmin = model.gears.iter().map(|g| g.base_radius_m).fold(f64::INFINITY, f64::min);
    // A threshold below the default asks for accuracy; the run stays as stable as with the
    // default, so the warning keeps the default's limit.
    let limit = theta_max(model).max(THETA_MAX) * (1u64 << (LEVELS - 1)) as f64;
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
