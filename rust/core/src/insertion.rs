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

use rayon::prelude::*;

use crate::contact::{
    ContactLaw, ContactWrench, CornerContact, CornerFrame, PairGeometry, PegState,
    blended_candidate, corner_candidates, corner_force, least_candidate, to_side,
};
use crate::dynamics::{acceleration, servo_torque};
use crate::error::{Error, Result, check};
use crate::grid::TimeGrid;
use crate::lanes::{LANES, Lanes, case_of_lane};
use crate::model::{ArmConsts, Scara};
use crate::profile::Profile;
use crate::rk4::{BlockRhs, Rk4, Stage};
use crate::scenario::{N_COLUMNS, Scenario};
use crate::status::Status;
use crate::trig::sincos;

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

/// Contacts assumed engaged at once when checking that `dt` resolves the contact modes.
const CONTACTS_FOR_DT_CHECK: f64 = 4.0;

/// What every case of a batch shares.
#[derive(Debug, Clone, Copy)]
pub struct InsertionSetup<'a> {
    /// The robot (its servo gains are scaled per case by the scenario).
    pub robot: &'a Scara,
    /// Servo setpoint of the arm: the pose at which the controller believes the tool is centred
    /// and aligned over the hole (rad).
    pub q0: [f64; 3],
    /// Contact force law.
    pub law: ContactLaw,
    /// Height of the wrist force sensor above the peg's tip (m), >= 0.
    pub sensor_height: f64,
    /// A force level (N) for the dt check: the friction regularisation acts like a viscous
    /// coefficient `mu * N / friction_velocity`; `force_scale` stands for N (the force limit).
    pub force_scale: f64,
    /// Time grid.
    pub grid: TimeGrid,
    /// Command profiles; each case uses one, all have the same number of phases.
    pub profiles: &'a [Profile],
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
    /// [`Status`] code per case, `(N,)`.
    pub status: &'a mut [u8],
}

/// Simulates case `i` = scenario row `scenarios[i]` following `profiles[profile_ids[i]]`.
/// Runs on the current rayon pool; each case depends only on its own inputs, so it is bit for
/// bit the same as the case run alone.
pub fn simulate_insertion_batch(
    setup: &InsertionSetup<'_>,
    scenarios: &[[f64; N_COLUMNS]],
    profile_ids: &[usize],
    out: InsertionBuffers<'_>,
) -> Result<()> {
    let n = scenarios.len();
    validate(setup, scenarios, profile_ids, &out)?;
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
    let n_phases = setup.profiles[0].n_phases();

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
        law: setup.law,
        sensor_height: setup.sensor_height,
        grid: setup.grid,
        profiles: setup.profiles,
    };
    outs.into_par_iter()
        .enumerate()
        .for_each(|(b, mut block_out)| {
            let mut block = Block::gather(b, n, &kernel, setup.q0, &rows, profile_ids, |s| {
                rates.resolves(s, dt)
            });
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

fn validate(
    setup: &InsertionSetup<'_>,
    scenarios: &[[f64; N_COLUMNS]],
    profile_ids: &[usize],
    out: &InsertionBuffers<'_>,
) -> Result<()> {
    let n = scenarios.len();
    setup.robot.check_pose("q0", setup.q0)?;
    check::positive("contact.stiffness", setup.law.stiffness, "N/m")?;
    check::non_negative("contact.damping", setup.law.damping, "N s/m")?;
    check::positive(
        "contact.friction_velocity",
        setup.law.friction_velocity,
        "m/s",
    )?;
    check::non_negative("sensor_height", setup.sensor_height, "m")?;
    check::non_negative("force_scale", setup.force_scale, "N")?;
    let Some(first) = setup.profiles.first() else {
        return Err(Error::shape("profiles", "[]", "at least one profile"));
    };
    for (i, p) in setup.profiles.iter().enumerate() {
        if p.n_phases() != first.n_phases() {
            return Err(Error::shape(
                format!("profiles[{i}].phase_ends"),
                format!("[{}]", p.phase_ends().len()),
                format!("[{}], like profiles[0]", first.phase_ends().len()),
            ));
        }
    }
    for (i, row) in scenarios.iter().enumerate() {
        Scenario::validate(row, &format!("scenarios[{i}]"))?;
    }
    if profile_ids.len() != n {
        return Err(Error::shape(
            "profile_ids",
            format!("({},)", profile_ids.len()),
            format!("({n},), one per scenario"),
        ));
    }
    if let Some((i, &p)) = profile_ids
        .iter()
        .enumerate()
        .find(|&(_, &p)| p >= setup.profiles.len())
    {
        return Err(Error::parameter(
            format!("profile_ids[{i}]"),
            p as f64,
            format!("< {} (the number of profiles)", setup.profiles.len()),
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
        ("status", out.status.len(), n),
    ] {
        if len != want {
            return Err(Error::shape(name, format!("[{len}]"), format!("[{want}]")));
        }
    }
    Ok(())
}

/// Cheap upper bounds, per case, of the closed loop's linearised rates, from eigenvalues shared
/// by all cases at `q0` (Weyl's inequality for sums of symmetric matrices): the oscillation
/// bound `sqrt(lambda_max(M^-1 K))` against `MAX_RATE_DT` and the decay bound
/// `lambda_max(M^-1 D)` against `MAX_DECAY_DT` (for a damped system every
/// `|lambda| <= max` of the two). K and D hold the servo (scaled per case), joint friction, four
/// corners of contact stiffness and damping, and the friction regularisation with a total normal
/// force of `force_scale`; the quill likewise. Integral action is not included.
struct RateBound {
    servo_k: f64,
    servo_d: f64,
    joint_friction_d: f64,
    tool_xy: f64,
    tool_yaw: f64,
    law: ContactLaw,
    force_scale: f64,
    quill: [f64; 3],
}

impl RateBound {
    fn at(robot: &Scara, setup: &InsertionSetup<'_>) -> Self {
        use nalgebra::{Matrix3, SymmetricEigen};
        let c = robot.consts();
        let m = Matrix3::from_fn(|r, s| robot.mass_matrix(setup.q0)[r][s]);
        let l_inv = m
            .cholesky()
            .expect("M is positive definite")
            .l()
            .try_inverse()
            .expect("invertible");
        let lmax = |x: Matrix3<f64>| {
            let s = l_inv * x * l_inv.transpose();
            SymmetricEigen::new((s + s.transpose()) * 0.5)
                .eigenvalues
                .max()
                .max(0.0)
        };
        let j = Matrix3::from_fn(|r, s| robot.jacobian_base(setup.q0)[r][s]);
        let sel_xy = Matrix3::from_diagonal(&[1.0, 1.0, 0.0].into());
        let sel_yaw = Matrix3::from_diagonal(&[0.0, 0.0, 1.0].into());
        let p = robot.params();
        Self {
            servo_k: lmax(Matrix3::from_diagonal(&c.kp.into())),
            servo_d: lmax(Matrix3::from_diagonal(&c.kd.into())),
            joint_friction_d: lmax(Matrix3::from_fn(|r, s| {
                if r == s {
                    c.fv[r] + c.fc[r] / c.eps
                } else {
                    0.0
                }
            })),
            tool_xy: lmax(j.transpose() * sel_xy * j),
            tool_yaw: lmax(j.transpose() * sel_yaw * j),
            law: setup.law,
            force_scale: setup.force_scale,
            quill: [p.quill_mass, p.quill_stiffness, p.quill_damping],
        }
    }

    fn resolves(&self, s: &Scenario, dt: f64) -> bool {
        let n = CONTACTS_FOR_DT_CHECK;
        // Corner lever arm about the peg axis: half the diagonal.
        let lever2 = 0.5 * s.peg_width * s.peg_width;
        let k_c = n * self.law.stiffness;
        // Friction below the regularisation speed is viscous, `mu N / eps` with N the total
        // normal force, of the order of `force_scale`.
        let d_c = n * self.law.damping + s.friction * self.force_scale / self.law.friction_velocity;
        let tool = self.tool_xy + lever2 * self.tool_yaw;
        let arm_k = s.servo_stiffness_scale * self.servo_k + k_c * tool;
        let arm_d = s.servo_damping_scale * self.servo_d + self.joint_friction_d + d_c * tool;
        let [mz, kz, cz] = self.quill;
        let oscillation = arm_k.sqrt().max(((kz + k_c) / mz).sqrt());
        let decay = arm_d.max((cz + d_c) / mz);
        oscillation * dt <= crate::modes::MAX_RATE_DT && decay * dt <= crate::modes::MAX_DECAY_DT
    }
}

/// Constants every block shares.
struct KernelSetup<'a> {
    c: ArmConsts,
    limits: [[f64; 2]; 3],
    /// Quill mass, stiffness, damping.
    quill: [f64; 3],
    law: ContactLaw,
    sensor_height: f64,
    grid: TimeGrid,
    profiles: &'a [Profile],
}

/// [`PairGeometry`] of each lane, structure of arrays.
#[derive(Default)]
struct GeometryLanes {
    peg_half: Lanes,
    peg_tip_half: Lanes,
    peg_chamfer_height: Lanes,
    peg_cot: Lanes,
    peg_axis_off: Lanes,
    hole_half: Lanes,
    mouth_half: Lanes,
    hole_chamfer_height: Lanes,
    hole_sin: Lanes,
    hole_cos: Lanes,
    hole_axis_off: Lanes,
    friction: Lanes,
}

impl GeometryLanes {
    fn set(&mut self, l: usize, g: &PairGeometry) {
        self.peg_half[l] = g.peg_half;
        self.peg_tip_half[l] = g.peg_tip_half;
        self.peg_chamfer_height[l] = g.peg_chamfer_height;
        self.peg_cot[l] = g.peg_cot;
        self.peg_axis_off[l] = g.peg_axis_off;
        self.hole_half[l] = g.hole_half;
        self.mouth_half[l] = g.mouth_half;
        self.hole_chamfer_height[l] = g.hole_chamfer_height;
        self.hole_sin[l] = g.hole_sin;
        self.hole_cos[l] = g.hole_cos;
        self.hole_axis_off[l] = g.hole_axis_off;
        self.friction[l] = g.friction;
    }

    #[inline(always)]
    fn get(&self, l: usize) -> PairGeometry {
        PairGeometry {
            peg_half: self.peg_half[l],
            peg_tip_half: self.peg_tip_half[l],
            peg_chamfer_height: self.peg_chamfer_height[l],
            peg_cot: self.peg_cot[l],
            peg_axis_off: self.peg_axis_off[l],
            hole_half: self.hole_half[l],
            mouth_half: self.mouth_half[l],
            hole_chamfer_height: self.hole_chamfer_height[l],
            hole_sin: self.hole_sin[l],
            hole_cos: self.hole_cos[l],
            hole_axis_off: self.hole_axis_off[l],
            friction: self.friction[l],
        }
    }
}

/// Defines a structure of [`Lanes`] arrays mirroring a scalar struct, with `get`/`set` of one lane.
macro_rules! lanes_of {
    ($(#[$m:meta])* $name:ident for $scalar:ident { $($field:ident),* $(,)? }) => {
        $(#[$m])*
        #[derive(Default)]
        struct $name { $($field: Lanes),* }
        impl $name {
            #[inline(always)]
            fn get(&self, l: usize) -> $scalar {
                $scalar { $($field: self.$field[l]),* }
            }
            #[inline(always)]
            #[allow(dead_code)]
            fn set(&mut self, l: usize, v: &$scalar) {
                $(self.$field[l] = v.$field;)*
            }
        }
    };
}

lanes_of! {
    /// [`PegState`] per lane.
    PegLanes for PegState { x, y, psi, depth, vx, vy, wpsi, vdepth }
}
lanes_of! {
    /// [`CornerContact`] per lane.
    ContactLanes for CornerContact { overlap, dir_n, dir_depth, height }
}
lanes_of! {
    /// [`ContactWrench`] per lane.
    WrenchLanes for ContactWrench { fx, fy, fz, mx, my, mz, penetration, normal_max }
}

impl WrenchLanes {
    #[inline(always)]
    fn add(&mut self, l: usize, o: &ContactWrench) {
        let mut w = self.get(l);
        w.add(o);
        self.set(l, &w);
    }
}

/// [`CornerFrame`] per lane.
#[derive(Default)]
struct FrameLanes {
    m: [Lanes; 2],
    t: [Lanes; 2],
    inv_norm: [Lanes; 2],
}

impl FrameLanes {
    #[inline(always)]
    fn set(&mut self, l: usize, f: &CornerFrame) {
        for c in 0..2 {
            (self.m[c][l], self.t[c][l]) = f.corners[c];
            self.inv_norm[c][l] = f.inv_norm[c];
        }
    }
}

/// What the first RK4 stage saw, per lane: the contact wrench (hole axes) and the peg's pose.
#[derive(Default)]
struct Record {
    fx: Lanes,
    fy: Lanes,
    fz: Lanes,
    mx: Lanes,
    my: Lanes,
    mz: Lanes,
    penetration: Lanes,
    normal_max: Lanes,
    x: Lanes,
    y: Lanes,
    psi: Lanes,
    depth: Lanes,
    depth_cmd: Lanes,
}

/// Inputs and per-case state of one block.
struct Block {
    live: usize,
    status: [u8; LANES],
    q0: [Lanes; 3],
    kp: [Lanes; 3],
    kd: [Lanes; 3],
    geo: GeometryLanes,
    /// Hole frame in the base frame: origin and yaw (cos, sin, angle).
    hole_x: Lanes,
    hole_y: Lanes,
    hole_cos: Lanes,
    hole_sin: Lanes,
    hole_phi: Lanes,
    profile: [usize; LANES],
    /// Whether every lane follows the same profile (then its segment is the same too).
    shared_profile: bool,
    segment: [usize; LANES],
    /// Lanes that do not run (not resolved, or failed): held at rest far above the hole.
    parked: [bool; LANES],
    /// Commanded depth and speed at the stage times of the current step: First, Middle, Last.
    cmd_z: [Lanes; 3],
    cmd_v: [Lanes; 3],
    rec: Record,
    phase: [usize; LANES],
    phase_end: Lanes,
    /// The least of `phase_end`.
    soonest_phase_end: f64,
    peak: [Lanes; N_KINDS],
    /// Peaks of finished phases: (lane, phase, values).
    phase_done: Vec<(usize, usize, [f64; N_KINDS])>,
    first_contact: Lanes,
}

impl Block {
    fn gather(
        b: usize,
        n: usize,
        k: &KernelSetup<'_>,
        q0: [f64; 3],
        rows: &[Scenario],
        profile_ids: &[usize],
        resolves: impl Fn(&Scenario) -> bool,
    ) -> Self {
        let c = &k.c;
        let z = [0.0; LANES];
        let mut block = Self {
            live: (n - b * LANES).min(LANES),
            status: [Status::Ok as u8; LANES],
            q0: [z; 3],
            kp: [z; 3],
            kd: [z; 3],
            geo: GeometryLanes::default(),
            hole_x: z,
            hole_y: z,
            hole_cos: z,
            hole_sin: z,
            hole_phi: z,
            profile: [0; LANES],
            shared_profile: false,
            segment: [0; LANES],
            parked: [false; LANES],
            cmd_z: [z; 3],
            cmd_v: [z; 3],
            rec: Record::default(),
            phase: [0; LANES],
            phase_end: z,
            soonest_phase_end: 0.0,
            peak: [z; N_KINDS],
            phase_done: Vec::new(),
            first_contact: [f64::NAN; LANES],
        };
        let (s1, c1) = sincos(q0[0]);
        let (s12, c12) = sincos(q0[0] + q0[1]);
        let tool = [c.a1.mul_add(c1, c.a2 * c12), c.a1.mul_add(s1, c.a2 * s12)];
        let phi0 = q0[0] + q0[1] + q0[2];
        for l in 0..LANES {
            let i = case_of_lane(b, l, n);
            let s = &rows[i];
            for j in 0..3 {
                block.q0[j][l] = q0[j];
                block.kp[j][l] = c.kp[j] * s.servo_stiffness_scale;
                block.kd[j][l] = c.kd[j] * s.servo_damping_scale;
            }
            block.geo.set(l, &s.geometry());
            // The hole sits at the tool's setpoint pose, offset by -(dx, dy) in its own axes and
            // turned by -dyaw, so that at q0 the peg is at (dx, dy, dyaw) in the hole frame.
            let phi_h = phi0 - s.dyaw;
            let (sh, ch) = sincos(phi_h);
            block.hole_phi[l] = phi_h;
            block.hole_cos[l] = ch;
            block.hole_sin[l] = sh;
            block.hole_x[l] = tool[0] - ch.mul_add(s.dx, -(sh * s.dy));
            block.hole_y[l] = tool[1] - sh.mul_add(s.dx, ch * s.dy);
            block.profile[l] = profile_ids[i];
            block.phase_end[l] = k.profiles[profile_ids[i]]
                .phase_ends()
                .first()
                .copied()
                .unwrap_or(f64::INFINITY);
            if !resolves(s) {
                block.status[l] = Status::DtTooCoarse as u8;
            }
        }
        block.shared_profile = block.profile.iter().all(|&p| p == block.profile[0]);
        block.soonest_phase_end = soonest(&block.phase_end);
        block
    }

    /// Commanded depth and speed at `t`, `t + dt/2` and `t + dt` for every lane.
    #[inline(always)]
    fn command_step(&mut self, profiles: &[Profile], t: f64, dt: f64) {
        let taus = [0.0, 0.5 * dt, dt];
        if self.shared_profile && !self.parked.iter().any(|&p| p) {
            // Every lane follows the same profile from the same segment: evaluate it once.
            let p = &profiles[self.profile[0]];
            let mut seg = self.segment[0];
            for (stage, tau) in taus.into_iter().enumerate() {
                let (z, v) = p.eval_from(&mut seg, t + tau);
                self.cmd_z[stage] = [z; LANES];
                self.cmd_v[stage] = [v; LANES];
            }
            self.segment = [seg; LANES];
            return;
        }
        for l in 0..LANES {
            if self.parked[l] {
                for stage in 0..3 {
                    self.cmd_z[stage][l] = PARKED_DEPTH;
                    self.cmd_v[stage][l] = 0.0;
                }
                continue;
            }
            let p = &profiles[self.profile[l]];
            for (stage, tau) in taus.into_iter().enumerate() {
                let (z, v) = p.eval_from(&mut self.segment[l], t + tau);
                self.cmd_z[stage][l] = z;
                self.cmd_v[stage][l] = v;
            }
        }
    }
}

/// Output slices of one block.
struct BlockOut<'a> {
    force_hand: &'a mut [f64],
    moment_hand: &'a mut [f64],
    sensor_moment: &'a mut [f64],
    pose_hole: &'a mut [f64],
    depth: &'a mut [f64],
    depth_cmd: &'a mut [f64],
    penetration: &'a mut [f64],
    peaks: &'a mut [f64],
    final_depth: &'a mut [f64],
    first_contact: &'a mut [f64],
    status: &'a mut [u8],
    ns: usize,
    n_phases: usize,
}

/// State of a block: q (0..3), w (3..6), depth (6), depth rate (7), integral of the setpoint
/// error (8..11).
type State = [Lanes; 11];
const DEPTH: usize = 6;
const DEPTH_RATE: usize = 7;
const INTEGRAL0: usize = 8;

/// A depth beyond this (m) or a depth rate beyond this (m/s) means the run has diverged.
const MAX_DEPTH: f64 = 1.0;
const MAX_DEPTH_RATE: f64 = 100.0;

crate::multiversion! {
    fn insertion_block(k: &KernelSetup<'_>, block: &mut Block, out: &mut BlockOut<'_>) {
        let integral = k.c.ki.iter().any(|&x| x > 0.0);
        let coulomb = k.c.fc.iter().any(|&x| x > 0.0);
        match (integral, coulomb) {
            (false, false) => run::<false, false>(k, block, out),
            (false, true) => run::<false, true>(k, block, out),
            (true, false) => run::<true, false>(k, block, out),
            (true, true) => run::<true, true>(k, block, out),
        }
    }
}

#[inline(always)]
fn run<const INTEGRAL: bool, const COULOMB: bool>(
    k: &KernelSetup<'_>,
    block: &mut Block,
    out: &mut BlockOut<'_>,
) {
    let dt = k.grid.dt();
    let n_steps = k.grid.n_steps();
    let mut y: State = [[0.0; LANES]; 11];
    y[..3].copy_from_slice(&block.q0);
    // The quill starts on its command, tracking it.
    block.command_step(k.profiles, 0.0, dt);
    y[DEPTH] = block.cmd_z[0];
    y[DEPTH_RATE] = block.cmd_v[0];
    for l in 0..LANES {
        if block.status[l] != Status::Ok as u8 {
            park(block, &mut y, l);
        }
    }
    let mut stepper = Rk4::<11>::default();
    let mut sample = 0;
    for step in 0..=n_steps {
        let t = step as f64 * dt;
        block.command_step(k.profiles, t, dt);
        if step < n_steps {
            stepper.step(&mut Closed::<INTEGRAL, COULOMB> { k, b: block }, &mut y, dt);
        } else {
            // The last sample: record the final state without stepping.
            let mut scratch = [[0.0; LANES]; 11];
            Closed::<INTEGRAL, COULOMB> { k, b: block }.eval(Stage::First, &y, &mut scratch);
        }
        record_step(k, block, t);
        if out.ns > 0 && k.grid.is_sampled(step) {
            write_sample(k, block, out, sample);
            sample += 1;
        }
        if step < n_steps && out_of_bounds(&k.limits, block, &y) {
            mark_failures(&k.limits, block, &mut y);
        }
    }
    finish(block, out, &y);
}

/// The closed loop's right-hand side for one block.
struct Closed<'a, 'k, const INTEGRAL: bool, const COULOMB: bool> {
    k: &'a KernelSetup<'k>,
    b: &'a mut Block,
}

impl<const INTEGRAL: bool, const COULOMB: bool> BlockRhs<11> for Closed<'_, '_, INTEGRAL, COULOMB> {
    #[inline(always)]
    fn active(&self) -> usize {
        if INTEGRAL { 11 } else { 8 }
    }

    #[inline(always)]
    fn eval(&mut self, stage: Stage, y: &State, dy: &mut State) {
        let (k, b) = (self.k, &mut *self.b);
        let c = &k.c;
        let [mz, kz, cz] = k.quill;
        let inv_mz = 1.0 / mz;
        let si = match stage {
            Stage::First => 0,
            Stage::Middle => 1,
            Stage::Last => 2,
        };
        // Pass 1, per lane: kinematics, the peg's pose in the hole frame.
        let z = [0.0; LANES];
        let mut peg = PegLanes::default();
        let (mut j11, mut j12, mut j21, mut j22, mut s2, mut c2) = (z, z, z, z, z, z);
        for l in 0..LANES {
            let w = [y[3][l], y[4][l], y[5][l]];
            let (sn1, cs1) = sincos(y[0][l]);
            let (sn2, cs2) = sincos(y[1][l]);
            let s12 = sn1.mul_add(cs2, cs1 * sn2);
            let c12 = cs1.mul_add(cs2, -(sn1 * sn2));
            // Tool point and J_0 (rows x, y in the base frame).
            let px = c.a1.mul_add(cs1, c.a2 * c12);
            let py = c.a1.mul_add(sn1, c.a2 * s12);
            (j11[l], j12[l], j21[l], j22[l], s2[l], c2[l]) =
                (-py, -c.a2 * s12, px, c.a2 * c12, sn2, cs2);
            let vbx = j11[l].mul_add(w[0], j12[l] * w[1]);
            let vby = j21[l].mul_add(w[0], j22[l] * w[1]);
            let (ch, sh) = (b.hole_cos[l], b.hole_sin[l]);
            let (dxb, dyb) = (px - b.hole_x[l], py - b.hole_y[l]);
            peg.set(
                l,
                &PegState {
                    x: ch.mul_add(dxb, sh * dyb),
                    y: ch.mul_add(dyb, -(sh * dxb)),
                    psi: (y[0][l] + y[1][l] + y[2][l]) - b.hole_phi[l],
                    depth: y[DEPTH][l],
                    vx: ch.mul_add(vbx, sh * vby),
                    vy: ch.mul_add(vby, -(sh * vbx)),
                    wpsi: w[0] + w[1] + w[2],
                    vdepth: y[DEPTH_RATE][l],
                },
            );
        }
        // Pass 2: contact, structure of arrays with the lane loop innermost, so that it
        // vectorises. The top-face overlap is the depth, so with every tip above the top face
        // nothing touches and the whole pass is skipped (see `pair` on why skipping is exact).
        let mut wrench = WrenchLanes::default();
        if peg.depth.iter().fold(false, |a, &d| a | (d > 0.0)) {
            let mut frames = FrameLanes::default();
            for l in 0..LANES {
                frames.set(l, &CornerFrame::new(&b.geo.get(l), peg.psi[l]));
            }
            let law = &k.law;
            pair::<0, 0>(&b.geo, law, &peg, &frames, &mut wrench);
            pair::<0, 1>(&b.geo, law, &peg, &frames, &mut wrench);
            pair::<1, 0>(&b.geo, law, &peg, &frames, &mut wrench);
            pair::<1, 1>(&b.geo, law, &peg, &frames, &mut wrench);
            pair::<2, 0>(&b.geo, law, &peg, &frames, &mut wrench);
            pair::<2, 1>(&b.geo, law, &peg, &frames, &mut wrench);
            pair::<3, 0>(&b.geo, law, &peg, &frames, &mut wrench);
            pair::<3, 1>(&b.geo, law, &peg, &frames, &mut wrench);
        }
        // Pass 3, per lane: the arm and the quill under the contact wrench.
        for l in 0..LANES {
            let q = [y[0][l], y[1][l], y[2][l]];
            let w = [y[3][l], y[4][l], y[5][l]];
            let e = [y[INTEGRAL0][l], y[INTEGRAL0 + 1][l], y[INTEGRAL0 + 2][l]];
            let cw = wrench.get(l);
            // Back to the base frame; tau = J_0^T (F, tau_z) (eq 8).
            let (ch, sh) = (b.hole_cos[l], b.hole_sin[l]);
            let fbx = ch.mul_add(cw.fx, -(sh * cw.fy));
            let fby = sh.mul_add(cw.fx, ch * cw.fy);
            let servo = servo_torque::<INTEGRAL, COULOMB>(
                c,
                [b.kp[0][l], b.kp[1][l], b.kp[2][l]],
                [b.kd[0][l], b.kd[1][l], b.kd[2][l]],
                q,
                w,
                e,
                [b.q0[0][l], b.q0[1][l], b.q0[2][l]],
            );
            let tau = [
                j11[l].mul_add(fbx, j21[l].mul_add(fby, cw.mz)) + servo[0],
                j12[l].mul_add(fbx, j22[l].mul_add(fby, cw.mz)) + servo[1],
                cw.mz + servo[2],
            ];
            let a = acceleration(c, s2[l], c2[l], w, tau);
            let (zc, vc) = (b.cmd_z[si][l], b.cmd_v[si][l]);
            let (depth, vdepth) = (y[DEPTH][l], y[DEPTH_RATE][l]);
            // The contact's upward force fz pushes the quill back (depth is down).
            let z_acc = (kz.mul_add(zc - depth, cz * (vc - vdepth)) - cw.fz) * inv_mz;
            for j in 0..3 {
                dy[j][l] = w[j];
                dy[3 + j][l] = a[j];
                if INTEGRAL {
                    dy[INTEGRAL0 + j][l] = b.q0[j][l] - q[j];
                }
            }
            dy[DEPTH][l] = vdepth;
            dy[DEPTH_RATE][l] = z_acc;
        }
        if stage == Stage::First {
            let r = &mut b.rec;
            for l in 0..LANES {
                let cw = wrench.get(l);
                r.fx[l] = cw.fx;
                r.fy[l] = cw.fy;
                r.fz[l] = cw.fz;
                r.mx[l] = cw.mx;
                r.my[l] = cw.my;
                r.mz[l] = cw.mz;
                r.penetration[l] = cw.penetration;
                r.normal_max[l] = cw.normal_max;
                r.x[l] = peg.x[l];
                r.y[l] = peg.y[l];
                r.psi[l] = peg.psi[l];
                r.depth[l] = peg.depth[l];
                r.depth_cmd[l] = b.cmd_z[0][l];
            }
        }
    }
}

/// Adds the wrench of corner `CORNER` against side `SIDE` for every lane (constants, so that the
/// loop over lanes is innermost and straight-line).
#[inline(always)]
fn pair<const SIDE: usize, const CORNER: usize>(
    geo: &GeometryLanes,
    law: &ContactLaw,
    peg: &PegLanes,
    frames: &FrameLanes,
    wrench: &mut WrenchLanes,
) {
    // The geometry first, for every lane; then, only if some lane touches, the forces. An
    // inactive contribution is a zero in every component, and adding a zero to a sum that
    // started at +0 changes no bit: skipping the pair is invisible in the results.
    let mut c_n = [0.0; LANES];
    for l in 0..LANES {
        c_n[l] = to_side::<SIDE>((peg.x[l], peg.y[l])).0;
    }
    // A corner that does not reach past the bore-wall line touches nothing (the overlap is a
    // minimum that includes the wall overlap): a cheap test before the geometry.
    let mut reachable = false;
    for l in 0..LANES {
        reachable |= frames.m[CORNER][l].mul_add(geo.peg_half[l], c_n[l]) > geo.hole_half[l];
    }
    if !reachable {
        return;
    }
    let mut k = ContactLanes::default();
    let mut touching = false;
    let mut near_edge = false;
    let mut sum_w = [0.0; LANES];
    let candidates = |l: usize| {
        corner_candidates(
            &geo.get(l),
            c_n[l],
            frames.m[CORNER][l],
            peg.depth[l],
            frames.inv_norm[CORNER][l],
        )
    };
    for l in 0..LANES {
        let (best, w) = least_candidate(&candidates(l));
        touching |= best.overlap > 0.0;
        near_edge |= w > 1.0;
        sum_w[l] = w;
        k.set(l, &best);
    }
    if !touching {
        return;
    }
    // The blend of `corner_contact`, only for blocks where some lane is near an edge; elsewhere
    // it would return the least candidate unchanged.
    if near_edge {
        for l in 0..LANES {
            let blend = blended_candidate(&candidates(l), k.overlap[l]);
            if sum_w[l] > 1.0 {
                k.set(l, &blend);
            }
        }
    }
    for l in 0..LANES {
        let corner = (frames.m[CORNER][l], frames.t[CORNER][l]);
        let part = corner_force::<SIDE>(&geo.get(l), law, &peg.get(l), corner, &k.get(l));
        wrench.add(l, &part);
    }
}

/// Updates the per-phase peaks and the first-contact time from the record at time `t`.
///
/// The magnitudes are kept squared and their square roots taken when a phase's peak is stored:
/// the square root is correctly rounded and monotone, so `sqrt(max(a, b)) == max(sqrt(a),
/// sqrt(b))` bit for bit, and the per-step work is three square roots lighter.
#[inline(always)]
fn record_step(k: &KernelSetup<'_>, b: &mut Block, t: f64) {
    if t >= b.soonest_phase_end {
        advance_phases(k, b, t);
    }
    let d = k.sensor_height;
    let r = &b.rec;
    for l in 0..LANES {
        let (fx, fy, fz) = (r.fx[l], r.fy[l], r.fz[l]);
        let lateral2 = fx.mul_add(fx, fy * fy);
        let msx = d.mul_add(fy, r.mx[l]);
        let msy = (-d).mul_add(fx, r.my[l]);
        let values = [
            fz.mul_add(fz, lateral2),
            fz.abs(),
            lateral2,
            r.normal_max[l],
            r.mz[l].abs(),
            msx.mul_add(msx, msy.mul_add(msy, r.mz[l] * r.mz[l])),
        ];
        for (kind, v) in values.into_iter().enumerate() {
            b.peak[kind][l] = crate::trig::max(b.peak[kind][l], v);
        }
        let first = b.first_contact[l].is_nan() & (r.penetration[l] > 0.0);
        b.first_contact[l] = if first { t } else { b.first_contact[l] };
    }
}

/// The [`PEAK_KINDS`] kept squared by [`record_step`].
const SQUARED_KINDS: [bool; N_KINDS] = [true, false, true, false, false, true];

/// The peaks of one lane as reported: the square roots of the kinds kept squared.
#[inline]
fn reported_peaks(b: &Block, l: usize) -> [f64; N_KINDS] {
    std::array::from_fn(|kind| {
        let v = b.peak[kind][l];
        if SQUARED_KINDS[kind] { v.sqrt() } else { v }
    })
}

/// Moves lanes whose phase has ended at `t` to their next phase, storing the finished peaks.
#[cold]
#[inline(never)]
fn advance_phases(k: &KernelSetup<'_>, b: &mut Block, t: f64) {
    for l in 0..LANES {
        let ends = k.profiles[b.profile[l]].phase_ends();
        while t >= b.phase_end[l] {
            b.phase_done.push((l, b.phase[l], reported_peaks(b, l)));
            for kind in 0..N_KINDS {
                b.peak[kind][l] = 0.0;
            }
            b.phase[l] += 1;
            b.phase_end[l] = ends.get(b.phase[l]).copied().unwrap_or(f64::INFINITY);
        }
    }
    b.soonest_phase_end = soonest(&b.phase_end);
}

/// The earliest of the lanes' phase ends.
fn soonest(phase_end: &Lanes) -> f64 {
    phase_end.iter().copied().fold(f64::INFINITY, f64::min)
}

/// Whether some lane left its bounds (non-short-circuit `&` and a lane mask, so that it
/// vectorises).
#[inline(always)]
fn out_of_bounds(limits: &[[f64; 2]; 3], b: &Block, y: &State) -> bool {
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

/// Parks a lane that does not run: at rest at its setpoint, far above the hole, commanded there.
fn park(b: &mut Block, y: &mut State, l: usize) {
    for v in 0..11 {
        y[v][l] = if v < 3 { b.q0[v][l] } else { 0.0 };
    }
    y[DEPTH][l] = PARKED_DEPTH;
    b.parked[l] = true;
}

/// Where a parked lane's peg waits (m): far above the hole.
const PARKED_DEPTH: f64 = -0.5 * MAX_DEPTH;

/// Stores the outputs of every live lane at sample index `s` (NaN for a case not ok).
#[inline(always)]
fn write_sample(k: &KernelSetup<'_>, b: &Block, out: &mut BlockOut<'_>, s: usize) {
    let r = &b.rec;
    let d = k.sensor_height;
    for l in 0..b.live {
        let ok = b.status[l] == Status::Ok as u8;
        let v = |x: f64| if ok { x } else { f64::NAN };
        // Hole axes to hand axes: turn by -psi.
        let (sp, cp) = sincos(r.psi[l]);
        let to_hand = |ax: f64, ay: f64| (cp.mul_add(ax, sp * ay), cp.mul_add(ay, -(sp * ax)));
        let (fxh, fyh) = to_hand(r.fx[l], r.fy[l]);
        let (mxh, myh) = to_hand(r.mx[l], r.my[l]);
        let (sxh, syh) = to_hand(d.mul_add(r.fy[l], r.mx[l]), (-d).mul_add(r.fx[l], r.my[l]));
        let i3 = (l * out.ns + s) * 3;
        let i1 = l * out.ns + s;
        for (j, (f, m, sm, p)) in [
            (fxh, mxh, sxh, r.x[l]),
            (fyh, myh, syh, r.y[l]),
            (r.fz[l], r.mz[l], r.mz[l], r.psi[l]),
        ]
        .into_iter()
        .enumerate()
        {
            out.force_hand[i3 + j] = v(f);
            out.moment_hand[i3 + j] = v(m);
            out.sensor_moment[i3 + j] = v(sm);
            out.pose_hole[i3 + j] = v(p);
        }
        out.depth[i1] = v(r.depth[l]);
        out.depth_cmd[i1] = v(r.depth_cmd[l]);
        out.penetration[i1] = v(r.penetration[l]);
    }
}

/// Per-case summaries at the end of the run.
fn finish(b: &mut Block, out: &mut BlockOut<'_>, y: &State) {
    let p = out.n_phases;
    out.peaks.fill(f64::NAN);
    let done = std::mem::take(&mut b.phase_done);
    let store = |out: &mut BlockOut<'_>, l: usize, phase: usize, values: [f64; N_KINDS]| {
        if l < b.live && phase < p {
            out.peaks[(l * p + phase) * N_KINDS..][..N_KINDS].copy_from_slice(&values);
        }
    };
    for (l, phase, values) in done {
        store(out, l, phase, values);
    }
    for l in 0..LANES {
        store(out, l, b.phase[l], reported_peaks(b, l));
    }
    for l in 0..b.live {
        let ok = b.status[l] == Status::Ok as u8;
        if !ok {
            out.peaks[l * p * N_KINDS..][..p * N_KINDS].fill(f64::NAN);
        }
        out.final_depth[l] = if ok { y[DEPTH][l] } else { f64::NAN };
        out.first_contact[l] = if ok { b.first_contact[l] } else { f64::NAN };
        out.status[l] = b.status[l];
    }
}
