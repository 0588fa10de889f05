//! The response of one block: the fixed-step RK4 loop (and the dispatch to the
//! error-controlled one, [`super::adaptive`]) over the right-hand side of [`super::rhs`].

use crate::dynamics::ServoTerms;
use crate::grid::TimeGrid;
use crate::integrator::Integrator;
use crate::lanes::LANES;
use crate::model::ArmConsts;
use crate::rk4::Rk4;
use crate::status::Status;

use super::adaptive::run_adaptive;
use super::block::{BlockCases, BlockOut, State};
use super::bounds::{any_out_of_bounds, mark_failures};
use super::record::{Origin, write_sample};
use super::rhs::StepWrench;

crate::multiversion! {
    pub(super) fn response_block(
        c: &ArmConsts,
        limits: &[[f64; 2]; 3],
        hand: bool,
        grid: &TimeGrid,
        integrator: Integrator,
        cases: &mut BlockCases,
        out: &mut BlockOut<'_>,
    ) {
        // Two versions of each loop for the servo's terms (see `ServoTerms`).
        let terms = ServoTerms::of(c);
        if let Integrator::Adaptive(tol) = integrator {
            match (hand, terms.any()) {
                (true, false) => run_adaptive::<true, false>(c, terms, limits, grid, tol, cases, out),
                (true, true) => run_adaptive::<true, true>(c, terms, limits, grid, tol, cases, out),
                (false, false) => run_adaptive::<false, false>(c, terms, limits, grid, tol, cases, out),
                (false, true) => run_adaptive::<false, true>(c, terms, limits, grid, tol, cases, out),
            }
            return;
        }
        match (hand, terms.any()) {
            (true, false) => run::<true, false>(c, terms, limits, grid, cases, out),
            (true, true) => run::<true, true>(c, terms, limits, grid, cases, out),
            (false, false) => run::<false, false>(c, terms, limits, grid, cases, out),
            (false, true) => run::<false, true>(c, terms, limits, grid, cases, out),
        }
    }
}

#[inline(always)]
fn run<const HAND: bool, const EXTRAS: bool>(
    c: &ArmConsts,
    terms: ServoTerms,
    limits: &[[f64; 2]; 3],
    grid: &TimeGrid,
    cases: &mut BlockCases,
    out: &mut BlockOut<'_>,
) {
    let mut y: State = [[0.0; LANES]; 9];
    y[..3].copy_from_slice(&cases.q0);
    let origin = Origin::at(c, &cases.q0);
    let mut stepper = Rk4::default();
    write_sample(c, &origin, &y, cases, out, 0);
    let mut sample = 1;
    for step in 1..=grid.n_steps() {
        stepper.step(
            &mut StepWrench::<HAND, EXTRAS> { c, terms, cases },
            &mut y,
            grid.dt(),
        );
        if any_out_of_bounds(limits, &cases.q0, &y) {
            mark_failures(limits, cases, &mut y);
        }
        if grid.is_sampled(step) {
            write_sample(c, &origin, &y, cases, out, sample);
            sample += 1;
        }
    }
    for l in 0..LANES {
        if cases.status[l] != Status::DtTooCoarse as u8 {
            cases.steps[l] = grid.n_steps() as u32;
        }
    }
}
