//! The stall watch: a run ends `stalled` when the motor cannot carry its load for longer than
//! a transient explains, at any time of the run.
//!
//! Two signs, each sustained. The motor's angle goes *backwards* over a whole block of
//! [`BLOCK_S`]: a start from rest rebounds through the backlash, its speed dipping below zero
//! for a few milliseconds while its angle still advances, so the test is on the angle over a
//! block, not on the speed. Or the motor is *past its breakdown slip and losing speed* for
//! [`PAST_BREAKDOWN_S`]: a run-up from rest crosses the unstable branch of the Kloss curve
//! (slip above `s_k`) gaining speed, a load the motor cannot carry crosses it losing speed,
//! and a load peak shorter than that rides through on the train's inertia. Slip is taken
//! against the supply of the moment, so a supply ramp-down slows the motor without a stall.
//!
//! The message names what was exceeded: the breakdown torque (the load reflected to the motor
//! above `M_v`), the starting torque (a start from rest against more than `M_s(s = 1)`), or
//! the load's peaks (a sine or random load past `M_v` for longer than the motor rides out).

use super::StateView;
use crate::config::MotorLaw;
use crate::error::SimError;
use crate::model::Model;

/// Length of the blocks over which the motor's mean speed is taken \[s\].
pub const BLOCK_S: f64 = 0.05;
/// How long the motor may be past its breakdown slip while losing speed \[s\]: longer than a
/// load peak it rides out, shorter than the 0.5 s overload a user means by "sustained".
pub const PAST_BREAKDOWN_S: f64 = 0.2;

/// The watch's state: where the current block started, the previous block's mean speed, how
/// long the motor has been past breakdown and losing speed, and whether it ever ran on the
/// stable branch (a motor that never did failed to start).
#[derive(Debug, Clone)]
pub struct StallWatch {
    block_start: Option<(f64, f64)>,
    last_mean_rad_s: Option<f64>,
    past_breakdown_s: f64,
    ran: bool,
}

impl Default for StallWatch {
    fn default() -> Self {
        Self::new()
    }
}

impl StallWatch {
    /// A watch for a run that starts now.
    pub fn new() -> Self {
        Self { block_start: None, last_mean_rad_s: None, past_breakdown_s: 0.0, ran: false }
    }

    /// Looks at the motor once (the run loop calls it at every state check).
    pub fn check<V: StateView + ?Sized>(
        &mut self,
        model: &Model,
        view: &V,
    ) -> Result<(), SimError> {
        let mo = &model.motor;
        if !mo.enabled {
            return Ok(());
        }
        let (t, phi) = (
            view.time_s(),
            view.dof(
                mo.chain,
                model.chains[mo.chain].motor_dof.expect("motor chain has the motor DOF"),
            )
            .0,
        );
        let Some((t0, phi0)) = self.block_start else {
            self.block_start = Some((t, phi));
            return Ok(());
        };
        if t - t0 < BLOCK_S * (1.0 - 1e-9) {
            return Ok(());
        }
        let mean = (phi - phi0) / (t - t0);
        self.block_start = Some((t, phi));
        let stable_from = mo.w0_rad_s * model.operating.supply_scale(t) * (1.0 - mo.critical_slip);
        self.ran |= mo.law == MotorLaw::Kloss && mean > stable_from;
        if mean < 0.0 {
            return Err(stalled(model, t, mean, self.ran, "turned backwards"));
        }
        if mo.law == MotorLaw::Kloss {
            let losing = self.last_mean_rad_s.is_some_and(|last| mean < last);
            if mean < stable_from && losing {
                self.past_breakdown_s += t - t0;
                if self.past_breakdown_s >= PAST_BREAKDOWN_S * (1.0 - 1e-9) {
                    return Err(stalled(
                        model,
                        t,
                        mean,
                        self.ran,
                        "stayed past its breakdown slip, losing speed",
                    ));
                }
            } else {
                self.past_breakdown_s = 0.0;
            }
        }
        self.last_mean_rad_s = Some(mean);
        Ok(())
    }
}

/// The stall error, naming the torque that was exceeded.
fn stalled(model: &Model, t: f64, mean_rad_s: f64, ran: bool, what: &str) -> SimError {
    let mo = &model.motor;
    let load = &model.config.load;
    let ratio = model.load_speed_ratio().unwrap_or(1.0);
    let reflected = load.torque_n_m * ratio;
    let why = match mo.law {
        MotorLaw::Linear => format!(
            "the load (load.torque_n_m = {} N m, {reflected:.1} N m at the motor) is more than the linear characteristic gives",
            load.torque_n_m
        ),
        MotorLaw::Kloss => {
            let starting = mo.steady_torque_n_m(0.0);
            if reflected > mo.breakdown_torque_n_m {
                format!(
                    "the load (load.torque_n_m = {} N m, {reflected:.1} N m at the motor through the gears) is above the motor's breakdown torque M_v = {} N m (motor.breakdown_torque_n_m): the Kloss characteristic gives no more at any speed",
                    load.torque_n_m, mo.breakdown_torque_n_m
                )
            } else if reflected > starting && !ran {
                format!(
                    "the load (load.torque_n_m = {} N m, {reflected:.1} N m at the motor) is above the starting torque M_s(s = 1) = {starting:.1} N m, so the motor cannot run up against it from rest (below the breakdown torque {} N m it can carry the load once running: start at the operating point, motor.start_at_operating_point = true, or ramp the load)",
                    load.torque_n_m, mo.breakdown_torque_n_m
                )
            } else {
                format!(
                    "the load's peaks (load.amplitude_n_m = {}, a random load if set, on the mean {} N m) pushed the motor past its breakdown torque M_v = {} N m for longer than it rides out ({PAST_BREAKDOWN_S} s)",
                    load.amplitude_n_m, load.torque_n_m, mo.breakdown_torque_n_m
                )
            }
        }
    };
    SimError::Stalled {
        time_s: t,
        detail: format!(
            "the motor {what} (mean speed {mean_rad_s:.2} rad/s over the last {BLOCK_S} s): {why}"
        ),
    }
}
