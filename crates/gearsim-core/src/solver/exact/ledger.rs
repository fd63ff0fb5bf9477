//! The power ledger of exact-split: energy flows since it started, the rates at the step
//! boundaries integrated by the trapezoid (air-gap power, slip loss, load power, shaft and
//! tooth dissipation) plus the work of the contacts booked at each half kick (`mesh`). The
//! tooth dissipation needs every tooth's rate, the lazy teeth's through their class moments
//! (`teeth`).

use super::train::Train;
use crate::model::Model;
use crate::solver::EnergyLedger;

/// The ledger's totals, with the step-boundary rates of the trapezoid.
pub(super) struct Ledger {
    /// Energy flows since the start.
    pub totals: EnergyLedger,
    /// Input, motor loss, output, shaft, tooth \[W\] at the last step boundary.
    rates: [f64; 5],
    /// Each class's rim-following rate and its teeth's rate square sum (scratch).
    scratch: (Vec<f64>, Vec<f64>),
}

impl Ledger {
    /// A ledger starting at time `t` \[s\] from the train's present state.
    pub fn new(model: &Model, train: &Train, t: f64) -> Self {
        let mut l = Self {
            totals: EnergyLedger::default(),
            rates: [0.0; 5],
            scratch: (Vec::new(), Vec::new()),
        };
        l.rates = l.rates_now(model, train, t);
        l
    }

    /// Starts again from nothing at time `t` \[s\] (its scratch kept).
    pub fn restart(&mut self, model: &Model, train: &Train, t: f64) {
        self.totals = EnergyLedger::default();
        self.rates = self.rates_now(model, train, t);
    }

    /// Closes a step of `dt` \[s\] that ended at time `t` at the train's present state.
    pub fn close_step(&mut self, model: &Model, train: &Train, t: f64, dt: f64) {
        let now = self.rates_now(model, train, t);
        let totals = &mut self.totals;
        let trap = |prev: f64, now: f64| 0.5 * dt * (prev + now);
        totals.input_j += trap(self.rates[0], now[0]);
        totals.motor_j += trap(self.rates[1], now[1]);
        totals.output_j += trap(self.rates[2], now[2]);
        totals.shaft_j += trap(self.rates[3], now[3]);
        totals.tooth_j += trap(self.rates[4], now[4]);
        totals.duration_s += dt;
        self.rates = now;
    }

    /// The step-boundary rates at time `t` \[s\]: air-gap power, slip loss, load power, shaft
    /// and tooth dissipation \[W\].
    fn rates_now(&mut self, model: &Model, train: &Train, t: f64) -> [f64; 5] {
        let mo = &model.motor;
        let mc = mo.chain;
        let motor_omega = train.dof(mc, model.chains[mc].motor_dof.expect("motor DOF")).1;
        let m = train.motor_torque_n_m(mc);
        let tl = model.load_torque_n_m(t);
        let w0 = mo.w0_rad_s * model.operating.supply_scale(t);
        let mut output = 0.0;
        let mut shaft = 0.0;
        for (ch, sys) in model.chains.iter().zip(&train.chains) {
            if let Some(d) = ch.load_dof {
                output = tl * sys.x[sys.dofs + d];
            }
            sys.add_shaft_dissipation(&mut shaft);
        }
        let (rates, sums) = &mut self.scratch;
        rates.clear();
        rates.extend(train.classes.iter().map(|c| train.chains[c.chain].x[c.base + 1]));
        sums.resize(rates.len(), 0.0);
        train.own.rate_square_sums(rates, sums);
        let tooth: f64 = (train.classes.iter().zip(sums.iter()))
            .map(|(c, sum)| model.gears[c.gear].tooth_damping_n_s_m * sum)
            .sum();
        [m * w0, m * (w0 - motor_omega), output, shaft, tooth]
    }
}
