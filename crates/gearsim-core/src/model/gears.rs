//! Gears and their teeth: validation of the gear tables, each tooth's bending stiffness after
//! defects (the factor of each fault kind, [`super::faults::bending_factor`]) and the
//! manufacturing scatter ([`super::scatter`]) with the centre offsets of eccentric gears, and
//! the watched tooth behind the `defect_tooth_*` signals.

use super::check::{finite_below, non_negative, positive};
use super::faults::{self, Defect};
use super::scatter::{self, GearScatter};
use super::topology::{MOTOR_NODE, Topology};
use crate::config::{GearConfig, ModelConfig, ToothStiffnessSource};
use crate::error::ConfigError;

/// A gear with its teeth.
#[derive(Debug, Clone)]
pub struct Gear {
    /// Name (signal prefix).
    pub name: String,
    /// Chain index.
    pub chain: usize,
    /// DOF within the chain.
    pub dof: usize,
    /// Base radius R \[m\].
    pub base_radius_m: f64,
    /// Tooth mass m \[kg\].
    pub tooth_mass_kg: f64,
    /// Tooth damping c \[N s/m\].
    pub tooth_damping_n_s_m: f64,
    /// Bending stiffness of each tooth after defects and manufacturing scatter \[N/m\], tooth
    /// 0 first.
    pub tooth_stiffness_n_m: Vec<f64>,
    /// The gear's manufacturing scatter (its draws), if the model has one.
    pub scatter: Option<GearScatter>,
}

impl Gear {
    /// Number of teeth.
    pub fn teeth(&self) -> usize {
        self.tooth_stiffness_n_m.len()
    }

    /// Each tooth's `w^2 = k / m` on its own bending spring \[rad^2/s^2\], tooth 0 first: what
    /// the step must resolve ([`super::MAX_TOOTH_OMEGA_DT`]).
    pub fn tooth_omega_sq(&self) -> impl Iterator<Item = f64> + '_ {
        self.tooth_stiffness_n_m.iter().map(|k| k / self.tooth_mass_kg)
    }

    /// Each tooth's bending stiffness before the manufacturing scatter (after defects)
    /// \[N/m\]: [`Self::tooth_stiffness_n_m`] for a gear without scatter.
    pub fn unscattered_stiffness_n_m(&self) -> &[f64] {
        self.scatter.as_ref().map_or(&self.tooth_stiffness_n_m, |s| &s.unscattered_stiffness_n_m)
    }
}

/// k0 of a sound tooth of a (validated) gear: as given, or from Annex A.
pub fn sound_tooth_stiffness(g: &GearConfig) -> f64 {
    match (&g.tooth_stiffness, &g.tooth_geometry) {
        (ToothStiffnessSource::AnnexA, Some(geo)) => crate::annex_a::tooth_stiffness(geo, g.teeth),
        _ => g.tooth_stiffness_n_m,
    }
}

/// Checks every `[\[gears\]]` table on its own (names unique and not `motor`, counts, positive
/// physical values, Annex A geometry when asked for).
pub fn check_gears(cfg: &ModelConfig) -> Result<(), ConfigError> {
    if cfg.gears.is_empty() {
        return Err(ConfigError::range("gears", "[]", "at least one gear is required"));
    }
    for (i, g) in cfg.gears.iter().enumerate() {
        let f = |s: &str| format!("gears.{i}.{s}");
        if g.name.is_empty()
            || g.name == MOTOR_NODE
            || cfg.gears[..i].iter().any(|o| o.name == g.name)
        {
            return Err(ConfigError::BadReference {
                field: f("name"),
                value: g.name.clone(),
                reason:
                    "gear names must be non-empty, unique (among gears and rotors) and not `motor`"
                        .into(),
            });
        }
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
        match (g.tooth_damping_n_s_m, g.tooth_damping_ratio) {
            (Some(c), None) => non_negative(&f("tooth_damping_n_s_m"), c)?,
            (None, Some(z)) => {
                finite_below(&f("tooth_damping_ratio"), z, 0.0, 1.0, "must be in [0, 1)")?
            }
            _ => {
                return Err(ConfigError::BadReference {
                    field: f("tooth_damping_n_s_m"),
                    value: format!(
                        "{:?} and ratio {:?}",
                        g.tooth_damping_n_s_m, g.tooth_damping_ratio
                    ),
                    reason: "give exactly one of `tooth_damping_n_s_m` and `tooth_damping_ratio`"
                        .into(),
                });
            }
        }
    }
    Ok(())
}

/// Tooth damping c \[N s/m\] of a validated gear: as given, or `2 zeta sqrt(k0 m)` of its sound
/// tooth (a defect leaves the damping of the tooth's material as it is).
pub fn tooth_damping_n_s_m(g: &GearConfig) -> f64 {
    match (g.tooth_damping_n_s_m, g.tooth_damping_ratio) {
        (Some(c), _) => c,
        (None, Some(z)) => 2.0 * z * (sound_tooth_stiffness(g) * g.tooth_mass_kg).sqrt(),
        (None, None) => 0.0,
    }
}

/// The gears with every tooth's stiffness (defects, then the manufacturing scatter applied)
/// and the watched tooth `(gear, tooth)`: the first defect's, or tooth 1 of the first gear.
pub fn build_gears(
    cfg: &ModelConfig,
    topo: &Topology,
    defects: &[Defect],
) -> Result<(Vec<Gear>, (usize, usize)), ConfigError> {
    let mut gears: Vec<Gear> = cfg
        .gears
        .iter()
        .enumerate()
        .map(|(i, g)| Gear {
            name: g.name.clone(),
            chain: topo.node_chain[i + 1],
            dof: topo.node_dof[i + 1],
            base_radius_m: g.base_radius_m,
            tooth_mass_kg: g.tooth_mass_kg,
            tooth_damping_n_s_m: tooth_damping_n_s_m(g),
            tooth_stiffness_n_m: vec![sound_tooth_stiffness(g); g.teeth as usize],
            scatter: None,
        })
        .collect();
    for (i, d) in defects.iter().enumerate() {
        gears[d.gear].tooth_stiffness_n_m[d.tooth] *= faults::bending_factor(cfg, i, d)?;
    }
    let stiffness: Vec<Vec<f64>> = gears.iter().map(|g| g.tooth_stiffness_n_m.clone()).collect();
    for (gear, draws) in gears.iter_mut().zip(scatter::draw_gears(cfg, &stiffness)?) {
        if let Some(d) = draws {
            gear.tooth_stiffness_n_m = d.scattered_stiffness_n_m();
            gear.scatter = Some(d);
        }
    }
    // An eccentric gear moves the flanks of both gears of each of its meshes through the
    // scatter's offsets; without scatter every gear gets ideal draws (all zero, its stiffness
    // as it is), so a mesh always sees two.
    let eccentric = faults::eccentricities(cfg, defects);
    if !eccentric.is_empty() {
        for (g, gear) in gears.iter_mut().enumerate() {
            if gear.scatter.is_none() {
                let geo = scatter::geometry_of(cfg, g);
                gear.scatter = Some(GearScatter::ideal(geo, &gear.tooth_stiffness_n_m));
            }
        }
    }
    for (g, e_m, phase_rad) in eccentric {
        gears[g].scatter.as_mut().expect("given above").add_eccentricity(e_m, phase_rad);
    }
    Ok((gears, defects.first().map_or((0, 0), |d| (d.gear, d.tooth))))
}
