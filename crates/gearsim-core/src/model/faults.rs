//! Fault kinds (docs/model.md, "Fault kinds"): the validation of each `[[defects]]` entry by
//! its kind, and what each kind does to its tooth. A fault acts in up to two places:
//!
//! * the tooth's bending spring, by a factor on k0 ([`bending_factor`]): `stiffness` (the
//!   paper's eq. 8-9), `crack` and `broken` (the Annex A beam of the cracked or shortened
//!   tooth over that of the sound one, [`crate::annex_a::tooth_stiffness_with`]);
//! * the flank along the path of contact of every mesh the gear is in ([`flank_faults`]):
//!   `pitting` (a patch with less contact stiffness and a profile deviation), `broken` and
//!   `missing` (roll positions where the tooth no longer exists), applied to the pair's
//!   penetration by `solver::contact::for_each_flank`;
//! * the gear's centre: `eccentric` offsets it from its axis ([`eccentricities`]), on top of
//!   the run-out the manufacturing scatter draws (`super::gears::build_gears`).
//!
//! Severity 0 of every kind leaves the tooth exactly as it was (the factor is 1, no flank
//! fault is made), so a sound case gives bit-identical results whatever its kind.

use super::check::{finite_below, finite_in, positive};
use super::involute::{PathOfContact, base_pitch_m};
use super::topology::Topology;
use crate::annex_a::{self, ToothGeometry};
use crate::config::{DefectConfig, DefectKind, ModelConfig};
use crate::error::ConfigError;

/// Default crack angle \[deg\] from the tooth's centre line: the 45 degrees of the crack-tooth
/// literature (Chaari, Fakhfakh and Haddar 2009; Mohammed, Rantatalo and Aidanpää 2013).
pub const DEFAULT_CRACK_ANGLE_DEG: f64 = 45.0;
/// Default share of the face width a pit covers \[-\] (illustrative, docs/model.md).
pub const DEFAULT_PIT_WIDTH_RATIO: f64 = 0.5;
/// Default pit depth \[m\] (illustrative: macro-pits and spalls are tens of micrometres to a
/// few tenths of a millimetre deep, docs/model.md).
pub const DEFAULT_PIT_DEPTH_M: f64 = 50e-6;
/// Dedendum factor h_f* of a gear without a `tooth_geometry` table (the standard basic rack).
pub const STANDARD_DEDENDUM_FACTOR: f64 = 1.25;
/// Largest centre offset of kind `eccentric` \[m\]: a millimetre, as for the scatter's
/// measured run-out (an offset comparable to the tooth height is no longer a running gear).
pub const MAX_ECCENTRICITY_M: f64 = 1e-3;

/// A validated defect: its gear, 0-based tooth and fault.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Defect {
    /// Gear index.
    pub gear: usize,
    /// Tooth index on that gear, 0-based.
    pub tooth: usize,
    /// What is wrong with it.
    pub fault: Fault,
}

/// A fault with its (validated) parameters.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Fault {
    /// `k = (1 - D) k0`.
    Stiffness {
        /// D \[-\].
        size: f64,
    },
    /// A root crack.
    Crack {
        /// Crack length over the root thickness \[-\].
        depth_ratio: f64,
        /// Angle from the centre line \[deg\].
        angle_deg: f64,
    },
    /// A pit on the working flank.
    Pitting {
        /// Length along the path of contact, fraction of the path \[-\].
        length_ratio: f64,
        /// Centre on the flank from its root end, fraction of the path; `None`: the pitch
        /// point.
        center_ratio: Option<f64>,
        /// Share of the face width \[-\].
        width_ratio: f64,
        /// Depth \[m\].
        depth_m: f64,
    },
    /// The tip part broken off (`missing` is a height ratio of 1).
    Broken {
        /// Fraction of the tooth's height gone \[-\].
        height_ratio: f64,
    },
    /// The gear's centre off its axis.
    Eccentric {
        /// Offset \[m\].
        eccentricity_m: f64,
    },
}

/// What a flank fault does at the roll positions where it lies.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum FlankEffect {
    /// The tooth has no flank there: neither flank of the pair touches.
    NoContact,
    /// A patch of the drive flank: an extra separation `separation_m` of the whole flank, and
    /// (a patch over part of the face) the pit's share of the contact.
    Patch {
        /// Separation added to the pair's penetration \[m\] (a patch over the whole face).
        separation_m: f64,
        /// The pit of a patch over part of the face.
        pit: Option<Pit>,
    },
}

/// A pit over a share `width_ratio` of the face, `depth_m` deep: the flank's Hertz law
/// becomes `K ((1 - w) delta^n + w (delta - d)^n)` (the face outside the pit touches at the
/// pair's penetration, the pit's floor only `d` deeper).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pit {
    /// Share w of the face width in the pit \[-\], in (0, 1).
    pub width_ratio: f64,
    /// Depth d \[m\].
    pub depth_m: f64,
}

/// A fault of one tooth's flank on one mesh, over roll positions `sigma_lo <= sigma <
/// sigma_hi` (base pitches from the start of the pair's zone).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FlankFault {
    /// Whether the tooth is on the mesh's driving gear (else on the driven one).
    pub driving: bool,
    /// Tooth index on its gear, 0-based.
    pub tooth: usize,
    /// Start of the roll interval \[base pitches\].
    pub sigma_lo: f64,
    /// End of the roll interval \[base pitches\].
    pub sigma_hi: f64,
    /// What it does there.
    pub effect: FlankEffect,
}

/// Defect size from eq. (9) read as a stiffness *loss*: the damaged tooth keeps
/// `(E_D / E) (1 - L_D / L)^3` of its stiffness, so `D = 1 - (E_D / E) (1 - L_D / L)^3`.
/// (The paper prints the kept fraction as D, which would make a sound tooth D = 1.)
pub fn defect_size_from_ratios(modulus_ratio: f64, depth_ratio: f64) -> f64 {
    1.0 - modulus_ratio * (1.0 - depth_ratio).powi(3)
}

/// Each kind's own fields.
fn kind_fields(kind: DefectKind) -> &'static [&'static str] {
    match kind {
        DefectKind::Stiffness => &["size", "modulus_ratio", "depth_ratio"],
        DefectKind::Crack => &["crack_depth_ratio", "crack_angle_deg"],
        DefectKind::Pitting => {
            &["pit_length_ratio", "pit_center_ratio", "pit_width_ratio", "pit_depth_m"]
        }
        DefectKind::Broken => &["broken_height_ratio"],
        DefectKind::Missing => &[],
        DefectKind::Eccentric => &["eccentricity_m"],
    }
}

/// The kind-specific fields of an entry, by name.
fn fields(d: &DefectConfig) -> [(&'static str, Option<f64>); 11] {
    [
        ("size", d.size),
        ("modulus_ratio", d.modulus_ratio),
        ("depth_ratio", d.depth_ratio),
        ("crack_depth_ratio", d.crack_depth_ratio),
        ("crack_angle_deg", d.crack_angle_deg),
        ("pit_length_ratio", d.pit_length_ratio),
        ("pit_center_ratio", d.pit_center_ratio),
        ("pit_width_ratio", d.pit_width_ratio),
        ("pit_depth_m", d.pit_depth_m),
        ("broken_height_ratio", d.broken_height_ratio),
        ("eccentricity_m", d.eccentricity_m),
    ]
}

/// Validates every defect: gear and tooth exist, at most one defect per tooth, only the
/// kind's own fields, each in its range.
pub fn resolve(cfg: &ModelConfig, topo: &Topology) -> Result<Vec<Defect>, ConfigError> {
    let mut out: Vec<Defect> = Vec::new();
    for (i, d) in cfg.defects.iter().enumerate() {
        let f = |x: &str| format!("defects.{i}.{x}");
        let gear = topo.gear(&f("gear"), &d.gear)?;
        let z = cfg.gears[gear].teeth;
        if d.tooth == 0 || d.tooth > z {
            return Err(ConfigError::range(
                f("tooth"),
                d.tooth,
                format!("must be a tooth number in 1..={z} (1-based)"),
            ));
        }
        let tooth = d.tooth as usize - 1;
        if out.iter().any(|o| (o.gear, o.tooth) == (gear, tooth)) {
            return Err(ConfigError::BadReference {
                field: f("tooth"),
                value: d.tooth.to_string(),
                reason: format!("tooth {} of `{}` already has a defect", d.tooth, d.gear),
            });
        }
        check_fields(i, d)?;
        let fault = fault(i, d)?;
        out.push(Defect { gear, tooth, fault });
    }
    Ok(out)
}

/// A field of another kind is an error naming the kind; `size = 0` (the sound-tooth
/// placeholder of the presets) is let through so that `--set defects.0.kind=...` works on
/// them.
fn check_fields(i: usize, d: &DefectConfig) -> Result<(), ConfigError> {
    let own = kind_fields(d.kind);
    for (name, value) in fields(d) {
        let Some(v) = value else { continue };
        let placeholder = name == "size" && v == 0.0;
        if !own.contains(&name) && !placeholder {
            return Err(ConfigError::BadReference {
                field: format!("defects.{i}.{name}"),
                value: v.to_string(),
                reason: format!(
                    "not a field of kind `{}` (its fields: {})",
                    d.kind.name(),
                    if own.is_empty() { "none".to_string() } else { own.join(", ") }
                ),
            });
        }
    }
    Ok(())
}

/// The fault of entry `i`, its values range-checked.
fn fault(i: usize, d: &DefectConfig) -> Result<Fault, ConfigError> {
    let f = |x: &str| format!("defects.{i}.{x}");
    let required = |name: &str, v: Option<f64>| {
        v.ok_or_else(|| ConfigError::BadReference {
            field: f(name),
            value: "(missing)".into(),
            reason: format!("kind `{}` needs `{name}`, its severity", d.kind.name()),
        })
    };
    Ok(match d.kind {
        DefectKind::Stiffness => Fault::Stiffness { size: stiffness_size(i, d)? },
        DefectKind::Crack => {
            let angle_deg = d.crack_angle_deg.unwrap_or(DEFAULT_CRACK_ANGLE_DEG);
            finite_in(&f("crack_angle_deg"), angle_deg, 0.0, 90.0, true, "must be in (0, 90] deg")?;
            let depth_ratio = required("crack_depth_ratio", d.crack_depth_ratio)?;
            let max = max_crack_depth_ratio(angle_deg);
            finite_below(
                &f("crack_depth_ratio"),
                depth_ratio,
                0.0,
                max,
                &format!(
                    "must be in [0, {max:.4}): below 1, and the crack tip short of the tooth's centre line (q sin(angle) < h_c) at crack_angle_deg = {angle_deg}"
                ),
            )?;
            Fault::Crack { depth_ratio, angle_deg }
        }
        DefectKind::Pitting => {
            let length_ratio = required("pit_length_ratio", d.pit_length_ratio)?;
            finite_in(&f("pit_length_ratio"), length_ratio, 0.0, 1.0, false, "must be in [0, 1]")?;
            if let Some(c) = d.pit_center_ratio {
                finite_in(&f("pit_center_ratio"), c, 0.0, 1.0, false, "must be in [0, 1]")?;
            }
            let width_ratio = d.pit_width_ratio.unwrap_or(DEFAULT_PIT_WIDTH_RATIO);
            finite_in(&f("pit_width_ratio"), width_ratio, 0.0, 1.0, true, "must be in (0, 1]")?;
            let depth_m = d.pit_depth_m.unwrap_or(DEFAULT_PIT_DEPTH_M);
            positive(&f("pit_depth_m"), depth_m)?;
            Fault::Pitting { length_ratio, center_ratio: d.pit_center_ratio, width_ratio, depth_m }
        }
        DefectKind::Broken => {
            let h = required("broken_height_ratio", d.broken_height_ratio)?;
            finite_in(&f("broken_height_ratio"), h, 0.0, 1.0, false, "must be in [0, 1]")?;
            Fault::Broken { height_ratio: h }
        }
        DefectKind::Missing => Fault::Broken { height_ratio: 1.0 },
        DefectKind::Eccentric => {
            let e = required("eccentricity_m", d.eccentricity_m)?;
            finite_in(
                &f("eccentricity_m"),
                e,
                0.0,
                MAX_ECCENTRICITY_M,
                false,
                "must be in [0, 1e-3] m",
            )?;
            Fault::Eccentric { eccentricity_m: e }
        }
    })
}

/// The stiffness kind's D: `size`, or eq. (9) from `modulus_ratio` and `depth_ratio`.
fn stiffness_size(i: usize, d: &DefectConfig) -> Result<f64, ConfigError> {
    let f = |x: &str| format!("defects.{i}.{x}");
    match (d.size, d.modulus_ratio, d.depth_ratio) {
        (Some(s), None, None) => {
            finite_below(
                &f("size"),
                s,
                0.0,
                1.0,
                "must be in [0, 1): 0 is sound, 1 would remove the tooth",
            )?;
            Ok(s)
        }
        (None, Some(er), Some(lr)) => {
            finite_in(&f("modulus_ratio"), er, 0.0, 1.0, true, "must be in (0, 1]")?;
            finite_below(&f("depth_ratio"), lr, 0.0, 1.0, "must be in [0, 1)")?;
            Ok(defect_size_from_ratios(er, lr))
        }
        _ => Err(ConfigError::BadReference {
            field: f("size"),
            value: format!("{:?}", d.size),
            reason: "give either `size`, or both `modulus_ratio` and `depth_ratio`".into(),
        }),
    }
}

/// Largest crack length over root thickness at `angle_deg` (exclusive): 1, or where the
/// crack tip reaches the centre line, `q sin(angle) = h_c`.
pub fn max_crack_depth_ratio(angle_deg: f64) -> f64 {
    (0.5 / angle_deg.to_radians().sin()).min(1.0)
}

/// The involute tooth of gear `g` for the Annex A beam: its own `tooth_geometry`, or a
/// standard tooth (dedendum 1.25) whose module follows from the base radius, with the
/// pressure angle and addendum of the first mesh the gear is in (20 deg and 1 without one).
/// Face width and modulus are 1: only ratios of this beam's stiffness are used.
pub fn tooth_geometry(cfg: &ModelConfig, g: usize) -> ToothGeometry {
    let gear = &cfg.gears[g];
    if let Some(geo) = &gear.tooth_geometry {
        return geo.clone();
    }
    let mesh = cfg.meshes.iter().find(|m| m.driving == gear.name || m.driven == gear.name);
    let (alpha_deg, addendum) =
        mesh.map_or((20.0, 1.0), |m| (m.pressure_angle_deg, m.addendum_factor));
    let module_m =
        2.0 * gear.base_radius_m / (f64::from(gear.teeth) * alpha_deg.to_radians().cos());
    ToothGeometry {
        pressure_angle_deg: alpha_deg,
        addendum_factor: addendum,
        dedendum_factor: STANDARD_DEDENDUM_FACTOR,
        youngs_modulus_pa: 1.0,
        ..ToothGeometry::standard(module_m, 1.0)
    }
}

/// The factor on the tooth's sound bending stiffness k0 of defect `d` (entry `i`).
pub fn bending_factor(cfg: &ModelConfig, i: usize, d: &Defect) -> Result<f64, ConfigError> {
    let teeth = cfg.gears[d.gear].teeth;
    let beam = || {
        let geo = tooth_geometry(cfg, d.gear);
        geo.validate(
            &format!("defects.{i} (the Annex A tooth of `{}`)", cfg.gears[d.gear].name),
            teeth,
        )
        .map(|()| geo)
    };
    Ok(match d.fault {
        Fault::Stiffness { size } => 1.0 - size,
        Fault::Crack { depth_ratio, angle_deg } => {
            let geo = beam()?;
            let h_c = annex_a::crack_start_half_thickness(&geo, teeth);
            let crack_line_m = h_c - 2.0 * h_c * depth_ratio * angle_deg.to_radians().sin();
            let sound = annex_a::tooth_stiffness_with(&geo, teeth, f64::INFINITY, f64::INFINITY);
            annex_a::tooth_stiffness_with(&geo, teeth, crack_line_m, f64::INFINITY) / sound
        }
        // Gone entirely: the tooth body stays, never touched; its spring is left as it was.
        Fault::Broken { height_ratio } if height_ratio > 0.0 && height_ratio < 1.0 => {
            let geo = beam()?;
            let (root, tip) = (annex_a::root_radius(&geo, teeth), annex_a::tip_radius(&geo, teeth));
            let left_m = tip - height_ratio * (tip - root);
            let sound = annex_a::tooth_stiffness_with(&geo, teeth, f64::INFINITY, f64::INFINITY);
            annex_a::tooth_stiffness_with(&geo, teeth, f64::INFINITY, left_m) / sound
        }
        Fault::Broken { .. } | Fault::Pitting { .. } | Fault::Eccentric { .. } => 1.0,
    })
}

/// The flank faults of mesh `mi` (driving gear `a`, driven `b`, zone of `contact_ratio`
/// base pitches, `path` when the base pitches agree), one per defect that acts on a flank of
/// one of its gears.
pub fn flank_faults(
    cfg: &ModelConfig,
    mi: usize,
    (a, b): (usize, usize),
    path: Option<PathOfContact>,
    contact_ratio: f64,
    defects: &[Defect],
) -> Result<Vec<FlankFault>, ConfigError> {
    let mut out = Vec::new();
    for (i, d) in defects.iter().enumerate() {
        if d.gear != a && d.gear != b {
            continue;
        }
        let driving = d.gear == a;
        let f = |x: &str| format!("defects.{i}.{x}");
        let needs_path = |field: &str, value: String, what: &str| ConfigError::BadReference {
            field: f(field),
            value,
            reason: format!(
                "{what} needs mesh {}'s path of contact: its gears must have equal base pitches (make the base radii proportional to the teeth counts)",
                mi + 1
            ),
        };
        let fault = |sigma_lo, sigma_hi, effect| FlankFault {
            driving,
            tooth: d.tooth,
            sigma_lo,
            sigma_hi,
            effect,
        };
        match d.fault {
            Fault::Pitting { length_ratio, center_ratio, width_ratio, depth_m }
                if length_ratio > 0.0 =>
            {
                // Position on the tooth's flank from its root end, as a fraction of the path:
                // the driving tooth rolls from its root (sigma = 0) to its tip, the driven one
                // from its tip to its root.
                let c = match (center_ratio, path) {
                    (Some(c), _) => c,
                    (None, Some(p)) => {
                        let from_start = p.pitch_point_pitches / contact_ratio;
                        if driving { from_start } else { 1.0 - from_start }
                    }
                    (None, None) => {
                        return Err(needs_path(
                            "pit_center_ratio",
                            "(absent)".into(),
                            "the default centre (the pitch point)",
                        ));
                    }
                };
                let room = 2.0 * c.min(1.0 - c);
                if length_ratio > room {
                    return Err(ConfigError::range(
                        f("pit_length_ratio"),
                        length_ratio,
                        format!(
                            "must be at most {room:.4} on mesh {}: the patch centred at {c:.4} of the flank must lie on it",
                            mi + 1
                        ),
                    ));
                }
                let mid = if driving { c } else { 1.0 - c };
                let half = 0.5 * length_ratio;
                let effect = if width_ratio >= 1.0 {
                    FlankEffect::Patch { separation_m: depth_m, pit: None }
                } else {
                    FlankEffect::Patch {
                        separation_m: 0.0,
                        pit: Some(Pit { width_ratio, depth_m }),
                    }
                };
                out.push(fault((mid - half) * contact_ratio, (mid + half) * contact_ratio, effect));
            }
            Fault::Broken { height_ratio } if height_ratio >= 1.0 => {
                out.push(fault(f64::NEG_INFINITY, f64::INFINITY, FlankEffect::NoContact));
            }
            Fault::Broken { height_ratio } if height_ratio > 0.0 => {
                let Some(p) = path else {
                    return Err(needs_path(
                        "broken_height_ratio",
                        height_ratio.to_string(),
                        "a broken tooth",
                    ));
                };
                let gear = &cfg.gears[d.gear];
                let ms = &cfg.meshes[mi];
                let alpha = ms.pressure_angle_deg.to_radians();
                let rb = gear.base_radius_m;
                let rp = rb / alpha.cos();
                let module_m = 2.0 * rp / f64::from(gear.teeth);
                let dedendum = gear
                    .tooth_geometry
                    .as_ref()
                    .map_or(STANDARD_DEDENDUM_FACTOR, |g| g.dedendum_factor);
                let tip = rp + ms.addendum_factor * module_m;
                let root = rp - dedendum * module_m;
                let left_m = tip - height_ratio * (tip - root);
                // Where the remaining tip circle cuts the line of action, from this gear's
                // base tangent point; below the base circle no involute is left.
                let x_left = (left_m * left_m - rb * rb).max(0.0).sqrt();
                let pitch = base_pitch_m(rb, gear.teeth);
                if left_m <= rb {
                    out.push(fault(f64::NEG_INFINITY, f64::INFINITY, FlankEffect::NoContact));
                } else if driving {
                    let cut = (x_left - p.start_m) / pitch;
                    out.push(fault(cut, f64::INFINITY, FlankEffect::NoContact));
                } else {
                    let cut = (p.tangents_m - x_left - p.start_m) / pitch;
                    out.push(fault(f64::NEG_INFINITY, cut, FlankEffect::NoContact));
                }
            }
            _ => {}
        }
    }
    Ok(out)
}

/// The severity of a defect as its kind measures it: D for `stiffness` (`size`, or from
/// `modulus_ratio` and `depth_ratio`), `crack_depth_ratio`, `pit_length_ratio`,
/// `broken_height_ratio`, 1 for `missing`, `eccentricity_m` for `eccentric`. 0 is a sound
/// tooth (a centred gear). The dataset's `fault_severity` label.
pub fn severity(d: &DefectConfig) -> f64 {
    match d.kind {
        DefectKind::Stiffness => d.size.unwrap_or_else(|| match (d.modulus_ratio, d.depth_ratio) {
            (Some(er), Some(lr)) => defect_size_from_ratios(er, lr),
            _ => 0.0,
        }),
        DefectKind::Crack => d.crack_depth_ratio.unwrap_or(0.0),
        DefectKind::Pitting => d.pit_length_ratio.unwrap_or(0.0),
        DefectKind::Broken => d.broken_height_ratio.unwrap_or(0.0),
        DefectKind::Missing => 1.0,
        DefectKind::Eccentric => d.eccentricity_m.unwrap_or(0.0),
    }
}

/// The centre offsets of kind `eccentric` with a non-zero offset: `(gear, e [m], phase
/// [rad])`, the phase `2 pi tooth / z` of the entry's 0-based tooth, in the convention of
/// [`super::scatter::MeshScatter::eccentricity_at`] (the drive flank moves by
/// `e sin(phi + phase)`).
pub fn eccentricities(cfg: &ModelConfig, defects: &[Defect]) -> Vec<(usize, f64, f64)> {
    defects
        .iter()
        .filter_map(|d| match d.fault {
            Fault::Eccentric { eccentricity_m } if eccentricity_m > 0.0 => {
                let z = f64::from(cfg.gears[d.gear].teeth);
                let phase = 2.0 * std::f64::consts::PI * d.tooth as f64 / z;
                Some((d.gear, eccentricity_m, phase))
            }
            _ => None,
        })
        .collect()
}

/// What a case's defects are, as labels: the kinds of its non-zero defects joined by `+` (in
/// config order), and the gear, 1-based tooth and severity of the first of them. All `None`
/// for a healthy case (no defect, or every severity 0).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct FaultLabels {
    /// `stiffness`, `crack`, `crack+pitting`, ...
    pub kind: Option<String>,
    /// Gear of the first defect.
    pub gear: Option<String>,
    /// Tooth of the first defect, 1-based.
    pub tooth: Option<u32>,
    /// Severity of the first defect ([`severity`]).
    pub severity: Option<f64>,
}

impl FaultLabels {
    /// The labels of `cfg`'s defects.
    pub fn of(cfg: &ModelConfig) -> Self {
        Self::of_defects(&cfg.defects)
    }

    /// The labels of these defects (a config's `defects`).
    pub fn of_defects(defects: &[DefectConfig]) -> Self {
        let faulty: Vec<&DefectConfig> = defects.iter().filter(|d| severity(d) > 0.0).collect();
        let Some(first) = faulty.first() else { return Self::default() };
        let kinds: Vec<&str> = faulty.iter().map(|d| d.kind.name()).collect();
        Self {
            kind: Some(kinds.join("+")),
            gear: Some(first.gear.clone()),
            tooth: Some(first.tooth),
            severity: Some(severity(first)),
        }
    }

    /// No defect of non-zero severity.
    pub fn healthy(&self) -> bool {
        self.kind.is_none()
    }
}

#[cfg(test)]
mod label_tests {
    use super::*;
    use crate::presets;

    #[test]
    fn labels_follow_the_kind_and_severity() {
        let healthy = presets::rig();
        assert!(FaultLabels::of(&healthy).healthy());
        let crack = presets::rig()
            .with_overrides(&["defects.0.kind=\"crack\"", "defects.0.crack_depth_ratio=0.3"])
            .unwrap();
        let l = FaultLabels::of(&crack);
        assert_eq!(l.kind.as_deref(), Some("crack"));
        assert_eq!((l.gear.as_deref(), l.tooth, l.severity), (Some("gear1"), Some(1), Some(0.3)));
        let mut two = presets::paper();
        two.defects[0].size = Some(0.4);
        two.defects.push(DefectConfig {
            gear: "gear2".into(),
            tooth: 3,
            kind: DefectKind::Missing,
            ..Default::default()
        });
        let l = FaultLabels::of(&two);
        assert_eq!(l.kind.as_deref(), Some("stiffness+missing"));
        assert_eq!(l.severity, Some(0.4));
    }
}
