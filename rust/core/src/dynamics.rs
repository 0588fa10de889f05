//! Closed-form planar dynamics (docs/method.md, "The arm", the paper's eq 9 corrected):
//! `M(theta) theta'' = tau - V(theta, w) + K`, with the servo
//! `K = Kp (theta0 - theta) + Kd (w0 - w) + Ki integral(theta0 - theta)` and optional joint
//! friction.
//!
//! `M = T^T diag(Mp, I4) T` with `T` the map from joint rates to absolute link rates
//! `(w1, w1 + w2, w1 + w2 + w4)` and `Mp = [[A1, beta c2], [beta c2, A2]]`: that factorisation
//! gives the closed-form solve of [`solve_mass`] (one 2x2 block and two triangular sweeps) which
//! the batched kernels use instead of a general 3x3 solve.

use crate::kinematics::Mat3;
use crate::model::{ArmConsts, Scara};
use crate::trig::sincos;

/// Solves `M(theta2) a = rhs` in closed form, given `cos theta2`.
#[inline(always)]
#[must_use]
pub fn solve_mass(c: &ArmConsts, c2: f64, rhs: [f64; 3]) -> [f64; 3] {
    // T^T y = rhs.
    let y1 = rhs[0] - rhs[1];
    let y2 = rhs[1] - rhs[2];
    let y3 = rhs[2];
    // Mp v = (y1, y2), v3 = y3 / I4.
    let off = c.beta * c2;
    let det = c.big_a1.mul_add(c.big_a2, -(off * off));
    let inv_det = 1.0 / det;
    let v1 = c.big_a2.mul_add(y1, -(off * y2)) * inv_det;
    let v2 = c.big_a1.mul_add(y2, -(off * y1)) * inv_det;
    let v3 = y3 * c.inv_i4;
    // a = T^-1 v.
    [v1, v2 - v1, v3 - v2]
}

/// Velocity-dependent torques `V = [-beta s2 (2 w1 w2 + w2^2), beta s2 w1^2, 0]` (N m).
#[inline(always)]
#[must_use]
pub fn bias(c: &ArmConsts, s2: f64, w: [f64; 3]) -> [f64; 3] {
    let h = c.beta * s2;
    [-h * w[1] * (2.0 * w[0] + w[1]), h * w[0] * w[0], 0.0]
}

/// The servo's optional terms a kernel evaluates: the integral action (`Ki`, with its three
/// integral states) and the Coulomb friction.
///
/// The batched kernels are compiled twice ([`ServoTerms::when`]): without either term, the
/// library robots' case, where they fold away at compile time; and with the terms read at run
/// time, for a robot with either. A term that is off costs nothing in either and its operations
/// are not done, so both give the same bits.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ServoTerms {
    /// The integral action and its states (some `Ki > 0`).
    pub integral: bool,
    /// The Coulomb friction (some `fc > 0`).
    pub coulomb: bool,
}

impl ServoTerms {
    /// Neither term.
    pub const NONE: Self = Self {
        integral: false,
        coulomb: false,
    };

    /// The terms the arm `c` has.
    #[must_use]
    pub fn of(c: &ArmConsts) -> Self {
        Self {
            integral: c.ki.iter().any(|&k| k > 0.0),
            coulomb: c.fc.iter().any(|&f| f > 0.0),
        }
    }

    /// Whether either term is on.
    #[must_use]
    pub fn any(self) -> bool {
        self.integral || self.coulomb
    }

    /// The terms of a kernel compiled with `EXTRAS`: [`ServoTerms::NONE`] (a constant) without,
    /// `self` with.
    #[inline(always)]
    #[must_use]
    pub fn when<const EXTRAS: bool>(self) -> Self {
        if EXTRAS { self } else { Self::NONE }
    }
}

/// Servo and friction torques on the joints (N m) for servo gains `kp`, `kd` (the model's, or
/// scaled per case), with `e` the integral of `theta0 - theta` (read only with
/// `terms.integral`). The servo's velocity setpoint is zero: it holds `q0`.
#[inline(always)]
#[must_use]
pub fn servo_torque(
    c: &ArmConsts,
    terms: ServoTerms,
    kp: [f64; 3],
    kd: [f64; 3],
    q: [f64; 3],
    w: [f64; 3],
    e: [f64; 3],
    q0: [f64; 3],
) -> [f64; 3] {
    let mut tau = [0.0; 3];
    for j in 0..3 {
        let mut servo = kp[j].mul_add(q0[j] - q[j], -(kd[j] + c.fv[j]) * w[j]);
        if terms.integral {
            servo = c.ki[j].mul_add(e[j], servo);
        }
        if terms.coulomb {
            servo -= c.fc[j] * w[j] / w[j].mul_add(w[j], c.eps * c.eps).sqrt();
        }
        tau[j] = servo;
    }
    tau
}

/// Joint accelerations `M^-1 (tau - V)`, given the trig of theta2 and the torques `tau` from
/// every source but `V`.
#[inline(always)]
#[must_use]
pub fn acceleration(c: &ArmConsts, s2: f64, c2: f64, w: [f64; 3], tau: [f64; 3]) -> [f64; 3] {
    let v = bias(c, s2, w);
    solve_mass(c, c2, [tau[0] - v[0], tau[1] - v[1], tau[2] - v[2]])
}

impl Scara {
    /// The mass matrix `M(q)` (kg m^2), symmetric positive definite.
    #[must_use]
    pub fn mass_matrix(&self, q: [f64; 3]) -> Mat3 {
        let c = self.consts();
        let (_, c2) = sincos(q[1]);
        let (a1, a2, b, i4) = (c.big_a1, c.big_a2, c.beta * c2, c.i4);
        [
            [a1 + a2 + 2.0 * b + i4, a2 + b + i4, i4],
            [a2 + b + i4, a2 + i4, i4],
            [i4, i4, i4],
        ]
    }

    /// The velocity-dependent torques `V(q, w)` (N m).
    #[must_use]
    pub fn bias_torques(&self, q: [f64; 3], w: [f64; 3]) -> [f64; 3] {
        let (s2, _) = sincos(q[1]);
        bias(self.consts(), s2, w)
    }

    /// A Coriolis matrix `C(q, w)` with `C w = V` and `M' - 2C` skew-symmetric (Christoffel
    /// symbols of `M`).
    #[must_use]
    pub fn coriolis_matrix(&self, q: [f64; 3], w: [f64; 3]) -> Mat3 {
        let (s2, _) = sincos(q[1]);
        let h = -self.consts().beta * s2;
        [
            [h * w[1], h * (w[0] + w[1]), 0.0],
            [-h * w[0], 0.0, 0.0],
            [0.0, 0.0, 0.0],
        ]
    }

    /// Joint accelerations under the servo holding `q0`, integral state `e`, and external joint
    /// torques `tau_ext` (rad/s^2).
    #[must_use]
    pub fn joint_acceleration(
        &self,
        q: [f64; 3],
        w: [f64; 3],
        e: [f64; 3],
        q0: [f64; 3],
        tau_ext: [f64; 3],
    ) -> [f64; 3] {
        let c = self.consts();
        let (s2, c2) = sincos(q[1]);
        let all = ServoTerms {
            integral: true,
            coulomb: true,
        };
        let k = servo_torque(c, all, c.kp, c.kd, q, w, e, q0);
        acceleration(
            c,
            s2,
            c2,
            w,
            [k[0] + tau_ext[0], k[1] + tau_ext[1], k[2] + tau_ext[2]],
        )
    }
}

#[cfg(test)]
mod tests {
    use crate::model::fixtures;

    #[test]
    fn closed_form_solve_inverts_the_mass_matrix() {
        let robot = fixtures::robot();
        for &q2 in &[-2.0, -0.3, 0.0, 0.4, 1.5, 2.5] {
            let q = [0.3, q2, -0.7];
            let m = robot.mass_matrix(q);
            let rhs = [1.3, -0.4, 0.25];
            let (_, c2) = crate::trig::sincos(q2);
            let a = super::solve_mass(robot.consts(), c2, rhs);
            for r in 0..3 {
                let back: f64 = (0..3).map(|k| m[r][k] * a[k]).sum();
                assert!(
                    (back - rhs[r]).abs() < 1e-12,
                    "row {r} at q2 = {q2}: {back}"
                );
            }
        }
    }
}
