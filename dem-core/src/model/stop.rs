//! A request to stop a run cleanly, between two steps.
//!
//! A [`StopFlag`] is a shared number: 0 while the run may go on, anything else once
//! someone asked it to stop (a signal handler stores the signal's number, a GUI its own
//! code). An [`Experiment`](super::Experiment) given the flag
//! (by default [`StopFlag::process`], or one given with
//! [`Experiment::set_stop`](super::Experiment::set_stop)) looks at it after every step;
//! once it is set, the runner finishes that step's bookkeeping, writes
//! `checkpoint.ckpt` (with the runner state beside it) and the record CSVs into the
//! output directory, leaves the `.pvd` index listing every frame written so far, and
//! returns [`RunError::Interrupted`](crate::RunError::Interrupted). Resuming from that
//! checkpoint continues bit-identically: the run ends with the same frames, stage
//! checkpoints and records as one that was never stopped.
//!
//! dem-core installs no signal handler: the binary does (for example with
//! `signal_hook::flag::register_usize(SIGINT, flag.handle(), SIGINT as usize)`).

use std::sync::Arc;
use std::sync::atomic::{AtomicUsize, Ordering};

/// A shared stop request (0: go on; anything else: the reason, such as a signal number).
///
/// ```
/// use dem_core::model::StopFlag;
/// let flag = StopFlag::new();
/// assert_eq!(flag.requested(), None);
/// let other = flag.clone(); // the same flag, for a handler or another thread
/// other.request(2);
/// assert_eq!(flag.requested(), Some(2));
/// ```
#[derive(Clone, Debug, Default)]
pub struct StopFlag(Arc<AtomicUsize>);

impl StopFlag {
    /// A flag that nobody has set.
    pub fn new() -> StopFlag {
        StopFlag::default()
    }

    /// Asks the run to stop after the current step; `reason` (not 0) is reported back
    /// in [`RunError::Interrupted`](crate::RunError::Interrupted)`::reason`.
    pub fn request(&self, reason: usize) {
        self.0.store(reason.max(1), Ordering::SeqCst);
    }

    /// The reason, once a stop was asked for.
    pub fn requested(&self) -> Option<usize> {
        match self.0.load(Ordering::SeqCst) {
            0 => None,
            r => Some(r),
        }
    }

    /// The process's flag: every [`Experiment`](super::Experiment) looks at it unless
    /// given another ([`Experiment::set_stop`](super::Experiment::set_stop)), so a
    /// binary that wires its signals to this one stops every run it makes, however deep
    /// in a library the run was started. Nothing sets it but such a handler.
    pub fn process() -> StopFlag {
        static PROCESS: std::sync::OnceLock<StopFlag> = std::sync::OnceLock::new();
        PROCESS.get_or_init(StopFlag::new).clone()
    }

    /// The shared number itself, for a signal handler that stores into an
    /// `Arc<AtomicUsize>` (signal-hook's `flag::register_usize`).
    pub fn handle(&self) -> Arc<AtomicUsize> {
        Arc::clone(&self.0)
    }
}
