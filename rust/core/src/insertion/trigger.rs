//! The wrist sensor's samples and the reaction to a detected touch.

use crate::lanes::LANES;

use super::block::Block;
use super::block::KernelSetup;
use super::block::soonest;

/// Reads the sensor at `t`, its sample `sample`, for every lane that waits for a touch (its
/// command has a reaction, none detected yet, `t` inside the armed window, the lane running),
/// from the contact force the step's first stage recorded at `t`. On a detection the reaction is
/// scheduled when the controller reacts ([`WristSensor::reaction_time`](crate::sensor::WristSensor::reaction_time)), anchored at the profile's commanded depth then, and the lane's
/// phase schedule follows it.
#[cold]
#[inline(never)]
pub(super) fn sense(k: &KernelSetup<'_>, b: &mut Block, t: f64, sample: u64) {
    let Some((sensor, _)) = k.sensor else {
        return;
    };
    let mut detected = false;
    for l in 0..LANES {
        detected |= sense_lane(k, b, l, t, sample);
    }
    let _ = sensor;
    if detected {
        b.soonest_phase_end = soonest(&b.phase_end);
    }
}

/// [`sense`] for lane `l` alone; true on a detection (the caller updates the soonest phase end).
#[inline]
pub(super) fn sense_lane(
    k: &KernelSetup<'_>,
    b: &mut Block,
    l: usize,
    t: f64,
    sample: u64,
) -> bool {
    let Some((sensor, _)) = k.sensor else {
        return false;
    };
    let c = &k.commands[b.command[l]];
    let Some(r) = c.reaction() else {
        return false;
    };
    let waiting = b.detect_time[l].is_nan() && !b.parked[l];
    if !(waiting && t >= r.arm_from && t <= r.arm_until) {
        return false;
    }
    let force = [b.rec.fx[l], b.rec.fy[l], b.rec.fz[l]];
    if !sensor.triggers(force, b.key[l], sample) {
        return false;
    }
    b.detect_time[l] = t;
    b.react(c, l, sensor.reaction_time(t, b.key[l]));
    b.end_at[l] = b.reacted_end_of(k.reacted_end, l);
    b.phase_end[l] = b.phase_end_of(k.commands, l);
    true
}
