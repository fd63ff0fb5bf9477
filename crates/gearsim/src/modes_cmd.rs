//! `gearsim modes`: the linearised torsional modes of a case at its operating point
//! ([`gearsim_core::modes`]), as a table or JSON, and a Campbell-style table over a range of
//! one config value.

use std::process::ExitCode;

use anyhow::{Context, Result, bail};
use clap::Args;
use serde_json::json;

use gearsim_core::ModelConfig;
use gearsim_core::modes::{self, Modes};

use crate::ModelArgs;

/// Arguments of `gearsim modes`.
#[derive(Args, Debug)]
pub struct ModesArgs {
    #[command(flatten)]
    model: ModelArgs,
    /// List the modes below this frequency \[Hz\].
    #[arg(long, default_value_t = 5000.0)]
    below_hz: f64,
    /// Print each mode's shape (the angle of every node, largest 1).
    #[arg(long)]
    shapes: bool,
    /// A Campbell-style table: the modes at each value of one config path, e.g.
    /// `load.torque_n_m=10,20,30,40,50`.
    #[arg(long, value_name = "PATH=V1,V2,...")]
    campbell: Option<String>,
    /// Print JSON on stdout.
    #[arg(long)]
    json: bool,
}

fn analyse(cfg: &ModelConfig) -> Result<Modes> {
    let (model, _) = gearsim_core::validate(cfg)?;
    Ok(modes::modes(&model))
}

fn modes_json(m: &Modes, below_hz: f64) -> serde_json::Value {
    let listed: Vec<_> = m
        .modes
        .iter()
        .filter(|md| md.frequency_hz < below_hz)
        .map(|md| {
            json!({
                "frequency_hz": md.frequency_hz,
                "damping_ratio": md.damping_ratio,
                "overdamped": md.damping_ratio >= 1.0,
                "energy_share": m.parts.iter().zip(&md.energy_share)
                    .map(|(p, e)| (p.clone(), json!(e))).collect::<serde_json::Map<_, _>>(),
                "shape": m.nodes.iter().zip(&md.shape)
                    .map(|(p, e)| (p.clone(), json!(e))).collect::<serde_json::Map<_, _>>(),
            })
        })
        .collect();
    let eig: Vec<_> = m
        .eigenvalues
        .iter()
        .filter(|e| e.frequency_hz < below_hz)
        .map(|e| {
            json!({"frequency_hz": e.frequency_hz, "damping_ratio": e.damping_ratio,
                   "oscillating": e.oscillating})
        })
        .collect();
    let meshes: Vec<_> = m
        .meshes
        .iter()
        .map(|l| {
            json!({"name": l.name, "load_n": l.load_n, "stiffness_n_m": l.stiffness_n_m,
                   "stiffness_range_n_m": l.stiffness_range_n_m, "loaded_pairs": l.loaded_pairs,
                   "static_te_pp_m": l.static_te_pp_m,
                   "single_pair_approach_m": l.single_pair_approach_m, "relief_m": l.relief_m,
                   "damping_n_s_m": l.damping_n_s_m})
        })
        .collect();
    json!({
        "motor_omega_rad_s": m.motor_omega_rad_s,
        "motor_damping_n_m_s": m.motor_damping_n_m_s,
        "motor_torque_n_m": m.motor_torque_n_m,
        "friction_loss_w": m.friction_loss_w,
        "rigid_modes": m.rigid,
        "below_hz": below_hz,
        "meshes": meshes,
        "modes": listed,
        "eigenvalues": eig,
    })
}

fn print_modes(m: &Modes, below_hz: f64, shapes: bool) -> Result<()> {
    outln!(
        "operating point: motor {:.3} rad/s at {:.3} N m (flank friction loss {:.1} W), motor characteristic damping {:.4} N m s/rad (behind its lag)",
        m.motor_omega_rad_s,
        m.motor_torque_n_m,
        m.friction_loss_w,
        m.motor_damping_n_m_s
    )?;
    outln!(
        "mesh    load N   k mean N/m  k range N/m  pairs  static TE p-p um  1-pair approach um  relief um  damping N s/m"
    )?;
    for l in &m.meshes {
        outln!(
            "{:<6} {:>7.1}  {:>11.4e}  {:>11.4e}  {:>5.2}  {:>16.2}  {:>18.2}  {:>9.2}  {:>13.1}",
            l.name,
            l.load_n,
            l.stiffness_n_m,
            l.stiffness_range_n_m,
            l.loaded_pairs,
            l.static_te_pp_m * 1e6,
            l.single_pair_approach_m * 1e6,
            l.relief_m * 1e6,
            l.damping_n_s_m
        )?;
    }
    outln!(
        "\nundamped modes below {below_hz} Hz ({} rigid left out); zeta = modal damping ratio; strain energy %:",
        m.rigid
    )?;
    let mut head = format!("{:>3} {:>9} {:>8}", "#", "f Hz", "zeta");
    for p in &m.parts {
        head.push_str(&format!(" {:>p$}", p, p = p.len().max(6)));
    }
    outln!("{head}")?;
    for (i, md) in m.modes.iter().filter(|md| md.frequency_hz < below_hz).enumerate() {
        let zeta = if md.damping_ratio >= 1.0 {
            format!("{:.3}!", md.damping_ratio)
        } else {
            format!("{:.4}", md.damping_ratio)
        };
        let mut line = format!("{:>3} {:>9.1} {:>8}", i + 1, md.frequency_hz, zeta);
        for (p, e) in m.parts.iter().zip(&md.energy_share) {
            line.push_str(&format!(" {:>w$.1}", 100.0 * e, w = p.len().max(6)));
        }
        outln!("{line}")?;
        if shapes {
            let s: Vec<String> =
                m.nodes.iter().zip(&md.shape).map(|(n, v)| format!("{n} {v:+.3}")).collect();
            outln!("      shape: {}", s.join(", "))?;
        }
    }
    let below: Vec<_> = m.eigenvalues.iter().filter(|e| e.frequency_hz < below_hz).collect();
    let osc: Vec<String> = below
        .iter()
        .filter(|e| e.oscillating && e.damping_ratio < 1.0)
        .map(|e| format!("{:.1} Hz ({:.4})", e.frequency_hz, e.damping_ratio))
        .collect();
    outln!(
        "\ndamped system (state space, exact): {} oscillating roots below {below_hz} Hz, {} real roots: {}",
        osc.len(),
        below.len() - osc.len(),
        osc.join(", ")
    )?;
    outln!("(`!`: overdamped, zeta >= 1)")?;
    Ok(())
}

/// Runs the command.
pub fn run(args: &ModesArgs) -> Result<ExitCode> {
    if !(args.below_hz.is_finite() && args.below_hz > 0.0) {
        bail!("--below-hz {} must be a positive frequency in Hz", args.below_hz);
    }
    let cfg = args.model.load()?;
    let Some(spec) = &args.campbell else {
        let m = analyse(&cfg)?;
        if args.json {
            outln!("{}", modes_json(&m, args.below_hz))?;
        } else {
            print_modes(&m, args.below_hz, args.shapes)?;
        }
        return Ok(ExitCode::SUCCESS);
    };
    let (path, values) = spec
        .split_once('=')
        .with_context(|| format!("--campbell `{spec}`: expected PATH=V1,V2,..."))?;
    let mut rows = Vec::new();
    for v in values.split(',').map(str::trim).filter(|v| !v.is_empty()) {
        let case = cfg
            .with_overrides(&[format!("{path}={v}")])
            .with_context(|| format!("--campbell: setting {path}={v}"))?;
        let m = analyse(&case).with_context(|| format!("--campbell: at {path}={v}"))?;
        rows.push((v.to_string(), m));
    }
    if rows.is_empty() {
        bail!("--campbell `{spec}`: no values after `=`");
    }
    if args.json {
        let out: Vec<_> = rows
            .iter()
            .map(|(v, m)| json!({"path": path, "value": v, "modes": modes_json(m, args.below_hz)}))
            .collect();
        outln!("{}", serde_json::Value::Array(out))?;
        return Ok(ExitCode::SUCCESS);
    }
    outln!("{path}: undamped modes below {} Hz, f Hz (zeta)", args.below_hz)?;
    for (v, m) in &rows {
        let cells: Vec<String> = m
            .modes
            .iter()
            .filter(|md| md.frequency_hz < args.below_hz)
            .map(|md| format!("{:.1} ({:.3})", md.frequency_hz, md.damping_ratio))
            .collect();
        outln!("{v:>10}: {}", cells.join("  "))?;
    }
    Ok(ExitCode::SUCCESS)
}
