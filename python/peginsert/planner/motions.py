"""The unguarded motions: the full-speed approach, the spliced varying-speed plan, its
constant-speed-segment form and the constant-speed baseline, as command profiles with phases.

Depths are the command's, below where the robot believes the hole's top face is (m, positive
down); speeds are quill speeds (m/s).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from peginsert.errors import ParameterError
from peginsert.planner.settings import SETTINGS
from peginsert.profile import CommandProfile
from peginsert.scenario import Scenario

__all__ = ["PHASES", "approach_profile", "baseline_profile", "segments_profile", "varying_profile", "window_start"]

#: Phases of every unguarded motion, in order.
PHASES = ("approach", "touch", "chamfer", "bore", "settle")


def approach_profile(s: Scenario, depth_to: float) -> CommandProfile:
    """Full-speed approach from the start height to ``depth_to``, stopping there."""
    return CommandProfile.move(
        -s.start_height, depth_to, s.robot.quill_full_speed, s.robot.quill_acceleration, name="approach"
    )


def window_start(profile: CommandProfile, depth: float, lead: float = 0.01) -> float:
    """When to start verifying: ``lead`` seconds before the command first reaches ``depth``, at
    the latest while it still cruises (so that the quill tracks its command exactly)."""
    t = profile.time_to_reach(depth)
    return max(0.0, (t if math.isfinite(t) else 0.0) - lead)


def baseline_profile(
    s: Scenario, v: float, *, standoff_depth: float | None = None, crossing_end: float | None = None
) -> tuple[CommandProfile, float, float]:
    """Constant speed ``v`` from the start height to the final depth (accelerating and braking at
    the robot's acceleration), with the phases marked where the command crosses the stand-off,
    the top face, and the end of the chamfer; the verification starts 1 mm above the stand-off.
    ``standoff_depth`` and ``crossing_end`` (command depths, m) default to the scenario's: a
    population's earliest contact and deepest crossing end give the robust form's."""
    a = s.robot.quill_acceleration
    z_so = s.standoff_depth if standoff_depth is None else standoff_depth
    z_end = s.crossing_end if crossing_end is None else crossing_end
    move = CommandProfile.cruise(-s.start_height, s.insertion_depth, v, a)
    marks = [move.time_to_reach(z) for z in (z_so, max(0.0 - float(s.misalignment.dz), z_so), max(z_end, z_so))]
    end = move.end_time
    marks = [min(m, end) for m in marks] + [end]
    marks = list(np.maximum.accumulate(marks))
    eps = 1e-9
    ends = tuple(m + eps * (i + 1) for i, m in enumerate(marks))
    profile = CommandProfile(move.knots, PHASES, ends)
    return profile, window_start(profile, z_so - 1e-3), end


def varying_profile(
    s: Scenario,
    t_cross: NDArray[np.float64],
    z_cross: NDArray[np.float64],
    v_touch: float,
    v_bore: float | None,
    lead: float = 0.0,
) -> tuple[CommandProfile, float, float]:
    """The spliced varying-speed motion: approach at full speed to the stand-off and stop; touch
    at ``v_touch`` down to the contact depth; follow the crossing profile ``(t, z)`` until the
    peg enters the bore, the quill commanded ``lead`` (m) deeper than the peg so that its servo
    presses with the designed axial force; then the bore at ``v_bore`` to the final depth
    (``None``: hold at the crossing's end instead, to check the crossing alone)."""
    a = s.robot.quill_acceleration
    z_touch = float(z_cross[0])
    approach = approach_profile(s, s.standoff_depth)
    touch = CommandProfile.cruise(s.standoff_depth, z_touch, v_touch, a, name="touch")
    tau = t_cross - t_cross[0]
    # The lead builds up over the first few milliseconds of contact, as the force does.
    ramp = np.minimum(tau / SETTINGS.lead_ramp, 1.0)
    z_cmd = z_cross + lead * ramp
    crossing = CommandProfile.from_samples(tau, z_cmd, name="chamfer")
    z_end = float(z_cmd[-1])
    if v_bore is None:
        bore = CommandProfile.hold(z_end, name="bore")
        motion = approach.then(touch).then(crossing).then(bore)
        end = motion.end_time + SETTINGS.hold
    else:
        bore = CommandProfile.cruise(z_end, s.insertion_depth, max(v_bore, 1e-6), a, name="bore")
        motion = approach.then(touch).then(crossing).then(bore)
        end = motion.end_time
    profile = motion.then(CommandProfile.hold(motion.at(end)[0], name="settle"), after=end)
    return profile, approach.end_time, end


def segments_profile(
    s: Scenario, v_cross: float, v_bore: float, crossing_margin: float = 0.0, *, standoff_depth: float | None = None
) -> tuple[CommandProfile, float, float]:
    """Constant-speed pieces as a V+ program sets them: the approach at 100 % to the stand-off
    (``standoff_depth``, a command depth; default the scenario's) and stop; ``v_cross`` from there
    through the chamfer to where the peg enters the bore (and ``crossing_margin`` (m) deeper:
    room for parts whose chamfer ends deeper; touch and crossing are one piece); ``v_bore`` to
    the final depth."""
    if not (math.isfinite(crossing_margin) and crossing_margin >= 0):
        raise ParameterError("crossing_margin", crossing_margin, ">= 0 (m)")
    a = s.robot.quill_acceleration
    z_so = s.standoff_depth if standoff_depth is None else standoff_depth
    z_cross = s.crossing_end + crossing_margin
    approach = approach_profile(s, z_so)
    piece = CommandProfile.cruise(z_so, z_cross, v_cross, a, name="chamfer")
    # A peg that enters without touching the chamfer (aligned within the clearance) still has a
    # chamfer phase, a micrometre long, so that every candidate has the same phases.
    z_touch = min(max(s.contact_depth, z_so), z_cross - 1e-6)
    t_touch = piece.time_to_reach(z_touch)
    piece = CommandProfile(piece.knots, ("touch", "chamfer"), (t_touch,))
    bore = CommandProfile.cruise(z_cross, s.insertion_depth, v_bore, a, name="bore")
    motion = approach.then(piece).then(bore)
    end = motion.end_time
    profile = motion.then(CommandProfile.hold(s.insertion_depth, name="settle"), after=end)
    return profile, approach.end_time, end
