//! What a sensor sees on the `rig` preset (issue 10): the housing accelerometers, with the
//! TSA on the angle rebuilt from the once-per-rev tachometer, follow a tooth defect. Run
//! through the same pipeline as `gearsim simulate` and every sweep worker (`case::run_case`
//! with the default feature settings: measurable signals only).

use gearsim_core::case::{CaseOutput, run_case};
use gearsim_core::features::{
    CaseSignals, FeatureExtractor, FeatureSettings, SignalRef, TachoRef, angle_from_pulses,
};
use gearsim_core::presets;

fn rig(gear: &str, d: f64) -> gearsim_core::ModelConfig {
    let mut c = presets::rig();
    c.load.torque_n_m = 50.0;
    c.defects[0].gear = gear.into();
    c.defects[0].size = Some(d);
    c.sim.t_end_s = 3.0;
    c
}

fn value(out: &CaseOutput, ex: &FeatureExtractor, name: &str) -> f64 {
    out.named_features(ex)
        .into_iter()
        .find(|f| f.name == name)
        .unwrap_or_else(|| panic!("no feature {name}"))
        .value
}

/// The TSA indicators of the housing signals with gear 2's angle as the reference: the
/// tachometer on gear 1 times the nominal ratio 30/20, as an analyst without a tachometer on
/// the intermediate shaft does.
fn housing_on_gear2(out: &CaseOutput) -> Vec<(String, f64)> {
    let from = out.signals.index_at(out.model.config.sim.steady_start_s);
    let names = ["housing_accel_top", "housing_accel_side"];
    let refs: Vec<SignalRef> = names
        .iter()
        .map(|n| SignalRef {
            name: n,
            unit: "m/s^2",
            samples: &out.signals.get(n).unwrap()[from..],
        })
        .collect();
    let mut angle = Vec::new();
    assert!(angle_from_pulses(&out.signals.get("tacho_gear1").unwrap()[from..], 1, &mut angle));
    angle.iter_mut().for_each(|a| *a *= 30.0 / 20.0);
    let tachos = [TachoRef { name: "gear2", angle_rad: &angle, teeth: 20 }];
    let meshes = gearsim_core::case::mesh_refs_of(out);
    let case = CaseSignals {
        sample_rate_hz: 1.0 / out.model.sample_interval_s(),
        signals: &refs,
        meshes: &meshes,
        tachos: &tachos,
        seed: 0,
    };
    let settings =
        FeatureSettings { signals: vec!["housing_accel_*".into()], ..Default::default() };
    let mut ex = FeatureExtractor::new(settings).unwrap();
    ex.extract(&case).unwrap().into_iter().map(|f| (f.name, f.value)).collect()
}

#[test]
fn housing_er_and_fm0_rise_with_the_defect_on_the_tacho_referenced_tsa() {
    let settings = FeatureSettings::default();
    let ex = FeatureExtractor::new(settings.clone()).unwrap();
    let sizes = [0.0, 0.2, 0.5, 0.8];
    for gear in ["gear1", "gear2"] {
        let outs: Vec<CaseOutput> = sizes
            .iter()
            .map(|&d| run_case(&rig(gear, d), &settings, 1, &|| false).unwrap())
            .collect();
        for sensor in ["top", "side"] {
            let mut table = Vec::new();
            for ind in ["er", "fm0", "fm4", "na4", "tsa_rms", "rms", "kurtosis"] {
                let name = format!("housing_accel_{sensor}__{ind}");
                let v: Vec<f64> = if gear == "gear1" {
                    outs.iter().map(|o| value(o, &ex, &name)).collect()
                } else {
                    outs.iter()
                        .map(|o| {
                            housing_on_gear2(o)
                                .into_iter()
                                .find(|f| f.0 == name)
                                .map_or(f64::NAN, |f| f.1)
                        })
                        .collect()
                };
                println!(
                    "defect on {gear}, TSA on {gear} (tacho): {name} for D = 0, .2, .5, .8: {v:.4?}"
                );
                table.push((ind, v));
            }
            for (ind, v) in &table {
                if matches!(*ind, "er" | "fm0") {
                    assert!(v.windows(2).all(|w| w[1] > w[0]), "{gear} {sensor} {ind}: {v:?}");
                }
            }
        }
    }
}
