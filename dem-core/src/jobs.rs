//! Many independent runs on a few threads: the replicate seeds of a comparison, the
//! probes of a diagnosis, the points of a sweep. Each job runs whole on one thread (a
//! run's own threads stay 1), so a machine's cores are used by runs, not by steps.
//!
//! ```
//! let squares = dem_core::jobs::parallel(5, 2, |k| k * k);
//! assert_eq!(squares, [0, 1, 4, 9, 16]);
//! ```

use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};

/// `f(0..n)` on `jobs` threads (at least 1, at most `n`), the results in order of `k`.
/// Jobs are handed out one at a time, so long and short ones balance.
pub fn parallel<T: Send>(n: usize, jobs: usize, f: impl Fn(usize) -> T + Sync) -> Vec<T> {
    let next = AtomicUsize::new(0);
    let results: Mutex<Vec<Option<T>>> = Mutex::new((0..n).map(|_| None).collect());
    std::thread::scope(|scope| {
        for _ in 0..jobs.clamp(1, n.max(1)) {
            scope.spawn(|| {
                loop {
                    let k = next.fetch_add(1, Ordering::Relaxed);
                    if k >= n {
                        break;
                    }
                    let r = f(k);
                    results.lock().unwrap_or_else(|e| e.into_inner())[k] = Some(r);
                }
            });
        }
    });
    results.into_inner().unwrap_or_else(|e| e.into_inner()).into_iter().map(|r| r.expect("every job ran")).collect()
}
