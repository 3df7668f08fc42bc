//! VTK XML output (ParaView): particle frames, line cells, surfaces and the `.pvd` index.
//!
//! * [`vtk`]: a plain [`Frame`] (points, one kind of cell, point and cell fields) written to
//!   and read from VTK XML UnstructuredGrid files (`.vtu`), plus the conversion between a
//!   [`Snapshot`](crate::Snapshot) and a particle frame.
//! * [`paraview`]: `open_in_paraview.py`, the pvpython script written beside every `.pvd`
//!   (spheres scaled by radius, bonds as lines, walls as surfaces, coloured by speed).
//! * [`pvd`]: the ParaView time-series index (`.pvd`) with several parts per time step
//!   (particles, contacts, walls, bonds, ...), and [`FrameSeries`], which names the files and
//!   keeps the index up to date after every frame.
//! * [`atomic`]: every result file is written to a temporary file in the same directory and
//!   renamed into place, so a crash or a full disk never leaves a half-written file behind.
//!
//! The `.vtu` files hold little-endian binary data arrays, base64-encoded inline
//! (`format="binary"`, `header_type="UInt64"`, no compression), with `Float64` coordinates and
//! fields and `Int64` integer fields, so values read back bit for bit. VTK 9 and ParaView read
//! them directly.
//!
//! ```
//! use dem_core::output::{Cells, Field, FieldData, Frame, read_vtu, write_vtu};
//!
//! let frame = Frame {
//!     points: vec![[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]],
//!     cells: Cells::Lines(vec![[0, 1]]),
//!     point_fields: vec![],
//!     cell_fields: vec![Field::new("force", FieldData::Scalars(vec![2.5]))],
//! };
//! let path = std::env::temp_dir().join(format!("dem_output_doc_{}.vtu", std::process::id()));
//! write_vtu(&path, &frame)?;
//! assert_eq!(read_vtu(&path)?, frame);
//! # std::fs::remove_file(&path).ok();
//! # Ok::<(), dem_core::output::OutputError>(())
//! ```

use std::path::PathBuf;

pub mod atomic;
pub mod lock;
pub mod paraview;
pub mod pvd;
pub mod vtk;

pub use atomic::{write_atomic, write_atomic_with};
pub use pvd::{FrameSeries, PvdEntry, PvdIndex};
pub use vtk::{Cells, Field, FieldData, Frame, read_snapshot, read_vtu, snapshot_frame, snapshot_from_frame, write_vtu};

/// Everything that can go wrong while writing or reading result files.
///
/// Each message names the file (where there is one) and says what to do about it.
#[derive(Debug, thiserror::Error)]
pub enum OutputError {
    /// The operating system refused a read, write, rename or directory creation.
    #[error(
        "I/O error on `{}`: {source} (check that the directory exists and is writable, \
         that the disk is not full, and for reading that the file exists)",
        .path.display()
    )]
    Io {
        /// The file or directory concerned.
        path: PathBuf,
        /// The underlying error.
        #[source]
        source: std::io::Error,
    },

    /// A file is not a VTK XML file that this module can read, or vtkio refused to encode one.
    #[error("VTK file `{}`: {message}", .path.display())]
    Vtk {
        /// The file concerned.
        path: PathBuf,
        /// What is wrong and what to do.
        message: String,
    },

    /// A field that is required (e.g. `radius` for particles) is absent.
    #[error(
        "the frame{} has no point field `{field}`; add it (for a file from another code, e.g. \
         with a ParaView Calculator filter, then save as .vtu in binary or ASCII mode)",
        at(.path)
    )]
    MissingField {
        /// The file the frame came from, where known.
        path: Option<PathBuf>,
        /// The missing field's name.
        field: String,
    },

    /// A frame is inconsistent: a field of the wrong length or kind, an out-of-range cell
    /// index, a non-finite value, an unusable name.
    #[error("invalid frame{}: `{field}` {reason}", at(.path))]
    InvalidFrame {
        /// The file being written or read, where known.
        path: Option<PathBuf>,
        /// The field (or `points`, `cells`, ...) at fault.
        field: String,
        /// What is wrong and how to fix it.
        reason: String,
    },

    /// A series prefix or part name that cannot be used in a file name.
    #[error("invalid {what} name {name:?}: {reason}")]
    InvalidName {
        /// `prefix` or `part`.
        what: &'static str,
        /// The rejected name.
        name: String,
        /// Why, and what to use instead.
        reason: String,
    },

    /// The output directory is being written by another run.
    #[error(
        "the output directory `{}` is in use by {holder} (its lock file `.dem-run.lock`); wait for that run \
         to end or give this one another output directory",
        .dir.display()
    )]
    Locked {
        /// The directory.
        dir: PathBuf,
        /// Who holds it (`process 1234`).
        holder: String,
    },

    /// A fresh run's output directory holds the results of an earlier run.
    #[error(
        "the output directory `{}` holds the results of an earlier run ({files}); continue that run with \
         --resume, replace its results with --force, or give this run another output directory",
        .dir.display()
    )]
    EarlierResults {
        /// The directory.
        dir: PathBuf,
        /// Some of the files found.
        files: String,
    },

    /// A `.pvd` index that cannot be written or parsed.
    #[error("ParaView index `{}`: {message}", .path.display())]
    Pvd {
        /// The `.pvd` file.
        path: PathBuf,
        /// What is wrong and what to do.
        message: String,
    },
}

impl OutputError {
    /// An [`OutputError::Io`] for `path`.
    pub(crate) fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        OutputError::Io { path: path.into(), source }
    }

    /// The same error, attributed to `path` where it had no file yet.
    ///
    /// Lets a check written for in-memory frames name the file being written or read.
    pub fn with_path(self, path: &std::path::Path) -> Self {
        match self {
            OutputError::MissingField { path: None, field } => OutputError::MissingField { path: Some(path.to_path_buf()), field },
            OutputError::InvalidFrame { path: None, field, reason } => {
                OutputError::InvalidFrame { path: Some(path.to_path_buf()), field, reason }
            }
            OutputError::Vtk { path: p, message } if p.as_os_str().is_empty() => OutputError::Vtk { path: path.to_path_buf(), message },
            other => other,
        }
    }
}

/// " for `path`" or nothing, for messages about a frame that may or may not come from a file.
fn at(path: &Option<PathBuf>) -> String {
    match path {
        Some(p) => format!(" for `{}`", p.display()),
        None => String::new(),
    }
}
