//! One block of lanes: its inputs gathered from the scenarios, its per-case state (phases,
//! peaks, the first stage's record, the reaction to a touch), the command at the stage times,
//! and its output slices.

use crate::command::Command;
use crate::grid::TimeGrid;
use crate::integrator::Integrator;
use crate::lanes::{LANES, Lanes, case_of_lane};
use crate::model::ArmConsts;
use crate::profile::{Knot, eval_segment, next_after};
use crate::scenario::Scenario;
use crate::sensor::WristSensor;
use crate::status::Status;
use crate::trig::sincos;

use super::soa::GeometryLanes;
use super::{LaneEnd, N_KINDS};

/// Constants every block shares.
pub(super) struct KernelSetup<'a> {
    pub(super) c: ArmConsts,
    pub(super) limits: [[f64; 2]; 3],
    /// Quill mass, stiffness, damping.
    pub(super) quill: [f64; 3],
    /// Slip speed of the friction's regularisation (m/s).
    pub(super) friction_velocity: f64,
    pub(super) sensor_height: f64,
    pub(super) grid: TimeGrid,
    pub(super) commands: &'a [Command],
    /// The sensor and its steps per sample.
    pub(super) sensor: Option<(WristSensor, usize)>,
    /// The abort level: a kind and its level as the peaks are kept (squared for some kinds).
    pub(super) abort: Option<(usize, f64)>,
    /// How to step.
    pub(super) integrator: Integrator,
    /// When a lane that reacted to a touch stops.
    pub(super) reacted_end: LaneEnd,
    /// Per command, the times of its profile's and its crossing's speed jumps (the crossing's
    /// from the reaction) that an error-controlled step stops at (empty for the fixed step).
    pub(super) jumps: Vec<(Vec<f64>, Vec<f64>)>,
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

/// What the step check says of one case: whether the fixed step resolves it, and the
/// error-controlled step's stability bounds (s) in contact and clear of it.
#[derive(Debug, Clone, Copy)]
pub(super) struct CaseSteps {
    pub(super) resolves: bool,
    pub(super) h_contact: f64,
    pub(super) h_free: f64,
}

/// Inputs and per-case state of one block.
pub(super) struct Block {
    pub(super) live: usize,
    pub(super) status: [u8; LANES],
    pub(super) q0: [Lanes; 3],
    pub(super) kp: [Lanes; 3],
    pub(super) kd: [Lanes; 3],
    pub(super) geo: GeometryLanes,
    /// Each lane's contact stiffness (N/m) and damping (N s/m).
    pub(super) contact_k: Lanes,
    pub(super) contact_c: Lanes,
    /// Hole frame in the base frame: origin and yaw (cos, sin, angle).
    pub(super) hole_x: Lanes,
    pub(super) hole_y: Lanes,
    pub(super) hole_cos: Lanes,
    pub(super) hole_sin: Lanes,
    pub(super) hole_phi: Lanes,
    /// Height of the hole's top face above where the robot believes it (m).
    pub(super) dz: Lanes,
    /// The command each lane follows.
    pub(super) command: [usize; LANES],
    /// Whether every lane follows the same command (then, until a reaction, its segment is the
    /// same too).
    pub(super) shared_command: bool,
    pub(super) segment: [usize; LANES],
    /// The key of each lane's sensor noise.
    pub(super) key: [u64; LANES],
    /// Time of the sample that detected the touch (NaN: none yet), of the reaction (infinite:
    /// none), and the commanded depth then (m); the crossing's segment.
    pub(super) detect_time: Lanes,
    pub(super) react_at: Lanes,
    pub(super) react_z: Lanes,
    pub(super) crossing_segment: [usize; LANES],
    /// The finish move of a lane that reacted (absolute times and depths): its knots, how many,
    /// its segment, when it starts and when it comes to rest.
    pub(super) finish: [[Knot; 4]; LANES],
    pub(super) finish_len: [usize; LANES],
    pub(super) finish_segment: [usize; LANES],
    pub(super) finish_from: Lanes,
    pub(super) finish_end: Lanes,
    /// Whether some lane has reacted.
    pub(super) any_reacted: bool,
    /// Steps each lane took (accepted) and rejected.
    pub(super) steps: [u32; LANES],
    pub(super) rejected: [u32; LANES],
    /// When a lane that reacted stops (s; infinite: at the grid's end), as
    /// [`KernelSetup::reacted_end`] says; whether it has, and its depth then (m).
    pub(super) end_at: Lanes,
    pub(super) ended: [bool; LANES],
    pub(super) ended_depth: Lanes,
    /// The error-controlled step's stability bounds (s): in contact, and clear of it.
    pub(super) h_contact: Lanes,
    pub(super) h_free: Lanes,
    /// Lanes that do not run (not resolved, or failed): held at rest far above the hole.
    pub(super) parked: [bool; LANES],
    /// Whether some lane is parked.
    pub(super) parked_any: bool,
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
        command_ids: &[usize],
        case_keys: &[u64],
        per_case: impl Fn(&Scenario) -> CaseSteps,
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
            contact_k: [0.0; LANES],
            contact_c: [0.0; LANES],
            hole_x: z,
            hole_y: z,
            hole_cos: z,
            hole_sin: z,
            hole_phi: z,
            dz: z,
            command: [0; LANES],
            shared_command: false,
            segment: [0; LANES],
            key: [0; LANES],
            detect_time: [f64::NAN; LANES],
            react_at: [f64::INFINITY; LANES],
            react_z: z,
            crossing_segment: [0; LANES],
            finish: [[[0.0; 4]; 4]; LANES],
            finish_len: [0; LANES],
            finish_segment: [0; LANES],
            finish_from: [f64::INFINITY; LANES],
            finish_end: [f64::INFINITY; LANES],
            any_reacted: false,
            steps: [0; LANES],
            rejected: [0; LANES],
            end_at: [f64::INFINITY; LANES],
            ended: [false; LANES],
            ended_depth: z,
            h_contact: z,
            h_free: z,
            parked: [false; LANES],
            parked_any: false,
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
            block.contact_k[l] = s.contact_stiffness;
            block.contact_c[l] = s.contact_damping;
            // The hole sits at the tool's setpoint pose, offset by -(dx, dy) in its own axes and
            // turned by -dyaw, so that at q0 the peg is at (dx, dy, dyaw) in the hole frame.
            let phi_h = phi0 - s.dyaw;
            let (sh, ch) = sincos(phi_h);
            block.hole_phi[l] = phi_h;
            block.hole_cos[l] = ch;
            block.hole_sin[l] = sh;
            block.hole_x[l] = tool[0] - ch.mul_add(s.dx, -(sh * s.dy));
            block.hole_y[l] = tool[1] - sh.mul_add(s.dx, ch * s.dy);
            block.dz[l] = s.dz;
            block.command[l] = command_ids[i];
            block.key[l] = case_keys[i];
            block.phase_end[l] = k.commands[command_ids[i]]
                .profile()
                .phase_ends()
                .first()
                .copied()
                .unwrap_or(f64::INFINITY);
            let steps = per_case(s);
            if !steps.resolves {
                block.status[l] = Status::DtTooCoarse as u8;
            }
            block.h_contact[l] = steps.h_contact;
            block.h_free[l] = steps.h_free;
        }
        block.shared_command = block.command.iter().all(|&p| p == block.command[0]);
        block.soonest_phase_end = soonest(&block.phase_end);
        block
    }

    /// Commanded depth and speed at `t`, `t + dt/2` and `t + dt` for every lane.
    #[inline(always)]
    pub(super) fn command_step(&mut self, commands: &[Command], t: f64, dt: f64) {
        let taus = [0.0, 0.5 * dt, dt];
        if self.shared_command && !self.any_reacted && !self.parked.iter().any(|&p| p) {
            // Every lane follows the same profile from the same segment: evaluate it once.
            let p = commands[self.command[0]].profile();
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
            for (stage, tau) in taus.into_iter().enumerate() {
                let (z, v) = self.command_of(commands, l, t + tau);
                self.cmd_z[stage][l] = z;
                self.cmd_v[stage][l] = v;
            }
        }
    }

    /// Commanded depth and speed of every running lane at its own time `times[l]`, into the first
    /// stage's slots (the error-controlled step). The segment cursors move forward: restore them
    /// (see [`Cursors`]) before evaluating at an earlier time again.
    #[inline(always)]
    pub(super) fn command_lanes(&mut self, commands: &[Command], times: &Lanes) {
        for l in 0..LANES {
            let (z, v) = if self.parked[l] {
                (PARKED_DEPTH, 0.0)
            } else {
                self.command_of(commands, l, times[l])
            };
            self.cmd_z[0][l] = z;
            self.cmd_v[0][l] = v;
        }
    }

    /// Lane `l`'s command at `ts`.
    #[inline(always)]
    fn command_of(&mut self, commands: &[Command], l: usize, ts: f64) -> (f64, f64) {
        let c = &commands[self.command[l]];
        match c.reaction() {
            Some(_) if ts >= self.finish_from[l] => self.finish_at(l, ts),
            Some(r) if ts >= self.react_at[l] => {
                let (z, v) = r
                    .crossing
                    .eval_from(&mut self.crossing_segment[l], ts - self.react_at[l]);
                (self.react_z[l] + z, v)
            }
            _ => c.profile().eval_from(&mut self.segment[l], ts),
        }
    }

    /// The command's next discontinuity after `t` of lane `l` (s; infinite if none): a knot at
    /// which its speed jumps by more than the batch's threshold ([`KernelSetup::jumps`]), the
    /// reaction, the start of the finish. The finish itself is a trapezoid whose speed does not
    /// jump.
    pub(super) fn next_jump(&self, k: &KernelSetup<'_>, l: usize, t: f64) -> f64 {
        let c = &k.commands[self.command[l]];
        let (profile, crossing) = &k.jumps[self.command[l]];
        match c.reaction() {
            Some(_) if t >= self.finish_from[l] => f64::INFINITY,
            Some(_) if t >= self.react_at[l] => (self.react_at[l]
                + next_after(crossing, t - self.react_at[l]))
            .min(self.finish_from[l]),
            Some(_) => next_after(profile, t).min(self.react_at[l]),
            None => next_after(profile, t),
        }
    }

    /// Lane `l`'s finish move at `t` (it has reacted).
    #[inline]
    fn finish_at(&mut self, l: usize, t: f64) -> (f64, f64) {
        let (k, n) = (&self.finish[l], self.finish_len[l]);
        let seg = &mut self.finish_segment[l];
        while *seg + 1 < n && t >= k[*seg + 1][0] {
            *seg += 1;
        }
        eval_segment(&k[*seg], t)
    }

    /// Schedules lane `l`'s reaction at `at` (s) to command `c`: anchored at the profile's
    /// commanded depth then, the finish planned from where the crossing leaves the command.
    pub(super) fn react(&mut self, c: &Command, l: usize, at: f64) {
        let Some(r) = c.reaction() else {
            return;
        };
        let mut seg = self.segment[l];
        let z = c.profile().eval_from(&mut seg, at).0;
        let (dz, v) = r.crossing.eval(r.finish.start);
        let from = at + r.finish.start;
        let (knots, n) = r.finish.knots(from, z + dz, v);
        self.react_at[l] = at;
        self.react_z[l] = z;
        self.finish[l] = knots;
        self.finish_len[l] = n;
        self.finish_from[l] = from;
        self.finish_end[l] = knots[n - 1][0];
        self.any_reacted = true;
    }

    /// When lane `l`, which has reacted, stops (s): see [`LaneEnd`].
    pub(super) fn reacted_end_of(&self, end: LaneEnd, l: usize) -> f64 {
        match end {
            LaneEnd::Grid => f64::INFINITY,
            LaneEnd::AfterFinish(settle) => self.finish_end[l] + settle,
            LaneEnd::AfterCrossing(hold) => self.finish_from[l] + hold,
        }
    }

    /// The end of lane `l`'s current phase (s): the profile's, until a reaction; the reaction
    /// ends the phases before the post-touch ones; then the crossing's phases (its ends counted
    /// from the reaction, its last ending where the finish starts), the finish (`bore`, until it
    /// comes to rest), and `settle`.
    pub(super) fn phase_end_of(&self, commands: &[Command], l: usize) -> f64 {
        let c = &commands[self.command[l]];
        let phase = self.phase[l];
        let own = || {
            c.profile()
                .phase_ends()
                .get(phase)
                .copied()
                .unwrap_or(f64::INFINITY)
        };
        match c.reaction() {
            Some(r) if self.react_at[l].is_finite() => {
                let first = c.first_after_phase();
                if phase < first {
                    return own().min(self.react_at[l]);
                }
                let j = phase - first;
                let ends = r.crossing.phase_ends();
                if j < ends.len() {
                    self.react_at[l] + ends[j]
                } else if j == ends.len() {
                    self.finish_from[l]
                } else if j == ends.len() + 1 {
                    self.finish_end[l]
                } else {
                    f64::INFINITY
                }
            }
            _ => own(),
        }
    }
}

/// The command's segment cursors of every lane, saved before a step's stages so that a rejected
/// step starts again from them.
#[derive(Clone, Copy)]
pub(super) struct Cursors {
    segment: [usize; LANES],
    crossing: [usize; LANES],
    finish: [usize; LANES],
}

impl Cursors {
    pub(super) fn save(b: &Block) -> Self {
        Self {
            segment: b.segment,
            crossing: b.crossing_segment,
            finish: b.finish_segment,
        }
    }

    /// Puts lane `l`'s cursors back.
    pub(super) fn restore(&self, b: &mut Block, l: usize) {
        b.segment[l] = self.segment[l];
        b.crossing_segment[l] = self.crossing[l];
        b.finish_segment[l] = self.finish[l];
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
    pub(super) detect_time: &'a mut [f64],
    pub(super) steps: &'a mut [u32],
    pub(super) rejected: &'a mut [u32],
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
    b.parked_any = true;
    // Its phases stop where it stopped: the peaks of the phases it did not reach stay NaN
    // whether the other lanes of its block run on or not.
    b.phase_end[l] = f64::INFINITY;
}

/// Stops, at `t`, the running lanes whose [`Block::end_at`] has come: each keeps `depth[l]`, its
/// depth at `t` (the state the step just taken started from), and is parked with its status
/// unchanged; the step taken from `t` is not counted. The lane's outputs are then those of a run
/// whose grid ended at `t`.
#[cold]
#[inline(never)]
pub(super) fn end_lanes(b: &mut Block, y: &mut State, t: f64, depth: &Lanes) {
    for l in 0..LANES {
        if !b.parked[l] && t >= b.end_at[l] {
            b.ended[l] = true;
            b.ended_depth[l] = depth[l];
            b.steps[l] = b.steps[l].saturating_sub(1);
            park(b, y, l);
        }
    }
}

/// Whether some running lane's [`Block::end_at`] has come at `t`.
#[inline(always)]
pub(super) fn any_ending(b: &Block, t: f64) -> bool {
    b.any_reacted && b.end_at.iter().zip(&b.parked).any(|(&e, &p)| t >= e && !p)
}

/// Where a parked lane's peg waits (m): far above the hole, inside the state's bounds.
const PARKED_DEPTH: f64 = -0.5 * MAX_DEPTH;

/// A depth beyond this (m) means the run has diverged (`bounds` checks it); parked lanes wait
/// at half of it.
pub(super) const MAX_DEPTH: f64 = 1.0;

/// The earliest of the lanes' phase ends.
pub(super) fn soonest(phase_end: &Lanes) -> f64 {
    phase_end.iter().copied().fold(f64::INFINITY, f64::min)
}
