//! The kicks from outside the train that its exact system does not carry: the Kloss motor
//! law's rate (or, for the linear law, what a supply ramp adds to it) and the random load
//! torque (`model::operating`). Each is evaluated with the contacts and applied at every half
//! kick, like them.

use super::train::Train;
use crate::config::MotorLaw;
use crate::model::Model;

/// The motor's and the random load's kicks at the latest evaluation.
pub(super) struct Drive {
    /// `dM/dt` of the Kloss law's steady torque over the lag, `M_s(omega) / d_v` \[N m/s\], at
    /// the latest evaluation; for the linear law (inside the exact system) only what a supply
    /// ramp adds to it, `c_v w0 (scale - 1) / d_v`, else 0.
    motor_rate: f64,
    /// The load DOF's chain and kick column and the random load torque at the latest
    /// evaluation \[N m\] (`None` without a random load).
    random_load: Option<(usize, Vec<f64>, f64)>,
}

impl Drive {
    /// No kick yet; `random_load`: the load DOF's chain and its kick column (the change of the
    /// chain state per unit angular impulse on it), when the model has a random load.
    pub fn new(random_load: Option<(usize, Vec<f64>)>) -> Self {
        Self { motor_rate: 0.0, random_load: random_load.map(|(ci, column)| (ci, column, 0.0)) }
    }

    /// The motor's rate and the random load at time `t` \[s\] and the train's present state.
    pub fn evaluate(&mut self, model: &Model, train: &Train, t: f64) {
        let mo = &model.motor;
        let operating = &model.operating;
        if mo.enabled && mo.law == MotorLaw::Kloss {
            let c = mo.chain;
            let d = model.chains[c].motor_dof.expect("motor chain has the motor DOF");
            let scale = operating.supply_scale(t);
            self.motor_rate = mo.steady_torque_at(train.dof(c, d).1, scale) / mo.d_v;
        } else if mo.enabled && operating.ramp.is_some() {
            self.motor_rate = mo.c_v * mo.w0_rad_s * (operating.supply_scale(t) - 1.0) / mo.d_v;
        }
        if let Some((_, _, torque)) = &mut self.random_load {
            *torque = operating.random_load_n_m(t);
        }
    }

    /// Half a step `h` \[s\] of the motor's rate and the random load on the train.
    pub fn half_kick(&self, model: &Model, train: &mut Train, h: f64) {
        if self.motor_rate != 0.0 {
            let ch = &mut train.chains[model.motor.chain];
            if let Some(mi) = ch.motor {
                ch.x[mi] += h * self.motor_rate;
            }
        }
        if let Some((ci, column, torque)) = &self.random_load {
            // The load resists: its torque enters the load DOF's equation with a minus sign.
            let x = &mut train.chains[*ci].x;
            for (xi, ki) in x.iter_mut().zip(column) {
                *xi -= torque * h * ki;
            }
        }
    }
}
