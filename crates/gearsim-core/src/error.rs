//! Error types of the core: bad configuration, and a simulation that could not go on.

use thiserror::Error;

/// A configuration that cannot be turned into a model. Every variant names the field (as a
/// dotted path such as `meshes.0.gap_m`), the value and what is allowed.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum ConfigError {
    /// The text did not parse or had an unknown key or a wrong type.
    #[error("invalid configuration: {0}")]
    Parse(String),
    /// A value outside its allowed range.
    #[error("`{field}` = {value}: {allowed}")]
    OutOfRange {
        /// Dotted path of the field.
        field: String,
        /// The value given, as written.
        value: String,
        /// What is allowed.
        allowed: String,
    },
    /// A name that refers to nothing (a shaft to an unknown gear, a defect on tooth 31 of 30).
    #[error("`{field}` = {value:?}: {reason}")]
    BadReference {
        /// Dotted path of the field.
        field: String,
        /// The value given.
        value: String,
        /// Why it does not resolve.
        reason: String,
    },
    /// A `--set PATH=VALUE` override that does not resolve.
    #[error("override `{path}`: {reason}")]
    Override {
        /// The path as given.
        path: String,
        /// Why it failed.
        reason: String,
    },
}

impl ConfigError {
    /// Shorthand for [`ConfigError::OutOfRange`].
    pub fn range(
        field: impl Into<String>,
        value: impl ToString,
        allowed: impl Into<String>,
    ) -> Self {
        Self::OutOfRange { field: field.into(), value: value.to_string(), allowed: allowed.into() }
    }
}

/// A simulation that stopped before its end.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum SimError {
    /// The state became NaN or infinite, or grew beyond any physical size.
    #[error("diverged at t = {time_s:.6} s (step {step}): {location}: {detail}")]
    Diverged {
        /// Simulated time \[s\].
        time_s: f64,
        /// Step number.
        step: u64,
        /// Which degree of freedom (`gear1 tooth 3`, `mesh1 pair 12`, `shaft node 4`).
        location: String,
        /// What was seen.
        detail: String,
    },
    /// The motor could not carry the load: its speed fell to zero (the load exceeds what its
    /// characteristic can give, e.g. the Kloss breakdown torque).
    #[error("motor stalled at t = {time_s:.6} s: {detail}")]
    Stalled {
        /// Simulated time \[s\].
        time_s: f64,
        /// What was seen.
        detail: String,
    },
    /// The caller asked to stop (time limit, Ctrl-C).
    #[error("stopped by the caller at t = {time_s:.6} s")]
    Cancelled {
        /// Simulated time reached \[s\].
        time_s: f64,
    },
}

impl SimError {
    /// Time \[s\], step and location of a divergence; `None` for a stall or a cancelled run.
    pub fn place(&self) -> Option<(f64, u64, &str)> {
        match self {
            SimError::Diverged { time_s, step, location, .. } => Some((*time_s, *step, location)),
            SimError::Cancelled { .. } | SimError::Stalled { .. } => None,
        }
    }
}
