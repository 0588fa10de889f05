//! The planar SCARA with joint-servo compliance and a position-servoed quill
//! (docs/method.md, "The arm"): parameters, validation, and the constants derived from them.
//!
//! Joints theta1 (shoulder), theta2 (elbow) and theta4 (wrist roll) turn about vertical axes, so
//! gravity does no work in the plane; the quill (joint 3) is a separate vertical axis. Angles are
//! in rad, positive counter-clockwise seen from above (base frame z up).

use crate::error::{Result, check};

/// Every parameter of a [`Scara`], SI units. Plain data: build a [`Scara`] with
/// [`Scara::try_new`] to validate it.
#[derive(Debug, Clone, PartialEq)]
pub struct ScaraParams {
    /// `(a1, a2)`: shoulder-to-elbow and elbow-to-wrist-axis lengths (m), each > 0.
    pub link_lengths: [f64; 2],
    /// `(m1, m2, m4)`: link 1, link 2, and the quill + gripper + peg on the wrist axis (kg), > 0.
    pub masses: [f64; 3],
    /// `(r1, r2)`: distance of the link-1 COM from joint 1 and of the link-2 COM from joint 2
    /// (m), >= 0.
    pub com_distances: [f64; 2],
    /// `(I1, I2, I4)`: link inertias about their COMs (direct-drive rotor folded into I1) and
    /// the spin inertia of the wrist body with the reflected joint-4 rotor (kg m^2), > 0.
    pub inertias: [f64; 3],
    /// Servo position gains Kp per joint (theta1, theta2, theta4) (N m/rad), > 0.
    pub servo_stiffness: [f64; 3],
    /// Servo velocity gains Kd per joint (N m s/rad), >= 0.
    pub servo_damping: [f64; 3],
    /// Servo integral gains Ki per joint (N m/(rad s)), >= 0; 0 disables the term.
    pub servo_integral: [f64; 3],
    /// Coulomb joint friction per joint (N m), >= 0, regularised as
    /// `-f_c w / sqrt(w^2 + friction_velocity^2)`.
    pub coulomb_friction: [f64; 3],
    /// Viscous joint friction per joint (N m s/rad), >= 0.
    pub viscous_friction: [f64; 3],
    /// Regularisation rate of the Coulomb friction (rad/s), > 0.
    pub friction_velocity: f64,
    /// `[lower, upper]` per joint (rad), lower < upper.
    pub joint_limits: [[f64; 2]; 3],
    /// Moving mass of the quill axis (kg), > 0.
    pub quill_mass: f64,
    /// Quill position-servo stiffness (N/m), > 0.
    pub quill_stiffness: f64,
    /// Quill servo damping (N s/m), >= 0.
    pub quill_damping: f64,
    /// The quill speed that "100 %" means (m/s), > 0.
    pub quill_full_speed: f64,
    /// The quill acceleration used for trapezoidal moves (m/s^2), > 0.
    pub quill_acceleration: f64,
}

/// An immutable, validated SCARA model with the constants its dynamics need.
#[derive(Debug, Clone, PartialEq)]
pub struct Scara {
    params: ScaraParams,
    consts: ArmConsts,
}

/// Constants of the planar dynamics, derived once from [`ScaraParams`] (docs/method.md, "The arm"):
/// `A1 = I1 + m1 r1^2 + (m2 + m4) a1^2`, `A2 = I2 + m2 r2^2 + m4 a2^2`,
/// `beta = a1 (m2 r2 + m4 a2)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ArmConsts {
    /// Link length a1 (m).
    pub a1: f64,
    /// Link length a2 (m).
    pub a2: f64,
    /// `A1` (kg m^2).
    pub big_a1: f64,
    /// `A2` (kg m^2).
    pub big_a2: f64,
    /// `beta` (kg m^2).
    pub beta: f64,
    /// Wrist spin inertia I4 (kg m^2).
    pub i4: f64,
    /// `1 / I4`.
    pub inv_i4: f64,
    /// Kp per joint.
    pub kp: [f64; 3],
    /// Kd per joint.
    pub kd: [f64; 3],
    /// Ki per joint.
    pub ki: [f64; 3],
    /// Coulomb friction per joint.
    pub fc: [f64; 3],
    /// Viscous friction per joint.
    pub fv: [f64; 3],
    /// Coulomb regularisation rate (rad/s).
    pub eps: f64,
}

const JOINTS: [&str; 3] = ["theta1", "theta2", "theta4"];

impl Scara {
    /// Validates `params`; the error names the first offending field, its value and the
    /// allowed range.
    pub fn try_new(params: ScaraParams) -> Result<Self> {
        validate(&params)?;
        let p = &params;
        let [a1, a2] = p.link_lengths;
        let [m1, m2, m4] = p.masses;
        let [r1, r2] = p.com_distances;
        let [i1, i2, i4] = p.inertias;
        let consts = ArmConsts {
            a1,
            a2,
            big_a1: i1 + m1 * r1 * r1 + (m2 + m4) * a1 * a1,
            big_a2: i2 + m2 * r2 * r2 + m4 * a2 * a2,
            beta: a1 * (m2 * r2 + m4 * a2),
            i4,
            inv_i4: 1.0 / i4,
            kp: p.servo_stiffness,
            kd: p.servo_damping,
            ki: p.servo_integral,
            fc: p.coulomb_friction,
            fv: p.viscous_friction,
            eps: p.friction_velocity,
        };
        Ok(Self { params, consts })
    }

    /// The parameters the model was built from.
    #[must_use]
    pub fn params(&self) -> &ScaraParams {
        &self.params
    }

    /// The derived constants of the planar dynamics.
    #[must_use]
    pub fn consts(&self) -> &ArmConsts {
        &self.consts
    }

    /// Checks that a pose is finite and inside the joint limits; `field` names it in the error
    /// (`format_args!("q0s[{i}]")`: formatted only if the check fails).
    pub fn check_pose(&self, field: std::fmt::Arguments<'_>, q: [f64; 3]) -> Result<()> {
        for (j, (&qj, [lo, hi])) in q.iter().zip(self.params.joint_limits).enumerate() {
            check::within(
                || format!("{field}[{j}] ({})", JOINTS[j]),
                qj,
                lo,
                hi,
                "rad",
            )?;
        }
        Ok(())
    }

    /// True when some joint has integral action.
    #[must_use]
    pub fn has_integral(&self) -> bool {
        self.consts.ki.iter().any(|&k| k > 0.0)
    }

    /// True when some joint has Coulomb friction.
    #[must_use]
    pub fn has_coulomb(&self) -> bool {
        self.consts.fc.iter().any(|&f| f > 0.0)
    }
}

/// The physical range of each robot parameter: `(name, lo, hi, unit)`, inclusive. Wide enough
/// for any arm a SCARA model describes (a desktop arm to a gantry), narrow enough that the
/// mass matrix, its factor and the modal analysis stay well conditioned in f64: a value outside
/// is an error naming it, never a panic or a silently wrong number (docs/method.md, "The arm").
pub const PARAMETER_BOUNDS: [(&str, f64, f64, &str); 15] = [
    ("link_lengths", 1e-3, 10.0, "m"),
    ("masses", 1e-3, 1e4, "kg"),
    ("com_distances", 0.0, 10.0, "m"),
    ("inertias", 1e-6, 1e4, "kg m^2"),
    ("servo_stiffness", 1e-3, 1e9, "N m/rad"),
    ("servo_damping", 0.0, 1e7, "N m s/rad"),
    ("servo_integral", 0.0, 1e11, "N m/(rad s)"),
    ("coulomb_friction", 0.0, 1e5, "N m"),
    ("viscous_friction", 0.0, 1e7, "N m s/rad"),
    ("friction_velocity", 1e-6, 10.0, "rad/s"),
    ("quill_mass", 1e-3, 1e3, "kg"),
    ("quill_stiffness", 1.0, 1e10, "N/m"),
    ("quill_damping", 0.0, 1e8, "N s/m"),
    ("quill_full_speed", 1e-4, 10.0, "m/s"),
    ("quill_acceleration", 1e-3, 1e4, "m/s^2"),
];

fn bounded(name: &str, field: &str, v: f64) -> Result<()> {
    let &(_, lo, hi, unit) = PARAMETER_BOUNDS.iter().find(|b| b.0 == name).unwrap_or(&(
        name,
        f64::NEG_INFINITY,
        f64::INFINITY,
        "",
    ));
    check::within(field, v, lo, hi, unit)
}

fn validate(p: &ScaraParams) -> Result<()> {
    let arrays: [(&str, &[f64]); 9] = [
        ("link_lengths", &p.link_lengths),
        ("masses", &p.masses),
        ("com_distances", &p.com_distances),
        ("inertias", &p.inertias),
        ("servo_stiffness", &p.servo_stiffness),
        ("servo_damping", &p.servo_damping),
        ("servo_integral", &p.servo_integral),
        ("coulomb_friction", &p.coulomb_friction),
        ("viscous_friction", &p.viscous_friction),
    ];
    for (name, values) in arrays {
        for (i, &v) in values.iter().enumerate() {
            bounded(name, &format!("{name}[{i}]"), v)?;
        }
    }
    for j in 0..3 {
        let [lo, hi] = p.joint_limits[j];
        check::finite(|| format!("joint_limits[{j}][0]"), lo, "rad")?;
        if !(hi.is_finite() && hi > lo) {
            return Err(crate::Error::parameter(
                format!("joint_limits[{j}][1]"),
                hi,
                format!("finite and > joint_limits[{j}][0] = {lo} (rad)"),
            ));
        }
    }
    for (name, v) in [
        ("friction_velocity", p.friction_velocity),
        ("quill_mass", p.quill_mass),
        ("quill_stiffness", p.quill_stiffness),
        ("quill_damping", p.quill_damping),
        ("quill_full_speed", p.quill_full_speed),
        ("quill_acceleration", p.quill_acceleration),
    ] {
        bounded(name, name, v)?;
    }
    Ok(())
}

#[cfg(test)]
#[path = "../tests/common/adept_one.rs"]
mod adept_one_toml;

#[cfg(test)]
pub(crate) mod fixtures {
    use super::{Scara, ScaraParams};

    /// The default robot's parameters: the package's embedded `adept_one.toml`, read at
    /// compile time (the one definition of the Adept One).
    pub fn params() -> ScaraParams {
        super::adept_one_toml::adept_params()
    }

    pub fn robot() -> Scara {
        Scara::try_new(params()).expect("fixture is valid")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rejects_each_bad_field_by_name() {
        type Breaker = Box<dyn Fn(&mut ScaraParams)>;
        let cases: Vec<(&str, Breaker)> = vec![
            ("link_lengths[0]", Box::new(|p| p.link_lengths[0] = 0.0)),
            ("masses[2]", Box::new(|p| p.masses[2] = -1.0)),
            (
                "com_distances[1]",
                Box::new(|p| p.com_distances[1] = f64::NAN),
            ),
            ("inertias[2]", Box::new(|p| p.inertias[2] = 0.0)),
            (
                "servo_stiffness[1]",
                Box::new(|p| p.servo_stiffness[1] = -5.0),
            ),
            (
                "servo_damping[0]",
                Box::new(|p| p.servo_damping[0] = f64::INFINITY),
            ),
            (
                "servo_integral[2]",
                Box::new(|p| p.servo_integral[2] = -1e-9),
            ),
            (
                "joint_limits[1][1]",
                Box::new(|p| p.joint_limits[1] = [0.5, 0.5]),
            ),
            ("quill_full_speed", Box::new(|p| p.quill_full_speed = 0.0)),
        ];
        for (field, breaker) in cases {
            let mut p = fixtures::params();
            breaker(&mut p);
            match Scara::try_new(p) {
                Err(crate::Error::Parameter { field: f, .. }) => assert_eq!(f, field),
                other => panic!("{field}: expected a parameter error, got {other:?}"),
            }
        }
    }

    #[test]
    fn pose_outside_limits_is_named() {
        let robot = fixtures::robot();
        let err = robot
            .check_pose(format_args!("q0"), [0.0, 3.0, 0.0])
            .unwrap_err();
        assert!(err.to_string().starts_with("q0[1] (theta2) = 3"), "{err}");
        assert!(
            robot
                .check_pose(format_args!("q0"), [0.1, 1.0, -1.0])
                .is_ok()
        );
    }
}
