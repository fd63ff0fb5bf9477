//! The libraries' errors as the package's exceptions (defined in `gearsim/_errors.py`, so
//! that each can also be a `ValueError` or a `RuntimeError`). The message is the one the CLI
//! prints after `error: ` and its context; the parts of it a program may want (the field, the
//! value, where a spec went wrong, when a run diverged) are attributes besides.

use gearsim_core::case::CaseError;
use gearsim_core::features::FeatureError;
use gearsim_core::{ConfigError, SimError};
use pyo3::exceptions::PyKeyboardInterrupt;
use pyo3::prelude::*;
use pyo3::types::PyDict;
use sweep::{SpecError, SweepError};

/// An instance of `gearsim._errors.<class>` with `message` and the keyword attributes `attrs`.
fn raise<'py>(
    py: Python<'py>,
    class: &str,
    message: String,
    attrs: impl FnOnce(&Bound<'py, PyDict>) -> PyResult<()>,
) -> PyErr {
    let made = (|| -> PyResult<PyErr> {
        let kwargs = PyDict::new(py);
        attrs(&kwargs)?;
        let cls = py.import("gearsim._errors")?.getattr(class)?;
        Ok(PyErr::from_value(cls.call((message,), Some(&kwargs))?))
    })();
    made.unwrap_or_else(|e| e)
}

/// A configuration the core rejected: `ConfigError` with `field` (the dotted path, or `None`
/// for a document that does not parse), `value` and `allowed`.
pub fn config_error(py: Python<'_>, e: &ConfigError) -> PyErr {
    config_error_in(py, e, None)
}

/// [`config_error`] of the model file `file` (the message starts `in FILE: `, as the CLI's).
pub fn config_error_in(py: Python<'_>, e: &ConfigError, file: Option<&str>) -> PyErr {
    let (field, value, allowed) = match e {
        ConfigError::Parse(_) => (None, None, None),
        ConfigError::OutOfRange { field, value, allowed } => {
            (Some(field), Some(value), Some(allowed))
        }
        ConfigError::BadReference { field, value, reason } => {
            (Some(field), Some(value), Some(reason))
        }
        ConfigError::Override { path, reason } => (Some(path), None, Some(reason)),
    };
    let message = match file {
        Some(f) => format!("in {f}: {e}"),
        None => e.to_string(),
    };
    raise(py, "ConfigError", message, |k| {
        k.set_item("field", field)?;
        k.set_item("value", value)?;
        k.set_item("allowed", allowed)
    })
}

/// Feature or sensor settings the core rejected (or features it could not compute).
pub fn feature_error(py: Python<'_>, e: &FeatureError) -> PyErr {
    let field = match e {
        FeatureError::OutOfRange { field, .. } => Some(field.as_str()),
        _ => None,
    };
    raise(py, "FeatureError", e.to_string(), |k| k.set_item("field", field))
}

/// `[table]` settings (`sensor`, `features`) that do not parse or name an unknown field: a
/// `FeatureError` whose message is the parser's, after the table's name.
pub fn settings_error(py: Python<'_>, table: &str, e: impl std::fmt::Display) -> PyErr {
    let message = format!("[{table}]: {}", e.to_string().trim());
    raise(py, "FeatureError", message, |k| k.set_item("field", py.None()))
}

/// A simulation that stopped: `SimulationError` with `kind` (`diverged`, `stalled`), the time
/// and, for a divergence, the step and the degree of freedom. A run stopped by the caller is
/// the `KeyboardInterrupt` that stopped it (raised by [`crate::background::run`]); one that
/// gets here was stopped by nothing of Python's and says so.
pub fn sim_error(py: Python<'_>, e: &SimError) -> PyErr {
    let (kind, time_s, step, location) = match e {
        SimError::Diverged { time_s, step, location, .. } => {
            ("diverged", *time_s, Some(*step), Some(location.as_str()))
        }
        SimError::Stalled { time_s, .. } => ("stalled", *time_s, None, None),
        SimError::Cancelled { .. } => return PyKeyboardInterrupt::new_err(e.to_string()),
    };
    raise(py, "SimulationError", e.to_string(), |k| {
        k.set_item("kind", kind)?;
        k.set_item("time_s", time_s)?;
        k.set_item("step", step)?;
        k.set_item("location", location)
    })
}

/// A case that produced no result, by what went wrong.
pub fn case_error(py: Python<'_>, e: &CaseError) -> PyErr {
    match e {
        CaseError::Config(c) => config_error(py, c),
        CaseError::Sim(s) => sim_error(py, s),
        CaseError::Feature(f) => feature_error(py, f),
    }
}

/// A spec that cannot be used: `SpecError` with `file`, `line`, `col` (0 when the error has
/// no place in the text) and `field`.
pub fn spec_error(py: Python<'_>, e: &SpecError) -> PyErr {
    raise(py, "SpecError", e.to_string(), |k| {
        k.set_item("file", &e.file)?;
        k.set_item("line", e.line)?;
        k.set_item("col", e.col)?;
        k.set_item("field", (!e.field.is_empty()).then_some(&e.field))
    })
}

/// A sweep that could not run or finish: `SweepError` with `kind`, the variant in snake case
/// (`already_holds`, `other_spec`, `locked`, `memory`, `io`, ...).
pub fn sweep_error(py: Python<'_>, e: &SweepError) -> PyErr {
    let kind = match e {
        SweepError::Spec(s) => return spec_error(py, s),
        SweepError::Io { .. } => "io",
        SweepError::Data { .. } => "data",
        SweepError::OtherSpec { .. } => "other_spec",
        SweepError::PartOfAnotherSpec { .. } => "part_of_another_spec",
        SweepError::NotADataset { .. } => "not_a_dataset",
        SweepError::AlreadyHolds { .. } => "already_holds",
        SweepError::Threads { .. } => "threads",
        SweepError::ThreadPool { .. } => "thread_pool",
        SweepError::CompactRefused { .. } => "compact_refused",
        SweepError::Locked { .. } => "locked",
        SweepError::Memory(_) => "memory",
        SweepError::Refeature { .. } => "refeature",
        SweepError::Link { .. } => "link",
        SweepError::NotRegular { .. } => "not_regular",
        SweepError::Damaged { .. } => "damaged",
        SweepError::Case { .. } => "case",
    };
    raise(py, "SweepError", e.to_string(), |k| k.set_item("kind", kind))
}

/// Bad arguments of the Python API itself (not of a config or spec), as a `ValueError` of
/// the package naming the argument.
pub fn argument_error(py: Python<'_>, argument: &str, message: impl std::fmt::Display) -> PyErr {
    raise(py, "ArgumentError", format!("`{argument}`: {message}"), |k| {
        k.set_item("argument", argument)
    })
}
