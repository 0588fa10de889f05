//! Output buffers allocated only after their size is checked: a request whose size overflows,
//! or that the allocator refuses, is a Python `MemoryError` naming it, never an abort.

use pyo3::exceptions::PyMemoryError;
use pyo3::prelude::*;

/// The number of elements of `dims` (their product), or a MemoryError naming `what`.
pub fn elements(what: &str, dims: &[usize], size: usize) -> PyResult<usize> {
    dims.iter()
        .try_fold(1usize, |a, &d| a.checked_mul(d))
        .filter(|&k| {
            k.checked_mul(size)
                .is_some_and(|b| b <= isize::MAX as usize)
        })
        .ok_or_else(|| too_big(what, dims, size))
}

/// A zeroed buffer of `dims` elements, or a MemoryError naming `what` and the request.
pub fn zeroed<T: Copy + Default>(what: &str, dims: &[usize]) -> PyResult<Vec<T>> {
    let size = std::mem::size_of::<T>();
    let n = elements(what, dims, size)?;
    let mut v = Vec::new();
    v.try_reserve_exact(n)
        .map_err(|_| too_big(what, dims, size))?;
    v.resize(n, T::default());
    Ok(v)
}

fn too_big(what: &str, dims: &[usize], size: usize) -> PyErr {
    let shape: Vec<String> = dims.iter().map(ToString::to_string).collect();
    let bytes = dims.iter().fold(size as f64, |b, &d| b * d as f64);
    PyMemoryError::new_err(format!(
        "{what}: an output of shape ({}) x {size} bytes = {bytes:.3e} bytes cannot be allocated; \
         ask for fewer cases, fewer samples (sample_every) or a shorter duration",
        shape.join(", ")
    ))
}

/// Checks that `bytes` of outputs in all fit in the machine's memory (RAM and swap, where the
/// system says; elsewhere only the allocator's own refusal applies): more would be allocated
/// lazily and then killed by the system while the simulation writes it.
pub fn check_total(what: &str, bytes: usize) -> PyResult<()> {
    match memory_limit() {
        Some(limit) if bytes > limit => Err(PyMemoryError::new_err(format!(
            "{what}: the outputs need {:.3e} bytes, more than this machine's memory ({:.3e} bytes); \
             ask for fewer cases, fewer samples (sample_every) or a shorter duration",
            bytes as f64, limit as f64
        ))),
        _ => Ok(()),
    }
}

/// RAM plus swap (bytes), from `/proc/meminfo`; None where that is not readable.
fn memory_limit() -> Option<usize> {
    let text = std::fs::read_to_string("/proc/meminfo").ok()?;
    let kib = |key: &str| -> Option<usize> {
        let line = text.lines().find(|l| l.starts_with(key))?;
        line.split_whitespace().nth(1)?.parse().ok()
    };
    let total = kib("MemTotal:")?.checked_add(kib("SwapTotal:").unwrap_or(0))?;
    total.checked_mul(1024)
}
