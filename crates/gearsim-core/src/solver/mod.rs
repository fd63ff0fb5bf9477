//! Time integration: the solver contract ([`StateView`], [`Integrator`]), the generic pieces
//! every integrator shares (the sample writer [`write_sample`], [`energy_j`], the run loop
//! [`run`]), and the integrators themselves.
//!
//! * [`exact::ExactSplit`] (default): exact linear propagation plus contact impulses.
//! * [`rk4::Rk4`]: classical Runge-Kutta on the paper's equations in absolute coordinates, an
//!   independent implementation for cross-checks.
//!
//! A new integrator is one file implementing [`Integrator`] plus one arm in [`integrator`]
//! and [`dt_warnings`]: the signal list, the sample rows, the energy and the run loop come from
//! here, the pair rule and contact law from [`contact`].

pub mod contact;
pub mod exact;
pub mod rk4;
pub mod settle;
pub mod stall;

use crate::config::IntegratorKind;
use crate::error::SimError;
use crate::model::{Model, SignalSpec, Source, Warning};
use crate::signals::Observer;

pub use contact::ContactState;

/// Read access to an integrator's state at the current time: the questions the sample writer
/// and the energy ask. Teeth are numbered globally, gear by gear ([`Model::teeth`]).
pub trait StateView {
    /// Simulated time of the current state \[s\].
    fn time_s(&self) -> f64;
    /// Motor torque M \[N m\] (0 when the motor is off).
    fn motor_torque_n_m(&self) -> f64;
    /// Angle \[rad\] and angular velocity \[rad/s\] of DOF `dof` of chain `chain`.
    fn dof(&self, chain: usize, dof: usize) -> (f64, f64);
    /// Angular acceleration of a gear hub \[rad/s^2\], as the integrator samples it (an
    /// integrator may give the mean over the last step, see `exact`).
    fn gear_alpha(&self, gear: usize) -> f64;
    /// The sampled deflection \[m\] and absolute acceleration \[m/s^2\] of a tooth the model's
    /// signals watch, when the integrator samples them other than instantaneously (step
    /// means); `None`: use the instantaneous state.
    fn sampled_tooth(&self, _tooth: usize) -> Option<(f64, f64)> {
        None
    }
    /// Deflection `u = q - R phi` \[m\] and its rate \[m/s\] of global tooth `tooth`.
    fn tooth_deflection(&self, tooth: usize) -> (f64, f64);
    /// The flanks of mesh `mesh` in contact, with their penetration and force.
    fn contacts(&self, mesh: usize) -> &[ContactState];
}

/// What a time integrator offers the run loop and the tests, beyond reading its state.
pub trait Integrator: StateView {
    /// The model it integrates.
    fn model(&self) -> &Model;
    /// Advances one time step.
    fn step(&mut self) -> Result<(), SimError>;
    /// A fuller divergence check of the whole state, run every [`CHECK_EVERY_STEPS`] steps.
    fn check_state(&self) -> Result<(), SimError>;
    /// Sets tooth `tooth` (0-based) of gear `gear`: deflection `u = q - R phi` \[m\] and its rate
    /// \[m/s\]; for tests and initial conditions.
    fn set_tooth(&mut self, gear: usize, tooth: usize, deflection_m: f64, rate_m_s: f64);
    /// Counters of the work done so far (sub-steps, contact evaluations).
    fn stats(&self) -> SolverStats;
    /// Starts the power ledger at the current state; `false` when this integrator keeps none
    /// (or was told to forgo it).
    fn start_ledger(&mut self) -> bool {
        false
    }
    /// The run will not start the ledger: the integrator may stop keeping what only the
    /// ledger reads. The trajectory is unchanged to the bit.
    fn forgo_ledger(&mut self) {}
    /// The energy flows since [`Self::start_ledger`].
    fn ledger(&self) -> Option<EnergyLedger> {
        None
    }
    /// Writes the current values of the signals `which` (the free function
    /// [`write_sample`]). Implementors keep this default: it is compiled for each integrator,
    /// so the state reads inside are static calls even when the run loop holds a
    /// `dyn Integrator` (one dynamic call per sample, not one per signal).
    fn write_sample(&self, which: &[usize], out: &mut [f64]) -> Result<(), SimError> {
        write_sample(self.model(), self, which, out)
    }
    /// Warnings about the run so far (a damper capped by the time step, a relief too small
    /// for the load); the run loop adds them to the case's warnings.
    fn run_warnings(&self) -> Vec<Warning> {
        Vec::new()
    }
}

/// Energy flows of a run since the ledger started \[J\], summed step by step. Divided by the
/// ledger's duration they are the mean powers of the power balance ([`PowerBalance`]).
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize)]
pub struct EnergyLedger {
    /// Duration \[s\].
    pub duration_s: f64,
    /// Air-gap power of the motor `M w0` (what the supply gives the rotor).
    pub input_j: f64,
    /// Power taken by the load `T_load omega`.
    pub output_j: f64,
    /// Rotor slip loss `M (w0 - omega)`.
    pub motor_j: f64,
    /// Shafts' Rayleigh damping `omega^T C omega`.
    pub shaft_j: f64,
    /// Teeth's damping `c u'^2`.
    pub tooth_j: f64,
    /// Lankarani-Nikravesh impact damping.
    pub contact_j: f64,
    /// Mesh dampers.
    pub mesh_j: f64,
    /// Flank friction `mu F |v_slide|`.
    pub friction_j: f64,
}

/// Mean powers over a window \[W\]: what goes in, what comes out, the rate of change of the
/// stored energy, what each dissipation takes, and the residual the model creates (positive)
/// or loses unaccounted (negative): `input - output - kinetic_rate - sum(dissipated)`.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct PowerBalance {
    /// Motor air-gap power.
    pub input_w: f64,
    /// Power into the load.
    pub output_w: f64,
    /// Rate of change of the mechanical energy (kinetic, elastic, contact).
    pub kinetic_rate_w: f64,
    /// Dissipation by kind.
    pub dissipated_w: Dissipation,
    /// Unaccounted power.
    pub residual_w: f64,
}

/// Dissipated powers by kind \[W\].
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Dissipation {
    /// Lankarani-Nikravesh impact damping.
    pub contact: f64,
    /// Mesh dampers.
    pub mesh: f64,
    /// Teeth's damping.
    pub tooth: f64,
    /// Shafts' Rayleigh damping.
    pub shaft: f64,
    /// Flank friction.
    pub friction: f64,
    /// Rotor slip loss of the motor.
    pub motor: f64,
}

impl PowerBalance {
    /// The balance of `ledger`, given the mechanical energy at its start and end \[J\].
    pub fn new(ledger: &EnergyLedger, energy_start_j: f64, energy_end_j: f64) -> Self {
        let t = ledger.duration_s.max(f64::MIN_POSITIVE);
        let d = Dissipation {
            contact: ledger.contact_j / t,
            mesh: ledger.mesh_j / t,
            tooth: ledger.tooth_j / t,
            shaft: ledger.shaft_j / t,
            friction: ledger.friction_j / t,
            motor: ledger.motor_j / t,
        };
        let (input_w, output_w) = (ledger.input_j / t, ledger.output_j / t);
        let kinetic_rate_w = (energy_end_j - energy_start_j) / t;
        let lost = d.contact + d.mesh + d.tooth + d.shaft + d.friction + d.motor;
        PowerBalance {
            input_w,
            output_w,
            kinetic_rate_w,
            dissipated_w: d,
            residual_w: input_w - output_w - kinetic_rate_w - lost,
        }
    }

    /// Efficiency of the mechanical drive: power into the load over the motor's shaft power
    /// (air-gap power less the slip loss) \[-\].
    pub fn efficiency(&self) -> f64 {
        self.output_w / (self.input_w - self.dissipated_w.motor)
    }
}

impl<I: Integrator + ?Sized> IntegratorExt for I {}

/// Conveniences over any [`Integrator`], by gear and tooth number.
pub trait IntegratorExt: Integrator {
    /// Angle \[rad\] and angular velocity \[rad/s\] of a gear hub.
    fn gear(&self, gear: usize) -> (f64, f64) {
        let g = &self.model().gears[gear];
        self.dof(g.chain, g.dof)
    }
    /// Deflection and its rate of tooth `tooth` (0-based) of gear `gear`.
    fn tooth(&self, gear: usize, tooth: usize) -> (f64, f64) {
        self.tooth_deflection(first_tooth(self.model(), gear) + tooth)
    }
    /// Total mechanical energy \[J\] ([`energy_j`]).
    fn energy_j(&self) -> f64 {
        energy_j(self.model(), self)
    }
}

/// Steps between full state checks: divergence is reported within 1 ms of simulated time at
/// the paper's dt, at a cost far below one step's.
pub const CHECK_EVERY_STEPS: u64 = 100;

/// Work counters of an integrator, pinned by the snapshot tests.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize)]
pub struct SolverStats {
    /// Time steps taken.
    pub steps: u64,
    /// Sub-steps taken (equal to `steps` when no step was sub-cycled).
    pub substeps: u64,
    /// Flank contacts evaluated (one per flank in contact per evaluation).
    pub contact_evaluations: u64,
    /// Deepest sub-cycling level used (a step cut into 2^level sub-steps).
    pub max_level: u32,
}

/// Counters of a finished run.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct RunStats {
    /// Time steps taken.
    pub steps: u64,
    /// Output samples delivered.
    pub samples: usize,
    /// Wall time of the time loop \[s\].
    pub wall_s: f64,
    /// Steps per wall-clock second.
    pub steps_per_s: f64,
    /// The integrator's own counters.
    pub solver: SolverStats,
    /// Power balance over the steady-state window, when the integrator keeps a ledger.
    pub power: Option<PowerBalance>,
    /// Warnings about the run (see [`Integrator::run_warnings`]).
    pub warnings: Vec<Warning>,
}

/// Builds the model's configured integrator.
pub fn integrator(model: &Model) -> Box<dyn Integrator + '_> {
    match model.config.sim.integrator {
        IntegratorKind::ExactSplit => Box::new(exact::ExactSplit::new(model)),
        IntegratorKind::Rk4 => Box::new(rk4::Rk4::new(model)),
    }
}

/// The configured integrator's warnings about the model's time step (each integrator knows
/// its own stability limits).
pub fn dt_warnings(model: &Model) -> Vec<Warning> {
    match model.config.sim.integrator {
        IntegratorKind::ExactSplit => exact::dt_warnings(model),
        IntegratorKind::Rk4 => rk4::dt_warnings(model),
    }
}

/// Index of the first tooth of `gear` in the global tooth numbering.
pub fn first_tooth(model: &Model, gear: usize) -> usize {
    model.gears[..gear].iter().map(|g| g.teeth()).sum()
}

/// Net contact force on global tooth `tooth` \[N\], along its gear's line of action.
pub fn tooth_contact_force<V: StateView + ?Sized>(model: &Model, view: &V, tooth: usize) -> f64 {
    let mut f = 0.0;
    for m in 0..model.meshes.len() {
        for c in view.contacts(m) {
            if c.a == tooth {
                f -= c.sign * c.force;
            }
            if c.b == tooth {
                f += c.sign * c.force;
            }
        }
    }
    f
}

/// One value of a signal from the state.
fn signal_value<V: StateView + ?Sized>(model: &Model, view: &V, source: Source) -> f64 {
    let gear_dof = |g: usize| view.dof(model.gears[g].chain, model.gears[g].dof);
    match source {
        Source::MotorTorque => view.motor_torque_n_m(),
        Source::MotorOmega => {
            let c = model.motor.chain;
            view.dof(c, model.chains[c].motor_dof.expect("motor chain has the motor DOF")).1
        }
        Source::GearAngle(g) => gear_dof(g).0,
        Source::GearOmega(g) => gear_dof(g).1,
        Source::GearAlpha(g) => view.gear_alpha(g),
        Source::RotorOmega(r) => view.dof(model.rotors[r].chain, model.rotors[r].dof).1,
        Source::MeshForce(m) => contact::normal_load(view.contacts(m)),
        Source::MeshTe(m) => {
            let mesh = &model.meshes[m];
            let (a, b) = (&model.gears[mesh.driving], &model.gears[mesh.driven]);
            a.base_radius_m * gear_dof(mesh.driving).0 - b.base_radius_m * gear_dof(mesh.driven).0
        }
        // The run loop owns the housing's state and overwrites these.
        Source::HousingAccel(_) => 0.0,
        Source::Tacho { gear, pulses } => {
            let phase =
                (gear_dof(gear).0 * f64::from(pulses) / std::f64::consts::TAU).rem_euclid(1.0);
            if phase < 0.5 { TACHO_HIGH_V } else { 0.0 }
        }
        Source::Encoder(e) => {
            let enc = &model.encoders[e];
            enc.read(gear_dof(enc.gear).0)
        }
        Source::EncoderTe(k) => {
            let te = &model.encoder_tes[k];
            let (a, b) = (&model.encoders[te.a], &model.encoders[te.b]);
            te.radius_m * (te.ratio * a.read(gear_dof(a.gear).0) - b.read(gear_dof(b.gear).0))
        }
        Source::ToothDeflection { gear, tooth } => {
            let t = first_tooth(model, gear) + tooth;
            view.sampled_tooth(t).map_or_else(|| view.tooth_deflection(t).0, |s| s.0)
        }
        Source::ToothAccel { gear, tooth } => {
            let t = first_tooth(model, gear) + tooth;
            view.sampled_tooth(t).map_or_else(
                || {
                    let g = &model.gears[gear];
                    let (u, ud) = view.tooth_deflection(t);
                    (tooth_contact_force(model, view, t)
                        - g.tooth_stiffness_n_m[tooth] * u
                        - g.tooth_damping_n_s_m * ud)
                        / g.tooth_mass_kg
                },
                |s| s.1,
            )
        }
    }
}

/// High level of a tachometer pulse \[V\] (TTL).
pub const TACHO_HIGH_V: f64 = 5.0;

/// Writes the current values of the signals `which` (indices into [`Model::signals`]) into
/// `out`, in that order; fails (as a divergence naming the signal) when a value is not finite.
pub fn write_sample<V: StateView + ?Sized>(
    model: &Model,
    view: &V,
    which: &[usize],
    out: &mut [f64],
) -> Result<(), SimError> {
    for (o, &i) in out.iter_mut().zip(which) {
        *o = signal_value(model, view, model.signals[i].source);
    }
    match out.iter().position(|v| !v.is_finite()) {
        Some(k) => Err(SimError::Diverged {
            time_s: view.time_s(),
            step: (view.time_s() / model.dt_s()).round() as u64,
            location: model.signals[which[k]].name.clone(),
            detail: format!("value {}", out[k]),
        }),
        None => Ok(()),
    }
}

/// What a run records besides advancing the state: which signals it samples and whether it
/// keeps the power ledger. Neither changes the trajectory (the ledger and the samples only
/// read the state), so a run that records less gives the same values, to the bit, for what it
/// does record. A diverging run is stopped by the first non-finite value among the signals it
/// samples (or by the state check every [`CHECK_EVERY_STEPS`] steps), so with fewer signals
/// its divergence may be reported a few steps later, under another name.
#[derive(Debug, Clone, PartialEq)]
pub struct Recording {
    /// Indices into [`Model::signals`] of the signals sampled, in model order.
    pub signals: Vec<usize>,
    /// Whether the power ledger runs over the steady window ([`RunStats::power`]); it costs
    /// about 8 % of a steady step.
    pub power_balance: bool,
}

impl Recording {
    /// Every signal and the power balance.
    pub fn everything(model: &Model) -> Self {
        Self { signals: (0..model.signals.len()).collect(), power_balance: true }
    }
}

/// Total mechanical energy \[J\]: chain kinetic and shaft strain energy, tooth bodies' kinetic
/// and spring energy, and the contact potential `K delta^(n+1) / (n+1)` of every flank in
/// contact.
pub fn energy_j<V: StateView + ?Sized>(model: &Model, view: &V) -> f64 {
    let mut e = 0.0;
    for (c, ch) in model.chains.iter().enumerate() {
        let n = ch.dofs();
        let state: Vec<(f64, f64)> = (0..n).map(|i| view.dof(c, i)).collect();
        for i in 0..n {
            for j in 0..n {
                e += 0.5 * state[i].1 * ch.mass[(i, j)] * state[j].1
                    + 0.5 * state[i].0 * ch.stiffness[(i, j)] * state[j].0;
            }
        }
    }
    let mut t = 0;
    for g in &model.gears {
        let (_, omega) = view.dof(g.chain, g.dof);
        for &k in &g.tooth_stiffness_n_m {
            let (u, ud) = view.tooth_deflection(t);
            let v = g.base_radius_m * omega + ud;
            e += 0.5 * g.tooth_mass_kg * v * v + 0.5 * k * u * u;
            t += 1;
        }
    }
    for (m, mesh) in model.meshes.iter().enumerate() {
        e += view
            .contacts(m)
            .iter()
            .map(|c| contact::flank_potential(mesh, c.delta, c.pit))
            .sum::<f64>();
    }
    e
}

/// Simulates `model` from t = 0 to `t_end_s`, delivering every output sample to `observer`;
/// a loaded start is settled first ([`settle`]).
pub fn simulate(model: &Model, observer: &mut dyn Observer) -> Result<RunStats, SimError> {
    simulate_recording(model, observer, &Recording::everything(model))
}

/// [`simulate`], recording only what `recording` asks for.
pub fn simulate_recording(
    model: &Model,
    observer: &mut dyn Observer,
    recording: &Recording,
) -> Result<RunStats, SimError> {
    let settled = settle::settled(model);
    let mut integ = integrator(settled.as_ref().unwrap_or(model));
    run_recording(integ.as_mut(), observer, recording)
}

/// The housing driven by an integrator's contacts at every step boundary (one-way coupling:
/// it reads the state, never changes it), and the signal columns it fills.
struct HousingProbe {
    housing: crate::housing::Housing,
    run: crate::housing::HousingRun,
    meshes: Vec<(usize, usize)>,
    along: Vec<f64>,
    across: Vec<f64>,
    /// `(column in the sample row, sensor)` of every sampled housing signal.
    columns: Vec<(usize, usize)>,
}

impl HousingProbe {
    /// The probe of the sampled signals `which`; `None` when none of them is the housing's.
    fn new(model: &Model, housing: &crate::housing::Housing, which: &[usize]) -> Option<Self> {
        let columns: Vec<(usize, usize)> = which
            .iter()
            .enumerate()
            .filter_map(|(k, &i)| match model.signals[i].source {
                Source::HousingAccel(sensor) => Some((k, sensor)),
                _ => None,
            })
            .collect();
        // One-way coupled: a run that samples no housing signal need not drive it.
        (!columns.is_empty()).then(|| Self {
            housing: housing.clone(),
            run: crate::housing::HousingRun::new(housing, model.dt_s()),
            meshes: model.meshes.iter().map(|m| (m.driving, m.driven)).collect(),
            along: vec![0.0; model.gears.len()],
            across: vec![0.0; model.gears.len()],
            columns,
        })
    }

    fn push(&mut self, view: &dyn Integrator) {
        crate::housing::bearing_forces(
            &self.meshes,
            |m| contact::normal_load(view.contacts(m)),
            |m| view.contacts(m).iter().map(|c| c.friction_n).sum(),
            &mut self.along,
            &mut self.across,
        );
        self.run.push(&self.housing, &self.along, &self.across);
    }

    fn write(&self, row: &mut [f64]) {
        for &(i, k) in &self.columns {
            row[i] = self.run.accel(&self.housing, k);
        }
    }
}

/// The run loop over a given integrator (which may have been given initial conditions),
/// recording every signal and the power balance.
pub fn run(integ: &mut dyn Integrator, observer: &mut dyn Observer) -> Result<RunStats, SimError> {
    let recording = Recording::everything(integ.model());
    run_recording(integ, observer, &recording)
}

/// [`run`], recording only what `recording` asks for: the observer gets the signals
/// `recording.signals`, in that order.
pub fn run_recording(
    integ: &mut dyn Integrator,
    observer: &mut dyn Observer,
    recording: &Recording,
) -> Result<RunStats, SimError> {
    let model = integ.model();
    let samples = model.samples();
    let decimation = model.decimation;
    let which = &recording.signals;
    let specs: Vec<SignalSpec> = which.iter().map(|&i| model.signals[i].clone()).collect();
    observer.start(&specs, samples);
    let mut row = vec![0.0; which.len()];
    let mut housing = model.housing.as_ref().and_then(|h| HousingProbe::new(model, h, which));
    let started = std::time::Instant::now();
    integ.write_sample(which, &mut row)?;
    if let Some(h) = &mut housing {
        h.push(integ);
        h.write(&mut row);
    }
    observer.sample(integ.time_s(), &row);
    let mut steps = 0u64;
    let mut next_check = CHECK_EVERY_STEPS;
    let mut stall = stall::StallWatch::new();
    // The ledger starts at the first step at or after the steady-state start.
    let ledger_step = (model.config.sim.steady_start_s / model.dt_s()).round() as u64;
    let mut energy_start = None;
    if !recording.power_balance {
        integ.forgo_ledger();
    }
    for _ in 1..samples {
        for _ in 0..decimation {
            if recording.power_balance && steps == ledger_step && integ.start_ledger() {
                energy_start = Some(integ.energy_j());
            }
            integ.step()?;
            if let Some(h) = &mut housing {
                h.push(integ);
            }
            steps += 1;
        }
        if steps >= next_check {
            integ.check_state()?;
            stall.check(integ.model(), &*integ)?;
            next_check = steps + CHECK_EVERY_STEPS;
        }
        integ.write_sample(which, &mut row)?;
        if let Some(h) = &housing {
            h.write(&mut row);
        }
        observer.sample(integ.time_s(), &row);
        if observer.cancelled() {
            return Err(SimError::Cancelled { time_s: integ.time_s() });
        }
    }
    let wall_s = started.elapsed().as_secs_f64();
    let power = energy_start
        .zip(integ.ledger())
        .map(|(e0, ledger)| PowerBalance::new(&ledger, e0, integ.energy_j()));
    Ok(RunStats {
        steps,
        samples,
        wall_s,
        steps_per_s: steps as f64 / wall_s.max(1e-12),
        solver: integ.stats(),
        power,
        warnings: integ.run_warnings(),
    })
}
