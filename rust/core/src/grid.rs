//! The time grid of a simulation and the steps at which it is sampled: the fixed step's, and the
//! error-controlled step's first step and sampling base.

use crate::error::{Error, Result, check};

/// Most steps one simulation may take (a guard against a typo such as `dt = 1e-9`).
pub const MAX_STEPS: u64 = 1_000_000_000;

/// A fixed RK4 step `dt` taken `n_steps` times, sampled at step 0, every `sample_every` steps,
/// and at the last step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TimeGrid {
    dt: f64,
    n_steps: usize,
    sample_every: usize,
}

impl TimeGrid {
    /// The grid that covers `duration` (s) in steps of `dt` (s): `ceil(duration / dt)` steps
    /// (a ratio within 1e-9 of an integer counts as that integer), so the last sample is at
    /// `n_steps * dt >= duration`.
    pub fn try_new(dt: f64, duration: f64, sample_every: usize) -> Result<Self> {
        check::positive("dt", dt, "s")?;
        check::positive("duration", duration, "s")?;
        if sample_every == 0 {
            return Err(Error::parameter("sample_every", 0.0, ">= 1 (steps)"));
        }
        let ratio = duration / dt;
        let steps = if (ratio - ratio.round()).abs() <= 1e-9 * ratio.max(1.0) {
            ratio.round()
        } else {
            ratio.ceil()
        };
        if !(steps <= MAX_STEPS as f64) {
            return Err(Error::parameter(
                "duration",
                duration,
                format!(
                    "<= {MAX_STEPS} steps of dt = {dt} s, i.e. <= {} s",
                    MAX_STEPS as f64 * dt
                ),
            ));
        }
        Ok(Self {
            dt,
            n_steps: (steps as usize).max(1),
            sample_every,
        })
    }

    /// The step (s).
    #[must_use]
    pub fn dt(&self) -> f64 {
        self.dt
    }

    /// Number of RK4 steps.
    #[must_use]
    pub fn n_steps(&self) -> usize {
        self.n_steps
    }

    /// Steps between samples.
    #[must_use]
    pub fn sample_every(&self) -> usize {
        self.sample_every
    }

    /// Number of samples: step 0, every `sample_every`-th step, and the last.
    #[must_use]
    pub fn n_samples(&self) -> usize {
        self.n_steps / self.sample_every + 1 + usize::from(self.n_steps % self.sample_every != 0)
    }

    /// The step index of each sample.
    #[must_use]
    pub fn sample_steps(&self) -> Vec<usize> {
        let mut steps: Vec<usize> = (0..=self.n_steps).step_by(self.sample_every).collect();
        if self.n_steps % self.sample_every != 0 {
            steps.push(self.n_steps);
        }
        steps
    }

    /// The time of each sample (s): `step * dt`.
    #[must_use]
    pub fn sample_times(&self) -> Vec<f64> {
        self.sample_steps()
            .into_iter()
            .map(|s| s as f64 * self.dt)
            .collect()
    }

    /// True when step `step` (1-based count of steps taken) is sampled.
    #[inline]
    #[must_use]
    pub fn is_sampled(&self, step: usize) -> bool {
        step % self.sample_every == 0 || step == self.n_steps
    }
}

#[cfg(test)]
mod tests {
    use super::TimeGrid;

    #[test]
    fn counts_samples_including_the_end() {
        let g = TimeGrid::try_new(1e-4, 0.2, 1).unwrap();
        assert_eq!((g.n_steps(), g.n_samples()), (2000, 2001));
        let g = TimeGrid::try_new(1e-4, 0.2, 300).unwrap();
        assert_eq!(g.sample_steps().len(), g.n_samples());
        assert_eq!(*g.sample_steps().last().unwrap(), 2000);
        let g = TimeGrid::try_new(0.3, 1.0, 1).unwrap();
        assert_eq!(g.n_steps(), 4);
    }

    #[test]
    fn rejects_bad_steps() {
        assert!(TimeGrid::try_new(0.0, 1.0, 1).is_err());
        assert!(TimeGrid::try_new(1e-4, -1.0, 1).is_err());
        assert!(TimeGrid::try_new(1e-4, 1.0, 0).is_err());
        assert!(TimeGrid::try_new(1e-12, 1e4, 1).is_err());
    }
}
