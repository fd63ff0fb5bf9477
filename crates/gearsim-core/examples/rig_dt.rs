//! Convergence in dt of the rig's loaded transmission error (std and GMF line) and the mesh
//! force's FM4 (exploration).
use gearsim_core::features::{
    CaseSignals, FeatureExtractor, FeatureSettings, MeshRef, SignalRef, TachoRef,
};
use gearsim_core::signals::SignalBuffer;
use gearsim_core::{presets, solver};
fn main() {
    let d: f64 = std::env::args().nth(1).and_then(|a| a.parse().ok()).unwrap_or(0.0);
    for dt in [10e-6, 5e-6, 2.5e-6, 1.25e-6] {
        let mut c = presets::rig();
        // Ideal gears: the numbers of docs/model.md's rig section were measured without
        // the preset's manufacturing scatter.
        c.scatter = None;
        c.load.torque_n_m = 50.0;
        c.defects[0].size = Some(d);
        c.sim.t_end_s = 1.5;
        c.sim.dt_s = dt;
        c.sim.output_rate_hz = 100_000.0;
        let (m, _) = gearsim_core::validate(&c).unwrap();
        let mut b = SignalBuffer::default();
        let st = solver::simulate(&m, &mut b).unwrap();
        let from = b.index_at(0.5);
        let sig = |n: &str| &b.get(n).unwrap()[from..];
        let mean = |n: &str| {
            sig(n).iter().sum::<f64>() / sig(n).len() as f64 / (2.0 * std::f64::consts::PI)
        };
        let refs = [
            SignalRef { name: "mesh1_te", unit: "m", samples: sig("mesh1_te") },
            SignalRef { name: "mesh1_force", unit: "N", samples: sig("mesh1_force") },
            SignalRef { name: "gear1_alpha", unit: "", samples: sig("gear1_alpha") },
        ];
        let meshes = [MeshRef {
            name: "mesh1".into(),
            driving_teeth: 30,
            driven_teeth: 20,
            driving_shaft_hz: mean("gear1_omega"),
            driven_shaft_hz: mean("gear2_omega"),
            driving_gear: "gear1".into(),
            driven_gear: "gear2".into(),
        }];
        let tachos =
            [TachoRef { name: "g", angle_rad: sig("gear1_phi"), teeth: 30, indexed: true }];
        let case =
            CaseSignals { sample_rate_hz: 1e5, signals: &refs, meshes: &meshes, tachos: &tachos };
        let mut ex = FeatureExtractor::new(FeatureSettings {
            signals: vec!["*".into()],
            ..Default::default()
        })
        .unwrap();
        let f = ex.extract(&case).unwrap();
        let g = |n: &str| f.iter().find(|x| x.name == n).unwrap().value;
        println!("   TE fm4 {:.4} na4 {:.4}", g("mesh1_te__fm4"), g("mesh1_te__na4"));
        println!(
            "dt {:>6.2} us: TE std {:.6e} GMF {:.6e} h2 {:.4e} lsb {:.4e} usb {:.4e} | F fm4 {:.4} | alpha rms {:.4} | TE er {:.4} fm0 {:.4} | level {} subs/steps {:.3}",
            dt * 1e6,
            g("mesh1_te__std"),
            g("mesh1_te__mesh1_h1_amp"),
            g("mesh1_te__mesh1_h2_amp"),
            g("mesh1_te__mesh1_h1_lsb_driving"),
            g("mesh1_te__mesh1_h1_usb_driving"),
            g("mesh1_force__fm4"),
            g("gear1_alpha__rms"),
            g("mesh1_te__er"),
            g("mesh1_te__fm0"),
            st.solver.max_level,
            st.solver.substeps as f64 / st.solver.steps as f64
        );
    }
}
