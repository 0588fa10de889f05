//! Outcomes of a simulated case. A status is data, not an error: a batch in which some cases
//! diverge still returns, with those cases marked and their samples set to NaN.

/// How one simulated case ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[repr(u8)]
pub enum Status {
    /// Integrated to the end.
    Ok = 0,
    /// The state became non-finite, or a joint left half a turn around its setpoint: the
    /// numbers after that step mean nothing and are NaN.
    Diverged = 1,
    /// The step does not resolve the fastest linearised mode
    /// (`|lambda|_max dt > MAX_RATE_DT`); the case was not run and its samples are NaN.
    DtTooCoarse = 2,
    /// A joint left its range; samples after that step are NaN.
    JointLimit = 3,
    /// A force peak passed the batch's abort level (searches that only need a verdict set one):
    /// the run stopped there; its peaks so far are kept, its later samples are NaN.
    OverLimit = 4,
    /// The error-controlled step could not meet its tolerance above its smallest step (or
    /// within its budget of steps): the run stopped there; its samples from then on are NaN.
    ToleranceUnmet = 5,
}

impl Status {
    /// All statuses, in code order.
    pub const ALL: [Self; 6] = [
        Self::Ok,
        Self::Diverged,
        Self::DtTooCoarse,
        Self::JointLimit,
        Self::OverLimit,
        Self::ToleranceUnmet,
    ];

    /// The status with code `code`.
    #[must_use]
    pub fn from_code(code: u8) -> Option<Self> {
        Self::ALL.get(usize::from(code)).copied()
    }

    /// Lower-case name.
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            Self::Ok => "ok",
            Self::Diverged => "diverged",
            Self::DtTooCoarse => "dt_too_coarse",
            Self::JointLimit => "joint_limit",
            Self::OverLimit => "over_limit",
            Self::ToleranceUnmet => "tolerance_unmet",
        }
    }
}
