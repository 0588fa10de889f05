//! The verifying simulation: a closed-loop insertion with contact, batched over scenarios.
//!
//! The planar arm's servo holds the insertion pose `q0` (where the controller believes the hole
//! is); the quill servo follows a commanded depth profile; the hole actually sits off by the
//! scenario's misalignment `(dx, dy, dyaw)`. Penalty contact between peg and hole
//! ([`contact`](crate::contact)) pushes the compliant arm sideways and the quill back, through
//! `tau = J_0^T F` on the arm (eq 8) and `m_z z'' = k_z (z_cmd - z) + c_z (z_cmd' - z') - F_z`
//! on the quill. Classic RK4, at a fixed step or with every case's own error-controlled step
//! ([`crate::integrator`]).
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
//! The parts: this module holds the batch's entry point, its validation and its output table;
//! `outputs` the owned output buffers; `rhs` the right-hand side of one block of lanes, with
//! the corner-side contact pairs; `kernel` the fixed-step RK4 loop over it, `adaptive` the
//! error-controlled one (each imports `rhs`, neither the other but for `kernel`'s dispatch);
//! `block` the block's inputs, state and output slices (a leaf: the other parts build on it, it
//! on none of them but `soa`); `soa` the per-lane mirrors of the contact types; `record` the
//! per-step peaks, the samples and the summaries; `trigger` the wrist sensor's samples and the
//! reaction to a touch; `bounds` the divergence, joint-limit and abort checks after each step,
//! the same for both drivers; `rate_bound` the per-case step check; `bench_api` (with the
//! `bench-api` feature) the breakdown's hooks.

mod adaptive;
#[cfg(feature = "bench-api")]
#[doc(hidden)]
pub mod bench_api;
mod block;
mod bounds;
mod kernel;
mod outputs;
mod rate_bound;
mod record;
mod rhs;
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

pub use outputs::{FieldValues, FieldView, InsertionOutputs};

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
    /// When a case that reacted to a touch stops (the others run to the grid's end).
    pub reacted_end: LaneEnd,
}

/// When a case that reacted to a touch stops. A case stopped at `T` has the outputs of the same
/// case run on a grid that ends at `T` (the fixed step: at the first step at or after `T`; the
/// error-controlled one steps to `T` itself), its samples after `T` NaN; a case that never
/// reacts runs to the grid's end. So a touch-triggered plan's parts are each judged at their own
/// end rather than at the latest a reaction can make.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub enum LaneEnd {
    /// At the grid's end, as every case.
    #[default]
    Grid,
    /// The given time (s, >= 0) after its finish move comes to rest: the whole motion and a
    /// settle.
    AfterFinish(f64),
    /// The given time (s, >= 0) after its crossing ends (where its finish starts): for searches
    /// that judge the crossing alone.
    AfterCrossing(f64),
}

/// When to stop a case early: its force peak of one kind past a level.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Abort {
    /// Index into [`PEAK_KINDS`].
    pub kind: usize,
    /// The level (N, or N m for the moments).
    pub level: f64,
}

/// The shape of one output field per case.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PerCase {
    /// `(S, 3)`: a 3-vector per sample.
    SampleVector,
    /// `(S,)`: one number per sample.
    Sample,
    /// `(P, len(PEAK_KINDS))`: per phase, per peak kind.
    PhaseKinds,
    /// `()`: one number.
    Scalar,
}

impl PerCase {
    /// The shape of one case with `samples` samples and `phases` phases.
    #[must_use]
    pub fn dims(self, samples: usize, phases: usize) -> Vec<usize> {
        match self {
            Self::SampleVector => vec![samples, 3],
            Self::Sample => vec![samples],
            Self::PhaseKinds => vec![phases, N_KINDS],
            Self::Scalar => vec![],
        }
    }

    /// Elements per case (`None` if that overflows).
    #[must_use]
    pub fn len(self, samples: usize, phases: usize) -> Option<usize> {
        self.dims(samples, phases)
            .into_iter()
            .try_fold(1usize, usize::checked_mul)
    }

    /// The shape of `N` cases in symbols: `N x S x 3`, `N x S`, `N x P x 6`, `N`.
    #[must_use]
    pub fn symbols(self) -> String {
        match self {
            Self::SampleVector => "N x S x 3".to_owned(),
            Self::Sample => "N x S".to_owned(),
            Self::PhaseKinds => format!("N x P x {N_KINDS}"),
            Self::Scalar => "N".to_owned(),
        }
    }

    /// The name the bindings give the shape (`"sample_vector"`, ...).
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            Self::SampleVector => "sample_vector",
            Self::Sample => "sample",
            Self::PhaseKinds => "phase_kinds",
            Self::Scalar => "scalar",
        }
    }
}

/// The element type of an output field.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Dtype {
    /// `f64`.
    F64,
    /// `u32`.
    U32,
    /// `u8`.
    U8,
}

impl Dtype {
    /// Bytes per element.
    #[must_use]
    pub fn size(self) -> usize {
        match self {
            Self::F64 => 8,
            Self::U32 => 4,
            Self::U8 => 1,
        }
    }

    /// The numpy name (`"float64"`, ...).
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            Self::F64 => "float64",
            Self::U32 => "uint32",
            Self::U8 => "uint8",
        }
    }
}

/// One per-case output field of [`simulate_insertion_batch`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct OutputField {
    /// The field's name (of [`InsertionBuffers`], of the Python result).
    pub name: &'static str,
    /// Its shape per case.
    pub per_case: PerCase,
    /// Its element type.
    pub dtype: Dtype,
}

const fn field(name: &'static str, per_case: PerCase, dtype: Dtype) -> OutputField {
    OutputField {
        name,
        per_case,
        dtype,
    }
}

/// The per-case output fields, in [`InsertionBuffers`] order (see there what each holds): what
/// splits the buffers into blocks, what [`InsertionOutputs`] allocates and the shape of each
/// field's array.
pub const OUTPUT_FIELDS: [OutputField; 14] = {
    use Dtype::{F64, U8, U32};
    use PerCase::{PhaseKinds, Sample, SampleVector, Scalar};
    [
        field("force_hand", SampleVector, F64),
        field("moment_hand", SampleVector, F64),
        field("sensor_moment", SampleVector, F64),
        field("pose_hole", SampleVector, F64),
        field("depth", Sample, F64),
        field("depth_cmd", Sample, F64),
        field("penetration", Sample, F64),
        field("peaks", PhaseKinds, F64),
        field("final_depth", Scalar, F64),
        field("first_contact", Scalar, F64),
        field("detect_time", Scalar, F64),
        field("steps", Scalar, U32),
        field("rejected", Scalar, U32),
        field("status", Scalar, U8),
    ]
};

const fn count(dtype: Dtype) -> usize {
    let mut n = 0;
    let mut i = 0;
    while i < OUTPUT_FIELDS.len() {
        // `==` on an enum is not const: compare the discriminants.
        if OUTPUT_FIELDS[i].dtype as u8 == dtype as u8 {
            n += 1;
        }
        i += 1;
    }
    n
}

/// Number of `f64` output fields (they come first in [`OUTPUT_FIELDS`], then `u32`, then `u8`).
pub const N_F64_FIELDS: usize = count(Dtype::F64);
/// Number of `u32` output fields.
pub const N_U32_FIELDS: usize = count(Dtype::U32);
/// Number of `u8` output fields.
pub const N_U8_FIELDS: usize = count(Dtype::U8);

/// The buffers of each dtype, in [`OUTPUT_FIELDS`] order.
pub type OutputColumns<'a> = (
    [&'a mut [f64]; N_F64_FIELDS],
    [&'a mut [u32]; N_U32_FIELDS],
    [&'a mut [u8]; N_U8_FIELDS],
);

/// Output arrays of `N` cases, `S = grid.n_samples()` samples (or none), `P` phases, row-major.
/// The per-sample arrays may all be empty, to record only the per-case summaries.
/// [`OUTPUT_FIELDS`] lists them with their shapes.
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

impl<'a> InsertionBuffers<'a> {
    /// The buffers from their columns, each dtype's in [`OUTPUT_FIELDS`] order.
    #[must_use]
    pub fn from_columns((f, u, b): OutputColumns<'a>) -> Self {
        let [
            force_hand,
            moment_hand,
            sensor_moment,
            pose_hole,
            depth,
            depth_cmd,
            penetration,
            peaks,
            final_depth,
            first_contact,
            detect_time,
        ] = f;
        let [steps, rejected] = u;
        let [status] = b;
        Self {
            force_hand,
            moment_hand,
            sensor_moment,
            pose_hole,
            depth,
            depth_cmd,
            penetration,
            peaks,
            final_depth,
            first_contact,
            detect_time,
            steps,
            rejected,
            status,
        }
    }

    /// The buffers as columns, each dtype's in [`OUTPUT_FIELDS`] order (the inverse of
    /// [`InsertionBuffers::from_columns`]).
    #[must_use]
    pub fn into_columns(self) -> OutputColumns<'a> {
        (
            [
                self.force_hand,
                self.moment_hand,
                self.sensor_moment,
                self.pose_hole,
                self.depth,
                self.depth_cmd,
                self.penetration,
                self.peaks,
                self.final_depth,
                self.first_contact,
                self.detect_time,
            ],
            [self.steps, self.rejected],
            [self.status],
        )
    }

    /// The length of each buffer, in [`OUTPUT_FIELDS`] order.
    fn lens(&self) -> [usize; OUTPUT_FIELDS.len()] {
        [
            self.force_hand.len(),
            self.moment_hand.len(),
            self.sensor_moment.len(),
            self.pose_hole.len(),
            self.depth.len(),
            self.depth_cmd.len(),
            self.penetration.len(),
            self.peaks.len(),
            self.final_depth.len(),
            self.first_contact.len(),
            self.detect_time.len(),
            self.steps.len(),
            self.rejected.len(),
            self.status.len(),
        ]
    }
}

/// One block's output: its chunk of every buffer.
fn block_out(b: InsertionBuffers<'_>, ns: usize, n_phases: usize) -> BlockOut<'_> {
    BlockOut {
        force_hand: b.force_hand,
        moment_hand: b.moment_hand,
        sensor_moment: b.sensor_moment,
        pose_hole: b.pose_hole,
        depth: b.depth,
        depth_cmd: b.depth_cmd,
        penetration: b.penetration,
        peaks: b.peaks,
        final_depth: b.final_depth,
        first_contact: b.first_contact,
        detect_time: b.detect_time,
        steps: b.steps,
        rejected: b.rejected,
        status: b.status,
        ns,
        n_phases,
    }
}

/// Splits each buffer of one dtype into per-block chunks of `LANES` cases (a block past the
/// buffer's end, or a field without elements, gets an empty slice); `fields` are the table's
/// entries of that dtype, in order.
fn split<'a, T, const K: usize>(
    buffers: [&'a mut [T]; K],
    fields: impl Iterator<Item = OutputField>,
    samples: usize,
    phases: usize,
    blocks: usize,
) -> Vec<[&'a mut [T]; K]> {
    let lens = fields.map(|f| f.per_case.len(samples, phases).unwrap_or(0));
    let mut chunks: [std::vec::IntoIter<&'a mut [T]>; K] = {
        let mut pairs = buffers.into_iter().zip(lens);
        std::array::from_fn(|_| {
            match pairs.next() {
                Some((buf, len)) if len > 0 => buf.chunks_mut(LANES * len).collect::<Vec<_>>(),
                _ => Vec::new(),
            }
            .into_iter()
        })
    };
    (0..blocks)
        .map(|_| chunks.each_mut().map(|c| c.next().unwrap_or_default()))
        .collect()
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

    // Per-block output slices, each field's chunk as the table sizes it.
    let blocks = n.div_ceil(LANES);
    let of = |d: Dtype| OUTPUT_FIELDS.into_iter().filter(move |f| f.dtype == d);
    let (f64s, u32s, u8s) = out.into_columns();
    let outs: Vec<BlockOut<'_>> = split(f64s, of(Dtype::F64), ns, n_phases, blocks)
        .into_iter()
        .zip(split(u32s, of(Dtype::U32), ns, n_phases, blocks))
        .zip(split(u8s, of(Dtype::U8), ns, n_phases, blocks))
        .map(|((f, u), b)| block_out(InsertionBuffers::from_columns((f, u, b)), ns, n_phases))
        .collect();
    let kernel = kernel_setup(setup, steps_per_sample);
    let per_case = case_steps(&rates, setup.integrator, dt);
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

/// The constants every block of a batch shares (`steps_per_sample`: the sensor's, from
/// [`validate`]).
fn kernel_setup<'a>(
    setup: &InsertionSetup<'a>,
    steps_per_sample: Option<usize>,
) -> KernelSetup<'a> {
    let robot = setup.robot;
    KernelSetup {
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
        reacted_end: setup.reacted_end,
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
    }
}

/// Each case's step check: whether `dt` (s) resolves it, and the error-controlled step's bounds.
fn case_steps<'a>(
    rates: &'a RateBound,
    integrator: Integrator,
    dt: f64,
) -> impl Fn(&Scenario) -> CaseSteps + Copy + Sync + 'a {
    let adaptive = matches!(integrator, Integrator::Adaptive(_));
    move |s: &Scenario| {
        let bound = |contact: bool| {
            let (oscillation, decay) = rates.rates(s, contact);
            MAX_STABLE_RATE_DT / oscillation.max(decay)
        };
        CaseSteps {
            resolves: adaptive || rates.resolves(s, dt),
            h_contact: bound(true),
            h_free: bound(false),
        }
    }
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
    match setup.reacted_end {
        LaneEnd::Grid => {}
        LaneEnd::AfterFinish(s) => check::non_negative("reacted_end.after_finish", s, "s")?,
        LaneEnd::AfterCrossing(s) => check::non_negative("reacted_end.after_crossing", s, "s")?,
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
    let with_samples = !out.depth.is_empty();
    let samples = if with_samples {
        setup.grid.n_samples()
    } else {
        0
    };
    let p = first.n_phases();
    for (f, len) in OUTPUT_FIELDS.iter().zip(out.lens()) {
        let want = f.per_case.len(samples, p).and_then(|k| k.checked_mul(n));
        if want != Some(len) {
            let total = want.map_or_else(|| "overflow".to_owned(), |w| w.to_string());
            return Err(Error::shape(
                f.name,
                format!("[{len}]"),
                format!("[{total}] = {}", f.per_case.symbols()),
            ));
        }
    }
    Ok(steps_per_sample)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_table_is_the_buffers_order_and_dtypes_come_grouped() {
        // Distinct lengths per field: from_columns must put each where its name says.
        let mut f: Vec<Vec<f64>> = (0..N_F64_FIELDS).map(|k| vec![0.0; k + 1]).collect();
        let mut u: Vec<Vec<u32>> = (0..N_U32_FIELDS).map(|k| vec![0; 100 + k]).collect();
        let mut b: Vec<Vec<u8>> = (0..N_U8_FIELDS).map(|k| vec![0; 200 + k]).collect();
        let mut fi = f.iter_mut();
        let mut ui = u.iter_mut();
        let mut bi = b.iter_mut();
        let cols: OutputColumns<'_> = (
            std::array::from_fn(|_| fi.next().unwrap().as_mut_slice()),
            std::array::from_fn(|_| ui.next().unwrap().as_mut_slice()),
            std::array::from_fn(|_| bi.next().unwrap().as_mut_slice()),
        );
        let bufs = InsertionBuffers::from_columns(cols);
        assert_eq!(bufs.force_hand.len(), 1);
        assert_eq!(bufs.depth_cmd.len(), 6);
        assert_eq!(bufs.peaks.len(), 8);
        assert_eq!(bufs.detect_time.len(), 11);
        assert_eq!(bufs.rejected.len(), 101);
        assert_eq!(bufs.status.len(), 200);
        let lens = bufs.lens();
        let (k_f, k_u) = (N_F64_FIELDS, N_F64_FIELDS + N_U32_FIELDS);
        for (j, field) in OUTPUT_FIELDS.iter().enumerate() {
            let (dtype, want) = match j {
                _ if j < k_f => (Dtype::F64, j + 1),
                _ if j < k_u => (Dtype::U32, 100 + j - k_f),
                _ => (Dtype::U8, 200 + j - k_u),
            };
            assert_eq!((field.dtype, lens[j]), (dtype, want), "{}", field.name);
        }
        let (f2, u2, b2) = bufs.into_columns();
        assert_eq!(f2.map(|s| s.len()), std::array::from_fn(|k| k + 1));
        assert_eq!(u2.map(|s| s.len()), [100, 101]);
        assert_eq!(b2.map(|s| s.len()), [200]);
    }

    #[test]
    fn split_gives_every_block_its_chunk_or_nothing() {
        let samples = 2;
        let mut a = vec![0.0; (LANES + 1) * samples * 3];
        let mut none: Vec<f64> = Vec::new();
        let fields = [
            field("a", PerCase::SampleVector, Dtype::F64),
            field("b", PerCase::Sample, Dtype::F64),
        ];
        let blocks = split(
            [&mut a[..], &mut none[..]],
            fields.into_iter(),
            samples,
            1,
            3,
        );
        assert_eq!(blocks.len(), 3);
        let lens: Vec<[usize; 2]> = blocks.iter().map(|b| [b[0].len(), b[1].len()]).collect();
        assert_eq!(lens, vec![[LANES * 6, 0], [6, 0], [0, 0]]);
    }
}
