"""Reading an Adept V+ program of the subset :func:`~peginsert.vplus.write_vplus` writes back
into a :class:`~peginsert.program.Program` (docs/method.md, "The V+ subset").

The subset: ``.PROGRAM name()`` ... ``.END`` (a main program and a reaction program), ``;``
comments (the header's ``LOCATION`` and ``SIGNAL`` lines define the approach location and the
sensor's signal; a trailing ``[phase]`` names a move's phase), boolean and real assignments,
``SPEED v [MMPS] [ALWAYS]``, ``ACCEL a[, d]``, ``MOVE loc`` (once, to the start) and ``MOVES
SHIFT(loc BY 0, 0, dz)``, ``BREAK``, ``REACTI signal, program`` and ``IGNORE signal``, ``SET loc
= HERE``, ``IF [NOT] flag THEN`` ... ``END``, ``CALL program()`` and ``RETURN``. Anything else,
or any of these used in a way the model does not cover, is a
:class:`~peginsert.errors.ConfigError` naming the line, the instruction and why: never a guess.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from os import PathLike

from peginsert.errors import ConfigError
from peginsert.program import CROSSING, GUARD, Move, Program, Reaction

__all__ = ["read_vplus"]

_NAME = r"[A-Za-z][A-Za-z0-9._]*"
_NUMBER = r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?"
_RE = {
    "program": re.compile(rf"\.PROGRAM\s+({_NAME})\s*\(\s*\)", re.I),
    "end_program": re.compile(r"\.END", re.I),
    "assign": re.compile(rf"({_NAME})\s*=\s*(TRUE|FALSE|{_NUMBER})", re.I),
    "speed": re.compile(rf"SPEED\s+({_NUMBER})(\s+MMPS)?(\s+ALWAYS)?", re.I),
    "accel": re.compile(rf"ACCEL\s+({_NUMBER})(?:\s*,\s*({_NUMBER}))?", re.I),
    "move": re.compile(r"(MOVES?)\s+(.+)", re.I),
    "break": re.compile(r"BREAK", re.I),
    "reacti": re.compile(rf"REACTI\s+(\d+)\s*,\s*({_NAME})", re.I),
    "ignore": re.compile(r"IGNORE\s+(\d+)", re.I),
    "set_here": re.compile(rf"SET\s+({_NAME})\s*=\s*HERE", re.I),
    "if": re.compile(rf"IF\s+(NOT\s+)?({_NAME})\s+THEN", re.I),
    "end": re.compile(r"END", re.I),
    "call": re.compile(rf"CALL\s+({_NAME})\s*\(\s*\)", re.I),
    "return": re.compile(r"RETURN", re.I),
}
_SHIFT = re.compile(rf"SHIFT\s*\(\s*({_NAME})\s+BY\s+({_NUMBER})\s*,\s*({_NUMBER})\s*,\s*({_NUMBER})\s*\)", re.I)
_LOCATION = re.compile(rf"LOCATION\s+({_NAME})\s*:\s*the peg tip\s+({_NUMBER})\s+mm above the hole's top face", re.I)
_SIGNAL = re.compile(r"SIGNAL\s+(\d+)\s*:", re.I)
_TAG = re.compile(r"\[([A-Za-z_][A-Za-z0-9_ ]*)\]")


@dataclass
class _Line:
    number: int
    code: str
    comment: str

    def error(self, source: str | None, why: str) -> ConfigError:
        return ConfigError(f"line {self.number}", self.code, why, source)


@dataclass
class _State:
    """What the main program has set up as it runs."""

    speed_once: float | None = None
    speed_always: float | None = None
    acceleration: float | None = None
    flags: dict[str, bool] = field(default_factory=dict)
    moves: list[Move] = field(default_factory=list)
    started: bool = False
    start: str = ""  # the location the program starts at
    armed: tuple[int, str] | None = None  # (signal, program) while a REACTI is in force
    guard_at: int | None = None  # index of the guarded move
    guard_closed: bool = False  # the guarded move has ended (BREAK) and been ignored
    no_touch: list[Move] | None = None
    flag: str | None = None  # the flag the IF tests


def read_vplus(
    text: str,
    *,
    full_speed: float,
    robot_acceleration: float,
    source: str | PathLike[str] | None = None,
) -> Program:
    """The :class:`~peginsert.program.Program` of a V+ program's text.

    Parameters
    ----------
    text : str
        The program (a main ``.PROGRAM`` and, for a guarded move, its reaction program).
    full_speed : float
        The robot's full quill speed (m/s): what ``SPEED 100`` means.
    robot_acceleration : float
        The robot's quill acceleration (m/s^2): what ``ACCEL 100`` means.
    source : path, optional
        The file, for the messages.

    Raises
    ------
    ConfigError
        On the first line outside the subset, naming its number, the instruction and why.
    """
    src = None if source is None else str(source)
    lines = [_split(i + 1, raw) for i, raw in enumerate(text.splitlines())]
    programs, order = _programs(lines, src)
    if not order:
        raise ConfigError("program", None, "a .PROGRAM name() ... .END block", src)
    locations = {}
    signals = set()
    for ln in lines:
        if m := _LOCATION.search(ln.comment):
            locations[m.group(1)] = float(m.group(2)) / 1e3
        if m := _SIGNAL.search(ln.comment):
            signals.add(int(m.group(1)))
    main = order[0]
    state = _State()
    _run(programs[main], programs, state, locations, signals, full_speed, robot_acceleration, src, [main])
    if not state.started:
        raise ConfigError("program", main, "a MOVE to a location the header defines, then BREAK: the start", src)
    if not state.moves:
        raise ConfigError("program", main, "at least one MOVES after the start", src)
    start_height = locations[state.start]
    acceleration = robot_acceleration if state.acceleration is None else state.acceleration
    if state.guard_at is None:
        if len(order) > 1:
            extra = programs[order[1]][0]
            raise extra.error(src, "a program the main program never reacts to or calls")
        return Program(start_height, acceleration, tuple(state.moves))
    assert state.armed is not None
    guard_sig, reaction_name = state.armed
    crossing, finish = _reaction(programs[reaction_name], state, locations, full_speed, robot_acceleration, src)
    moves = tuple(state.moves)
    if state.no_touch is None:
        last = programs[main][-1]
        raise last.error(
            src,
            f"an IF NOT {state.flag or 'touch.seen'} THEN ... END after the guarded move: what follows without a touch",
        )
    return Program(
        start_height,
        acceleration,
        moves,
        Reaction(guard_sig, tuple(crossing), finish, tuple(state.no_touch)),
    )


def _split(number: int, raw: str) -> _Line:
    code, _, comment = raw.partition(";")
    return _Line(number, code.strip(), comment.strip())


def _programs(lines: list[_Line], src: str | None) -> tuple[dict[str, list[_Line]], list[str]]:
    """The programs' statements by name, in their order in the file."""
    out: dict[str, list[_Line]] = {}
    order: list[str] = []
    current: str | None = None
    for ln in lines:
        if not ln.code:
            continue
        if m := _RE["program"].fullmatch(ln.code):
            if current is not None:
                raise ln.error(src, f".END before another .PROGRAM ({current} is still open)")
            current = m.group(1)
            if current in out:
                raise ln.error(src, f"one program called {current}")
            out[current], order = [], [*order, current]
        elif _RE["end_program"].fullmatch(ln.code):
            if current is None:
                raise ln.error(src, "a .PROGRAM before its .END")
            current = None
        elif current is None:
            raise ln.error(src, "a statement inside a .PROGRAM ... .END block")
        else:
            out[current].append(ln)
    if current is not None:
        raise ConfigError("program", current, f"an .END closing .PROGRAM {current}", src)
    return out, order


def _speed(m: re.Match[str], full_speed: float) -> float:
    value = float(m.group(1))
    return value / 1e3 if m.group(2) else value / 100.0 * full_speed


def _target(
    ln: _Line, text: str, locations: dict[str, float], relative: set[str], src: str | None
) -> tuple[str, float]:
    """``(location, distance below it in m)`` of a MOVES target."""
    if text.upper().startswith("SHIFT") and " BY " not in f" {text.upper()} ":
        raise ln.error(src, "SHIFT(location BY dx, dy, dz): the BY and its three distances")
    m = _SHIFT.fullmatch(text)
    if m is None:
        if re.fullmatch(_NAME, text):
            raise ln.error(src, f"SHIFT({text} BY 0, 0, dz): a move along the quill below a location")
        raise ln.error(src, "a target SHIFT(location BY 0, 0, dz)")
    loc, dx, dy, dz = m.group(1), float(m.group(2)), float(m.group(3)), float(m.group(4))
    if loc not in locations and loc not in relative:
        raise ln.error(
            src,
            f"a location the program or its header defines ({loc} is never defined: a LOCATION line or SET {loc} = HERE)",
        )
    if dx != 0.0 or dy != 0.0:
        raise ln.error(src, "dx = dy = 0: the plan moves along the quill only")
    if not dz <= 0.0:
        raise ln.error(src, "dz <= 0 (mm): moves go down, into the hole")
    return loc, -dz / 1e3


def _run(
    body: list[_Line],
    programs: dict[str, list[_Line]],
    st: _State,
    locations: dict[str, float],
    signals: set[int],
    full_speed: float,
    robot_acceleration: float,
    src: str | None,
    stack: list[str],
) -> None:
    """Run the main program's statements into ``st``."""
    i = 0
    while i < len(body):
        ln = body[i]
        code = ln.code
        if m := _RE["accel"].fullmatch(code):
            st.acceleration = _accel(ln, m, robot_acceleration, src)
        elif m := _RE["assign"].fullmatch(code):
            v = m.group(2).upper()
            if v in ("TRUE", "FALSE"):
                st.flags[m.group(1)] = v == "TRUE"
        elif m := _RE["speed"].fullmatch(code):
            v = _speed(m, full_speed)
            if not v > 0:
                raise ln.error(src, "a speed > 0")
            if m.group(3):
                st.speed_always = v
            else:
                st.speed_once = v
        elif m := _RE["move"].fullmatch(code):
            _move(ln, m, st, locations, full_speed, src)
        elif _RE["break"].fullmatch(code):
            if st.moves:
                last = st.moves[-1]
                st.moves[-1] = Move(last.to, last.speed, True, last.phase)
                if st.guard_at is not None and len(st.moves) - 1 == st.guard_at:
                    st.guard_closed = True
        elif m := _RE["reacti"].fullmatch(code):
            sig, prog = int(m.group(1)), m.group(2)
            if sig not in signals:
                raise ln.error(
                    src, f"a signal the header says the sensor drives (SIGNAL {sig}: ...); {sig} is never driven"
                )
            if prog not in programs:
                raise ln.error(src, f"a reaction program in this file ({prog} is not)")
            if st.guard_at is not None:
                raise ln.error(src, "one guarded move (a second REACTI is not modelled)")
            st.armed = (sig, prog)
        elif m := _RE["ignore"].fullmatch(code):
            sig = int(m.group(1))
            if st.armed is None or st.armed[0] != sig:
                raise ln.error(src, f"IGNORE of the signal a REACTI armed ({sig} is not armed)")
            if st.guard_at is None:
                raise ln.error(src, "a guarded MOVES between REACTI and IGNORE")
            if not st.guard_closed:
                raise ln.error(src, "a BREAK after the guarded move, before IGNORE (the guard ends at rest)")
        elif m := _RE["if"].fullmatch(code):
            i = _if_block(body, i, m, st, locations, full_speed, src)
            continue
        elif m := _RE["call"].fullmatch(code):
            name = m.group(1)
            if name not in programs:
                raise ln.error(src, f"a program in this file ({name} is not)")
            if name in stack:
                raise ln.error(src, f"no recursion ({name} is already running)")
            _run(programs[name], programs, st, locations, signals, full_speed, robot_acceleration, src, [*stack, name])
        elif _RE["return"].fullmatch(code):
            if len(stack) == 1:
                raise ln.error(src, "RETURN only in a called program")
            return
        elif _RE["set_here"].fullmatch(code):
            raise ln.error(src, "SET loc = HERE only in the reaction program")
        else:
            raise ln.error(src, "an instruction of the subset peginsert reads (docs/method.md, 'The V+ subset')")
        i += 1


def _accel(ln: _Line, m: re.Match[str], robot_acceleration: float, src: str | None) -> float:
    a = float(m.group(1))
    d = a if m.group(2) is None else float(m.group(2))
    if a != d:
        raise ln.error(src, "the same acceleration and deceleration (ACCEL a, a): the model has one")
    if not a > 0:
        raise ln.error(src, "ACCEL > 0 (percent)")
    return a / 100.0 * robot_acceleration


def _move(
    ln: _Line, m: re.Match[str], st: _State, locations: dict[str, float], full_speed: float, src: str | None
) -> None:
    kind, target = m.group(1).upper(), m.group(2).strip()
    if kind == "MOVE":
        if st.started:
            raise ln.error(src, "MOVE (joint-interpolated) only to the start; MOVES for the plan's moves")
        if target not in locations:
            raise ln.error(src, f"the start: a location the header defines ({target} is never defined)")
        st.started = True
        st.start = target
        return
    if not st.started:
        raise ln.error(src, "a MOVE to the start location, then BREAK, before the plan's moves")
    if st.guard_closed:
        raise ln.error(src, "no motion after the guarded move but the IF NOT ... THEN block")
    loc, to = _target(ln, target, locations, set(), src)
    to = _below_start(to, loc, st, locations)
    speed = st.speed_once if st.speed_once is not None else st.speed_always
    if speed is None:
        raise ln.error(src, "a SPEED before the motion (its speed is not stated)")
    st.speed_once = None
    if st.moves and to <= st.moves[-1].to:
        raise ln.error(src, f"deeper than the move before ({1e3 * st.moves[-1].to:g} mm): moves go down")
    if st.armed is not None:
        if st.guard_at is not None:
            raise ln.error(src, "one guarded move between REACTI and BREAK")
        st.guard_at = len(st.moves)
        st.moves.append(Move(to, speed, False, GUARD))
        return
    st.moves.append(Move(to, speed, False, _phase(ln, "move")))


def _below_start(to: float, loc: str, st: _State, locations: dict[str, float]) -> float:
    """A distance below header location ``loc`` as one below the start location (m): the same
    number when they are one location."""
    if loc == st.start:
        return to
    return to - locations[loc] + locations[st.start]


def _phase(ln: _Line, default: str) -> str:
    m = _TAG.search(ln.comment)
    return m.group(1).strip() if m else default


def _if_block(
    body: list[_Line],
    i: int,
    m: re.Match[str],
    st: _State,
    locations: dict[str, float],
    full_speed: float,
    src: str | None,
) -> int:
    """The ``IF NOT flag THEN`` block after the guarded move: the no-touch moves. Returns the
    index after its ``END``."""
    ln = body[i]
    if not m.group(1):
        raise ln.error(src, "IF NOT flag THEN: what follows a guarded move that met nothing")
    if not st.guard_closed:
        raise ln.error(src, "IF NOT ... THEN after the guarded move's BREAK and IGNORE")
    if st.no_touch is not None:
        raise ln.error(src, "one IF NOT ... THEN block")
    st.flag = m.group(2)
    if st.flags.get(st.flag) is not False:
        raise ln.error(src, f"a flag set FALSE before the guarded move ({st.flag} is not)")
    moves: list[Move] = []
    speed: float | None = None
    last_to = st.moves[-1].to
    j = i + 1
    while j < len(body) and not _RE["end"].fullmatch(body[j].code):
        b = body[j]
        if mm := _RE["speed"].fullmatch(b.code):
            speed = _speed(mm, full_speed)
        elif mm := _RE["move"].fullmatch(b.code):
            if mm.group(1).upper() != "MOVES":
                raise b.error(src, "MOVES inside the block")
            loc, to = _target(b, mm.group(2).strip(), locations, set(), src)
            to = _below_start(to, loc, st, locations)
            if speed is None:
                raise b.error(src, "a SPEED before the motion (its speed is not stated)")
            if to <= last_to:
                raise b.error(src, "deeper than the guarded move's end: moves go down")
            moves.append(Move(to, speed, False, _phase(b, "bore")))
            speed, last_to = None, to
        elif _RE["break"].fullmatch(b.code):
            if moves:
                moves[-1] = Move(moves[-1].to, moves[-1].speed, True, moves[-1].phase)
        else:
            raise b.error(src, "SPEED, MOVES or BREAK inside the IF NOT ... THEN block")
        j += 1
    if j == len(body):
        raise ln.error(src, "an END closing the IF block")
    if not moves or not moves[-1].stop:
        raise ln.error(src, "moves to the final depth ending with BREAK inside the block")
    st.no_touch = moves
    return j + 1


def _reaction(
    body: list[_Line],
    st: _State,
    locations: dict[str, float],
    full_speed: float,
    robot_acceleration: float,
    src: str | None,
) -> tuple[list[Move], Move]:
    """The reaction program: the flag set, the signal ignored, the touch location recorded,
    the crossing relative to it, the move to the final depth at rest, RETURN."""
    relative: set[str] = set()
    crossing: list[Move] = []
    finish: Move | None = None
    speed: float | None = None
    returned = False
    for ln in body:
        code = ln.code
        if returned:
            raise ln.error(src, "nothing after RETURN")
        if m := _RE["assign"].fullmatch(code):
            if m.group(1) != st.flag or m.group(2).upper() != "TRUE":
                raise ln.error(src, f"{st.flag} = TRUE: the flag the main program tests")
        elif m := _RE["ignore"].fullmatch(code):
            if st.armed is None or int(m.group(1)) != st.armed[0]:
                raise ln.error(src, "IGNORE of the signal the reaction answers")
        elif m := _RE["set_here"].fullmatch(code):
            relative.add(m.group(1))
        elif m := _RE["speed"].fullmatch(code):
            if m.group(3):
                raise ln.error(src, "SPEED without ALWAYS in the reaction (each move states its speed)")
            speed = _speed(m, full_speed)
        elif m := _RE["accel"].fullmatch(code):
            a = _accel(ln, m, robot_acceleration, src)
            if a != (st.acceleration if st.acceleration is not None else robot_acceleration):
                raise ln.error(src, "the main program's acceleration (one acceleration per program)")
        elif m := _RE["move"].fullmatch(code):
            if m.group(1).upper() != "MOVES":
                raise ln.error(src, "MOVES in the reaction")
            if finish is not None:
                raise ln.error(src, "nothing after the move to the final depth but BREAK and RETURN")
            loc, to = _target(ln, m.group(2).strip(), locations, relative, src)
            if speed is None:
                raise ln.error(src, "a SPEED before the motion (its speed is not stated)")
            if loc in relative:
                if crossing and to <= crossing[-1].to:
                    raise ln.error(src, "deeper than the move before: moves go down")
                crossing.append(Move(to, speed, False, CROSSING))
            else:
                if not crossing:
                    raise ln.error(src, "the crossing's moves, relative to SET loc = HERE, before the final move")
                finish = Move(_below_start(to, loc, st, locations), speed, False, "bore")
            speed = None
        elif _RE["break"].fullmatch(code):
            if finish is None:
                raise ln.error(
                    src, "BREAK only after the move to the final depth (the crossing is one continuous path)"
                )
            finish = Move(finish.to, finish.speed, True, finish.phase)
        elif _RE["return"].fullmatch(code):
            returned = True
        else:
            raise ln.error(
                src, "an instruction of the reaction: the flag, IGNORE, SET loc = HERE, SPEED, MOVES, BREAK, RETURN"
            )
    if finish is None or not finish.stop:
        where = body[-1] if body else _Line(0, "", "")
        raise where.error(src, "a move to the final depth (below the approach location) ending with BREAK")
    if not returned:
        raise body[-1].error(src, "RETURN at the end of the reaction")
    return crossing, finish
