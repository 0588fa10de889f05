//! One block of lanes: its inputs, its state and its output slices (a leaf: the other parts
//! build on it).

use crate::lanes::{LANES, Lanes, case_of_lane};
use crate::status::Status;

/// The inputs of one block of lanes.
pub(super) struct BlockCases {
    pub(super) q0: [Lanes; 3],
    pub(super) wrench: [Lanes; 3],
    pub(super) status: [u8; LANES],
    pub(super) live: usize,
    /// The error-controlled step's stability bound (s).
    pub(super) h_stable: Lanes,
    /// Accepted and rejected steps.
    pub(super) steps: [u32; LANES],
    pub(super) rejected: [u32; LANES],
}

impl BlockCases {
    pub(super) fn gather(
        b: usize,
        n: usize,
        q0s: &[[f64; 3]],
        wrenches: &[[f64; 3]],
        status: &[u8],
    ) -> Self {
        let mut cases = Self {
            q0: [[0.0; LANES]; 3],
            wrench: [[0.0; LANES]; 3],
            status: [Status::Ok as u8; LANES],
            live: status.len(),
            h_stable: [f64::INFINITY; LANES],
            steps: [0; LANES],
            rejected: [0; LANES],
        };
        for l in 0..LANES {
            let i = case_of_lane(b, l, n);
            for j in 0..3 {
                cases.q0[j][l] = q0s[i][j];
                cases.wrench[j][l] = wrenches[i][j];
            }
            cases.status[l] = status[l.min(status.len() - 1)];
            if cases.status[l] != Status::Ok as u8 {
                // A case that is not run rests at its setpoint.
                cases.wrench.iter_mut().for_each(|w| w[l] = 0.0);
            }
        }
        cases
    }
}

/// The output slices of one block: `live` cases of `per_case` values each.
pub(super) struct BlockOut<'a> {
    pub(super) q: &'a mut [f64],
    pub(super) qd: &'a mut [f64],
    pub(super) deflection: &'a mut [f64],
    pub(super) rate: &'a mut [f64],
    pub(super) per_case: usize,
}

/// State of a block: q (0..3), w (3..6), integral of the setpoint error (6..9).
pub(super) type State = [Lanes; 9];
