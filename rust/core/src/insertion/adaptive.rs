//! The error-controlled closed loop of one block: every lane with its own time and step
//! ([`crate::integrator`]). A block step advances every running lane by its own step; a lane
//! whose error estimate is over its tolerance keeps its state and tries again with a smaller
//! step, while the others go on. Each lane's sequence of steps depends on its own state only,
//! so a case gives the same bits whatever runs beside it.

use crate::dynamics::ServoTerms;
use crate::integrator::{LaneSteps, Tolerances, Verdict};
use crate::lanes::LANES;
use crate::rk4::{BlockRhs, LaneRhs, Rk4Fsal, Stage};
use crate::status::Status;

use super::N_KINDS;
use super::block::{Block, BlockOut, Cursors, DEPTH, KernelSetup, Record, State, park, soonest};
use super::bounds::stop_lanes;
use super::record::{SQUARED_KINDS, advance_lane, kind_values, write_sample_lane};
use super::rhs::Closed;
use super::trigger::sense_lane;

/// How deep above the real top face (m) a tip must be for the step to use the bound clear of
/// contact.
const CLEAR_OF_CONTACT: f64 = 1e-4;

#[inline(always)]
pub(super) fn run_adaptive<const EXTRAS: bool>(
    k: &KernelSetup<'_>,
    terms: ServoTerms,
    block: &mut Block,
    out: &mut BlockOut<'_>,
    tol: Tolerances,
) {
    let dt = k.grid.dt();
    let t_end = k.grid.n_steps() as f64 * dt;
    let sample_steps = if out.ns > 0 {
        k.grid.sample_steps()
    } else {
        Vec::new()
    };
    let sensor_period = k.sensor.map(|(s, _)| s.sample_period);
    let scales = tol.per_state();
    let force_floor = tol.force_floor(dt);

    let mut y: State = [[0.0; LANES]; 11];
    y[..3].copy_from_slice(&block.q0);
    block.command_lanes(k.commands, &[0.0; LANES]);
    y[DEPTH] = block.cmd_z[0];
    y[super::block::DEPTH_RATE] = block.cmd_v[0];
    for l in 0..LANES {
        if block.status[l] != Status::Ok as u8 {
            park(block, &mut y, l);
        }
    }
    let mut t = [0.0; LANES];
    let mut control = LaneSteps::new(dt, k.grid.n_steps());
    let mut done = [false; LANES];
    for l in block.live..LANES {
        done[l] = true;
    }
    let mut next_sample = [0usize; LANES];
    // The first stage at t = 0, and its record.
    let mut k1: State = [[0.0; LANES]; 11];
    let mut rec = Record::default();
    block.command_lanes(k.commands, &t);
    eval::<EXTRAS>(k, terms, block, &y, &mut k1, &mut rec);
    block.rec = rec;
    // Each lane's peak measures and resultant at its step's start.
    let mut start = [[0.0; LANES]; N_KINDS];
    let mut f_start = [0.0; LANES];
    for l in 0..LANES {
        let v = kind_values(k.sensor_height, &block.rec, l);
        for kind in 0..N_KINDS {
            start[kind][l] = v[kind];
        }
        f_start[l] = resultant(&block.rec, l);
        on_step_end(
            k,
            block,
            out,
            l,
            0.0,
            &v,
            &sample_steps,
            &mut next_sample,
            dt,
            sensor_period,
        );
    }

    let mut stepper = Rk4Fsal::<11>::default();
    let mut k5: State = [[0.0; LANES]; 11];
    let mut recs: [Record; 4] = Default::default();
    let mut y_new: State = [[0.0; LANES]; 11];
    // Each lane's next event, recomputed when the lane reaches it (or reacts).
    let mut event = [f64::NEG_INFINITY; LANES];
    loop {
        for l in 0..LANES {
            done[l] |= block.parked[l] || t[l] >= t_end || t[l] >= block.end_at[l];
        }
        if done.iter().all(|&d| d) {
            break;
        }
        // Each running lane's step: the controller's, within the stability bound and up to its
        // next event.
        let mut target = [0.0; LANES];
        let mut hs = [0.0; LANES];
        for l in 0..LANES {
            if done[l] {
                target[l] = t[l];
                continue;
            }
            if !(event[l] > t[l]) {
                event[l] = next_event(
                    k,
                    block,
                    l,
                    t[l],
                    t_end.min(block.end_at[l]),
                    &sample_steps,
                    next_sample[l],
                    dt,
                    sensor_period,
                );
            }
            // Clear of contact the step may be longer, but not so long that it carries the tip
            // more than half way to the top face.
            let gap = -(block.rec.depth[l] + block.dz[l]);
            let clear = block.rec.penetration[l] <= 0.0 && gap > CLEAR_OF_CONTACT;
            let stable = if clear {
                let approach = y[super::block::DEPTH_RATE][l].max(0.0);
                let reach = if approach > 0.0 {
                    0.5 * (gap - 0.5 * CLEAR_OF_CONTACT) / approach
                } else {
                    f64::INFINITY
                };
                block.h_free[l].min(reach).max(block.h_contact[l])
            } else {
                block.h_contact[l]
            };
            (hs[l], target[l]) = control.propose(l, t[l], stable, event[l]);
        }
        let cursors = Cursors::save(block);
        let mut error = stepper.attempt(
            &mut ClosedLanes::<EXTRAS> {
                k,
                terms,
                b: block,
                recs: &mut recs,
            },
            &t,
            &hs,
            &y,
            &k1,
            &scales.atol,
            &scales.rtol,
            &mut y_new,
            &mut k5,
        );
        let [rec2, rec3, _, rec5] = &recs;
        // The resultant at the step's middle against the straight line between its ends: a peak
        // between the ends is then missed by about the force tolerance at most. Not below the
        // force floor (the grid's quarter step at 0.5 N, shorter for a tighter tolerance): its
        // ends then sample the force finely enough, and a force that jumps (a contact's damping
        // as it starts) would otherwise hold the step down for ever.
        let mut f_end = [0.0; LANES];
        let mut f_mid = [0.0; LANES];
        for l in 0..LANES {
            f_end[l] = resultant(rec5, l);
            f_mid[l] = 0.5 * (resultant(rec2, l) + resultant(rec3, l));
            let off = (f_mid[l] - 0.5 * (f_start[l] + f_end[l])).abs() / tol.force_tol;
            error[l] = if hs[l] > force_floor {
                crate::trig::max(error[l], off)
            } else {
                error[l]
            };
        }
        // Accept or reject: a lane mask; the accepted lanes take the new state, their first
        // stage and record.
        let mut accepted = [false; LANES];
        for l in 0..LANES {
            accepted[l] = !done[l] & (error[l] <= 1.0);
        }
        for v in 0..11 {
            for l in 0..LANES {
                y[v][l] = if accepted[l] { y_new[v][l] } else { y[v][l] };
                k1[v][l] = if accepted[l] { k5[v][l] } else { k1[v][l] };
            }
        }
        select_lanes(rec5, &mut block.rec, &accepted);
        let mut any_detect = false;
        for l in 0..LANES {
            if done[l] {
                continue;
            }
            let verdict = control.conclude(l, hs[l], error[l]);
            if verdict != Verdict::Accepted {
                if !accepted[l] {
                    block.rejected[l] += 1;
                    cursors.restore(block, l);
                }
                if verdict == Verdict::Unmet {
                    block.status[l] = Status::ToleranceUnmet as u8;
                    park(block, &mut y, l);
                }
                continue;
            }
            block.steps[l] += 1;
            // The peaks between the step's ends: the vertex of the quadratic through them and
            // the middle, when it is a maximum inside the step.
            let end = kind_values(k.sensor_height, rec5, l);
            let (m2, m3) = (
                kind_values(k.sensor_height, rec2, l),
                kind_values(k.sensor_height, rec3, l),
            );
            for kind in 0..N_KINDS {
                let (a, b) = (magnitude(kind, start[kind][l]), magnitude(kind, end[kind]));
                let m = 0.5 * (magnitude(kind, m2[kind]) + magnitude(kind, m3[kind]));
                // A magnitude's interior maximum is >= 0 (-inf: none), kept squared for some kinds.
                let inside = interior_max(a, m, b);
                let inside = if SQUARED_KINDS[kind] && inside >= 0.0 {
                    inside * inside
                } else {
                    inside
                };
                block.peak[kind][l] = crate::trig::max(block.peak[kind][l], inside);
                start[kind][l] = end[kind];
            }
            f_start[l] = f_end[l];
            t[l] = target[l];
            let detected = on_step_end(
                k,
                block,
                out,
                l,
                t[l],
                &end,
                &sample_steps,
                &mut next_sample,
                dt,
                sensor_period,
            );
            any_detect |= detected;
            if detected {
                event[l] = f64::NEG_INFINITY;
            }
        }
        if any_detect {
            block.soonest_phase_end = soonest(&block.phase_end);
        }
        if stop_lanes(k, block, &mut y, true) {
            break;
        }
    }
    // The samples a lane did not reach (it failed or was stopped) are NaN.
    for l in 0..block.live {
        for s in next_sample[l]..out.ns {
            super::record::fill_lane_sample(out, l, s);
        }
    }
    super::record::finish(block, out, &y);
}

/// The peak kind's value as a magnitude (the peaks keep some squared).
#[inline(always)]
fn magnitude(kind: usize, v: f64) -> f64 {
    if SQUARED_KINDS[kind] { v.sqrt() } else { v }
}

/// The largest value inside the step of the quadratic through `a` at its start, `m` at its
/// middle and `b` at its end (`-inf` if its largest is at an end).
#[inline(always)]
fn interior_max(a: f64, m: f64, b: f64) -> f64 {
    // p(s) = a + B s + C s^2 with B = 4m - 3a - b and C = 2(a + b) - 4m.
    let bq = 4.0f64.mul_add(m, -(3.0f64.mul_add(a, b)));
    let cq = 2.0f64.mul_add(a + b, -4.0 * m);
    let s = -bq / (2.0 * cq);
    if cq < 0.0 && s > 0.0 && s < 1.0 {
        a - bq * bq / (4.0 * cq)
    } else {
        f64::NEG_INFINITY
    }
}

/// The closed loop at every lane's own time: the commands set at the middle and at the end of
/// the step, each evaluation's record kept (stages 2 to 5 into `recs[0..4]`).
struct ClosedLanes<'a, 'k, const EXTRAS: bool> {
    k: &'a KernelSetup<'k>,
    terms: ServoTerms,
    b: &'a mut Block,
    recs: &'a mut [Record; 4],
}

impl<const EXTRAS: bool> LaneRhs<11> for ClosedLanes<'_, '_, EXTRAS> {
    #[inline(always)]
    fn active(&self) -> usize {
        if self.terms.when::<EXTRAS>().integral {
            11
        } else {
            8
        }
    }

    #[inline(always)]
    fn eval_at(&mut self, stage: usize, t: &crate::lanes::Lanes, y: &State, dy: &mut State) {
        // Stages 3 and 5 are at the times of 2 and 4.
        if stage == 2 || stage == 4 {
            self.b.command_lanes(self.k.commands, t);
        }
        eval::<EXTRAS>(self.k, self.terms, self.b, y, dy, &mut self.recs[stage - 2]);
    }
}

/// One evaluation of the closed loop's right-hand side at the commands already set, its
/// record into `rec`.
#[inline(always)]
fn eval<const EXTRAS: bool>(
    k: &KernelSetup<'_>,
    terms: ServoTerms,
    b: &mut Block,
    y: &State,
    dy: &mut State,
    rec: &mut Record,
) {
    Closed::<EXTRAS> {
        k,
        terms,
        b,
        keep: Some(rec),
    }
    .eval(Stage::First, y, dy);
}

/// What a lane does when a step ends at `t` (and at the start): its phases, its peaks at the
/// step end (`end`, as the peaks keep them), its first contact, the sensor if `t` is one of its
/// samples, the outputs if `t` is a sample of them. True on a detection.
#[allow(clippy::too_many_arguments)]
#[inline]
fn on_step_end(
    k: &KernelSetup<'_>,
    b: &mut Block,
    out: &mut BlockOut<'_>,
    l: usize,
    t: f64,
    end: &[f64; N_KINDS],
    sample_steps: &[usize],
    next_sample: &mut [usize; LANES],
    dt: f64,
    sensor_period: Option<f64>,
) -> bool {
    if t >= b.phase_end[l] {
        advance_lane(k, b, l, t);
        b.soonest_phase_end = soonest(&b.phase_end);
    }
    for kind in 0..N_KINDS {
        b.peak[kind][l] = crate::trig::max(b.peak[kind][l], end[kind]);
    }
    if b.first_contact[l].is_nan() && b.rec.penetration[l] > 0.0 {
        b.first_contact[l] = t;
    }
    let mut detected = false;
    if let Some(period) = sensor_period {
        let k_sample = (t / period).round();
        if (k_sample * period - t).abs() <= 1e-12 * period.max(t) {
            detected = sense_lane(k, b, l, t, k_sample as u64);
        }
    }
    if out.ns > 0 {
        let s = next_sample[l];
        if s < sample_steps.len() && t >= sample_steps[s] as f64 * dt - 1e-15 {
            if l < b.live {
                write_sample_lane(k, b, out, l, s);
            }
            next_sample[l] = s + 1;
        }
    }
    detected
}

/// Lane `l`'s next event after `t`: a jump of the command's speed, the reaction, a phase end, a
/// sensor sample, an output sample, the end (s).
#[allow(clippy::too_many_arguments)]
#[inline]
fn next_event(
    k: &KernelSetup<'_>,
    b: &Block,
    l: usize,
    t: f64,
    t_end: f64,
    sample_steps: &[usize],
    next_sample: usize,
    dt: f64,
    sensor_period: Option<f64>,
) -> f64 {
    let mut e = t_end.min(b.next_jump(k, l, t));
    if b.react_at[l] > t {
        e = e.min(b.react_at[l]);
    }
    if b.phase_end[l] > t {
        e = e.min(b.phase_end[l]);
    }
    if let Some(period) = sensor_period {
        let next = ((t / period).floor() + 1.0) * period;
        e = e.min(if next - t <= 1e-12 * period.max(t) {
            next + period
        } else {
            next
        });
    }
    if next_sample < sample_steps.len() {
        e = e.min(sample_steps[next_sample] as f64 * dt);
    }
    e
}

/// The resultant contact force of lane `l` of a record (N).
#[inline(always)]
fn resultant(r: &Record, l: usize) -> f64 {
    r.fz[l]
        .mul_add(r.fz[l], r.fx[l].mul_add(r.fx[l], r.fy[l] * r.fy[l]))
        .sqrt()
}

/// Lanes of `to` from `from` where `take`.
#[inline(always)]
fn select_lanes(from: &Record, to: &mut Record, take: &[bool; LANES]) {
    let pick = |a: &crate::lanes::Lanes, b: &mut crate::lanes::Lanes| {
        for l in 0..LANES {
            b[l] = if take[l] { a[l] } else { b[l] };
        }
    };
    pick(&from.fx, &mut to.fx);
    pick(&from.fy, &mut to.fy);
    pick(&from.fz, &mut to.fz);
    pick(&from.mx, &mut to.mx);
    pick(&from.my, &mut to.my);
    pick(&from.mz, &mut to.mz);
    pick(&from.penetration, &mut to.penetration);
    pick(&from.normal_max, &mut to.normal_max);
    pick(&from.x, &mut to.x);
    pick(&from.y, &mut to.y);
    pick(&from.psi, &mut to.psi);
    pick(&from.depth, &mut to.depth);
    pick(&from.depth_cmd, &mut to.depth_cmd);
}
