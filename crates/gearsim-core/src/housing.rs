//! The gearbox housing as an accelerometer sees it: a modal model driven by the bearing
//! forces of the meshes, one-way coupled (the housing does not push back on the gears).
//!
//! Each mesh loads the bearings of its two gears with its normal force `N` along the line of
//! action (the driven gear pushed forward, the driving gear back) and its flank friction `f`
//! across it. Mode k obeys `m_k (x_k'' + 2 zeta_k w_k x_k' + w_k^2 x_k) = u_k(t)` with
//! `u_k = sum_g (phi_kg F_g + psi_kg T_g)` (F along, T across the line of action at gear g's
//! bearing); sensor s reads `a_s = sum_k chi_ks x_k''`. So the frequency response from a unit
//! force along the line of action at gear g to sensor s is the closed form
//! `H(w) = sum_k chi_ks phi_kg (-w^2) / (m_k (w_k^2 - w^2 + 2 i zeta_k w_k w))`.
//!
//! The forces are taken at every step boundary and held piecewise linear in between (the
//! first-order hold that matches the solver's trapezoidal impulses), and each mode is advanced
//! by the exact discretisation of that input, computed once per model: no stability limit,
//! and the response to a sinusoidal force converges to the closed-form FRF at second order in
//! the step (the tests).

use nalgebra::{Matrix2, Matrix4, Vector2};

use crate::config::HousingConfig;
use crate::error::ConfigError;
use crate::model::check::{finite_in, positive};
use crate::rng::{GaussianRng, stream_seed};

/// A validated housing mode.
#[derive(Debug, Clone, PartialEq)]
pub struct HousingMode {
    /// Natural frequency w \[rad/s\].
    pub omega_rad_s: f64,
    /// Damping ratio \[-\].
    pub damping_ratio: f64,
    /// Modal mass \[kg\].
    pub modal_mass_kg: f64,
    /// Shape at each gear's bearing along the line of action \[-\].
    pub line_of_action: Vec<f64>,
    /// Shape at each gear's bearing across it \[-\] (zeros when not given).
    pub off_line: Vec<f64>,
    /// Shape at each sensor \[-\].
    pub sensors: Vec<f64>,
}

/// The validated housing of a model.
#[derive(Debug, Clone, PartialEq)]
pub struct Housing {
    /// Accelerometer names.
    pub sensors: Vec<String>,
    /// Modes.
    pub modes: Vec<HousingMode>,
}

/// Default coefficient of variation of a mode's shape at a sensor under a remount: 0.1, about
/// 1 dB, the spread of a re-mounted accelerometer's reading on a casing over the band of its
/// modes (docs/model.md, "Housing and sensors").
pub const REMOUNT_SENSOR_CV: f64 = 0.1;

/// Default coefficient of variation of a mode's natural frequency under a remount: 0.01, as a
/// gearbox bolted down again shifts the casing's modes by about a per cent (docs/model.md).
pub const REMOUNT_FREQUENCY_CV: f64 = 0.01;

/// A remount's normal deviates are clamped at this many standard deviations, and its factors
/// kept at or above [`REMOUNT_MIN_FACTOR`], so that a sensor keeps the sign it reads a mode with
/// at the largest allowed cv.
const REMOUNT_CLAMP_SIGMA: f64 = 3.0;
const REMOUNT_MIN_FACTOR: f64 = 0.05;

/// Draws a mounting of the housing: mode by mode, `f_k (1 + cv_f N)` and then `chi_ks (1 +
/// cv_s N)` sensor by sensor, from one Gaussian stream seeded by `seed`.
fn remount(modes: &mut [HousingMode], seed: u64, sensor_cv: f64, frequency_cv: f64) {
    let mut g = GaussianRng::new(stream_seed(seed, "housing.remount"));
    let mut factor = |cv: f64| {
        let n = g.next_gaussian().clamp(-REMOUNT_CLAMP_SIGMA, REMOUNT_CLAMP_SIGMA);
        (1.0 + cv * n).max(REMOUNT_MIN_FACTOR)
    };
    for mode in modes {
        mode.omega_rad_s *= factor(frequency_cv);
        for chi in &mut mode.sensors {
            *chi *= factor(sensor_cv);
        }
    }
}

impl Housing {
    /// Validates `cfg` for a model of `gears` gears.
    pub fn new(cfg: &HousingConfig, gears: usize) -> Result<Self, ConfigError> {
        if cfg.sensors.is_empty() {
            return Err(ConfigError::range("housing.sensors", "[]", "at least one sensor name"));
        }
        for (i, name) in cfg.sensors.iter().enumerate() {
            let ok = !name.is_empty()
                && name.chars().all(|c| c.is_ascii_alphanumeric() || c == '_')
                && !cfg.sensors[..i].contains(name);
            if !ok {
                return Err(ConfigError::range(
                    format!("housing.sensors.{i}"),
                    format!("{name:?}"),
                    "a unique name of letters, digits and `_`",
                ));
            }
        }
        if cfg.modes.is_empty() {
            return Err(ConfigError::range("housing.modes", "[]", "at least one mode"));
        }
        let mut modes = Vec::with_capacity(cfg.modes.len());
        for (k, m) in cfg.modes.iter().enumerate() {
            let f = |x: &str| format!("housing.modes.{k}.{x}");
            finite_in(
                &f("frequency_hz"),
                m.frequency_hz,
                0.0,
                1e6,
                true,
                "must be in (0, 1e6] Hz",
            )?;
            finite_in(&f("damping_ratio"), m.damping_ratio, 0.0, 0.999, true, "must be in (0, 1)")?;
            positive(&f("modal_mass_kg"), m.modal_mass_kg)?;
            let shape = |name: &str, v: &[f64], len: usize, may_be_empty: bool| {
                if v.len() != len && !(may_be_empty && v.is_empty()) {
                    return Err(ConfigError::range(
                        f(name),
                        format!("{} values", v.len()),
                        format!(
                            "one value per {} ({len})",
                            if name == "sensors" { "sensor" } else { "gear" }
                        ),
                    ));
                }
                match v.iter().position(|x| !x.is_finite()) {
                    Some(i) => {
                        Err(ConfigError::range(format!("{}.{i}", f(name)), v[i], "a finite number"))
                    }
                    None => Ok(()),
                }
            };
            shape("line_of_action", &m.line_of_action, gears, false)?;
            shape("off_line", &m.off_line, gears, true)?;
            shape("sensors", &m.sensors, cfg.sensors.len(), false)?;
            modes.push(HousingMode {
                omega_rad_s: 2.0 * std::f64::consts::PI * m.frequency_hz,
                damping_ratio: m.damping_ratio,
                modal_mass_kg: m.modal_mass_kg,
                line_of_action: m.line_of_action.clone(),
                off_line: if m.off_line.is_empty() { vec![0.0; gears] } else { m.off_line.clone() },
                sensors: m.sensors.clone(),
            });
        }
        if let Some(seed) = cfg.remount_seed {
            let cv = |name: &str, v: Option<f64>, default: f64, max: f64| {
                let v = v.unwrap_or(default);
                finite_in(
                    &format!("housing.{name}"),
                    v,
                    0.0,
                    max,
                    false,
                    &format!("must be in [0, {max}]"),
                )
                .map(|()| v)
            };
            let sensor_cv = cv("remount_sensor_cv", cfg.remount_sensor_cv, REMOUNT_SENSOR_CV, 0.5)?;
            let frequency_cv =
                cv("remount_frequency_cv", cfg.remount_frequency_cv, REMOUNT_FREQUENCY_CV, 0.1)?;
            remount(&mut modes, seed, sensor_cv, frequency_cv);
        }
        Ok(Self { sensors: cfg.sensors.clone(), modes })
    }

    /// The closed-form frequency response \[m/s^2 per N\] (real, imaginary) from a force along
    /// the line of action at gear `gear`'s bearing to sensor `sensor`, at `omega_rad_s`.
    pub fn frf(&self, gear: usize, sensor: usize, omega_rad_s: f64) -> (f64, f64) {
        let w = omega_rad_s;
        self.modes.iter().fold((0.0, 0.0), |(re, im), m| {
            let (a, b) =
                (m.omega_rad_s * m.omega_rad_s - w * w, 2.0 * m.damping_ratio * m.omega_rad_s * w);
            let g = m.sensors[sensor] * m.line_of_action[gear] * (-w * w) / m.modal_mass_kg;
            let d = a * a + b * b;
            (re + g * a / d, im - g * b / d)
        })
    }
}

/// The exact first-order-hold discretisation of one mode over a step `h`:
/// `z_{n+1} = P z_n + g0 u_n + g1 u_{n+1}` for `z = (x, x')` and a modal force per unit mass
/// `u` that is linear over the step.
#[derive(Debug, Clone, Copy)]
struct ModeStep {
    p: Matrix2<f64>,
    g0: Vector2<f64>,
    g1: Vector2<f64>,
}

impl ModeStep {
    fn new(omega: f64, zeta: f64, h: f64) -> Self {
        // exp of [[A, B, 0], [0, 0, 1/h], [0, 0, 0]] h for the state (x, x', u, du) with
        // u(t) = u_n + (u_{n+1} - u_n) t / h.
        let mut m = Matrix4::zeros();
        m[(0, 1)] = h;
        m[(1, 0)] = -omega * omega * h;
        m[(1, 1)] = -2.0 * zeta * omega * h;
        m[(1, 2)] = h;
        m[(2, 3)] = 1.0;
        let e = m.exp();
        let p = Matrix2::new(e[(0, 0)], e[(0, 1)], e[(1, 0)], e[(1, 1)]);
        let e2 = Vector2::new(e[(0, 2)], e[(1, 2)]);
        let e3 = Vector2::new(e[(0, 3)], e[(1, 3)]);
        // z(h) = P z + e2 u_n + e3 (u_{n+1} - u_n).
        Self { p, g0: e2 - e3, g1: e3 }
    }
}

/// A running housing: the modes' states, advanced step by step from the bearing forces.
#[derive(Debug, Clone)]
pub struct HousingRun {
    steps: Vec<ModeStep>,
    state: Vec<Vector2<f64>>,
    /// Modal force per unit mass at the last step boundary \[m/s^2\].
    input: Vec<f64>,
    started: bool,
}

impl HousingRun {
    /// At rest, for steps of `h` s.
    pub fn new(housing: &Housing, h: f64) -> Self {
        let n = housing.modes.len();
        Self {
            steps: housing
                .modes
                .iter()
                .map(|m| ModeStep::new(m.omega_rad_s, m.damping_ratio, h))
                .collect(),
            state: vec![Vector2::zeros(); n],
            input: vec![0.0; n],
            started: false,
        }
    }

    /// The modal inputs for bearing forces `along[g]`, `across[g]` \[N\].
    fn inputs<'a>(
        housing: &'a Housing,
        along: &'a [f64],
        across: &'a [f64],
    ) -> impl Iterator<Item = f64> + 'a {
        housing.modes.iter().map(move |m| {
            let f: f64 = m.line_of_action.iter().zip(along).map(|(p, f)| p * f).sum::<f64>()
                + m.off_line.iter().zip(across).map(|(p, f)| p * f).sum::<f64>();
            f / m.modal_mass_kg
        })
    }

    /// Takes the bearing forces at the current step boundary. The first call sets the modes at
    /// their static deflection under these forces (a loaded box starts loaded, not with a
    /// step); each later call advances the modes over one step to them.
    pub fn push(&mut self, housing: &Housing, along: &[f64], across: &[f64]) {
        for (k, u1) in Self::inputs(housing, along, across).enumerate() {
            if self.started {
                let s = &self.steps[k];
                self.state[k] = s.p * self.state[k] + s.g0 * self.input[k] + s.g1 * u1;
            } else {
                let w = housing.modes[k].omega_rad_s;
                self.state[k] = Vector2::new(u1 / (w * w), 0.0);
            }
            self.input[k] = u1;
        }
        self.started = true;
    }

    /// Acceleration \[m/s^2\] of sensor `sensor` at the last boundary pushed.
    pub fn accel(&self, housing: &Housing, sensor: usize) -> f64 {
        housing
            .modes
            .iter()
            .zip(&self.state)
            .zip(&self.input)
            .map(|((m, z), u)| {
                let w = m.omega_rad_s;
                m.sensors[sensor] * (u - 2.0 * m.damping_ratio * w * z[1] - w * w * z[0])
            })
            .sum()
    }
}

/// The bearing forces \[N\] of every gear, along (`along`) and across (`across`) its mesh's
/// line of action, from each mesh's normal load and friction force: the driven gear is pushed
/// along `+N`, the driving gear along `-N` (action and reaction).
pub fn bearing_forces(
    meshes: &[(usize, usize)],
    normal_n: impl Fn(usize) -> f64,
    friction_n: impl Fn(usize) -> f64,
    along: &mut [f64],
    across: &mut [f64],
) {
    along.iter_mut().for_each(|v| *v = 0.0);
    across.iter_mut().for_each(|v| *v = 0.0);
    for (mi, &(a, b)) in meshes.iter().enumerate() {
        let (n, f) = (normal_n(mi), friction_n(mi));
        along[a] -= n;
        along[b] += n;
        across[a] -= f;
        across[b] += f;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::HousingModeConfig;
    use std::f64::consts::PI;

    fn two_modes() -> Housing {
        Housing::new(&two_modes_config(), 2).unwrap()
    }

    fn two_modes_config() -> HousingConfig {
        let mode = |f: f64, z: f64, m: f64, loa: [f64; 2], s: [f64; 2]| HousingModeConfig {
            frequency_hz: f,
            damping_ratio: z,
            modal_mass_kg: m,
            line_of_action: loa.to_vec(),
            off_line: Vec::new(),
            sensors: s.to_vec(),
        };
        HousingConfig {
            sensors: vec!["top".into(), "side".into()],
            modes: vec![
                mode(1800.0, 0.02, 6.0, [1.0, -0.4], [1.0, 0.3]),
                mode(4300.0, 0.03, 3.0, [0.5, 0.8], [-0.6, 1.0]),
            ],
            remount_seed: None,
            remount_sensor_cv: None,
            remount_frequency_cv: None,
        }
    }

    #[test]
    fn a_remount_draws_each_modes_frequency_and_sensor_shapes_about_their_values() {
        let base = two_modes();
        let with = |seed: u64, sensor_cv: Option<f64>, frequency_cv: Option<f64>| {
            let cfg = HousingConfig {
                remount_seed: Some(seed),
                remount_sensor_cv: sensor_cv,
                remount_frequency_cv: frequency_cv,
                ..two_modes_config()
            };
            Housing::new(&cfg, 2).unwrap()
        };
        // Zero spreads: the housing as given, to the bit.
        assert_eq!(with(7, Some(0.0), Some(0.0)), base);
        // The defaults, by the law: mode by mode, the frequency's factor and then each sensor's,
        // 1 + cv N from the stream of the seed.
        let r = with(7, None, None);
        let mut g = GaussianRng::new(stream_seed(7, "housing.remount"));
        for (m, m0) in r.modes.iter().zip(&base.modes) {
            let n = g.next_gaussian().clamp(-3.0, 3.0);
            assert_eq!(m.omega_rad_s, m0.omega_rad_s * (1.0 + REMOUNT_FREQUENCY_CV * n));
            for (chi, chi0) in m.sensors.iter().zip(&m0.sensors) {
                let n = g.next_gaussian().clamp(-3.0, 3.0);
                assert_eq!(*chi, chi0 * (1.0 + REMOUNT_SENSOR_CV * n));
            }
            // What a remount does not touch: damping, mass, the bearings' shapes.
            assert_eq!(
                (m.damping_ratio, m.modal_mass_kg, &m.line_of_action, &m.off_line),
                (m0.damping_ratio, m0.modal_mass_kg, &m0.line_of_action, &m0.off_line)
            );
        }
        assert_ne!(r, base);
        // The same seed, the same mounting; another seed, another.
        assert_eq!(with(7, None, None), r);
        assert_ne!(with(8, None, None), r);
        // Over many mountings the factors' spread is the cv (200 seeds x 4 sensor shapes: the
        // sample sd of 800 deviates of sd 0.1 is within 0.1 +- 0.008 at 3 sigma).
        let factors: Vec<f64> = (0..200u64)
            .flat_map(|seed| {
                let h = with(seed, None, None);
                let ratios: Vec<f64> = h
                    .modes
                    .iter()
                    .zip(&base.modes)
                    .flat_map(|(m, m0)| m.sensors.iter().zip(&m0.sensors).map(|(a, b)| a / b))
                    .collect();
                ratios
            })
            .collect();
        let mean = factors.iter().sum::<f64>() / factors.len() as f64;
        let sd = (factors.iter().map(|f| (f - mean).powi(2)).sum::<f64>()
            / (factors.len() - 1) as f64)
            .sqrt();
        assert!((mean - 1.0).abs() < 0.011 && (sd - 0.1).abs() < 0.008, "mean {mean}, sd {sd}");
        // A sensor keeps the sign it reads a mode with even at the largest spread.
        let wide = with(3, Some(0.5), Some(0.1));
        for (m, m0) in wide.modes.iter().zip(&base.modes) {
            assert!(m.sensors.iter().zip(&m0.sensors).all(|(a, b)| a * b > 0.0));
        }
    }

    /// Steady response \[m/s^2\] (real, imaginary) of `sensor` to a unit sine force along the
    /// line of action at `gear`, `f_hz`, by least squares over the last periods of a 0.2 s run
    /// at step `h`.
    fn measured_frf(
        housing: &Housing,
        gear: usize,
        sensor: usize,
        f_hz: f64,
        h: f64,
    ) -> (f64, f64) {
        let w = 2.0 * PI * f_hz;
        let mut run = HousingRun::new(housing, h);
        let (mut along, across) = (vec![0.0; 2], vec![0.0; 2]);
        // 0.2 s: the slowest mode's decay time 1 / (zeta w) is 4.4 ms.
        let n = (0.2 / h) as usize;
        let last = (10.0 / f_hz / h) as usize;
        let (mut c, mut s, mut cc, mut ss, mut cs) = (0.0, 0.0, 0.0, 0.0, 0.0);
        for i in 0..n {
            let t = i as f64 * h;
            along[gear] = (w * t).sin();
            run.push(housing, &along, &across);
            if i >= n - last {
                let a = run.accel(housing, sensor);
                let (sn, cn) = (w * t).sin_cos();
                s += a * sn;
                c += a * cn;
                ss += sn * sn;
                cc += cn * cn;
                cs += sn * cn;
            }
        }
        // a = A sin + B cos: for F = sin(wt), H = A + i B.
        let det = ss * cc - cs * cs;
        ((s * cc - c * cs) / det, (c * ss - s * cs) / det)
    }

    /// A unit sinusoidal force at a bearing, run to steady state, against the closed-form FRF
    /// in amplitude and phase, below, at and above the modes: the error of the first-order
    /// hold falls as h^2 (halving the step divides it by 4), and the Richardson limit of the
    /// two finest steps is the closed form to 1e-5. Errors are relative to the larger of |H|
    /// and the mass line `sum |chi phi / m|` (the response far above the modes), since a
    /// response that nearly cancels between modes is small itself.
    #[test]
    fn unit_force_at_a_bearing_gives_the_closed_form_frf() {
        let housing = two_modes();
        for &f_hz in &[500.0, 1800.0, 3000.0, 4300.0, 9000.0] {
            for (gear, sensor) in [(0, 0), (1, 1), (0, 1)] {
                let (hr, hi) = housing.frf(gear, sensor, 2.0 * PI * f_hz);
                let mass_line: f64 = housing
                    .modes
                    .iter()
                    .map(|m| (m.sensors[sensor] * m.line_of_action[gear] / m.modal_mass_kg).abs())
                    .sum();
                let scale = hr.hypot(hi).max(mass_line);
                let runs: Vec<(f64, f64)> = [1e-5, 5e-6, 2.5e-6]
                    .iter()
                    .map(|&h| measured_frf(&housing, gear, sensor, f_hz, h))
                    .collect();
                let dist = |(a, b): (f64, f64)| (a - hr).hypot(b - hi) / scale;
                let err: Vec<f64> = runs.iter().map(|&r| dist(r)).collect();
                let case = format!("{f_hz} Hz, gear {gear}, sensor {sensor}: errors {err:?}");
                assert!(err[0] < 0.02, "{case}");
                for e in err.windows(2) {
                    let order = (e[0] / e[1]).log2();
                    assert!(e[1] < 1e-7 || (order - 2.0).abs() < 0.2, "{case}, order {order:.2}");
                }
                let (a, b) = (runs[1], runs[2]);
                let limit = ((4.0 * b.0 - a.0) / 3.0, (4.0 * b.1 - a.1) / 3.0);
                assert!(dist(limit) < 1e-5, "{case}, Richardson limit off by {:e}", dist(limit));
            }
        }
    }

    /// A constant force: the housing starts at its static deflection and stays there, so a
    /// sensor reads zero acceleration (a loaded box is not shaken by its mean load).
    #[test]
    fn a_constant_load_does_not_shake_the_housing() {
        let housing = two_modes();
        let mut run = HousingRun::new(&housing, 1e-5);
        for _ in 0..1000 {
            run.push(&housing, &[1500.0, -1500.0], &[0.0, 0.0]);
            assert!(run.accel(&housing, 0).abs() < 1e-9 && run.accel(&housing, 1).abs() < 1e-9);
        }
    }

    #[test]
    fn bad_housing_names_the_field() {
        let mut cfg = HousingConfig {
            sensors: vec!["top".into()],
            modes: vec![],
            remount_seed: None,
            remount_sensor_cv: None,
            remount_frequency_cv: None,
        };
        let e = Housing::new(&cfg, 4).unwrap_err().to_string();
        assert!(e.contains("housing.modes"), "{e}");
        cfg.modes.push(HousingModeConfig {
            frequency_hz: f64::NAN,
            damping_ratio: 0.02,
            modal_mass_kg: 5.0,
            line_of_action: vec![1.0; 4],
            off_line: vec![],
            sensors: vec![1.0],
        });
        let e = Housing::new(&cfg, 4).unwrap_err().to_string();
        assert!(e.contains("housing.modes.0.frequency_hz"), "{e}");
        cfg.modes[0].frequency_hz = 2000.0;
        cfg.modes[0].line_of_action.pop();
        let e = Housing::new(&cfg, 4).unwrap_err().to_string();
        assert!(
            e.contains("housing.modes.0.line_of_action") && e.contains("one value per gear (4)"),
            "{e}"
        );
        let mut cfg = two_modes_config();
        cfg.remount_seed = Some(1);
        cfg.remount_sensor_cv = Some(0.6);
        let e = Housing::new(&cfg, 2).unwrap_err().to_string();
        assert!(e.contains("housing.remount_sensor_cv") && e.contains("[0, 0.5]"), "{e}");
        cfg.remount_sensor_cv = None;
        cfg.remount_frequency_cv = Some(-0.01);
        let e = Housing::new(&cfg, 2).unwrap_err().to_string();
        assert!(e.contains("housing.remount_frequency_cv") && e.contains("[0, 0.1]"), "{e}");
    }
}
