//! `gearsim reproduce paper`: the paper's study (D = 0, 0.2, 0.5, 0.8 on tooth 1 of gear 1, gap
//! 50 um, idle, dt 10 us, 5 s), whose cases are those of `sweeps/paper-defects.toml`, run in
//! parallel with every signal kept, its four figures side by side, and a report comparing what
//! the paper says with what gearsim computes.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::{Context, Result};
use clap::Args;
use rayon::prelude::*;

use gearsim_core::features::spectrum::{Peak, find_peaks};
use gearsim_core::signals::SignalBuffer;
use gearsim_core::{Model, ModelConfig, presets, solver};
use sweep::Sweep;

use crate::plots;

/// Arguments of `gearsim reproduce`.
#[derive(Args, Debug)]
pub struct ReproduceArgs {
    /// Which study: `paper` (the cases of `sweeps/paper-defects.toml`).
    #[arg(default_value = "paper")]
    pub study: String,
    /// Output directory (figures under DIR/plots, DIR/report.md).
    #[arg(long, default_value = "results/paper")]
    pub out: PathBuf,
    /// Simulated duration per case, in s (default: the spec's, the paper's 5 s).
    #[arg(long)]
    pub t_end: Option<f64>,
    /// Threads (default: all cores).
    #[arg(long)]
    pub threads: Option<usize>,
}

/// The paper study's sweep spec: the one source of its cases (defect sizes, gap, load, dt,
/// duration, steady window), shared with `gearsim sweep sweeps/paper-defects.toml`.
const PAPER_SPEC: &str = include_str!("../../../sweeps/paper-defects.toml");
/// Where [`PAPER_SPEC`] lives in the repository, for messages.
const PAPER_SPEC_PATH: &str = "sweeps/paper-defects.toml";

/// What the paper reports (Section 3 and Conclusion), for its defect sizes in order.
struct Paper {
    /// The defect sizes the paper studies.
    defect_sizes: [f64; 4],
    gear1_rad_s: f64,
    gear2_rad_s: f64,
    /// Peak tooth-1 acceleration for D = 0, 0.2, 0.5, in m/s^2 (none given for 0.8).
    peak_accel: [Option<f64>; 4],
    /// Dominant spectral line of tooth-1 acceleration: frequency in Hz, amplitude.
    peak_line: [(f64, f64); 4],
}

const PAPER: Paper = Paper {
    defect_sizes: [0.0, 0.2, 0.5, 0.8],
    gear1_rad_s: 314.0,
    gear2_rad_s: 376.0,
    peak_accel: [Some(0.95), Some(1.05), Some(2.85), None],
    peak_line: [(20_000.0, 220.0), (19_000.0, 190.0), (18_000.0, 460.0), (8_500.0, 88.0)],
};

/// One finished case of the study.
pub struct CaseResult {
    /// Defect size.
    pub d: f64,
    /// Signals.
    pub signals: SignalBuffer,
    /// Wall time, in s.
    pub wall_s: f64,
}

/// The study's case configs, in case order, from the paper sweep spec; `t_end_s` overrides
/// its duration (the steady window then starts at half of a run shorter than 2 s).
pub fn study_configs(t_end_s: Option<f64>) -> Result<Vec<ModelConfig>> {
    let sweep = Sweep::parse(PAPER_SPEC, PAPER_SPEC_PATH, Path::new("."), "paper-defects")
        .map_err(|e| anyhow::anyhow!("{e}"))?;
    let mut configs = Vec::new();
    for i in 0..sweep.plan.len() {
        let mut c = sweep
            .case_plan(i)
            .map_err(|e| anyhow::anyhow!("{PAPER_SPEC_PATH}: case {i}: {e}"))?
            .config;
        if let Some(t) = t_end_s {
            anyhow::ensure!(
                t > 0.0 && t.is_finite(),
                "--t-end {t}: must be a positive duration in s"
            );
            c.sim.t_end_s = t;
            if c.sim.steady_start_s >= t {
                c.sim.steady_start_s = t / 2.0;
            }
        }
        configs.push(c);
    }
    let sizes: Vec<f64> =
        configs.iter().map(|c| c.defects.first().and_then(|d| d.size).unwrap_or(0.0)).collect();
    anyhow::ensure!(
        sizes == PAPER.defect_sizes,
        "{PAPER_SPEC_PATH} gives defect sizes {sizes:?}; the paper's study is {:?}",
        PAPER.defect_sizes
    );
    Ok(configs)
}

fn mean(x: &[f64]) -> f64 {
    x.iter().sum::<f64>() / x.len() as f64
}

fn dominant_line(b: &SignalBuffer, from: usize) -> Result<Option<Peak>> {
    let x = &b.get("defect_tooth_accel").context("defect_tooth_accel")?[from..];
    let fs = 1.0 / (b.t_s[1] - b.t_s[0]);
    let spec = plots::spectrum(x, fs)?;
    let (mut cand, mut peaks) = (Vec::new(), Vec::new());
    find_peaks(&spec, 1, 50.0, &mut cand, &mut peaks);
    Ok(peaks.first().copied())
}

/// Natural frequency of the defective tooth alone `sqrt((1-D) k / m) / 2 pi`, in Hz.
fn tooth_alone_hz(d: f64) -> f64 {
    let g = &presets::paper().gears[0];
    ((1.0 - d) * g.tooth_stiffness_n_m / g.tooth_mass_kg).sqrt() / (2.0 * std::f64::consts::PI)
}

/// Runs the study and writes figures and report; returns the report's path.
pub fn run_study(args: &ReproduceArgs) -> Result<(PathBuf, Vec<CaseResult>)> {
    anyhow::ensure!(args.study == "paper", "unknown study `{}`; studies are: paper", args.study);
    let configs = study_configs(args.t_end)?;
    let pool = rayon::ThreadPoolBuilder::new().num_threads(args.threads.unwrap_or(0)).build()?;
    let results: Vec<CaseResult> = pool.install(|| {
        configs
            .par_iter()
            .map(|cfg| -> Result<CaseResult> {
                let d = cfg.defects.first().and_then(|d| d.size).unwrap_or(0.0);
                let (model, _) = Model::new(cfg)?;
                let mut signals = SignalBuffer::default();
                let stats = solver::simulate(&model, &mut signals)
                    .with_context(|| format!("case D = {d}"))?;
                Ok(CaseResult { d, signals, wall_s: stats.wall_s })
            })
            .collect::<Result<_>>()
    })?;
    let steady = configs[0].sim.steady_start_s;
    let cases: Vec<(String, &SignalBuffer)> =
        results.iter().map(|r| (format!("D = {:.0} %", r.d * 100.0), &r.signals)).collect();
    let figures = plots::paper_figures(&cases, steady, &args.out.join("plots"))?;
    let report = report(&results, steady, &figures, &args.out)?;
    let path = args.out.join("report.md");
    sweep::safe_io::write_atomic(&path, report.as_bytes())?;
    Ok((path, results))
}

fn verdict(ok: bool) -> &'static str {
    if ok { "yes" } else { "no" }
}

fn report(results: &[CaseResult], steady: f64, figures: &[PathBuf], out: &Path) -> Result<String> {
    let mut r = String::new();
    let t_end = results[0].signals.t_s.last().copied().unwrap_or(0.0);
    writeln!(r, "# The paper's study, reproduced by gearsim\n")?;
    writeln!(
        r,
        "Generated by `gearsim reproduce paper` (gearsim {}): the `paper` preset with D = 0, 0.2, 0.5 and 0.8 on \
         tooth 1 of gear 1, gap 50 um on both flanks, idle, dt = 10 us, {t_end} s per case; steady-state window from \
         {steady} s. Values the paper does not give are chosen in `docs/model.md`; nothing here was tuned to match a \
         number.\n",
        env!("CARGO_PKG_VERSION")
    )?;
    let d0 = &results[0].signals;
    let from = d0.index_at(steady);
    let w1 = mean(&d0.get("gear1_omega").context("gear1_omega")?[from..]);
    let w2 = mean(&d0.get("gear2_omega").context("gear2_omega")?[from..]);
    writeln!(r, "| quantity | paper | gearsim | matches | why not |\n|---|---|---|---|---|")?;
    let ok1 = (w1 - PAPER.gear1_rad_s).abs() / PAPER.gear1_rad_s < 0.01;
    writeln!(
        r,
        "| gear 1 steady speed [rad/s] | {} | {w1:.2} | {} | |",
        PAPER.gear1_rad_s,
        verdict(ok1)
    )?;
    let ok2 = (w2 - PAPER.gear2_rad_s).abs() / PAPER.gear2_rad_s < 0.01;
    writeln!(
        r,
        "| gear 2 steady speed [rad/s] | {} | {w2:.2} | {} | {} |",
        PAPER.gear2_rad_s,
        verdict(ok2),
        if ok2 {
            String::new()
        } else {
            format!(
                "tooth contact couples the gears at their base radii, so gear 2 runs at 314.16 x 65.5 / 45.5 = {:.1} rad/s; \
                 neither the radii nor the teeth ratio (471) gives the paper's 376",
                presets::W0_2POLE_50HZ * 65.5 / 45.5
            )
        }
    )?;
    let mut lines = Vec::new();
    for (i, c) in results.iter().enumerate() {
        let from = c.signals.index_at(steady);
        let acc = &c.signals.get("defect_tooth_accel").context("defect_tooth_accel")?[from..];
        let peak = acc.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        let d = c.d;
        match PAPER.peak_accel[i] {
            Some(p) => {
                let ok = (peak - p).abs() / p < 0.2;
                writeln!(
                    r,
                    "| tooth 1 peak acceleration, D = {d} [m/s^2] | {p} | {peak:.3} | {} | {} |",
                    verdict(ok),
                    if ok {
                        ""
                    } else {
                        "at idle the only steady load is the drag of the mass-proportional shaft damping, so the \
                         steady tooth motion is set by rattle in the backlash and by what the paper leaves open \
                         (motor, shaft length, contact stiffness, pair rule); the paper's window is not stated"
                    }
                )?;
            }
            None => writeln!(
                r,
                "| tooth 1 peak acceleration, D = {d} [m/s^2] | (not given) | {peak:.3} | | |"
            )?,
        }
        let line = dominant_line(&c.signals, from)?;
        lines.push(line.map_or(f64::NAN, |p| p.freq_hz));
        let (pf, pa) = PAPER.peak_line[i];
        let (f, a) = line.map_or((f64::NAN, f64::NAN), |p| (p.freq_hz, p.amplitude));
        let ok = (f - pf).abs() / pf < 0.1;
        writeln!(
            r,
            "| tooth 1 dominant spectral line, D = {d} | {pf:.0} Hz, {pa} | {f:.0} Hz, {a:.3} m/s^2 | {} | {} |",
            verdict(ok),
            if ok {
                String::new()
            } else {
                format!(
                    "the tooth alone rings at sqrt((1-D) k/m)/2pi = {:.0} Hz with the table's k and m; the paper's \
                     20 kHz for a sound tooth needs parameters it does not give. The paper's amplitudes are in \
                     rad/s^2, ours in m/s^2",
                    tooth_alone_hz(d)
                )
            }
        )?;
    }
    let falls = lines.windows(2).all(|w| w[1] < w[0]);
    writeln!(
        r,
        "| resonance frequency falls as D grows | yes | {} ({}) | {} | |",
        verdict(falls),
        lines.iter().map(|f| format!("{f:.0}")).collect::<Vec<_>>().join(" > "),
        verdict(falls)
    )?;
    writeln!(
        r,
        "\nWall time per case: {}.\n",
        results.iter().map(|c| format!("{:.2} s", c.wall_s)).collect::<Vec<_>>().join(", ")
    )?;
    writeln!(r, "## Figures\n")?;
    for f in figures.iter().filter(|f| f.extension().is_some_and(|e| e == "png")) {
        let rel = f.strip_prefix(out).unwrap_or(f);
        let name = f.file_stem().and_then(|s| s.to_str()).unwrap_or("figure");
        writeln!(r, "![{name}]({})\n", rel.display())?;
    }
    Ok(r)
}

/// Runs the command.
pub fn run(args: &ReproduceArgs) -> Result<ExitCode> {
    let (path, _) = run_study(args)?;
    println!("{}", std::fs::read_to_string(&path)?);
    eprintln!("wrote {}", path.display());
    Ok(ExitCode::SUCCESS)
}
