//! One error type for the crate, so callers (the `straw` CLI, scripts) can show a message
//! that names the offending input and says how to fix it.

use std::path::Path;

/// Everything that can go wrong while reading, measuring or comparing.
///
/// Every variant names what was wrong (a field, a file and line, a slice) and carries a
/// `fix` hint, because these errors are shown to users of external data files.
#[derive(Debug, thiserror::Error)]
pub enum AnalysisError {
    /// A value handed in from memory is unusable (empty pile, NaN, mismatched lengths).
    #[error("{what}: {problem}; {fix}")]
    Invalid {
        /// The field or object at fault, e.g. `snapshot.radius[3]`.
        what: String,
        /// What is wrong with it.
        problem: String,
        /// How to fix it.
        fix: String,
    },
    /// A text file (CSV, TOML) has a bad entry at a known line and column.
    #[error("{source_name}: line {line}, column `{column}`: {problem}; {fix}")]
    Parse {
        /// File name (or `<memory>` for text parsed from a string).
        source_name: String,
        /// 1-based line number.
        line: usize,
        /// Column (CSV header name) or field (TOML key) at fault.
        column: String,
        /// What is wrong.
        problem: String,
        /// How to fix it.
        fix: String,
    },
    /// A structured file (TOML, JSON) does not match the expected schema.
    #[error("{source_name}: line {line}: {message}; {fix}")]
    Format {
        /// File name (or `<memory>`).
        source_name: String,
        /// 1-based line of the offending entry (0 when the parser gave no position).
        line: usize,
        /// The parser's message (names the key at fault).
        message: String,
        /// How to fix it.
        fix: String,
    },
    /// A stacking-angle slice could not be measured.
    #[error("stacking angle, slice at {azimuth_deg} deg: {problem}; {fix}")]
    Slice {
        /// Azimuth of the slice \[degrees\].
        azimuth_deg: f64,
        /// What went wrong.
        problem: String,
        /// How to fix it (usually a configuration field to change).
        fix: String,
    },
    /// One flank of a stacking-angle silhouette could not be measured.
    #[error("stacking angle, silhouette viewed from {view_deg} deg, {side} flank: {problem}; {fix}")]
    Silhouette {
        /// Azimuth of the camera \[degrees\].
        view_deg: f64,
        /// `left` or `right` (as the camera sees it), or `both`.
        side: String,
        /// What went wrong.
        problem: String,
        /// How to fix it.
        fix: String,
    },
    /// A file could not be read or written.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: String,
        /// The operating-system error.
        #[source]
        source: std::io::Error,
    },
    /// A VTK frame could not be read or converted (the message names the file and field).
    #[error("{0}")]
    Vtk(#[from] dem_core::output::OutputError),
    /// A plot could not be drawn.
    #[error("plot `{what}`: {message}")]
    Plot {
        /// Which plot.
        what: String,
        /// The backend's message.
        message: String,
    },
}

/// Short alias used throughout the crate.
pub type Result<T, E = AnalysisError> = std::result::Result<T, E>;

impl AnalysisError {
    /// An [`AnalysisError::Invalid`] from three displayable parts.
    pub(crate) fn invalid(what: impl Into<String>, problem: impl Into<String>, fix: impl Into<String>) -> Self {
        AnalysisError::Invalid { what: what.into(), problem: problem.into(), fix: fix.into() }
    }

    /// An [`AnalysisError::Parse`] error.
    pub(crate) fn parse(
        source_name: &str,
        line: usize,
        column: impl Into<String>,
        problem: impl Into<String>,
        fix: impl Into<String>,
    ) -> Self {
        AnalysisError::Parse { source_name: source_name.to_string(), line, column: column.into(), problem: problem.into(), fix: fix.into() }
    }

    /// An [`AnalysisError::Io`] error for `path`.
    pub(crate) fn io(path: &Path, source: std::io::Error) -> Self {
        AnalysisError::Io { path: path.display().to_string(), source }
    }

    /// An [`AnalysisError::Plot`] error from any backend error.
    pub(crate) fn plot(what: &str, err: impl std::fmt::Display) -> Self {
        AnalysisError::Plot { what: what.to_string(), message: err.to_string() }
    }
}

/// Fails with a message naming `what` when `v` is NaN or infinite.
pub(crate) fn check_finite(what: impl FnOnce() -> String, v: f64) -> Result<f64> {
    if v.is_finite() {
        Ok(v)
    } else {
        Err(AnalysisError::invalid(
            what(),
            format!("value {v} is not a finite number"),
            "remove or correct the entry (NaN and infinities cannot be measured)",
        ))
    }
}
