//! The verifying simulation: a closed-loop insertion with contact, batched over scenarios.
//!
//! The planar arm's servo holds the insertion pose `q0` (where the controller believes the hole
//! is); the quill servo follows a commanded depth profile; the hole actually sits off by the
//! scenario's misalignment `(dx, dy, dyaw)`. Penalty contact between peg and hole
//! ([`contact`](crate::contact)) pushes the compliant arm sideways and the quill back, through
//! `tau = J_0^T F` on the arm (eq 8) and `m_z z'' = k_z (z_cmd - z) + c_z (z_cmd' - z') - F_z`
//! on the quill. Classic RK4, fixed step.
//!
//! Per case the kernel records, every step, the peak of several force measures in each phase of
//! the command profile, and at the sampled steps the contact wrench in the hand frame, the
//! moments a wrist sensor at `sensor_height` above the tip reads (eq 11 corrected), the peg's pose
//! in the hole frame, its depth and the commanded depth.
//!
//! Depths are those of the command: below where the robot believes the hole's top face is. The
//! hole's real top face is `dz` above that (the scenario's column), so the contact sees the tip
//! at depth `depth + dz`. With a [`WristSensor`], a touch-triggered [`Command`] reacts to the
//! first sample whose measured force exceeds the threshold (see [`crate::command`]); each case's
//! sensor noise comes from its own key, so results do not depend on the batch.
//!
//! The parts: this module holds the batch's entry point and its validation; `kernel` the RK4
//! loop and right-hand side of one block of lanes, with the corner-side contact pairs; `block`
//! the block's inputs, state and output slices; `soa` the per-lane mirrors of the contact types;
//! `record` the per-step peaks, the samples and the summaries; `bounds` the divergence and
//! joint-limit checks; `rate_bound` the per-case step check.

mod adaptive;
mod block;
mod bounds;
mod kernel;
mod rate_bound;
mod record;
mod soa;
mod trigger;

use rayon::prelude::*;

use crate::command::Command;
use crate::error::{Error, Result, check};
use crate::grid::TimeGrid;
use crate::integrator::{Integrator, MAX_STABLE_RATE_DT};
use crate::lanes::LANES;
use crate::model::Scara;
use crate::scenario::{N_COLUMNS, Scenario};
use crate::sensor::WristSensor;

use block::{Block, BlockOut, CaseSteps, KernelSetup};
use kernel::insertion_block;
use rate_bound::RateBound;

/// The force measures whose peaks are recorded per phase, in output order.
pub const PEAK_KINDS: [&str; 6] = [
    "resultant",     // |F| (N)
    "axial",         // |F_z| (N)
    "lateral",       // |(F_x, F_y)| (N)
    "normal",        // the largest normal force of any single contact (N)
    "yaw_torque",    // |tau_z| (N m)
    "sensor_moment", // |M| at the wrist sensor (N m)
];
const N_KINDS: usize = PEAK_KINDS.len();

/// What every case of a batch shares.
#[derive(Debug, Clone, Copy)]
pub struct InsertionSetup<'a> {
    /// The robot (its servo gains are scaled per case by the scenario).
    pub robot: &'a Scara,
    /// Servo setpoint of the arm: the pose at which the controller believes the tool is centred
    /// and aligned over the hole (rad).
    pub q0: [f64; 3],
    /// Slip speed at which the contacts' Coulomb friction is regularised (m/s), > 0. The
    /// contacts' stiffness and damping are per case, in the scenario rows.
    pub friction_velocity: f64,
    /// Height of the wrist force sensor above the peg's tip (m), >= 0.
    pub sensor_height: f64,
    /// A force level (N) for the dt check: the friction regularisation acts like a viscous
    /// coefficient `mu * N / friction_velocity`; `force_scale` stands for N (the force limit).
    pub force_scale: f64,
    /// Time grid.
    pub grid: TimeGrid,
    /// Commands; each case follows one, all have the same number of phases.
    pub commands: &'a [Command],
    /// The wrist sensor that touch-triggered commands react to (None: no sensor; then no
    /// command may have a reaction).
    pub sensor: Option<WristSensor>,
    /// Stop a case as soon as the peak of [`PEAK_KINDS`]`[kind]` passes `level` (its status is
    /// then [`Status::OverLimit`](crate::Status::OverLimit)): for searches that only need the
    /// verdict. None: every case runs to the end.
    pub abort: Option<Abort>,
    /// How to step: the grid's fixed step, or error-controlled per case (then the grid's `dt`
    /// is the first step and the sampling base).
    pub integrator: Integrator,
}

/// When to stop a case early: its force peak of one kind past a level.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Abort {
    /// Index into [`PEAK_KINDS`].
    pub kind: usize,
    /// The level (N, or N m for the moments).
    pub level: f64,
}

/// Output arrays of `N` cases, `S = grid.n_samples()` samples (or none), `P` phases, row-major.
/// The per-sample arrays may all be empty, to record only the per-case summaries.
#[derive(Debug)]
pub struct InsertionBuffers<'a> {
    /// Contact force on the peg in the hand frame `(Fx, Fy, Fz)`, z up, `(N, S, 3)` (N).
    pub force_hand: &'a mut [f64],
    /// Contact moment about the tip centre in the hand frame, `(N, S, 3)` (N m).
    pub moment_hand: &'a mut [f64],
    /// Moments the wrist sensor reads, hand frame, `(N, S, 3)` (N m).
    pub sensor_moment: &'a mut [f64],
    /// Peg pose in the hole frame `(x, y, psi)`, `(N, S, 3)` (m, m, rad).
    pub pose_hole: &'a mut [f64],
    /// Tip depth below the hole's top face, `(N, S)` (m).
    pub depth: &'a mut [f64],
    /// Commanded depth, `(N, S)` (m).
    pub depth_cmd: &'a mut [f64],
    /// Largest penetration of any contact, `(N, S)` (m).
    pub penetration: &'a mut [f64],
    /// Peak of each [`PEAK_KINDS`] measure per phase, `(N, P, 6)`; NaN for a phase not reached
    /// or a case that did not run to the end.
    pub peaks: &'a mut [f64],
    /// Tip depth at the end, `(N,)` (m).
    pub final_depth: &'a mut [f64],
    /// Time of first contact, `(N,)` (s), NaN if none.
    pub first_contact: &'a mut [f64],
    /// Time of the sample at which the sensor detected the touch that triggered the reaction,
    /// `(N,)` (s), NaN if none (no sensor, no reaction, or nothing detected in the armed window).
    /// The reaction follows `latency` later.
    pub detect_time: &'a mut [f64],
    /// Steps each case took, accepted, `(N,)` (the fixed step: the grid's, until the case ended).
    pub steps: &'a mut [u32],
    /// Steps each case tried and rejected, `(N,)` (0 with the fixed step).
    pub rejected: &'a mut [u32],
    /// [`Status`](crate::Status) code per case, `(N,)`.
    pub status: &'a mut [u8],
}

/// Simulates case `i` = scenario row `scenarios[i]` following `commands[command_ids[i]]`, its
/// sensor noise keyed by `case_keys[i]`. Runs on the current rayon pool; each case depends only
/// on its own inputs, so it is bit for bit the same as the case run alone.
pub fn simulate_insertion_batch(
    setup: &InsertionSetup<'_>,
    scenarios: &[[f64; N_COLUMNS]],
    command_ids: &[usize],
    case_keys: &[u64],
    out: InsertionBuffers<'_>,
) -> Result<()> {
    let n = scenarios.len();
    let steps_per_sample = validate(setup, scenarios, command_ids, case_keys, &out)?;
    if n == 0 {
        return Ok(());
    }
    let robot = setup.robot;
    let rates = RateBound::at(robot, setup);
    let dt = setup.grid.dt();
    let rows: Vec<Scenario> = scenarios.iter().map(Scenario::from_row).collect();
    let ns = if out.depth.is_empty() {
        0
    } else {
        setup.grid.n_samples()
    };
    let n_phases = setup.commands[0].n_phases();

    // Per-block output slices.
    let blocks = n.div_ceil(LANES);
    let mut outs: Vec<BlockOut<'_>> = Vec::with_capacity(blocks);
    let (c3, c1) = (LANES * ns * 3, LANES * ns);
    let mut fh = chunks(out.force_hand, c3, blocks);
    let mut mh = chunks(out.moment_hand, c3, blocks);
    let mut sm = chunks(out.sensor_moment, c3, blocks);
    let mut ph = chunks(out.pose_hole, c3, blocks);
    let mut de = chunks(out.depth, c1, blocks);
    let mut dc = chunks(out.depth_cmd, c1, blocks);
    let mut pe = chunks(out.penetration, c1, blocks);
    let mut pk = chunks(out.peaks, LANES * n_phases * N_KINDS, blocks);
    let mut fd = chunks(out.final_depth, LANES, blocks);
    let mut fc = chunks(out.first_contact, LANES, blocks);
    let mut det = chunks(out.detect_time, LANES, blocks);
    let mut stp = chunks(out.steps, LANES, blocks);
    let mut rej = chunks(out.rejected, LANES, blocks);
    let mut st = chunks(out.status, LANES, blocks);
    for _ in 0..blocks {
        outs.push(BlockOut {
            force_hand: fh.next().expect("one per block"),
            moment_hand: mh.next().expect("one per block"),
            sensor_moment: sm.next().expect("one per block"),
            pose_hole: ph.next().expect("one per block"),
            depth: de.next().expect("one per block"),
            depth_cmd: dc.next().expect("one per block"),
            penetration: pe.next().expect("one per block"),
            peaks: pk.next().expect("one per block"),
            final_depth: fd.next().expect("one per block"),
            first_contact: fc.next().expect("one per block"),
            detect_time: det.next().expect("one per block"),
            steps: stp.next().expect("one per block"),
            rejected: rej.next().expect("one per block"),
            status: st.next().expect("one per block"),
            ns,
            n_phases,
        });
    }
    let kernel = KernelSetup {
        c: *robot.consts(),
        limits: robot.params().joint_limits,
        quill: [
            robot.params().quill_mass,
            robot.params().quill_stiffness,
            robot.params().quill_damping,
        ],
        friction_velocity: setup.friction_velocity,
        sensor_height: setup.sensor_height,
        grid: setup.grid,
        commands: setup.commands,
        sensor: setup.sensor.zip(steps_per_sample),
        abort: setup.abort.map(|a| record::abort_level(a.kind, a.level)),
        integrator: setup.integrator,
        jumps: match setup.integrator {
            Integrator::Fixed => vec![(Vec::new(), Vec::new()); setup.commands.len()],
            Integrator::Adaptive(t) => {
                // A jump of the commanded speed that the quill's damping turns into less than the
                // force tolerance is stepped over, as the fixed step steps over every knot.
                let v_jump = t.force_tol / robot.params().quill_damping.max(f64::MIN_POSITIVE);
                setup
                    .commands
                    .iter()
                    .map(|c| {
                        let crossing = c
                            .reaction()
                            .map_or_else(Vec::new, |r| r.crossing.jump_times(v_jump));
                        (c.profile().jump_times(v_jump), crossing)
                    })
                    .collect()
            }
        },
    };
    let adaptive = matches!(setup.integrator, Integrator::Adaptive(_));
    let per_case = |s: &Scenario| {
        let bound = |contact: bool| {
            let (oscillation, decay) = rates.rates(s, contact);
            MAX_STABLE_RATE_DT / oscillation.max(decay)
        };
        CaseSteps {
            resolves: adaptive || rates.resolves(s, dt),
            h_contact: bound(true),
            h_free: bound(false),
        }
    };
    outs.into_par_iter()
        .enumerate()
        .for_each(|(b, mut block_out)| {
            let mut block = Block::gather(
                b,
                n,
                &kernel,
                setup.q0,
                &rows,
                command_ids,
                case_keys,
                per_case,
            );
            insertion_block(&kernel, &mut block, &mut block_out);
        });
    Ok(())
}

fn chunks<T>(buf: &mut [T], size: usize, blocks: usize) -> impl Iterator<Item = &mut [T]> {
    let real: Vec<&mut [T]> = if size == 0 {
        Vec::new()
    } else {
        buf.chunks_mut(size).collect()
    };
    let missing = blocks.saturating_sub(real.len());
    real.into_iter()
        .chain(std::iter::repeat_with(|| &mut [][..]).take(missing))
}

/// Checks the inputs; returns the sensor's steps per sample (None without a sensor).
/// The largest total normal force (N) of the contacts at which the step `dt` (s) resolves each
/// scenario row's fastest linearised mode at the pose `q0`, with the row's contact law and the
/// friction regularisation speed `friction_velocity` (m/s): the
/// `force_scale` up to which [`simulate_insertion_batch`]'s step check passes. `+inf` for a
/// frictionless row; `-inf` where `dt` does not resolve the row even without a normal force.
/// A verifier that passes a smaller `force_scale` than the forces its cases reach trusts a case
/// only while its force stays below this.
pub fn resolved_force_scales(
    robot: &Scara,
    q0: [f64; 3],
    friction_velocity: f64,
    scenarios: &[[f64; N_COLUMNS]],
    dt: f64,
) -> Result<Vec<f64>> {
    robot.check_pose(format_args!("q0"), q0)?;
    check_friction_velocity(friction_velocity)?;
    check::positive("dt", dt, "s")?;
    Scenario::validate_rows(scenarios)?;
    let rates = RateBound::of(robot, q0, friction_velocity, 0.0);
    Ok(scenarios
        .iter()
        .map(|r| rates.resolved_force(&Scenario::from_row(r), dt))
        .collect())
}

fn check_friction_velocity(friction_velocity: f64) -> Result<()> {
    check::positive("contact.friction_velocity", friction_velocity, "m/s")
}

fn validate(
    setup: &InsertionSetup<'_>,
    scenarios: &[[f64; N_COLUMNS]],
    command_ids: &[usize],
    case_keys: &[u64],
    out: &InsertionBuffers<'_>,
) -> Result<Option<usize>> {
    let n = scenarios.len();
    setup.robot.check_pose(format_args!("q0"), setup.q0)?;
    check_friction_velocity(setup.friction_velocity)?;
    check::non_negative("sensor_height", setup.sensor_height, "m")?;
    check::non_negative("force_scale", setup.force_scale, "N")?;
    if let Some(a) = setup.abort {
        if a.kind >= N_KINDS {
            return Err(Error::parameter(
                "abort.kind",
                a.kind as f64,
                format!("< {N_KINDS} (an index into PEAK_KINDS)"),
            ));
        }
        check::non_negative("abort.level", a.level, "N")?;
    }
    if let Integrator::Adaptive(t) = setup.integrator {
        t.validate()?;
    }
    let steps_per_sample = setup
        .sensor
        .map(|s| s.steps_per_sample(setup.grid.dt()))
        .transpose()?;
    let Some(first) = setup.commands.first() else {
        return Err(Error::shape("commands", "[]", "at least one command"));
    };
    for (i, c) in setup.commands.iter().enumerate() {
        if c.n_phases() != first.n_phases() {
            return Err(Error::shape(
                format!("commands[{i}].phase_ends"),
                format!("[{}]", c.profile().phase_ends().len()),
                format!("[{}], like commands[0]", first.profile().phase_ends().len()),
            ));
        }
        if c.reaction().is_some() && setup.sensor.is_none() {
            return Err(Error::parameter(
                format!("commands[{i}].reaction"),
                f64::NAN,
                "no reaction without a sensor: give the wrist sensor it reacts to",
            ));
        }
    }
    Scenario::validate_rows(scenarios)?;
    for (name, len) in [
        ("command_ids", command_ids.len()),
        ("case_keys", case_keys.len()),
    ] {
        if len != n {
            return Err(Error::shape(
                name,
                format!("({len},)"),
                format!("({n},), one per scenario"),
            ));
        }
    }
    if let Some((i, &p)) = command_ids
        .iter()
        .enumerate()
        .find(|&(_, &p)| p >= setup.commands.len())
    {
        return Err(Error::parameter(
            format!("command_ids[{i}]"),
            p as f64,
            format!("< {} (the number of commands)", setup.commands.len()),
        ));
    }
    let s = setup.grid.n_samples();
    let with_samples = !out.depth.is_empty();
    let per_sample = if with_samples { s } else { 0 };
    for (name, len, width) in [
        ("force_hand", out.force_hand.len(), 3),
        ("moment_hand", out.moment_hand.len(), 3),
        ("sensor_moment", out.sensor_moment.len(), 3),
        ("pose_hole", out.pose_hole.len(), 3),
        ("depth", out.depth.len(), 1),
        ("depth_cmd", out.depth_cmd.len(), 1),
        ("penetration", out.penetration.len(), 1),
    ] {
        if len != n * per_sample * width {
            return Err(Error::shape(
                name,
                format!("[{len}]"),
                format!("[{}] = N x S x {width}", n * per_sample * width),
            ));
        }
    }
    let p = first.n_phases();
    for (name, len, want) in [
        ("peaks", out.peaks.len(), n * p * N_KINDS),
        ("final_depth", out.final_depth.len(), n),
        ("first_contact", out.first_contact.len(), n),
        ("detect_time", out.detect_time.len(), n),
        ("steps", out.steps.len(), n),
        ("rejected", out.rejected.len(), n),
        ("status", out.status.len(), n),
    ] {
        if len != want {
            return Err(Error::shape(name, format!("[{len}]"), format!("[{want}]")));
        }
    }
    Ok(steps_per_sample)
}
