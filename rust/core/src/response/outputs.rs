//! The batch's output buffers, owned: checked before anything is allocated
//! (`crate::memory`), lent to [`simulate_response_batch`](super::simulate_response_batch) as
//! [`ResponseBuffers`].

use crate::error::Result;
use crate::memory::{check_request, zeroed};

use super::ResponseBuffers;

/// The outputs of a batch of `N` cases with `S = grid.n_samples()` samples, owned and zeroed
/// (see [`ResponseBuffers`] for what each holds).
#[derive(Debug)]
pub struct ResponseOutputs {
    n_cases: usize,
    n_samples: usize,
    /// Joint angles, `(N, S, 3)` (rad).
    pub q: Vec<f64>,
    /// Joint rates, `(N, S, 3)` (rad/s).
    pub qd: Vec<f64>,
    /// Tool deflection, `(N, S, 3)` (m, m, rad).
    pub deflection: Vec<f64>,
    /// Its rate, `(N, S, 3)` (m/s, m/s, rad/s).
    pub deflection_rate: Vec<f64>,
    /// [`Status`](crate::Status) code per case, `(N,)`.
    pub status: Vec<u8>,
    /// Accepted steps per case, `(N,)`.
    pub steps: Vec<u32>,
    /// Rejected steps per case, `(N,)`.
    pub rejected: Vec<u32>,
}

impl ResponseOutputs {
    /// Allocates the outputs of `n_cases` cases of `n_samples` samples. A request whose size
    /// overflows, that exceeds the machine's memory, or that the allocator refuses is an
    /// [`Error::Memory`](crate::Error::Memory), found before anything is allocated (but for the
    /// allocator's refusal).
    pub fn try_new(n_cases: usize, n_samples: usize) -> Result<Self> {
        let (per_sample, per_case) = ([n_cases, n_samples, 3], [n_cases]);
        let samples =
            ["q", "qd", "deflection", "deflection_rate"].map(|name| (name, &per_sample[..], 8));
        check_request(
            "simulate_response",
            samples.into_iter().chain([
                ("status", &per_case[..], 1),
                ("steps", &per_case[..], 4),
                ("rejected", &per_case[..], 4),
            ]),
        )?;
        Ok(Self {
            n_cases,
            n_samples,
            q: zeroed("q", &per_sample)?,
            qd: zeroed("qd", &per_sample)?,
            deflection: zeroed("deflection", &per_sample)?,
            deflection_rate: zeroed("deflection_rate", &per_sample)?,
            status: zeroed("status", &per_case)?,
            steps: zeroed("steps", &per_case)?,
            rejected: zeroed("rejected", &per_case)?,
        })
    }

    /// The buffers, to write the batch into.
    pub fn buffers(&mut self) -> ResponseBuffers<'_> {
        ResponseBuffers {
            q: &mut self.q,
            qd: &mut self.qd,
            deflection: &mut self.deflection,
            deflection_rate: &mut self.deflection_rate,
            status: &mut self.status,
            steps: &mut self.steps,
            rejected: &mut self.rejected,
        }
    }

    /// The shape of the per-sample arrays, `(N, S, 3)`.
    #[must_use]
    pub fn sample_dims(&self) -> [usize; 3] {
        [self.n_cases, self.n_samples, 3]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_outputs_are_sized_as_the_batch_checks_them() {
        let mut out = ResponseOutputs::try_new(3, 4).unwrap();
        assert_eq!(out.sample_dims(), [3, 4, 3]);
        let b = out.buffers();
        let lens = [
            b.q.len(),
            b.qd.len(),
            b.deflection.len(),
            b.deflection_rate.len(),
        ];
        assert_eq!(lens, [36; 4]);
        assert_eq!([b.status.len(), b.steps.len(), b.rejected.len()], [3; 3]);
    }

    #[test]
    fn an_overflowing_request_is_an_error_not_a_panic() {
        let err = ResponseOutputs::try_new(usize::MAX, 2).unwrap_err();
        assert!(
            err.to_string()
                .starts_with("simulate_response: an output of shape"),
            "{err}"
        );
    }
}
