//! The arm's compliant response to a step wrench (the paper's eqs 8-10, Fig. 3), integrated
//! with classic RK4 (at a fixed step, or with every case's own error-controlled step,
//! [`crate::integrator`]), batched over cases.
//!
//! The servo holds the setpoint `q0` (velocity setpoint zero) and the arm starts there at rest.
//! From t = 0 a constant wrench `(Fx, Fy, tau_z)` (N, N, N m) acts on the tool: in the hand
//! frame, turning with the tool (`tau = J_H(q)^T F`, eq 8), or fixed in the base frame
//! (`tau = J_0(q)^T F`). Outputs per sample: joint angles and rates, and the tool deflection
//! `(dx, dy, dphi)`: the exact tool-point displacement from forward kinematics, expressed in the
//! hand frame at `q0`, and the yaw change; and its rate.
//!
//! The parts, laid out like [`crate::insertion`]'s: this module holds the batch's entry point,
//! its validation and its buffers; `outputs` the owned outputs; `rhs` the right-hand side of one
//! block of lanes; `kernel` the fixed-step RK4 loop over it (and the dispatch to the other),
//! `adaptive` the error-controlled one; `block` the block's inputs, state and output slices (a
//! leaf: the other parts build on it, it on none of them); `bounds` the divergence and
//! joint-limit checks; `record` the samples written out.

mod adaptive;
mod block;
mod bounds;
mod kernel;
mod outputs;
mod record;
mod rhs;

use rayon::prelude::*;

use crate::error::{Error, Result, check};
use crate::grid::TimeGrid;
use crate::integrator::{Integrator, MAX_STABLE_RATE_DT};
use crate::lanes::LANES;
use crate::model::Scara;
use crate::modes::ExtraImpedance;
use crate::status::Status;

use block::{BlockCases, BlockOut};
use kernel::response_block;

pub use outputs::ResponseOutputs;

/// The frame a step wrench is given in.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum WrenchFrame {
    /// The hand frame H: the wrench turns with the tool.
    Hand,
    /// The base frame: the wrench keeps its direction in space.
    Base,
}

/// Output arrays of a batch of `N` cases with `S = grid.n_samples()` samples, row-major.
#[derive(Debug)]
pub struct ResponseBuffers<'a> {
    /// Joint angles, `(N, S, 3)` (rad).
    pub q: &'a mut [f64],
    /// Joint rates, `(N, S, 3)` (rad/s).
    pub qd: &'a mut [f64],
    /// Tool deflection `(dx, dy, dphi)` in the hand frame at `q0`, `(N, S, 3)` (m, m, rad).
    pub deflection: &'a mut [f64],
    /// Rate of the deflection, `(N, S, 3)` (m/s, m/s, rad/s).
    pub deflection_rate: &'a mut [f64],
    /// [`Status`] code per case, `(N,)`.
    pub status: &'a mut [u8],
    /// Accepted steps per case, `(N,)`: the grid's steps for the fixed step, 0 for a case that
    /// was not run.
    pub steps: &'a mut [u32],
    /// Rejected steps per case, `(N,)` (0 for the fixed step).
    pub rejected: &'a mut [u32],
}

/// Simulates `q0s.len()` cases, case `i` holding pose `q0s[i]` under the step wrench
/// `wrenches[i]`, and writes them to `out`. Runs on the current rayon pool (see
/// [`batch::install`](crate::batch::install)). Case `i` depends only on `q0s[i]` and
/// `wrenches[i]`, so it is bit for bit the same as the case run alone.
pub fn simulate_response_batch(
    robot: &Scara,
    q0s: &[[f64; 3]],
    wrenches: &[[f64; 3]],
    frame: WrenchFrame,
    grid: &TimeGrid,
    integrator: Integrator,
    out: ResponseBuffers<'_>,
) -> Result<()> {
    let n = q0s.len();
    if wrenches.len() != n {
        return Err(Error::shape(
            "wrenches",
            format!("({}, 3)", wrenches.len()),
            format!("({n}, 3), like q0s"),
        ));
    }
    for (i, (q0, w)) in q0s.iter().zip(wrenches).enumerate() {
        robot.check_pose(format_args!("q0s[{i}]"), *q0)?;
        for (j, &wj) in w.iter().enumerate() {
            check::finite(
                || format!("wrenches[{i}][{j}]"),
                wj,
                if j < 2 { "N" } else { "N m" },
            )?;
        }
    }
    let per_case = grid.n_samples() * 3;
    for (name, len) in [
        ("q", out.q.len()),
        ("qd", out.qd.len()),
        ("deflection", out.deflection.len()),
        ("deflection_rate", out.deflection_rate.len()),
    ] {
        if len != n * per_case {
            return Err(Error::shape(
                name,
                format!("[{len}]"),
                format!("[{}] = N x S x 3", n * per_case),
            ));
        }
    }
    for (name, len) in [
        ("status", out.status.len()),
        ("steps", out.steps.len()),
        ("rejected", out.rejected.len()),
    ] {
        if len != n {
            return Err(Error::shape(name, format!("[{len}]"), format!("[{n}]")));
        }
    }
    if let Integrator::Adaptive(t) = integrator {
        t.validate()?;
    }
    if n == 0 {
        return Ok(());
    }

    let dt = grid.dt();
    let adaptive = matches!(integrator, Integrator::Adaptive(_));
    out.status
        .par_iter_mut()
        .zip(q0s.par_iter())
        .for_each(|(s, q0)| {
            // The error-controlled step resolves every mode (its step stays within stability).
            *s = if adaptive || robot.resolves(*q0, dt, &ExtraImpedance::default()) {
                Status::Ok as u8
            } else {
                Status::DtTooCoarse as u8
            };
        });

    let hand = frame == WrenchFrame::Hand;
    let limits = robot.params().joint_limits;
    let chunk = LANES * per_case;
    out.q
        .par_chunks_mut(chunk)
        .zip(out.qd.par_chunks_mut(chunk))
        .zip(out.deflection.par_chunks_mut(chunk))
        .zip(out.deflection_rate.par_chunks_mut(chunk))
        .zip(out.status.par_chunks_mut(LANES))
        .zip(out.steps.par_chunks_mut(LANES))
        .zip(out.rejected.par_chunks_mut(LANES))
        .enumerate()
        .for_each(
            |(b, ((((((q, qd), deflection), rate), status), steps), rejected))| {
                let mut cases = BlockCases::gather(b, n, q0s, wrenches, status);
                if adaptive {
                    for l in 0..LANES {
                        let q0 = [cases.q0[0][l], cases.q0[1][l], cases.q0[2][l]];
                        let rate = robot.fastest_rate(q0, &ExtraImpedance::default());
                        cases.h_stable[l] = MAX_STABLE_RATE_DT / rate;
                    }
                }
                let mut block_out = BlockOut {
                    q,
                    qd,
                    deflection,
                    rate,
                    per_case,
                };
                response_block(
                    robot.consts(),
                    &limits,
                    hand,
                    grid,
                    integrator,
                    &mut cases,
                    &mut block_out,
                );
                status.copy_from_slice(&cases.status[..status.len()]);
                steps.copy_from_slice(&cases.steps[..steps.len()]);
                rejected.copy_from_slice(&cases.rejected[..rejected.len()]);
            },
        );
    Ok(())
}
