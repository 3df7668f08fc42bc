//! One run per output directory.
//!
//! Two runs writing into one directory mix their frames and checkpoints without an error
//! (frame 0 of one run, the rest of the other). A run therefore holds a lock file,
//! `.dem-run.lock`, in its output directory for as long as it writes there:
//!
//! - a second run (another process, or another experiment of this one) gets
//!   [`OutputError::Locked`], naming the process that holds the directory;
//! - a lock left by a run that was killed (its process no longer exists) is stale: the next
//!   run removes it, with the hidden temporary files the killed run's atomic writes left
//!   ([`super::atomic`]), and goes on;
//! - a fresh run into a directory that holds an earlier run's results (`.pvd`, `.vtu`,
//!   `.ckpt`) is refused ([`OutputError::EarlierResults`]) unless it continues that run
//!   ([`Claim::Continue`], a resume or a branch) or is told to replace them
//!   ([`Claim::Overwrite`], the command line's `--force`), which deletes those files first
//!   so that no frame of the earlier run survives beside the new ones.
//!
//! ```
//! use dem_core::output::lock::{Claim, RunLock};
//! let dir = std::env::temp_dir().join(format!("dem_lock_doc_{}", std::process::id()));
//! # let _ = std::fs::remove_dir_all(&dir);
//! let lock = RunLock::acquire(&dir, Claim::Fresh)?;
//! // The directory is taken while the lock lives.
//! assert!(RunLock::acquire(&dir, Claim::Continue).is_err());
//! drop(lock);
//! assert!(RunLock::acquire(&dir, Claim::Continue).is_ok());
//! # std::fs::remove_dir_all(&dir).ok();
//! # Ok::<(), dem_core::output::OutputError>(())
//! ```

use std::io::{self, Write};
use std::path::{Path, PathBuf};

use super::OutputError;

/// The lock file's name inside an output directory.
pub const LOCK_FILE: &str = ".dem-run.lock";

/// What a run means to do with the results already in its directory.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Claim {
    /// A new run: the directory must not hold an earlier run's results.
    Fresh,
    /// It continues the run whose results are there (a resume, a branch, a later stage).
    Continue,
    /// It replaces them: the earlier run's frames, index and checkpoints are deleted.
    Overwrite,
}

static OVERWRITE_BY_DEFAULT: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(false);

/// Makes every experiment built after it in this process replace earlier results in its
/// directory (a command line's `--force`, once for the whole process); each
/// experiment can still set its own ([`crate::model::Experiment::set_overwrite`]).
pub fn set_overwrite_by_default(overwrite: bool) {
    OVERWRITE_BY_DEFAULT.store(overwrite, std::sync::atomic::Ordering::Relaxed);
}

/// Whether experiments replace earlier results unless told otherwise (false unless
/// [`set_overwrite_by_default`] said so).
pub fn overwrite_by_default() -> bool {
    OVERWRITE_BY_DEFAULT.load(std::sync::atomic::Ordering::Relaxed)
}

/// The lock of one output directory, released (the file removed) when dropped.
#[derive(Debug)]
pub struct RunLock {
    path: PathBuf,
}

impl RunLock {
    /// Takes `dir` (created if absent) for this run; see the [module docs](self).
    pub fn acquire(dir: &Path, claim: Claim) -> Result<RunLock, OutputError> {
        std::fs::create_dir_all(dir).map_err(|e| OutputError::io(dir, e))?;
        let path = dir.join(LOCK_FILE);
        // Two tries: the second after removing a stale lock.
        for _ in 0..2 {
            match std::fs::OpenOptions::new().write(true).create_new(true).open(&path) {
                Ok(mut f) => {
                    let started = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map_or(0, |d| d.as_secs());
                    writeln!(f, "pid = {}\nstarted = {started}", std::process::id()).map_err(|e| OutputError::io(&path, e))?;
                    let lock = RunLock { path };
                    clean_leftovers(dir);
                    match claim {
                        Claim::Continue => {}
                        Claim::Fresh => {
                            let earlier = earlier_results(dir);
                            if !earlier.is_empty() {
                                return Err(OutputError::EarlierResults { dir: dir.to_path_buf(), files: summary(&earlier) });
                            }
                        }
                        Claim::Overwrite => {
                            for f in earlier_results(dir) {
                                std::fs::remove_file(&f).map_err(|e| OutputError::io(&f, e))?;
                                if f.extension().is_some_and(|e| e == "ckpt") {
                                    // The runner state beside it, and the one it replaced.
                                    let stem = f.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default();
                                    for side in [f.with_extension("json"), f.with_file_name(format!("{stem}.prev.json"))] {
                                        if side.exists() {
                                            std::fs::remove_file(&side).map_err(|e| OutputError::io(&side, e))?;
                                        }
                                    }
                                }
                            }
                        }
                    }
                    return Ok(lock);
                }
                Err(e) if e.kind() == io::ErrorKind::AlreadyExists => {
                    let holder = std::fs::read_to_string(&path).ok().and_then(|t| holder_pid(&t));
                    match holder {
                        Some(pid) if pid == std::process::id() || process_alive(pid) => {
                            let who = if pid == std::process::id() {
                                "another run of this process".to_string()
                            } else {
                                format!("process {pid}")
                            };
                            return Err(OutputError::Locked { dir: dir.to_path_buf(), holder: who });
                        }
                        // Its run was killed (or the file is unreadable garbage): stale.
                        _ => std::fs::remove_file(&path).map_err(|e| OutputError::io(&path, e))?,
                    }
                }
                Err(e) => return Err(OutputError::io(&path, e)),
            }
        }
        Err(OutputError::Locked { dir: dir.to_path_buf(), holder: "a run that keeps re-creating the lock".into() })
    }

    /// The lock file.
    pub fn path(&self) -> &Path {
        &self.path
    }
}

impl Drop for RunLock {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.path);
    }
}

/// The pid written in a lock file's text.
fn holder_pid(text: &str) -> Option<u32> {
    text.lines().find_map(|l| l.strip_prefix("pid = ")).and_then(|p| p.trim().parse().ok())
}

/// Whether a process `pid` exists (Linux: `/proc/<pid>`; elsewhere every holder counts as
/// alive, so a stale lock is reported, not silently taken).
fn process_alive(pid: u32) -> bool {
    let proc = Path::new("/proc");
    if proc.join("self").exists() { proc.join(pid.to_string()).exists() } else { true }
}

/// Removes the temporary files of atomic writes (`.<name>.<pid>.<n>.tmp`) whose process is
/// gone: what a killed run leaves behind.
fn clean_leftovers(dir: &Path) {
    let Ok(entries) = std::fs::read_dir(dir) else { return };
    for e in entries.flatten() {
        let name = e.file_name();
        let Some(name) = name.to_str() else { continue };
        if !(name.starts_with('.') && name.ends_with(".tmp")) {
            continue;
        }
        let mut parts = name.trim_end_matches(".tmp").rsplit('.');
        let (_n, pid) = (parts.next(), parts.next().and_then(|p| p.parse::<u32>().ok()));
        if let Some(pid) = pid
            && pid != std::process::id()
            && !process_alive(pid)
        {
            let _ = std::fs::remove_file(e.path());
        }
    }
}

/// The result files of a run in `dir`: ParaView indices and frames, checkpoints.
fn earlier_results(dir: &Path) -> Vec<PathBuf> {
    let Ok(entries) = std::fs::read_dir(dir) else { return Vec::new() };
    let mut out: Vec<PathBuf> = entries
        .flatten()
        .map(|e| e.path())
        .filter(|p| p.is_file() && p.extension().is_some_and(|x| x == "pvd" || x == "vtu" || x == "ckpt"))
        .collect();
    out.sort();
    out
}

/// A few of the files' names, and how many there are.
fn summary(files: &[PathBuf]) -> String {
    let names: Vec<String> = files.iter().take(3).filter_map(|f| f.file_name()).map(|n| n.to_string_lossy().into_owned()).collect();
    let more = if files.len() > 3 { format!(" and {} more", files.len() - 3) } else { String::new() };
    format!("{}{more}", names.join(", "))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scratch(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("dem_lock_{}_{name}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        d
    }

    #[test]
    fn a_second_run_is_refused_naming_the_holder() {
        let d = scratch("second");
        let _lock = RunLock::acquire(&d, Claim::Fresh).unwrap();
        let e = RunLock::acquire(&d, Claim::Fresh).unwrap_err().to_string();
        assert!(e.contains("in use") && e.contains("another run of this process"), "{e}");
        let _ = std::fs::remove_dir_all(&d);
    }

    #[test]
    fn a_stale_lock_and_its_temporary_files_are_cleaned() {
        let d = scratch("stale");
        std::fs::create_dir_all(&d).unwrap();
        // A pid beyond the kernel's limit (2^22) exists nowhere.
        std::fs::write(d.join(LOCK_FILE), "pid = 4999999\nstarted = 0\n").unwrap();
        let tmp = d.join(".frame_0001.vtu.4999999.3.tmp");
        std::fs::write(&tmp, b"half").unwrap();
        let ours = d.join(format!(".x.vtu.{}.0.tmp", std::process::id()));
        std::fs::write(&ours, b"in flight").unwrap();
        let lock = RunLock::acquire(&d, Claim::Fresh).unwrap();
        assert!(!tmp.exists(), "the killed run's temporary file is removed");
        assert!(ours.exists(), "a live process's temporary file is kept");
        assert!(std::fs::read_to_string(lock.path()).unwrap().contains(&format!("pid = {}", std::process::id())));
        drop(lock);
        assert!(!d.join(LOCK_FILE).exists());
        let _ = std::fs::remove_dir_all(&d);
    }

    #[test]
    fn earlier_results_need_continue_or_overwrite() {
        let d = scratch("earlier");
        std::fs::create_dir_all(&d).unwrap();
        for f in ["frame.pvd", "frame_0000.vtu", "after-fill.ckpt", "after-fill.json", "notes.txt"] {
            std::fs::write(d.join(f), b"x").unwrap();
        }
        let e = RunLock::acquire(&d, Claim::Fresh).unwrap_err().to_string();
        assert!(e.contains("after-fill.ckpt") && e.contains("--force") && e.contains("--resume"), "{e}");
        assert!(!d.join(LOCK_FILE).exists(), "a refused run leaves no lock");
        drop(RunLock::acquire(&d, Claim::Continue).unwrap());
        assert!(d.join("frame.pvd").exists());
        drop(RunLock::acquire(&d, Claim::Overwrite).unwrap());
        for f in ["frame.pvd", "frame_0000.vtu", "after-fill.ckpt", "after-fill.json"] {
            assert!(!d.join(f).exists(), "{f} is removed by an overwrite");
        }
        assert!(d.join("notes.txt").exists(), "files that are not results stay");
        let _ = std::fs::remove_dir_all(&d);
    }
}
