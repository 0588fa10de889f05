//! One insertion case as a row of numbers: what a Monte Carlo study samples per case.
//!
//! Batched simulators take an `(N, SCENARIO_COLUMNS.len())` array of rows drawn in Python, so a
//! batch is deterministic and each row can be replayed alone.

use crate::contact::{ContactLaw, PairGeometry};
use crate::error::{Error, Result};

/// The columns of a scenario row, in order, with their units.
pub const SCENARIO_COLUMNS: [(&str, &str); 15] = [
    ("dx", "m"),
    ("dy", "m"),
    ("dyaw", "rad"),
    ("dz", "m"),
    ("peg_width", "m"),
    ("peg_chamfer_width", "m"),
    ("peg_chamfer_angle", "rad"),
    ("hole_width", "m"),
    ("hole_chamfer_width", "m"),
    ("hole_chamfer_angle", "rad"),
    ("friction", "1"),
    ("servo_stiffness_scale", "1"),
    ("servo_damping_scale", "1"),
    ("contact_stiffness", "N/m"),
    ("contact_damping", "N s/m"),
];

/// Number of scenario columns.
pub const N_COLUMNS: usize = SCENARIO_COLUMNS.len();

/// The largest hole-height error `|dz|` a scenario may have (m): a fixture or part stack off by
/// more than 50 mm is a different cell, and the parked lanes wait 500 mm above the hole.
pub const MAX_ABS_DZ: f64 = 0.05;

/// A scenario row, by name.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Scenario {
    /// Misalignment of the peg axis from the hole axis, hole frame x (m).
    pub dx: f64,
    /// ... and y (m).
    pub dy: f64,
    /// Yaw of the peg relative to the hole (rad), |dyaw| < 45 deg.
    pub dyaw: f64,
    /// Height of the hole's top face above (+) or below (-) where the robot believes it (m),
    /// `|dz| <= MAX_ABS_DZ`: the peg meets the hole `dz` earlier along its command.
    pub dz: f64,
    /// Peg width p (m).
    pub peg_width: f64,
    /// Horizontal width of the peg's chamfer per side (m); the tip is `p - 2 cw` wide.
    pub peg_chamfer_width: f64,
    /// Peg chamfer angle from the horizontal (rad).
    pub peg_chamfer_angle: f64,
    /// Hole (bore) width W (m).
    pub hole_width: f64,
    /// Horizontal width of the hole's chamfer per side (m); the mouth is `W + 2 cw` wide.
    pub hole_chamfer_width: f64,
    /// Hole chamfer angle from the horizontal (rad).
    pub hole_chamfer_angle: f64,
    /// Coulomb friction coefficient between peg and hole.
    pub friction: f64,
    /// Multiplier of the robot's servo stiffness Kp.
    pub servo_stiffness_scale: f64,
    /// Multiplier of the robot's servo damping Kd.
    pub servo_damping_scale: f64,
    /// Penalty stiffness of each contact (N/m): the series compliance of holder, parts and
    /// fixture, an assumption a study may vary.
    pub contact_stiffness: f64,
    /// Penalty damping of each contact (N s/m).
    pub contact_damping: f64,
}

impl Scenario {
    /// The row as named fields.
    #[must_use]
    pub fn from_row(r: &[f64; N_COLUMNS]) -> Self {
        Self {
            dx: r[0],
            dy: r[1],
            dyaw: r[2],
            dz: r[3],
            peg_width: r[4],
            peg_chamfer_width: r[5],
            peg_chamfer_angle: r[6],
            hole_width: r[7],
            hole_chamfer_width: r[8],
            hole_chamfer_angle: r[9],
            friction: r[10],
            servo_stiffness_scale: r[11],
            servo_damping_scale: r[12],
            contact_stiffness: r[13],
            contact_damping: r[14],
        }
    }

    /// Checks every column; `field` names the row in errors (`format_args!("scenarios[{i}]")`,
    /// formatted only for an invalid row).
    pub fn validate(row: &[f64; N_COLUMNS], field: std::fmt::Arguments<'_>) -> Result<Self> {
        let s = Self::from_row(row);
        let quarter = std::f64::consts::FRAC_PI_4;
        let half_pi = std::f64::consts::FRAC_PI_2;
        let bad = |j: usize, allowed: String| {
            Err(Error::parameter(
                format!("{field}[{j}] ({})", SCENARIO_COLUMNS[j].0),
                row[j],
                allowed,
            ))
        };
        for j in 0..N_COLUMNS {
            if !row[j].is_finite() {
                return bad(j, format!("finite ({})", SCENARIO_COLUMNS[j].1));
            }
        }
        if !(s.dyaw.abs() < quarter) {
            return bad(2, "in (-pi/4, pi/4) (rad)".into());
        }
        if !(s.dz.abs() <= MAX_ABS_DZ) {
            return bad(3, format!("in [-{MAX_ABS_DZ}, {MAX_ABS_DZ}] (m)"));
        }
        if !(s.peg_width > 0.0) {
            return bad(4, "> 0 (m)".into());
        }
        if !(s.peg_chamfer_width >= 0.0 && s.peg_chamfer_width < 0.5 * s.peg_width) {
            return bad(
                5,
                format!("in [0, peg_width/2 = {}) (m)", 0.5 * s.peg_width),
            );
        }
        if !(s.peg_chamfer_angle > 0.0 && s.peg_chamfer_angle < half_pi) {
            return bad(6, "in (0, pi/2) (rad)".into());
        }
        if !(s.hole_width > 0.0) {
            return bad(7, "> 0 (m)".into());
        }
        if !(s.hole_chamfer_width >= 0.0) {
            return bad(8, ">= 0 (m)".into());
        }
        if !(s.hole_chamfer_angle > 0.0 && s.hole_chamfer_angle < half_pi) {
            return bad(9, "in (0, pi/2) (rad)".into());
        }
        if !(s.friction >= 0.0) {
            return bad(10, ">= 0".into());
        }
        if !(s.servo_stiffness_scale > 0.0) {
            return bad(11, "> 0".into());
        }
        if !(s.servo_damping_scale >= 0.0) {
            return bad(12, ">= 0".into());
        }
        if !(s.contact_stiffness > 0.0) {
            return bad(13, "> 0 (N/m)".into());
        }
        if !(s.contact_damping >= 0.0) {
            return bad(14, ">= 0 (N s/m)".into());
        }
        Ok(s)
    }

    /// The contact law of this case, with the batch's friction regularisation speed (m/s).
    #[must_use]
    pub fn law(&self, friction_velocity: f64) -> ContactLaw {
        ContactLaw {
            stiffness: self.contact_stiffness,
            damping: self.contact_damping,
            friction_velocity,
        }
    }

    /// The contact geometry of this case.
    #[must_use]
    pub fn geometry(&self) -> PairGeometry {
        PairGeometry::new(
            self.peg_width,
            self.peg_chamfer_width,
            self.peg_chamfer_angle,
            self.hole_width,
            self.hole_chamfer_width,
            self.hole_chamfer_angle,
            self.friction,
        )
    }
}
