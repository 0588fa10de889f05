//! The error-controlled response of one block ([`crate::integrator`]): every lane with its own
//! time and step, its samples written from each step's dense output.

use crate::dynamics::ServoTerms;
use crate::grid::TimeGrid;
use crate::integrator::{LaneSteps, Tolerances, Verdict};
use crate::lanes::LANES;
use crate::model::ArmConsts;
use crate::rk4::{BlockRhs, Rk4Fsal, Stage};
use crate::status::Status;

use super::block::{BlockCases, BlockOut, State};
use super::bounds::{any_out_of_bounds, mark_failures};
use super::record::{Origin, write_lane_sample, write_sample};
use super::rhs::{Autonomous, StepWrench};

/// The error-controlled step ([`crate::integrator`]) of one block: every lane with its own time
/// and step, landing on the grid's sample times.
#[inline(always)]
pub(super) fn run_adaptive<const HAND: bool, const EXTRAS: bool>(
    c: &ArmConsts,
    terms: ServoTerms,
    limits: &[[f64; 2]; 3],
    grid: &TimeGrid,
    tol: Tolerances,
    cases: &mut BlockCases,
    out: &mut BlockOut<'_>,
) {
    let dt = grid.dt();
    let samples = grid.sample_steps();
    let t_end = grid.n_steps() as f64 * dt;
    // The angle tolerances of the closed loop's state, its rates and integrals.
    let per_state = tol.per_state();
    let (mut atol, mut rtol) = ([0.0; 9], [0.0; 9]);
    atol[..6].copy_from_slice(&per_state.atol[..6]);
    atol[6..].copy_from_slice(&per_state.atol[8..]);
    rtol[..6].copy_from_slice(&per_state.rtol[..6]);
    rtol[6..].copy_from_slice(&per_state.rtol[8..]);
    let mut y: State = [[0.0; LANES]; 9];
    y[..3].copy_from_slice(&cases.q0);
    let origin = Origin::at(c, &cases.q0);
    write_sample(c, &origin, &y, cases, out, 0);
    let mut t = [0.0; LANES];
    let mut control = LaneSteps::new(dt, grid.n_steps());
    let mut next = [1usize; LANES];
    let mut k1: State = [[0.0; LANES]; 9];
    let (mut k5, mut y_new): (State, State) = ([[0.0; LANES]; 9], [[0.0; LANES]; 9]);
    StepWrench::<HAND, EXTRAS> { c, terms, cases }.eval(Stage::First, &y, &mut k1);
    let mut stepper = Rk4Fsal::<9>::default();
    loop {
        let mut done = [true; LANES];
        let mut hs = [0.0; LANES];
        let mut target = [0.0; LANES];
        for l in 0..cases.live {
            if cases.status[l] != Status::Ok as u8 || next[l] >= samples.len() {
                continue;
            }
            done[l] = false;
            // Samples are written from the step's dense output, so only the end is an event.
            (hs[l], target[l]) = control.propose(l, t[l], cases.h_stable[l], t_end);
        }
        if done.iter().all(|&d| d) {
            break;
        }
        let error = stepper.attempt(
            &mut Autonomous(StepWrench::<HAND, EXTRAS> { c, terms, cases }),
            &t,
            &hs,
            &y,
            &k1,
            &atol,
            &rtol,
            &mut y_new,
            &mut k5,
        );
        let (y_start, k_start, t_start) = (y, k1, t);
        let mut accepted = [false; LANES];
        for l in 0..LANES {
            accepted[l] = !done[l] & (error[l] <= 1.0);
        }
        for v in 0..9 {
            for l in 0..LANES {
                y[v][l] = if accepted[l] { y_new[v][l] } else { y[v][l] };
                k1[v][l] = if accepted[l] { k5[v][l] } else { k1[v][l] };
            }
        }
        for l in 0..LANES {
            if done[l] {
                continue;
            }
            match control.conclude(l, hs[l], error[l]) {
                Verdict::Accepted => {
                    t[l] = target[l];
                    cases.steps[l] += 1;
                }
                Verdict::Rejected => cases.rejected[l] += 1,
                Verdict::Unmet => {
                    cases.status[l] = Status::ToleranceUnmet as u8;
                    cases.wrench.iter_mut().for_each(|w| w[l] = 0.0);
                }
            }
        }
        if any_out_of_bounds(limits, &cases.q0, &y) {
            mark_failures(limits, cases, &mut y);
        }
        // Lanes that reached a sample time write it (every other lane's slot is left as is).
        let mut dense: State = [[0.0; LANES]; 9];
        for l in 0..cases.live {
            if !(accepted[l] && t[l] > t_start[l]) {
                continue;
            }
            while next[l] < samples.len() {
                let ts = samples[next[l]] as f64 * dt;
                if ts >= t[l] {
                    if ts > t[l] {
                        break;
                    }
                    write_lane_sample(c, &origin, &y, cases, out, next[l], l);
                } else {
                    let theta = (ts - t_start[l]) / hs[l];
                    hermite(&y_start, &k_start, &y_new, &k5, l, hs[l], theta, &mut dense);
                    write_lane_sample(c, &origin, &dense, cases, out, next[l], l);
                }
                next[l] += 1;
            }
        }
    }
    // A lane that stopped (a tolerance not met, or it failed) has NaN from there on.
    for l in 0..cases.live {
        for s in next[l]..samples.len() {
            write_lane_sample(c, &origin, &y, cases, out, s, l);
        }
    }
}

/// Lane `l` of the cubic Hermite interpolant of one step of length `h`, at `theta` in [0, 1]:
/// from the state `y0` and its rate `f0` at the step's start to `y1`, `f1` at its end (the
/// FSAL stages, so the dense output costs no evaluation). Its error is O(h^4), the order of
/// the embedded estimate the step was accepted on.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn hermite(
    y0: &State,
    f0: &State,
    y1: &State,
    f1: &State,
    l: usize,
    h: f64,
    theta: f64,
    out: &mut State,
) {
    let (t2, t3) = (theta * theta, theta * theta * theta);
    let h00 = 2.0f64.mul_add(t3, -3.0 * t2) + 1.0;
    let h10 = t3 - 2.0 * t2 + theta;
    let h01 = (-2.0f64).mul_add(t3, 3.0 * t2);
    let h11 = t3 - t2;
    for v in 0..9 {
        out[v][l] = h00 * y0[v][l] + h * (h10 * f0[v][l] + h11 * f1[v][l]) + h01 * y1[v][l];
    }
}
