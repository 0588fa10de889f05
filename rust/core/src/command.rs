//! What the quill is commanded to do: a depth profile, and for a touch-triggered insertion the
//! reaction to a detected touch.
//!
//! A touch-triggered command follows its `profile` (the full-speed approach, then the guarded
//! descent at a constant speed, then, if no touch is detected, the rest of the motion) until the
//! wrist sensor detects a touch inside the armed window. When the controller reacts
//! ([`WristSensor::reaction_time`](crate::sensor::WristSensor::reaction_time)), at time `t_r`,
//! the command switches to the reaction:
//!
//! - the post-touch `crossing`, anchored there: `z(t) = z_profile(t_r) + z_crossing(t - t_r)`
//!   until `t_r + finish.start`; it starts at depth 0 with the guard's speed, so that the
//!   commanded depth and speed are continuous;
//! - then the `finish`: a move from where the crossing left the command to rest at the absolute
//!   depth `finish.target` (a trapezoid at the quill's acceleration, planned when the reaction
//!   comes, as a controller plans a move to a location from where the robot is).
//!
//! The crossing's phases, then the finish's `bore` and `settle`, replace the profile's last
//! phases.

use crate::error::{Error, Result};
use crate::profile::{Knot, Profile, trapezoid};

/// The move to the final depth after the crossing.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Finish {
    /// When it starts, from the reaction (s): the crossing's end.
    pub start: f64,
    /// Its cruise speed (m/s), > 0.
    pub speed: f64,
    /// Its acceleration (m/s^2), > 0.
    pub acceleration: f64,
    /// The absolute depth it ends at rest at (m).
    pub target: f64,
}

impl Finish {
    /// Knots of the move starting at absolute time `t0` at depth `z0` and speed `v0`.
    #[must_use]
    pub fn knots(&self, t0: f64, z0: f64, v0: f64) -> ([Knot; 4], usize) {
        trapezoid(
            t0,
            z0,
            v0.max(0.0),
            self.speed,
            self.acceleration,
            self.target,
        )
    }
}

/// The switch to the post-touch command.
#[derive(Debug, Clone, PartialEq)]
pub struct Reaction {
    /// Profile times between which a detection triggers the reaction (s), inclusive.
    pub arm_from: f64,
    /// ... (s): the guard's constant-speed descent must last until `arm_until` plus the longest
    /// delay to the reaction.
    pub arm_until: f64,
    /// The crossing from the reaction on, relative to it: time from the reaction (s), depth below
    /// the command's depth then (m).
    pub crossing: Profile,
    /// The move to the final depth that follows it.
    pub finish: Finish,
}

impl Reaction {
    /// Phases after the reaction: the crossing's, `bore` and `settle`.
    #[must_use]
    pub fn n_phases(&self) -> usize {
        self.crossing.n_phases() + 2
    }
}

/// A validated command.
#[derive(Debug, Clone, PartialEq)]
pub struct Command {
    profile: Profile,
    reaction: Option<Reaction>,
}

impl Command {
    /// A command without a reaction: the profile alone.
    #[must_use]
    pub fn plain(profile: Profile) -> Self {
        Self {
            profile,
            reaction: None,
        }
    }

    /// A touch-triggered command. Validates: `0 <= arm_from <= arm_until`; the crossing starts
    /// at depth 0 with the speed the profile has at `arm_from`, and the profile keeps that speed
    /// (no knot changes it) until `arm_until + max_delay` (the sensor's longest delay to the
    /// reaction), so that every reaction is continuous;
    /// the finish starts at or after the crossing's last knot, with a finite target and positive
    /// speed and acceleration; the reaction has fewer phases than the profile. `field` names the
    /// command in errors.
    pub fn triggered(
        field: &str,
        profile: Profile,
        reaction: Reaction,
        max_delay: f64,
    ) -> Result<Self> {
        let Reaction {
            arm_from,
            arm_until,
            ref crossing,
            finish,
        } = reaction;
        if !(arm_from.is_finite() && arm_from >= 0.0) {
            return Err(Error::parameter(
                format!("{field}.arm_from"),
                arm_from,
                "finite and >= 0 (s)",
            ));
        }
        if !(arm_until.is_finite() && arm_until >= arm_from) {
            return Err(Error::parameter(
                format!("{field}.arm_until"),
                arm_until,
                format!("finite and >= arm_from = {arm_from} (s)"),
            ));
        }
        let start = crossing.knots()[0];
        if start[1] != 0.0 {
            return Err(Error::parameter(
                format!("{field}.crossing.knots[0][1] (z)"),
                start[1],
                "0 (m): the crossing is relative to the command at the reaction",
            ));
        }
        let (_, v_guard) = profile.eval(arm_from);
        let end = arm_until + max_delay;
        let steady = profile_acceleration(&profile, arm_from) == 0.0
            && profile
                .knots()
                .iter()
                .filter(|k| k[0] > arm_from && k[0] < end)
                .all(|k| k[2] == v_guard && k[3] == 0.0);
        if !steady {
            return Err(Error::parameter(
                format!("{field}.arm_until"),
                arm_until,
                format!(
                    "a time up to which, plus the longest delay to the reaction {max_delay} s, the profile keeps the constant speed it has at arm_from = {arm_from} s ({v_guard} m/s)"
                ),
            ));
        }
        if !((start[2] - v_guard).abs() <= 1e-9 * v_guard.abs().max(1e-3)) {
            return Err(Error::parameter(
                format!("{field}.crossing.knots[0][2] (v)"),
                start[2],
                format!("{v_guard} (m/s): the guard's speed, so that the command is continuous"),
            ));
        }
        let last_knot = crossing.knots().last().map_or(0.0, |k| k[0]);
        let checks = [
            (
                "start",
                finish.start,
                finish.start.is_finite() && finish.start >= last_knot,
                format!("finite and >= the crossing's last knot time {last_knot} (s)"),
            ),
            (
                "speed",
                finish.speed,
                finish.speed.is_finite() && finish.speed > 0.0,
                "finite and > 0 (m/s)".to_owned(),
            ),
            (
                "acceleration",
                finish.acceleration,
                finish.acceleration.is_finite() && finish.acceleration > 0.0,
                "finite and > 0 (m/s^2)".to_owned(),
            ),
            (
                "target",
                finish.target,
                finish.target.is_finite(),
                "finite (m)".to_owned(),
            ),
        ];
        for (name, value, ok, allowed) in checks {
            if !ok {
                return Err(Error::parameter(
                    format!("{field}.finish.{name}"),
                    value,
                    allowed,
                ));
            }
        }
        if let Some(&e) = crossing.phase_ends().last() {
            if !(e < finish.start) {
                return Err(Error::parameter(
                    format!(
                        "{field}.crossing.phase_ends[{}]",
                        crossing.phase_ends().len() - 1
                    ),
                    e,
                    format!("< finish.start = {} (s)", finish.start),
                ));
            }
        }
        if reaction.n_phases() >= profile.n_phases() {
            return Err(Error::shape(
                format!("{field}.crossing.phase_ends"),
                format!("[{}]", crossing.phase_ends().len()),
                format!(
                    "at most [{}]: the crossing's phases and the finish's two replace the profile's last {} of {}",
                    profile.n_phases().saturating_sub(4),
                    profile.n_phases().saturating_sub(1),
                    profile.n_phases()
                ),
            ));
        }
        Ok(Self {
            profile,
            reaction: Some(reaction),
        })
    }

    /// The depth profile (followed until a reaction).
    #[must_use]
    pub fn profile(&self) -> &Profile {
        &self.profile
    }

    /// The reaction to a touch, if the command has one.
    #[must_use]
    pub fn reaction(&self) -> Option<&Reaction> {
        self.reaction.as_ref()
    }

    /// Number of phases.
    #[must_use]
    pub fn n_phases(&self) -> usize {
        self.profile.n_phases()
    }

    /// The index of the first of the post-touch phases.
    #[must_use]
    pub fn first_after_phase(&self) -> usize {
        self.reaction
            .as_ref()
            .map_or(self.n_phases(), |r| self.n_phases() - r.n_phases())
    }
}

/// The commanded acceleration at `t` (m/s^2): that of the segment running at `t`.
fn profile_acceleration(p: &Profile, t: f64) -> f64 {
    let k = p.knots();
    let i = k.partition_point(|knot| knot[0] <= t).saturating_sub(1);
    k[i][3]
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Approach at 0.01 m/s from -1 mm, guard at 0.01 m/s from 0, faster after 0.2 s; five
    /// phases (approach, guard, chamfer, bore, settle).
    fn guard() -> Profile {
        Profile::try_new(
            "p",
            vec![
                [0.0, -0.001, 0.01, 0.0],
                [0.1, 0.0, 0.01, 0.0],
                [0.2, 0.001, 0.01, 1.0],
            ],
            vec![0.1, 0.15, 0.2, 0.3],
        )
        .unwrap()
    }

    fn crossing(v: f64) -> Profile {
        Profile::try_new(
            "a",
            vec![
                [0.0, 0.0, v, -1.0],
                [0.005, v * 0.005 - 1.25e-5, v - 0.005, 0.0],
            ],
            vec![],
        )
        .unwrap()
    }

    fn reaction(arm_until: f64, v: f64) -> Reaction {
        Reaction {
            arm_from: 0.1,
            arm_until,
            crossing: crossing(v),
            finish: Finish {
                start: 0.01,
                speed: 0.1,
                acceleration: 10.0,
                target: 0.01,
            },
        }
    }

    #[test]
    fn accepts_a_continuous_reaction() {
        let c = Command::triggered("c", guard(), reaction(0.19, 0.01), 0.005).unwrap();
        assert_eq!(c.first_after_phase(), 2);
        assert_eq!(Command::plain(guard()).first_after_phase(), 5);
    }

    #[test]
    fn refuses_a_speed_jump_a_window_past_the_guard_or_a_bad_finish() {
        let field = |r: Result<Command>| match r {
            Err(Error::Parameter { field, .. }) => field,
            other => panic!("expected an error, got {other:?}"),
        };
        // The latency carries the last reaction past the knot at 0.2 s where the speed changes.
        assert_eq!(
            field(Command::triggered(
                "c",
                guard(),
                reaction(0.199, 0.01),
                0.005
            )),
            "c.arm_until"
        );
        assert_eq!(
            field(Command::triggered(
                "c",
                guard(),
                reaction(0.19, 0.02),
                0.005
            )),
            "c.crossing.knots[0][2] (v)"
        );
        let mut r = reaction(0.19, 0.01);
        r.arm_from = -1.0;
        assert_eq!(
            field(Command::triggered("c", guard(), r, 0.005)),
            "c.arm_from"
        );
        let mut r = reaction(0.19, 0.01);
        r.finish.start = 0.001;
        assert_eq!(
            field(Command::triggered("c", guard(), r, 0.005)),
            "c.finish.start"
        );
        let mut r = reaction(0.19, 0.01);
        r.finish.speed = 0.0;
        assert_eq!(
            field(Command::triggered("c", guard(), r, 0.005)),
            "c.finish.speed"
        );
    }

    #[test]
    fn the_finish_starts_where_the_crossing_leaves_the_command() {
        let r = reaction(0.19, 0.01);
        let (z, v) = r.crossing.eval(r.finish.start);
        let (k, n) = r.finish.knots(0.3, 0.002 + z, v);
        assert_eq!((k[0][0], k[0][1], k[0][2]), (0.3, 0.002 + z, v));
        assert_eq!(k[n - 1][1], 0.01);
    }
}
