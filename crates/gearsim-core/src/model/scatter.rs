//! Manufacturing scatter (docs/model.md, "Manufacturing scatter"): how one physical unit's
//! gears deviate from the ideal. This module owns
//!
//! * the ISO 1328 tolerances of a gear at a grade ([`IsoTolerances::iso1328`]) and the
//!   validation of `[scatter]`;
//! * the draws of every gear ([`GearScatter`]): a bending-stiffness factor per tooth, the
//!   cumulative pitch deviation of each tooth, the profile deviation of each tooth's two flanks
//!   and the eccentricity of the gear's centre. Each component of each gear has its own random
//!   stream, keyed by `(seed, gear index, component)` ([`stream`]), so adding a gear or a
//!   component does not reshuffle the others;
//! * what the draws are along one mesh's line of action ([`MeshScatter`]): per-tooth offsets
//!   laid out at model build, evaluated in the pair loop
//!   (`solver::contact::for_each_flank`, so both integrators see them) without allocating.
//!
//! Sign convention (that of `solver::contact`): an offset is added to a flank's penetration,
//! so a positive offset makes the flanks meet earlier. A tooth ahead of its ideal place (in its
//! gear's direction of rotation) closes the drive flank and opens the coast flank on the
//! driving gear, the other way round on the driven gear; a profile deviation counts positive
//! for excess material; an eccentric centre moves the whole gear.

use super::check::{finite_in, non_negative};
use crate::config::{ModelConfig, ScatterConfig};
use crate::error::ConfigError;
use crate::rng;

/// Largest bending-stiffness coefficient of variation: with the normal deviate truncated at
/// 4, every factor stays at or above 0.2.
pub const MAX_STIFFNESS_CV: f64 = 0.2;
/// The normal deviate of the stiffness factor is truncated at this many standard deviations,
/// so that a factor can never reach zero.
pub const STIFFNESS_TRUNCATION: f64 = 4.0;
/// Highest harmonic of the long-wave (index) part of the cumulative pitch deviation, in
/// orders of the gear's rotation: a smooth, once-per-revolution dominated walk.
pub const LONG_WAVE_HARMONICS: usize = 3;
/// Finest and coarsest ISO 1328-1 accuracy grades.
pub const ISO_GRADES: (u32, u32) = (0, 12);
/// The range of module \[m\] and reference diameter \[m\] over which ISO 1328-1 gives its
/// formulas.
pub const ISO_RANGE_M: ((f64, f64), (f64, f64)) = ((0.5e-3, 70e-3), (5e-3, 10.0));

/// The tolerances a gear is drawn to \[m\]: ISO 1328's for its grade and size, or the
/// values given in `[scatter]`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IsoTolerances {
    /// Single pitch tolerance f_pt on the reference circle \[m\].
    pub single_pitch_m: f64,
    /// Total cumulative pitch tolerance F_p on the reference circle \[m\].
    pub cumulative_pitch_m: f64,
    /// Total profile tolerance F_alpha \[m\].
    pub profile_m: f64,
    /// Profile slope tolerance f_Halpha \[m\] (its share of F_alpha).
    pub profile_slope_m: f64,
    /// Profile form tolerance f_falpha \[m\] (its share of F_alpha).
    pub profile_form_m: f64,
    /// Radial run-out tolerance F_r \[m\].
    pub runout_m: f64,
}

impl IsoTolerances {
    /// ISO 1328-1:1995 (and, for the run-out, ISO 1328-2:1997 Annex B) at grade `grade` for
    /// module `module_m` and reference diameter `diameter_m`: the grade-5 formulas in
    /// micrometres with m and d in millimetres, times `sqrt(2)^(grade - 5)`, unrounded (the
    /// standard's tables round them at the means of its size ranges):
    ///
    /// * `f_pt = 0.3 (m + 0.4 sqrt(d)) + 4`
    /// * `F_p = 0.3 m + 1.25 sqrt(d) + 7`
    /// * `F_alpha = 3.2 sqrt(m) + 0.22 sqrt(d) + 0.7`, with its slope and form parts
    ///   `f_Halpha = 2 sqrt(m) + 0.14 sqrt(d) + 0.5`, `f_falpha = 2.5 sqrt(m) + 0.17 sqrt(d) + 0.5`
    ///   (ISO 1328-1 Annex B)
    /// * `F_r = 0.8 F_p`
    pub fn iso1328(module_m: f64, diameter_m: f64, grade: u32) -> Self {
        let (m, d) = (module_m * 1e3, diameter_m * 1e3);
        let step = 2f64.powf(0.5 * (f64::from(grade) - 5.0));
        let um = |v: f64| v * step * 1e-6;
        let (sm, sd) = (m.sqrt(), d.sqrt());
        let fp = 0.3 * m + 1.25 * sd + 7.0;
        Self {
            single_pitch_m: um(0.3 * (m + 0.4 * sd) + 4.0),
            cumulative_pitch_m: um(fp),
            profile_m: um(3.2 * sm + 0.22 * sd + 0.7),
            profile_slope_m: um(2.0 * sm + 0.14 * sd + 0.5),
            profile_form_m: um(2.5 * sm + 0.17 * sd + 0.5),
            runout_m: um(0.8 * fp),
        }
    }

    /// These tolerances with the values given in `[scatter]` in their place; a given F_alpha
    /// keeps the grade's split into slope and form.
    fn with_overrides(self, cfg: &ScatterConfig) -> Self {
        let profile_m = cfg.profile_m.unwrap_or(self.profile_m);
        let share = if self.profile_m > 0.0 { profile_m / self.profile_m } else { 0.0 };
        Self {
            single_pitch_m: cfg.single_pitch_m.unwrap_or(self.single_pitch_m),
            cumulative_pitch_m: cfg.cumulative_pitch_m.unwrap_or(self.cumulative_pitch_m),
            profile_m,
            profile_slope_m: self.profile_slope_m * share,
            profile_form_m: self.profile_form_m * share,
            runout_m: cfg.runout_m.unwrap_or(self.runout_m),
        }
    }

    /// Standard deviation of the single pitch deviations \[m\]: `f_pt / 3`, the tolerance as
    /// the 3 sigma of a capable process; the largest of a gear's 20 to 30 deviations then
    /// averages 0.67 to 0.76 f_pt: a gear of this grade.
    pub fn single_pitch_sigma_m(&self) -> f64 {
        self.single_pitch_m / 3.0
    }

    /// Size of the index (non-eccentric) part of the cumulative pitch deviation \[m\]:
    /// `sqrt(F_p^2 - F_r^2)`. ISO measures F_p about the datum axis, so it holds the 2 e = F_r
    /// that the eccentricity gives; the two add in quadrature to about F_p.
    pub fn index_pitch_m(&self) -> f64 {
        (self.cumulative_pitch_m.powi(2) - self.runout_m.powi(2)).max(0.0).sqrt()
    }

    /// Eccentricity of the gear's centre \[m\]: half the radial run-out.
    pub fn eccentricity_m(&self) -> f64 {
        0.5 * self.runout_m
    }
}

/// The profile deviation of one flank over its active profile, `x` from the root end (0) to
/// the tip end (1): `slope (x - 1/2) + form (4 (x - 1/2)^2 - 1/3)`, a slope deviation (peak
/// to peak `|slope|`) and a parabolic form deviation (peak to peak `|form|`), each of mean
/// zero over the profile so that it does not move the tooth as a whole (the pitch
/// deviations do that).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct FlankProfile {
    /// Slope deviation over the active profile \[m\].
    pub slope_m: f64,
    /// Form (barrel positive) deviation \[m\].
    pub form_m: f64,
}

impl FlankProfile {
    /// The deviation \[m\] and its derivative by `x` \[m\] at `x`; constant beyond the active
    /// profile (frozen pairs may roll past it).
    #[inline]
    pub fn at(&self, x: f64) -> (f64, f64) {
        let inside = (0.0..=1.0).contains(&x);
        let u = x.clamp(0.0, 1.0) - 0.5;
        let value = self.slope_m * u + self.form_m * (4.0 * u * u - 1.0 / 3.0);
        let slope = if inside { self.slope_m + 8.0 * self.form_m * u } else { 0.0 };
        (value, slope)
    }
}

/// One gear's draws.
#[derive(Debug, Clone, PartialEq)]
pub struct GearScatter {
    /// The tolerances drawn to.
    pub tolerances: IsoTolerances,
    /// Module `2 R_b / (z cos alpha)` \[m\] and reference diameter `m z` \[m\] the grade's
    /// tolerances were taken at.
    pub module_m: f64,
    /// Reference diameter \[m\].
    pub diameter_m: f64,
    /// Pressure angle \[rad\] (of the gear's first mesh; 20 degrees without one).
    pub pressure_angle_rad: f64,
    /// Factor on each tooth's bending stiffness \[-\], `1 + cv N(0, 1)` (N truncated at 4).
    pub stiffness_factor: Vec<f64>,
    /// Each tooth's bending stiffness after defects, before this scatter \[N/m\]: what the
    /// exact-split integrator builds its tooth classes on (the scatter is a correction there).
    pub unscattered_stiffness_n_m: Vec<f64>,
    /// Cumulative pitch deviation of each tooth on the reference circle \[m\], positive ahead
    /// in the gear's direction of rotation, mean zero over the gear (the eccentricity's share
    /// not included: that is [`Self::eccentricity_m`]).
    pub pitch_m: Vec<f64>,
    /// Profile deviations of each tooth's `[leading, trailing]` flank (leading: the flank
    /// that faces the direction of rotation).
    pub profile: Vec<[FlankProfile; 2]>,
    /// Offset of the gear's centre from its axis \[m\].
    pub eccentricity_m: f64,
    /// Angle of the offset \[rad\]: the eccentricity moves the drive flank of each of the
    /// gear's meshes by `e sin(phi + phase)` along its line of action.
    pub eccentricity_phase_rad: f64,
}

/// The seed of component `component` (`stiffness`, `pitch`, `profile`, `eccentricity`) of
/// gear `gear` in unit `seed`.
pub fn stream(seed: u64, gear: usize, component: &str) -> u64 {
    rng::stream_seed(seed, &format!("scatter/gear{gear}/{component}"))
}

impl GearScatter {
    /// Draws gear `gear` (0-based; its teeth's stiffness after defects `stiffness_n_m`, one
    /// per tooth) of unit `cfg.seed` to `tolerances`.
    pub fn draw(
        cfg: &ScatterConfig,
        gear: usize,
        geometry: GearGeometry,
        tolerances: IsoTolerances,
        stiffness_n_m: &[f64],
    ) -> Self {
        let z = stiffness_n_m.len();
        let mut g = rng::GaussianRng::new(stream(cfg.seed, gear, "stiffness"));
        let stiffness_factor: Vec<f64> = (0..z)
            .map(|_| {
                let n = g.next_gaussian().clamp(-STIFFNESS_TRUNCATION, STIFFNESS_TRUNCATION);
                1.0 + cfg.tooth_stiffness_cv * n
            })
            .collect();
        let pitch_m = draw_pitch(stream(cfg.seed, gear, "pitch"), z, &tolerances);
        let mut g = rng::GaussianRng::new(stream(cfg.seed, gear, "profile"));
        let (s_slope, s_form) = (tolerances.profile_slope_m / 3.0, tolerances.profile_form_m / 3.0);
        let mut flank = || FlankProfile {
            slope_m: s_slope * g.next_gaussian(),
            form_m: s_form * g.next_gaussian(),
        };
        let profile: Vec<[FlankProfile; 2]> = (0..z).map(|_| [flank(), flank()]).collect();
        let mut u = rng::Xoshiro256StarStar::seed_from_u64(stream(cfg.seed, gear, "eccentricity"));
        let eccentricity_phase_rad = 2.0 * std::f64::consts::PI * u.next_f64();
        Self {
            tolerances,
            module_m: geometry.module_m,
            diameter_m: geometry.module_m * z as f64,
            pressure_angle_rad: geometry.pressure_angle_rad,
            stiffness_factor,
            unscattered_stiffness_n_m: stiffness_n_m.to_vec(),
            pitch_m,
            profile,
            eccentricity_m: tolerances.eccentricity_m(),
            eccentricity_phase_rad,
        }
    }

    /// A gear without deviations (every tolerance 0, no stiffness scatter): what a model
    /// without scatter gets for a gear whose centre a fault moves ([`Self::add_eccentricity`]).
    pub fn ideal(geometry: GearGeometry, stiffness_n_m: &[f64]) -> Self {
        let z = stiffness_n_m.len();
        Self {
            tolerances: IsoTolerances {
                single_pitch_m: 0.0,
                cumulative_pitch_m: 0.0,
                profile_m: 0.0,
                profile_slope_m: 0.0,
                profile_form_m: 0.0,
                runout_m: 0.0,
            },
            module_m: geometry.module_m,
            diameter_m: geometry.module_m * z as f64,
            pressure_angle_rad: geometry.pressure_angle_rad,
            stiffness_factor: vec![1.0; z],
            unscattered_stiffness_n_m: stiffness_n_m.to_vec(),
            pitch_m: vec![0.0; z],
            profile: vec![[FlankProfile::default(); 2]; z],
            eccentricity_m: 0.0,
            eccentricity_phase_rad: 0.0,
        }
    }

    /// Adds a centre offset `e_m` at phase `phase_rad` to the drawn one: the two offsets add
    /// as vectors, `e sin(phi + p) = e1 sin(phi + p1) + e2 sin(phi + p2)`.
    pub fn add_eccentricity(&mut self, e_m: f64, phase_rad: f64) {
        let (s1, c1) = self.eccentricity_phase_rad.sin_cos();
        let (s2, c2) = phase_rad.sin_cos();
        let (x, y) = (self.eccentricity_m * c1 + e_m * c2, self.eccentricity_m * s1 + e_m * s2);
        self.eccentricity_m = x.hypot(y);
        self.eccentricity_phase_rad = y.atan2(x);
    }

    /// Each tooth's bending stiffness with the scatter \[N/m\].
    pub fn scattered_stiffness_n_m(&self) -> Vec<f64> {
        self.unscattered_stiffness_n_m
            .iter()
            .zip(&self.stiffness_factor)
            .map(|(k, f)| k * f)
            .collect()
    }
}

/// A gear's module and pressure angle, as the scatter reads them.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GearGeometry {
    /// Module `2 R_b / (z cos alpha)` \[m\].
    pub module_m: f64,
    /// Pressure angle \[rad\].
    pub pressure_angle_rad: f64,
}

/// Standard deviations of the long-wave harmonics' cosine and sine coefficients and of the
/// white part, for a gear of `z` teeth: the long wave (orders 1 to
/// [`LONG_WAVE_HARMONICS`], below z / 2) has an rms of `index / (2 sqrt 2)` (that of a sine
/// of peak to peak `index`) shared as `1 / k^2` (a random walk's spectrum), and the white part
/// makes up the rest of the single pitch deviations' variance, `(f_pt / 3)^2`.
pub fn pitch_sigmas_m(z: usize, tol: &IsoTolerances) -> (Vec<f64>, f64) {
    let harmonics = LONG_WAVE_HARMONICS.min(z.saturating_sub(1) / 2);
    let weight: f64 = (1..=harmonics).map(|k| 1.0 / (k * k) as f64).sum();
    let rms = tol.index_pitch_m() / (2.0 * std::f64::consts::SQRT_2);
    let sigma_k: Vec<f64> = (1..=harmonics).map(|k| rms / (k as f64 * weight.sqrt())).collect();
    // A harmonic of order k adds sigma_k^2 |e^(i 2 pi k / z) - 1|^2 to the variance of the
    // difference of neighbouring teeth; the white part adds 2 sigma_w^2.
    let long: f64 = sigma_k
        .iter()
        .enumerate()
        .map(|(i, s)| {
            let w = 2.0 * std::f64::consts::PI * (i + 1) as f64 / z as f64;
            s * s * (2.0 - 2.0 * w.cos())
        })
        .sum();
    let white = ((tol.single_pitch_sigma_m().powi(2) - long).max(0.0) / 2.0).sqrt();
    (sigma_k, white)
}

/// The cumulative pitch deviations of a gear's `z` teeth \[m\]: a long wave plus a white part
/// ([`pitch_sigmas_m`]), mean removed (a deviation common to every tooth is a rotation of the
/// gear, not a pitch deviation).
fn draw_pitch(seed: u64, z: usize, tol: &IsoTolerances) -> Vec<f64> {
    let (sigma_k, white) = pitch_sigmas_m(z, tol);
    let mut g = rng::GaussianRng::new(seed);
    let coef: Vec<(f64, f64)> =
        sigma_k.iter().map(|s| (s * g.next_gaussian(), s * g.next_gaussian())).collect();
    let mut out: Vec<f64> = (0..z)
        .map(|i| {
            let long: f64 = coef
                .iter()
                .enumerate()
                .map(|(k, (a, b))| {
                    let w = 2.0 * std::f64::consts::PI * ((k + 1) * i) as f64 / z as f64;
                    a * w.cos() + b * w.sin()
                })
                .sum();
            long + white * g.next_gaussian()
        })
        .collect();
    let mean = out.iter().sum::<f64>() / z as f64;
    out.iter_mut().for_each(|x| *x -= mean);
    out
}

/// Checks `[scatter]`: the grade, the stiffness scatter and every given tolerance in range,
/// and the seed representable in TOML.
pub fn check(cfg: &ScatterConfig) -> Result<(), ConfigError> {
    if cfg.seed > i64::MAX as u64 {
        return Err(ConfigError::range(
            "scatter.seed",
            cfg.seed,
            "must be in 0..=9223372036854775807 (a TOML integer)",
        ));
    }
    let (lo, hi) = ISO_GRADES;
    super::check::count_in("scatter.iso_grade", cfg.iso_grade, lo, hi)?;
    finite_in(
        "scatter.tooth_stiffness_cv",
        cfg.tooth_stiffness_cv,
        0.0,
        MAX_STIFFNESS_CV,
        false,
        "must be in [0, 0.2]",
    )?;
    for (name, v) in [
        ("single_pitch_m", cfg.single_pitch_m),
        ("cumulative_pitch_m", cfg.cumulative_pitch_m),
        ("profile_m", cfg.profile_m),
        ("runout_m", cfg.runout_m),
    ] {
        if let Some(v) = v {
            non_negative(&format!("scatter.{name}"), v)?;
            finite_in(
                &format!("scatter.{name}"),
                v,
                0.0,
                1e-3,
                false,
                "must be in [0, 1e-3] m (a gear deviation of a millimetre is no longer scatter)",
            )?;
        }
    }
    Ok(())
}

/// Whether every tolerance is given, so that no grade formula (and no ISO size range) is
/// needed.
fn all_given(cfg: &ScatterConfig) -> bool {
    cfg.single_pitch_m.is_some()
        && cfg.cumulative_pitch_m.is_some()
        && cfg.profile_m.is_some()
        && cfg.runout_m.is_some()
}

/// The geometry the scatter reads for gear `g`: module from its base radius and the pressure
/// angle of its first mesh (20 degrees without one), checked against ISO 1328's size range
/// when a grade formula is used.
pub fn gear_geometry(cfg: &ModelConfig, g: usize) -> Result<GearGeometry, ConfigError> {
    let gear = &cfg.gears[g];
    let geo = geometry_of(cfg, g);
    let module_m = geo.module_m;
    let scatter = cfg.scatter.as_ref().expect("called with a scatter table");
    if !all_given(scatter) {
        let ((m_lo, m_hi), (d_lo, d_hi)) = ISO_RANGE_M;
        let d = module_m * f64::from(gear.teeth);
        if !(m_lo..=m_hi).contains(&module_m) || !(d_lo..=d_hi).contains(&d) {
            return Err(ConfigError::range(
                format!("gears.{g}.base_radius_m"),
                gear.base_radius_m,
                format!(
                    "gives module {:.4} mm and reference diameter {:.1} mm; the ISO 1328 grade formulas of `scatter.iso_grade` hold for modules of 0.5 to 70 mm and diameters of 5 to 10000 mm: give scatter.single_pitch_m, cumulative_pitch_m, profile_m and runout_m instead",
                    module_m * 1e3,
                    d * 1e3
                ),
            ));
        }
    }
    Ok(geo)
}

/// Gear `g`'s module from its base radius and the pressure angle of its first mesh (20
/// degrees without one).
pub fn geometry_of(cfg: &ModelConfig, g: usize) -> GearGeometry {
    let gear = &cfg.gears[g];
    let alpha_deg = cfg
        .meshes
        .iter()
        .find(|m| m.driving == gear.name || m.driven == gear.name)
        .map_or(20.0, |m| m.pressure_angle_deg);
    let alpha = alpha_deg.to_radians();
    let module_m = 2.0 * gear.base_radius_m / (f64::from(gear.teeth) * alpha.cos());
    GearGeometry { module_m, pressure_angle_rad: alpha }
}

/// The draws of every gear, or `None` without `[scatter]` or with `enabled = false`.
/// `stiffness_n_m[g]` is gear g's per-tooth stiffness after defects.
pub fn draw_gears(
    cfg: &ModelConfig,
    stiffness_n_m: &[Vec<f64>],
) -> Result<Vec<Option<GearScatter>>, ConfigError> {
    let Some(sc) = cfg.scatter.as_ref() else { return Ok(vec![None; cfg.gears.len()]) };
    check(sc)?;
    if !sc.enabled {
        return Ok(vec![None; cfg.gears.len()]);
    }
    (0..cfg.gears.len())
        .map(|g| {
            let geo = gear_geometry(cfg, g)?;
            let d = geo.module_m * f64::from(cfg.gears[g].teeth);
            let tol = IsoTolerances::iso1328(geo.module_m, d, sc.iso_grade).with_overrides(sc);
            Ok(Some(GearScatter::draw(sc, g, geo, tol, &stiffness_n_m[g])))
        })
        .collect()
}

/// A flank's offset from the scatter at one evaluation.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct FlankOffset {
    /// Added to the penetration \[m\]: positive makes the flanks meet earlier.
    pub offset_m: f64,
    /// Its derivative by the pair's roll position \[m per base pitch\] (profile deviations).
    pub slope_m: f64,
    /// Its derivatives by the driving and the driven hub's angle \[m/rad\] (eccentricity).
    pub lever_m: [f64; 2],
}

/// The sines and cosines of a mesh's two eccentricity angles `theta = phi + phase` (driving,
/// driven) at an evaluation. Two `sin_cos` an evaluation were a twentieth of a `rig` step;
/// between evaluations a hub turns by a few milliradians, so the next are rotated on by that
/// angle (Taylor series of its sine and versine), with exact sines every [`Self::MAX_AGE`]
/// evaluations so that the rotations' rounding (an ulp or two each) never adds up past tens
/// of ulps of the eccentricity (1e-19 m at 10 um).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EccentricityTurn {
    theta_rad: [f64; 2],
    sin_cos: [(f64, f64); 2],
    /// Rotations since the last exact sines.
    age: u32,
}

impl EccentricityTurn {
    /// Rotations between exact sines.
    pub const MAX_AGE: u32 = 16;
}

/// `(sin, cos)` of `theta + d` from those of `theta`, for `|d| <= 0.05` rad (else `None`):
/// `sin d` and `1 - cos d` by their Taylor series, whose first omitted terms (`d^9 / 9!`,
/// `d^10 / 10!`) are below 1e-16 of the kept ones there, and the rotation taken as a
/// correction of the old values, which keeps their precision.
#[inline]
fn rotated((s, c): (f64, f64), d: f64) -> Option<(f64, f64)> {
    if !(d.abs() <= 0.05) {
        return None;
    }
    let d2 = d * d;
    let sin_d = d * (1.0 - d2 / 6.0 * (1.0 - d2 / 20.0 * (1.0 - d2 / 42.0)));
    let versin_d = 0.5 * d2 * (1.0 - d2 / 12.0 * (1.0 - d2 / 30.0 * (1.0 - d2 / 56.0)));
    Some((s + (c * sin_d - s * versin_d), c - (s * sin_d + c * versin_d)))
}

/// One mesh's view of its two gears' draws, laid out for the pair loop: index 0 is the
/// driving gear, 1 the driven one; flank side 0 the drive flank, 1 the coast flank.
#[derive(Debug, Clone, PartialEq)]
pub struct MeshScatter {
    /// Each tooth's pitch deviation along this mesh's line of action \[m\]: `cos(alpha)` times
    /// its deviation on the reference circle (a tooth turned by `dtheta` moves its involute
    /// by `R_b dtheta` along the line of action, `R cos(alpha) dtheta`).
    pub pitch_m: [Vec<f64>; 2],
    /// The profile of each tooth's flank that works on the drive (0) and the coast (1)
    /// side: the driving gear's leading and trailing flanks, the driven gear's trailing and
    /// leading flanks.
    pub profile: [[Vec<FlankProfile>; 2]; 2],
    /// Eccentricity \[m\] and its phase \[rad\] of each gear.
    pub eccentricity: [(f64, f64); 2],
    /// `(cos 2 alpha, sin 2 alpha)`: the coast line of action is the drive one turned by
    /// twice the pressure angle.
    pub coast_turn: (f64, f64),
    /// `1 / contact_ratio`: roll position to position on the active profile.
    pub inv_contact_ratio: f64,
}

impl MeshScatter {
    /// The view of gears `a` (driving) and `b` (driven) from a mesh of pressure angle
    /// `alpha_deg` and contact ratio `contact_ratio`.
    pub fn new(a: &GearScatter, b: &GearScatter, alpha_deg: f64, contact_ratio: f64) -> Self {
        let alpha = alpha_deg.to_radians();
        let loa = |g: &GearScatter| g.pitch_m.iter().map(|p| p * alpha.cos()).collect();
        let flank = |g: &GearScatter, f: usize| g.profile.iter().map(|p| p[f]).collect();
        Self {
            pitch_m: [loa(a), loa(b)],
            profile: [[flank(a, 0), flank(a, 1)], [flank(b, 1), flank(b, 0)]],
            eccentricity: [
                (a.eccentricity_m, a.eccentricity_phase_rad),
                (b.eccentricity_m, b.eccentricity_phase_rad),
            ],
            coast_turn: ((2.0 * alpha).cos(), (2.0 * alpha).sin()),
            inv_contact_ratio: 1.0 / contact_ratio,
        }
    }

    /// The eccentricities' offsets of the drive and the coast flank at hub angles `phi_rad`
    /// (driving, driven), from exact sines ([`Self::eccentricity_of`]).
    #[inline]
    pub fn eccentricity_at(&self, phi_rad: [f64; 2]) -> [FlankOffset; 2] {
        self.eccentricity_of(&self.turn(phi_rad, None))
    }

    /// Where the eccentricities stand at hub angles `phi_rad` (driving, driven): rotated on
    /// from `previous`, this mesh's turn at an earlier evaluation, when it is near
    /// ([`EccentricityTurn`]), else from exact sines.
    #[inline]
    pub fn turn(&self, phi_rad: [f64; 2], previous: Option<&EccentricityTurn>) -> EccentricityTurn {
        let theta_rad = [0, 1].map(|g| phi_rad[g] + self.eccentricity[g].1);
        match previous {
            Some(p) if p.age < EccentricityTurn::MAX_AGE => {
                let mut sin_cos = [(0.0, 0.0); 2];
                for g in 0..2 {
                    match rotated(p.sin_cos[g], theta_rad[g] - p.theta_rad[g]) {
                        Some(sc) => sin_cos[g] = sc,
                        None => return self.turn(phi_rad, None),
                    }
                }
                EccentricityTurn { theta_rad, sin_cos, age: p.age + 1 }
            }
            _ => EccentricityTurn { theta_rad, sin_cos: theta_rad.map(f64::sin_cos), age: 0 },
        }
    }

    /// The eccentricities' offsets of the drive and the coast flank at `turn`. Each gear's
    /// centre, offset by e and turning with it, moves its flanks by its projection on each
    /// line of action: on the drive flank `e sin(theta)`, `theta = phi + phase`, for both
    /// gears; on the coast flank `-e sin(theta - 2 alpha)` for the driving gear and
    /// `-e sin(theta + 2 alpha)` for the driven one (docs/model.md).
    #[inline]
    pub fn eccentricity_of(&self, turn: &EccentricityTurn) -> [FlankOffset; 2] {
        let (c2, s2) = self.coast_turn;
        let mut out = [FlankOffset::default(); 2];
        for (g, &(e, _)) in self.eccentricity.iter().enumerate() {
            let (s, c) = turn.sin_cos[g];
            // sin(theta -+ 2 alpha) and its derivative: -+ for the driving (0) / driven (1).
            let turn = if g == 0 { -s2 } else { s2 };
            let (coast, coast_d) = (s * c2 + c * turn, c * c2 - s * turn);
            out[0].offset_m += e * s;
            out[0].lever_m[g] = e * c;
            out[1].offset_m -= e * coast;
            out[1].lever_m[g] = -e * coast_d;
        }
        out
    }

    /// The offsets of the pair of driving tooth `ta` and driven tooth `tb` at roll position
    /// `sigma` \[base pitches\]: the eccentricities' `ecc` plus the teeth's pitch and profile
    /// deviations. The driving tooth's flank is met from its root on the drive side
    /// (`x = sigma / epsilon`) and from its tip on the coast side, the driven tooth's the
    /// other way round.
    #[inline]
    pub fn pair(
        &self,
        ecc: &[FlankOffset; 2],
        ta: usize,
        tb: usize,
        sigma: f64,
    ) -> [FlankOffset; 2] {
        let x = sigma * self.inv_contact_ratio;
        let pitch = self.pitch_m[0][ta] - self.pitch_m[1][tb];
        let mut out = *ecc;
        for (side, o) in out.iter_mut().enumerate() {
            // Side 0: driving tooth from its root, driven from its tip; side 1 reversed.
            let (xa, xb) = if side == 0 { (x, 1.0 - x) } else { (1.0 - x, x) };
            let (pa, da) = self.profile[0][side][ta].at(xa);
            let (pb, db) = self.profile[1][side][tb].at(xb);
            // dx/dsigma is +1/epsilon for a flank met from its root, -1/epsilon from its tip.
            let (ka, kb) = if side == 0 { (1.0, -1.0) } else { (-1.0, 1.0) };
            o.offset_m += if side == 0 { pitch } else { -pitch } + pa + pb;
            o.slope_m = (ka * da + kb * db) * self.inv_contact_ratio;
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A turn rotated on evaluation by evaluation stays within a few ulps of the exact sines,
    /// at any angle and at the steps a hub turns by, and renews itself every `MAX_AGE`.
    #[test]
    fn a_rotated_turn_is_the_exact_sines_to_a_few_ulps() {
        let sc = MeshScatter {
            pitch_m: [vec![], vec![]],
            profile: [[vec![], vec![]], [vec![], vec![]]],
            eccentricity: [(1e-5, 0.3), (2e-5, -1.1)],
            coast_turn: (0.8f64.cos(), 0.8f64.sin()),
            inv_contact_ratio: 0.6,
        };
        let mut worst = 0.0f64;
        for (start, step) in [(0.0, 1.6e-3), (500.0, 7.3e-4), (-3.0, -2.2e-3), (1e4, 0.033)] {
            let mut turn = sc.turn([start, 1.5 * start], None);
            for i in 1..=200 {
                let phi = [start + step * i as f64, 1.5 * (start + step * i as f64)];
                turn = sc.turn(phi, Some(&turn));
                assert_eq!(turn.age, i % (EccentricityTurn::MAX_AGE + 1));
                let exact = sc.turn(phi, None);
                for g in 0..2 {
                    let ((s, c), (se, ce)) = (turn.sin_cos[g], exact.sin_cos[g]);
                    worst = worst.max((s - se).abs()).max((c - ce).abs());
                }
                let (a, b) = (sc.eccentricity_of(&turn), sc.eccentricity_at(phi));
                assert!((a[1].offset_m - b[1].offset_m).abs() < 1e-19, "{a:?} {b:?}");
            }
        }
        // An ulp or two a rotation, `MAX_AGE` rotations at most.
        assert!(worst < 4e-15, "{worst:e}");
        // Beyond 0.05 rad, exact sines.
        let turn = sc.turn([0.0, 0.0], None);
        assert_eq!(sc.turn([0.06, 0.0], Some(&turn)), sc.turn([0.06, 0.0], None));
    }

    /// The grade-5 formulas at the rig's gear 1 (m 4.5 mm, d 135 mm) by hand, and the step of
    /// sqrt(2) per grade.
    #[test]
    fn iso_tolerances_follow_the_grade_formulas() {
        let t5 = IsoTolerances::iso1328(4.5e-3, 135e-3, 5);
        let sd = 135f64.sqrt();
        assert!((t5.single_pitch_m * 1e6 - (0.3 * (4.5 + 0.4 * sd) + 4.0)).abs() < 1e-12);
        assert!((t5.cumulative_pitch_m * 1e6 - (1.35 + 1.25 * sd + 7.0)).abs() < 1e-12);
        assert!((t5.runout_m / t5.cumulative_pitch_m - 0.8).abs() < 1e-12);
        // ISO's F_alpha is (to rounding) the quadrature sum of its slope and form parts.
        let q = (t5.profile_slope_m.powi(2) + t5.profile_form_m.powi(2)).sqrt();
        assert!((q / t5.profile_m - 1.0).abs() < 0.01, "{q} vs {}", t5.profile_m);
        let t6 = IsoTolerances::iso1328(4.5e-3, 135e-3, 6);
        assert!((t6.single_pitch_m / t5.single_pitch_m - 2f64.sqrt()).abs() < 1e-12);
        assert!((t6.single_pitch_m * 1e6 - 9.537).abs() < 1e-3, "{}", t6.single_pitch_m);
    }

    /// The profile's two shapes have mean zero over the profile and their stated peak to
    /// peak; the derivative is that of the value.
    #[test]
    fn flank_profile_has_mean_zero_and_its_peak_to_peak() {
        let p = FlankProfile { slope_m: 3e-6, form_m: 0.0 };
        assert!((p.at(1.0).0 - p.at(0.0).0 - 3e-6).abs() < 1e-18);
        let q = FlankProfile { slope_m: 0.0, form_m: 2e-6 };
        assert!((q.at(0.0).0 - q.at(0.5).0 - 2e-6).abs() < 1e-18);
        let r = FlankProfile { slope_m: 1.3e-6, form_m: -0.7e-6 };
        let n = 10_000;
        let mean: f64 = (0..n).map(|i| r.at((i as f64 + 0.5) / n as f64).0).sum::<f64>() / n as f64;
        assert!(mean.abs() < 1e-13, "{mean}");
        for x in [0.1, 0.4, 0.77] {
            let h = 1e-6;
            let num = (r.at(x + h).0 - r.at(x - h).0) / (2.0 * h);
            assert!((num - r.at(x).1).abs() < 1e-12, "{x}");
        }
        assert_eq!(r.at(1.2), (r.at(1.0).0, 0.0));
    }
}
