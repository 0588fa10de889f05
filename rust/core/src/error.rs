//! The one error type of the core.
//!
//! Errors are for inputs that are malformed (a negative mass, a NaN, a wrong length), or that
//! ask for more output than the machine can hold. What a simulation *finds* (a run that
//! diverged, a peg that jammed) is never an error: it is a [`Status`](crate::Status) in the
//! result.
//!
//! Each variant names the offending field, the value and the allowed range (the memory's, the
//! request and its size), so that a caller can tell the user exactly what to change. The Python
//! bindings map the variants one by one to Python exception classes that share the root
//! `peginsert.PeginsertError`, but for the memory's: Python's own `MemoryError`.

use thiserror::Error;

/// Everything that can go wrong before a computation starts.
///
/// Deliberately not `#[non_exhaustive]`: that attribute forces a wildcard arm on every `match`
/// outside this crate, and the bindings' match (variant to Python class) must be exhaustive, so
/// that a new variant fails to compile there until it is given its class instead of falling
/// through to a generic one.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum Error {
    /// A scalar parameter is non-finite or outside its allowed range.
    #[error("{field} = {value} is out of range: allowed {allowed}")]
    Parameter {
        /// Dotted name of the field, with an index where it is one entry of a tuple,
        /// e.g. `masses[1]` or `servo_stiffness[2]`.
        field: String,
        /// The offending value.
        value: f64,
        /// The allowed range in words, with units, e.g. `> 0 (kg)`.
        allowed: String,
    },
    /// An array argument has the wrong length or shape.
    #[error("{field} has shape {found}: expected {expected}")]
    Shape {
        /// Name of the argument.
        field: String,
        /// The shape that was given, e.g. `(10, 2)`.
        found: String,
        /// The shape that is required, e.g. `(N, 3)`.
        expected: String,
    },
    /// The pose is at or too near the elbow singularity for an operation that inverts the
    /// hand-frame Jacobian (`det J_H = a1 a2 sin(theta2)`).
    #[error(
        "{field} = {value} rad is too close to the elbow singularity: allowed |sin(theta2)| >= {min_abs_sin}"
    )]
    Singular {
        /// Name of the argument holding the pose, e.g. `q[1]`.
        field: String,
        /// The elbow angle theta2 that was given (rad).
        value: f64,
        /// The smallest |sin(theta2)| accepted.
        min_abs_sin: f64,
    },
    /// Output buffers that cannot be allocated: a size that overflows the address space, more
    /// than the machine's memory (RAM and swap), or a request the allocator refuses. Checked
    /// before anything is allocated or computed.
    #[error("{what}: {message}")]
    Memory {
        /// The request: the simulation asked of (e.g. `simulate_insertion`), or the buffer.
        what: String,
        /// Its size and why it cannot be had, with what to ask for instead.
        message: String,
    },
}

impl Error {
    /// A [`Error::Parameter`] from its parts.
    #[must_use]
    pub fn parameter(field: impl Into<String>, value: f64, allowed: impl Into<String>) -> Self {
        Self::Parameter {
            field: field.into(),
            value,
            allowed: allowed.into(),
        }
    }

    /// A [`Error::Shape`] from its parts.
    #[must_use]
    pub fn shape(
        field: impl Into<String>,
        found: impl Into<String>,
        expected: impl Into<String>,
    ) -> Self {
        Self::Shape {
            field: field.into(),
            found: found.into(),
            expected: expected.into(),
        }
    }

    /// A [`Error::Memory`] from its parts.
    #[must_use]
    pub fn memory(what: impl Into<String>, message: impl Into<String>) -> Self {
        Self::Memory {
            what: what.into(),
            message: message.into(),
        }
    }
}

/// Result alias of the core.
pub type Result<T, E = Error> = std::result::Result<T, E>;

/// A range in words, with the unit: `in [-0.05, 0.05] (m)`, `in (0, 0.1] (s)`, `> 0 (N/m)`,
/// `>= 0` (a dimensionless unit, `"1"`, is not written). The one way the core writes a range:
/// the scenario columns, the rules between them and the sensor's values all say it so, and
/// the Python package asks the core for these words instead of writing its own.
#[must_use]
pub fn range_words(
    lower: f64,
    lower_closed: bool,
    upper: f64,
    upper_closed: bool,
    unit: &str,
) -> String {
    let words = match (lower.is_finite(), upper.is_finite()) {
        (true, true) => format!(
            "in {}{}, {}{}",
            if lower_closed { '[' } else { '(' },
            limit_words(lower),
            limit_words(upper),
            if upper_closed { ']' } else { ')' },
        ),
        (true, false) => format!(
            "{} {}",
            if lower_closed { ">=" } else { ">" },
            limit_words(lower)
        ),
        (false, true) => format!(
            "{} {}",
            if upper_closed { "<=" } else { "<" },
            limit_words(upper)
        ),
        (false, false) => "finite".to_owned(),
    };
    format!("{words}{}", unit_words(unit))
}

/// ` (m)`, or nothing for a dimensionless unit (`"1"`).
#[must_use]
pub(crate) fn unit_words(unit: &str) -> String {
    if unit == "1" {
        String::new()
    } else {
        format!(" ({unit})")
    }
}

/// A limit as the messages write it: `pi/4`, `-pi/4`, `pi/2`, or the number
/// ([`check::num`]).
#[must_use]
pub(crate) fn limit_words(v: f64) -> String {
    use std::f64::consts::{FRAC_PI_2, FRAC_PI_4};
    match v {
        _ if v == FRAC_PI_4 => "pi/4".to_owned(),
        _ if v == -FRAC_PI_4 => "-pi/4".to_owned(),
        _ if v == FRAC_PI_2 => "pi/2".to_owned(),
        _ => check::num(v),
    }
}

/// Range checks that produce [`Error::Parameter`] naming the field.
///
/// The field is a `&str` or a closure that builds the name (`|| format!("scenarios[{i}]")`):
/// a name that has to be formatted is formatted only when the check fails, never for a valid
/// value (a batch checks every row, every pose and every knot).
pub(crate) mod check {
    use super::{Error, Result};

    /// A field's name, or how to build it.
    pub trait FieldName {
        /// The name.
        fn name(self) -> String;
    }

    impl FieldName for &str {
        fn name(self) -> String {
            self.to_owned()
        }
    }

    impl<F: FnOnce() -> String> FieldName for F {
        fn name(self) -> String {
            self()
        }
    }

    /// `value` finite and `> 0`.
    pub fn positive(field: impl FieldName, value: f64, unit: &str) -> Result<()> {
        if value.is_finite() && value > 0.0 {
            Ok(())
        } else {
            Err(Error::parameter(
                field.name(),
                value,
                format!("finite and > 0 ({unit})"),
            ))
        }
    }

    /// `value` finite and `>= 0`.
    pub fn non_negative(field: impl FieldName, value: f64, unit: &str) -> Result<()> {
        if value.is_finite() && value >= 0.0 {
            Ok(())
        } else {
            Err(Error::parameter(
                field.name(),
                value,
                format!("finite and >= 0 ({unit})"),
            ))
        }
    }

    /// `value` finite.
    pub fn finite(field: impl FieldName, value: f64, unit: &str) -> Result<()> {
        if value.is_finite() {
            Ok(())
        } else {
            Err(Error::parameter(
                field.name(),
                value,
                format!("finite ({unit})"),
            ))
        }
    }

    /// `lo <= value <= hi`, all finite.
    pub fn within(field: impl FieldName, value: f64, lo: f64, hi: f64, unit: &str) -> Result<()> {
        if value.is_finite() && value >= lo && value <= hi {
            Ok(())
        } else {
            Err(Error::parameter(
                field.name(),
                value,
                format!("in [{}, {}] ({unit})", num(lo), num(hi)),
            ))
        }
    }

    /// `value` finite and in the range, refused in [`range_words`](super::range_words).
    pub fn range(
        field: impl FieldName,
        value: f64,
        (lower, lower_closed): (f64, bool),
        (upper, upper_closed): (f64, bool),
        unit: &str,
    ) -> Result<()> {
        let above = if lower_closed {
            value >= lower
        } else {
            value > lower
        };
        let below = if upper_closed {
            value <= upper
        } else {
            value < upper
        };
        if value.is_finite() && above && below {
            Ok(())
        } else {
            Err(Error::parameter(
                field.name(),
                value,
                super::range_words(lower, lower_closed, upper, upper_closed, unit),
            ))
        }
    }

    /// A bound as a person writes it: `1e9`, `1e-6`, but `0.001` and `10000`.
    pub(crate) fn num(v: f64) -> String {
        if v != 0.0 && (v.abs() >= 1e5 || v.abs() < 1e-3) {
            format!("{v:e}")
        } else {
            format!("{v}")
        }
    }
}
