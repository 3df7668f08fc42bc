//! Errors of the bond model: every variant names the field at fault and how to fix it.

use thiserror::Error;

/// A bad bond table, bad bond options, or an output failure.
#[derive(Debug, Error)]
pub enum BondError {
    /// The bond table text could not be parsed.
    #[error("bond table: {0} (expected [[bond]] entries with group, pairs, sn, st, sigma_c, tau_c, radius)")]
    Parse(String),
    /// A value is out of range.
    #[error("invalid `{field}` = {value}: {fix}")]
    Invalid {
        /// The field, e.g. `bond[3].sn`.
        field: String,
        /// The offending value, as text.
        value: String,
        /// What a valid value looks like.
        fix: String,
    },
    /// A file could not be read.
    #[error("cannot read `{path}`: {message} (check the path)")]
    Read {
        /// The path.
        path: String,
        /// The operating system's message.
        message: String,
    },
    /// Writing output failed.
    #[error(transparent)]
    Output(#[from] dem_core::output::OutputError),
}

impl BondError {
    /// Shorthand for [`BondError::Invalid`].
    pub fn invalid(field: impl Into<String>, value: impl ToString, fix: impl Into<String>) -> Self {
        BondError::Invalid { field: field.into(), value: value.to_string(), fix: fix.into() }
    }
}

/// Checks that `v` is finite and > 0.
pub(crate) fn positive(field: &str, v: f64) -> Result<f64, BondError> {
    if v.is_finite() && v > 0.0 { Ok(v) } else { Err(BondError::invalid(field, v, "must be a finite number > 0")) }
}

/// Checks that `v` is finite and >= 0.
pub(crate) fn non_negative(field: &str, v: f64) -> Result<f64, BondError> {
    if v.is_finite() && v >= 0.0 { Ok(v) } else { Err(BondError::invalid(field, v, "must be a finite number >= 0")) }
}
