//! The settled start of a loaded case (`motor.start_at_operating_point`): the motor speed at
//! which the motor's steady torque pays for the load *and* for what the train dissipates
//! while it runs.
//!
//! The model's start ([`crate::model::statics::operating_point`]) estimates the flank friction
//! from quasi-static load sharing; running, the teeth's dynamic loads differ (on the `rig` at
//! 50 N m that estimate is 428 W against 388 W dissipated, 560 against 669 W without relief),
//! and any error in the torque relaxes through the whole steady window with the motor's
//! mechanical time constant (0.7 s on the `rig`; a torque error of 0.1 N m drifts the motor
//! by 1.5e-4 over 0.5 to 2 s). So the case is first run for [`SETTLE_S`] from that estimate,
//! the mean dissipation of its last [`MEASURE_S`] (friction, mesh, tooth, shaft and contact
//! dampers, from the integrator's power ledger) is taken as the loss at the operating point,
//! and the case proper starts from the speed that balances it. Coulomb friction's loss is
//! proportional to speed, so the loss torque measured at the estimated speed holds at the
//! settled one. The pre-run's own start transient is in the measurement only through the
//! dampers' share, a few watts.
//!
//! Only the exact integrator keeps a ledger; with `rk4`, or without the operating-point
//! start, the model runs as built. The pre-run is deterministic like the run, so the settled
//! start is the same at any thread count.

use super::integrator;
use crate::model::Model;

/// Length of the settling pre-run \[s\].
pub const SETTLE_S: f64 = 0.2;
/// The part of the pre-run whose mean dissipation is taken as the operating loss \[s\]: its
/// end, after the start transient has lost most of its amplitude.
pub const MEASURE_S: f64 = 0.1;

/// The model with its initial speeds at the settled operating point, or `None` when it
/// starts as configured (no operating-point start, no motor, no ledger, or a pre-run that
/// did not finish: then the run itself meets the same problem and reports it).
pub fn settled(model: &Model) -> Option<Model> {
    if !model.config.motor.start_at_operating_point || !model.motor.enabled {
        return None;
    }
    let dt = model.dt_s();
    let measure_from = ((SETTLE_S - MEASURE_S) / dt).round() as u64;
    let measure_to = (SETTLE_S / dt).round() as u64;
    let loss_w = {
        let mut integ = integrator(model);
        let mut ledger_started = false;
        for step in 0..measure_to {
            if step == measure_from {
                ledger_started = integ.start_ledger();
                if !ledger_started {
                    return None;
                }
            }
            if integ.step().is_err() {
                return None;
            }
        }
        match integ.ledger().filter(|_| ledger_started) {
            Some(l) if l.duration_s > 0.0 => {
                (l.friction_j + l.mesh_j + l.tooth_j + l.shaft_j + l.contact_j) / l.duration_s
            }
            _ => return None,
        }
    };
    let motor = &model.motor;
    let omega_estimate = model.chains[motor.chain].initial_omega_rad_s;
    if !(omega_estimate > 0.0) || !loss_w.is_finite() {
        return None;
    }
    let reflected_load_n_m =
        model.load_speed_ratio().map_or(0.0, |r| r * model.config.load.torque_n_m);
    let omega = motor.operating_speed_rad_s(reflected_load_n_m + loss_w / omega_estimate);
    let mut out = model.clone();
    for (c, r) in out.chains.iter_mut().zip(&model.chain_speed_ratio) {
        c.initial_omega_rad_s = r.map_or(0.0, |r| r * omega);
    }
    Some(out)
}
