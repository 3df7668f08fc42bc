//! Atomic file writes: result files are never half-written.
//!
//! The bytes go to a temporary file in the same directory as the target (so the final rename
//! never crosses a file system), which is flushed and synced to disk, then renamed over the
//! target. A reader (ParaView polling a running simulation, a restart after a crash) therefore
//! sees either the old complete file or the new complete file, never a truncated one. On any
//! error, or a panic inside the writer closure, the temporary file is removed and the target
//! is left as it was.

use std::fs::{File, OpenOptions};
use std::io::{self, BufWriter, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

use super::OutputError;

/// Writes `bytes` to `path` atomically, replacing any existing file.
///
/// Use it for every result file, so that an interrupted run never leaves a truncated file that
/// ParaView or a restart would choke on.
///
/// ```
/// let path = std::env::temp_dir().join(format!("dem_atomic_doc_{}.txt", std::process::id()));
/// dem_core::output::write_atomic(&path, b"complete")?;
/// assert_eq!(std::fs::read(&path).unwrap(), b"complete");
/// # std::fs::remove_file(&path).ok();
/// # Ok::<(), dem_core::output::OutputError>(())
/// ```
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), OutputError> {
    write_atomic_with(path, |w| w.write_all(bytes))
}

/// Writes whatever `f` writes to `path` atomically, replacing any existing file.
///
/// Use it to stream large output without building it in memory first; if `f` returns an
/// error (or panics) the target keeps its previous content and no temporary file remains.
pub fn write_atomic_with(path: &Path, f: impl FnOnce(&mut dyn Write) -> io::Result<()>) -> Result<(), OutputError> {
    let file_name = path.file_name().ok_or_else(|| {
        OutputError::io(
            path,
            io::Error::new(io::ErrorKind::InvalidInput, "the path has no file name; give a file path such as `out/frame.vtu`"),
        )
    })?;
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
        _ => PathBuf::from("."),
    };

    let (file, tmp_path) = create_temp(&dir, file_name)?;
    // Removes the temporary file on every early return and on unwinding.
    let mut guard = TempGuard { path: Some(tmp_path.clone()) };

    let mut writer = BufWriter::new(file);
    f(&mut writer).map_err(|e| OutputError::io(path, e))?;
    let file = writer.into_inner().map_err(|e| OutputError::io(path, e.into_error()))?;
    file.sync_all().map_err(|e| OutputError::io(path, e))?;
    drop(file);

    std::fs::rename(&tmp_path, path).map_err(|e| OutputError::io(path, e))?;
    guard.path = None;
    sync_dir(&dir);
    Ok(())
}

/// Creates a fresh, uniquely named temporary file next to the target.
fn create_temp(dir: &Path, file_name: &std::ffi::OsStr) -> Result<(File, PathBuf), OutputError> {
    static COUNTER: AtomicU64 = AtomicU64::new(0);
    let mut last_err = None;
    for _ in 0..16 {
        let n = COUNTER.fetch_add(1, Ordering::Relaxed);
        let mut name = std::ffi::OsString::from(".");
        // A name near the file system's limit (255 bytes) has no room for the suffix: its
        // temporary file is named by a hash of it instead.
        if file_name.len() > 200 {
            let h =
                file_name.as_encoded_bytes().iter().fold(0xcbf2_9ce4_8422_2325u64, |h, &b| (h ^ b as u64).wrapping_mul(0x100_0000_01b3));
            name.push(format!("dem-{h:016x}"));
        } else {
            name.push(file_name);
        }
        name.push(format!(".{}.{}.tmp", std::process::id(), n));
        let tmp = dir.join(name);
        match OpenOptions::new().write(true).create_new(true).open(&tmp) {
            Ok(f) => return Ok((f, tmp)),
            Err(e) if e.kind() == io::ErrorKind::AlreadyExists => last_err = Some(e),
            Err(e) => return Err(OutputError::io(dir.join(file_name), e)),
        }
    }
    Err(OutputError::io(dir.join(file_name), last_err.unwrap_or_else(|| io::Error::other("could not create a temporary file"))))
}

/// Makes the rename durable where the platform allows syncing a directory (best effort).
fn sync_dir(dir: &Path) {
    #[cfg(unix)]
    if let Ok(d) = File::open(dir) {
        let _ = d.sync_all();
    }
    #[cfg(not(unix))]
    let _ = dir;
}

/// Deletes the temporary file unless the write was committed.
struct TempGuard {
    path: Option<PathBuf>,
}

impl Drop for TempGuard {
    fn drop(&mut self) {
        if let Some(p) = self.path.take() {
            let _ = std::fs::remove_file(p);
        }
    }
}

#[cfg(test)]
mod tests {
    /// A file name of 250 bytes (the limit is 255) still writes: its temporary file is
    /// named by a hash, not by the name plus a suffix that would pass the limit.
    #[test]
    fn a_name_near_the_limit_writes() {
        let dir = std::env::temp_dir().join(format!("dem_atomic_long_{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join(format!("{}.vtu", "p".repeat(246)));
        super::write_atomic(&path, b"complete").unwrap();
        assert_eq!(std::fs::read(&path).unwrap(), b"complete");
        assert_eq!(std::fs::read_dir(&dir).unwrap().count(), 1, "no temporary file is left");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
