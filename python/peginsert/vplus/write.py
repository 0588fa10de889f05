"""Writing a :class:`~peginsert.program.Program` as an Adept V+ program."""

from __future__ import annotations

import re
import textwrap
from collections.abc import Sequence

from peginsert.errors import ParameterError
from peginsert.program import TOUCH_SIGNAL, Move, Program, distance_text, speed_text

__all__ = ["APPROACH", "SOURCES", "TOUCH_LOCATION", "TOUCH_SIGNAL", "write_vplus"]

#: The location every absolute move is relative to, and the one a reaction records.
APPROACH = "hole.approach"
TOUCH_LOCATION = "touch.loc"
#: The flag the reaction sets.
TOUCH_FLAG = "touch.seen"
#: The reaction program's name.
REACTION = "touched"
#: Where the syntax and its meaning come from (cited in every program's header).
SOURCES = (
    "V+ Language Reference Guide (Adept): SPEED (SPEED n: n % of normal full speed; SPEED v MMPS: the",
    "tool tip's linear speed in mm/s; without ALWAYS, for the next motion only), ACCEL (percent of the",
    "maximum acceleration and deceleration), MOVES (a straight-line motion), SHIFT(t BY dx, dy, dz) (adds",
    "to the X, Y, Z components, mm), BREAK (waits until the motion is complete, ending the continuous",
    "path), REACTI and IGNORE (a reaction to a signal, and its end), SET loc = HERE (the current",
    "location). V+ Language User's Guide: program format (.PROGRAM name(), ';' comments, .END), forward",
    "processing (a motion instruction returns as its motion starts), reactions (REACTI calls its",
    "program as CALL does; RETURN resumes the interrupted program).",
)

_NAME = re.compile(r"[A-Za-z][A-Za-z0-9._]{0,14}")


def write_vplus(
    program: Program,
    *,
    full_speed: float,
    robot_acceleration: float,
    header: Sequence[str] = (),
    name: str = "peg_insert",
    sensor_line: str = "",
) -> str:
    """The V+ text of ``program``: ``.PROGRAM name()`` to ``.END`` (and, for a touch-triggered
    program, its reaction program), newline-terminated.

    Parameters
    ----------
    program : Program
        What to write; every number is written so that :func:`~peginsert.vplus.read_vplus` reads
        it back exactly.
    full_speed : float
        The robot's full quill speed (m/s): what ``SPEED 100`` means.
    robot_acceleration : float
        The robot's quill acceleration (m/s^2): what ``ACCEL 100`` means.
    header : sequence of str
        Comment lines for the top (the plan's form, verdict and cell), without the ``;``.
    name : str, default "peg_insert"
        The program's name: a letter, then up to 14 letters, digits, ``.`` or ``_``.
    sensor_line : str
        What the touch signal means (its force and threshold), for a touch-triggered program.
    """
    if not isinstance(name, str) or not _NAME.fullmatch(name):
        raise ParameterError("name", name, "a V+ program name: a letter, then up to 14 letters, digits, '.' or '_'")
    if program.acceleration != robot_acceleration:
        raise ParameterError(
            "program.acceleration",
            program.acceleration,
            f"the robot's quill acceleration, {robot_acceleration!r} m/s^2",
        )
    lines = [f".PROGRAM {name}()"]
    for h in header:
        lines += [f"; {w}" for w in textwrap.wrap(h, 94)] or [";"]
    lines += [
        ";",
        f"; LOCATION {APPROACH}: the peg tip {distance_text(program.start_height)} mm above the hole's top face,",
        ";     centred and aligned over the hole as the robot believes it (world z up; on a SCARA the quill",
        ";     is vertical, so SHIFT's z is the insertion axis). Define it before running.",
        f"; SPEED 100 = {1e3 * full_speed:g} mm/s and ACCEL 100 = {robot_acceleration:g} m/s^2 along the quill: set the",
        ";     controller's to match, and the monitor speed to 100.",
    ]
    if program.reaction is not None:
        lines += [
            f"; SIGNAL {program.reaction.signal}: the wrist force sensor's threshold output, {sensor_line or 'on at a touch'};",
            f";     change {program.reaction.signal} to your wiring.",
        ]
    lines += [";", "; Syntax relied on:", *[f";   {s}" for s in SOURCES], ""]
    lines += ["    ACCEL 100, 100"]
    if program.reaction is not None:
        lines += [f"    {TOUCH_FLAG} = FALSE"]
    lines += [
        f"    MOVE {APPROACH}                ; to the start",
        "    BREAK                            ; at rest: t = 0",
    ]
    moves = program.moves
    for k, m in enumerate(moves):
        if program.reaction is not None and k == len(moves) - 1:
            lines += ["", f"    REACTI {program.reaction.signal}, {REACTION}"]
        lines += _move_lines(m, APPROACH, full_speed, k + 1)
    if program.reaction is not None:
        r = program.reaction
        lines += [
            f"    IGNORE {r.signal}",
            f"    IF NOT {TOUCH_FLAG} THEN           ; no touch: the peg entered without one",
        ]
        for m in r.no_touch:
            lines += ["    " + x for x in _move_lines(m, APPROACH, full_speed, None)]
        lines += ["    END"]
    lines += ["", "    ; Inserted. Release the peg and depart: not part of the plan.", ".END", ""]
    if program.reaction is not None:
        r = program.reaction
        lines += [
            f".PROGRAM {REACTION}()",
            f"; The reaction to the touch signal (REACTI {r.signal}): the crossing from where the robot is, then the bore.",
            f"    {TOUCH_FLAG} = TRUE",
            f"    IGNORE {r.signal}",
            f"    SET {TOUCH_LOCATION} = HERE",
        ]
        for k, m in enumerate(r.crossing):
            lines += _move_lines(m, TOUCH_LOCATION, full_speed, k + 1)
        lines += _move_lines(r.finish, APPROACH, full_speed, len(r.crossing) + 1)
        lines += ["    RETURN", ".END", ""]
    return "\n".join(lines)


def _move_lines(m: Move, location: str, full_speed: float, number: int | None) -> list[str]:
    """``SPEED`` and ``MOVES`` (and ``BREAK``) of one move; the trailing ``[phase]`` names its
    phase for the reader."""
    head = (
        []
        if number is None
        else [f"    ; {number}. {m.phase}: {1e3 * m.to:.4f} mm below {location} at {1e3 * m.speed:.4g} mm/s"]
    )
    out = head + [
        f"    SPEED {speed_text(m.speed, full_speed)}",
        f"    MOVES SHIFT({location} BY 0, 0, -{distance_text(m.to)})   ; [{m.phase}]",
    ]
    if m.stop:
        out.append("    BREAK")
    return out
