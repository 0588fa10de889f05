//! The closed loop's right-hand side for one block: kinematics, the corner-side contact pairs,
//! the arm's and the quill's dynamics, all with the lane loop innermost. Both drivers evaluate
//! it: the fixed-step RK4 loop ([`super::kernel`]) and the error-controlled one
//! ([`super::adaptive`]); it depends on neither.

use crate::contact::{
    ContactLaw, ContactWrench, CornerFrame, PegState, blended_candidate, corner_candidates,
    corner_force, least_candidate, to_side,
};
use crate::dynamics::{ServoTerms, acceleration, servo_torque};
use crate::lanes::{LANES, Lanes};
use crate::model::ArmConsts;
use crate::rk4::{BlockRhs, Stage};
use crate::trig::sincos;

use super::block::{Block, DEPTH, DEPTH_RATE, INTEGRAL0, KernelSetup, Record, State};
use super::soa::{ContactLanes, FrameLanes, GeometryLanes, PegLanes, WrenchLanes};

/// The closed loop's right-hand side for one block.
pub(super) struct Closed<'a, 'k, const EXTRAS: bool> {
    pub(super) k: &'a KernelSetup<'k>,
    /// The servo's terms (read only with `EXTRAS`; without, none).
    pub(super) terms: ServoTerms,
    pub(super) b: &'a mut Block,
    /// Where the evaluation's contact wrench and pose go (the error-controlled path records
    /// every evaluation; None: the fixed step records its first stage into the block's record).
    pub(super) keep: Option<&'a mut Record>,
}

impl<const EXTRAS: bool> BlockRhs<11> for Closed<'_, '_, EXTRAS> {
    #[inline(always)]
    fn active(&self) -> usize {
        if self.terms.when::<EXTRAS>().integral {
            11
        } else {
            8
        }
    }

    #[inline(always)]
    fn eval(&mut self, stage: Stage, y: &State, dy: &mut State) {
        let (k, b) = (self.k, &mut *self.b);
        let c = &k.c;
        let terms = self.terms.when::<EXTRAS>();
        let inv_mz = 1.0 / k.quill[0];
        // The fixed step's commands are by stage; the error-controlled path sets the first
        // before each evaluation, at that lane's own time.
        let si = match stage {
            _ if self.keep.is_some() => 0,
            Stage::First => 0,
            Stage::Middle => 1,
            Stage::Last => 2,
        };
        let kin = kinematics(c, b, y);
        let wrench = contact(k, b, &kin.peg);
        for l in 0..LANES {
            let cw = wrench.get(l);
            let a = arm_lane(c, terms, b, y, &kin, &cw, l);
            for j in 0..3 {
                dy[j][l] = y[3 + j][l];
                dy[3 + j][l] = a[j];
                if terms.integral {
                    dy[INTEGRAL0 + j][l] = b.q0[j][l] - y[j][l];
                }
            }
            dy[DEPTH][l] = y[DEPTH_RATE][l];
            let cmd = (b.cmd_z[si][l], b.cmd_v[si][l]);
            dy[DEPTH_RATE][l] = quill_lane(k.quill, inv_mz, cmd, y, cw.fz, l);
        }
        let keep = self.keep.as_deref_mut();
        if keep.is_some() || stage == Stage::First {
            store_record(
                keep.unwrap_or(&mut b.rec),
                &wrench,
                &kin.peg,
                y,
                &b.cmd_z[0],
            );
        }
    }
}

/// Pass 1's results per lane: the peg's pose and velocity in the hole frame, the rows x, y of
/// `J_0` in the base frame (m/rad) and the elbow's `sin theta2`, `cos theta2`.
#[derive(Default)]
pub(super) struct Kinematics {
    pub(super) peg: PegLanes,
    pub(super) j11: Lanes,
    pub(super) j12: Lanes,
    pub(super) j21: Lanes,
    pub(super) j22: Lanes,
    pub(super) s2: Lanes,
    pub(super) c2: Lanes,
}

/// Pass 1, per lane: kinematics, the peg's pose in the hole frame.
#[inline(always)]
pub(super) fn kinematics(c: &ArmConsts, b: &Block, y: &State) -> Kinematics {
    let mut o = Kinematics::default();
    for l in 0..LANES {
        let w = [y[3][l], y[4][l], y[5][l]];
        let (sn1, cs1) = sincos(y[0][l]);
        let (sn2, cs2) = sincos(y[1][l]);
        let s12 = sn1.mul_add(cs2, cs1 * sn2);
        let c12 = cs1.mul_add(cs2, -(sn1 * sn2));
        // Tool point and J_0 (rows x, y in the base frame).
        let px = c.a1.mul_add(cs1, c.a2 * c12);
        let py = c.a1.mul_add(sn1, c.a2 * s12);
        (o.j11[l], o.j12[l], o.j21[l], o.j22[l], o.s2[l], o.c2[l]) =
            (-py, -c.a2 * s12, px, c.a2 * c12, sn2, cs2);
        let vbx = o.j11[l].mul_add(w[0], o.j12[l] * w[1]);
        let vby = o.j21[l].mul_add(w[0], o.j22[l] * w[1]);
        let (ch, sh) = (b.hole_cos[l], b.hole_sin[l]);
        let (dxb, dyb) = (px - b.hole_x[l], py - b.hole_y[l]);
        o.peg.set(
            l,
            &PegState {
                x: ch.mul_add(dxb, sh * dyb),
                y: ch.mul_add(dyb, -(sh * dxb)),
                psi: (y[0][l] + y[1][l] + y[2][l]) - b.hole_phi[l],
                // Below the real top face, `dz` above the command's zero.
                depth: y[DEPTH][l] + b.dz[l],
                vx: ch.mul_add(vbx, sh * vby),
                vy: ch.mul_add(vby, -(sh * vbx)),
                wpsi: w[0] + w[1] + w[2],
                vdepth: y[DEPTH_RATE][l],
            },
        );
    }
    o
}

/// Pass 2: contact, structure of arrays with the lane loop innermost, so that it vectorises.
/// The top-face overlap is the depth, so with every tip above the top face nothing touches and
/// the whole pass is skipped (see [`pair`] on why skipping is exact).
#[inline(always)]
pub(super) fn contact(k: &KernelSetup<'_>, b: &Block, peg: &PegLanes) -> WrenchLanes {
    let mut wrench = WrenchLanes::default();
    if peg.depth.iter().fold(false, |a, &d| a | (d > 0.0)) {
        let frames = frames(b, peg);
        let laws = (&b.contact_k, &b.contact_c, k.friction_velocity);
        pair::<0, 0>(&b.geo, laws, peg, &frames, &mut wrench);
        pair::<0, 1>(&b.geo, laws, peg, &frames, &mut wrench);
        pair::<1, 0>(&b.geo, laws, peg, &frames, &mut wrench);
        pair::<1, 1>(&b.geo, laws, peg, &frames, &mut wrench);
        pair::<2, 0>(&b.geo, laws, peg, &frames, &mut wrench);
        pair::<2, 1>(&b.geo, laws, peg, &frames, &mut wrench);
        pair::<3, 0>(&b.geo, laws, peg, &frames, &mut wrench);
        pair::<3, 1>(&b.geo, laws, peg, &frames, &mut wrench);
    }
    wrench
}

/// The corners' frames of every lane (the trig of the yaw).
#[inline(always)]
pub(super) fn frames(b: &Block, peg: &PegLanes) -> FrameLanes {
    let mut frames = FrameLanes::default();
    for l in 0..LANES {
        frames.set(l, &CornerFrame::new(&b.geo.get(l), peg.psi[l]));
    }
    frames
}

/// Pass 3, lane `l`: the arm's joint accelerations (rad/s^2) under the servo and the contact
/// wrench `cw` (hole axes), `tau = J_0^T (F, tau_z)` (eq 8).
#[inline(always)]
pub(super) fn arm_lane(
    c: &ArmConsts,
    terms: ServoTerms,
    b: &Block,
    y: &State,
    kin: &Kinematics,
    cw: &ContactWrench,
    l: usize,
) -> [f64; 3] {
    let q = [y[0][l], y[1][l], y[2][l]];
    let w = [y[3][l], y[4][l], y[5][l]];
    let e = [y[INTEGRAL0][l], y[INTEGRAL0 + 1][l], y[INTEGRAL0 + 2][l]];
    // Back to the base frame.
    let (ch, sh) = (b.hole_cos[l], b.hole_sin[l]);
    let fbx = ch.mul_add(cw.fx, -(sh * cw.fy));
    let fby = sh.mul_add(cw.fx, ch * cw.fy);
    let servo = servo_torque(
        c,
        terms,
        [b.kp[0][l], b.kp[1][l], b.kp[2][l]],
        [b.kd[0][l], b.kd[1][l], b.kd[2][l]],
        q,
        w,
        e,
        [b.q0[0][l], b.q0[1][l], b.q0[2][l]],
    );
    let tau = [
        kin.j11[l].mul_add(fbx, kin.j21[l].mul_add(fby, cw.mz)) + servo[0],
        kin.j12[l].mul_add(fbx, kin.j22[l].mul_add(fby, cw.mz)) + servo[1],
        cw.mz + servo[2],
    ];
    acceleration(c, kin.s2[l], kin.c2[l], w, tau)
}

/// Pass 3, lane `l`: the quill's acceleration (m/s^2, depth down) under its servo (mass,
/// stiffness, damping `quill`, `inv_mz = 1 / mass`) following the commanded depth and speed
/// `(zc, vc)` (m, m/s), and the contact's upward force `fz` (N), which pushes it back.
#[inline(always)]
pub(super) fn quill_lane(
    [_, kz, cz]: [f64; 3],
    inv_mz: f64,
    (zc, vc): (f64, f64),
    y: &State,
    fz: f64,
    l: usize,
) -> f64 {
    let (depth, vdepth) = (y[DEPTH][l], y[DEPTH_RATE][l]);
    (kz.mul_add(zc - depth, cz * (vc - vdepth)) - fz) * inv_mz
}

/// What the evaluation saw, into the record: the contact wrench, the peg's pose, the depth and
/// the first stage's commanded depth `depth_cmd`.
#[inline(always)]
pub(super) fn store_record(
    r: &mut Record,
    wrench: &WrenchLanes,
    peg: &PegLanes,
    y: &State,
    depth_cmd: &Lanes,
) {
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
        r.depth[l] = y[DEPTH][l];
        r.depth_cmd[l] = depth_cmd[l];
    }
}

/// Adds the wrench of corner `CORNER` against side `SIDE` for every lane (constants, so that the
/// loop over lanes is innermost and straight-line).
#[inline(always)]
fn pair<const SIDE: usize, const CORNER: usize>(
    geo: &GeometryLanes,
    laws: (&Lanes, &Lanes, f64),
    peg: &PegLanes,
    frames: &FrameLanes,
    wrench: &mut WrenchLanes,
) {
    if let Some(k) = pair_contact::<SIDE, CORNER>(geo, peg, frames) {
        pair_force::<SIDE, CORNER>(geo, laws, peg, frames, &k, wrench);
    }
}

/// The contact of corner `CORNER` with side `SIDE` in every lane, or None when it touches in no
/// lane.
///
/// The geometry first, for every lane; then, only if some lane touches, the forces. An
/// inactive contribution is a zero in every component, and adding a zero to a sum that
/// started at +0 changes no bit: skipping the pair is invisible in the results.
#[inline(always)]
pub(super) fn pair_contact<const SIDE: usize, const CORNER: usize>(
    geo: &GeometryLanes,
    peg: &PegLanes,
    frames: &FrameLanes,
) -> Option<ContactLanes> {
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
        return None;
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
        return None;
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
    Some(k)
}

/// Adds the wrench of the contact `k` of corner `CORNER` with side `SIDE` (from
/// [`pair_contact`]) for every lane: the normal force, the regularised friction, the moments.
#[inline(always)]
pub(super) fn pair_force<const SIDE: usize, const CORNER: usize>(
    geo: &GeometryLanes,
    (stiffness, damping, friction_velocity): (&Lanes, &Lanes, f64),
    peg: &PegLanes,
    frames: &FrameLanes,
    k: &ContactLanes,
    wrench: &mut WrenchLanes,
) {
    for l in 0..LANES {
        let corner = (frames.m[CORNER][l], frames.t[CORNER][l]);
        let law = ContactLaw {
            stiffness: stiffness[l],
            damping: damping[l],
            friction_velocity,
        };
        let part = corner_force::<SIDE>(&geo.get(l), &law, &peg.get(l), corner, &k.get(l));
        wrench.add(l, &part);
    }
}
