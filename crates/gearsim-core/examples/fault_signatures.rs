//! The TSA signature of each fault kind (issue 11) on the `rig` at 50 N m, 3 s: ER and FM0 of
//! the housing accelerometer (TSA on the gear-1 tachometer, as `gearsim simulate` computes
//! them) and of `mesh1_te`, for a fault on tooth 1 of gear 1 at three severities of each kind,
//! with the run's power residual; once with ideal gears and once with the preset's
//! manufacturing scatter (a grade-6 unit, docs/model.md "Manufacturing scatter"):
//! `cargo run --release -p gearsim-core --example fault_signatures`.
//!
//! With a file argument it also writes each ideal-gear run's TSA of `housing_accel_top` over one
//! turn of gear 1 (256 points, on the angle rebuilt from the tachometer's pulses, as the features
//! compute it) as CSV columns, for `examples/tsa_signatures.py` to draw:
//! `cargo run --release -p gearsim-core --example fault_signatures -- tsa.csv`.

use gearsim_core::case::run_case;
use gearsim_core::config::{DefectConfig, DefectKind};
use gearsim_core::features::{FeatureExtractor, FeatureSettings, angle_from_pulses, tsa};
use gearsim_core::presets;

/// A fault of `kind` on tooth 1 of gear 1 whose severity field is set to `severity`.
fn fault(kind: DefectKind, severity: f64) -> DefectConfig {
    let d = DefectConfig { gear: "gear1".into(), tooth: 1, kind, ..DefectConfig::default() };
    match kind {
        DefectKind::Stiffness => DefectConfig { size: Some(severity), ..d },
        DefectKind::Crack => DefectConfig { crack_depth_ratio: Some(severity), ..d },
        DefectKind::Pitting => DefectConfig { pit_length_ratio: Some(severity), ..d },
        DefectKind::Broken | DefectKind::Missing => {
            DefectConfig { broken_height_ratio: Some(severity), kind: DefectKind::Broken, ..d }
        }
        DefectKind::Eccentric => DefectConfig { eccentricity_m: Some(severity), ..d },
    }
}

fn main() {
    let settings = FeatureSettings {
        signals: vec!["housing_accel_top".into(), "mesh1_te".into()],
        ..FeatureSettings::default()
    };
    let ex = FeatureExtractor::new(settings.clone()).expect("settings");
    let runs = [
        ("healthy", "-", DefectKind::Stiffness, 0.0),
        ("stiffness", "size", DefectKind::Stiffness, 0.2),
        ("stiffness", "size", DefectKind::Stiffness, 0.5),
        ("stiffness", "size", DefectKind::Stiffness, 0.8),
        ("crack", "crack_depth_ratio", DefectKind::Crack, 0.1),
        ("crack", "crack_depth_ratio", DefectKind::Crack, 0.25),
        ("crack", "crack_depth_ratio", DefectKind::Crack, 0.5),
        ("pitting", "pit_length_ratio", DefectKind::Pitting, 0.1),
        ("pitting", "pit_length_ratio", DefectKind::Pitting, 0.2),
        ("pitting", "pit_length_ratio", DefectKind::Pitting, 0.4),
        ("broken", "broken_height_ratio", DefectKind::Broken, 0.2),
        ("broken", "broken_height_ratio", DefectKind::Broken, 0.5),
        ("broken", "broken_height_ratio", DefectKind::Broken, 1.0),
    ];
    let csv = std::env::args().nth(1);
    for (gears, scatter) in
        [("ideal gears", false), ("the preset's scatter (grade 6, unit 1)", true)]
    {
        println!("\n{gears}:\n");
        let columns = table(&runs, scatter, &settings, &ex);
        if let (Some(path), false) = (&csv, scatter) {
            write_csv(path, &columns);
        }
    }
}

/// One table of `runs`, with or without the preset's scatter; returns each run's TSA of
/// `housing_accel_top`.
fn table(
    runs: &[(&str, &str, DefectKind, f64)],
    scatter: bool,
    settings: &FeatureSettings,
    ex: &FeatureExtractor,
) -> Vec<(String, Vec<f64>)> {
    println!(
        "| kind | severity | k / k0 | housing top ER | housing top FM0 | mesh1_te ER | mesh1_te FM0 | residual W |"
    );
    println!("|---|---|---|---|---|---|---|---|");
    let mut columns: Vec<(String, Vec<f64>)> = Vec::new();
    for &(name, field, kind, severity) in runs {
        let sev = if name == "healthy" { "-".to_string() } else { format!("{field} = {severity}") };
        let mut c = presets::rig();
        if !scatter {
            c.scatter = None;
        }
        c.load.torque_n_m = 50.0;
        c.sim.t_end_s = 3.0;
        c.defects = vec![fault(kind, severity)];
        // The fault's own factor (without the tooth's stiffness scatter).
        let k_ratio = gearsim_core::validate(&c).expect("valid").0.gears[0]
            .unscattered_stiffness_n_m()[0]
            / 150e6;
        let out = match run_case(&c, settings, 1, &|| false) {
            Ok(out) => out,
            Err(e) => {
                println!("| {name} | {sev} | {k_ratio:.3} | {e} |");
                continue;
            }
        };
        let f = out.named_features(ex);
        let v = |n: &str| f.iter().find(|x| x.name == n).map_or(f64::NAN, |x| x.value);
        let residual = out.stats.power.as_ref().map_or(f64::NAN, |p| p.residual_w);
        columns.push((format!("{name} {sev}"), housing_tsa(&out)));
        println!(
            "| {name} | {sev} | {k_ratio:.3} | {:.4} | {:.3} | {:.4} | {:.3} | {residual:.2} |",
            v("housing_accel_top__er"),
            v("housing_accel_top__fm0"),
            v("mesh1_te__er"),
            v("mesh1_te__fm0"),
        );
    }
    columns
}

/// Writes the TSA `columns` as CSV to `path`.
fn write_csv(path: &str, columns: &[(String, Vec<f64>)]) {
    let mut text = columns.iter().map(|c| c.0.as_str()).collect::<Vec<_>>().join(",") + "\n";
    for i in 0..TSA_POINTS {
        let row: Vec<String> = columns.iter().map(|c| format!("{:.6e}", c.1[i])).collect();
        text += &(row.join(",") + "\n");
    }
    std::fs::write(path, text).expect("write the CSV");
    eprintln!("wrote {path}");
}

/// Points per revolution of the TSA written out.
const TSA_POINTS: usize = 256;

/// The TSA of the recorded `housing_accel_top` over the steady window, on the gear-1 angle
/// rebuilt from the recorded tachometer.
fn housing_tsa(out: &gearsim_core::case::CaseOutput) -> Vec<f64> {
    let from = out.record.index_at(out.model.config.sim.steady_start_s);
    let x = &out.record.get("housing_accel_top").expect("recorded")[from..];
    let pulses = &out.record.get("tacho_gear1").expect("recorded")[from..];
    let mut angle = Vec::new();
    assert!(angle_from_pulses(pulses, 1, &mut angle), "the tachometer turns");
    let mut avg = Vec::new();
    tsa(x, &angle, TSA_POINTS, None, &mut avg).expect("complete turns");
    avg
}
