//! # gearsim-core
//!
//! The dynamics of a gearbox with damaged teeth, after the paper *Investigation of dynamic
//! processes in a gearbox with defects*: an asynchronous motor, finite-element torsion shafts,
//! spur gears whose every tooth is its own mass-spring body, Hertz / Lankarani-Nikravesh tooth
//! contact with backlash, and defects as a loss of tooth bending stiffness.
//!
//! In order of use:
//! 1. [`config::ModelConfig`]: what a user writes (TOML or JSON); [`presets::paper`] is the
//!    paper's gearbox.
//! 2. [`model::Model::new`]: validation into a resolved model (errors name field, value and the
//!    allowed range; warnings for suspicious but legal input).
//! 3. [`solver::simulate`]: runs the model, pushing samples of the named signals into a
//!    [`signals::Observer`] such as [`signals::SignalBuffer`].
//! 4. [`features`]: diagnostic features of the signals.
//!
//! ```
//! use gearsim_core::{presets, signals::SignalBuffer, solver};
//!
//! let config = presets::paper().with_overrides(&["sim.t_end_s=0.01", "sim.steady_start_s=0"])?;
//! let (model, warnings) = gearsim_core::validate(&config)?;
//! let mut samples = SignalBuffer::default();
//! let stats = solver::simulate(&model, &mut samples)?;
//! assert_eq!(stats.steps, 1000);
//! assert!(samples.get("gear1_omega").is_some() && warnings.iter().all(|w| w.code != "dt-contact"));
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
//!
//! Architecture invariant: this crate does no I/O. No files, no terminal, no clocks other than
//! the wall time it reports; callers at the edges (the `sweep` crate, the `gearsim` binary) do
//! that.

pub mod acquisition;
pub mod annex_a;
pub mod case;
pub mod config;
pub mod error;
pub mod fe;
pub mod features;
pub mod housing;
pub mod model;
pub mod modes;
pub mod presets;
pub mod rng;
pub mod signals;
pub mod solver;

pub use config::ModelConfig;
pub use error::{ConfigError, SimError};
pub use model::Model;

/// Validates `config` into a [`Model`] with every warning: the model's own
/// ([`Model::new`]) and the configured integrator's about the time step
/// ([`solver::dt_warnings`]). What the binary and the sweeps call before running a case.
pub fn validate(config: &ModelConfig) -> Result<(Model, Vec<model::Warning>), ConfigError> {
    let (model, mut warnings) = Model::new(config)?;
    warnings.extend(solver::dt_warnings(&model));
    Ok((model, warnings))
}
