//! Running batched work on a chosen number of threads.
//!
//! Every batched driver splits its cases into blocks of [`LANES`](crate::lanes::LANES) and
//! hands the blocks to rayon; a block's scratch state lives on the stack of the thread that runs
//! it. Each case's result depends on that case's inputs only, so it is the same bit for bit
//! whatever the thread count or the order in which blocks run.

use std::collections::HashMap;
use std::sync::{Arc, Mutex, OnceLock};

use crate::error::{Error, Result};

/// Runs `work` on `threads` threads (`None`: rayon's global pool, one thread per core); more
/// than [`MAX_THREADS_PER_CORE`] times the cores is refused (it would only add threads that
/// wait, and a huge count would never start). Pools of a given size are built once and reused.
pub fn install<R: Send>(threads: Option<usize>, work: impl FnOnce() -> R + Send) -> Result<R> {
    let cores = std::thread::available_parallelism().map_or(1, std::num::NonZeroUsize::get);
    let most = MAX_THREADS_PER_CORE * cores;
    match threads {
        None => Ok(work()),
        Some(n) if n == 0 || n > most => Err(Error::parameter(
            "threads",
            n as f64,
            format!(
                "in [1, {most}] ({MAX_THREADS_PER_CORE} x the {cores} cores: more only adds \
                 threads that wait), or None for all cores"
            ),
        )),
        Some(n) => Ok(pool(n)?.install(work)),
    }
}

/// The most threads a batch may ask for, per core the machine has.
pub const MAX_THREADS_PER_CORE: usize = 4;

fn pool(n: usize) -> Result<Arc<rayon::ThreadPool>> {
    static POOLS: OnceLock<Mutex<HashMap<usize, Arc<rayon::ThreadPool>>>> = OnceLock::new();
    let mut pools = POOLS
        .get_or_init(Default::default)
        .lock()
        .unwrap_or_else(|e| e.into_inner());
    if let Some(p) = pools.get(&n) {
        return Ok(Arc::clone(p));
    }
    let built = rayon::ThreadPoolBuilder::new()
        .num_threads(n)
        .thread_name(|i| format!("peginsert-{i}"))
        .build()
        .map_err(|e| {
            Error::parameter("threads", n as f64, format!("a pool that can start ({e})"))
        })?;
    let built = Arc::new(built);
    pools.insert(n, Arc::clone(&built));
    Ok(built)
}

/// The number of threads work installed with `threads` runs on.
#[must_use]
pub fn thread_count(threads: Option<usize>) -> usize {
    threads.unwrap_or_else(rayon::current_num_threads)
}
