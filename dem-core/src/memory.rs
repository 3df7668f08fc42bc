//! The process's allocator, set up for long runs whose arrays are rebuilt.
//!
//! glibc's `malloc` serves a large block from a fresh mapping and returns it to the
//! system when freed, until the first such block is freed: from then on it raises its
//! mapping threshold to that block's size, so the particle and pair arrays that every
//! neighbour-list build and reorder allocates anew come from the heap, and the heap
//! keeps what they free. The five-plane bed (20,412 spheres) grows from 23.5 MB
//! resident after its first step to 32.7 MB after 3,000 steps and 36 MB after 25,000;
//! with the threshold held at glibc's default of 128 kB it stays at 16.8 MB, at the
//! same speed (137 against 139 ns per particle-step, one run each). Measured with
//! `cargo run --release -p dem-geometry --example liggghts_bed_run -- 1 0 3000`.
//! The price is a fresh mapping, and its page faults, for every large block allocated
//! again: on the LIGGGHTS pile set-up (a cell grid of 254k cells rebuilt 2,600 times)
//! 4.8 s of system time in a 168 s run, before the list build stopped copying its grid.

/// Holds glibc's mapping threshold at 128 kB, so that freed large arrays go back to the
/// system (see the module documentation). Call it once, first thing in a program's
/// `main`, before threads start: it changes the whole process's allocator. Returns
/// whether it took effect (false where the C library is not glibc).
///
/// ```
/// let _ = dem_core::memory::return_freed_arrays_to_the_system();
/// let v = vec![0.0f64; 1 << 20];
/// assert_eq!(v.len(), 1 << 20);
/// ```
pub fn return_freed_arrays_to_the_system() -> bool {
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    {
        unsafe extern "C" {
            fn mallopt(param: i32, value: i32) -> i32;
        }
        /// glibc's `M_MMAP_THRESHOLD` (malloc.h); setting it turns the dynamic raise off.
        const M_MMAP_THRESHOLD: i32 = -3;
        // SAFETY: mallopt takes two ints and only changes allocator tuning.
        unsafe { mallopt(M_MMAP_THRESHOLD, 128 * 1024) == 1 }
    }
    #[cfg(not(all(target_os = "linux", target_env = "gnu")))]
    {
        false
    }
}

/// Returns to the system the pages of freed small blocks that glibc's heap keeps
/// (`malloc_trim`). Building the five-plane bed (20,412 spheres) and adding its walls
/// leaves 1.5 MB of them, which stay resident beside everything allocated later. A
/// restore calls this before it decodes the checkpoint (that run's peak 19.6 -> 18.2
/// MB, its resident size 16.5 -> 15.0 MB), and every pair-list rebuild after it has
/// freed its temporaries. Cheap (one walk of the free lists; 2,600 rebuilds of the
/// pile set-up showed no cost). Returns whether some memory was released (always false where the
/// C library is not glibc).
///
/// ```
/// let v: Vec<Vec<u8>> = (0..1000).map(|k| vec![0u8; 1000 + k]).collect();
/// drop(v);
/// let _ = dem_core::memory::release_free_heap_pages();
/// ```
pub fn release_free_heap_pages() -> bool {
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    {
        unsafe extern "C" {
            fn malloc_trim(pad: usize) -> i32;
        }
        // SAFETY: malloc_trim takes a size and only returns free pages to the system.
        unsafe { malloc_trim(0) == 1 }
    }
    #[cfg(not(all(target_os = "linux", target_env = "gnu")))]
    {
        false
    }
}
