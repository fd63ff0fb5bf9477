//! User-facing configuration: the serde types a TOML or JSON file maps onto.
//!
//! These types say *what the user wrote*; [`crate::model::Model::new`] validates them into the
//! resolved model the solver runs. Every field carries its unit in its name or doc comment and
//! its default in [`crate::presets`]. Unknown keys are rejected everywhere
//! (`deny_unknown_fields`), so a typo is an error, not a silently ignored setting.

use serde::{Deserialize, Serialize};

use crate::error::ConfigError;

/// A whole case: the gearbox, its load and defects, and how to simulate it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ModelConfig {
    /// The asynchronous motor driving the first node.
    pub motor: MotorConfig,
    /// Gears, each a lumped inertia carrying its own teeth. Names are referenced by shafts,
    /// meshes, defects and the load; signals are named after them (`gear1_omega`).
    pub gears: Vec<GearConfig>,
    /// Plain rotors without teeth (a brake or dynamometer on an output shaft): nodes that
    /// shafts and the load may refer to by name.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub rotors: Vec<RotorConfig>,
    /// Finite-element torsion shafts joining the motor, gears and rotors.
    #[serde(default)]
    pub shafts: Vec<ShaftConfig>,
    /// Tooth-pair contacts between a driving and a driven gear.
    #[serde(default)]
    pub meshes: Vec<MeshConfig>,
    /// Tooth defects: loss of bending stiffness (eq. 8-9, the default kind), root crack,
    /// pitting, broken or missing tooth.
    #[serde(default)]
    pub defects: Vec<DefectConfig>,
    /// Resisting torque on the output.
    #[serde(default)]
    pub load: LoadConfig,
    /// Time step, duration, integrator and output sampling.
    pub sim: SimConfig,
    /// The gearbox housing and its accelerometers: modes driven by the bearing forces of the
    /// meshes, one-way coupled (the housing does not push back on the gears). `None`: no
    /// housing signals.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub housing: Option<HousingConfig>,
    /// Once-per-revolution (or N per revolution) tachometers: each gives a pulse signal
    /// `tacho_<gear>` \[V\] that the TSA can take as its angle reference.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub tachos: Vec<TachoConfig>,
    /// Rotary encoders, as gear test rigs measure shaft angles: each gives the counted angle
    /// `encoder_<gear>` \[rad\], and each encoder with the one before it in this list the
    /// transmission error between their gears `encoder_te_<gear a>_<gear b>` \[m\]. The TSA
    /// takes a gear's encoder as its angle reference before any tachometer.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub encoders: Vec<EncoderConfig>,
    /// Manufacturing scatter of this unit's gears (docs/model.md, "Manufacturing scatter"):
    /// tooth-to-tooth stiffness, pitch and profile deviations and run-out, drawn from the ISO
    /// 1328 tolerances of a grade, seeded. `None` (or `enabled = false`): ideal gears.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub scatter: Option<ScatterConfig>,
}

/// The manufacturing scatter of one physical unit: every gear's teeth and centre deviate
/// from the ideal as a gear of ISO 1328 accuracy grade `iso_grade` does, drawn from streams
/// seeded by `(seed, gear index, component)`. The scatter is part of the physical gearbox,
/// so it is part of a sweep's `sim_id`: cases that differ only in sensor noise share one
/// unit. Each tolerance can be replaced by a measured value (`*_m`, applied to every gear).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ScatterConfig {
    /// `false`: ideal gears, bit-identical to no `[scatter]` table. Default `true`.
    #[serde(default = "yes")]
    pub enabled: bool,
    /// The unit's number \[-\], 0 to 2^63 - 1: the seed of every draw. The same seed gives the
    /// same gearbox, another seed another unit of the same grade. Default 0.
    #[serde(default)]
    pub seed: u64,
    /// ISO 1328-1 accuracy grade \[-\], 0 (finest) to 12; each grade is sqrt(2) coarser than
    /// the one before. Default 6 (ground industrial gears).
    #[serde(default = "default_iso_grade")]
    pub iso_grade: u32,
    /// Coefficient of variation of the sound teeth's bending stiffness \[-\], in [0, 0.2]:
    /// each tooth's k is multiplied by `1 + cv N(0, 1)`, N truncated at 4. Default 0.02.
    #[serde(default = "default_stiffness_cv")]
    pub tooth_stiffness_cv: f64,
    /// Single pitch tolerance f_pt \[m\] on the reference circle, >= 0, instead of the grade's
    /// (the single pitch deviations are drawn with a standard deviation of f_pt / 3).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub single_pitch_m: Option<f64>,
    /// Total cumulative pitch tolerance F_p \[m\] on the reference circle, >= 0, instead of the
    /// grade's; it includes the run-out's share (the index deviations are sized
    /// `sqrt(F_p^2 - F_r^2)`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub cumulative_pitch_m: Option<f64>,
    /// Total profile tolerance F_alpha \[m\], >= 0, instead of the grade's (split into slope
    /// and form deviations as ISO's f_Halpha and f_falpha are).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub profile_m: Option<f64>,
    /// Radial run-out F_r \[m\], >= 0, instead of the grade's: each gear's centre is offset by
    /// `F_r / 2` from its axis, at a random angle.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub runout_m: Option<f64>,
}

impl Default for ScatterConfig {
    fn default() -> Self {
        Self {
            enabled: true,
            seed: 0,
            iso_grade: default_iso_grade(),
            tooth_stiffness_cv: default_stiffness_cv(),
            single_pitch_m: None,
            cumulative_pitch_m: None,
            profile_m: None,
            runout_m: None,
        }
    }
}

fn default_iso_grade() -> u32 {
    6
}

fn default_stiffness_cv() -> f64 {
    0.02
}

/// A modal model of the gearbox housing (docs/model.md, "Housing and sensors"): each mode is
/// a damped oscillator driven by the bearing force of every gear, along its mesh's line of
/// action and across it (flank friction); each accelerometer reads a weighted sum of the
/// modes' accelerations.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HousingConfig {
    /// Accelerometer names; each gives a signal `housing_accel_<name>` \[m/s^2\].
    pub sensors: Vec<String>,
    /// The housing's modes.
    pub modes: Vec<HousingModeConfig>,
    /// A remount of the gearbox and its accelerometers \[-\], 0 to 2^63 - 1: the seed of a
    /// mounting of its own (docs/model.md, "Housing and sensors"). Each mode's frequency and
    /// its shape at each sensor are then drawn about their values, as a gearbox bolted down
    /// again and accelerometers mounted again read its casing through a transfer path of their
    /// own. None (the default): the modes as given.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub remount_seed: Option<u64>,
    /// Coefficient of variation of each mode's shape at each sensor under a remount \[-\], in
    /// [0, 0.5]: `chi_ks (1 + cv N(0, 1))`, N clamped at 3. Default 0.1 (about 1 dB).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub remount_sensor_cv: Option<f64>,
    /// Coefficient of variation of each mode's natural frequency under a remount \[-\], in
    /// [0, 0.1]: `f_k (1 + cv N(0, 1))`, N clamped at 3. Default 0.01.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub remount_frequency_cv: Option<f64>,
}

/// One housing mode `m (x'' + 2 zeta w x' + w^2 x) = sum_g (phi_g F_g + psi_g T_g)`, read by
/// sensor s as `chi_s x''`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HousingModeConfig {
    /// Natural frequency \[Hz\], in (0, 1e6].
    pub frequency_hz: f64,
    /// Damping ratio zeta \[-\], in (0, 1).
    pub damping_ratio: f64,
    /// Modal mass \[kg\], > 0.
    pub modal_mass_kg: f64,
    /// Mode shape phi_g at each gear's bearing along its mesh's line of action \[-\], one per
    /// gear in `[[gears]]` order.
    pub line_of_action: Vec<f64>,
    /// Mode shape psi_g at each gear's bearing across the line of action (the direction of
    /// flank friction) \[-\], one per gear; empty: friction does not excite this mode.
    #[serde(default)]
    pub off_line: Vec<f64>,
    /// Mode shape chi_s at each accelerometer \[-\], one per sensor in `sensors` order.
    pub sensors: Vec<f64>,
}

/// A tachometer on a gear's shaft.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TachoConfig {
    /// The gear whose rotation it counts.
    pub gear: String,
    /// Pulses per revolution, 1 to 10000. Default 1 (a once-per-rev key phasor).
    #[serde(default = "one_pulse")]
    pub pulses_per_rev: u32,
}

fn one_pulse() -> u32 {
    1
}

/// An incremental rotary encoder with a once-per-revolution index mark on a gear's hub, read
/// by a counter: the angle it records is a whole number of counts since the index,
/// `floor((phi - index_error_rad) C / 2 pi) 2 pi / C`, `C = lines_per_rev x
/// counts_per_line`, latched at each sample instant.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EncoderConfig {
    /// The gear whose hub angle it reads.
    pub gear: String,
    /// Lines (graduations) on the disc per revolution, 1 to 1000000. Default 5000.
    #[serde(default = "default_encoder_lines")]
    pub lines_per_rev: u32,
    /// Counts per line, 1 to 65536: 4 for the quadrature decoding of its two tracks (the
    /// default), more for an interpolating read-out of sine tracks; the angle's quantisation
    /// is `2 pi / (lines_per_rev counts_per_line)`.
    #[serde(default = "default_counts_per_line")]
    pub counts_per_line: u32,
    /// Where the index mark sits from the gear's zero, the angle at which its tooth 1 enters
    /// mesh \[rad\], in [-pi, pi]: the recorded angle counts from there, so the TSA of this
    /// gear starts there and its teeth are numbered from there. Default 0.
    #[serde(default)]
    pub index_error_rad: f64,
}

fn default_encoder_lines() -> u32 {
    5000
}

fn default_counts_per_line() -> u32 {
    4
}

/// The motor's steady torque-slip characteristic `M_s(s)`, `s = (w0 - w) / w0`, inside the
/// first-order lag `M + d_v dM/dt = M_s(s)`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum MotorLaw {
    /// The paper's eq. (1): `M_s = c_v (w0 - w)`, the Kloss curve linearised at synchronous
    /// speed (valid for small slip only; it never stalls).
    #[default]
    Linear,
    /// The full Kloss curve `M_s = 2 M_v / (s / S_v + S_v / s)`: breakdown torque M_v at slip
    /// S_v, starting torque `2 M_v / (1 / S_v + S_v)`; a load beyond M_v stalls the motor.
    Kloss,
}

/// The motor: eq. (1) as a first-order torque lag `M + d_v dM/dt = M_s(s)` with
/// `d_v = 1 / (w_e S_v)`; `M_s` is the linearised Kloss characteristic
/// `c_v (w0 - w)`, `c_v = 2 M_v / (w0 S_v)` (the paper's) or the full Kloss curve.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MotorConfig {
    /// Torque-slip characteristic: `"linear"` (the paper's eq. 1, default) or `"kloss"`.
    #[serde(default)]
    pub law: MotorLaw,
    /// Rotor moment of inertia I1 \[kg m^2\].
    pub inertia_kg_m2: f64,
    /// Synchronous (idle) angular velocity w0 \[rad/s\].
    pub synchronous_omega_rad_s: f64,
    /// Breakdown (pull-out) torque M_v \[N m\].
    pub breakdown_torque_n_m: f64,
    /// Critical (breakdown) slip S_v \[-\], 0 < S_v < 1.
    pub critical_slip: f64,
    /// Electrical angular frequency of the supply w_e \[rad/s\] (2 pi 50 Hz).
    pub supply_omega_rad_s: f64,
    /// Initial angular velocity of the motor \[rad/s\]; the rest of the train starts at the speeds
    /// the base-radius ratios give, and the torque starts at its steady value for this speed.
    #[serde(default)]
    pub initial_omega_rad_s: f64,
    /// `false` switches the motor torque off (free train): used by conservation checks.
    #[serde(default = "yes")]
    pub enabled: bool,
    /// Start every chain at the steady operating point of the mean load instead of
    /// `initial_omega_rad_s`: the motor at the slip where its characteristic gives the load
    /// torque reflected through the base-radius ratios, the train at the ratios' speeds, the
    /// torque at that value. Saves the start-up transient of a loaded case. Default `false`.
    #[serde(default)]
    pub start_at_operating_point: bool,
    /// Run-up or run-down: the supply frequency (and with it the synchronous speed) moves
    /// linearly to a new value, as a variable-frequency drive does (`None`: constant).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub ramp: Option<SupplyRampConfig>,
}

/// A linear ramp of the supply frequency: `supply_omega_rad_s` until `start_s`, then linearly
/// to `to_supply_omega_rad_s` over `duration_s`, then constant. The synchronous speed keeps its
/// ratio to the supply (the pole pairs); breakdown torque, critical slip and the torque lag's
/// time constant keep their values (a constant-V/f drive; docs/model.md, "Operating
/// conditions").
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SupplyRampConfig {
    /// Start of the ramp \[s\].
    pub start_s: f64,
    /// Length of the ramp \[s\], > 0.
    pub duration_s: f64,
    /// Supply angular frequency at the end of the ramp \[rad/s\], > 0.
    pub to_supply_omega_rad_s: f64,
}

fn yes() -> bool {
    true
}

/// How a gear's tooth bending stiffness k0 is obtained.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum ToothStiffnessSource {
    /// Use `tooth_stiffness_n_m` as given (the paper's table value).
    #[default]
    Fixed,
    /// Compute k0 from `tooth_geometry` with the paper's Annex A beam element.
    AnnexA,
}

/// One gear: a rigid hub with inertia, and `teeth` tooth bodies on springs along the line of
/// action (eq. 15-18).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GearConfig {
    /// Name used by shafts, meshes, defects and signals (`gear1`).
    pub name: String,
    /// Number of teeth z.
    pub teeth: u32,
    /// Base radius R \[m\]: the lever arm of the line of action.
    pub base_radius_m: f64,
    /// Hub moment of inertia I \[kg m^2\] (teeth masses are separate bodies).
    pub inertia_kg_m2: f64,
    /// Mass of one tooth m \[kg\].
    pub tooth_mass_kg: f64,
    /// Bending stiffness of a sound tooth k0 \[N/m\].
    pub tooth_stiffness_n_m: f64,
    /// Tooth damping c \[N s/m\] (give this or `tooth_damping_ratio`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub tooth_damping_n_s_m: Option<f64>,
    /// Tooth damping as a ratio of critical damping of a sound tooth, `c = 2 zeta sqrt(k0 m)`
    /// \[-\] (give this or `tooth_damping_n_s_m`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub tooth_damping_ratio: Option<f64>,
    /// Where k0 comes from: `"fixed"` (`tooth_stiffness_n_m`) or `"annex-a"` (computed from
    /// `tooth_geometry` with the paper's Annex A beam).
    #[serde(default)]
    pub tooth_stiffness: ToothStiffnessSource,
    /// Involute tooth geometry, required by `tooth_stiffness = "annex-a"`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub tooth_geometry: Option<crate::annex_a::ToothGeometry>,
}

/// A rotor without teeth: a lumped inertia on the shaft line (a brake, a coupling, a
/// dynamometer).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RotorConfig {
    /// Name used by shafts, the load and signals (`brake`).
    pub name: String,
    /// Moment of inertia \[kg m^2\].
    pub inertia_kg_m2: f64,
}

/// A torsion shaft between two named nodes (`motor` or a gear), cut into `elements` 2-node
/// linear finite elements (eq. 2-7).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ShaftConfig {
    /// Node at the start of the shaft (`motor` or a gear name).
    pub from: String,
    /// Node at the end of the shaft.
    pub to: String,
    /// Length of the shaft \[m\].
    pub length_m: f64,
    /// Diameter of the solid round section \[m\].
    pub diameter_m: f64,
    /// Shear modulus G \[Pa\].
    pub shear_modulus_pa: f64,
    /// Density rho \[kg/m^3\].
    pub density_kg_m3: f64,
    /// Number of finite elements.
    pub elements: u32,
    /// Rayleigh mass-proportional coefficient alpha \[1/s\].
    pub rayleigh_alpha: f64,
    /// Rayleigh stiffness-proportional coefficient beta \[s\].
    pub rayleigh_beta: f64,
}

/// A gear mesh: teeth of `driving` push teeth of `driven` through a Hertz /
/// Lankarani-Nikravesh contact with backlash (eq. 10).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MeshConfig {
    /// Driving gear name.
    pub driving: String,
    /// Driven gear name.
    pub driven: String,
    /// Hertz contact stiffness K \[N/m^n\]; absent: derived from E, nu and the flank curvature
    /// radii at the pitch point (`K = 4/3 E* sqrt(R*)`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub hertz_k: Option<f64>,
    /// Young's modulus of both gears E \[Pa\] (for the derived K).
    pub youngs_modulus_pa: f64,
    /// Poisson's ratio nu \[-\] (for the derived K).
    pub poisson: f64,
    /// Pressure angle \[deg\]: the flank curvature radius at the pitch point is `R tan(angle)`.
    pub pressure_angle_deg: f64,
    /// Contact exponent n \[-\].
    pub exponent: f64,
    /// Coefficient of restitution e \[-\], 0 < e <= 1.
    pub restitution: f64,
    /// Floor on the approach velocity of the Lankarani-Nikravesh damping term \[m/s\].
    pub approach_velocity_floor_m_s: f64,
    /// Contact ratio \[-\]: how many base pitches a tooth pair stays in the contact zone.
    /// Absent: derived from the involute geometry (base radii, pressure angle,
    /// `addendum_factor`), which needs gears whose base pitches agree.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub contact_ratio: Option<f64>,
    /// Drive-flank backlash gap Delta \[m\] (the paper's 50 um).
    pub gap_m: f64,
    /// Coast-flank gap \[m\].
    pub coast_gap_m: f64,
    /// `false`: the paper's one-sided law, no coast-flank contact.
    #[serde(default = "yes")]
    pub coast_flank: bool,
    /// Only contacts whose teeth approach each other at onset at least this fast are impacts
    /// and get the Lankarani-Nikravesh damping term \[m/s\]; the approach a pair has by
    /// geometry as it rolls into mesh (through the tip relief, the profile deviations and the
    /// run-out) does not count, so normal engagement is damped by `mesh_damping_ratio` alone
    /// and rattle and hard engagements by both. Absent: every contact gets it (the paper's
    /// law).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub impact_threshold_m_s: Option<f64>,
    /// Damping ratio of the mesh \[-\]: a viscous damper on the line of action between the two
    /// hubs, `c = 2 zeta sqrt(k_mesh m_e)` with `k_mesh` the stiffness of the pairs in contact
    /// and `m_e` the gears' equivalent mass on the line of action, shared among the pairs in
    /// contact by stiffness. 0 (default): none (the paper).
    #[serde(default)]
    pub mesh_damping_ratio: f64,
    /// Coulomb coefficient of sliding friction on the drive flanks \[-\]; the friction force
    /// reverses at the pitch point. Needs gears whose base pitches agree. 0 (default): none.
    #[serde(default)]
    pub friction_coefficient: f64,
    /// Tip relief: the flanks' profile modification that lets a pair enter and leave the
    /// contact zone at zero overlap. Absent: unmodified flanks (the paper).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub tip_relief: Option<TipReliefConfig>,
    /// Addendum factor h_a* of both gears \[-\] (1.0 standard): with the base radii and the
    /// pressure angle it fixes the path of contact (friction lever arms, pitch point).
    #[serde(default = "one")]
    pub addendum_factor: f64,
}

fn one() -> f64 {
    1.0
}

/// Shape of a tip relief along the path of contact.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum ReliefShape {
    /// Straight (linear) relief, ISO 21771 type.
    #[default]
    Linear,
    /// Parabolic relief: the separation grows with the square of the roll distance.
    Parabolic,
}

/// Tip relief on the driving and the driven gear: the pair's separation is `amount_m` at the
/// ends of the path of contact and falls to 0 over `length_pitches` base pitches of roll.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TipReliefConfig {
    /// Relief at the tip C_a \[m\].
    pub amount_m: f64,
    /// Roll length over which the relief acts, from each end of the path of contact
    /// \[base pitches\], at most half the contact ratio; `contact_ratio - 1` is the long relief
    /// (the whole double-contact zone).
    pub length_pitches: f64,
    /// `"linear"` (default) or `"parabolic"`.
    #[serde(default)]
    pub shape: ReliefShape,
}

/// What is wrong with a damaged tooth (docs/model.md, "Fault kinds"). Each kind has its own
/// severity field; severity 0 is a sound tooth.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum DefectKind {
    /// Loss of bending stiffness, the paper's eq. 8-9: `size` D, or `modulus_ratio` and
    /// `depth_ratio`.
    #[default]
    Stiffness,
    /// A root crack (`crack_depth_ratio`, `crack_angle_deg`): the Annex A beam with the
    /// cracked section.
    Crack,
    /// A pit or spall on the working flank (`pit_length_ratio`, `pit_center_ratio`,
    /// `pit_width_ratio`, `pit_depth_m`): less contact stiffness and a profile deviation
    /// where it lies on the path of contact.
    #[serde(alias = "spall")]
    Pitting,
    /// The tip part of the tooth broken off (`broken_height_ratio`): the contact ends early
    /// and the shortened beam's bending stiffness.
    Broken,
    /// The whole tooth gone: never in contact.
    Missing,
    /// The gear's centre offset from its axis by `eccentricity_m` (a fault of the gear, not of
    /// the tooth: the entry's `tooth` only sets the offset's phase). Adds to the run-out the
    /// manufacturing scatter draws.
    Eccentric,
}

impl DefectKind {
    /// The kind's name as written in a config.
    pub fn name(self) -> &'static str {
        match self {
            Self::Stiffness => "stiffness",
            Self::Crack => "crack",
            Self::Pitting => "pitting",
            Self::Broken => "broken",
            Self::Missing => "missing",
            Self::Eccentric => "eccentric",
        }
    }

    fn is_stiffness(&self) -> bool {
        *self == Self::Stiffness
    }
}

/// A damaged tooth. The default kind, `"stiffness"`, is the paper's `k = (1 - D) k0`
/// (eq. 8); the others are described with their fields and in docs/model.md ("Fault kinds").
/// A field of another kind is an error naming the kind.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct DefectConfig {
    /// Gear of the damaged tooth.
    pub gear: String,
    /// Tooth number, 1-based as in the paper (`tooth = 1` is the paper's tooth 1).
    pub tooth: u32,
    /// Fault kind: `"stiffness"` (default), `"crack"`, `"pitting"` (alias `"spall"`),
    /// `"broken"`, `"missing"` or `"eccentric"`.
    #[serde(default, skip_serializing_if = "DefectKind::is_stiffness")]
    pub kind: DefectKind,
    /// Kind `stiffness`: defect size D \[-\], 0 <= D < 1. Give either this or the pair
    /// `modulus_ratio`, `depth_ratio`. (Other kinds accept only `size = 0`, the sound-tooth
    /// placeholder the presets carry, so that `--set defects.0.kind=...` works on them.)
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub size: Option<f64>,
    /// Kind `stiffness`: E_D / E, modulus of the damaged tooth over the sound one (eq. 9).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub modulus_ratio: Option<f64>,
    /// Kind `stiffness`: L_D / L, defect depth over tooth thickness (eq. 9).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub depth_ratio: Option<f64>,
    /// Kind `crack` (its severity): crack length q along its path over the tooth's thickness
    /// `2 h_c` where the crack starts, at the foot of the flank (the widest section of the
    /// Annex A beam) \[-\], from 0 (sound) while the crack tip stays short of the tooth's
    /// centre line: `q sin(angle) < h_c`, i.e. below `min(1, 1 / (2 sin(angle)))`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub crack_depth_ratio: Option<f64>,
    /// Kind `crack`: angle between the crack and the tooth's centre line \[deg\], in (0, 90]
    /// (90: straight across the tooth). Default 45.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub crack_angle_deg: Option<f64>,
    /// Kind `pitting` (its severity): length of the patch along the path of contact, as a
    /// fraction of the path (the pair's zone of `contact_ratio` base pitches) \[-\], in
    /// [0, 1]; 0 is sound.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub pit_length_ratio: Option<f64>,
    /// Kind `pitting`: centre of the patch on the tooth's active flank, as a fraction of the
    /// path of contact from the flank's root end (0) to its tip (1) \[-\]. Default: the pitch
    /// point (needs the mesh's path of contact, i.e. equal base pitches).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub pit_center_ratio: Option<f64>,
    /// Kind `pitting`: fraction of the face width the patch covers \[-\], in (0, 1].
    /// Default 0.5.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub pit_width_ratio: Option<f64>,
    /// Kind `pitting`: depth of the patch below the flank \[m\], > 0. Default 50e-6.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub pit_depth_m: Option<f64>,
    /// Kind `broken` (its severity): fraction of the tooth's whole height (root circle to tip
    /// circle) broken off from the tip \[-\], in [0, 1]; 0 is sound, 1 the same as `missing`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub broken_height_ratio: Option<f64>,
    /// Kind `eccentric` (its severity): offset of the gear's centre from its axis \[m\], in
    /// [0, 1e-3]; 0 is a centred gear. The offset turns with the gear at the phase of the
    /// entry's `tooth`: it moves the drive flank of each of the gear's meshes by
    /// `e sin(phi + 2 pi (tooth - 1) / z)` along the line of action (`phi` the hub's angle).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub eccentricity_m: Option<f64>,
}

/// Resisting torque `torque + amplitude sin(2 pi f t)` on a node, opposing its rotation.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LoadConfig {
    /// Node the load acts on (empty: the last gear).
    #[serde(default)]
    pub node: String,
    /// Constant resisting torque \[N m\].
    #[serde(default)]
    pub torque_n_m: f64,
    /// Amplitude of the alternating part \[N m\].
    #[serde(default)]
    pub amplitude_n_m: f64,
    /// Frequency of the alternating part \[Hz\].
    #[serde(default)]
    pub frequency_hz: f64,
    /// A random part: band-limited, seeded, zero-mean (`None`: none).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub random: Option<RandomLoadConfig>,
}

impl Default for LoadConfig {
    fn default() -> Self {
        Self {
            node: String::new(),
            torque_n_m: 0.0,
            amplitude_n_m: 0.0,
            frequency_hz: 0.0,
            random: None,
        }
    }
}

/// The random part of the load torque: a zero-mean process with a flat spectrum over
/// `[band_hz[0], band_hz[1]]` and no power outside it (a sum of sinusoids at jittered, evenly
/// spaced frequencies with random phases; docs/model.md, "Operating conditions"). Its history
/// is part of the physical case: `seed` picks it, as a unit number picks a gearbox.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RandomLoadConfig {
    /// Root-mean-square value \[N m\], >= 0.
    pub rms_n_m: f64,
    /// Band \[Hz\]: `[low, high]`, 0 < low < high <= 2000.
    pub band_hz: [f64; 2],
    /// Seed of the frequencies' jitter and the phases.
    #[serde(default)]
    pub seed: u64,
}

/// The time integrator.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum IntegratorKind {
    /// Exact propagation of the linear sub-systems with contact impulses in a kick-drift-kick
    /// splitting (default; see `docs/model.md`).
    #[default]
    ExactSplit,
    /// Classical fourth-order Runge-Kutta on the full system in absolute coordinates: an
    /// independent cross-check. Needs a much smaller dt when shafts carry stiffness damping.
    Rk4,
}

/// Time stepping and output.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SimConfig {
    /// Integration time step \[s\].
    pub dt_s: f64,
    /// Simulated duration \[s\].
    pub t_end_s: f64,
    /// Integrator: `"exact-split"` (default) or `"rk4"` (a cross-check; needs a small dt).
    #[serde(default)]
    pub integrator: IntegratorKind,
    /// Output sample rate \[Hz\]; `1 / (dt_s * rate)` must be a whole number of steps.
    pub output_rate_hz: f64,
    /// Start of the steady-state window used by summaries and features \[s\].
    pub steady_start_s: f64,
    /// Keep each mesh's tooth pairs fixed (no pairs entering or leaving the contact zone);
    /// for conservation checks.
    #[serde(default)]
    pub freeze_pairs: bool,
    /// Exact-split only: the largest `w_c h` of the stiffest contact (`w_c = sqrt(k_c / mu)`,
    /// contact stiffness over the pair's reduced tooth mass) for which a step is taken without
    /// cutting it into sub-steps; in (0, 2). Unset: 0.7. Smaller values resolve the contact
    /// modes more finely (the splitting's frequency error goes as `(w_c h)^2`) at the cost of
    /// sub-steps.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub contact_theta_max: Option<f64>,
}

impl ModelConfig {
    /// Parses a TOML document.
    ///
    /// A NaN or infinite number is an error naming its field (TOML allows `nan` and `inf`,
    /// which no field of a model accepts).
    pub fn from_toml_str(text: &str) -> Result<Self, ConfigError> {
        let doc: toml::Value =
            toml::from_str(text).map_err(|e| ConfigError::Parse(e.to_string()))?;
        if let Some((field, x)) = first_non_finite(&doc, String::new()) {
            return Err(non_finite(field, x));
        }
        doc.try_into().map_err(|e: toml::de::Error| ConfigError::Parse(e.to_string()))
    }

    /// Parses a JSON document.
    pub fn from_json_str(text: &str) -> Result<Self, ConfigError> {
        serde_json::from_str(text).map_err(|e| ConfigError::Parse(e.to_string()))
    }

    /// Serialises to TOML (every field, defaults filled in).
    pub fn to_toml_string(&self) -> String {
        toml::to_string(self).expect("config serialises to TOML")
    }

    /// Returns a copy with dotted-path overrides applied (`defects.0.size=0.5`).
    ///
    /// Paths index tables by key and arrays by a 0-based number. The value is parsed as JSON
    /// (a number, `true`/`false`, a quoted string) and otherwise taken as a bare string.
    pub fn with_overrides<S: AsRef<str>>(&self, overrides: &[S]) -> Result<Self, ConfigError> {
        let mut value = serde_json::to_value(self).expect("config serialises");
        for item in overrides {
            let item = item.as_ref();
            let (path, raw) = item.split_once('=').ok_or_else(|| ConfigError::Override {
                path: item.to_string(),
                reason: "expected PATH=VALUE".into(),
            })?;
            let (path, raw) = (path.trim(), raw.trim());
            if let Ok(x) = raw.parse::<f64>()
                && !x.is_finite()
            {
                return Err(non_finite(path.to_string(), x));
            }
            set_path(&mut value, path, parse_scalar(raw))?;
            // Each override checked on its own, so that a wrong type names its path.
            serde_json::from_value::<ModelConfig>(value.clone()).map_err(|e| {
                ConfigError::Override { path: path.to_string(), reason: e.to_string() }
            })?;
        }
        serde_json::from_value(value).map_err(|e| ConfigError::Parse(e.to_string()))
    }
}

/// The error of a NaN or infinite value at `field`.
fn non_finite(field: String, x: f64) -> ConfigError {
    ConfigError::range(field, x, "a finite number (NaN and infinities are not allowed)")
}

/// The dotted path and value of the first NaN or infinite float in a TOML document.
fn first_non_finite(v: &toml::Value, at: String) -> Option<(String, f64)> {
    let join = |k: &dyn std::fmt::Display| {
        if at.is_empty() { k.to_string() } else { format!("{at}.{k}") }
    };
    match v {
        toml::Value::Float(x) if !x.is_finite() => Some((at, *x)),
        toml::Value::Array(a) => {
            a.iter().enumerate().find_map(|(i, x)| first_non_finite(x, join(&i)))
        }
        toml::Value::Table(t) => t.iter().find_map(|(k, x)| first_non_finite(x, join(k))),
        _ => None,
    }
}

/// Parses an override value: JSON when it parses as JSON, else the bare text as a string.
pub fn parse_scalar(raw: &str) -> serde_json::Value {
    serde_json::from_str(raw).unwrap_or_else(|_| serde_json::Value::String(raw.to_string()))
}

/// Sets `path` (dot-separated keys and 0-based indices) inside a JSON value.
///
/// A missing final key of an object is inserted (deserialisation then rejects it when it is not
/// a field); a missing intermediate key or an index out of range is an error naming the path.
pub fn set_path(
    root: &mut serde_json::Value,
    path: &str,
    new: serde_json::Value,
) -> Result<(), ConfigError> {
    let err = |reason: String| ConfigError::Override { path: path.to_string(), reason };
    let parts: Vec<&str> = path.split('.').collect();
    if parts.iter().any(|p| p.is_empty()) {
        return Err(err("empty path segment".into()));
    }
    let mut cur = root;
    for (i, part) in parts.iter().enumerate() {
        let last = i + 1 == parts.len();
        cur = match cur {
            serde_json::Value::Object(map) => {
                if last {
                    map.insert((*part).to_string(), new);
                    return Ok(());
                }
                let keys: Vec<String> = map.keys().cloned().collect();
                map.get_mut(*part).ok_or_else(|| {
                    err(format!("no key `{part}` here (keys: {})", keys.join(", ")))
                })?
            }
            serde_json::Value::Array(items) => {
                let len = items.len();
                let idx: usize = part
                    .parse()
                    .map_err(|_| err(format!("`{part}` must be an array index 0..{len}")))?;
                let slot = items.get_mut(idx).ok_or_else(|| {
                    err(format!("index {idx} out of range (array has {len} items)"))
                })?;
                if last {
                    *slot = new;
                    return Ok(());
                }
                slot
            }
            _ => {
                return Err(err(format!(
                    "`{part}` goes below a value that is not a table or array"
                )));
            }
        };
    }
    Ok(())
}

/// The documentation of field `path` (`table.key`, tables without index, e.g.
/// `gears.tooth_geometry.module_m`), as written in the doc comment of that field of these
/// types: the one source of field documentation, used to comment generated TOML.
pub fn field_doc(path: &str) -> Option<String> {
    let docs = field_docs();
    let mut ty = "ModelConfig";
    let mut parts = path.split('.').peekable();
    while let Some(part) = parts.next() {
        let field = docs.get(&(ty, part))?;
        if parts.peek().is_none() {
            return Some(field.doc.clone());
        }
        ty = field.ty;
    }
    None
}

/// A field's doc comment (lines joined) and the name of its type (without `Vec`/`Option`).
struct FieldDoc {
    doc: String,
    ty: &'static str,
}

/// Doc comments of every `pub` field of the config structs, keyed by (struct, field), parsed
/// once from this crate's own source.
fn field_docs() -> &'static std::collections::HashMap<(&'static str, &'static str), FieldDoc> {
    static DOCS: std::sync::OnceLock<
        std::collections::HashMap<(&'static str, &'static str), FieldDoc>,
    > = std::sync::OnceLock::new();
    DOCS.get_or_init(|| {
        let mut map = std::collections::HashMap::new();
        for src in [include_str!("config.rs"), include_str!("annex_a.rs")] {
            parse_field_docs(src, &mut map);
        }
        map
    })
}

fn parse_field_docs(
    src: &'static str,
    map: &mut std::collections::HashMap<(&'static str, &'static str), FieldDoc>,
) {
    let mut current: Option<&'static str> = None;
    let mut doc: Vec<&str> = Vec::new();
    for line in src.lines().map(str::trim) {
        if let Some(rest) = line.strip_prefix("pub struct ") {
            current = rest.split([' ', '{', '(']).next();
            doc.clear();
        } else if line == "}" {
            current = None;
        } else if let Some(d) = line.strip_prefix("///") {
            doc.push(d.trim());
        } else if let (Some(st), Some(rest)) = (current, line.strip_prefix("pub ")) {
            if let Some((name, ty)) = rest.split_once(':') {
                let ty = ty.trim().trim_end_matches(',');
                let inner = ty
                    .trim_start_matches("Vec<")
                    .trim_start_matches("Option<")
                    .trim_end_matches('>')
                    .rsplit("::")
                    .next()
                    .unwrap_or(ty);
                let text = doc.join(" ").replace("\\[", "[").replace("\\]", "]");
                map.insert((st, name.trim()), FieldDoc { doc: text, ty: inner });
            }
            doc.clear();
        } else if !line.starts_with("#[") {
            doc.clear();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every field of the presets' TOML has documentation, found through the types.
    #[test]
    fn every_field_is_documented() {
        fn walk(v: &serde_json::Value, path: &str, out: &mut Vec<String>) {
            match v {
                serde_json::Value::Object(m) => {
                    for (k, x) in m {
                        let p = if path.is_empty() { k.clone() } else { format!("{path}.{k}") };
                        if !x.is_object() && !x.is_array() {
                            out.push(p.clone());
                        }
                        walk(x, &p, out);
                    }
                }
                serde_json::Value::Array(items) => items.iter().for_each(|x| walk(x, path, out)),
                _ => {}
            }
        }
        let mut paths = Vec::new();
        for preset in [crate::presets::paper(), crate::presets::rig()] {
            walk(&serde_json::to_value(preset).unwrap(), "", &mut paths);
        }
        assert!(paths.len() > 40, "{paths:?}");
        assert!(paths.iter().any(|p| p == "scatter.iso_grade"), "{paths:?}");
        for p in &paths {
            let d = field_doc(p).unwrap_or_else(|| panic!("no doc for `{p}`"));
            assert!(d.len() > 5, "`{p}`: {d}");
        }
        assert_eq!(field_doc("sim.dt_s").unwrap(), "Integration time step [s].");
        assert!(field_doc("gears.tooth_geometry.module_m").unwrap().starts_with("Module m"));
        assert!(field_doc("sim.nope").is_none() && field_doc("nope").is_none());
    }

    /// NaN, infinities and wrong types in a model file or a `--set` name their field.
    #[test]
    fn non_finite_and_wrong_values_name_their_field() {
        let base = crate::presets::paper();
        for (set, field) in [
            ("sim.t_end_s=nan", "`sim.t_end_s` = NaN"),
            ("meshes.0.gap_m=inf", "`meshes.0.gap_m` = inf"),
            ("meshes.0.gap_m=-Infinity", "`meshes.0.gap_m` = -inf"),
        ] {
            let e = base.with_overrides(&[set]).unwrap_err().to_string();
            assert!(e.contains(field) && e.contains("finite"), "{set}: {e}");
        }
        let e = base.with_overrides(&["defects.0.tooth=1e20"]).unwrap_err().to_string();
        assert!(e.contains("override `defects.0.tooth`") && e.contains("u32"), "{e}");
        let e = base.with_overrides(&["sim.t_end_s=long"]).unwrap_err().to_string();
        assert!(e.contains("override `sim.t_end_s`") && e.contains("f64"), "{e}");
        let text = base.to_toml_string();
        let nan = text.replacen("t_end_s = 5.0", "t_end_s = nan", 1);
        assert_ne!(nan, text);
        let e = ModelConfig::from_toml_str(&nan).unwrap_err().to_string();
        assert!(e.contains("`sim.t_end_s` = NaN") && e.contains("finite"), "{e}");
        let inf = text.replacen("gap_m = 0.00005", "gap_m = -inf", 1);
        assert_ne!(inf, text);
        let e = ModelConfig::from_toml_str(&inf).unwrap_err().to_string();
        assert!(e.contains("`meshes.0.gap_m` = -inf"), "{e}");
        assert_eq!(ModelConfig::from_toml_str(&text).unwrap(), base);
    }
}
