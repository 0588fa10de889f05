//! How a simulation steps: classic RK4 at the grid's fixed step, or RK4 with an embedded error
//! estimate and a step of its own for every case (docs/method.md, "Error-controlled steps").
//!
//! The error-controlled step is classic RK4 (its four stages and weights, unchanged) with the
//! third-order solution that replaces its last stage by the derivative at the new state,
//! `y3 = y + h (k1/6 + k2/3 + k3/3 + k5/6)`, `k5 = f(t + h, y4)`: the error estimate is
//! `y4 - y3 = h (k4 - k5)/6`, and `k5` is the next step's first stage (first same as last), so a
//! step costs four evaluations, as a fixed one does. A step is accepted when the estimate is
//! within `atol + rtol |y|` in every state variable (positions, whose origin is arbitrary, take
//! `atol` only: [`Tolerances::per_state`]) and the force's midpoint stays within
//! `force_tol` of the straight line between its ends (so that a peak between steps is missed by
//! at most about that); the next step follows a PI controller ([`step_factor`]), within 0.2 and
//! 3 times this one. A step never exceeds the stability bound of the case's fastest mode, and
//! never passes an event: a command knot at which the commanded speed jumps by more than the
//! quill's damping turns into `force_tol` (a sampled profile's small changes of slope from piece
//! to piece are stepped over, as a fixed step steps over every knot), a reaction, a phase end, a
//! sensor sample, a sample of the closed loop's output. The open loop's samples between steps
//! are the cubic Hermite interpolant through the step's ends, so they are not events.

use crate::error::{Result, check};
use crate::lanes::{LANES, Lanes};

/// Tolerances of the error-controlled step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Tolerances {
    /// Relative tolerance on the rates and the integral states, > 0.
    pub rtol: f64,
    /// Absolute tolerance on positions (m), > 0: joint angles take it over [`LEVER`], rates over
    /// [`RATE_TIME`].
    pub atol: f64,
    /// Tolerance on the force's midpoint in a step (N), > 0.
    pub force_tol: f64,
}

impl Tolerances {
    /// The shortest step (s) the force's midpoint holds down on a grid of step `dt` (s):
    /// [`FORCE_STEP_FRACTION`] of it, in proportion to `force_tol` below
    /// [`FORCE_TOL_OF_FRACTION`].
    #[must_use]
    pub fn force_floor(&self, dt: f64) -> f64 {
        FORCE_STEP_FRACTION * dt * (self.force_tol / FORCE_TOL_OF_FRACTION).min(1.0)
    }

    /// Checks every field.
    pub fn validate(&self) -> Result<()> {
        check::positive("simulation.rtol", self.rtol, "1")?;
        check::positive("simulation.atol", self.atol, "m")?;
        check::positive("simulation.force_tol", self.force_tol, "N")?;
        Ok(())
    }

    /// The tolerance of each state variable of the closed loop (angles, rates, the quill's depth
    /// and rate, the integral states): `atol[v] + rtol[v] |y|`. Angles and the depth are
    /// positions whose origin is arbitrary (a joint at 2 rad is no less precise than one at
    /// 0.1 rad), so they take the absolute tolerance only; rates and integrals are zero at rest
    /// and take both.
    #[must_use]
    pub fn per_state(&self) -> StateTolerances<11> {
        let angle = self.atol / LEVER;
        let rate = angle / RATE_TIME;
        let mut atol = [0.0; 11];
        let mut rtol = [self.rtol; 11];
        for j in 0..3 {
            atol[j] = angle;
            rtol[j] = 0.0;
            atol[3 + j] = rate;
            atol[8 + j] = angle * RATE_TIME;
        }
        atol[6] = self.atol;
        rtol[6] = 0.0;
        atol[7] = self.atol / RATE_TIME;
        StateTolerances { atol, rtol }
    }
}

/// Per state variable, the absolute and relative tolerance of the error-controlled step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StateTolerances<const N: usize> {
    /// Absolute tolerances (the variable's unit).
    pub atol: [f64; N],
    /// Relative tolerances (0: none).
    pub rtol: [f64; N],
}

/// The integrator of a simulation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Integrator {
    /// Classic RK4 at the grid's step.
    Fixed,
    /// Error-controlled RK4, every case with its own step.
    Adaptive(Tolerances),
}

/// The lever that turns a position tolerance into an angle's (m).
pub const LEVER: f64 = 0.5;
/// The time that turns a position tolerance into a rate's (s).
pub const RATE_TIME: f64 = 1e-4;
/// The largest `|lambda| h` a step may take: inside RK4's stability limits (2.83 on the
/// imaginary axis, 2.79 on the negative real one).
pub const MAX_STABLE_RATE_DT: f64 = 2.5;
/// Bounds of the step-size factor after an accepted step.
pub const MAX_GROWTH: f64 = 3.0;
/// ... and the least factor.
pub const MIN_SHRINK: f64 = 0.2;
/// The safety factor of the step-size controller.
pub const SAFETY: f64 = 0.9;
/// The smallest step, as a fraction of the grid's `dt`: a tolerance not met above it is the
/// status `ToleranceUnmet`, never a hang.
pub const MIN_STEP_FRACTION: f64 = 1e-4;
/// The force's midpoint holds a step down only while it is longer than this fraction of the
/// grid's `dt`, at a force tolerance of [`FORCE_TOL_OF_FRACTION`] (and in proportion to a
/// tighter one): below it the step's ends sample the force as finely as a fixed step four times
/// finer, and a force that jumps (a contact's damping as it starts) would otherwise hold the
/// step down for ever.
pub const FORCE_STEP_FRACTION: f64 = 0.25;
/// The force tolerance (N) at which [`FORCE_STEP_FRACTION`] applies whole.
pub const FORCE_TOL_OF_FRACTION: f64 = 0.5;
/// At most this many attempted steps per case, per step of the fixed grid: also
/// `ToleranceUnmet` beyond.
pub const MAX_ATTEMPTS_PER_GRID_STEP: f64 = 4.0;

/// The step-size factor after a step with error norm `e` (1: at the tolerance), accepted or not,
/// the last accepted step's norm being `e_prev`: a PI controller, `SAFETY e^(-1/4) e_prev^(1/8)`
/// (the third-order estimate's error goes as `h^4`; the second factor damps the step's swings),
/// `SAFETY e^(-1/4)` after a rejection; computed with square roots only, so that it is the same
/// bits on every instruction set.
#[inline(always)]
#[must_use]
pub fn step_factor(e: f64, e_prev: f64, accepted: bool) -> f64 {
    let grow = if e > 0.0 {
        let p = SAFETY * (1.0 / e).sqrt().sqrt();
        if accepted {
            p * e_prev.sqrt().sqrt().sqrt()
        } else {
            p
        }
    } else {
        MAX_GROWTH
    };
    let hi = if accepted { MAX_GROWTH } else { 1.0 };
    grow.clamp(MIN_SHRINK, hi)
}

/// The floor of the last accepted step's error norm in [`step_factor`]'s second factor (a step
/// far inside the tolerance would otherwise let the next one grow without bound).
pub const MIN_PREVIOUS_ERROR: f64 = 1e-4;

/// What became of a lane's attempted step.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Verdict {
    /// The step met the tolerance: the lane takes the new state.
    Accepted,
    /// It did not: the lane tries again from the same state with a shorter step.
    Rejected,
    /// The tolerance cannot be met (the step fell below [`MIN_STEP_FRACTION`] of the grid's step,
    /// or the lane made more than [`MAX_ATTEMPTS_PER_GRID_STEP`] attempts per grid step): the
    /// lane stops with the status `ToleranceUnmet`.
    Unmet,
}

/// The step-size controller of a block's lanes, every lane with its own step: the controller's
/// step, the last accepted step's error norm, and the attempts made so far. The drivers (the
/// closed loop's and the open loop's) own one per block; this is their whole accept/reject logic.
#[derive(Debug, Clone)]
pub struct LaneSteps {
    /// Each lane's next step as the controller has it (s), before any cap or event.
    pub h: Lanes,
    e_prev: Lanes,
    attempts: [u64; LANES],
    h_min: f64,
    max_attempts: u64,
}

impl LaneSteps {
    /// A block's controller on a grid of `n_steps` steps of `dt` (s): the first step is `dt`.
    #[must_use]
    pub fn new(dt: f64, n_steps: usize) -> Self {
        Self {
            h: [dt; LANES],
            e_prev: [1.0; LANES],
            attempts: [0; LANES],
            h_min: MIN_STEP_FRACTION * dt,
            max_attempts: (MAX_ATTEMPTS_PER_GRID_STEP * n_steps as f64) as u64 + 1000,
        }
    }

    /// The step lane `l` attempts from `t`: the controller's, within `cap` (the stability
    /// bound), and ending on `event` if it would reach or pass it. Returns the step and the time
    /// at its end (exactly `event` when it ends there).
    #[inline(always)]
    #[must_use]
    pub fn propose(&self, l: usize, t: f64, cap: f64, event: f64) -> (f64, f64) {
        let step = self.h[l].min(cap);
        if t + step >= event {
            (event - t, event)
        } else {
            (step, t + step)
        }
    }

    /// Concludes lane `l`'s attempt of the step `hs` whose error norm is `e` (accepted when
    /// `e <= 1`), and sets its next step. A step shortened to meet an event or a cap leaves the
    /// controller's step as it was when that one is longer.
    #[inline(always)]
    pub fn conclude(&mut self, l: usize, hs: f64, e: f64) -> Verdict {
        self.attempts[l] += 1;
        let accepted = e <= 1.0;
        let factor = step_factor(e, self.e_prev[l], accepted);
        if accepted {
            self.e_prev[l] = e.max(MIN_PREVIOUS_ERROR);
            self.h[l] = (hs * factor).max(if hs < self.h[l] { self.h[l] } else { 0.0 });
        } else {
            self.h[l] = hs * factor;
        }
        if self.attempts[l] > self.max_attempts || (!accepted && self.h[l] < self.h_min) {
            Verdict::Unmet
        } else if accepted {
            Verdict::Accepted
        } else {
            Verdict::Rejected
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_factor_shrinks_on_a_reject_and_grows_within_bounds() {
        assert_eq!(step_factor(0.0, 1.0, true), MAX_GROWTH);
        assert!((step_factor(1.0, 1.0, true) - SAFETY).abs() < 1e-15);
        assert_eq!(step_factor(1e-12, 1.0, true), MAX_GROWTH);
        assert_eq!(step_factor(1e12, 1.0, false), MIN_SHRINK);
        assert!(step_factor(2.0, 1.0, false) < 1.0 && step_factor(0.01, 1.0, false) == 1.0);
        assert!((step_factor(16.0, 1.0, false) - SAFETY / 2.0).abs() < 1e-15);
        // The last step's error damps the growth: a step after one at the tolerance grows less
        // than after one far inside it.
        assert!(step_factor(0.5, 1.0, true) > step_factor(0.5, 0.01, true));
    }

    #[test]
    fn tolerances_name_the_field() {
        let ok = Tolerances {
            rtol: 1e-4,
            atol: 1e-8,
            force_tol: 0.5,
        };
        assert!(ok.validate().is_ok());
        for (bad, field) in [
            (Tolerances { rtol: 0.0, ..ok }, "simulation.rtol"),
            (
                Tolerances {
                    atol: f64::NAN,
                    ..ok
                },
                "simulation.atol",
            ),
            (
                Tolerances {
                    force_tol: -1.0,
                    ..ok
                },
                "simulation.force_tol",
            ),
        ] {
            match bad.validate() {
                Err(crate::Error::Parameter { field: f, .. }) => assert_eq!(f, field),
                other => panic!("{other:?}"),
            }
        }
        assert_eq!(ok.per_state().atol[6], 1e-8);
        assert_eq!(ok.per_state().rtol[0], 0.0);
        assert_eq!(ok.per_state().rtol[3], 1e-4);
    }
}
