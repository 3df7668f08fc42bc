//! A pool's other threads kept awake between the parallel passes of a run's steps.
//!
//! A step runs its pair loop, the providers' passes and the second kick in parallel,
//! with short serial parts between them. An idle rayon worker sleeps after a few dozen
//! rounds of finding no work, and waking it again is slow on a virtual machine: in the
//! wall pass of the five-plane bed the second thread started 29-32 us after the first
//! (means over 2,000 steps), a sixth of the pass, and the other passes paid the same.
//! [`Awake::arm`] queues, for each other thread of the pool, a job that keeps looking
//! for work ([`rayon::yield_now`]) and runs what it finds, until none has come for
//! [`IDLE`]: the steps of a run keep the threads awake, and a serial part longer than
//! that (output, a checkpoint) lets them sleep until the next step arms them again. It
//! schedules only: no result depends on it. Measured on two threads (BENCHMARKS.md).

use std::cell::Cell;
use std::sync::Arc;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::{Duration, Instant};

/// How long a kept-awake thread looks for work in vain before it goes back to sleep:
/// several steps of a small model, and short against any output.
pub const IDLE: Duration = Duration::from_micros(500);

/// The threads kept awake for one pool (see the module docs).
#[derive(Debug, Default)]
pub struct Awake {
    /// Threads now kept awake (each runs at most one kept-awake job).
    live: Arc<AtomicUsize>,
    /// Jobs of the last request that have not started yet (0: none out).
    asked: Arc<AtomicUsize>,
}

impl Awake {
    /// Keeps the other threads of the current pool awake from now until they find no
    /// work for [`IDLE`]: one job on each of them ([`rayon::spawn_broadcast`], which
    /// queues a job for each thread that only that thread takes). Call it from a thread
    /// of the pool (one caller at a time), at the start of each step; when they are
    /// awake already it costs two atomic loads.
    pub fn arm(&self) {
        let Some(owner) = rayon::current_thread_index() else { return };
        let threads = rayon::current_num_threads();
        // Kept awake other than this thread: a step run by a kept-awake job (a run
        // started from outside the pool, whose job such a thread took) keeps no other
        // thread awake by it.
        let others = self.live.load(Ordering::Acquire).saturating_sub(usize::from(LOOKING.get()));
        if threads < 2 || others >= threads - 1 || self.asked.load(Ordering::Acquire) > 0 {
            return;
        }
        self.asked.store(threads, Ordering::Release);
        let (live, asked) = (self.live.clone(), self.asked.clone());
        rayon::spawn_broadcast(move |ctx| {
            // Not on the arming thread (it takes its job while it waits inside a step,
            // and must not be held there), nor twice on one thread.
            let keep = ctx.index() != owner && !LOOKING.get();
            if keep {
                live.fetch_add(1, Ordering::AcqRel);
            }
            asked.fetch_sub(1, Ordering::AcqRel);
            if keep {
                keep_looking();
                live.fetch_sub(1, Ordering::AcqRel);
            }
        });
    }

    /// Threads now kept awake.
    #[cfg(test)]
    pub fn live(&self) -> usize {
        self.live.load(Ordering::Acquire)
    }
}

thread_local! {
    /// Whether this thread is running a kept-awake job (work it found runs inside it).
    static LOOKING: Cell<bool> = const { Cell::new(false) };
}

/// Runs the pool's work as it comes, until none has come for [`IDLE`]. It spins while
/// work came within the last few rounds, then gives the core to the system's other
/// threads between rounds (as rayon's own idle loop does), so that on a loaded machine
/// it does not hold a core that a serial part of the step needs.
fn keep_looking() {
    LOOKING.set(true);
    let mut last = Instant::now();
    let mut idle_rounds = 0u32;
    loop {
        match rayon::yield_now() {
            Some(rayon::Yield::Executed) => {
                last = Instant::now();
                idle_rounds = 0;
            }
            Some(rayon::Yield::Idle) if last.elapsed() < IDLE => {
                idle_rounds += 1;
                if idle_rounds < 64 {
                    std::hint::spin_loop();
                } else {
                    std::thread::yield_now();
                }
            }
            _ => break,
        }
    }
    LOOKING.set(false);
}

#[cfg(test)]
mod tests {
    use super::*;
    use rayon::prelude::*;

    /// Polls `f` until it holds, for at most 5 s.
    fn eventually(what: &str, f: impl Fn() -> bool) {
        let t = Instant::now();
        while !f() {
            assert!(t.elapsed() < Duration::from_secs(5), "{what}");
            std::thread::sleep(Duration::from_millis(1));
        }
    }

    #[test]
    fn each_other_thread_is_kept_awake_once_while_work_comes_and_then_sleeps() {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(3).build().unwrap();
        let awake = Awake::default();
        let most = pool.install(|| {
            let mut most = 0;
            for _ in 0..2_000 {
                awake.arm();
                let s: u64 = (0..10_000u64).into_par_iter().map(|k| k * k).sum();
                assert_eq!(s, 333_283_335_000);
                most = most.max(awake.live());
            }
            most
        });
        // Never more than one job a thread, and never one on the arming thread.
        assert!(most <= 2, "{most} threads kept awake in a pool of 3");
        // No more work: they go back to sleep.
        eventually("the kept-awake jobs never stopped", || awake.live() == 0);
    }

    #[test]
    fn the_other_thread_of_two_is_kept_awake() {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(2).build().unwrap();
        let awake = Awake::default();
        pool.install(|| {
            awake.arm();
            // Work coming every few microseconds keeps it awake until it has started.
            let t = Instant::now();
            while awake.live() < 1 {
                assert!(t.elapsed() < Duration::from_secs(5), "the other thread was never kept awake");
                let _: u64 = (0..1_000u64).into_par_iter().sum();
                awake.arm();
            }
        });
        eventually("the kept-awake job never stopped", || awake.live() == 0);
    }

    #[test]
    fn outside_a_pool_or_on_one_thread_nothing_is_started() {
        let awake = Awake::default();
        awake.arm();
        assert_eq!(awake.live(), 0);
        let pool = rayon::ThreadPoolBuilder::new().num_threads(1).build().unwrap();
        pool.install(|| awake.arm());
        assert_eq!(awake.live(), 0);
        assert_eq!(awake.asked.load(Ordering::Acquire), 0);
    }
}
