//! A pool's other threads kept awake between the parallel passes of a run's steps.
//!
//! A step runs its pair loop, the providers' passes and the second kick in parallel,
//! with short serial parts between them. An idle rayon worker sleeps after a few dozen
//! rounds of finding no work, and waking it again is slow on a virtual machine: in the
//! wall pass of the five-plane bed the second thread started 29-32 us after the first
//! (means over 2,000 steps), a sixth of the pass, and the other passes paid the same.
//! [`Awake::arm`] starts, for every other thread of the pool, a job that keeps looking
//! for work ([`rayon::yield_now`]) and runs what it finds, until none has come for
//! [`IDLE`]: the steps of a run keep the threads awake, and a long serial part (output,
//! a checkpoint) lets them sleep. It schedules only: no result depends on it.

use std::sync::Arc;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::{Duration, Instant};

/// How long a kept-awake thread looks for work in vain before it goes back to sleep:
/// several steps of a small model, and short against any output.
pub const IDLE: Duration = Duration::from_micros(500);

/// The threads kept awake for one pool (see the module docs).
#[derive(Debug, Default)]
pub struct Awake {
    /// Jobs now keeping a thread awake.
    live: Arc<AtomicUsize>,
}

impl Awake {
    /// Keeps the other threads of the current pool awake from now until they find no
    /// work for [`IDLE`]. Call it from a thread of the pool (one caller at a time), at
    /// the start of each step; it costs an atomic load when they are awake already.
    pub fn arm(&self) {
        let Some(owner) = rayon::current_thread_index() else { return };
        // A step run by a kept-awake job (a run started from outside the pool while the
        // thread looked for work) keeps no thread awake by that job.
        let want = rayon::current_num_threads().saturating_sub(1) + LOOKING.get();
        while self.live.load(Ordering::Acquire) < want {
            self.live.fetch_add(1, Ordering::AcqRel);
            let live = self.live.clone();
            rayon::spawn(move || {
                keep_looking(owner);
                live.fetch_sub(1, Ordering::AcqRel);
            });
        }
    }

    /// Jobs now keeping a thread awake.
    #[cfg(test)]
    pub fn live(&self) -> usize {
        self.live.load(Ordering::Acquire)
    }
}

thread_local! {
    /// How many kept-awake jobs this thread is running now (nested: one of them runs
    /// the work in which another was found).
    static LOOKING: std::cell::Cell<usize> = const { std::cell::Cell::new(0) };
}

/// Runs the pool's work as it comes, until none has come for [`IDLE`]. Never on the
/// thread that armed it (`owner`): that thread may pick the job up while it waits inside
/// a step, and must not be held there.
fn keep_looking(owner: usize) {
    if rayon::current_thread_index() == Some(owner) {
        return;
    }
    let mut last = Instant::now();
    LOOKING.set(LOOKING.get() + 1);
    loop {
        match rayon::yield_now() {
            Some(rayon::Yield::Executed) => last = Instant::now(),
            Some(rayon::Yield::Idle) if last.elapsed() < IDLE => std::hint::spin_loop(),
            _ => break,
        }
    }
    LOOKING.set(LOOKING.get() - 1);
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_other_threads_stay_awake_while_work_comes_and_then_sleep() {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(3).build().unwrap();
        let awake = Awake::default();
        pool.install(|| {
            awake.arm();
            assert_eq!(awake.live(), 2, "one job for each other thread");
            // Work keeps coming: the kept-awake jobs run it, and stay (arm starts no more).
            for _ in 0..200 {
                let s: u64 = (0..10_000u64).into_par_iter().map(|k| k * k).sum();
                assert_eq!(s, 333_283_335_000);
                awake.arm();
                assert!(awake.live() >= 2);
            }
        });
        // No more work: they stop within a few idle times.
        let t = Instant::now();
        while awake.live() > 0 {
            assert!(t.elapsed() < Duration::from_secs(5), "the kept-awake jobs never stopped");
            std::thread::sleep(Duration::from_millis(1));
        }
    }

    #[test]
    fn outside_a_pool_or_on_one_thread_nothing_is_started() {
        let awake = Awake::default();
        awake.arm();
        assert_eq!(awake.live(), 0);
        let pool = rayon::ThreadPoolBuilder::new().num_threads(1).build().unwrap();
        pool.install(|| awake.arm());
        assert_eq!(awake.live(), 0);
    }

    use rayon::prelude::*;
}
