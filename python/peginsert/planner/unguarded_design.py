"""The unguarded varying-speed plan designed on a set of parts (docs/method.md, "The robust
plans"): for a cell without a sensor, a commanded speed that varies with the commanded depth
over the window in which the parts meet and cross their chamfers.

Without a sensor the robot does not know when its part touches; it knows only, from the
geometry of the design parts, the window of commanded depths in which they do: from the stand-off
above the earliest contact to the bore entry below the deepest crossing end
(:class:`~peginsert.planner.touch.GuardWindow`). The plan is the full-speed approach to the
stand-off, a continuous path of ``crossing_pieces`` constant-speed moves to the bore entry,
and the bore at one speed. The crossing's speed follows the force margin the parts leave at each
commanded depth, ``v(z) = max(v_floor, v_min + gain * margin(z))``: the margin measured once, in a slow calibration run
of every part through the window, as the least ``limit - force`` over the parts on their chamfer
at that depth (the highest-force parts a design at the target may give up excluded); the one gain
is then the largest whose plan meets the target on the parts (the monotone search of
:func:`~peginsert.planner.search.fastest_meeting`: a larger gain is nowhere slower), and the
bore speed after it. ``v_min`` is ``SETTINGS.slowest_crossing``; with ``v_floor`` the
constant-speed-segment plan's crossing speed, that plan is the gain-0 member of the family, and
the design falls back to it when no gain meets the target.

It assumes what the touch-triggered design does: a part's force at a commanded depth grows with
speed, so a speed set from a slow run's margin is searched, not trusted (every candidate is
simulated on the parts); and the parts' window is the population's (a part outside it meets a
crossing speed chosen for others).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from peginsert.planner.contact_depth import contact_depths
from peginsert.planner.motions import command_of, program_moves, scenario_program
from peginsert.planner.resolved import simulate_resolved
from peginsert.planner.search import fastest_meeting
from peginsert.planner.settings import SETTINGS
from peginsert.planner.touch import GuardWindow, margin_envelope, piece_speeds, sampled_force
from peginsert.planner.verify import verify_rows
from peginsert.profile import CommandProfile
from peginsert.program import Program
from peginsert.scenario import Scenario

__all__ = ["DepthMargin", "VaryingDesign", "design_varying_plan", "measure_depth_margin", "pieces_program"]


@dataclass(frozen=True)
class DepthMargin:
    """The force margin parts leave along the commanded depth of an unguarded crossing.

    Attributes
    ----------
    depth : ndarray, shape (M,)
        Command depths (m), from the window's stand-off to its bore entry.
    margin_n : ndarray, shape (M,)
        At each, the least ``limit - force`` (N) over the kept parts on their chamfer there in a
        calibration run at ``SETTINGS.calibration_speed``, each part's force its running peak.
    kept_fraction : float
        The fraction of the parts kept (see :func:`~peginsert.planner.touch.margin_envelope`).
    """

    depth: NDArray[np.float64]
    margin_n: NDArray[np.float64]
    kept_fraction: float


@dataclass(frozen=True)
class VaryingDesign:
    """An unguarded varying-speed plan designed on a set of parts.

    Attributes
    ----------
    command : CommandProfile or None
        The plan (None if no candidate met the target).
    window_start, cycle_time_s : float
        Profile time from which it is verified (the approach's stop) and its end (s).
    window : GuardWindow
        Where its crossing runs.
    gain : float
        The margin gain (m/s per N; 0 for the fallback to the floor speed).
    floor_speed : float
        The crossing's floor speed ``v_floor`` (m/s).
    crossing_speeds : tuple of float
        The crossing pieces' speeds, as the program runs them (m/s).
    bore_speed : float
        The bore's speed (m/s).
    success : float
        Fraction of the design parts the whole plan inserts.
    margin : DepthMargin
        The measured margin.
    tried : list of (str, float, float)
        Every candidate: what was searched, its value, the success fraction (NaN where only the
        parts in doubt were simulated).
    program : Program or None
        The controller program of ``command``.
    """

    command: CommandProfile | None
    window_start: float
    cycle_time_s: float
    window: GuardWindow
    gain: float
    floor_speed: float
    crossing_speeds: tuple[float, ...]
    bore_speed: float
    success: float
    margin: DepthMargin
    tried: list[tuple[str, float, float]] = field(default_factory=list)
    program: Program | None = None


def pieces_program(s: Scenario, window: GuardWindow, pieces: list[tuple[float, float]], v_bore: float) -> Program:
    """The approach at full speed to the window's stand-off, stopping; ``pieces`` ``[(end depth
    (m), speed (m/s)), ...]`` as one continuous path to the last end (phase ``touch`` for the
    first, ``chamfer`` after), stopping there; ``v_bore`` to the final depth."""
    depths = [window.standoff_depth, *(z for z, _ in pieces), s.insertion_depth]
    speeds = [s.robot.quill_full_speed, *(v for _, v in pieces), v_bore]
    k = len(pieces)
    stops = [True, *[False] * (k - 1), True, True]
    phases = ["approach", "touch", *["chamfer"] * (k - 1), "bore"]
    if k == 1:  # a single piece: its phase is the chamfer's
        phases[1] = "chamfer"
    return scenario_program(s, program_moves(s, depths, speeds, stops, phases))


def measure_depth_margin(
    s: Scenario,
    rows: NDArray[np.float64],
    keys: NDArray[np.uint64],
    window: GuardWindow,
    keep: float,
    threads: int | None = None,
) -> DepthMargin:
    """Run the parts ``rows`` (N, 15) through the window at ``SETTINGS.calibration_speed`` and
    tabulate the force margin along the commanded depth (see :class:`DepthMargin`), dropping
    the parts above the ``keep`` quantile of the peak force."""
    z = np.linspace(window.standoff_depth, window.bore_entry_depth, SETTINGS.margin_grid)
    gentle = SETTINGS.gentle_fraction * s.robot.quill_full_speed
    program = pieces_program(s, window, [(window.bore_entry_depth, SETTINGS.calibration_speed)], gentle)
    command, start = command_of(program), program.window_start()
    batch = simulate_resolved(
        s,
        rows,
        [command.window(start)],
        case_keys=keys,
        duration=command.time_to_reach(window.bore_entry_depth) - start + 1e-3,
        sample_every=10,
        threads=threads,
    )
    force = sampled_force(batch, s)
    _, end = contact_depths(rows)
    per_part = np.full((len(rows), z.size), np.nan)
    for i in np.flatnonzero(batch.status == 0):
        on = batch.depth[i] < end[i] - 1e-6
        if not on.any():
            continue
        zi = batch.depth_cmd[i][on]
        inside = z <= zi[-1]
        per_part[i, inside] = np.interp(z[inside], zi, np.maximum.accumulate(force[i][on]))
    margin, kept = margin_envelope(per_part, s.force_limit, keep)
    return DepthMargin(z, margin, kept)


def design_varying_plan(
    s: Scenario,
    rows: NDArray[np.float64],
    keys: NDArray[np.uint64],
    target: float,
    *,
    window: GuardWindow | None = None,
    floor: float | None = None,
    threads: int | None = None,
) -> VaryingDesign:
    """The fastest unguarded varying-speed plan whose success on the parts ``rows`` (N, 15; their
    noise keyed by ``keys``) is at least ``target`` (see the module docstring): the margin gain
    searched with a gentle bore, each candidate judged where its crossing ends (10 ms after),
    then the bore speed with the whole plan verified. ``window`` defaults to the parts' own
    (:meth:`GuardWindow.of_rows`), ``floor`` (m/s) to ``SETTINGS.slowest_crossing``; given a
    speed known to meet the target as one constant crossing speed, the result is never slower
    than that constant crossing."""
    v_full = s.robot.quill_full_speed
    window = GuardWindow.of_rows(s, rows) if window is None else window
    gentle = SETTINGS.gentle_fraction * v_full
    v_floor = SETTINGS.slowest_crossing if floor is None else max(float(floor), SETTINGS.slowest_crossing)
    margin = measure_depth_margin(s, rows, keys, window, min(1.0, 0.5 * (1.0 + target)), threads)
    tried: list[tuple[str, float, float]] = []

    def pieces(x: float) -> list[tuple[float, float]]:
        v = np.maximum(v_floor, SETTINGS.slowest_crossing + x * margin.margin_n)
        return piece_speeds(margin.depth, np.minimum(v, v_full))

    def success(x: float, v_bore: float, idx: NDArray[np.intp] | None, *, whole: bool) -> NDArray[np.bool_]:
        program = pieces_program(s, window, pieces(x), v_bore)
        command = command_of(program)
        stop = None if whole else command.time_to_reach(window.bore_entry_depth)
        sel = slice(None) if idx is None else idx
        ok = verify_rows(
            s,
            rows[sel],
            keys[sel],
            command,
            program.window_start(),
            program.cycle_time(),
            stop_time=stop,
            abort=True,
            threads=threads,
        ).inserted
        tried.append(
            ("bore" if whole else "gain", v_bore if whole else x, float(np.mean(ok)) if idx is None else math.nan)
        )
        return ok

    lo, hi = SETTINGS.gain_bounds
    found = fastest_meeting(lambda x, idx: success(x, gentle, idx, whole=False), len(rows), lo, hi, target)
    if found is None and floor is None:
        return VaryingDesign(None, math.nan, math.nan, window, math.nan, v_floor, (), math.nan, 0.0, margin, tried)
    gain = 0.0 if found is None else found[0]
    bore = fastest_meeting(lambda v, idx: success(gain, v, idx, whole=True), len(rows), gentle, v_full, target)
    if bore is None:
        return VaryingDesign(None, math.nan, math.nan, window, gain, v_floor, (), math.nan, 0.0, margin, tried)
    program = pieces_program(s, window, pieces(gain), bore[0])
    crossing = tuple(m.speed for m in program.moves[1:-1])
    return VaryingDesign(
        command_of(program),
        program.window_start(),
        program.cycle_time(),
        window,
        gain,
        v_floor,
        crossing,
        program.moves[-1].speed,
        bore[1],
        margin,
        tried,
        program,
    )
