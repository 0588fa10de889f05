//! The right-hand side of one block of lanes: the arm under a step wrench, and the same at
//! every lane's own time.

use crate::dynamics::{ServoTerms, acceleration, servo_torque};
use crate::lanes::{LANES, Lanes};
use crate::model::ArmConsts;
use crate::rk4::{BlockRhs, LaneRhs, Stage};
use crate::trig::sincos;

use super::block::{BlockCases, State};

/// A time-independent right-hand side at every lane's own time.
pub(super) struct Autonomous<R>(pub(super) R);

impl<R: BlockRhs<9>> LaneRhs<9> for Autonomous<R> {
    #[inline(always)]
    fn active(&self) -> usize {
        self.0.active()
    }

    #[inline(always)]
    fn eval_at(&mut self, _: usize, _: &Lanes, y: &State, dy: &mut State) {
        self.0.eval(Stage::First, y, dy);
    }
}

/// The arm under a step wrench: `M theta'' = J^T F - V + K`.
pub(super) struct StepWrench<'a, const HAND: bool, const EXTRAS: bool> {
    pub(super) c: &'a ArmConsts,
    /// The servo's terms (read only with `EXTRAS`; without, none).
    pub(super) terms: ServoTerms,
    pub(super) cases: &'a BlockCases,
}

impl<const HAND: bool, const EXTRAS: bool> BlockRhs<9> for StepWrench<'_, HAND, EXTRAS> {
    #[inline(always)]
    fn active(&self) -> usize {
        if self.terms.when::<EXTRAS>().integral {
            9
        } else {
            6
        }
    }

    #[inline(always)]
    fn eval(&mut self, _: Stage, y: &State, dy: &mut State) {
        let (c, cases) = (self.c, self.cases);
        let terms = self.terms.when::<EXTRAS>();
        for l in 0..LANES {
            let q = [y[0][l], y[1][l], y[2][l]];
            let w = [y[3][l], y[4][l], y[5][l]];
            let e = [y[6][l], y[7][l], y[8][l]];
            let q0 = [cases.q0[0][l], cases.q0[1][l], cases.q0[2][l]];
            let (fx, fy, tz) = (cases.wrench[0][l], cases.wrench[1][l], cases.wrench[2][l]);
            let (s2, c2) = sincos(q[1]);
            // tau = J^T F (eq 8), with J = J_H (hand frame) or J_0 (base frame).
            let (j11, j21, j12, j22) = if HAND {
                let (s4, c4) = sincos(q[2]);
                let s24 = s2.mul_add(c4, c2 * s4);
                let c24 = c2.mul_add(c4, -(s2 * s4));
                (
                    c.a1.mul_add(s24, c.a2 * s4),
                    c.a1.mul_add(c24, c.a2 * c4),
                    c.a2 * s4,
                    c.a2 * c4,
                )
            } else {
                let (s1, c1) = sincos(q[0]);
                let s12 = s1.mul_add(c2, c1 * s2);
                let c12 = c1.mul_add(c2, -(s1 * s2));
                (
                    -c.a1.mul_add(s1, c.a2 * s12),
                    c.a1.mul_add(c1, c.a2 * c12),
                    -c.a2 * s12,
                    c.a2 * c12,
                )
            };
            let servo = servo_torque(c, terms, c.kp, c.kd, q, w, e, q0);
            let tau = [
                j11.mul_add(fx, j21.mul_add(fy, tz)) + servo[0],
                j12.mul_add(fx, j22.mul_add(fy, tz)) + servo[1],
                tz + servo[2],
            ];
            let a = acceleration(c, s2, c2, w, tau);
            for j in 0..3 {
                dy[j][l] = w[j];
                dy[3 + j][l] = a[j];
                if terms.integral {
                    dy[6 + j][l] = q0[j] - q[j];
                }
            }
        }
    }
}
