//! What a run records: the per-phase force peaks and the first contact every step, the sampled
//! outputs, and the per-case summaries at the end.

use crate::lanes::LANES;
use crate::status::Status;
use crate::trig::sincos;

use super::N_KINDS;
use super::block::{Block, BlockOut, DEPTH, KernelSetup, Record, State, soonest};

/// Updates the per-phase peaks and the first-contact time from the record at time `t`.
///
/// The magnitudes are kept squared and their square roots taken when a phase's peak is stored:
/// the square root is correctly rounded and monotone, so `sqrt(max(a, b)) == max(sqrt(a),
/// sqrt(b))` bit for bit, and the per-step work is three square roots lighter.
#[inline(always)]
pub(super) fn record_step(k: &KernelSetup<'_>, b: &mut Block, t: f64) {
    if t >= b.soonest_phase_end {
        advance_phases(k, b, t);
    }
    let d = k.sensor_height;
    let r = &b.rec;
    for l in 0..LANES {
        let values = kind_values(d, r, l);
        for (kind, v) in values.into_iter().enumerate() {
            b.peak[kind][l] = crate::trig::max(b.peak[kind][l], v);
        }
        let first = b.first_contact[l].is_nan() & (r.penetration[l] > 0.0);
        b.first_contact[l] = if first { t } else { b.first_contact[l] };
    }
}

/// The [`PEAK_KINDS`](super::PEAK_KINDS) of lane `l` of a record, as the peaks keep them
/// (squared for [`SQUARED_KINDS`]); `d` is the sensor's height above the tip.
#[inline(always)]
pub(super) fn kind_values(d: f64, r: &Record, l: usize) -> [f64; N_KINDS] {
    let (fx, fy, fz) = (r.fx[l], r.fy[l], r.fz[l]);
    let lateral2 = fx.mul_add(fx, fy * fy);
    let msx = d.mul_add(fy, r.mx[l]);
    let msy = (-d).mul_add(fx, r.my[l]);
    [
        fz.mul_add(fz, lateral2),
        fz.abs(),
        lateral2,
        r.normal_max[l],
        r.mz[l].abs(),
        msx.mul_add(msx, msy.mul_add(msy, r.mz[l] * r.mz[l])),
    ]
}

/// The [`PEAK_KINDS`](super::PEAK_KINDS) kept squared by [`record_step`].
pub(super) const SQUARED_KINDS: [bool; N_KINDS] = [true, false, true, false, false, true];

/// An abort level of kind `kind` as [`record_step`] keeps that kind's peaks.
pub(super) fn abort_level(kind: usize, level: f64) -> (usize, f64) {
    (
        kind,
        if SQUARED_KINDS[kind] {
            level * level
        } else {
            level
        },
    )
}

/// The peaks of one lane as reported: the square roots of the kinds kept squared.
#[inline]
fn reported_peaks(b: &Block, l: usize) -> [f64; N_KINDS] {
    std::array::from_fn(|kind| {
        let v = b.peak[kind][l];
        if SQUARED_KINDS[kind] { v.sqrt() } else { v }
    })
}

/// Moves lanes whose phase has ended at `t` to their next phase, storing the finished peaks. A
/// lane whose reaction has come moves on to the first post-touch phase (or stays in the one it
/// is in, if that is later).
#[cold]
#[inline(never)]
fn advance_phases(k: &KernelSetup<'_>, b: &mut Block, t: f64) {
    for l in 0..LANES {
        advance_lane(k, b, l, t);
    }
    b.soonest_phase_end = soonest(&b.phase_end);
}

/// Moves lane `l` on past the phases that have ended at `t` (see [`advance_phases`]).
#[inline]
pub(super) fn advance_lane(k: &KernelSetup<'_>, b: &mut Block, l: usize, t: f64) {
    {
        while t >= b.phase_end[l] {
            b.phase_done.push((l, b.phase[l], reported_peaks(b, l)));
            for kind in 0..N_KINDS {
                b.peak[kind][l] = 0.0;
            }
            let next = b.phase[l] + 1;
            b.phase[l] = if t >= b.react_at[l] {
                next.max(k.commands[b.command[l]].first_after_phase())
            } else {
                next
            };
            b.phase_end[l] = b.phase_end_of(k.commands, l);
        }
    }
}

/// Stores the outputs of every live lane at sample index `s` (NaN for a case not ok).
#[inline(always)]
pub(super) fn write_sample(k: &KernelSetup<'_>, b: &Block, out: &mut BlockOut<'_>, s: usize) {
    for l in 0..b.live {
        write_sample_lane(k, b, out, l, s);
    }
}

/// Stores lane `l`'s outputs, from the block's record, at sample index `s` (NaN if not ok).
#[inline(always)]
pub(super) fn write_sample_lane(
    k: &KernelSetup<'_>,
    b: &Block,
    out: &mut BlockOut<'_>,
    l: usize,
    s: usize,
) {
    let r = &b.rec;
    let d = k.sensor_height;
    // A lane that ended (see `end_lanes`) has no samples after its end.
    let ok = b.status[l] == Status::Ok as u8 && !b.ended[l];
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

/// Fills samples `from..` of every live lane with NaN: the block stopped early, every case in it
/// having failed or been aborted.
#[cold]
pub(super) fn fill_stopped(b: &Block, out: &mut BlockOut<'_>, from: usize) {
    for l in 0..b.live {
        for s in from..out.ns {
            fill_lane_sample(out, l, s);
        }
    }
}

/// Fills lane `l`'s sample `s` with NaN: a case that did not reach it.
pub(super) fn fill_lane_sample(out: &mut BlockOut<'_>, l: usize, s: usize) {
    let i3 = (l * out.ns + s) * 3;
    let i1 = l * out.ns + s;
    for a in [
        &mut out.force_hand,
        &mut out.moment_hand,
        &mut out.sensor_moment,
        &mut out.pose_hole,
    ] {
        a[i3..i3 + 3].fill(f64::NAN);
    }
    out.depth[i1] = f64::NAN;
    out.depth_cmd[i1] = f64::NAN;
    out.penetration[i1] = f64::NAN;
}

/// Per-case summaries at the end of the run.
pub(super) fn finish(b: &mut Block, out: &mut BlockOut<'_>, y: &State) {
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
        // A case stopped at the abort level keeps the peaks it reached.
        if !ok && b.status[l] != Status::OverLimit as u8 {
            out.peaks[l * p * N_KINDS..][..p * N_KINDS].fill(f64::NAN);
        }
        let depth = if b.ended[l] {
            b.ended_depth[l]
        } else {
            y[DEPTH][l]
        };
        out.final_depth[l] = if ok { depth } else { f64::NAN };
        out.first_contact[l] = if ok { b.first_contact[l] } else { f64::NAN };
        out.detect_time[l] = if ok { b.detect_time[l] } else { f64::NAN };
        out.steps[l] = b.steps[l];
        out.rejected[l] = b.rejected[l];
        out.status[l] = b.status[l];
    }
}
