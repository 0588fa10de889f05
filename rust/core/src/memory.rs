//! Output buffers allocated only after their size is checked: a request whose size overflows,
//! that exceeds the machine's memory, or that the allocator refuses, is an [`Error::Memory`]
//! naming it, never an abort (nor a process the system kills while the simulation writes
//! pages it allocated lazily).

use crate::error::{Error, Result};

/// What to tell the user who asked for too much.
const ASK_FOR_LESS: &str =
    "ask for fewer cases, fewer samples (sample_every) or a shorter duration";

/// One buffer of a request: its name, its shape and the bytes per element.
pub(crate) type Request<'a> = (&'a str, &'a [usize], usize);

/// Checks a request of several buffers before any of them is allocated: each one's size (else
/// an error naming `what`), their total within the address space and within the machine's
/// memory (RAM and swap, where the system says; elsewhere only the allocator's own refusal
/// applies).
pub(crate) fn check_request<'a>(
    what: &str,
    buffers: impl IntoIterator<Item = Request<'a>>,
) -> Result<()> {
    let mut total: usize = 0;
    for (_, dims, size) in buffers {
        let bytes = elements(what, dims, size)? * size;
        total = total
            .checked_add(bytes)
            .filter(|&t| t <= isize::MAX as usize)
            .ok_or_else(|| {
                Error::memory(what, "the outputs together overflow the address space")
            })?;
    }
    match memory_limit() {
        Some(limit) if total > limit => Err(Error::memory(
            what,
            format!(
                "the outputs need {:.3e} bytes, more than this machine's memory ({:.3e} bytes); \
                 {ASK_FOR_LESS}",
                total as f64, limit as f64
            ),
        )),
        _ => Ok(()),
    }
}

/// A zeroed buffer of `dims` elements, or an error naming `what` and the request.
pub(crate) fn zeroed<T: Copy + Default>(what: &str, dims: &[usize]) -> Result<Vec<T>> {
    let size = std::mem::size_of::<T>();
    let n = elements(what, dims, size)?;
    let mut v = Vec::new();
    v.try_reserve_exact(n)
        .map_err(|_| too_big(what, dims, size))?;
    v.resize(n, T::default());
    Ok(v)
}

/// The number of elements of `dims` (their product), or an error naming `what` when that, in
/// bytes of `size`, overflows the address space.
fn elements(what: &str, dims: &[usize], size: usize) -> Result<usize> {
    dims.iter()
        .try_fold(1usize, |a, &d| a.checked_mul(d))
        .filter(|&k| {
            k.checked_mul(size)
                .is_some_and(|b| b <= isize::MAX as usize)
        })
        .ok_or_else(|| too_big(what, dims, size))
}

fn too_big(what: &str, dims: &[usize], size: usize) -> Error {
    let shape: Vec<String> = dims.iter().map(ToString::to_string).collect();
    let bytes = dims.iter().fold(size as f64, |b, &d| b * d as f64);
    Error::memory(
        what,
        format!(
            "an output of shape ({}) x {size} bytes = {bytes:.3e} bytes cannot be allocated; \
             {ASK_FOR_LESS}",
            shape.join(", ")
        ),
    )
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_overflowing_shape_is_an_error_naming_the_request() {
        let err = zeroed::<f64>("q", &[usize::MAX, 2]).unwrap_err();
        let Error::Memory { what, message } = &err else {
            panic!("{err:?}")
        };
        assert_eq!(what, "q");
        assert!(message.contains("cannot be allocated"), "{message}");
        assert!(
            err.to_string().starts_with("q: an output of shape"),
            "{err}"
        );
    }

    #[test]
    fn a_request_past_the_memory_is_refused_before_any_allocation() {
        let huge = [1usize << 40, 1 << 10];
        if memory_limit().is_some() {
            let err = check_request("simulate_x", [("a", &huge[..], 8)]).unwrap_err();
            assert!(
                err.to_string().starts_with("simulate_x: the outputs need"),
                "{err}"
            );
        }
        let small = [4usize, 3];
        assert_eq!(check_request("simulate_x", [("a", &small[..], 8)]), Ok(()));
        assert_eq!(zeroed::<u32>("a", &small).map(|v| v.len()), Ok(12));
    }

    #[test]
    fn buffers_that_overflow_only_together_are_refused() {
        let half = [isize::MAX as usize / 2 + 1];
        let err = check_request("s", [("a", &half[..], 1), ("b", &half[..], 1)]).unwrap_err();
        assert!(
            err.to_string().contains("overflow the address space"),
            "{err}"
        );
    }
}
