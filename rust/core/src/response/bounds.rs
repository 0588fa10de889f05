//! The bounds a run must stay in, and what happens to a lane that leaves them.

use crate::lanes::{LANES, Lanes};
use crate::status::Status;

use super::block::{BlockCases, State};

/// A joint farther than this from its setpoint (rad) means the run has diverged.
const MAX_DEFLECTION: f64 = std::f64::consts::PI;
/// A joint rate above this (rad/s) means the run has diverged.
const MAX_RATE: f64 = 1.0e4;

/// Whether some lane left its bounds.
#[inline(always)]
pub(super) fn any_out_of_bounds(limits: &[[f64; 2]; 3], q0: &[Lanes; 3], y: &State) -> bool {
    let mut any = false;
    for l in 0..LANES {
        for j in 0..3 {
            let q = y[j][l];
            let ok = (q - q0[j][l]).abs() <= MAX_DEFLECTION
                && y[3 + j][l].abs() <= MAX_RATE
                && q >= limits[j][0]
                && q <= limits[j][1];
            any |= !ok;
        }
    }
    any
}

/// Marks the lanes that left their bounds, and parks them at rest at their setpoint.
#[cold]
#[inline(never)]
pub(super) fn mark_failures(limits: &[[f64; 2]; 3], cases: &mut BlockCases, y: &mut State) {
    for l in 0..LANES {
        let mut diverged = false;
        let mut limit = false;
        for j in 0..3 {
            let q = y[j][l];
            diverged |=
                !((q - cases.q0[j][l]).abs() <= MAX_DEFLECTION && y[3 + j][l].abs() <= MAX_RATE);
            limit |= !(q >= limits[j][0] && q <= limits[j][1]);
        }
        if !(diverged || limit) {
            continue;
        }
        if cases.status[l] == Status::Ok as u8 {
            cases.status[l] = if diverged {
                Status::Diverged
            } else {
                Status::JointLimit
            } as u8;
        }
        for v in 0..9 {
            y[v][l] = if v < 3 { cases.q0[v][l] } else { 0.0 };
        }
        cases.wrench.iter_mut().for_each(|w| w[l] = 0.0);
    }
}
