//! The resolved model: a validated [`ModelConfig`] turned into numbers the solver uses
//! directly (DOF numbering, assembled shaft matrices, per-tooth stiffness, mesh constants,
//! the signal list).
//!
//! Topology is data: nodes are the motor and the gears; shafts join nodes into *rotor chains*
//! (connected components, each a linear FE system, [`topology`]); meshes couple teeth of two
//! gears through contact only ([`meshes`]); a unit's manufacturing scatter is drawn per gear
//! and laid along each mesh ([`scatter`]). Validation errors name the field as a dotted path,
//! the value and what is allowed; legal-but-suspicious input produces [`Warning`]s. Warnings
//! about the time step belong to the integrators ([`crate::solver::dt_warnings`]).

pub(crate) mod check;
pub mod faults;
pub mod gears;
pub mod involute;
pub mod meshes;
pub mod operating;
pub mod scatter;
pub mod signal_list;
pub mod statics;
pub mod topology;

use check::{finite_below, finite_in, non_negative, positive};
pub use faults::defect_size_from_ratios;
pub use gears::{Gear, sound_tooth_stiffness};
pub use involute::PathOfContact;
use involute::base_pitch_m;
pub use meshes::{Mesh, MeshDamping, Relief, derived_hertz_k};
pub use signal_list::{SignalSpec, Source, mesh_name};
pub use topology::{Chain, MOTOR_NODE};

use crate::config::*;

use crate::error::ConfigError;

/// A legal but suspicious setting.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Warning {
    /// Stable name of the kind of warning (`base-pitch-mismatch`), by which a user silences
    /// it ([`WARNING_CODES`] lists them all).
    pub code: &'static str,
    /// Dotted path of the field concerned.
    pub field: String,
    /// What is suspicious and what it means.
    pub message: String,
}

impl std::fmt::Display for Warning {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "warning [{}]: `{}`: {}", self.code, self.field, self.message)
    }
}

/// Every warning code, with what it means.
pub const WARNING_CODES: &[(&str, &str)] = &[
    (
        "base-pitch-mismatch",
        "the meshing gears' base pitches differ (their radii do not fit their teeth counts)",
    ),
    (
        "driven-defect-drift",
        "a defect sits on a driven gear of a mesh whose base pitches differ: it does not recur at its own gear's rotation",
    ),
    ("dt-contact", "the time step is too coarse for the stiffest tooth contact"),
    (
        "damper-capped",
        "a contact damper was capped at the dead-beat value the time step can resolve",
    ),
    (
        "hard-engagement",
        "pairs entered the contact zone already loaded: the tip relief is too small for the load",
    ),
    ("dt-rk4", "the rk4 integrator will be unstable at this time step"),
];

/// The motor's eq. (1) constants.
#[derive(Debug, Clone, Copy)]
pub struct Motor {
    /// Chain holding the motor DOF.
    pub chain: usize,
    /// The steady torque-slip characteristic.
    pub law: MotorLaw,
    /// Breakdown torque M_v \[N m\].
    pub breakdown_torque_n_m: f64,
    /// Critical slip S_v \[-\].
    pub critical_slip: f64,
    /// `c_v = 2 M_v / (w0 S_v)` \[N m s/rad\].
    pub c_v: f64,
    /// `d_v = 1 / (w_e S_v)` \[s\].
    pub d_v: f64,
    /// Idle speed w0 \[rad/s\].
    pub w0_rad_s: f64,
    /// Whether the torque acts at all.
    pub enabled: bool,
}

impl Motor {
    /// The steady torque `M_s` at motor speed `omega_rad_s` \[N m\]: what the lag
    /// `M + d_v dM/dt = M_s` relaxes to.
    pub fn steady_torque_n_m(&self, omega_rad_s: f64) -> f64 {
        self.steady_torque_at(omega_rad_s, 1.0)
    }

    /// The slope `dM_s/domega` of the steady characteristic at `omega_rad_s` \[N m s/rad\]
    /// (negative on the stable branch: a damper), by a central difference over 1e-6 of the
    /// idle speed.
    pub fn characteristic_slope(&self, omega_rad_s: f64) -> f64 {
        let h = 1e-6 * self.w0_rad_s;
        (self.steady_torque_n_m(omega_rad_s + h) - self.steady_torque_n_m(omega_rad_s - h))
            / (2.0 * h)
    }

    /// [`Self::steady_torque_n_m`] with the supply (and the synchronous speed) at `scale`
    /// times their configured values: a drive's supply ramp (`model::operating`).
    pub fn steady_torque_at(&self, omega_rad_s: f64, scale: f64) -> f64 {
        let w0 = self.w0_rad_s * scale;
        match self.law {
            MotorLaw::Linear => self.c_v * (w0 - omega_rad_s),
            MotorLaw::Kloss => {
                let s = (w0 - omega_rad_s) / w0;
                let sk = self.critical_slip;
                // 2 M_v / (s / s_k + s_k / s), written to be exact (0) at s = 0.
                2.0 * self.breakdown_torque_n_m * s * sk / (s * s + sk * sk)
            }
        }
    }
}

impl Motor {
    /// The steady motor speed at which the characteristic gives `torque_n_m` \[rad/s\]: on
    /// the stable branch of the Kloss curve (slip below S_v), or the linear law's. A torque
    /// beyond the breakdown torque has no operating point: standstill, and the run stalls.
    pub fn operating_speed_rad_s(&self, torque_n_m: f64) -> f64 {
        let slip = match self.law {
            MotorLaw::Linear => torque_n_m / (self.c_v * self.w0_rad_s),
            MotorLaw::Kloss if torque_n_m == 0.0 => 0.0,
            MotorLaw::Kloss => {
                let (mv, t) = (self.breakdown_torque_n_m, torque_n_m.abs());
                if t > mv {
                    return 0.0;
                }
                // T (s^2 + s_k^2) = 2 M_v s s_k, the root below s_k.
                (self.critical_slip * (mv - (mv * mv - t * t).sqrt()) / t).copysign(torque_n_m)
            }
        };
        self.w0_rad_s * (1.0 - slip)
    }
}

/// A rotor without teeth (a brake): its place in the chains.
#[derive(Debug, Clone)]
pub struct Rotor {
    /// Name (signal prefix).
    pub name: String,
    /// Chain index.
    pub chain: usize,
    /// DOF within the chain.
    pub dof: usize,
}

/// A validated model, ready to simulate.
#[derive(Debug, Clone)]
pub struct Model {
    /// The configuration it was built from (validated).
    pub config: ModelConfig,
    /// Rotor chains.
    pub chains: Vec<Chain>,
    /// Gears, in configuration order.
    pub gears: Vec<Gear>,
    /// Rotors without teeth, in configuration order.
    pub rotors: Vec<Rotor>,
    /// Meshes, in configuration order.
    pub meshes: Vec<Mesh>,
    /// Motor constants.
    pub motor: Motor,
    /// The watched tooth `(gear, tooth)` behind the `defect_tooth_*` signals: the first defect,
    /// or tooth 1 of the first gear when there is none.
    pub watched_tooth: (usize, usize),
    /// Integration steps in the run.
    pub steps: u64,
    /// Steps between output samples.
    pub decimation: u64,
    /// Output signals, in output order.
    pub signals: Vec<SignalSpec>,
    /// The housing and its accelerometers, if configured.
    pub housing: Option<crate::housing::Housing>,
    /// Tachometers `(gear, pulses per revolution)`.
    pub tachos: Vec<(usize, u32)>,
    /// Rotary encoders, in configuration order.
    pub encoders: Vec<Encoder>,
    /// The transmission errors measured by consecutive encoders.
    pub encoder_tes: Vec<EncoderTe>,
    /// Each chain's nominal speed per unit motor speed (base-radius ratios across the
    /// meshes); `None` for a chain no mesh path reaches from the motor.
    pub chain_speed_ratio: Vec<Option<f64>>,
    /// What varies in time: the supply's ramp, the random load.
    pub operating: operating::Operating,
}

impl Model {
    /// Validates `config` and resolves it into a model, with warnings for suspicious values.
    /// The integrator's own warnings about the time step come from
    /// [`crate::solver::dt_warnings`].
    pub fn new(config: &ModelConfig) -> Result<(Self, Vec<Warning>), ConfigError> {
        BUILDS.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        let mut warnings = Vec::new();
        check_motor(&config.motor)?;
        gears::check_gears(config)?;
        let mut topo = topology::Topology::build(config)?;
        let defects = faults::resolve(config, &topo)?;
        let (gears, watched_tooth) = gears::build_gears(config, &topo, &defects)?;
        let meshes = meshes::build_meshes(config, &topo, &defects, &gears, &mut warnings)?;
        check_tooth_resolution(&config.sim, &gears, &meshes)?;
        let load_node = check_load(config, &topo)?;
        topo.chains[topo.node_chain[load_node]].load_dof = Some(topo.node_dof[load_node]);
        let motor = motor_and_initial_speeds(config, &mut topo, &gears, &meshes, load_node)?;
        let (steps, decimation) = check_sim(&config.sim)?;
        let operating = operating::Operating::new(&config.motor, &config.load, &config.sim)?;
        let rotors: Vec<Rotor> = config
            .rotors
            .iter()
            .enumerate()
            .map(|(i, r)| {
                let node = 1 + config.gears.len() + i;
                Rotor {
                    name: r.name.clone(),
                    chain: topo.node_chain[node],
                    dof: topo.node_dof[node],
                }
            })
            .collect();
        drifting_defects(config, &topo, &meshes, &mut warnings);
        let housing = match &config.housing {
            Some(h) => Some(crate::housing::Housing::new(h, gears.len())?),
            None => None,
        };
        let tachos = check_tachos(config, &topo)?;
        let chain_speed_ratio = speed_ratios(topo.chains.len(), &gears, &meshes, motor.chain);
        let encoders = check_encoders(config, &topo)?;
        let encoder_tes = encoder_tes(config, &encoders, &gears, &chain_speed_ratio)?;
        let signals = signal_list::signal_list(&signal_list::Parts {
            gears: &gears,
            rotors: &rotors,
            meshes: &meshes,
            watched: watched_tooth,
            housing: housing.as_ref(),
            tachos: &tachos,
            encoders: &encoders,
            encoder_tes: &encoder_tes,
        });
        let model = Model {
            config: config.clone(),
            chains: topo.chains,
            gears,
            rotors,
            meshes,
            motor,
            watched_tooth,
            steps,
            decimation,
            signals,
            housing,
            tachos,
            encoders,
            encoder_tes,
            chain_speed_ratio,
            operating,
        };
        Ok((model, warnings))
    }

    /// The chain that carries the load, if any.
    pub fn load_chain(&self) -> Option<usize> {
        self.chains.iter().position(|c| c.load_dof.is_some())
    }

    /// The load's speed over the motor's \[-\]: what the load torque is multiplied by at the
    /// motor. `None` without a load or a kinematic path to the motor.
    pub fn load_speed_ratio(&self) -> Option<f64> {
        self.load_chain().and_then(|c| self.chain_speed_ratio[c])
    }

    /// Time step \[s\].
    pub fn dt_s(&self) -> f64 {
        self.config.sim.dt_s
    }

    /// The load torque at `t_s` \[N m\]: the mean, the sine (none without an amplitude, so no
    /// `sin` is evaluated for it) and the random load.
    pub fn load_torque_n_m(&self, t_s: f64) -> f64 {
        let load = &self.config.load;
        let sine = if load.amplitude_n_m != 0.0 {
            load.amplitude_n_m * (2.0 * std::f64::consts::PI * load.frequency_hz * t_s).sin()
        } else {
            0.0
        };
        load.torque_n_m + sine + self.operating.random_load_n_m(t_s)
    }

    /// Output sample interval \[s\].
    pub fn sample_interval_s(&self) -> f64 {
        self.dt_s() * self.decimation as f64
    }

    /// Number of output samples (including t = 0).
    pub fn samples(&self) -> usize {
        (self.steps / self.decimation) as usize + 1
    }

    /// Index of a signal by name.
    pub fn signal_index(&self, name: &str) -> Option<usize> {
        self.signals.iter().position(|s| s.name == name)
    }

    /// Total number of teeth.
    pub fn teeth(&self) -> usize {
        self.gears.iter().map(Gear::teeth).sum()
    }
}

/// Warns for every defect on a driven gear of a mesh whose base pitches differ: the pair
/// counter follows the driving gear, so such a defect recurs at the driving gear's tooth
/// frequency over the driven gear's teeth, not at its own gear's rotation.
fn drifting_defects(
    cfg: &ModelConfig,
    topo: &topology::Topology,
    meshes: &[Mesh],
    warnings: &mut Vec<Warning>,
) {
    for (i, d) in cfg.defects.iter().enumerate() {
        let Ok(g) = topo.gear("", &d.gear) else { continue };
        for (mi, m) in meshes.iter().enumerate().filter(|(_, m)| m.driven == g && m.path.is_none())
        {
            warnings.push(Warning {
                code: "driven-defect-drift",
                field: format!("defects.{i}.gear"),
                message: format!(
                    "`{}` is driven by mesh {} whose base pitches differ, so its defect recurs at {:.4} x its own rotation, not once per revolution: a TSA on `{}` will not see it. Make the base radii proportional to the teeth counts (e.g. the `rig` preset)",
                    d.gear,
                    mi + 1,
                    base_pitch_m(cfg.gears[g].base_radius_m, cfg.gears[g].teeth)
                        / m.base_pitch_m,
                    d.gear
                ),
            });
        }
    }
}

fn check_motor(m: &MotorConfig) -> Result<(), ConfigError> {
    positive("motor.inertia_kg_m2", m.inertia_kg_m2)?;
    positive("motor.synchronous_omega_rad_s", m.synchronous_omega_rad_s)?;
    positive("motor.breakdown_torque_n_m", m.breakdown_torque_n_m)?;
    finite_in("motor.critical_slip", m.critical_slip, 0.0, 1.0, true, "must be in (0, 1)")?;
    if m.critical_slip >= 1.0 {
        return Err(ConfigError::range(
            "motor.critical_slip",
            m.critical_slip,
            "must be in (0, 1)",
        ));
    }
    positive("motor.supply_omega_rad_s", m.supply_omega_rad_s)?;
    non_negative("motor.initial_omega_rad_s", m.initial_omega_rad_s)
}

/// Checks the load table; returns the node it acts on (default: the last node).
fn check_load(cfg: &ModelConfig, topo: &topology::Topology) -> Result<usize, ConfigError> {
    let l = &cfg.load;
    let node =
        if l.node.is_empty() { topo.names.len() - 1 } else { topo.node("load.node", &l.node)? };
    finite_in(
        "load.torque_n_m",
        l.torque_n_m,
        f64::MIN,
        f64::MAX,
        false,
        "must be a finite number",
    )?;
    non_negative("load.amplitude_n_m", l.amplitude_n_m)?;
    non_negative("load.frequency_hz", l.frequency_hz)?;
    if l.amplitude_n_m > 0.0 && l.frequency_hz <= 0.0 {
        return Err(ConfigError::range(
            "load.frequency_hz",
            l.frequency_hz,
            "must be > 0 when amplitude_n_m > 0",
        ));
    }
    Ok(node)
}

/// The motor's constants, and every chain's initial speed: the configured motor speed or the
/// operating point of the mean load, carried across the meshes by base-radius ratios.
fn motor_and_initial_speeds(
    config: &ModelConfig,
    topo: &mut topology::Topology,
    gears: &[Gear],
    meshes: &[Mesh],
    load_node: usize,
) -> Result<Motor, ConfigError> {
    let m = &config.motor;
    let motor_chain = topo.node_chain[0];
    let ratios = speed_ratios(topo.chains.len(), gears, meshes, motor_chain);
    let motor = Motor {
        chain: motor_chain,
        law: m.law,
        breakdown_torque_n_m: m.breakdown_torque_n_m,
        critical_slip: m.critical_slip,
        c_v: 2.0 * m.breakdown_torque_n_m / (m.synchronous_omega_rad_s * m.critical_slip),
        d_v: 1.0 / (m.supply_omega_rad_s * m.critical_slip),
        w0_rad_s: m.synchronous_omega_rad_s,
        enabled: m.enabled,
    };
    let omega0 = if m.start_at_operating_point {
        if m.initial_omega_rad_s != 0.0 {
            return Err(ConfigError::range(
                "motor.initial_omega_rad_s",
                m.initial_omega_rad_s,
                "must be 0 (absent) when start_at_operating_point = true: the operating point sets it",
            ));
        }
        let load_chain = Some(topo.node_chain[load_node]);
        let op =
            statics::operating_point(config.load.torque_n_m, load_chain, &ratios, gears, meshes);
        motor.operating_speed_rad_s(op.motor_torque_n_m)
    } else {
        m.initial_omega_rad_s
    };
    for (c, r) in topo.chains.iter_mut().zip(&ratios) {
        c.initial_omega_rad_s = r.map_or(0.0, |r| r * omega0);
    }
    Ok(motor)
}

/// Each chain's speed per unit motor speed, carried across meshes by base-radius ratios;
/// `None` for chains no mesh path reaches from the motor.
fn speed_ratios(
    chains: usize,
    gears: &[Gear],
    meshes: &[Mesh],
    motor_chain: usize,
) -> Vec<Option<f64>> {
    let mut ratio: Vec<Option<f64>> = vec![None; chains];
    ratio[motor_chain] = Some(1.0);
    for _ in 0..chains {
        for ms in meshes {
            let (ga, gb) = (&gears[ms.driving], &gears[ms.driven]);
            if let (Some(w), None) = (ratio[ga.chain], ratio[gb.chain]) {
                ratio[gb.chain] = Some(w * ga.base_radius_m / gb.base_radius_m);
            }
        }
    }
    ratio
}

/// Resolves `[[tachos]]`: a gear name each, 1 to 10000 pulses per revolution, one per gear.
fn check_tachos(
    cfg: &ModelConfig,
    topo: &topology::Topology,
) -> Result<Vec<(usize, u32)>, ConfigError> {
    let mut out: Vec<(usize, u32)> = Vec::new();
    for (i, t) in cfg.tachos.iter().enumerate() {
        let g = topo.gear(&format!("tachos.{i}.gear"), &t.gear)?;
        check::count_in(&format!("tachos.{i}.pulses_per_rev"), t.pulses_per_rev, 1, 10_000)?;
        if out.iter().any(|o| o.0 == g) {
            return Err(ConfigError::BadReference {
                field: format!("tachos.{i}.gear"),
                value: t.gear.clone(),
                reason: "this gear already has a tachometer".into(),
            });
        }
        out.push((g, t.pulses_per_rev));
    }
    Ok(out)
}

/// A rotary encoder of the model (`[[encoders]]`, [`EncoderConfig`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Encoder {
    /// The gear it reads.
    pub gear: usize,
    /// Counts per revolution, `lines_per_rev x counts_per_line`.
    pub counts_per_rev: f64,
    /// Angle of the index mark from the gear's zero \[rad\].
    pub index_error_rad: f64,
}

impl Encoder {
    /// One count \[rad\].
    pub fn count_rad(&self) -> f64 {
        std::f64::consts::TAU / self.counts_per_rev
    }

    /// The angle the encoder records for the hub angle `phi_rad`: whole counts since the index.
    #[inline]
    pub fn read(&self, phi_rad: f64) -> f64 {
        ((phi_rad - self.index_error_rad) / self.count_rad()).floor() * self.count_rad()
    }
}

/// The transmission error between two encoders' gears `a` and `b`, along gear b's base circle:
/// `R_b (ratio phi_a - phi_b)` \[m\], `ratio` the nominal speed of b per unit speed of a. For a
/// meshing pair this is the mesh's `R_a phi_a - R_b phi_b` (`mesh<k>_te`), as the encoders
/// count it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EncoderTe {
    /// The earlier encoder (index into [`Model::encoders`]).
    pub a: usize,
    /// The later one.
    pub b: usize,
    /// Nominal speed of b's gear per unit speed of a's \[-\].
    pub ratio: f64,
    /// Base radius of b's gear \[m\].
    pub radius_m: f64,
}

/// Resolves `[[encoders]]`: a gear name each, one encoder per gear, line and count numbers
/// and an index error in range.
fn check_encoders(
    cfg: &ModelConfig,
    topo: &topology::Topology,
) -> Result<Vec<Encoder>, ConfigError> {
    let mut out: Vec<Encoder> = Vec::new();
    for (i, e) in cfg.encoders.iter().enumerate() {
        let f = |s: &str| format!("encoders.{i}.{s}");
        let gear = topo.gear(&f("gear"), &e.gear)?;
        check::count_in(&f("lines_per_rev"), e.lines_per_rev, 1, 1_000_000)?;
        check::count_in(&f("counts_per_line"), e.counts_per_line, 1, 65_536)?;
        let pi = std::f64::consts::PI;
        finite_in(
            &f("index_error_rad"),
            e.index_error_rad,
            -pi,
            pi,
            false,
            "must be in [-pi, pi]",
        )?;
        if out.iter().any(|o| o.gear == gear) {
            return Err(ConfigError::BadReference {
                field: f("gear"),
                value: e.gear.clone(),
                reason: "this gear already has an encoder".into(),
            });
        }
        let counts_per_rev = f64::from(e.lines_per_rev) * f64::from(e.counts_per_line);
        out.push(Encoder { gear, counts_per_rev, index_error_rad: e.index_error_rad });
    }
    Ok(out)
}

/// The transmission error of each encoder with the one before it; their gears must be linked
/// by meshes (a nominal speed ratio).
fn encoder_tes(
    cfg: &ModelConfig,
    encoders: &[Encoder],
    gears: &[Gear],
    chain_speed_ratio: &[Option<f64>],
) -> Result<Vec<EncoderTe>, ConfigError> {
    (1..encoders.len())
        .map(|b| {
            let (ga, gb) = (&gears[encoders[b - 1].gear], &gears[encoders[b].gear]);
            match (chain_speed_ratio[ga.chain], chain_speed_ratio[gb.chain]) {
                (Some(ra), Some(rb)) => {
                    Ok(EncoderTe { a: b - 1, b, ratio: rb / ra, radius_m: gb.base_radius_m })
                }
                _ => Err(ConfigError::BadReference {
                    field: format!("encoders.{b}.gear"),
                    value: cfg.encoders[b].gear.clone(),
                    reason: format!(
                        "no mesh path links it to the motor and to `{}` (encoders.{}), so their transmission error has no nominal ratio",
                        cfg.encoders[b - 1].gear,
                        b - 1
                    ),
                }),
            }
        })
        .collect()
}

/// The largest `w h` of a tooth in contact on its own bending spring (`w = sqrt(k / m)`, after
/// defects and scatter) that a (sub-)step may take. `exact-split` propagates a tooth exactly
/// but kicks it with contact impulses once a sub-step; where the tooth turns about half a cycle
/// per step (`w h` near pi) the kicks pump it (docs/model.md, "A tooth the step must resolve":
/// a `phm2009` tooth softened into 2.94-3.26 at dt = 5 us diverged, 2.82 and 3.36 held). So
/// `exact-split` cuts a step in which such a tooth is in contact until `w h` is within this
/// bound, and validation refuses a step that even the finest cut (or RK4, which does not cut)
/// would not bring within it. 2.5 keeps clear of the band and keeps the tooth's ringing below
/// 0.4 of the sub-step rate.
pub const MAX_TOOTH_OMEGA_DT: f64 = 2.5;

/// Refuses a step that does not resolve the stiffest tooth's own ringing
/// ([`MAX_TOOTH_OMEGA_DT`]); names the gear, the tooth and the largest step that would. A tooth
/// no contact can touch (missing, or broken below every mesh's path of contact) takes no
/// kicks, so its ringing, exact between steps, is left out.
fn check_tooth_resolution(
    sim: &SimConfig,
    gears: &[Gear],
    meshes: &[Mesh],
) -> Result<(), ConfigError> {
    let dt_s = sim.dt_s;
    let (limit, how) = match sim.integrator {
        IntegratorKind::ExactSplit => {
            let finest = 1u64 << (crate::solver::exact::LEVELS - 1);
            (
                MAX_TOOTH_OMEGA_DT * finest as f64,
                format!("{MAX_TOOTH_OMEGA_DT} per sub-step, {finest} sub-steps at most"),
            )
        }
        IntegratorKind::Rk4 => (MAX_TOOTH_OMEGA_DT, "RK4 does not cut steps".to_string()),
    };
    let touched = |gi: usize, tooth: usize| {
        meshes.iter().filter(|m| m.driving == gi || m.driven == gi).any(|m| {
            !m.faults.iter().any(|f| {
                f.tooth == tooth
                    && f.driving == (m.driving == gi)
                    && f.effect == faults::FlankEffect::NoContact
                    && f.sigma_lo <= 0.0
                    && f.sigma_hi >= m.contact_ratio
            })
        })
    };
    let fastest = gears
        .iter()
        .enumerate()
        .flat_map(|(gi, g)| g.tooth_omega_sq().enumerate().map(move |(i, w2)| (gi, i, w2.sqrt())))
        .filter(|&(gi, i, _)| touched(gi, i))
        .max_by(|a, b| a.2.total_cmp(&b.2));
    match fastest {
        Some((gi, i, omega)) if omega * dt_s > limit => Err(ConfigError::range(
            "sim.dt_s",
            dt_s,
            format!(
                "{} tooth {} rings at {:.0} Hz on its bending spring (sqrt(k / m) after defects and \
                 scatter): w dt = {:.3} must be at most {limit} ({how}; a tooth turning near \
                 half a cycle per sub-step is pumped by its contact), so dt_s <= {:.4e} s",
                gears[gi].name,
                i + 1,
                omega / std::f64::consts::TAU,
                omega * dt_s,
                limit / omega
            ),
        )),
        _ => Ok(()),
    }
}

/// Checks the `\[sim\]` table; returns the number of steps and the steps per output sample.
fn check_sim(s: &SimConfig) -> Result<(u64, u64), ConfigError> {
    finite_in("sim.dt_s", s.dt_s, 0.0, 1e-3, true, "must be in (0, 1e-3] s")?;
    positive("sim.t_end_s", s.t_end_s)?;
    let steps_f = (s.t_end_s / s.dt_s).round();
    if steps_f > 1e10 {
        return Err(ConfigError::range(
            "sim.t_end_s",
            s.t_end_s,
            "t_end_s / dt_s must be at most 1e10 steps",
        ));
    }
    finite_in(
        "sim.output_rate_hz",
        s.output_rate_hz,
        0.0,
        1.0 / s.dt_s * (1.0 + 1e-9),
        true,
        "must be in (0, 1/dt_s]",
    )?;
    let dec_f = 1.0 / (s.dt_s * s.output_rate_hz);
    let decimation = dec_f.round().max(1.0);
    if ((dec_f - decimation) / decimation).abs() > 1e-6 {
        return Err(ConfigError::range(
            "sim.output_rate_hz",
            s.output_rate_hz,
            format!("1 / (dt_s * output_rate_hz) = {dec_f:.6} must be a whole number of steps"),
        ));
    }
    finite_below(
        "sim.steady_start_s",
        s.steady_start_s,
        0.0,
        s.t_end_s,
        "must be in [0, t_end_s)",
    )?;
    if let Some(theta) = s.contact_theta_max
        && !(theta.is_finite() && theta > 0.0 && theta < 2.0)
    {
        return Err(ConfigError::range("sim.contact_theta_max", theta, "must be in (0, 2)"));
    }
    Ok((steps_f as u64, decimation as u64))
}

/// Calls of [`Model::new`] in this process, for tests that check that a caller builds each
/// case's model once (a relaxed counter: no cost worth measuring beside a model's assembly).
static BUILDS: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);

/// How many times [`Model::new`] has run in this process.
pub fn builds() -> u64 {
    BUILDS.load(std::sync::atomic::Ordering::Relaxed)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::presets;

    fn err_of(cfg: &ModelConfig) -> ConfigError {
        Model::new(cfg).expect_err("config must be rejected")
    }

    #[test]
    fn paper_preset_resolves() {
        let (m, warnings) = Model::new(&presets::paper()).unwrap();
        assert_eq!(m.chains.len(), 3);
        assert_eq!(m.gears.iter().map(Gear::teeth).sum::<usize>(), 100);
        // Motor + 7 interior + gear1; gear2 + 7 + gear3; gear4.
        let dofs: Vec<usize> = m.chains.iter().map(Chain::dofs).collect();
        assert_eq!(dofs, vec![9, 9, 1]);
        assert_eq!(m.steps, 500_000);
        // The paper's radii do not mesh with its teeth counts: the check must say so.
        assert!(warnings.iter().any(|w| w.message.contains("base pitches differ")), "{warnings:?}");
    }

    #[test]
    fn bad_values_name_field_value_and_range() {
        let mut c = presets::paper();
        c.defects[0].size = Some(1.5);
        let e = err_of(&c).to_string();
        assert!(e.contains("defects.0.size") && e.contains("1.5") && e.contains("[0, 1)"), "{e}");

        let mut c = presets::paper();
        c.meshes[0].gap_m = -1e-6;
        let e = err_of(&c).to_string();
        assert!(
            e.contains("meshes.0.gap_m") && e.contains("-0.000001") && e.contains(">= 0"),
            "{e}"
        );

        let mut c = presets::paper();
        c.gears[1].teeth = 0;
        let e = err_of(&c).to_string();
        assert!(e.contains("gears.1.teeth") && e.contains("= 0") && e.contains("1..=10000"), "{e}");

        for dt in [0.0, -1e-5] {
            let mut c = presets::paper();
            c.sim.dt_s = dt;
            let e = err_of(&c).to_string();
            assert!(e.contains("sim.dt_s") && e.contains("(0, 1e-3]"), "{e}");
        }
    }

    #[test]
    fn a_step_that_cannot_resolve_the_stiffest_tooth_is_refused() {
        let fastest = |c: &ModelConfig| {
            let (m, _) = Model::new(c).unwrap_or_else(|e| panic!("{e}"));
            m.gears.iter().flat_map(Gear::tooth_omega_sq).fold(0.0, f64::max).sqrt()
        };
        let at_dt = |c: &mut ModelConfig, dt: f64| {
            c.sim.dt_s = dt;
            c.sim.output_rate_hz = 1.0 / dt;
        };
        // RK4 does not cut steps: the paper's teeth (8.7 kHz) bound its dt at 2.5 / w = 45.6 us.
        let mut c = presets::paper();
        c.sim.integrator = IntegratorKind::Rk4;
        let omega = fastest(&c);
        at_dt(&mut c, 1.01 * MAX_TOOTH_OMEGA_DT / omega);
        let e = err_of(&c).to_string();
        let bound = format!("dt_s <= {:.4e} s", MAX_TOOTH_OMEGA_DT / omega);
        assert!(e.contains("sim.dt_s") && e.contains("rings at 87") && e.contains(&bound), "{e}");
        assert!(e.contains("w dt = 2.525") && e.contains("RK4 does not cut steps"), "{e}");
        at_dt(&mut c, 0.99 * MAX_TOOTH_OMEGA_DT / omega);
        assert!(Model::new(&c).is_ok());
        // exact-split cuts the step up to 32 times: `phm2009`'s 116-141 kHz teeth take its 5 us
        // (w dt up to 4.4), and a broken output tooth's stub (70 % gone, its spring ~7 times
        // stiffer, still touched low on its flank) bounds dt at 32 x 2.5 / w.
        let mut c = presets::phm2009();
        c.defects[0] = crate::config::DefectConfig {
            gear: "gear4".into(),
            kind: crate::config::DefectKind::Broken,
            broken_height_ratio: Some(0.7),
            ..c.defects[0].clone()
        };
        let omega = fastest(&c);
        assert!(omega * c.sim.dt_s > 2.0 * MAX_TOOTH_OMEGA_DT, "{omega}");
        at_dt(&mut c, 1.01 * 32.0 * MAX_TOOTH_OMEGA_DT / omega);
        let e = err_of(&c).to_string();
        assert!(
            e.contains("sim.dt_s")
                && e.contains("gear4 tooth 1")
                && e.contains("must be at most 80"),
            "{e}"
        );
        // Broken below every path of contact, the stub is never touched: however stiff its
        // spring, it takes no kicks and bounds nothing.
        c.defects[0].broken_height_ratio = Some(0.95);
        at_dt(&mut c, 5e-6);
        assert!(fastest(&c) * 5e-6 > 32.0 * MAX_TOOTH_OMEGA_DT);
    }

    #[test]
    fn contact_theta_max_is_checked_and_optional() {
        for theta in [0.0, -0.1, 2.0, 2.5, f64::NAN] {
            let mut c = presets::paper();
            c.sim.contact_theta_max = Some(theta);
            let e = err_of(&c).to_string();
            assert!(e.contains("sim.contact_theta_max") && e.contains("(0, 2)"), "{e}");
            assert!(theta.is_nan() || e.contains(&theta.to_string()), "{e}");
        }
        for theta in [0.1, 0.7, 1.99] {
            let mut c = presets::paper();
            c.sim.contact_theta_max = Some(theta);
            Model::new(&c).unwrap();
        }
        // Unset, it is not written out, so existing configs read and write as before.
        let text = presets::paper().to_toml_string();
        assert!(!text.contains("contact_theta_max"));
        let c = presets::paper().with_overrides(&["sim.contact_theta_max=0.35"]).unwrap();
        assert_eq!(c.sim.contact_theta_max, Some(0.35));
        assert_eq!(ModelConfig::from_toml_str(&c.to_toml_string()).unwrap(), c);
    }

    #[test]
    fn unknown_keys_are_rejected() {
        let mut v = serde_json::to_value(presets::paper()).unwrap();
        v["meshes"][0]["gapp_m"] = serde_json::json!(1e-5);
        let e = serde_json::from_value::<ModelConfig>(v).unwrap_err().to_string();
        assert!(e.contains("unknown field `gapp_m`"), "{e}");
        let e = presets::paper().with_overrides(&["sim.dtt=1"]).unwrap_err().to_string();
        assert!(e.contains("unknown field `dtt`"), "{e}");
        let e = presets::paper().with_overrides(&["defects.3.size=0.1"]).unwrap_err().to_string();
        assert!(e.contains("index 3 out of range"), "{e}");
    }

    #[test]
    fn overrides_and_toml_round_trip() {
        let c = presets::paper()
            .with_overrides(&["defects.0.size=0.5", "meshes.0.gap_m=2e-5"])
            .unwrap();
        assert_eq!(c.defects[0].size, Some(0.5));
        assert_eq!(c.meshes[0].gap_m, 2e-5);
        let back = ModelConfig::from_toml_str(&c.to_toml_string()).unwrap();
        assert_eq!(back, c);
    }

    #[test]
    fn annex_a_option_sets_k0_from_geometry_and_defects_scale_it() {
        let mut c = presets::paper();
        c.gears[0].tooth_stiffness = ToothStiffnessSource::AnnexA;
        let e = err_of(&c).to_string();
        assert!(e.contains("gears.0.tooth_geometry") && e.contains("annex-a"), "{e}");
        let geo = crate::annex_a::ToothGeometry::standard(4.5e-3, 20e-3);
        c.gears[0].tooth_geometry = Some(geo.clone());
        c.defects[0].size = Some(0.5);
        let (m, _) = Model::new(&c).unwrap();
        let k0 = crate::annex_a::tooth_stiffness(&geo, 30);
        assert_eq!(m.gears[0].tooth_stiffness_n_m[1], k0);
        assert_eq!(m.gears[0].tooth_stiffness_n_m[0], 0.5 * k0);
        let text = c.to_toml_string();
        assert!(
            text.contains("tooth_stiffness = \"annex-a\"")
                && text.contains("[gears.tooth_geometry]"),
            "{text}"
        );
        assert_eq!(ModelConfig::from_toml_str(&text).unwrap(), c);
    }

    #[test]
    fn eq9_defect_from_ratios() {
        assert_eq!(defect_size_from_ratios(1.0, 0.0), 0.0);
        assert!((defect_size_from_ratios(1.0, 0.5) - 0.875).abs() < 1e-15);
        assert!((defect_size_from_ratios(0.5, 0.0) - 0.5).abs() < 1e-15);
    }

    #[test]
    fn derived_hertz_stiffness_matches_hand_value() {
        // E* = 210e9 / (2 * 0.91); rho = 65.5 and 45.5 mm * tan 20; K = 4/3 E* sqrt(R*).
        let k = derived_hertz_k(210e9, 0.3, 20.0, 65.5e-3, 45.5e-3);
        let t = 20f64.to_radians().tan();
        let r = (65.5e-3 * t) * (45.5e-3 * t) / ((65.5e-3 + 45.5e-3) * t);
        assert!((k - 4.0 / 3.0 * 210e9 / 1.82 * r.sqrt()).abs() / k < 1e-12);
        assert!(k > 1.4e10 && k < 1.6e10, "{k}");
    }
}
