//! # gearsim-python
//!
//! The extension module `gearsim._native` under the Python package `gearsim` (python/gearsim,
//! the typed layer users import; docs/python.md). Glue only, like the `gearsim` binary: every
//! computation is a call of the libraries' public entry points, so a case run from Python is
//! the case `gearsim simulate` runs, and a sweep the dataset `gearsim sweep` writes.
//!
//! In order of use:
//! 1. [`config::Config`]: a model configuration (`preset`, TOML or JSON, dotted-path `set`).
//! 2. [`case::simulate`] and [`case::simulate_many`]: cases in process, the signals lent to
//!    numpy without a copy ([`case::Column`]), the features, summary and power ledger.
//! 3. [`spec::Spec`], [`spec::run_sweep`], [`spec::dry_run`]: sweeps into a Parquet dataset.
//!
//! The solver never holds the interpreter: [`background::run`] runs the work on a thread of its
//! own while the calling thread, the GIL released, waits for it and for Ctrl-C. [`errors`] turns
//! the libraries' errors into the package's exceptions with the CLI's messages;
//! [`convert`] moves JSON values across.
//!
//! Reading a dataset back needs nothing of Rust: `gearsim.open` is pyarrow.

use pyo3::prelude::*;

pub mod background;
pub mod case;
pub mod config;
pub mod convert;
pub mod errors;
pub mod spec;

/// The compiled part of the `gearsim` package; import `gearsim`, not this module.
#[pymodule(name = "_native")]
fn native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add("PRESETS", gearsim_core::presets::PRESETS.to_vec())?;
    m.add_class::<config::Config>()?;
    m.add_class::<case::Column>()?;
    m.add_class::<spec::Spec>()?;
    m.add_function(wrap_pyfunction!(config::preset, m)?)?;
    m.add_function(wrap_pyfunction!(case::simulate, m)?)?;
    m.add_function(wrap_pyfunction!(case::simulate_many, m)?)?;
    m.add_function(wrap_pyfunction!(spec::run_sweep, m)?)?;
    m.add_function(wrap_pyfunction!(spec::dry_run, m)?)?;
    Ok(())
}
