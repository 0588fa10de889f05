//! One block of lanes: its inputs gathered from the scenarios, its per-case state (phases,
//! peaks, the first stage's record), the command at the stage times, and its output slices.

use crate::contact::ContactLaw;
use crate::grid::TimeGrid;
use crate::lanes::{LANES, Lanes, case_of_lane};
use crate::model::ArmConsts;
use crate::profile::Profile;
use crate::scenario::Scenario;
use crate::status::Status;
use crate::trig::sincos;

use super::N_KINDS;
use super::bounds::MAX_DEPTH;
use super::record::soonest;
use super::soa::GeometryLanes;

/// Constants every block shares.
pub(super) struct KernelSetup<'a> {
    pub(super) c: ArmConsts,
    pub(super) limits: [[f64; 2]; 3],
    /// Quill mass, stiffness, damping.
    pub(super) quill: [f64; 3],
    pub(super) law: ContactLaw,
    pub(super) sensor_height: f64,
    pub(super) grid: TimeGrid,
    pub(super) profiles: &'a [Profile],
}

/// What the first RK4 stage saw, per lane: the contact wrench (hole axes) and the peg's pose.
#[derive(Default)]
pub(super) struct Record {
    pub(super) fx: Lanes,
    pub(super) fy: Lanes,
    pub(super) fz: Lanes,
    pub(super) mx: Lanes,
    pub(super) my: Lanes,
    pub(super) mz: Lanes,
    pub(super) penetration: Lanes,
    pub(super) normal_max: Lanes,
    pub(super) x: Lanes,
    pub(super) y: Lanes,
    pub(super) psi: Lanes,
    pub(super) depth: Lanes,
    pub(super) depth_cmd: Lanes,
}

/// Inputs and per-case state of one block.
pub(super) struct Block {
    pub(super) live: usize,
    pub(super) status: [u8; LANES],
    pub(super) q0: [Lanes; 3],
    pub(super) kp: [Lanes; 3],
    pub(super) kd: [Lanes; 3],
    pub(super) geo: GeometryLanes,
    /// Hole frame in the base frame: origin and yaw (cos, sin, angle).
    pub(super) hole_x: Lanes,
    pub(super) hole_y: Lanes,
    pub(super) hole_cos: Lanes,
    pub(super) hole_sin: Lanes,
    pub(super) hole_phi: Lanes,
    pub(super) profile: [usize; LANES],
    /// Whether every lane follows the same profile (then its segment is the same too).
    pub(super) shared_profile: bool,
    pub(super) segment: [usize; LANES],
    /// Lanes that do not run (not resolved, or failed): held at rest far above the hole.
    pub(super) parked: [bool; LANES],
    /// Commanded depth and speed at the stage times of the current step: First, Middle, Last.
    pub(super) cmd_z: [Lanes; 3],
    pub(super) cmd_v: [Lanes; 3],
    pub(super) rec: Record,
    pub(super) phase: [usize; LANES],
    pub(super) phase_end: Lanes,
    /// The least of `phase_end`.
    pub(super) soonest_phase_end: f64,
    pub(super) peak: [Lanes; N_KINDS],
    /// Peaks of finished phases: (lane, phase, values).
    pub(super) phase_done: Vec<(usize, usize, [f64; N_KINDS])>,
    pub(super) first_contact: Lanes,
}

impl Block {
    pub(super) fn gather(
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
    pub(super) fn command_step(&mut self, profiles: &[Profile], t: f64, dt: f64) {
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
pub(super) struct BlockOut<'a> {
    pub(super) force_hand: &'a mut [f64],
    pub(super) moment_hand: &'a mut [f64],
    pub(super) sensor_moment: &'a mut [f64],
    pub(super) pose_hole: &'a mut [f64],
    pub(super) depth: &'a mut [f64],
    pub(super) depth_cmd: &'a mut [f64],
    pub(super) penetration: &'a mut [f64],
    pub(super) peaks: &'a mut [f64],
    pub(super) final_depth: &'a mut [f64],
    pub(super) first_contact: &'a mut [f64],
    pub(super) status: &'a mut [u8],
    pub(super) ns: usize,
    pub(super) n_phases: usize,
}

/// State of a block: q (0..3), w (3..6), depth (6), depth rate (7), integral of the setpoint
/// error (8..11).
pub(super) type State = [Lanes; 11];
pub(super) const DEPTH: usize = 6;
pub(super) const DEPTH_RATE: usize = 7;
pub(super) const INTEGRAL0: usize = 8;

/// Parks a lane that does not run: at rest at its setpoint, far above the hole, commanded there.
pub(super) fn park(b: &mut Block, y: &mut State, l: usize) {
    for v in 0..11 {
        y[v][l] = if v < 3 { b.q0[v][l] } else { 0.0 };
    }
    y[DEPTH][l] = PARKED_DEPTH;
    b.parked[l] = true;
}

/// Where a parked lane's peg waits (m): far above the hole.
const PARKED_DEPTH: f64 = -0.5 * MAX_DEPTH;
