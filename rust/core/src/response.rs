//! The arm's compliant response to a step wrench (the paper's eqs 8-10, Fig. 3), integrated
//! with classic RK4, batched over cases.
//!
//! The servo holds the setpoint `q0` (velocity setpoint zero) and the arm starts there at rest.
//! From t = 0 a constant wrench `(Fx, Fy, tau_z)` (N, N, N m) acts on the tool: in the hand
//! frame, turning with the tool (`tau = J_H(q)^T F`, eq 8), or fixed in the base frame
//! (`tau = J_0(q)^T F`). Outputs per sample: joint angles and rates, and the tool deflection
//! `(dx, dy, dphi)`: the exact tool-point displacement from forward kinematics, expressed in the
//! hand frame at `q0`, and the yaw change; and its rate.

use rayon::prelude::*;

use crate::dynamics::{ServoTerms, acceleration, servo_torque};
use crate::error::{Error, Result, check};
use crate::grid::TimeGrid;
use crate::integrator::{Integrator, LaneSteps, MAX_STABLE_RATE_DT, Tolerances, Verdict};
use crate::lanes::{LANES, Lanes, case_of_lane};
use crate::memory::{check_request, zeroed};
use crate::model::{ArmConsts, Scara};
use crate::modes::ExtraImpedance;
use crate::rk4::{BlockRhs, LaneRhs, Rk4, Rk4Fsal, Stage};
use crate::status::Status;
use crate::trig::sincos;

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
    /// [`Status`] code per case, `(N,)`.
    pub status: Vec<u8>,
    /// Accepted steps per case, `(N,)`.
    pub steps: Vec<u32>,
    /// Rejected steps per case, `(N,)`.
    pub rejected: Vec<u32>,
}

impl ResponseOutputs {
    /// Allocates the outputs of `n_cases` cases of `n_samples` samples. A request whose size
    /// overflows, that exceeds the machine's memory, or that the allocator refuses is an
    /// [`Error::Memory`], found before anything is allocated (but for the allocator's refusal).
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

/// A joint farther than this from its setpoint (rad) means the run has diverged.
const MAX_DEFLECTION: f64 = std::f64::consts::PI;
/// A joint rate above this (rad/s) means the run has diverged.
const MAX_RATE: f64 = 1.0e4;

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

/// The inputs of one block of lanes.
struct BlockCases {
    q0: [Lanes; 3],
    wrench: [Lanes; 3],
    status: [u8; LANES],
    live: usize,
    /// The error-controlled step's stability bound (s).
    h_stable: Lanes,
    /// Accepted and rejected steps.
    steps: [u32; LANES],
    rejected: [u32; LANES],
}

impl BlockCases {
    fn gather(b: usize, n: usize, q0s: &[[f64; 3]], wrenches: &[[f64; 3]], status: &[u8]) -> Self {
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
struct BlockOut<'a> {
    q: &'a mut [f64],
    qd: &'a mut [f64],
    deflection: &'a mut [f64],
    rate: &'a mut [f64],
    per_case: usize,
}

/// State of a block: q (0..3), w (3..6), integral of the setpoint error (6..9).
type State = [Lanes; 9];

crate::multiversion! {
    fn response_block(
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

/// The error-controlled step ([`crate::integrator`]) of one block: every lane with its own time
/// and step, landing on the grid's sample times.
#[inline(always)]
fn run_adaptive<const HAND: bool, const EXTRAS: bool>(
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

/// A time-independent right-hand side at every lane's own time.
struct Autonomous<R>(R);

impl<R: BlockRhs<9>> LaneRhs<9> for Autonomous<R> {
    #[inline(always)]
    fn active(&self) -> usize {
        self.0.active()
    }

    #[inline(always)]
    fn eval_at(&mut self, _: usize, _: &Lanes, y: &State, dy: &mut State) {
        self.0.eval(Stage::First, y, dy);
    }
}

/// The arm under a step wrench: `M theta'' = J^T F - V + K`.
struct StepWrench<'a, const HAND: bool, const EXTRAS: bool> {
    c: &'a ArmConsts,
    /// The servo's terms (read only with `EXTRAS`; without, none).
    terms: ServoTerms,
    cases: &'a BlockCases,
}

impl<const HAND: bool, const EXTRAS: bool> BlockRhs<9> for StepWrench<'_, HAND, EXTRAS> {
    #[inline(always)]
    fn active(&self) -> usize {
        if self.terms.when::<EXTRAS>().integral {
            9
        } else {
            6
        }
    }

    #[inline(always)]
    fn eval(&mut self, _: Stage, y: &State, dy: &mut State) {
        let (c, cases) = (self.c, self.cases);
        let terms = self.terms.when::<EXTRAS>();
        for l in 0..LANES {
            let q = [y[0][l], y[1][l], y[2][l]];
            let w = [y[3][l], y[4][l], y[5][l]];
            let e = [y[6][l], y[7][l], y[8][l]];
            let q0 = [cases.q0[0][l], cases.q0[1][l], cases.q0[2][l]];
            let (fx, fy, tz) = (cases.wrench[0][l], cases.wrench[1][l], cases.wrench[2][l]);
            let (s2, c2) = sincos(q[1]);
            // tau = J^T F (eq 8), with J = J_H (hand frame) or J_0 (base frame).
            let (j11, j21, j12, j22) = if HAND {
                let (s4, c4) = sincos(q[2]);
                let s24 = s2.mul_add(c4, c2 * s4);
                let c24 = c2.mul_add(c4, -(s2 * s4));
                (
                    c.a1.mul_add(s24, c.a2 * s4),
                    c.a1.mul_add(c24, c.a2 * c4),
                    c.a2 * s4,
                    c.a2 * c4,
                )
            } else {
                let (s1, c1) = sincos(q[0]);
                let s12 = s1.mul_add(c2, c1 * s2);
                let c12 = c1.mul_add(c2, -(s1 * s2));
                (
                    -c.a1.mul_add(s1, c.a2 * s12),
                    c.a1.mul_add(c1, c.a2 * c12),
                    -c.a2 * s12,
                    c.a2 * c12,
                )
            };
            let servo = servo_torque(c, terms, c.kp, c.kd, q, w, e, q0);
            let tau = [
                j11.mul_add(fx, j21.mul_add(fy, tz)) + servo[0],
                j12.mul_add(fx, j22.mul_add(fy, tz)) + servo[1],
                tz + servo[2],
            ];
            let a = acceleration(c, s2, c2, w, tau);
            for j in 0..3 {
                dy[j][l] = w[j];
                dy[3 + j][l] = a[j];
                if terms.integral {
                    dy[6 + j][l] = q0[j] - q[j];
                }
            }
        }
    }
}

#[inline(always)]
fn any_out_of_bounds(limits: &[[f64; 2]; 3], q0: &[Lanes; 3], y: &State) -> bool {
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
fn mark_failures(limits: &[[f64; 2]; 3], cases: &mut BlockCases, y: &mut State) {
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

/// Tool pose at the setpoint, per lane: position, and the hand frame's orientation.
struct Origin {
    x: Lanes,
    y: Lanes,
    phi: Lanes,
    cos_phi: Lanes,
    sin_phi: Lanes,
}

impl Origin {
    #[inline(always)]
    fn at(c: &ArmConsts, q0: &[Lanes; 3]) -> Self {
        let mut o = Self {
            x: [0.0; LANES],
            y: [0.0; LANES],
            phi: [0.0; LANES],
            cos_phi: [0.0; LANES],
            sin_phi: [0.0; LANES],
        };
        for l in 0..LANES {
            let (s1, c1) = sincos(q0[0][l]);
            let (s12, c12) = sincos(q0[0][l] + q0[1][l]);
            o.x[l] = c.a1.mul_add(c1, c.a2 * c12);
            o.y[l] = c.a1.mul_add(s1, c.a2 * s12);
            o.phi[l] = q0[0][l] + q0[1][l] + q0[2][l];
            (o.sin_phi[l], o.cos_phi[l]) = sincos(o.phi[l]);
        }
        o
    }
}

/// Computes the outputs of every lane, then stores those of the live cases (NaN for a case
/// whose status is not ok).
#[inline(always)]
fn write_sample(
    c: &ArmConsts,
    o: &Origin,
    y: &State,
    cases: &BlockCases,
    out: &mut BlockOut<'_>,
    sample: usize,
) {
    for l in 0..cases.live {
        write_lane_sample(c, o, y, cases, out, sample, l);
    }
}

/// Stores lane `l`'s outputs at sample index `sample` (NaN if its status is not ok).
#[inline(always)]
fn write_lane_sample(
    c: &ArmConsts,
    o: &Origin,
    y: &State,
    cases: &BlockCases,
    out: &mut BlockOut<'_>,
    sample: usize,
    l: usize,
) {
    let (q1, q12) = (y[0][l], y[0][l] + y[1][l]);
    let (s1, c1) = sincos(q1);
    let (s12, c12) = sincos(q12);
    let dpx = c.a1.mul_add(c1, c.a2 * c12) - o.x[l];
    let dpy = c.a1.mul_add(s1, c.a2 * s12) - o.y[l];
    let (w1, w2, w4) = (y[3][l], y[4][l], y[5][l]);
    let vx = -c.a1.mul_add(s1, c.a2 * s12) * w1 - c.a2 * s12 * w2;
    let vy = c.a1.mul_add(c1, c.a2 * c12) * w1 + c.a2 * c12 * w2;
    let (cp, sp) = (o.cos_phi[l], o.sin_phi[l]);
    let d = [
        cp.mul_add(dpx, sp * dpy),
        cp.mul_add(dpy, -(sp * dpx)),
        (q12 + y[2][l]) - o.phi[l],
        cp.mul_add(vx, sp * vy),
        cp.mul_add(vy, -(sp * vx)),
        w1 + w2 + w4,
    ];
    let base = l * out.per_case + sample * 3;
    let ok = cases.status[l] == Status::Ok as u8;
    for j in 0..3 {
        let nan_unless = |v: f64| if ok { v } else { f64::NAN };
        out.q[base + j] = nan_unless(y[j][l]);
        out.qd[base + j] = nan_unless(y[3 + j][l]);
        out.deflection[base + j] = nan_unless(d[j]);
        out.rate[base + j] = nan_unless(d[3 + j]);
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
