//! One insertion case as a row of numbers: what a Monte Carlo study samples per case.
//!
//! Batched simulators take an `(N, SCENARIO_COLUMNS.len())` array of rows drawn in Python, so a
//! batch is deterministic and each row can be replayed alone.

use crate::contact::{ContactLaw, PairGeometry};
use crate::error::{Error, Result, limit_words, range_words, unit_words};

/// The largest lateral misalignment `|dx|`, `|dy|` (m): more than 50 mm is not a peg-in-hole
/// misalignment but a wrong position.
pub const MAX_ABS_OFFSET: f64 = 0.05;

/// The largest hole-height error `|dz|` a scenario may have (m): a fixture or part stack off by
/// more than 50 mm is a different cell, and the parked lanes wait 500 mm above the hole.
pub const MAX_ABS_DZ: f64 = 0.05;

/// The largest part dimension (m): a peg or hole width, a chamfer width.
pub const MAX_PART_SIZE: f64 = 1.0;

/// One column of a scenario row: its name, unit, allowed range and meaning.
///
/// A value is allowed when it is finite and `lower < value < upper`, with `<=` on a closed
/// side; `lower = -inf` or `upper = +inf` where there is no limit on that side (then that side
/// is open). [`SCENARIO_RULES`] add the limits that relate two columns.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ColumnSpec {
    /// The column's name (a study quantity's name, a Parquet column's).
    pub name: &'static str,
    /// SI unit, `"1"` for a dimensionless column.
    pub unit: &'static str,
    /// Lower limit (`-inf`: none).
    pub lower: f64,
    /// Upper limit (`+inf`: none).
    pub upper: f64,
    /// Whether `lower` itself is allowed.
    pub lower_closed: bool,
    /// Whether `upper` itself is allowed.
    pub upper_closed: bool,
    /// What the column is, in one line.
    pub doc: &'static str,
}

/// A limit and whether it is allowed itself.
type Limit = (f64, bool);
/// `>= v` or `<= v`.
const fn closed(v: f64) -> Limit {
    (v, true)
}
/// `> v` or `< v`.
const fn open(v: f64) -> Limit {
    (v, false)
}
/// No limit on that side.
const UNBOUNDED: Limit = (f64::INFINITY, false);

const fn column(
    name: &'static str,
    unit: &'static str,
    (lower, lower_closed): Limit,
    (upper, upper_closed): Limit,
    doc: &'static str,
) -> ColumnSpec {
    ColumnSpec {
        name,
        unit,
        lower,
        upper,
        lower_closed,
        upper_closed,
        doc,
    }
}

impl ColumnSpec {
    /// Whether `value` is in the range (false for NaN and for an infinity: no column allows
    /// one).
    #[inline]
    #[must_use]
    pub fn contains(&self, value: f64) -> bool {
        let above = if self.lower_closed {
            value >= self.lower
        } else {
            value > self.lower
        };
        let below = if self.upper_closed {
            value <= self.upper
        } else {
            value < self.upper
        };
        above && below
    }

    /// The range in words, with the unit: `in [-0.05, 0.05] (m)`, `> 0 (N/m)`, `>= 0` (a
    /// dimensionless column has no unit in words): [`range_words`].
    #[must_use]
    pub fn allowed(&self) -> String {
        range_words(
            self.lower,
            self.lower_closed,
            self.upper,
            self.upper_closed,
            self.unit,
        )
    }

    /// What the core says is allowed when it refuses `value` in this column: `finite (m)` for
    /// a NaN or an infinity, else [`ColumnSpec::allowed`].
    #[must_use]
    pub fn allowed_for(&self, value: f64) -> String {
        if value.is_finite() {
            self.allowed()
        } else {
            format!("finite ({})", self.unit)
        }
    }
}

/// The softest contact accepted (N/m), 1 N/mm: softer, the penalty contact lets the peg pass
/// through the walls it should meet (a 1e-300 N/m contact was planned SAFE: no force at all).
pub const MIN_CONTACT_STIFFNESS: f64 = 1e3;

/// The columns of a scenario row, in order: what each holds and the range the core accepts.
/// The Python package derives its checks from this table (`peginsert.scenario_columns`).
pub const SCENARIO_COLUMNS: [ColumnSpec; 15] = {
    use std::f64::consts::{FRAC_PI_2, FRAC_PI_4};
    [
        column(
            "dx",
            "m",
            closed(-MAX_ABS_OFFSET),
            closed(MAX_ABS_OFFSET),
            "offset of the peg axis from the hole axis along the hole's x side",
        ),
        column(
            "dy",
            "m",
            closed(-MAX_ABS_OFFSET),
            closed(MAX_ABS_OFFSET),
            "offset of the peg axis from the hole axis along the hole's y side",
        ),
        // Exclusive: at +-pi/4 the square peg meets the hole corner first.
        column(
            "dyaw",
            "rad",
            open(-FRAC_PI_4),
            open(FRAC_PI_4),
            "yaw of the peg relative to the hole",
        ),
        column(
            "dz",
            "m",
            closed(-MAX_ABS_DZ),
            closed(MAX_ABS_DZ),
            "height of the hole's top face above (+) or below where the robot believes it",
        ),
        column(
            "peg_width",
            "m",
            open(0.0),
            closed(MAX_PART_SIZE),
            "peg body width p",
        ),
        column(
            "peg_chamfer_width",
            "m",
            closed(0.0),
            closed(MAX_PART_SIZE),
            "horizontal width of the peg's chamfer per side, (p - B)/2",
        ),
        column(
            "peg_chamfer_angle",
            "rad",
            open(0.0),
            open(FRAC_PI_2),
            "peg chamfer angle from the horizontal",
        ),
        column(
            "hole_width",
            "m",
            open(0.0),
            closed(MAX_PART_SIZE),
            "hole bore width W",
        ),
        column(
            "hole_chamfer_width",
            "m",
            closed(0.0),
            closed(MAX_PART_SIZE),
            "horizontal width of the hole's chamfer per side, (b - W)/2",
        ),
        column(
            "hole_chamfer_angle",
            "rad",
            open(0.0),
            open(FRAC_PI_2),
            "hole chamfer angle from the horizontal",
        ),
        column(
            "friction",
            "1",
            closed(0.0),
            UNBOUNDED,
            "Coulomb friction coefficient between peg and hole",
        ),
        column(
            "servo_stiffness_scale",
            "1",
            open(0.0),
            UNBOUNDED,
            "multiplier of the robot's servo stiffness Kp",
        ),
        column(
            "servo_damping_scale",
            "1",
            closed(0.0),
            UNBOUNDED,
            "multiplier of the robot's servo damping Kd",
        ),
        column(
            "contact_stiffness",
            "N/m",
            closed(MIN_CONTACT_STIFFNESS),
            UNBOUNDED,
            "penalty stiffness of each contact: the series compliance of holder, parts and fixture",
        ),
        column(
            "contact_damping",
            "N s/m",
            closed(0.0),
            UNBOUNDED,
            "penalty damping of each contact",
        ),
    ]
};

/// Number of scenario columns.
pub const N_COLUMNS: usize = SCENARIO_COLUMNS.len();

/// A limit one column of a row puts on another: `row[column] < factor * row[of]`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ColumnRule {
    /// The column limited.
    pub column: usize,
    /// The factor on the limiting column.
    pub factor: f64,
    /// The limiting column.
    pub of: usize,
    /// The limit in words, as the messages write it (`peg_width/2`).
    pub words: &'static str,
    /// Why, in one line.
    pub doc: &'static str,
}

impl ColumnRule {
    /// Whether `row` keeps the rule (false when either value is NaN).
    #[inline]
    #[must_use]
    pub fn holds(&self, row: &[f64; N_COLUMNS]) -> bool {
        row[self.column] < self.factor * row[self.of]
    }

    /// The allowed range in words for `row`: `in [0, peg_width/2 = 0.01) (m)`.
    #[must_use]
    pub fn allowed(&self, row: &[f64; N_COLUMNS]) -> String {
        self.allowed_when(row[self.of])
    }

    /// The allowed range of the limiting column in words when the limited one holds
    /// `column_value`: `> peg_chamfer_width / 0.5 = 0.002 (m)`.
    #[must_use]
    pub fn allowed_of(&self, column_value: f64) -> String {
        format!(
            "> {} / {} = {}{}",
            SCENARIO_COLUMNS[self.column].name,
            self.factor,
            crate::error::check::num(column_value / self.factor),
            unit_words(SCENARIO_COLUMNS[self.of].unit),
        )
    }

    /// The allowed range in words when the limiting column holds `of_value`.
    #[must_use]
    pub fn allowed_when(&self, of_value: f64) -> String {
        let spec = &SCENARIO_COLUMNS[self.column];
        format!(
            "in {}{}, {} = {}){}",
            if spec.lower_closed { '[' } else { '(' },
            limit_words(spec.lower),
            self.words,
            crate::error::check::num(self.factor * of_value),
            unit_words(spec.unit),
        )
    }
}

/// The rules between the columns of a row, checked after each limited column's own range.
pub const SCENARIO_RULES: [ColumnRule; 1] = [ColumnRule {
    column: 5,
    factor: 0.5,
    of: 4,
    words: "peg_width/2",
    doc: "the peg's chamfers leave a tip: p - 2 cw > 0",
}];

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

    /// Checks every column against [`SCENARIO_COLUMNS`] (finite first, then each range in
    /// order, each column's [`SCENARIO_RULES`] after its range); `field` names the row in errors
    /// (`format_args!("scenarios[{i}]")`, formatted only for an invalid row).
    pub fn validate(row: &[f64; N_COLUMNS], field: std::fmt::Arguments<'_>) -> Result<Self> {
        let bad = |j: usize, allowed: String| {
            Err(Error::parameter(
                format!("{field}[{j}] ({})", SCENARIO_COLUMNS[j].name),
                row[j],
                allowed,
            ))
        };
        for (j, spec) in SCENARIO_COLUMNS.iter().enumerate() {
            if !row[j].is_finite() {
                return bad(j, spec.allowed_for(row[j]));
            }
        }
        for (j, spec) in SCENARIO_COLUMNS.iter().enumerate() {
            if !spec.contains(row[j]) {
                return bad(j, spec.allowed());
            }
            for rule in SCENARIO_RULES.iter().filter(|r| r.column == j) {
                if !rule.holds(row) {
                    return bad(j, rule.allowed(row));
                }
            }
        }
        Ok(Self::from_row(row))
    }

    /// Checks every row of a batch with [`Scenario::validate`], naming a bad one
    /// `scenarios[i][j] (column)`.
    pub fn validate_rows(rows: &[[f64; N_COLUMNS]]) -> Result<()> {
        for (i, row) in rows.iter().enumerate() {
            Self::validate(row, format_args!("scenarios[{i}]"))?;
        }
        Ok(())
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

#[cfg(test)]
mod tests {
    use super::*;

    /// The default scenario's row (20 mm peg, 1 mm x 45 deg chamfers, 0.025 mm clearance).
    fn good() -> [f64; N_COLUMNS] {
        let q = std::f64::consts::FRAC_PI_4;
        [
            1e-4, 0.0, 0.0, 0.0, 0.02, 0.001, q, 0.02005, 0.001, q, 0.1, 1.0, 1.0, 1e7, 100.0,
        ]
    }

    fn refused(row: &[f64; N_COLUMNS]) -> Option<(String, String)> {
        match Scenario::validate(row, format_args!("scenarios[3]")) {
            Ok(_) => None,
            Err(Error::Parameter { field, allowed, .. }) => Some((field, allowed)),
            Err(other) => panic!("{other}"),
        }
    }

    #[test]
    fn names_are_unique_and_ranges_not_empty() {
        for (j, c) in SCENARIO_COLUMNS.iter().enumerate() {
            assert!(
                SCENARIO_COLUMNS[..j].iter().all(|o| o.name != c.name),
                "{}",
                c.name
            );
            assert!(c.lower < c.upper, "{}", c.name);
            assert!(!c.doc.is_empty() && !c.unit.is_empty());
            // An infinite side is open: no column admits an infinity.
            assert!(c.lower.is_finite() || !c.lower_closed);
            assert!(c.upper.is_finite() || !c.upper_closed);
        }
        assert!(refused(&good()).is_none());
    }

    /// Each limit: a value on it is accepted exactly when that side is closed, the next float
    /// inside always, the next outside never (naming the column).
    #[test]
    fn every_limit_is_where_the_table_says() {
        for (j, c) in SCENARIO_COLUMNS.iter().enumerate() {
            for (limit, closed, inward) in [
                (c.lower, c.lower_closed, f64::INFINITY),
                (c.upper, c.upper_closed, f64::NEG_INFINITY),
            ] {
                if !limit.is_finite() {
                    continue;
                }
                let mut row = good();
                match j {
                    4 => row[5] = 0.0, // a peg down to nothing, without a chamfer
                    // The peg chamfer's upper limit: the rule (< p/2 <= 0.5 m) is the tighter.
                    5 if inward < 0.0 => continue,
                    _ => {}
                }
                // From 0, the smallest normal float (half the smallest subnormal peg is 0).
                let inside = if limit == 0.0 {
                    inward.signum() * f64::MIN_POSITIVE
                } else {
                    limit.next_toward(inward)
                };
                let outside = limit.next_toward(-inward);
                row[j] = inside;
                assert!(refused(&row).is_none(), "{} = {inside}", c.name);
                row[j] = limit;
                assert_eq!(refused(&row).is_none(), closed, "{} = {limit}", c.name);
                row[j] = outside;
                let (field, allowed) = refused(&row).expect("outside");
                assert_eq!(field, format!("scenarios[3][{j}] ({})", c.name));
                assert_eq!(allowed, c.allowed());
            }
        }
    }

    trait NextToward {
        fn next_toward(self, to: f64) -> f64;
    }

    impl NextToward for f64 {
        /// The adjacent float toward `to` (`f64::next_up` needs Rust 1.86; the MSRV is 1.85).
        fn next_toward(self, to: f64) -> f64 {
            if self == 0.0 {
                let tiny = f64::from_bits(1);
                return if to > 0.0 { tiny } else { -tiny };
            }
            let bits = self.to_bits();
            // Away from zero: the magnitude's bits grow.
            if (to > self) == (self > 0.0) {
                f64::from_bits(bits + 1)
            } else {
                f64::from_bits(bits - 1)
            }
        }
    }

    #[test]
    fn the_words_keep_their_form() {
        let words: Vec<String> = SCENARIO_COLUMNS.iter().map(ColumnSpec::allowed).collect();
        assert_eq!(words[0], "in [-0.05, 0.05] (m)");
        assert_eq!(words[2], "in (-pi/4, pi/4) (rad)");
        assert_eq!(words[4], "in (0, 1] (m)");
        assert_eq!(words[6], "in (0, pi/2) (rad)");
        assert_eq!(words[10], ">= 0");
        assert_eq!(words[11], "> 0");
        assert_eq!(words[13], ">= 1000 (N/m)");
        assert_eq!(words[14], ">= 0 (N s/m)");
        let mut row = good();
        row[7] = f64::NAN;
        assert_eq!(
            refused(&row),
            Some(("scenarios[3][7] (hole_width)".into(), "finite (m)".into()))
        );
    }

    #[test]
    fn the_chamfer_leaves_a_tip() {
        let mut row = good();
        row[5] = 0.01; // = p/2
        assert_eq!(
            refused(&row),
            Some((
                "scenarios[3][5] (peg_chamfer_width)".into(),
                "in [0, peg_width/2 = 0.01) (m)".into()
            ))
        );
        row[5] = 0.01f64.next_toward(0.0);
        assert!(refused(&row).is_none());
        assert!(SCENARIO_RULES.iter().all(|r| r.holds(&good())));
    }
}
