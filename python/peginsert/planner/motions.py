"""The unguarded motions: the full-speed approach, the spliced varying-speed plan, its
constant-speed-segment form and the constant-speed baseline, each built as the controller
:class:`~peginsert.program.Program` that runs it (``*_program``) and as the command profile with
phases that the verifier follows (``*_profile``: the program's command and its window).

Depths are the command's, below where the robot believes the hole's top face is (m, positive
down); speeds are quill speeds (m/s). Every speed and distance is rounded as a program writes it
(:func:`~peginsert.program.program_speed`, :func:`~peginsert.program.program_distance`), so the
motion verified is the motion exported.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from peginsert.errors import ParameterError
from peginsert.planner.settings import SETTINGS
from peginsert.profile import CommandProfile
from peginsert.program import Move, Program, program_distance, program_speed
from peginsert.scenario import Scenario

__all__ = [
    "PHASES",
    "approach_profile",
    "baseline_profile",
    "command_of",
    "program_moves",
    "scenario_program",
    "baseline_program",
    "segments_profile",
    "segments_program",
    "varying_profile",
    "varying_program",
]

#: Phases of every unguarded motion, in order.
PHASES = ("approach", "touch", "chamfer", "bore", "settle")
#: The smallest move a program is given (m): depths closer than this are one.
_MIN_MOVE = 1e-6


def approach_profile(s: Scenario, depth_to: float) -> CommandProfile:
    """Full-speed approach from the start height to ``depth_to``, stopping there."""
    return CommandProfile.move(
        -s.start_height, depth_to, s.robot.quill_full_speed, s.robot.quill_acceleration, name="approach"
    )


def _to(s: Scenario, depth: float) -> float:
    """A command depth as a program distance below ``hole.approach`` (m)."""
    return program_distance(depth + s.start_height)


def _speed(s: Scenario, v: float) -> float:
    return program_speed(v, s.robot.quill_full_speed)


def program_moves(
    s: Scenario, depths: list[float], speeds: list[float], stops: list[bool], phases: list[str]
) -> tuple[Move, ...]:
    """Moves to ``depths`` (command depths, m), each at least :data:`_MIN_MOVE` below the one
    before (a move that would not be is pushed down to that)."""
    out: list[Move] = []
    last = 0.0
    for z, v, stop, phase in zip(depths, speeds, stops, phases, strict=True):
        to = max(_to(s, z), program_distance(last + _MIN_MOVE) if out else 0.0)
        out.append(Move(to, _speed(s, v), stop, phase))
        last = to
    return tuple(out)


def scenario_program(s: Scenario, moves: tuple[Move, ...]) -> Program:
    """The program of ``moves`` from rest at the scenario's start height, at the quill's
    acceleration."""
    return Program(program_distance(s.start_height), s.robot.quill_acceleration, moves)


def baseline_program(
    s: Scenario, v: float, *, standoff_depth: float | None = None, crossing_end: float | None = None
) -> Program:
    """One constant speed ``v`` from the start to the final depth, as moves through the
    stand-off, the top face and the end of the chamfer at that speed (so its phases are marked
    there); ``standoff_depth`` and ``crossing_end`` (command depths, m) default to the scenario's:
    a population's earliest contact and deepest crossing end give the robust form's."""
    z_so = s.standoff_depth if standoff_depth is None else standoff_depth
    z_end = s.crossing_end if crossing_end is None else crossing_end
    face = max(0.0 - float(s.misalignment.dz), z_so)
    marks = [z_so, face, max(z_end, face)]
    depths = [min(z, s.insertion_depth - (3 - i) * _MIN_MOVE) for i, z in enumerate(marks)] + [s.insertion_depth]
    return scenario_program(
        s, program_moves(s, depths, [v] * 4, [False, False, False, True], ["approach", "touch", "chamfer", "bore"])
    )


def baseline_profile(
    s: Scenario, v: float, *, standoff_depth: float | None = None, crossing_end: float | None = None
) -> tuple[CommandProfile, float, float]:
    """:func:`baseline_program`'s command, its window start (at the stand-off, where the quill
    cruises on its command) and its end (s)."""
    program = baseline_program(s, v, standoff_depth=standoff_depth, crossing_end=crossing_end)
    return command_of(program), program.window_start(), program.cycle_time()


def command_of(program: Program) -> CommandProfile:
    """An unguarded program's command profile."""
    command = program.command()
    assert isinstance(command, CommandProfile)
    return command


def crossing_pieces(t: NDArray[np.float64], z: NDArray[np.float64], pieces: int) -> tuple[list[float], list[float]]:
    """A designed crossing ``z(t)`` (s, m; non-decreasing) as ``pieces`` moves of equal duration:
    their end depths and mean speeds (m, m/s). Pieces that do not descend are merged into the
    next."""
    t = np.asarray(t, dtype=np.float64)
    z = np.asarray(z, dtype=np.float64)
    times = np.linspace(t[0], t[-1], pieces + 1)
    depths = np.interp(times, t, z)
    ends, speeds = [], []
    t0, z0 = float(times[0]), float(depths[0])
    for t1, z1 in zip(times[1:], depths[1:], strict=True):
        if z1 - z0 < _MIN_MOVE and t1 < times[-1]:
            continue
        if z1 - z0 <= 0:
            break
        ends.append(float(z1))
        speeds.append(float((z1 - z0) / (t1 - t0)))
        t0, z0 = float(t1), float(z1)
    return ends, speeds


def varying_program(
    s: Scenario,
    t_cross: NDArray[np.float64],
    z_cross: NDArray[np.float64],
    v_touch: float,
    v_bore: float | None,
    lead: float = 0.0,
) -> Program:
    """The spliced varying-speed motion: approach at full speed to the stand-off and stop; touch
    at ``v_touch`` down to the contact depth and stop; the crossing profile ``(t, z)`` as
    :data:`~peginsert.planner.settings.PlannerSettings.crossing_pieces` moves at its mean speeds
    (the quill commanded ``lead`` (m) deeper than the peg, so that its servo presses with the
    designed axial force), to where the peg enters the bore, and stop; then the bore at
    ``v_bore`` to the final depth (``None``: none, to check the crossing alone)."""
    z_touch = float(z_cross[0])
    tau = np.asarray(t_cross, dtype=np.float64) - float(t_cross[0])
    # The lead builds up over the first few milliseconds of contact, as the force does.
    ramp = np.minimum(tau / SETTINGS.lead_ramp, 1.0)
    ends, speeds = crossing_pieces(tau, np.asarray(z_cross, dtype=np.float64) + lead * ramp, SETTINGS.crossing_pieces)
    if not ends:  # a crossing that does not descend (an aligned peg): a micrometre over its duration
        ends, speeds = [z_touch + _MIN_MOVE], [_MIN_MOVE / max(float(tau[-1]), 1e-3)]
    depths = [s.standoff_depth, z_touch, *ends]
    v = [s.robot.quill_full_speed, v_touch, *speeds]
    phases = ["approach", "touch", *["chamfer"] * len(ends)]
    if v_bore is not None:
        depths.append(s.insertion_depth)
        v.append(max(v_bore, 1e-6))
        phases.append("bore")
    stops = [True, True, *[False] * (len(ends) - 1), True] + ([True] if v_bore is not None else [])
    return scenario_program(s, program_moves(s, depths, v, stops, phases))


def varying_profile(
    s: Scenario,
    t_cross: NDArray[np.float64],
    z_cross: NDArray[np.float64],
    v_touch: float,
    v_bore: float | None,
    lead: float = 0.0,
) -> tuple[CommandProfile, float, float]:
    """:func:`varying_program`'s command, its window start (the approach's stop) and its end (s;
    without a bore, ``SETTINGS.hold`` after the crossing, holding there as ``bore``)."""
    program = varying_program(s, t_cross, z_cross, v_touch, v_bore, lead)
    profile = command_of(program)
    start = program.window_start()
    if v_bore is not None:
        return profile, start, program.cycle_time()
    # The crossing alone: hold its end as the bore phase, then settle.
    end_cross = profile.phase_ends[-1]
    held = CommandProfile(profile.knots, profile.phase_names[:-1] + ("bore", "settle"),
                          profile.phase_ends + (end_cross + SETTINGS.hold,))  # fmt: skip
    return held, start, end_cross + SETTINGS.hold


def segments_program(
    s: Scenario, v_cross: float, v_bore: float, crossing_margin: float = 0.0, *, standoff_depth: float | None = None
) -> Program:
    """Constant-speed pieces: the approach at 100 % to the stand-off (``standoff_depth``, a
    command depth; default the scenario's) and stop; ``v_cross`` from there through the chamfer
    to where the peg enters the bore (and ``crossing_margin`` (m) deeper: room for parts whose
    chamfer ends deeper), one path through the contact depth (the ``touch`` phase until there),
    and stop; ``v_bore`` to the final depth."""
    if not (math.isfinite(crossing_margin) and crossing_margin >= 0):
        raise ParameterError("crossing_margin", crossing_margin, ">= 0 (m)")
    z_so = s.standoff_depth if standoff_depth is None else standoff_depth
    z_cross = s.crossing_end + crossing_margin
    # A peg that enters without touching the chamfer (aligned within the clearance) still has a
    # chamfer phase, a micrometre long, so that every candidate has the same phases.
    z_touch = min(max(s.contact_depth, z_so + _MIN_MOVE), z_cross - _MIN_MOVE)
    depths = [z_so, z_touch, z_cross, s.insertion_depth]
    v = [s.robot.quill_full_speed, v_cross, v_cross, v_bore]
    return scenario_program(
        s, program_moves(s, depths, v, [True, False, True, True], ["approach", "touch", "chamfer", "bore"])
    )


def segments_profile(
    s: Scenario, v_cross: float, v_bore: float, crossing_margin: float = 0.0, *, standoff_depth: float | None = None
) -> tuple[CommandProfile, float, float]:
    """:func:`segments_program`'s command, its window start (the approach's stop) and its end (s)."""
    program = segments_program(s, v_cross, v_bore, crossing_margin, standoff_depth=standoff_depth)
    return command_of(program), program.window_start(), program.cycle_time()
