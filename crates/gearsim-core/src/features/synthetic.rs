//! Synthetic two-stage gearbox signals with known content, for the feature tests, the Python
//! cross-check and the benchmark (so all three exercise the same reference problem).
//!
//! Gear 1 (30 teeth) drives gear 2 (47) on mesh 1; gear 3 (19 teeth, on gear 2's shaft) drives
//! gear 4 (61) on mesh 2. Every signal is a function of the gear angles, which carry a slow
//! speed ripple, so the mesh content is phase-locked to the shafts as in a real gearbox. A
//! defect of size `defect` adds, once per revolution of gear 1, a decaying ring at 4.5 x the
//! mesh-1 frequency on the accelerations and forces.

use std::f64::consts::PI;

use super::{MeshRef, SignalRef, TachoRef};
use crate::rng::GaussianRng;

/// Teeth of gears 1 to 4.
pub const TEETH: [u32; 4] = [30, 47, 19, 61];

/// A generated case: named signals, the meshes and the angles of gears 1 and 3.
#[derive(Debug, Clone)]
pub struct SyntheticCase {
    /// Sample rate \[Hz\].
    pub sample_rate_hz: f64,
    /// `(name, unit)` of each signal.
    pub names: Vec<(String, String)>,
    /// Samples of each signal.
    pub data: Vec<Vec<f64>>,
    /// Unwrapped angle of gear 1 \[rad\].
    pub gear1_angle: Vec<f64>,
    /// Unwrapped angle of gear 3 \[rad\].
    pub gear3_angle: Vec<f64>,
    /// The two meshes.
    pub meshes: Vec<MeshRef>,
}

/// Mean rotation frequency of gear 1 \[Hz\] (a 4-pole motor at about 1480 rpm).
pub const GEAR1_HZ: f64 = 24.7;

impl SyntheticCase {
    /// Ten signals (`motor_torque`, `gear1_alpha`..`gear4_alpha`, `mesh1_force`, `mesh2_force`,
    /// `mesh1_te`, `mesh2_te`, `defect_tooth_accel`) of `duration_s` at `fs_hz`, with white
    /// noise of `noise` times each signal's mesh amplitude, seeded by `seed`.
    pub fn gearbox(fs_hz: f64, duration_s: f64, defect: f64, noise: f64, seed: u64) -> Self {
        let n = (fs_hz * duration_s).round() as usize;
        let [z1, z2, z3, z4] = TEETH.map(f64::from);
        let f1 = GEAR1_HZ;
        let f2 = f1 * z1 / z2;
        let f4 = f2 * z3 / z4;
        let mut g = GaussianRng::new(seed);
        let names: Vec<(String, String)> = [
            ("motor_torque", "N m"),
            ("gear1_alpha", "rad/s^2"),
            ("gear2_alpha", "rad/s^2"),
            ("gear3_alpha", "rad/s^2"),
            ("gear4_alpha", "rad/s^2"),
            ("mesh1_force", "N"),
            ("mesh2_force", "N"),
            ("mesh1_te", "m"),
            ("mesh2_te", "m"),
            ("defect_tooth_accel", "m/s^2"),
        ]
        .iter()
        .map(|&(a, b)| (a.to_string(), b.to_string()))
        .collect();
        let mut data = vec![Vec::with_capacity(n); names.len()];
        let mut gear1_angle = Vec::with_capacity(n);
        let mut gear3_angle = Vec::with_capacity(n);
        for i in 0..n {
            let t = i as f64 / fs_hz;
            // 0.01 % speed ripple at 1.3 Hz: samples per revolution are not whole and drift, yet
            // the phase modulation of the mesh lines stays small (index 0.06 at mesh 1, so the
            // mesh-1 line keeps J0(0.06) = 99.9 % of its amplitude).
            let th1 = 2.0 * PI * f1 * t + 0.0001 * f1 / 1.3 * (2.0 * PI * 1.3 * t).sin();
            let th3 = th1 * z1 / z2;
            let th4 = th3 * z3 / z4;
            gear1_angle.push(th1);
            gear3_angle.push(th3);
            let p1 = z1 * th1;
            let p2 = z3 * th3;
            let mesh1 = (p1.sin() + 0.4 * (2.0 * p1 + 0.5).sin() + 0.15 * (3.0 * p1 + 1.0).cos())
                * (1.0 + 0.05 * th1.cos() + 0.03 * th3.cos());
            let mesh2 = (p2.sin() + 0.3 * (2.0 * p2 + 0.2).sin() + 0.1 * (3.0 * p2).cos())
                * (1.0 + 0.04 * th3.cos() + 0.02 * th4.cos());
            let d = (th1 - 2.0).rem_euclid(2.0 * PI);
            let ring = defect * (-d / 0.03).exp() * (4.5 * z1 * d).sin();
            let mut noisy = |amp: f64| amp * noise * g.next_gaussian();
            let values = [
                150.0 + 2.0 * mesh1 + 0.5 * th1.sin() + noisy(2.0),
                800.0 * (mesh1 + 0.2 * mesh2 + ring) + noisy(800.0),
                500.0 * (mesh1 + 0.6 * mesh2 + 0.5 * ring) + noisy(500.0),
                400.0 * (0.5 * mesh1 + mesh2 + 0.3 * ring) + noisy(400.0),
                200.0 * (mesh2 + 0.1 * ring) + noisy(200.0),
                2000.0 + 300.0 * (mesh1 + ring) + noisy(300.0),
                5000.0 + 700.0 * mesh2 + noisy(700.0),
                1e-6 * (mesh1 + 0.5 * ring) + noisy(1e-6),
                1e-6 * mesh2 + noisy(1e-6),
                50.0 * (0.2 * mesh1 + ring) + noisy(50.0),
            ];
            for (col, v) in data.iter_mut().zip(values) {
                col.push(v);
            }
        }
        let meshes = vec![
            MeshRef {
                name: "mesh1".into(),
                driving_teeth: TEETH[0],
                driven_teeth: TEETH[1],
                driving_shaft_hz: f1,
                driven_shaft_hz: f2,
                driving_gear: "gear1".into(),
                driven_gear: "gear2".into(),
            },
            MeshRef {
                name: "mesh2".into(),
                driving_teeth: TEETH[2],
                driven_teeth: TEETH[3],
                driving_shaft_hz: f2,
                driven_shaft_hz: f4,
                driving_gear: "gear3".into(),
                driven_gear: "gear4".into(),
            },
        ];
        Self { sample_rate_hz: fs_hz, names, data, gear1_angle, gear3_angle, meshes }
    }

    /// Borrowed signal views.
    pub fn signals(&self) -> Vec<SignalRef<'_>> {
        self.names
            .iter()
            .zip(&self.data)
            .map(|((n, u), d)| SignalRef { name: n, unit: u, samples: d })
            .collect()
    }

    /// Tachos of gears 1 and 3: `gear3_*` signals use gear 3's, all others fall back to the
    /// first, gear 1's.
    pub fn tachos(&self) -> [TachoRef<'_>; 2] {
        [
            TachoRef {
                name: "gear1",
                angle_rad: &self.gear1_angle,
                teeth: TEETH[0],
                indexed: true,
            },
            TachoRef {
                name: "gear3",
                angle_rad: &self.gear3_angle,
                teeth: TEETH[2],
                indexed: true,
            },
        ]
    }

    /// Samples of the signal called `name`.
    pub fn signal(&self, name: &str) -> &[f64] {
        let i = self.names.iter().position(|(n, _)| n == name).expect("known signal");
        &self.data[i]
    }
}
