//! Errors of the geometry crate. Each names the field or file at fault and the fix.

use dem_core::ConfigError;
use std::path::PathBuf;

/// Something wrong with a wall description or a mesh file, found before the run.
#[derive(Debug, thiserror::Error)]
pub enum GeometryError {
    /// A scene-level problem (bad value, unknown material, missing interaction ...).
    #[error(transparent)]
    Config(#[from] ConfigError),
    /// A mesh file could not be read.
    #[error("mesh file `{}`: {source} (check the path; relative paths are taken from the walls file's directory)", .path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The operating system's error.
        #[source]
        source: std::io::Error,
    },
    /// A mesh file is malformed.
    #[error("mesh file `{}`, line {line}: {message}", .path.display())]
    Mesh {
        /// The file.
        path: PathBuf,
        /// 1-based line (0 for binary STL or whole-file problems).
        line: usize,
        /// What is wrong and what to do.
        message: String,
    },
    /// The walls TOML could not be parsed.
    #[error("walls: {0}")]
    Parse(String),
}

impl GeometryError {
    /// Shorthand for an invalid field.
    pub fn invalid(field: impl Into<String>, value: impl ToString, fix: impl Into<String>) -> Self {
        GeometryError::Config(ConfigError::invalid(field, value, fix))
    }
}
