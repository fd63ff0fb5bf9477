//! Shared builders for the physics tests.
#![allow(dead_code)]

use gearsim_core::config::*;
use gearsim_core::presets;

/// The paper preset with every dissipation and the motor switched off.
pub fn conservative_paper() -> ModelConfig {
    let mut c = presets::paper();
    c.motor.enabled = false;
    for s in &mut c.shafts {
        s.rayleigh_alpha = 0.0;
        s.rayleigh_beta = 0.0;
    }
    for g in &mut c.gears {
        g.tooth_damping_n_s_m = Some(0.0);
    }
    for m in &mut c.meshes {
        m.restitution = 1.0;
    }
    c
}

/// One gear with one tooth, a hub so heavy it does not move, no shafts, no meshes.
pub fn lone_tooth(defect: f64, damping: f64) -> ModelConfig {
    let mut c = presets::paper();
    c.gears.truncate(1);
    c.gears[0].teeth = 1;
    c.gears[0].inertia_kg_m2 = 1e12;
    c.gears[0].tooth_damping_n_s_m = Some(damping);
    c.shafts.clear();
    c.meshes.clear();
    c.defects[0].size = Some(defect);
    c.motor.enabled = false;
    c
}
