//! `gearsim simulate`: one case, a steady-state summary on stdout (text or JSON).

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::{Context, Result};
use clap::Args;
use serde_json::json;

use gearsim_core::acquisition::SensorChain;
use gearsim_core::case::PostProcessor;
use gearsim_core::case::{self, CaseOutput};
use gearsim_core::features::{Feature, FeatureSettings};
use gearsim_core::signals::Summary;

use crate::ModelArgs;

/// Arguments of `gearsim simulate`.
#[derive(Args, Debug)]
pub struct SimulateArgs {
    #[command(flatten)]
    model: ModelArgs,
    /// Print the summary as one JSON object on stdout.
    #[arg(long)]
    json: bool,
    /// Write the case's files here: signals.parquet, features.parquet, config.toml.
    #[arg(long, value_name = "DIR")]
    out: Option<PathBuf>,
    /// With --out: also draw the paper's figures (PNG and SVG) under DIR/plots.
    #[arg(long, requires = "out")]
    plot: bool,
    /// Feature settings (TOML, the `[features]` table of a sweep spec); default: built-in.
    #[arg(long, value_name = "FILE")]
    features: Option<PathBuf>,
    /// Sensor chain (TOML, the `[sensor]` table of a sweep spec: rate_hz, anti_alias,
    /// noise_snr_db, adc_bits, channels, precision); default: the solver output as it is.
    #[arg(long, value_name = "FILE")]
    sensor: Option<PathBuf>,
    /// Seed of the sensor noise, when the sensor chain adds noise.
    #[arg(long, default_value_t = 0)]
    seed: u64,
}

/// Writes the case's files under `dir`.
fn write_case(dir: &Path, out: &CaseOutput, features: &[Feature], plot: bool) -> Result<()> {
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    let cfg = &out.model.config;
    let json = serde_json::to_string(cfg)?;
    sweep::case_files::write_signals(&dir.join("signals.parquet"), &out.signals, &json)?;
    sweep::case_files::write_features(&dir.join("features.parquet"), features, &json)?;
    let header = "# The fully resolved config of this case: rerun it with\n# gearsim simulate --config config.toml\n";
    sweep::case_files::write_config(
        &dir.join("config.toml"),
        &format!("{header}{}", cfg.to_toml_string()),
    )?;
    if plot {
        let (wg, wt) = out.model.watched_tooth;
        let label = format!("{} tooth {}", out.model.gears[wg].name, wt + 1);
        crate::plots::paper_figures(
            &[(label, &out.signals)],
            cfg.sim.steady_start_s,
            &dir.join("plots"),
        )?;
    }
    eprintln!("wrote {}", dir.display());
    Ok(())
}

/// Runs the command.
pub fn run(args: &SimulateArgs) -> Result<ExitCode> {
    let cfg = args.model.load()?;
    let settings = match &args.features {
        Some(path) => {
            let text = std::fs::read_to_string(path)
                .with_context(|| format!("reading {}", path.display()))?;
            FeatureSettings::from_toml_str(&text)
                .with_context(|| format!("in {}", path.display()))?
        }
        None => FeatureSettings::default(),
    };
    // Validate before simulating so a bad model fails fast with its own message.
    let (_, warnings) = gearsim_core::validate(&cfg).context("invalid model")?;
    for w in &warnings {
        eprintln!("{w}");
    }
    let sensor = match &args.sensor {
        Some(path) => {
            let text = std::fs::read_to_string(path)
                .with_context(|| format!("reading {}", path.display()))?;
            toml::from_str::<SensorChain>(&text)
                .with_context(|| format!("in {}", path.display()))?
        }
        None => SensorChain::default(),
    };
    let mut post = PostProcessor::new(sensor, settings).context("sensor or feature settings")?;
    let out = case::run_case_with(&cfg, &mut post, args.seed, &[], &|| false)
        .context("simulation failed")?;
    if let Some(dir) = &args.out {
        write_case(dir, &out, &out.named_features(&post.extractor), args.plot)?;
    }
    for w in &out.warnings[warnings.len()..] {
        eprintln!("{w}");
    }
    let CaseOutput { model, signals: buf, stats, warnings, .. } = out;
    let from = buf.index_at(cfg.sim.steady_start_s);
    let summaries: Vec<(String, Summary)> = buf
        .signals
        .iter()
        .zip(&buf.columns)
        .map(|(s, c)| (s.name.clone(), Summary::of(&c[from..])))
        .collect();
    if args.json {
        let signals: serde_json::Map<String, serde_json::Value> = summaries
            .iter()
            .map(|(n, s)| (n.clone(), serde_json::to_value(s).expect("summary serialises")))
            .collect();
        let out = json!({
            "signals": signals,
            "power": stats.power,
            "solver": stats.solver,
            "steps": stats.steps,
            "samples": stats.samples,
            "wall_s": stats.wall_s,
            "steps_per_s": stats.steps_per_s,
            "steady_start_s": cfg.sim.steady_start_s,
            "t_end_s": cfg.sim.t_end_s,
            "warnings": warnings.iter().map(|w| w.to_string()).collect::<Vec<_>>(),
        });
        println!("{}", serde_json::to_string_pretty(&out)?);
        return Ok(ExitCode::SUCCESS);
    }
    let get = |name: &str| summaries.iter().find(|(n, _)| n == name).map(|(_, s)| *s);
    println!(
        "gearsim: {} gears, {} teeth, {} meshes; t = {} s at dt = {} s ({} steps)",
        model.gears.len(),
        model.gears.iter().map(|g| g.teeth()).sum::<usize>(),
        model.meshes.len(),
        cfg.sim.t_end_s,
        cfg.sim.dt_s,
        stats.steps
    );
    println!("steady state from t = {} s:", cfg.sim.steady_start_s);
    if let Some(s) = get("motor_omega") {
        println!("  motor speed        {:>12.4} rad/s", s.mean);
    }
    for g in &model.gears {
        if let Some(s) = get(&format!("{}_omega", g.name)) {
            println!("  {:<18} {:>12.4} rad/s", format!("{} speed", g.name), s.mean);
        }
    }
    if let Some(s) = get("motor_torque") {
        println!("  mean motor torque  {:>12.4} N m", s.mean);
    }
    let (wg, wt) = model.watched_tooth;
    if let Some(s) = get("defect_tooth_accel") {
        let peak = s.max.abs().max(s.min.abs());
        println!(
            "  peak accel of {} tooth {} (D = {:.2}): {:.4e} m/s^2",
            model.gears[wg].name,
            wt + 1,
            1.0 - model.gears[wg].tooth_stiffness_n_m[wt]
                / gearsim_core::model::sound_tooth_stiffness(&cfg.gears[wg]),
            peak
        );
    }
    if let Some(p) = &stats.power {
        let d = &p.dissipated_w;
        println!(
            "  power: input {:.1} W, output {:.1} W (efficiency {:.2} %), residual {:.3} W",
            p.input_w,
            p.output_w,
            100.0 * p.efficiency(),
            p.residual_w
        );
        println!(
            "  dissipated: friction {:.1}, mesh {:.2}, contact {:.2}, tooth {:.2}, shaft {:.2}, motor {:.1} W",
            d.friction, d.mesh, d.contact, d.tooth, d.shaft, d.motor
        );
    }
    println!("wall time {:.3} s, {:.0} steps/s", stats.wall_s, stats.steps_per_s);
    Ok(ExitCode::SUCCESS)
}
