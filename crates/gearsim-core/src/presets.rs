//! Built-in models. `paper` is the two-stage gearbox of the paper (Table 1), with the values the
//! paper does not give chosen as documented here and in `docs/model.md`.

use crate::config::*;

/// Names of the built-in presets.
pub const PRESETS: &[&str] = &["paper"];

/// Looks a preset up by name.
pub fn by_name(name: &str) -> Option<ModelConfig> {
    match name {
        "paper" => Some(paper()),
        _ => None,
    }
}

/// Synchronous speed of a 2-pole motor on a 50 Hz supply \[rad/s\].
pub const W0_2POLE_50HZ: f64 = 2.0 * std::f64::consts::PI * 50.0;

fn gear(name: &str, teeth: u32, base_radius_m: f64, inertia_kg_m2: f64) -> GearConfig {
    GearConfig {
        name: name.into(),
        teeth,
        base_radius_m,
        inertia_kg_m2,
        // Table 1: m = 50 g, k_i = 150e6 N/m, c_i = 1.0e-2 N s/m.
        tooth_mass_kg: 50e-3,
        tooth_stiffness_n_m: 150e6,
        tooth_damping_n_s_m: 1.0e-2,
        tooth_stiffness: ToothStiffnessSource::Fixed,
        tooth_geometry: None,
    }
}

fn shaft(from: &str, to: &str) -> ShaftConfig {
    ShaftConfig {
        from: from.into(),
        to: to.into(),
        // Not in the paper: a 0.3 m shaft puts the first motor-gear torsional mode near 400 Hz.
        length_m: 0.3,
        // Table 1: d = 50 mm, G = 79.3 GPa, rho = 7820 kg/m^3, alpha = 1e-4, beta = 1e-3.
        diameter_m: 50e-3,
        shear_modulus_pa: 79.3e9,
        density_kg_m3: 7820.0,
        elements: 8,
        rayleigh_alpha: 1e-4,
        rayleigh_beta: 1e-3,
    }
}

fn mesh(driving: &str, driven: &str) -> MeshConfig {
    MeshConfig {
        driving: driving.into(),
        driven: driven.into(),
        hertz_k: None,
        // Table 1: E = 210 GPa, Pu = 0.30, e = 0.60, n = 3/2.
        youngs_modulus_pa: 210e9,
        poisson: 0.30,
        // Not in the paper: the standard 20 degree pressure angle.
        pressure_angle_deg: 20.0,
        exponent: 1.5,
        restitution: 0.60,
        // Not in the paper: the Lankarani-Nikravesh damping needs a floor for teeth that stay in
        // contact; 0.1 m/s is the order of the mesh-in impact velocities seen at start-up.
        approach_velocity_floor_m_s: 0.1,
        // Not in the paper: 1.6 is typical of 20-30 tooth, 20 degree spur pairs.
        contact_ratio: 1.6,
        // The paper's 50 um gap on the drive flank, and (our choice) the same on the coast flank.
        gap_m: 50e-6,
        coast_gap_m: 50e-6,
        coast_flank: true,
    }
}

/// The paper's gearbox: motor -- shaft A -- gear 1 (z 30) == gear 2 (z 20) -- shaft B --
/// gear 3 (z 30) == gear 4 (z 20), idle, with tooth 1 of gear 1 as the watched defect site at
/// D = 0 (sweeps and `--set defects.0.size=0.5` change it).
pub fn paper() -> ModelConfig {
    ModelConfig {
        motor: MotorConfig {
            // Not in the paper: a 2-pole 50 Hz motor of about 15 kW whose start-up settles by
            // 0.5 s, as the paper reports (rotor inertia, breakdown torque 3x rated, slip 0.2).
            inertia_kg_m2: 0.05,
            synchronous_omega_rad_s: W0_2POLE_50HZ,
            breakdown_torque_n_m: 130.0,
            critical_slip: 0.2,
            supply_omega_rad_s: W0_2POLE_50HZ,
            initial_omega_rad_s: 0.0,
            enabled: true,
        },
        // Table 1: R2..R5 and I2..I5; the paper's "gear 1" has I2.
        gears: vec![
            gear("gear1", 30, 65.5e-3, 50e-3),
            gear("gear2", 20, 45.5e-3, 40e-3),
            gear("gear3", 30, 65.5e-3, 50e-3),
            gear("gear4", 20, 45.5e-3, 40e-3),
        ],
        shafts: vec![shaft("motor", "gear1"), shaft("gear2", "gear3")],
        meshes: vec![mesh("gear1", "gear2"), mesh("gear3", "gear4")],
        defects: vec![DefectConfig {
            gear: "gear1".into(),
            tooth: 1,
            size: Some(0.0),
            modulus_ratio: None,
            depth_ratio: None,
        }],
        load: LoadConfig::default(),
        sim: SimConfig {
            // The paper: dt = 10 us, 5 s.
            dt_s: 10e-6,
            t_end_s: 5.0,
            integrator: IntegratorKind::ExactSplit,
            output_rate_hz: 100_000.0,
            steady_start_s: 1.0,
            freeze_pairs: false,
        },
    }
}
