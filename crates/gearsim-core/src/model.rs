//! The resolved model: a validated [`ModelConfig`] turned into numbers the solver uses
//! directly (DOF numbering, assembled shaft matrices, per-tooth stiffness, mesh constants).
//!
//! Topology is data: nodes are the motor and the gears; shafts join nodes into *rotor chains*
//! (connected components, each a linear FE system); meshes couple teeth of two gears through
//! contact only. Validation errors name the field as a dotted path, the value and what is
//! allowed; legal-but-suspicious input produces [`Warning`]s.

use nalgebra::DMatrix;

use crate::config::*;
use crate::error::ConfigError;
use crate::fe;

/// Name of the motor node in shaft and load references.
pub const MOTOR_NODE: &str = "motor";

/// A legal but suspicious setting.
#[derive(Debug, Clone, PartialEq)]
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
    ("dt-contact", "the time step is too coarse for the stiffest tooth contact"),
    ("dt-rk4", "the rk4 integrator will be unstable at this time step"),
];

/// A rotor chain: the DOFs joined by shafts, with assembled matrices.
#[derive(Debug, Clone)]
pub struct Chain {
    /// Mass matrix [kg m^2]: consistent shaft mass plus lumped motor/gear inertias.
    pub mass: DMatrix<f64>,
    /// Stiffness matrix [N m/rad].
    pub stiffness: DMatrix<f64>,
    /// Damping matrix [N m s/rad] (Rayleigh, per shaft).
    pub damping: DMatrix<f64>,
    /// Gears on this chain (indices into [`Model::gears`]).
    pub gears: Vec<usize>,
    /// DOF of the motor when the motor is on this chain.
    pub motor_dof: Option<usize>,
    /// DOF the load acts on when it is on this chain.
    pub load_dof: Option<usize>,
    /// Initial angular velocity of every DOF of the chain [rad/s].
    pub initial_omega_rad_s: f64,
}

impl Chain {
    /// Number of angular DOFs.
    pub fn dofs(&self) -> usize {
        self.mass.nrows()
    }
}

/// A gear with its teeth.
#[derive(Debug, Clone)]
pub struct Gear {
    /// Name (signal prefix).
    pub name: String,
    /// Chain index and DOF in that chain.
    pub chain: usize,
    /// DOF within the chain.
    pub dof: usize,
    /// Base radius R [m].
    pub base_radius_m: f64,
    /// Tooth mass m [kg].
    pub tooth_mass_kg: f64,
    /// Tooth damping c [N s/m].
    pub tooth_damping_n_s_m: f64,
    /// Bending stiffness of each tooth after defects [N/m], tooth 0 first.
    pub tooth_stiffness_n_m: Vec<f64>,
}

impl Gear {
    /// Number of teeth.
    pub fn teeth(&self) -> usize {
        self.tooth_stiffness_n_m.len()
    }
}

/// A mesh with its contact constants.
#[derive(Debug, Clone)]
pub struct Mesh {
    /// Driving and driven gear indices.
    pub driving: usize,
    /// Driven gear index.
    pub driven: usize,
    /// Hertz stiffness K [N/m^n] (given or derived).
    pub hertz_k: f64,
    /// Exponent n.
    pub exponent: f64,
    /// Lankarani-Nikravesh factor `3 (1 - e^2) / 4`.
    pub ln_factor: f64,
    /// Floor on the approach velocity [m/s].
    pub approach_velocity_floor_m_s: f64,
    /// Contact ratio.
    pub contact_ratio: f64,
    /// Drive-flank gap [m].
    pub gap_m: f64,
    /// Coast-flank gap [m]; `None` when the coast flank is off.
    pub coast_gap_m: Option<f64>,
    /// Base pitch of the driving gear `2 pi R / z` [m]: the pair counter's unit.
    pub base_pitch_m: f64,
}

/// Name and unit of an output signal.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SignalSpec {
    /// Name (`gear1_alpha`).
    pub name: String,
    /// Unit (`rad/s^2`).
    pub unit: &'static str,
}

/// The motor's eq. (1) constants.
#[derive(Debug, Clone, Copy)]
pub struct Motor {
    /// Chain holding the motor DOF.
    pub chain: usize,
    /// `c_v = 2 M_v / (w0 S_v)` [N m s/rad].
    pub c_v: f64,
    /// `d_v = 1 / (w_e S_v)` [s].
    pub d_v: f64,
    /// Idle speed w0 [rad/s].
    pub w0_rad_s: f64,
    /// Whether the torque acts at all.
    pub enabled: bool,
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
}

fn finite_in(
    field: &str,
    v: f64,
    lo: f64,
    hi: f64,
    lo_open: bool,
    allowed: &str,
) -> Result<(), ConfigError> {
    let ok = v.is_finite() && if lo_open { v > lo } else { v >= lo } && v <= hi;
    if ok { Ok(()) } else { Err(ConfigError::range(field, v, allowed)) }
}

fn positive(field: &str, v: f64) -> Result<(), ConfigError> {
    finite_in(field, v, 0.0, f64::INFINITY, true, "must be a finite number > 0")
}

fn non_negative(field: &str, v: f64) -> Result<(), ConfigError> {
    finite_in(field, v, 0.0, f64::INFINITY, false, "must be a finite number >= 0")
}

/// Hertz stiffness of two steel cylinders touching at the pitch point, in the point-contact
/// form the exponent n = 3/2 implies: `K = 4/3 E* sqrt(R*)`, `E* = E / (2 (1 - nu^2))`,
/// `R* = rho1 rho2 / (rho1 + rho2)`, flank radii `rho = R_base tan(pressure angle)`.
pub fn derived_hertz_k(e_pa: f64, nu: f64, pressure_angle_deg: f64, r1_m: f64, r2_m: f64) -> f64 {
    let e_star = e_pa / (2.0 * (1.0 - nu * nu));
    let t = pressure_angle_deg.to_radians().tan();
    let (rho1, rho2) = (r1_m * t, r2_m * t);
    let r_star = rho1 * rho2 / (rho1 + rho2);
    4.0 / 3.0 * e_star * r_star.sqrt()
}

/// Defect size from eq. (9) read as a stiffness *loss*: the damaged tooth keeps
/// `(E_D / E) (1 - L_D / L)^3` of its stiffness, so `D = 1 - (E_D / E) (1 - L_D / L)^3`.
/// (The paper prints the kept fraction as D, which would make a sound tooth D = 1.)
pub fn defect_size_from_ratios(modulus_ratio: f64, depth_ratio: f64) -> f64 {
    1.0 - modulus_ratio * (1.0 - depth_ratio).powi(3)
}

impl Model {
    /// Validates `config` and resolves it into a model, with warnings for suspicious values.
    pub fn new(config: &ModelConfig) -> Result<(Self, Vec<Warning>), ConfigError> {
        let mut warnings = Vec::new();
        let cfg = config;
        // Motor.
        let m = &cfg.motor;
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
        non_negative("motor.initial_omega_rad_s", m.initial_omega_rad_s)?;

        // Gears.
        if cfg.gears.is_empty() {
            return Err(ConfigError::range("gears", "[]", "at least one gear is required"));
        }
        let mut names: Vec<&str> = vec![MOTOR_NODE];
        for (i, g) in cfg.gears.iter().enumerate() {
            let f = |s: &str| format!("gears.{i}.{s}");
            if g.name.is_empty() || names.contains(&g.name.as_str()) {
                return Err(ConfigError::BadReference {
                    field: f("name"),
                    value: g.name.clone(),
                    reason: "gear names must be non-empty, unique and not `motor`".into(),
                });
            }
            names.push(&g.name);
            if g.teeth == 0 || g.teeth > 10_000 {
                return Err(ConfigError::range(
                    f("teeth"),
                    g.teeth,
                    "must be a whole number in 1..=10000",
                ));
            }
            positive(&f("base_radius_m"), g.base_radius_m)?;
            positive(&f("inertia_kg_m2"), g.inertia_kg_m2)?;
            positive(&f("tooth_mass_kg"), g.tooth_mass_kg)?;
            positive(&f("tooth_stiffness_n_m"), g.tooth_stiffness_n_m)?;
            if g.tooth_stiffness == ToothStiffnessSource::AnnexA {
                match &g.tooth_geometry {
                    Some(geo) => geo.validate(&f("tooth_geometry"), g.teeth)?,
                    None => {
                        return Err(ConfigError::BadReference {
                            field: f("tooth_geometry"),
                            value: "(missing)".into(),
                            reason:
                                "tooth_stiffness = \"annex-a\" needs a [gears.tooth_geometry] table"
                                    .into(),
                        });
                    }
                }
            }
            non_negative(&f("tooth_damping_n_s_m"), g.tooth_damping_n_s_m)?;
        }
        let node_of = |field: String, name: &str| -> Result<usize, ConfigError> {
            names.iter().position(|n| *n == name).ok_or_else(|| ConfigError::BadReference {
                field,
                value: name.to_string(),
                reason: format!("no such node; nodes are {}", names.join(", ")),
            })
        };
        let gear_of = |field: String, name: &str| -> Result<usize, ConfigError> {
            match node_of(field.clone(), name)? {
                0 => Err(ConfigError::BadReference {
                    field,
                    value: name.into(),
                    reason: "must name a gear, not the motor".into(),
                }),
                n => Ok(n - 1),
            }
        };

        // Shafts: union-find over nodes, rejecting cycles.
        let n_nodes = names.len();
        let mut parent: Vec<usize> = (0..n_nodes).collect();
        fn root(p: &mut [usize], mut i: usize) -> usize {
            while p[i] != i {
                p[i] = p[p[i]];
                i = p[i];
            }
            i
        }
        let mut shaft_nodes = Vec::new();
        for (i, s) in cfg.shafts.iter().enumerate() {
            let f = |x: &str| format!("shafts.{i}.{x}");
            let a = node_of(f("from"), &s.from)?;
            let b = node_of(f("to"), &s.to)?;
            positive(&f("length_m"), s.length_m)?;
            positive(&f("diameter_m"), s.diameter_m)?;
            positive(&f("shear_modulus_pa"), s.shear_modulus_pa)?;
            positive(&f("density_kg_m3"), s.density_kg_m3)?;
            if s.elements == 0 || s.elements > 1000 {
                return Err(ConfigError::range(
                    f("elements"),
                    s.elements,
                    "must be a whole number in 1..=1000",
                ));
            }
            non_negative(&f("rayleigh_alpha"), s.rayleigh_alpha)?;
            non_negative(&f("rayleigh_beta"), s.rayleigh_beta)?;
            let (ra, rb) = (root(&mut parent, a), root(&mut parent, b));
            if ra == rb {
                return Err(ConfigError::BadReference {
                    field: f("to"),
                    value: s.to.clone(),
                    reason: format!(
                        "`{}` and `{}` are already joined by shafts: shafts must form a tree (no loops, no shaft from a node to itself)",
                        s.from, s.to
                    ),
                });
            }
            parent[ra] = rb;
            shaft_nodes.push((a, b));
        }

        // Chains: one per connected component, DOFs numbered node by node, shaft interiors after.
        let mut chain_of_root = vec![usize::MAX; n_nodes];
        let mut chain_nodes: Vec<Vec<usize>> = Vec::new();
        let mut node_chain = vec![0usize; n_nodes];
        let mut node_dof = vec![0usize; n_nodes];
        for node in 0..n_nodes {
            let r = root(&mut parent, node);
            if chain_of_root[r] == usize::MAX {
                chain_of_root[r] = chain_nodes.len();
                chain_nodes.push(Vec::new());
            }
            let c = chain_of_root[r];
            node_chain[node] = c;
            node_dof[node] = chain_nodes[c].len();
            chain_nodes[c].push(node);
        }
        let mut chain_dofs: Vec<usize> = chain_nodes.iter().map(Vec::len).collect();
        for (s, &(a, _)) in cfg.shafts.iter().zip(&shaft_nodes) {
            chain_dofs[node_chain[a]] += s.elements as usize - 1;
        }
        let mut chains: Vec<Chain> = chain_dofs
            .iter()
            .map(|&n| Chain {
                mass: DMatrix::zeros(n, n),
                stiffness: DMatrix::zeros(n, n),
                damping: DMatrix::zeros(n, n),
                gears: Vec::new(),
                motor_dof: None,
                load_dof: None,
                initial_omega_rad_s: 0.0,
            })
            .collect();
        let mut next_dof: Vec<usize> = chain_nodes.iter().map(Vec::len).collect();
        for (s, &(a, b)) in cfg.shafts.iter().zip(&shaft_nodes) {
            let c = node_chain[a];
            let n = s.elements as usize;
            let e = fe::element(
                s.length_m / n as f64,
                s.diameter_m,
                s.shear_modulus_pa,
                s.density_kg_m3,
            );
            let mut dofs = vec![node_dof[a]];
            for _ in 1..n {
                dofs.push(next_dof[c]);
                next_dof[c] += 1;
            }
            dofs.push(node_dof[b]);
            let ch = &mut chains[c];
            let mut asm = fe::ShaftAssembly {
                mass: &mut ch.mass,
                stiffness: &mut ch.stiffness,
                damping: &mut ch.damping,
            };
            for w in dofs.windows(2) {
                asm.add_element(w[0], w[1], &e, s.rayleigh_alpha, s.rayleigh_beta);
            }
        }
        let motor_chain = node_chain[0];
        chains[motor_chain].motor_dof = Some(node_dof[0]);
        chains[motor_chain].mass[(node_dof[0], node_dof[0])] += m.inertia_kg_m2;

        // Defects.
        let mut gears: Vec<Gear> = cfg
            .gears
            .iter()
            .enumerate()
            .map(|(i, g)| Gear {
                name: g.name.clone(),
                chain: node_chain[i + 1],
                dof: node_dof[i + 1],
                base_radius_m: g.base_radius_m,
                tooth_mass_kg: g.tooth_mass_kg,
                tooth_damping_n_s_m: g.tooth_damping_n_s_m,
                tooth_stiffness_n_m: vec![sound_tooth_stiffness(g); g.teeth as usize],
            })
            .collect();
        for (i, g) in cfg.gears.iter().enumerate() {
            let (c, d) = (node_chain[i + 1], node_dof[i + 1]);
            chains[c].mass[(d, d)] += g.inertia_kg_m2;
            chains[c].gears.push(i);
        }
        let mut seen = Vec::new();
        for (i, d) in cfg.defects.iter().enumerate() {
            let f = |x: &str| format!("defects.{i}.{x}");
            let g = gear_of(f("gear"), &d.gear)?;
            let z = cfg.gears[g].teeth;
            if d.tooth == 0 || d.tooth > z {
                return Err(ConfigError::range(
                    f("tooth"),
                    d.tooth,
                    format!("must be a tooth number in 1..={z} (1-based)"),
                ));
            }
            let size = match (d.size, d.modulus_ratio, d.depth_ratio) {
                (Some(s), None, None) => {
                    finite_in(
                        &f("size"),
                        s,
                        0.0,
                        1.0,
                        false,
                        "must be in [0, 1): 0 is sound, 1 would remove the tooth",
                    )?;
                    if s >= 1.0 {
                        return Err(ConfigError::range(
                            f("size"),
                            s,
                            "must be in [0, 1): 0 is sound, 1 would remove the tooth",
                        ));
                    }
                    s
                }
                (None, Some(er), Some(lr)) => {
                    finite_in(&f("modulus_ratio"), er, 0.0, 1.0, true, "must be in (0, 1]")?;
                    finite_in(&f("depth_ratio"), lr, 0.0, 1.0, false, "must be in [0, 1)")?;
                    if lr >= 1.0 {
                        return Err(ConfigError::range(f("depth_ratio"), lr, "must be in [0, 1)"));
                    }
                    defect_size_from_ratios(er, lr)
                }
                _ => {
                    return Err(ConfigError::BadReference {
                        field: f("size"),
                        value: format!("{:?}", d.size),
                        reason: "give either `size`, or both `modulus_ratio` and `depth_ratio`"
                            .into(),
                    });
                }
            };
            let t = d.tooth as usize - 1;
            if seen.contains(&(g, t)) {
                return Err(ConfigError::BadReference {
                    field: f("tooth"),
                    value: d.tooth.to_string(),
                    reason: format!("tooth {} of `{}` already has a defect", d.tooth, d.gear),
                });
            }
            seen.push((g, t));
            gears[g].tooth_stiffness_n_m[t] *= 1.0 - size;
        }
        let watched_tooth = seen.first().copied().unwrap_or((0, 0));

        // Meshes.
        let mut meshes = Vec::new();
        for (i, ms) in cfg.meshes.iter().enumerate() {
            let f = |x: &str| format!("meshes.{i}.{x}");
            let a = gear_of(f("driving"), &ms.driving)?;
            let b = gear_of(f("driven"), &ms.driven)?;
            if a == b {
                return Err(ConfigError::BadReference {
                    field: f("driven"),
                    value: ms.driven.clone(),
                    reason: "a gear cannot mesh with itself".into(),
                });
            }
            if let Some(k) = ms.hertz_k {
                positive(&f("hertz_k"), k)?;
            }
            positive(&f("youngs_modulus_pa"), ms.youngs_modulus_pa)?;
            finite_in(&f("poisson"), ms.poisson, 0.0, 0.5, false, "must be in [0, 0.5)")?;
            if ms.poisson >= 0.5 {
                return Err(ConfigError::range(f("poisson"), ms.poisson, "must be in [0, 0.5)"));
            }
            finite_in(
                &f("pressure_angle_deg"),
                ms.pressure_angle_deg,
                0.0,
                45.0,
                true,
                "must be in (0, 45] degrees",
            )?;
            finite_in(&f("exponent"), ms.exponent, 1.0, 3.0, false, "must be in [1, 3]")?;
            finite_in(&f("restitution"), ms.restitution, 0.0, 1.0, true, "must be in (0, 1]")?;
            positive(&f("approach_velocity_floor_m_s"), ms.approach_velocity_floor_m_s)?;
            let (za, zb) = (cfg.gears[a].teeth as f64, cfg.gears[b].teeth as f64);
            finite_in(&f("contact_ratio"), ms.contact_ratio, 1.0, 3.0, false, "must be in [1, 3]")?;
            if ms.contact_ratio + 1.0 > za.min(zb) {
                return Err(ConfigError::range(
                    f("contact_ratio"),
                    ms.contact_ratio,
                    format!(
                        "must be below (fewest teeth - 1) = {} so a tooth is in one pair at a time",
                        za.min(zb) - 1.0
                    ),
                ));
            }
            non_negative(&f("gap_m"), ms.gap_m)?;
            non_negative(&f("coast_gap_m"), ms.coast_gap_m)?;
            let (ra, rb) = (cfg.gears[a].base_radius_m, cfg.gears[b].base_radius_m);
            let (pa, pb) =
                (2.0 * std::f64::consts::PI * ra / za, 2.0 * std::f64::consts::PI * rb / zb);
            if ((pa - pb) / pa).abs() > 0.01 {
                warnings.push(Warning {
                    code: "base-pitch-mismatch",
                    field: format!("meshes.{i}"),
                    message: format!(
                        "base pitches differ: `{}` {:.3} mm vs `{}` {:.3} mm ({:+.1} %); real gears that mesh have equal base pitch. Pairs are counted on the driving gear's pitch.",
                        ms.driving,
                        pa * 1e3,
                        ms.driven,
                        pb * 1e3,
                        (pb - pa) / pa * 100.0
                    ),
                });
            }
            let k = ms.hertz_k.unwrap_or_else(|| {
                derived_hertz_k(ms.youngs_modulus_pa, ms.poisson, ms.pressure_angle_deg, ra, rb)
            });
            meshes.push(Mesh {
                driving: a,
                driven: b,
                hertz_k: k,
                exponent: ms.exponent,
                ln_factor: 0.75 * (1.0 - ms.restitution * ms.restitution),
                approach_velocity_floor_m_s: ms.approach_velocity_floor_m_s,
                contact_ratio: ms.contact_ratio,
                gap_m: ms.gap_m,
                coast_gap_m: ms.coast_flank.then_some(ms.coast_gap_m),
                base_pitch_m: pa,
            });
        }

        // Load.
        let l = &cfg.load;
        let load_node =
            if l.node.is_empty() { n_nodes - 1 } else { node_of("load.node".into(), &l.node)? };
        if !l.torque_n_m.is_finite() {
            return Err(ConfigError::range(
                "load.torque_n_m",
                l.torque_n_m,
                "must be a finite number",
            ));
        }
        non_negative("load.amplitude_n_m", l.amplitude_n_m)?;
        non_negative("load.frequency_hz", l.frequency_hz)?;
        if l.amplitude_n_m > 0.0 && l.frequency_hz <= 0.0 {
            return Err(ConfigError::range(
                "load.frequency_hz",
                l.frequency_hz,
                "must be > 0 when amplitude_n_m > 0",
            ));
        }
        chains[node_chain[load_node]].load_dof = Some(node_dof[load_node]);

        // Initial speeds: the motor's, carried across meshes by base-radius ratios.
        let mut omega: Vec<Option<f64>> = vec![None; chains.len()];
        omega[motor_chain] = Some(m.initial_omega_rad_s);
        for _ in 0..chains.len() {
            for ms in &meshes {
                let (ga, gb) = (&gears[ms.driving], &gears[ms.driven]);
                if let (Some(w), None) = (omega[ga.chain], omega[gb.chain]) {
                    omega[gb.chain] = Some(w * ga.base_radius_m / gb.base_radius_m);
                }
            }
        }
        for (c, w) in chains.iter_mut().zip(&omega) {
            c.initial_omega_rad_s = w.unwrap_or(0.0);
        }

        // Simulation.
        let s = &cfg.sim;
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
        finite_in(
            "sim.steady_start_s",
            s.steady_start_s,
            0.0,
            s.t_end_s,
            false,
            "must be in [0, t_end_s)",
        )?;
        if s.steady_start_s >= s.t_end_s {
            return Err(ConfigError::range(
                "sim.steady_start_s",
                s.steady_start_s,
                "must be in [0, t_end_s)",
            ));
        }
        // Stability of the explicit contact impulses: linearised contact stiffness at a force of
        // the motor's breakdown torque over the smallest base radius.
        let rmin = cfg.gears.iter().map(|g| g.base_radius_m).fold(f64::INFINITY, f64::min);
        for (i, ms) in meshes.iter().enumerate() {
            let f_ref =
                3.0 * m.breakdown_torque_n_m.max(l.torque_n_m.abs() + l.amplitude_n_m) / rmin;
            let delta = (f_ref / ms.hertz_k).powf(1.0 / ms.exponent);
            let kc = ms.exponent * ms.hertz_k * delta.powf(ms.exponent - 1.0);
            let mu = 1.0
                / (1.0 / gears[ms.driving].tooth_mass_kg + 1.0 / gears[ms.driven].tooth_mass_kg);
            let wdt = (kc / mu).sqrt() * s.dt_s;
            let limit = crate::solver::exact::THETA_MAX
                * (1u64 << (crate::solver::exact::LEVELS - 1)) as f64;
            if wdt > limit {
                warnings.push(Warning {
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
        if s.integrator == IntegratorKind::Rk4 {
            for (i, c) in chains.iter().enumerate() {
                let w =
                    fe::natural_frequencies(&c.mass, &c.stiffness).last().copied().unwrap_or(0.0);
                let beta = cfg.shafts.iter().map(|s| s.rayleigh_beta).fold(0.0, f64::max);
                let lam = (w * w * beta).max(w);
                if lam * s.dt_s > 2.5 {
                    warnings.push(Warning {
                        code: "dt-rk4",
                        field: "sim.dt_s".into(),
                        message: format!(
                            "rk4 on chain {i}: fastest linear rate {lam:.3e} 1/s gives |lambda dt| = {:.2} > 2.5; RK4 will blow up: reduce dt_s or shaft elements/beta, or use exact-split",
                            lam * s.dt_s
                        ),
                    });
                }
            }
        }

        let mut signals = vec![sig("motor_torque", "N m"), sig("motor_omega", "rad/s")];
        for (suffix, unit) in [("phi", "rad"), ("omega", "rad/s"), ("alpha", "rad/s^2")] {
            signals.extend(gears.iter().map(|g| sig(&format!("{}_{suffix}", g.name), unit)));
        }
        signals.extend((1..=meshes.len()).map(|i| sig(&format!("mesh{i}_force"), "N")));
        signals.extend((1..=meshes.len()).map(|i| sig(&format!("mesh{i}_te"), "m")));
        signals.push(sig("defect_tooth_q", "m"));
        signals.push(sig("defect_tooth_accel", "m/s^2"));

        let model = Model {
            config: cfg.clone(),
            chains,
            gears,
            meshes,
            motor: Motor {
                chain: motor_chain,
                c_v: 2.0 * m.breakdown_torque_n_m / (m.synchronous_omega_rad_s * m.critical_slip),
                d_v: 1.0 / (m.supply_omega_rad_s * m.critical_slip),
                w0_rad_s: m.synchronous_omega_rad_s,
                enabled: m.enabled,
            },
            watched_tooth,
            steps: steps_f as u64,
            decimation: decimation as u64,
            signals,
        };
        Ok((model, warnings))
    }

    /// Time step [s].
    pub fn dt_s(&self) -> f64 {
        self.config.sim.dt_s
    }

    /// Output sample interval [s].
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
}

/// k0 of a sound tooth of a (validated) gear: as given, or from Annex A.
pub fn sound_tooth_stiffness(g: &GearConfig) -> f64 {
    match (&g.tooth_stiffness, &g.tooth_geometry) {
        (ToothStiffnessSource::AnnexA, Some(geo)) => crate::annex_a::tooth_stiffness(geo, g.teeth),
        _ => g.tooth_stiffness_n_m,
    }
}

fn sig(name: &str, unit: &'static str) -> SignalSpec {
    SignalSpec { name: name.to_string(), unit }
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
