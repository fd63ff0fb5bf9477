//! Meshes: validation of the `[[meshes]]` tables and their contact constants (Hertz K given or
//! derived, Lankarani-Nikravesh factor, gaps, base pitch of the pair counter), and, for gears
//! whose base pitches agree, their path of contact ([`super::involute`]: pitch point,
//! friction lever arms, contact ratio), the tip relief and the mesh damper; the flank
//! faults of its gears' defects ([`super::faults::flank_faults`]); and its gears'
//! manufacturing scatter along its line of action ([`super::scatter::MeshScatter`]).

use super::Warning;
use super::check::{finite_below, finite_in, non_negative, positive};
use super::faults::{self, Defect, FlankFault};
use super::gears::Gear;
use super::involute::{PathOfContact, base_pitch_m};
use super::scatter::MeshScatter;
use super::topology::Topology;
use crate::config::{DefectKind, MeshConfig, ModelConfig, ReliefShape};
use crate::error::ConfigError;

/// Base pitches of two meshing gears may differ by this fraction and still count as equal
/// (manufacturing rounding of radii given in millimetres).
const PITCH_MATCH: f64 = 1e-3;

/// A mesh with its contact constants.
#[derive(Debug, Clone)]
pub struct Mesh {
    /// Driving gear index.
    pub driving: usize,
    /// Driven gear index.
    pub driven: usize,
    /// Hertz stiffness K \[N/m^n\] (given or derived).
    pub hertz_k: f64,
    /// Exponent n.
    pub exponent: f64,
    /// Lankarani-Nikravesh factor `3 (1 - e^2) / 4`.
    pub ln_factor: f64,
    /// Floor on the approach velocity \[m/s\].
    pub approach_velocity_floor_m_s: f64,
    /// Onset approach speed below which a contact gets no Lankarani-Nikravesh term \[m/s\];
    /// `None`: every contact gets it.
    pub impact_threshold_m_s: Option<f64>,
    /// Contact ratio.
    pub contact_ratio: f64,
    /// Drive-flank gap \[m\].
    pub gap_m: f64,
    /// Coast-flank gap \[m\]; `None` when the coast flank is off.
    pub coast_gap_m: Option<f64>,
    /// Base pitch of the driving gear `2 pi R / z` \[m\]: the pair counter's unit.
    pub base_pitch_m: f64,
    /// The path of contact, when the gears' base pitches agree.
    pub path: Option<PathOfContact>,
    /// Tip relief, if any.
    pub relief: Option<Relief>,
    /// The mesh damper, if any.
    pub damping: Option<MeshDamping>,
    /// Coulomb friction coefficient on the drive flanks \[-\].
    pub friction: f64,
    /// Faults of its gears' flanks along the path of contact (pitting, broken and missing
    /// teeth); empty for sound gears.
    pub faults: Vec<FlankFault>,
    /// Its gears' manufacturing scatter along its line of action, if the model has one.
    pub scatter: Option<MeshScatter>,
}

/// Tip relief on both gears: the separation of a pair at roll position `sigma` (base pitches
/// from the start of its contact zone).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Relief {
    /// Relief at the tip C_a \[m\].
    pub amount_m: f64,
    /// Roll length of the relief from each end of the zone \[base pitches\].
    pub length_pitches: f64,
    /// Parabolic (`true`) or linear relief.
    pub parabolic: bool,
}

impl Relief {
    /// Separation \[m\] and its derivative by roll \[m per base pitch\] at `sigma` in a zone of
    /// `contact_ratio` pitches: the driven gear's tip relief near the entry, the driving
    /// gear's near the exit.
    ///
    /// Never inlined: inlined into the flank loop, its divisions were computed ahead of the
    /// `Option` test even without a relief, and their latency held every pair's evaluation
    /// up (a paper step 12 % slower).
    #[inline(never)]
    pub fn at(&self, sigma: f64, contact_ratio: f64) -> (f64, f64) {
        let l = self.length_pitches;
        // Roll distance into the relieved zone, in units of its length, and d/dsigma of it.
        let (x, dx) = if sigma < l {
            ((l - sigma) / l, -1.0 / l)
        } else if sigma > contact_ratio - l {
            ((sigma - (contact_ratio - l)) / l, 1.0 / l)
        } else {
            return (0.0, 0.0);
        };
        if self.parabolic {
            (self.amount_m * x * x, self.amount_m * 2.0 * x * dx)
        } else {
            // Linear, with its start rounded by a parabola over the first ROUNDING of the
            // relief (value and slope continuous), as ground reliefs are.
            let b = LINEAR_RELIEF_ROUNDING;
            let scale = self.amount_m / (1.0 - 0.5 * b);
            if x < b {
                (scale * x * x / (2.0 * b), scale * x / b * dx)
            } else {
                (scale * (x - 0.5 * b), scale * dx)
            }
        }
    }
}

/// Fraction of a linear relief's length over which its start is rounded (a parabola meeting
/// the straight relief with equal slope), so the relief's reaction on the hub does not jump
/// where the relief begins.
pub const LINEAR_RELIEF_ROUNDING: f64 = 0.2;

/// A viscous damper on the line of action between the two hubs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MeshDamping {
    /// Damping ratio zeta \[-\].
    pub ratio: f64,
    /// Equivalent mass of the two hubs on the line of action
    /// `1 / (R_a^2 / I_a + R_b^2 / I_b)` \[kg\].
    pub equivalent_mass_kg: f64,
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

/// Validates and resolves every mesh (its gears already built, `gears`, with their
/// scatter); pushes a warning for base pitches that differ.
pub fn build_meshes(
    cfg: &ModelConfig,
    topo: &Topology,
    defects: &[Defect],
    gears: &[Gear],
    warnings: &mut Vec<Warning>,
) -> Result<Vec<Mesh>, ConfigError> {
    let mut meshes = Vec::new();
    for (i, ms) in cfg.meshes.iter().enumerate() {
        let f = |x: &str| format!("meshes.{i}.{x}");
        let a = topo.gear(&f("driving"), &ms.driving)?;
        let b = topo.gear(&f("driven"), &ms.driven)?;
        if a == b {
            return Err(ConfigError::BadReference {
                field: f("driven"),
                value: ms.driven.clone(),
                reason: "a gear cannot mesh with itself".into(),
            });
        }
        check_contact_law(&f, ms)?;
        let (ga, gb) = (&cfg.gears[a], &cfg.gears[b]);
        let (pa, pb) =
            (base_pitch_m(ga.base_radius_m, ga.teeth), base_pitch_m(gb.base_radius_m, gb.teeth));
        let consistent = ((pa - pb) / pa).abs() <= PITCH_MATCH;
        if !consistent {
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
        positive(&f("addendum_factor"), ms.addendum_factor)?;
        let path = consistent.then(|| {
            PathOfContact::involute(
                (ga.base_radius_m, ga.teeth),
                (gb.base_radius_m, gb.teeth),
                ms.pressure_angle_deg,
                ms.addendum_factor,
            )
        });
        let needs_path = |field: &str, what: &str| ConfigError::BadReference {
            field: f(field),
            value: what.to_string(),
            reason: format!(
                "needs the path of contact, so gears `{}` and `{}` must have equal base pitches ({:.3} vs {:.3} mm): make the base radii proportional to the teeth counts",
                ms.driving,
                ms.driven,
                pa * 1e3,
                pb * 1e3
            ),
        };
        let contact_ratio = match (ms.contact_ratio, path) {
            (Some(c), _) => c,
            (None, Some(p)) => p.contact_ratio,
            (None, None) => return Err(needs_path("contact_ratio", "(absent)")),
        };
        check_contact_ratio(&f("contact_ratio"), contact_ratio, ga.teeth.min(gb.teeth))?;
        if let Some(p) = path.filter(|p| !(p.start_m > 0.0 && p.contact_ratio >= 1.0)) {
            return Err(ConfigError::range(
                f("addendum_factor"),
                ms.addendum_factor,
                format!(
                    "gives a path of contact that starts at {:.3} mm from the base tangent point with contact ratio {:.3}: the tips must fit inside the other gear's base circle and the contact ratio reach 1",
                    p.start_m * 1e3,
                    p.contact_ratio
                ),
            ));
        }
        non_negative(&f("gap_m"), ms.gap_m)?;
        non_negative(&f("coast_gap_m"), ms.coast_gap_m)?;
        finite_below(
            &f("friction_coefficient"),
            ms.friction_coefficient,
            0.0,
            1.0,
            "must be in [0, 1)",
        )?;
        if ms.friction_coefficient > 0.0 && path.is_none() {
            return Err(needs_path("friction_coefficient", &ms.friction_coefficient.to_string()));
        }
        finite_below(
            &f("mesh_damping_ratio"),
            ms.mesh_damping_ratio,
            0.0,
            2.0,
            "must be in [0, 2)",
        )?;
        let relief = relief(&f, ms, contact_ratio)?;
        let (ia, ib) = (ga.inertia_kg_m2, gb.inertia_kg_m2);
        let k = ms.hertz_k.unwrap_or_else(|| {
            derived_hertz_k(
                ms.youngs_modulus_pa,
                ms.poisson,
                ms.pressure_angle_deg,
                ga.base_radius_m,
                gb.base_radius_m,
            )
        });
        meshes.push(Mesh {
            driving: a,
            driven: b,
            hertz_k: k,
            exponent: ms.exponent,
            ln_factor: 0.75 * (1.0 - ms.restitution * ms.restitution),
            approach_velocity_floor_m_s: ms.approach_velocity_floor_m_s,
            impact_threshold_m_s: ms.impact_threshold_m_s,
            contact_ratio,
            gap_m: ms.gap_m,
            coast_gap_m: ms.coast_flank.then_some(ms.coast_gap_m),
            base_pitch_m: pa,
            path,
            relief,
            damping: (ms.mesh_damping_ratio > 0.0).then(|| MeshDamping {
                ratio: ms.mesh_damping_ratio,
                equivalent_mass_kg: 1.0
                    / (ga.base_radius_m.powi(2) / ia + gb.base_radius_m.powi(2) / ib),
            }),
            friction: ms.friction_coefficient,
            faults: faults::flank_faults(cfg, i, (a, b), path, contact_ratio, defects)?,
            scatter: mesh_scatter(cfg, i, ms, (&gears[a], &gears[b]), path, contact_ratio)?,
        });
    }
    Ok(meshes)
}

/// Mesh `i`'s view of its gears' scatter. The pitch and profile deviations lie along the path
/// of contact, which needs equal base pitches: a model with scatter whose mesh has none is an
/// error.
fn mesh_scatter(
    cfg: &ModelConfig,
    i: usize,
    ms: &MeshConfig,
    (ga, gb): (&Gear, &Gear),
    path: Option<PathOfContact>,
    contact_ratio: f64,
) -> Result<Option<MeshScatter>, ConfigError> {
    let (Some(a), Some(b)) = (&ga.scatter, &gb.scatter) else { return Ok(None) };
    let scatter_on = cfg.scatter.as_ref().is_some_and(|s| s.enabled);
    if path.is_none() && !scatter_on {
        // The draws are an eccentric gear's: name its entry.
        let d = cfg
            .defects
            .iter()
            .position(|d| {
                d.kind == DefectKind::Eccentric && [&ga.name, &gb.name].contains(&&d.gear)
            })
            .unwrap_or(0);
        return Err(ConfigError::BadReference {
            field: format!("defects.{d}.kind"),
            value: "eccentric".into(),
            reason: format!(
                "an eccentric gear needs the path of contact of mesh {} (`{}` with `{}`), whose base pitches differ: make the base radii proportional to the teeth counts (e.g. the `rig` preset)",
                i + 1,
                ms.driving,
                ms.driven
            ),
        });
    }
    if path.is_none() {
        return Err(ConfigError::BadReference {
            field: "scatter.enabled".into(),
            value: "true".into(),
            reason: format!(
                "manufacturing scatter needs the path of contact of mesh {} (`{}` with `{}`), whose base pitches differ; the module of these gears is not defined: make the base radii proportional to the teeth counts (e.g. the `rig` preset) or set scatter.enabled = false",
                i + 1,
                ms.driving,
                ms.driven
            ),
        });
    }
    Ok(Some(MeshScatter::new(a, b, ms.pressure_angle_deg, contact_ratio)))
}

fn check_contact_ratio(field: &str, eps: f64, fewest_teeth: u32) -> Result<(), ConfigError> {
    finite_in(field, eps, 1.0, 3.0, false, "must be in [1, 3]")?;
    let fewest = f64::from(fewest_teeth);
    if eps + 1.0 > fewest {
        return Err(ConfigError::range(
            field,
            eps,
            format!(
                "must be below (fewest teeth - 1) = {} so a tooth is in one pair at a time",
                fewest - 1.0
            ),
        ));
    }
    Ok(())
}

/// The tip relief of a mesh, checked against its contact ratio.
fn relief(
    f: &dyn Fn(&str) -> String,
    ms: &MeshConfig,
    contact_ratio: f64,
) -> Result<Option<Relief>, ConfigError> {
    let Some(r) = &ms.tip_relief else { return Ok(None) };
    positive(&f("tip_relief.amount_m"), r.amount_m)?;
    finite_in(
        &f("tip_relief.length_pitches"),
        r.length_pitches,
        0.0,
        0.5 * contact_ratio,
        true,
        &format!("must be in (0, contact_ratio / 2 = {:.4}] base pitches", 0.5 * contact_ratio),
    )?;
    Ok(Some(Relief {
        amount_m: r.amount_m,
        length_pitches: r.length_pitches,
        parabolic: r.shape == ReliefShape::Parabolic,
    }))
}

/// The contact-law values of one mesh.
fn check_contact_law(f: &dyn Fn(&str) -> String, ms: &MeshConfig) -> Result<(), ConfigError> {
    if let Some(k) = ms.hertz_k {
        positive(&f("hertz_k"), k)?;
    }
    positive(&f("youngs_modulus_pa"), ms.youngs_modulus_pa)?;
    finite_below(&f("poisson"), ms.poisson, 0.0, 0.5, "must be in [0, 0.5)")?;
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
    if let Some(v) = ms.impact_threshold_m_s {
        non_negative(&f("impact_threshold_m_s"), v)?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn relief_starts_at_its_amount_and_vanishes_after_its_length() {
        for parabolic in [false, true] {
            let r = Relief { amount_m: 60e-6, length_pitches: 0.6, parabolic };
            assert_eq!(r.at(0.0, 1.6).0, 60e-6);
            assert_eq!(r.at(0.6, 1.6), (0.0, 0.0));
            assert_eq!(r.at(0.8, 1.6), (0.0, 0.0));
            assert!((r.at(1.6, 1.6).0 - 60e-6).abs() < 1e-18);
            // The derivative is the slope of the separation (central difference).
            for sigma in [0.1, 0.3, 1.2, 1.5] {
                let h = 1e-7;
                let num = (r.at(sigma + h, 1.6).0 - r.at(sigma - h, 1.6).0) / (2.0 * h);
                assert!((num - r.at(sigma, 1.6).1).abs() < 1e-9 * 60e-6 / h.sqrt(), "{sigma}");
            }
        }
    }
}
