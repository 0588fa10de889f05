"""Touch-triggered motions (docs/method.md, "Touch-triggered insertion"): where the guarded
descent runs, how fast it may go, the post-touch crossing profiles, the force margin measured
along the crossing, and the design of a touch-triggered plan on a set of parts (the nominal
part for ``peginsert plan``, a design sample of the population for the robust plan).

A touch-triggered plan is: the full-speed approach, slowing to the guard speed at the stand-off;
the guarded descent at that speed (:mod:`peginsert.planner.guard`); on a detected touch, when the
controller reacts (and, under V+, once the robot has stopped), the post-touch crossing anchored
there, then the move at the bore speed to the final depth. The crossing is a
speed along the post-touch descent, ``v(r)``: constant (the segments form), or following the
force margin the parts leave at each depth, ``v(r) = v_min + gain * margin(r)`` (the varying
form): fast where the parts are far from the limit, slow where the arm has yielded most of its
correction and its spring force nears the limit.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from peginsert.insertion import SCENARIO_COLUMNS
from peginsert.planner.contact_depth import contact_depths
from peginsert.planner.guard import guard_speed_limit
from peginsert.planner.resolved import simulate_resolved
from peginsert.planner.search import fastest_meeting
from peginsert.planner.settings import SETTINGS
from peginsert.planner.verify import react_times, verify_rows
from peginsert.program import CROSSING, GUARD, TOUCH_SIGNAL, Move, Program, Reaction, program_distance, program_speed
from peginsert.scenario import Scenario
from peginsert.trigger import TouchTriggered

__all__ = [
    "TOUCH_FORMS",
    "TOUCH_PHASES",
    "ForceMargin",
    "GuardWindow",
    "TouchDesign",
    "crossing_moves",
    "design_touch_plan",
    "guarded_command",
    "guarded_program",
    "margin_envelope",
    "piece_speeds",
    "sampled_force",
]

#: Phases of a touch-triggered motion.
TOUCH_PHASES = ("approach", "guard", "chamfer", "bore", "settle")
#: The post-touch crossing forms: a force-margin speed profile, or one constant speed.
TOUCH_FORMS = ("varying", "segments")


@dataclass(frozen=True)
class GuardWindow:
    """Where a guarded descent runs, in the command's depths (m).

    Attributes
    ----------
    standoff_depth : float
        The approach slows to the guard speed here, above every contact.
    no_touch_depth : float
        The deepest touch, with a margin: a part not touched by then enters without touching,
        and the no-touch branch goes on to the final depth (the armed window runs on until a
        touch here has been detected and reacted to).
    descent : float
        The post-touch descent the crossing covers: the deepest crossing end below the contact,
        plus the quill's compression at the force limit and a margin.
    crossing_end_depth : float
        By this depth every part has crossed its chamfer: the deepest crossing end, with a
        margin.
    bore_entry_depth : float
        Where an unguarded plan's crossing ends and its bore may speed up: the crossing end
        depth plus the quill's compression at the force limit. A command leads its peg by the
        quill's compression under the contact force; a bore begun at the crossing end itself
        would accelerate the parts that end deepest into their chamfer's edge.
    """

    standoff_depth: float
    no_touch_depth: float
    descent: float
    crossing_end_depth: float
    bore_entry_depth: float

    @classmethod
    def nominal(cls, s: Scenario) -> GuardWindow:
        """For the scenario's own part: the guard from its stand-off above the top face (where
        contact could first happen if the part were not where it is said to be)."""
        return cls._of(s, np.array([s.contact_depth]), np.array([s.crossing_end]), s.standoff_depth)

    @classmethod
    def of_rows(cls, s: Scenario, rows: NDArray[np.float64]) -> GuardWindow:
        """For parts given as scenario rows (N, 15): the stand-off above the earliest contact
        of the captured ones, less the margin."""
        contact, end = contact_depths(rows)
        keep = np.isfinite(contact)
        if not keep.any():
            return cls.nominal(s)
        return cls._of(s, contact[keep], end[keep], float(np.min(contact[keep])) - SETTINGS.touch_margin)

    @classmethod
    def _of(cls, s: Scenario, contact: NDArray[np.float64], end: NDArray[np.float64], standoff: float) -> GuardWindow:
        margin = SETTINGS.touch_margin
        compression = s.force_limit / s.robot.quill_stiffness
        descent = float(np.max(end - contact)) + compression + margin
        crossing_end = float(np.max(end)) + margin
        return cls(float(standoff), float(np.max(contact)) + margin, descent, crossing_end, crossing_end + compression)


def guarded_program(
    s: Scenario, window: GuardWindow, v_guard: float, crossing: tuple[Move, ...], v_bore: float
) -> Program:
    """The touch-triggered program: from rest at the start height, full speed to the stand-off,
    slowing there to ``v_guard`` (m/s); the guarded descent at ``v_guard`` to the no-touch depth,
    ending at rest (a touch armed over it); without a touch, ``v_bore`` to the final depth; on a
    touch, ``crossing`` (moves below where the reaction finds the robot) and ``v_bore`` to the
    final depth, at rest. Speeds and distances are the program's own (rounded as it writes them)."""
    assert s.sensor is not None and s.timing is not None
    delay = s.timing.max_delay
    v_full = s.robot.quill_full_speed
    v_guard = program_speed(v_guard, v_full)
    v_bore = program_speed(v_bore, v_full)
    start = program_distance(s.start_height)
    to_so = program_distance(window.standoff_depth + s.start_height)
    # The guard runs on past the deepest touch until its detection (a sample period) and the
    # reaction (the longest delay) have come while it still runs at its speed, and leaves the
    # armed window at least one delay long.
    run_on = v_guard * (s.sensor.sample_period + delay) + v_guard * v_guard / (2 * s.robot.quill_acceleration)
    z_nt = max(window.no_touch_depth + run_on, window.standoff_depth + v_guard * 2 * delay)
    to_nt = max(program_distance(z_nt + s.start_height), program_distance(to_so + 1e-6))
    to_end = max(program_distance(s.insertion_depth + s.start_height), program_distance(to_nt + 1e-6))
    moves = (Move(to_so, v_full, False, "approach"), Move(to_nt, v_guard, True, GUARD))
    finish = Move(to_end, v_bore, True, "bore")
    reaction = Reaction(TOUCH_SIGNAL, crossing, finish, (finish,))
    return Program(start, s.robot.quill_acceleration, moves, reaction)


def guarded_command(
    s: Scenario, window: GuardWindow, v_guard: float, crossing: tuple[Move, ...], v_bore: float
) -> tuple[TouchTriggered, float]:
    """:func:`guarded_program`'s command and the profile time at which its verification starts
    (the guard's, :meth:`~peginsert.program.Program.window_start`)."""
    command = guarded_program(s, window, v_guard, crossing, v_bore).command(s.timing)
    assert isinstance(command, TouchTriggered)
    return command, command.arm_from


def crossing_moves(
    s: Scenario, r: NDArray[np.float64], v: NDArray[np.float64], pieces: int | None = None
) -> tuple[Move, ...]:
    """The post-touch crossing that moves at most at speed ``v[i]`` (m/s) at descent ``r[i]`` (m,
    from 0 to the window's descent), as ``pieces`` moves (default
    :data:`~peginsert.planner.settings.PlannerSettings.crossing_pieces`; one for a constant
    speed) of equal descent, each at the slowest speed ``v`` asks for over it (no slower than
    ``SETTINGS.slowest_crossing``): a continuous path below where the reaction finds the robot,
    phase ``chamfer``. Starting at the guard's speed, the first move slows down to its own at the
    quill's acceleration (so it may run above ``v`` at its start)."""
    v_full = s.robot.quill_full_speed
    moves: list[Move] = []
    for hi, speed in piece_speeds(r, v, pieces):
        to = program_distance(hi)
        if moves and to <= moves[-1].to:
            continue
        moves.append(Move(to, program_speed(speed, v_full), False, CROSSING))
    return tuple(moves)


def piece_speeds(
    r: NDArray[np.float64], v: NDArray[np.float64], pieces: int | None = None
) -> list[tuple[float, float]]:
    """A speed limit ``v[i]`` (m/s) along a path ``r[i]`` (m, increasing) as ``pieces`` pieces of
    equal length (default ``SETTINGS.crossing_pieces``; one where ``v`` is constant), each at the
    slowest speed ``v`` asks for over it, interpolated at its ends, and no slower than
    ``SETTINGS.slowest_crossing``: ``[(end of the piece, its speed), ...]``."""
    r = np.asarray(r, dtype=np.float64)
    v = np.maximum(np.asarray(v, dtype=np.float64), SETTINGS.slowest_crossing)
    k = 1 if np.ptp(v) == 0 else (SETTINGS.crossing_pieces if pieces is None else pieces)
    bounds = np.linspace(float(r[0]), float(r[-1]), k + 1)
    out: list[tuple[float, float]] = []
    for lo, hi in zip(bounds[:-1], bounds[1:], strict=True):
        inside = (r >= lo) & (r <= hi)
        speeds = np.concatenate([v[inside], np.interp([lo, hi], r, v)])
        out.append((float(hi), float(np.min(speeds))))
    return out


@dataclass(frozen=True)
class ForceMargin:
    """The force margin parts leave along the post-touch descent.

    Attributes
    ----------
    descent : ndarray, shape (M,)
        Depth of the command below its depth at the reaction (m), 0 to the window's descent.
    margin_n : ndarray, shape (M,)
        At each descent, the least ``limit - force`` over the kept parts still on their chamfer
        (N), measured in a slow calibration crossing; beyond the last of them, its last value.
    kept_fraction : float
        The fraction of the parts kept: those whose largest calibration force was not among the
        highest ``1 - kept_fraction`` (the parts a design at that success may give up).
    """

    descent: NDArray[np.float64]
    margin_n: NDArray[np.float64]
    kept_fraction: float


def measure_margin(
    s: Scenario, rows: NDArray[np.float64], keys: NDArray[np.uint64], window: GuardWindow, v_guard: float, keep: float
) -> ForceMargin:
    """Run the parts through a calibration crossing (constant ``calibration_speed`` after the
    touch) and tabulate the force margin along the descent (see :class:`ForceMargin`)."""
    r = np.linspace(0.0, window.descent, SETTINGS.margin_grid)
    crossing = crossing_moves(s, r, np.full(r.shape, SETTINGS.calibration_speed))
    command, start = guarded_command(s, window, v_guard, crossing, SETTINGS.gentle_fraction * s.robot.quill_full_speed)
    assert s.sensor is not None and s.timing is not None
    latest = command.arm_until + s.timing.max_delay + command.crossing.end_time
    batch = simulate_resolved(
        s,
        rows,
        [command.window(start)],
        sensor=s.sensor,
        case_keys=keys,
        duration=latest - start + 1e-3,
        sample_every=10,
    )
    force = sampled_force(batch, s)
    _, end = contact_depths(rows)
    react = react_times(s, batch.detect_time, keys)
    # The crossing's moves start where the reaction finds the robot: under a controller that
    # stops first, where it has stopped.
    stop = command.guard_speed**2 / (2 * s.robot.quill_acceleration) if s.timing.stops else 0.0
    limit = s.force_limit
    per_part = np.full((len(rows), r.size), np.nan)
    for i in np.flatnonzero(np.isfinite(react) & (batch.status == 0)):
        after = batch.t >= react[i]
        anchor = np.interp(react[i], batch.t, batch.depth_cmd[i]) + stop
        on = after & (batch.depth[i] < end[i] - 1e-6)
        if not on.any():
            continue
        ri = batch.depth_cmd[i][on] - anchor
        fi = np.maximum.accumulate(force[i][on])
        inside = r <= ri[-1]
        per_part[i, inside] = np.interp(r[inside], ri, fi)
    margin, kept = margin_envelope(per_part, limit, keep)
    return ForceMargin(r, margin, kept)


def margin_envelope(per_part: NDArray[np.float64], limit: float, keep: float) -> tuple[NDArray[np.float64], float]:
    """The force margin a set of parts leaves along a path, from ``per_part`` (N, M): each part's
    force (its running peak, N) at the path's ``M`` points while it is on its chamfer, NaN
    elsewhere. The parts whose largest force is above the ``keep`` quantile of those measured are
    dropped (a design at that success may give them up); at each point the margin is the least
    ``limit - force`` of the others still on their chamfer there, beyond the last of them its last
    value, ``limit`` where none is, never below 0. Returns the margin (M,) and the fraction kept."""
    worst = np.nanmax(np.where(np.isnan(per_part), -np.inf, per_part), axis=1)
    measured = np.isfinite(worst)
    m = per_part.shape[1]
    if not measured.any():
        return np.full(m, limit), 1.0
    cut = np.quantile(worst[measured], keep)
    kept = measured & (worst <= cut)
    margin = np.nanmin(np.where(kept[:, None] & np.isfinite(per_part), limit - per_part, np.inf), axis=0)
    last = np.flatnonzero(np.isfinite(margin))
    margin = np.where(np.arange(m) > last[-1], margin[last[-1]], margin) if last.size else np.full(m, limit)
    margin = np.where(np.isfinite(margin), margin, limit)
    return np.maximum(margin, 0.0), float(np.mean(kept[measured]))


def sampled_force(batch: object, s: Scenario) -> NDArray[np.float64]:
    """The sampled force of the scenario's limit kind (resultant, axial or lateral; N), shape
    (N, S) of a batch run with samples."""
    f = np.asarray(batch.force_hand, dtype=np.float64)  # type: ignore[attr-defined]
    if s.force_limit_kind == "resultant":
        return np.asarray(np.linalg.norm(f, axis=2), dtype=np.float64)
    if s.force_limit_kind == "axial":
        return np.asarray(np.abs(f[:, :, 2]), dtype=np.float64)
    # lateral; "normal" is bounded by the resultant
    return np.asarray(np.hypot(f[:, :, 0], f[:, :, 1]), dtype=np.float64)


@dataclass(frozen=True)
class TouchDesign:
    """A touch-triggered plan designed on a set of parts.

    Attributes
    ----------
    form : {"varying", "segments"}
        The crossing's form.
    command : TouchTriggered or None
        The plan (None if no candidate met the request).
    window_start : float
        Profile time from which its verification runs (s): just before the guard.
    cycle_time_s : float
        Its latest end (s): a touch at the end of the armed window.
    guard_speed : float
        Speed of the guarded descent (m/s).
    window : GuardWindow
        Where it runs.
    gain : float
        The varying form's margin gain (m/s per N; NaN for segments).
    crossing_speed : float
        The segments form's crossing speed (m/s; NaN for varying).
    bore_speed : float
        Speed of the move to the final depth (m/s).
    success : float
        Fraction of the design parts inserted by the whole plan.
    margin : ForceMargin or None
        The measured margin (varying form).
    tried : list of (str, float, float)
        Every candidate tried: (what was searched, its value, the success fraction).
    program : Program or None
        The controller program of ``command`` (what an export writes).
    """

    form: str
    command: TouchTriggered | None
    window_start: float
    cycle_time_s: float
    guard_speed: float
    window: GuardWindow
    gain: float
    crossing_speed: float
    bore_speed: float
    success: float
    margin: ForceMargin | None = None
    tried: list[tuple[str, float, float]] = field(default_factory=list)
    program: Program | None = None


def design_touch_plan(
    s: Scenario,
    rows: NDArray[np.float64],
    keys: NDArray[np.uint64],
    target: float,
    *,
    form: str = "varying",
    window: GuardWindow | None = None,
    v_guard: float | None = None,
    threads: int | None = None,
) -> TouchDesign:
    """The fastest touch-triggered plan of ``form`` whose success on the parts ``rows`` (their
    noise keyed by ``keys``) is at least ``target``: the crossing searched with a gentle bore,
    judged where the crossing ends, 10 ms after it (for the varying form, the margin gain, after
    measuring the margin; for segments, the crossing speed), then the bore speed with the whole
    plan verified; each part judged at its own end (:func:`~peginsert.planner.verify.verify_rows`). ``window`` defaults to the parts' own (:meth:`GuardWindow.of_rows`),
    ``v_guard`` to the largest whose stop (:func:`~peginsert.planner.guard.stop_force`, on the
    stiffest contact among the parts) stays within ``guard_force_fraction`` of the limit (and
    full speed)."""
    assert s.sensor is not None, "a touch-triggered plan needs the scenario's sensor"
    v_full = s.robot.quill_full_speed
    window = GuardWindow.of_rows(s, rows) if window is None else window
    if v_guard is None:
        stiffest = float(np.max(rows[:, SCENARIO_COLUMNS.index("contact_stiffness")]))
        v_guard = min(guard_speed_limit(s, SETTINGS.guard_force_fraction * s.force_limit, stiffest), v_full)
    v_guard = program_speed(v_guard, v_full)  # as the program runs it
    gentle = SETTINGS.gentle_fraction * v_full
    r = np.linspace(0.0, window.descent, SETTINGS.margin_grid)
    tried: list[tuple[str, float, float]] = []
    margin = (
        measure_margin(s, rows, keys, window, v_guard, min(1.0, 0.5 * (1.0 + target))) if form == "varying" else None
    )

    def crossing_of(x: float) -> tuple[Move, ...]:
        if margin is None:
            return crossing_moves(s, r, np.full(r.shape, x))
        return crossing_moves(s, margin.descent, SETTINGS.slowest_crossing + x * margin.margin_n)

    def success(x: float, v_bore: float, idx: NDArray[np.intp] | None, *, whole: bool, what: str) -> NDArray[np.bool_]:
        command, start = guarded_command(s, window, v_guard, crossing_of(x), v_bore)
        assert s.timing is not None
        cycle = command.latest_end(s.timing.max_delay)
        # A crossing is judged where each part's ends, after a short hold: a part still on its
        # chamfer lags its command there.
        sel = slice(None) if idx is None else idx
        v = verify_rows(
            s, rows[sel], keys[sel], command, start, cycle, crossing_only=not whole, abort=True, threads=threads
        )
        ok = v.inserted
        tried.append((what, x if what != "bore" else v_bore, float(np.mean(ok)) if idx is None else math.nan))
        return ok

    lo, hi = SETTINGS.gain_bounds if margin is not None else (SETTINGS.slowest_crossing, v_full)
    what = "gain" if margin is not None else "crossing speed"
    crossing = fastest_meeting(
        lambda x, idx: success(x, gentle, idx, whole=False, what=what), len(rows), lo, hi, target
    )
    failed = TouchDesign(
        form, None, math.nan, math.nan, v_guard, window, math.nan, math.nan, math.nan, 0.0, margin, tried, None
    )
    if crossing is None:
        return failed
    x = crossing[0]
    bore = fastest_meeting(
        lambda v, idx: success(x, v, idx, whole=True, what="bore"), len(rows), gentle, v_full, target
    )
    if bore is None:
        return failed
    v_bore, achieved = bore
    program = guarded_program(s, window, v_guard, crossing_of(x), v_bore)
    command = program.command(s.timing)
    assert isinstance(command, TouchTriggered)
    start = program.window_start(s.timing)
    cycle = program.cycle_time(s.timing)
    gain, v_cross = (
        (x, math.nan)
        if margin is not None
        else (math.nan, program.reaction.crossing[0].speed if program.reaction else x)
    )
    return TouchDesign(
        form,
        command,
        start,
        cycle,
        v_guard,
        window,
        gain,
        v_cross,
        command.finish_speed,
        achieved,
        margin,
        tried,
        program,
    )
