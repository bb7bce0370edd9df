//! The size of rayon's global thread pool, which every parallel loop of the engine runs on.
//!
//! Rayon builds that pool once per process, at the first parallel loop (or here), with
//! `RAYON_NUM_THREADS` or one thread per core; it cannot be resized afterwards. Results do not
//! depend on its size: force assembly is a gather, bitwise equal on any number of threads.

/// Build the global pool with `n` threads (`n >= 1`) if it does not exist yet; returns the
/// number of threads the pool has after the call, which differs from `n` when it was already
/// built. Starting the threads can fail (a memory or process limit): that is an error naming
/// the cause, never a panic, and leaves no pool (a later call may try a smaller one).
pub fn set_num_threads(n: usize) -> Result<usize, String> {
    match rayon::ThreadPoolBuilder::new()
        .num_threads(n.max(1))
        .build_global()
    {
        Ok(()) => Ok(rayon::current_num_threads()),
        // The pool exists: its size answers (rayon says so only in the message).
        Err(e) if e.to_string().contains("already been initialized") => {
            Ok(rayon::current_num_threads())
        }
        Err(e) => Err(format!("could not start {n} engine threads: {e}")),
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn the_pool_is_sized_once() {
        let first = super::set_num_threads(2).unwrap();
        // Whatever built it first (this call or another test's parallel loop), a second call
        // cannot resize it and says so by its answer.
        assert_eq!(super::set_num_threads(first + 1).unwrap(), first);
    }
}
