//! One case end to end with the library alone: the paper gearbox under a 20 N m load with a
//! half-broken tooth, simulated for 0.5 s, recorded at 20 kHz with 30 dB of sensor noise, and a
//! few of its diagnostic features.
//!
//! ```text
//! cargo run --release -p gearsim-core --example one_case
//! ```

use gearsim_core::acquisition::SensorChain;
use gearsim_core::case::{PostProcessor, run_case_with};
use gearsim_core::features::FeatureSettings;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let config = gearsim_core::presets::paper().with_overrides(&[
        "defects.0.size=0.5",
        "load.torque_n_m=20",
        "sim.t_end_s=0.5",
        "sim.steady_start_s=0.25",
    ])?;
    // The paper's model has no housing: its internal signals, by name.
    let features = FeatureSettings {
        signals: vec!["gear*_alpha".into(), "mesh*_force".into()],
        ..Default::default()
    };
    let sensor =
        SensorChain { rate_hz: Some(20_000.0), noise_snr_db: Some(30.0), ..Default::default() };
    let mut post = PostProcessor::new(sensor, features)?;
    let out = run_case_with(&config, &mut post, 0, &[], &|| false)?;
    for w in &out.warnings {
        eprintln!("{w}");
    }
    println!(
        "{} steps in {:.3} s ({:.2e} steps/s)",
        out.stats.steps, out.stats.wall_s, out.stats.steps_per_s
    );
    for f in out.named_features(&post.extractor) {
        if ["gear1_alpha__rms", "mesh1_force__mean", "gear1_alpha__fm4"].contains(&f.name.as_str())
        {
            println!("{:<24} {:>12.4} {}", f.name, f.value, f.unit);
        }
    }
    Ok(())
}
