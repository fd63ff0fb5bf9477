//! Meshes: validation of the `[\[meshes\]]` tables and their contact constants (Hertz K given or
//! derived, Lankarani-Nikravesh factor, gaps, base pitch of the pair counter).

use super::Warning;
use super::check::{finite_below, finite_in, non_negative, positive};
use super::topology::Topology;
use crate::config::{MeshConfig, ModelConfig};
use crate::error::ConfigError;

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
    /// Contact ratio.
    pub contact_ratio: f64,
    /// Drive-flank gap \[m\].
    pub gap_m: f64,
    /// Coast-flank gap \[m\]; `None` when the coast flank is off.
    pub coast_gap_m: Option<f64>,
    /// Base pitch of the driving gear `2 pi R / z` \[m\]: the pair counter's unit.
    pub base_pitch_m: f64,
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

/// Base pitch `2 pi R / z` of a gear \[m\].
pub fn base_pitch_m(base_radius_m: f64, teeth: u32) -> f64 {
    2.0 * std::f64::consts::PI * base_radius_m / f64::from(teeth)
}

/// Validates and resolves every mesh; pushes a warning for base pitches that differ.
pub fn build_meshes(
    cfg: &ModelConfig,
    topo: &Topology,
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
        let (za, zb) = (cfg.gears[a].teeth, cfg.gears[b].teeth);
        finite_in(&f("contact_ratio"), ms.contact_ratio, 1.0, 3.0, false, "must be in [1, 3]")?;
        let fewest = f64::from(za.min(zb));
        if ms.contact_ratio + 1.0 > fewest {
            return Err(ConfigError::range(
                f("contact_ratio"),
                ms.contact_ratio,
                format!(
                    "must be below (fewest teeth - 1) = {} so a tooth is in one pair at a time",
                    fewest - 1.0
                ),
            ));
        }
        non_negative(&f("gap_m"), ms.gap_m)?;
        non_negative(&f("coast_gap_m"), ms.coast_gap_m)?;
        let (ra, rb) = (cfg.gears[a].base_radius_m, cfg.gears[b].base_radius_m);
        let (pa, pb) = (base_pitch_m(ra, za), base_pitch_m(rb, zb));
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
    Ok(meshes)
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
    positive(&f("approach_velocity_floor_m_s"), ms.approach_velocity_floor_m_s)
}
