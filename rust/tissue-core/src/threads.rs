//! The size of rayon's global thread pool, which every parallel loop of the engine runs on.
//!
//! Rayon builds that pool once per process, at the first parallel loop (or here), with
//! `RAYON_NUM_THREADS` or one thread per core; it cannot be resized afterwards. Results do not
//! depend on its size: force assembly is a gather, bitwise equal on any number of threads.

/// Build the global pool with `n` threads (`n >= 1`) if it does not exist yet; returns the
/// number of threads the pool has after the call, which differs from `n` when it was already
/// built.
pub fn set_num_threads(n: usize) -> usize {
    // build_global fails only when the pool exists already; the size returned then tells.
    let _ = rayon::ThreadPoolBuilder::new()
        .num_threads(n.max(1))
        .build_global();
    rayon::current_num_threads()
}

#[cfg(test)]
mod tests {
    #[test]
    fn the_pool_is_sized_once() {
        let first = super::set_num_threads(2);
        // Whatever built it first (this call or another test's parallel loop), a second call
        // cannot resize it and says so by its answer.
        assert_eq!(super::set_num_threads(first + 1), first);
    }
}
