"""What the robot's controller runs: a program of straight-line moves at programmed speeds, with
a guarded move and a reaction for a touch-triggered plan (docs/method.md, "The controller's
program").

A :class:`Program` holds exactly the numbers its Adept V+ form prints (:mod:`peginsert.vplus`):
every speed and distance is the value its text parses back to (:func:`program_speed`,
:func:`program_distance`), so a program written and read back is the same program, bit for bit,
and :meth:`Program.command` gives the same command to verify. The planner builds its motions as
programs, so the motion verified is the motion written, never a smoother one.

Distances are the tip's travel (m) below the program's locations: ``hole.approach``, where the
tip is ``start_height`` above the hole's top face (so a move to distance ``d`` goes to command
depth ``d - start_height``), and, in a reaction, ``touch.loc``, where the reaction found the
robot. Speeds are m/s along the quill.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from peginsert.controller import Timing
from peginsert.errors import ParameterError
from peginsert.profile import CommandProfile
from peginsert.trigger import FINISH_PHASES, Command, TouchTriggered

__all__ = [
    "DISTANCE_DECIMALS",
    "SPEED_DIGITS",
    "TOUCH_SIGNAL",
    "Move",
    "Program",
    "Reaction",
    "distance_text",
    "program_distance",
    "program_speed",
    "speed_text",
]

#: Significant figures of a speed written in mm/s, rounded down (never faster than verified).
SPEED_DIGITS = 4
#: Decimals of a distance written in mm: 1e-6 mm, 1 nm.
DISTANCE_DECIMALS = 6
#: The phase of the hold after the last move.
SETTLE = "settle"
#: The phases of a touch-triggered program: the guarded descent and the post-touch crossing.
GUARD, CROSSING = "guard", "chamfer"
#: The digital input the wrist sensor's threshold output is assumed wired to.
TOUCH_SIGNAL = 1001


def speed_text(v: float, full_speed: float) -> str:
    """How a program writes speed ``v`` (m/s): ``"100"`` (percent) at or above the robot's full
    speed, else mm/s to :data:`SPEED_DIGITS` significant figures, rounded down, with ``MMPS``."""
    if not (math.isfinite(v) and v > 0):
        raise ParameterError("speed", v, "finite and > 0 (m/s)")
    if v >= full_speed * (1 - 1e-12):
        return "100"
    mm = 1e3 * v
    digits = max(0, SPEED_DIGITS - 1 - math.floor(math.log10(mm)))
    scale = 10.0**digits
    return f"{math.floor(mm * scale * (1 + 1e-12)) / scale:.{digits}f} MMPS"


def speed_value(text: str, full_speed: float) -> float:
    """The speed (m/s) a ``SPEED`` text gives: ``"v MMPS"`` is ``v`` mm/s, a bare ``n`` is ``n``
    percent of ``full_speed``."""
    number, _, unit = text.partition(" ")
    return float(number) / 1e3 if unit == "MMPS" else float(number) / 100.0 * full_speed


def program_speed(v: float, full_speed: float) -> float:
    """``v`` (m/s) as a program runs it: the value :func:`speed_text` writes."""
    return speed_value(speed_text(v, full_speed), full_speed)


def distance_text(d: float) -> str:
    """How a program writes a distance ``d`` (m): mm to :data:`DISTANCE_DECIMALS` decimals."""
    if not (math.isfinite(d) and d >= 0):
        raise ParameterError("distance", d, "finite and >= 0 (m)")
    return f"{1e3 * d:.{DISTANCE_DECIMALS}f}"


def program_distance(d: float) -> float:
    """``d`` (m) as a program runs it: the value :func:`distance_text` writes."""
    return float(distance_text(d)) / 1e3


@dataclass(frozen=True)
class Move:
    """One straight-line move (``SPEED`` then ``MOVES``).

    Attributes
    ----------
    to : float
        Where it goes: the distance (m) below its location (``hole.approach`` on the main path,
        ``touch.loc`` in a reaction's crossing), a program value.
    speed : float
        Its speed (m/s), a program value.
    stop : bool
        It ends at rest (``BREAK`` after it); otherwise the path goes on into the next move.
    phase : str
        The phase of the plan it belongs to (``approach``, ``guard``, ``chamfer``, ``bore``...).
    """

    to: float
    speed: float
    stop: bool
    phase: str


@dataclass(frozen=True)
class Reaction:
    """What a touch-triggered program does on the wrist sensor's threshold signal.

    The reaction is armed over the main path's last move (the guarded descent, ``REACTI``): on a
    touch the robot goes through ``crossing`` (moves relative to where it then is) and ``finish``
    (to the final depth, at rest). Without a touch, the guarded descent ends at rest and
    ``no_touch`` follows.

    Attributes
    ----------
    signal : int
        The digital input the sensor's threshold output drives.
    crossing : tuple of Move
        The post-touch crossing, distances below ``touch.loc``.
    finish : Move
        The move to the final depth (its distance below ``hole.approach``), ending at rest.
    no_touch : tuple of Move
        After a guarded descent that met nothing: to the final depth.
    """

    signal: int
    crossing: tuple[Move, ...]
    finish: Move
    no_touch: tuple[Move, ...]


@dataclass(frozen=True)
class Program:
    """A controller program: from rest at ``hole.approach``, the main path's moves; with a
    :class:`Reaction`, a touch-triggered plan whose last main move is the guarded descent.

    Attributes
    ----------
    start_height : float
        Where ``hole.approach`` puts the tip: this far above the hole's top face (m).
    acceleration : float
        The quill's acceleration and deceleration for every change of speed (m/s^2).
    moves : tuple of Move
        The main path.
    reaction : Reaction or None
        The touch-triggered part (None: an unguarded program).
    notes : tuple of str
        What the program's header says besides its numbers (the plan's verdict, its source).
    """

    start_height: float
    acceleration: float
    moves: tuple[Move, ...]
    reaction: Reaction | None = None
    notes: tuple[str, ...] = field(default=(), compare=False)

    def __post_init__(self) -> None:
        if not self.moves:
            raise ParameterError("moves", (), "at least one move")
        if self.reaction is not None and not self.reaction.crossing:
            raise ParameterError("reaction.crossing", (), "at least one move after the touch")
        for name, value, unit in (
            ("start_height", self.start_height, "m"),
            ("acceleration", self.acceleration, "m/s^2"),
        ):
            if not (math.isfinite(value) and value > 0):
                raise ParameterError(name, value, f"finite and > 0 ({unit})")
        # Each move under its own name (a reader maps it to its file's key): a path goes down.
        r = self.reaction
        last = _check_path("moves", self.moves, 0.0)
        if r is not None:
            _check_path("reaction.crossing", r.crossing, 0.0)
            _check_path("reaction.finish", (r.finish,), 0.0, indexed=False)
            _check_path("reaction.no_touch", r.no_touch, last)

    @property
    def touch_triggered(self) -> bool:
        """Whether it reacts to the wrist sensor."""
        return self.reaction is not None

    def depth(self, move: Move) -> float:
        """The command depth (m) of a main-path move's target."""
        return move.to - self.start_height

    def window_start(self, timing: Timing | None = None) -> float:
        """When the verifying simulation starts (s, profile time): the end of the first move,
        the approach to the stand-off above every contact (at rest there, or for a guarded or
        constant-speed motion cruising on at the next move's speed, which the quill tracks
        exactly)."""
        command = self.command(timing)
        profile = command if isinstance(command, CommandProfile) else command.profile
        return float(profile.time_to_reach(self.depth(self.moves[0])))

    def cycle_time(self, timing: Timing | None = None) -> float:
        """When the motion comes to rest at the final depth (s): the end of the last move; for a
        touch-triggered program the latest, a touch at the end of its armed window and the
        longest delay to the reaction."""
        command = self.command(timing)
        if isinstance(command, TouchTriggered):
            assert timing is not None
            return command.latest_end(timing.max_delay)
        return float(command.time_to_reach(self.depth(self.moves[-1])))

    def command(self, timing: Timing | None = None) -> Command:
        """The command the controller follows (:mod:`peginsert.trigger`): a profile for an
        unguarded program, its phases those of its moves; for a touch-triggered one, as the cell
        reacts (``timing``: the sensor's and the controller's), the guarded command, armed from
        the start of the guarded descent until the longest delay to the reaction before it
        brakes to rest at its end (phases: those before the descent, ``guard``, then the
        crossing's ``chamfer`` until the descent ends, and ``bore``). Under a controller that
        stops on the signal (V+'s ``REACTI``) the crossing starts with the stop, braking from the
        guard's speed at the quill's deceleration, and its moves start from rest where the robot
        stopped (``touch.loc``). The last phase, ``settle``, holds the final depth."""
        a = self.acceleration
        z0 = -self.start_height
        if self.reaction is None:
            profile = _profile(z0, self.moves, a, self.start_height)
            return profile.then(CommandProfile.hold(profile.at(profile.end_time)[0], name=SETTLE))
        r = self.reaction
        if not isinstance(timing, Timing):
            raise ParameterError(
                "timing", timing, "the cell's reaction timing (Scenario.timing): the program reacts to a sensor"
            )
        main = self.moves + r.no_touch
        profile = _profile(z0, main, a, self.start_height)
        ends = [profile.time_to_reach(self.depth(m)) for m in main]
        k = len(self.moves) - 1  # the guarded descent
        t_from = ends[k - 1] if k > 0 else 0.0
        t_to = ends[k]
        # Armed while the descent runs at its speed: until the longest delay to the reaction
        # before it starts braking to rest at its end (a reaction then finds the robot at the
        # guard's speed).
        v_guard = self.moves[k].speed
        arm_until = max(t_to - v_guard / a - timing.max_delay, t_from)
        # Under REACTI the robot first stops, braking over v^2/(2a); touch.loc is where it stops.
        stop = v_guard * v_guard / (2 * a) if timing.stops else 0.0
        crossing = CommandProfile.moves(
            0.0,
            v_guard,
            [stop] * timing.stops + [stop + m.to for m in r.crossing],
            [v_guard] * timing.stops + [m.speed for m in r.crossing],
            [True] * timing.stops + [m.stop for m in r.crossing],
            a,
            v_after=r.finish.speed,
            names=(CROSSING,) * (len(r.crossing) + timing.stops),
        )
        before = [m.phase for m in self.moves[:k]]
        names = tuple(p for i, p in enumerate(before) if i == 0 or p != before[i - 1])
        group_ends = tuple(ends[i] for i in range(k) if i + 1 == k or before[i + 1] != before[i])
        phase_names = names + (GUARD, CROSSING) + FINISH_PHASES
        phase_ends = group_ends + (arm_until, t_to, max(profile.end_time, t_to + 1e-9))
        full = CommandProfile(profile.knots, phase_names, phase_ends)
        return TouchTriggered(full, crossing, t_from, arm_until, r.finish.speed, a, self.depth(r.finish))


def _check_path(where: str, moves: tuple[Move, ...], start: float, *, indexed: bool = True) -> float:
    """The moves of one path, checked under their names (``where[i].to``, ``where[i].speed``):
    finite targets, each below the one before (the first below ``start``), and finite speeds
    > 0. Returns the last target (``start`` for no moves)."""
    last = start
    for i, m in enumerate(moves):
        name = f"{where}[{i}]" if indexed else where
        if not (math.isfinite(m.to) and m.to > last):
            below = f"the previous move's target, {last!r} m" if i else f"{start!r} m"
            raise ParameterError(f"{name}.to", m.to, f"finite and deeper than {below} (m): moves go down")
        if not (math.isfinite(m.speed) and m.speed > 0):
            raise ParameterError(f"{name}.speed", m.speed, "finite and > 0 (m/s)")
        last = m.to
    return last


def _profile(z0: float, moves: tuple[Move, ...], a: float, start_height: float) -> CommandProfile:
    """The profile of a path of moves from rest at depth ``z0``."""
    return CommandProfile.moves(
        z0,
        0.0,
        [m.to - start_height for m in moves],
        [m.speed for m in moves],
        [m.stop for m in moves],
        a,
        names=tuple(m.phase for m in moves),
    )
