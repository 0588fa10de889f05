//! The bounds a run must stay in (and the abort level of the peaks, where one is given), and
//! what happens to a lane that leaves them: checked after every step, the same for the
//! fixed-step and the error-controlled drivers ([`stop_lanes`]).

use crate::lanes::LANES;
use crate::status::Status;

use super::block::{Block, DEPTH, DEPTH_RATE, KernelSetup, MAX_DEPTH, State, park};

/// A depth rate beyond this (m/s), or a depth beyond [`MAX_DEPTH`], means the run has diverged.
const MAX_DEPTH_RATE: f64 = 100.0;

/// Whether some lane left its bounds (non-short-circuit `&` and a lane mask, so that it
/// vectorises).
#[inline(always)]
pub(super) fn out_of_bounds(limits: &[[f64; 2]; 3], b: &Block, y: &State) -> bool {
    let mut bad = [false; LANES];
    for l in 0..LANES {
        let mut ok = (y[DEPTH][l].abs() <= MAX_DEPTH) & (y[DEPTH_RATE][l].abs() <= MAX_DEPTH_RATE);
        for j in 0..3 {
            let q = y[j][l];
            ok &= ((q - b.q0[j][l]).abs() <= std::f64::consts::PI)
                & (y[3 + j][l].abs() <= 1.0e4)
                & (q >= limits[j][0])
                & (q <= limits[j][1]);
        }
        bad[l] = !ok;
    }
    bad.iter().fold(false, |a, &x| a | x)
}

/// What either driver does once its block has taken a step: stops the lanes that left their
/// bounds (when `check_bounds`) and the running lanes whose peak passed the abort level (each
/// parked, its status said). True when every case of the block has stopped: nothing is left to
/// integrate.
#[inline(always)]
pub(super) fn stop_lanes(
    k: &KernelSetup<'_>,
    b: &mut Block,
    y: &mut State,
    check_bounds: bool,
) -> bool {
    if check_bounds && out_of_bounds(&k.limits, b, y) {
        mark_failures(&k.limits, b, y);
    }
    if let Some(abort) = k.abort {
        if over_abort(b, abort) {
            mark_over_limit(b, y, abort);
        }
    }
    b.parked_any && all_stopped(b)
}

/// Whether some running lane's current peak of the abort kind passed its level (non-short-
/// circuit, so that it vectorises).
#[inline(always)]
fn over_abort(b: &Block, (kind, level): (usize, f64)) -> bool {
    let mut any = false;
    for l in 0..LANES {
        any |= (b.peak[kind][l] > level) & !b.parked[l];
    }
    any
}

/// Stops the running lanes whose peak of the abort kind passed its level: [`Status::OverLimit`],
/// parked.
#[cold]
#[inline(never)]
fn mark_over_limit(b: &mut Block, y: &mut State, (kind, level): (usize, f64)) {
    for l in 0..LANES {
        if b.peak[kind][l] > level && !b.parked[l] {
            if b.status[l] == Status::Ok as u8 {
                b.status[l] = Status::OverLimit as u8;
            }
            park(b, y, l);
        }
    }
}

/// Whether every case of the block has stopped (failed or aborted): then nothing is left to
/// integrate.
#[inline(always)]
fn all_stopped(b: &Block) -> bool {
    b.parked[..b.live].iter().all(|&p| p)
}

#[cold]
#[inline(never)]
fn mark_failures(limits: &[[f64; 2]; 3], b: &mut Block, y: &mut State) {
    for l in 0..LANES {
        let mut diverged =
            !(y[DEPTH][l].abs() <= MAX_DEPTH && y[DEPTH_RATE][l].abs() <= MAX_DEPTH_RATE);
        let mut limit = false;
        for j in 0..3 {
            let q = y[j][l];
            diverged |=
                !((q - b.q0[j][l]).abs() <= std::f64::consts::PI && y[3 + j][l].abs() <= 1.0e4);
            limit |= !(q >= limits[j][0] && q <= limits[j][1]);
        }
        if diverged || limit {
            if b.status[l] == Status::Ok as u8 {
                b.status[l] = if diverged {
                    Status::Diverged
                } else {
                    Status::JointLimit
                } as u8;
            }
            park(b, y, l);
        }
    }
}
