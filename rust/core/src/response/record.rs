//! The samples written out: the tool's deflection from its pose at the setpoint, and the
//! joints.

use crate::lanes::{LANES, Lanes};
use crate::model::ArmConsts;
use crate::status::Status;
use crate::trig::sincos;

use super::block::{BlockCases, BlockOut, State};

/// Tool pose at the setpoint, per lane: position, and the hand frame's orientation.
pub(super) struct Origin {
    x: Lanes,
    y: Lanes,
    phi: Lanes,
    cos_phi: Lanes,
    sin_phi: Lanes,
}

impl Origin {
    #[inline(always)]
    pub(super) fn at(c: &ArmConsts, q0: &[Lanes; 3]) -> Self {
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
pub(super) fn write_sample(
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
pub(super) fn write_lane_sample(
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
