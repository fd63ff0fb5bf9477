//! `gearsim`: the command-line program over `gearsim-core` and `sweep`. Glue only: parse
//! arguments, load configs, call the libraries, print or write results.
//!
//! A closed stdout (`gearsim preset paper | head -1`) is not an error: the reader wanted no more.
//! Commands print through `outln!`, whose `io::Error` ends the command; [`main`] turns a broken
//! pipe into exit code 0, and a panic hook does the same for code that prints with `println!`.

/// `println!` that returns the write's `io::Result` instead of panicking, so a closed pipe ends
/// the command quietly (see [`main`]).
macro_rules! outln {
    ($($arg:tt)*) => {{
        use std::io::Write as _;
        writeln!(std::io::stdout().lock(), $($arg)*)
    }};
}

/// Writes a line to stderr; a closed stderr must not stop a sweep, so errors are ignored.
macro_rules! say {
    ($($arg:tt)*) => {{
        use std::io::Write as _;
        let _ = writeln!(std::io::stderr().lock(), $($arg)*);
    }};
}

mod features_cmd;
mod modes_cmd;
mod plots;
mod preset;
mod report;
mod reproduce;
mod sensitivity_cmd;
mod simulate;
mod sweep_cmd;
mod verify;

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{Context, Result};
use clap::{Args, Parser, Subcommand};

use gearsim_core::ModelConfig;

#[derive(Parser)]
#[command(
    name = "gearsim",
    version,
    about = "Gearbox dynamics with damaged teeth: simulate, sweep, reproduce the paper"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Simulate one case and print a summary of its steady state.
    Simulate(simulate::SimulateArgs),
    /// Run a parameter sweep from a spec file into a Parquet dataset.
    Sweep(sweep_cmd::SweepArgs),
    /// Check and merge the shards of a sweep dataset.
    Merge(sweep_cmd::MergeArgs),
    /// Check a sweep dataset (digests, journals, cases, waveforms) without changing it.
    Verify(verify::VerifyArgs),
    /// Write an HTML report of a sweep dataset: counts, responses, detectability, failures.
    Report(report::ReportArgs),
    /// Compute a dataset's features again from its stored waveforms, into a new dataset (no
    /// simulation).
    Features(features_cmd::FeaturesArgs),
    /// Sobol' or Morris sensitivity indices, with intervals, of a `sobol` or `morris` dataset.
    Sensitivity(sensitivity_cmd::SensitivityArgs),
    /// The linearised torsional modes at the operating point: frequencies, damping ratios,
    /// strain energy by mesh and shaft, shapes; a Campbell-style table over one value.
    Modes(modes_cmd::ModesArgs),
    /// Reproduce the paper's study: four defect sizes, figures and a report.
    Reproduce(reproduce::ReproduceArgs),
    /// Print a built-in model as a commented TOML file.
    Preset {
        /// Preset name.
        #[arg(default_value = "paper")]
        name: String,
    },
}

/// Where a case's model comes from, shared by the commands that run one.
#[derive(Args, Debug, Clone)]
pub struct ModelArgs {
    /// Model file (TOML, or JSON when the name ends in .json); default: the preset.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Built-in preset used when no --config is given.
    #[arg(long, default_value = "paper")]
    pub preset: String,
    /// Override a config value by dotted path, e.g. `defects.0.size=0.5` (repeatable).
    #[arg(long = "set", value_name = "PATH=VALUE")]
    pub overrides: Vec<String>,
    /// Simulated duration in seconds (shorthand for --set sim.t_end_s=...).
    #[arg(long)]
    pub t_end: Option<f64>,
}

impl ModelArgs {
    /// Loads the file or preset and applies the overrides.
    pub fn load(&self) -> Result<ModelConfig> {
        let base = match &self.config {
            Some(path) => load_config_file(path)?,
            None => gearsim_core::presets::by_name(&self.preset).with_context(|| {
                format!(
                    "unknown preset `{}`; presets are: {}",
                    self.preset,
                    gearsim_core::presets::PRESETS.join(", ")
                )
            })?,
        };
        let mut overrides = self.overrides.clone();
        if let Some(t) = self.t_end {
            overrides.push(format!("sim.t_end_s={t}"));
            // Keep the steady-state window inside a shortened run.
            if base.sim.steady_start_s >= t {
                overrides.push(format!("sim.steady_start_s={}", t / 2.0));
            }
        }
        base.with_overrides(&overrides).context("applying --set overrides")
    }
}

/// Reads a model file, TOML or JSON by extension.
pub fn load_config_file(path: &std::path::Path) -> Result<ModelConfig> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    let parsed = if path.extension().is_some_and(|e| e == "json") {
        ModelConfig::from_json_str(&text)
    } else {
        ModelConfig::from_toml_str(&text)
    };
    parsed.with_context(|| format!("in {}", path.display()))
}

fn run() -> Result<ExitCode> {
    let cli = Cli::parse();
    match cli.command {
        Command::Simulate(args) => simulate::run(&args),
        Command::Sweep(args) => sweep_cmd::run_sweep(&args),
        Command::Merge(args) => sweep_cmd::run_merge(&args),
        Command::Verify(args) => verify::run(&args),
        Command::Report(args) => report::run(&args),
        Command::Features(args) => features_cmd::run(&args),
        Command::Sensitivity(args) => sensitivity_cmd::run(&args),
        Command::Modes(args) => modes_cmd::run(&args),
        Command::Reproduce(args) => reproduce::run(&args),
        Command::Preset { name } => preset::run(&name),
    }
}

/// Whether `e` is, at its root, a write to a closed pipe.
fn is_broken_pipe(e: &anyhow::Error) -> bool {
    e.chain().any(|c| {
        c.downcast_ref::<std::io::Error>()
            .is_some_and(|io| io.kind() == std::io::ErrorKind::BrokenPipe)
    })
}

/// `println!` panics when stdout is a closed pipe; that panic means "the reader is gone", so the
/// process ends quietly with exit code 0 instead of printing a panic message.
fn exit_quietly_on_closed_stdout() {
    let default = std::panic::take_hook();
    std::panic::set_hook(Box::new(move |info| {
        let msg = info
            .payload()
            .downcast_ref::<String>()
            .map(String::as_str)
            .or_else(|| info.payload().downcast_ref::<&str>().copied())
            .unwrap_or("");
        if msg.starts_with("failed printing to stdout") && msg.contains("Broken pipe") {
            std::process::exit(0);
        }
        default(info);
    }));
}

fn main() -> ExitCode {
    exit_quietly_on_closed_stdout();
    match run() {
        Ok(code) => code,
        Err(e) if is_broken_pipe(&e) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            // A damaged dataset exits 1 from every command that reads one, as `verify` and
            // `merge` do; anything else that stops a command exits 2.
            let damaged = e.chain().any(|c| {
                matches!(
                    c.downcast_ref::<sweep::SweepError>(),
                    Some(sweep::SweepError::Damaged { .. })
                )
            });
            ExitCode::from(if damaged { 1 } else { 2 })
        }
    }
}
