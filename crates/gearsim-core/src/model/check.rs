//! Range checks shared by the model's validation: each returns the [`ConfigError`] that names
//! the field, the value and what is allowed. NaN and infinities fail every check.

use crate::error::ConfigError;

/// `Ok` when `v` is finite and in `(lo, hi]` (`lo_open`) or `\[lo, hi\]`.
pub(crate) fn finite_in(
    field: &str,
    v: f64,
    lo: f64,
    hi: f64,
    lo_open: bool,
    allowed: &str,
) -> Result<(), ConfigError> {
    let ok = v.is_finite() && if lo_open { v > lo } else { v >= lo } && v <= hi;
    if ok { Ok(()) } else { Err(ConfigError::range(field, v, allowed)) }
}

/// `Ok` when `v` is finite and in `[lo, hi)`.
pub(crate) fn finite_below(
    field: &str,
    v: f64,
    lo: f64,
    hi: f64,
    allowed: &str,
) -> Result<(), ConfigError> {
    if v.is_finite() && v >= lo && v < hi {
        Ok(())
    } else {
        Err(ConfigError::range(field, v, allowed))
    }
}

/// `Ok` when `v` is a finite number > 0.
pub(crate) fn positive(field: &str, v: f64) -> Result<(), ConfigError> {
    finite_in(field, v, 0.0, f64::INFINITY, true, "must be a finite number > 0")
}

/// `Ok` when `v` is a finite number >= 0.
pub(crate) fn non_negative(field: &str, v: f64) -> Result<(), ConfigError> {
    finite_in(field, v, 0.0, f64::INFINITY, false, "must be a finite number >= 0")
}

/// `Ok` when `v` is a whole number in `lo..=hi`.
pub(crate) fn count_in(field: &str, v: u32, lo: u32, hi: u32) -> Result<(), ConfigError> {
    if (lo..=hi).contains(&v) {
        Ok(())
    } else {
        Err(ConfigError::range(field, v, format!("must be a whole number in {lo}..={hi}")))
    }
}
