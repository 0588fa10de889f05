//! The step check of the closed loop: whether `dt` resolves a case's fastest linearised mode,
//! bounded cheaply per case from eigenvalues shared by the batch.

use crate::model::Scara;
use crate::scenario::Scenario;

use super::InsertionSetup;

/// Contacts assumed engaged at once when checking that `dt` resolves the contact modes.
const CONTACTS_FOR_DT_CHECK: f64 = 4.0;

/// Cheap upper bounds, per case, of the closed loop's linearised rates, from eigenvalues shared
/// by all cases at `q0` (Weyl's inequality for sums of symmetric matrices): the oscillation
/// bound `sqrt(lambda_max(M^-1 K))` against `MAX_RATE_DT` and the decay bound
/// `lambda_max(M^-1 D)` against `MAX_DECAY_DT` (for a damped system every
/// `|lambda| <= max` of the two). K and D hold the servo (scaled per case), joint friction, four
/// corners of contact stiffness and damping, and the friction regularisation with a total normal
/// force of `force_scale`; the quill likewise. Integral action is not included.
#[derive(Debug, Clone, Copy)]
pub(super) struct RateBound {
    servo_k: f64,
    servo_d: f64,
    joint_friction_d: f64,
    tool_xy: f64,
    tool_yaw: f64,
    friction_velocity: f64,
    force_scale: f64,
    quill: [f64; 3],
}

impl RateBound {
    pub(super) fn at(robot: &Scara, setup: &InsertionSetup<'_>) -> Self {
        Self::of(robot, setup.q0, setup.friction_velocity, setup.force_scale)
    }

    /// The bounds at the pose `q0` with the friction regularisation speed `friction_velocity`
    /// (m/s) and the normal force `force_scale` (N); each case's contact stiffness and damping
    /// come from its row.
    pub(super) fn of(
        robot: &Scara,
        q0: [f64; 3],
        friction_velocity: f64,
        force_scale: f64,
    ) -> Self {
        use nalgebra::{Matrix3, SymmetricEigen};
        let c = robot.consts();
        let m = Matrix3::from_fn(|r, s| robot.mass_matrix(q0)[r][s]);
        // M is positive definite and well conditioned within the robot's parameter bounds;
        // should rounding defeat its factor, the bounds are infinite (every step refused as
        // `dt_too_coarse`), never a panic.
        let l_inv = m
            .cholesky()
            .and_then(|chol| chol.l().try_inverse())
            .unwrap_or_else(|| Matrix3::from_element(f64::INFINITY));
        let lmax = |x: Matrix3<f64>| {
            let s = l_inv * x * l_inv.transpose();
            SymmetricEigen::new((s + s.transpose()) * 0.5)
                .eigenvalues
                .max()
                .max(0.0)
        };
        let j = Matrix3::from_fn(|r, s| robot.jacobian_base(q0)[r][s]);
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
            friction_velocity,
            force_scale,
            quill: [p.quill_mass, p.quill_stiffness, p.quill_damping],
        }
    }

    pub(super) fn resolves(&self, s: &Scenario, dt: f64) -> bool {
        let (oscillation, decay) = self.rates(s, true);
        oscillation * dt <= crate::modes::MAX_RATE_DT && decay * dt <= crate::modes::MAX_DECAY_DT
    }

    /// The largest total normal force (N) at which `dt` resolves case `s` with four contacts
    /// engaged ([`Self::resolves`] with that `force_scale`): `+inf` without friction, `-inf`
    /// where `dt` does not resolve the case even without a normal force.
    pub(super) fn resolved_force(&self, s: &Scenario, dt: f64) -> f64 {
        let at_zero = Self {
            force_scale: 0.0,
            ..*self
        };
        if !at_zero.resolves(s, dt) {
            return f64::NEG_INFINITY;
        }
        if s.friction <= 0.0 {
            return f64::INFINITY;
        }
        // The decay bound is the larger of the arm's and the quill's, each affine in the
        // friction's viscous coefficient `mu N / eps`: the largest coefficient both allow.
        let n = CONTACTS_FOR_DT_CHECK;
        let lever2 = 0.5 * s.peg_width * s.peg_width;
        let tool = self.tool_xy + lever2 * self.tool_yaw;
        let decay_max = crate::modes::MAX_DECAY_DT / dt;
        let arm_base = s.servo_damping_scale * self.servo_d + self.joint_friction_d;
        let [mz, _, cz] = self.quill;
        let contact_d = n * s.contact_damping;
        let by_arm = if tool > 0.0 {
            (decay_max - arm_base) / tool - contact_d
        } else {
            f64::INFINITY
        };
        let by_quill = decay_max * mz - cz - contact_d;
        let coefficient = by_arm.min(by_quill).max(0.0);
        coefficient * self.friction_velocity / s.friction
    }

    /// Bounds on the largest oscillation and decay rates (1/s) of case `s`, with four contacts
    /// engaged or (`contact` false) with none.
    pub(super) fn rates(&self, s: &Scenario, contact: bool) -> (f64, f64) {
        let n = if contact { CONTACTS_FOR_DT_CHECK } else { 0.0 };
        // Corner lever arm about the peg axis: half the diagonal.
        let lever2 = 0.5 * s.peg_width * s.peg_width;
        let k_c = n * s.contact_stiffness;
        // Friction below the regularisation speed is viscous, `mu N / eps` with N the total
        // normal force, of the order of `force_scale`.
        let friction = if contact {
            s.friction * self.force_scale / self.friction_velocity
        } else {
            0.0
        };
        let d_c = n * s.contact_damping + friction;
        let tool = self.tool_xy + lever2 * self.tool_yaw;
        let arm_k = s.servo_stiffness_scale * self.servo_k + k_c * tool;
        let arm_d = s.servo_damping_scale * self.servo_d + self.joint_friction_d + d_c * tool;
        let [mz, kz, cz] = self.quill;
        let oscillation = arm_k.sqrt().max(((kz + k_c) / mz).sqrt());
        let decay = arm_d.max((cz + d_c) / mz);
        (oscillation, decay)
    }
}
