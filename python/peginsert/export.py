"""The plan out of the program: a JSON-ready summary, a time-stamped CSV of the command and its
verification, and an Adept V+ program for the constant-speed-segment form.

Units follow the key names: ``_m`` metres, ``_mm`` millimetres, ``_s`` seconds, ``_mps`` m/s,
``_n`` newtons, ``_nm`` newton metres, ``_rad``/``_deg`` angles, ``_percent`` percent of the
robot's full quill speed (``robot.quill_full_speed``, what "100 %" means). Depth is the tip's
depth below the hole's top face, positive down.
"""

from __future__ import annotations

import csv
import json
import math
import re
import textwrap
from dataclasses import dataclass
from os import PathLike
from typing import Any

import numpy as np
from numpy.typing import NDArray

from peginsert._core import __version__
from peginsert.errors import ParameterError
from peginsert.files import atomic_output, write_text_atomic
from peginsert.geometry import clearance, crossing_depth
from peginsert.planner import Motion, Plan, Segment

__all__ = [
    "CSV_COLUMNS",
    "MOTIONS",
    "plan_to_dict",
    "trigger_dict",
    "vplus_program",
    "write_plan_csv",
    "write_plan_json",
]

#: Columns of :func:`write_plan_csv`, in order.
CSV_COLUMNS: tuple[str, ...] = (
    "t_s",
    "phase",
    "depth_cmd_m",
    "speed_cmd_mps",
    "speed_percent",
    "depth_m",
    "force_x_n",
    "force_y_n",
    "force_z_n",
    "force_resultant_n",
    "moment_z_nm",
    "event",
)
#: Motions of a plan that the CSV can export, by their :class:`~peginsert.planner.Plan` field.
MOTIONS: tuple[str, ...] = ("varying", "segments", "baseline")
#: Speeds below this (m/s) count as rest when a motion is split into V+ moves.
_REST_SPEED = 1e-9
#: Where the V+ program's syntax comes from (cited in the program's header).
_VPLUS_SOURCES = (
    "V+ Language Reference Guide (Adept): SPEED program instruction (without ALWAYS the speed holds",
    "for the next motion instruction only; 100 = normal full speed), SHIFT transformation function",
    "(SHIFT(t BY dx, dy, dz) adds to the X, Y, Z position components, mm), MOVES (straight-line",
    "motion). V+ Language User's Guide: program format (.PROGRAM name(), ';' comments, .END) and",
    "motion control (forward processing: a motion instruction returns as soon as the motion starts;",
    "BREAK waits until it is complete, breaking the continuous path).",
)


# -- JSON ------------------------------------------------------------------------------------------


def plan_to_dict(plan: Plan) -> dict[str, Any]:
    """The plan as plain JSON data: ``str``, ``bool``, ``float``, ``int``, ``None``, lists and
    dicts only; NaN and infinities become ``None``.

    Parameters
    ----------
    plan : Plan
        What :func:`~peginsert.planner.plan_insertion` returned, feasible or not.

    Returns
    -------
    dict
        Keys: ``peginsert_version``; ``verdict`` (one line); ``ok`` (a verified safe plan
        exists); ``reason`` (why not, else None); ``scenario`` (robot name, part widths,
        clearance, misalignment, friction, the motion's heights; m, rad); ``capture``
        (``captured``, ``margin_m``, ``L_exact_m``, ``L_paper_m``); ``feasibility``
        (``feasible``, ``reason``, ``chamfer_angle_deg``, ``floor_force_n`` of the limit's kind,
        ``floor_forces_n`` by kind, ``correction`` and ``floor_wrench`` in the hole and hand
        frames); ``force_limit_n``, ``force_limit_kind``, ``moment_limit_nm``;
        ``step_wrench`` (hand frame) or None; ``plan`` (the varying-speed motion), ``segments_plan``
        (its constant-speed-segment form) and ``baseline`` (the fastest safe constant speed), each a
        motion dict or None; ``speedup`` (baseline cycle time over the plan's) or None.

        With a sensor, ``scenario`` has ``sensor`` (its fields) and the varying and segments
        motions are touch-triggered. A motion dict has ``touch_triggered``, ``trigger`` (for a
        touch-triggered motion, else None: see :func:`trigger_dict`), ``cycle_time_s``,
        ``peak_force_n`` (verified, of the limit's kind),
        ``peak_by_phase_n``, ``peak_sensor_moment_nm``, ``final_depth_m``, ``safe``,
        ``status``, ``window_start_s`` and ``first_contact_s`` (profile time),
        ``speed_mps``/``speed_percent`` (its largest commanded speed), and ``segments``: per
        phase ``phase``, ``start_s``, ``end_s``, ``depth_from_m``, ``depth_to_m``,
        ``speed_mps``/``speed_percent`` (the phase's mean speed, distance over duration, as
        :class:`~peginsert.planner.Segment` gives it), ``max_speed_mps``/``max_speed_percent``
        (its largest commanded speed) and ``peak_force_n``.
    """
    s = plan.scenario
    feas = plan.feasibility
    cap = feas.capture
    mis = s.misalignment
    dyaw = float(mis.dyaw)
    reason = feas.reason if not feas.feasible else (None if plan.ok else plan.verdict)
    corr = feas.correction
    wrench = feas.floor_wrench
    return {
        "peginsert_version": __version__,
        "verdict": plan.verdict,
        "ok": bool(plan.ok),
        "margins": None if plan.margins is None else {q: m.to_dict() for q, m in plan.margins.items()},
        "reason": reason,
        "scenario": {
            "robot": s.robot.name,
            "peg_width_m": _num(s.peg.width),
            "peg_chamfer_width_m": _num(s.peg.chamfer_width),
            "peg_chamfer_angle_deg": _num(math.degrees(s.peg.chamfer_angle)),
            "hole_width_m": _num(s.hole.width),
            "hole_chamfer_width_m": _num(s.hole.chamfer_width),
            "hole_chamfer_angle_deg": _num(math.degrees(s.hole.chamfer_angle)),
            "clearance_m": _num(clearance(s.peg, s.hole)),
            "crossing_depth_m": _num(crossing_depth(s.peg, s.hole)),
            "misalignment": {
                "dx_m": _num(mis.dx),
                "dy_m": _num(mis.dy),
                "dyaw_rad": _num(dyaw),
                "dyaw_deg": _num(math.degrees(dyaw)),
            },
            "friction": _num(s.friction),
            "insertion_pose_rad": [_num(q) for q in s.insertion_pose],
            "start_height_m": _num(s.start_height),
            "standoff_m": _num(s.standoff),
            "insertion_depth_m": _num(s.insertion_depth),
            "full_speed_mps": _num(s.robot.quill_full_speed),
            "acceleration_mps2": _num(s.robot.quill_acceleration),
            "hole_height_error_m": _num(mis.dz),
            "sensor": None if s.sensor is None else s.sensor.to_dict(),
        },
        "capture": {
            "captured": bool(cap.captured),
            "margin_m": _num(cap.margin),
            "L_exact_m": _num(cap.L_exact),
            "L_paper_m": _num(cap.L_paper),
        },
        "feasibility": {
            "feasible": bool(feas.feasible),
            "reason": feas.reason,
            "chamfer_angle_deg": _num(math.degrees(feas.chamfer_angle)),
            "floor_force_n": _num(feas.floor_force_n),
            "floor_forces_n": {k: _num(v) for k, v in feas.floor_forces_n.items()},
            "correction": {"dx_m": _num(corr[0]), "dy_m": _num(corr[1]), "dyaw_rad": _num(corr[2])},
            "floor_wrench": {"fx_n": _num(wrench[0]), "fy_n": _num(wrench[1]), "tau_z_nm": _num(wrench[2])},
        },
        "force_limit_n": _num(s.force_limit),
        "force_limit_kind": s.force_limit_kind,
        "moment_limit_nm": None if s.moment_limit is None else _num(s.moment_limit),
        "step_wrench": None
        if plan.step_wrench is None
        else {
            "fx_n": _num(plan.step_wrench[0]),
            "fy_n": _num(plan.step_wrench[1]),
            "tau_z_nm": _num(plan.step_wrench[2]),
        },
        "plan": None if plan.recommended is None else _motion_dict(plan, plan.recommended),
        "plan_form": plan.recommended_form,
        "varying_plan": None if plan.varying is None else _motion_dict(plan, plan.varying),
        "segments_plan": None if plan.segments is None else _motion_dict(plan, plan.segments),
        "baseline": None if plan.baseline is None else _motion_dict(plan, plan.baseline),
        "speedup": _num(plan.speedup),
    }


def write_plan_json(plan: Plan, path: str | PathLike[str], *, indent: int = 2) -> None:
    """Write :func:`plan_to_dict` to ``path`` as strict JSON (UTF-8, no NaN)."""
    text = json.dumps(plan_to_dict(plan), indent=indent, allow_nan=False)
    write_text_atomic(path, text + "\n")


def _motion_dict(plan: Plan, m: Motion) -> dict[str, Any]:
    full = plan.scenario.robot.quill_full_speed
    v_max = _max_speed(m, 0.0, m.cycle_time_s)
    first = m.verification.first_contact
    return {
        "touch_triggered": m.touch_triggered,
        "trigger": trigger_dict(plan, m),
        "cycle_time_s": _num(m.cycle_time_s),
        "peak_force_n": _num(m.peak_force_n),
        "peak_force_kind": plan.scenario.force_limit_kind,
        "peak_by_phase_n": {k: _num(v) for k, v in m.peak_by_phase_n.items()},
        "peak_sensor_moment_nm": _num(m.peak_sensor_moment_nm),
        "final_depth_m": _num(m.final_depth),
        "safe": bool(m.safe),
        "status": m.verification.status.label,
        "window_start_s": _num(m.window_start),
        "first_contact_s": _num(m.window_start + first),
        "speed_mps": _num(v_max),
        "speed_percent": _num(100 * v_max / full),
        "segments": [_segment_dict(m, g, full) for g in m.segments],
    }


def trigger_dict(plan: Plan, m: Motion) -> dict[str, Any] | None:
    """The trigger of a touch-triggered motion as plain data, None for an unguarded one.

    Keys: the sensor (``measure``, ``threshold_n``, ``sample_period_s``, ``noise_n``,
    ``latency_s``); the guard (``guard_speed_mps``/``guard_speed_percent``, ``standoff_depth_m``
    where it starts, ``no_touch_depth_m`` where it ends, ``armed_from_s``/``armed_until_s``);
    what follows a detected touch (``crossing``: ``duration_s``, ``descent_m``,
    ``max_speed_mps``, ``min_speed_mps``, ``constant_speed``; ``finish_speed_mps``,
    ``final_depth_m``); and the verification's touch (``first_contact_s``, ``detect_s``,
    ``react_s``, ``react_depth_m``; profile times, s).
    """
    c, sensor = m.command, plan.scenario.sensor
    if c is None or sensor is None:
        return None
    full = plan.scenario.robot.quill_full_speed
    speeds = c.crossing.knots[:, 2]
    react = m.detect_time + sensor.latency
    return {
        "measure": sensor.measure,
        "threshold_n": _num(sensor.threshold_n),
        "sample_period_s": _num(sensor.sample_period),
        "noise_n": _num(sensor.noise_n),
        "latency_s": _num(sensor.latency),
        "guard_speed_mps": _num(c.guard_speed),
        "guard_speed_percent": _num(100 * c.guard_speed / full),
        "standoff_depth_m": _num(c.profile.at(c.arm_from)[0]),
        "no_touch_depth_m": _num(c.profile.at(c.arm_until + sensor.latency)[0]),
        "armed_from_s": _num(c.arm_from),
        "armed_until_s": _num(c.arm_until),
        "crossing": {
            "duration_s": _num(c.crossing.end_time),
            "descent_m": _num(c.crossing.knots[-1, 1]),
            "max_speed_mps": _num(float(np.max(speeds))),
            "min_speed_mps": _num(float(np.min(speeds))),
            "constant_speed": bool(np.ptp(speeds[1:]) < 1e-12) if speeds.size > 1 else True,
        },
        "finish_speed_mps": _num(c.finish_speed),
        "final_depth_m": _num(c.target),
        "first_contact_s": _num(m.window_start + m.verification.first_contact),
        "detect_s": _num(m.detect_time),
        "react_s": _num(react),
        "react_depth_m": _num(c.profile.at(react)[0]) if math.isfinite(react) else None,
    }


def _segment_dict(m: Motion, g: Segment, full: float) -> dict[str, Any]:
    v_max = g.max_speed
    return {
        "phase": g.phase,
        "start_s": _num(g.start_s),
        "end_s": _num(g.end_s),
        "depth_from_m": _num(g.depth_from),
        "depth_to_m": _num(g.depth_to),
        "speed_mps": _num(g.speed),
        "speed_percent": _num(g.speed_percent),
        "max_speed_mps": _num(v_max),
        "max_speed_percent": _num(100 * v_max / full),
        "peak_force_n": _num(g.peak_force_n),
    }


def _max_speed(m: Motion, t0: float, t1: float) -> float:
    """The largest commanded speed of ``m`` over ``[t0, t1]`` (m/s)."""
    return m.profile.max_speed(t0, t1)


def _num(x: Any) -> float | None:
    """A plain float, or None for NaN and infinities."""
    v = float(x)
    return v if math.isfinite(v) else None


# -- CSV -------------------------------------------------------------------------------------------


def write_plan_csv(plan: Plan, path: str | PathLike[str], *, motion: str = "varying", step: float = 1e-3) -> None:
    """Write the time-stamped plan: one row per command sample, from the start of the motion
    (t = 0, at rest at the start height) to its end (the cycle time).

    Parameters
    ----------
    plan : Plan
        A plan with the chosen motion (``plan.varying`` by default).
    path : str or path-like
        The CSV file to write (UTF-8, a header row, then the samples).
    motion : {"varying", "segments", "baseline"}, default "varying"
        Which of the plan's motions.
    step : float, default 1e-3
        Sample spacing (s); every knot of the command (where its speed or acceleration changes)
        and every phase boundary is added, and the last row is at the cycle time.

    Notes
    -----
    Columns :data:`CSV_COLUMNS`: ``t_s`` profile time (s, written exactly: at a knot the
    command's speed may jump, and the row gives the speed from the knot on); ``phase``, the
    phase running at that time (from a phase boundary on, the next phase); ``depth_cmd_m``, ``speed_cmd_mps``, ``speed_percent`` the command (m, m/s, % of full
    speed); then, inside the verification window (empty outside it, and where the verifying run
    failed), interpolated from the verification's samples: the tip's ``depth_m``, the contact
    force on the peg in the hand frame ``force_x_n``, ``force_y_n``, ``force_z_n`` (``Fz > 0``
    pushes the peg back out), its magnitude ``force_resultant_n``, and the yaw moment about the
    tip centre ``moment_z_nm``. The samples are 1 ms apart; peaks between them can exceed the
    interpolated values (the verified peaks are in :func:`plan_to_dict`). ``event`` marks, on
    rows of their own, what a touch-triggered plan's controller does: where the guard starts
    (its speed, the threshold), the verified first contact, the detecting sample and the
    reaction (what follows it); empty elsewhere.

    Raises
    ------
    ParameterError
        On ``"motion"`` when it is not a motion name or the plan has no such motion (an
        infeasible plan has none: check ``plan.varying is not None`` first); on ``"step"`` when
        it is not finite and > 0.
    """
    m = _pick_motion(plan, motion)
    if not (isinstance(step, (int, float)) and math.isfinite(step) and step > 0):
        raise ParameterError("step", step, "finite and > 0 (s)")
    end = m.cycle_time_s
    grid = np.arange(0.0, end, float(step))
    knots = m.profile.knots[:, 0]
    marks = np.asarray([e for e in m.profile.phase_ends if e <= end], dtype=np.float64)
    events = _events(plan, m)
    t = np.unique(np.concatenate([grid, knots[knots <= end], marks, list(events), [end]]))
    z_cmd, v_cmd = m.profile.sample(t)
    full = plan.scenario.robot.quill_full_speed
    ver = m.verification
    t_ver = ver.t + m.window_start
    inside = (t >= t_ver[0]) & (t <= t_ver[-1]) if t_ver.size else np.zeros(t.shape, dtype=bool)
    f = ver.force_hand
    measured = {
        "depth_m": ver.depth,
        "force_x_n": f[:, 0] if f.size else f,
        "force_y_n": f[:, 1] if f.size else f,
        "force_z_n": f[:, 2] if f.size else f,
        "force_resultant_n": np.linalg.norm(f, axis=1) if f.size else np.zeros(0),
        "moment_z_nm": ver.moment_hand[:, 2] if ver.moment_hand.size else np.zeros(0),
    }
    series = {k: _interp(t, t_ver, v) for k, v in measured.items()}
    with atomic_output(path, newline="") as fh:
        w = csv.writer(fh)
        w.writerow(CSV_COLUMNS)
        for i in range(t.size):
            row = [
                repr(float(t[i])),
                m.profile.phase_at(float(t[i])),
                _fmt(z_cmd[i]),
                _fmt(v_cmd[i]),
                _fmt(100 * v_cmd[i] / full),
            ]
            row += [_fmt(series[k][i]) if inside[i] else "" for k in CSV_COLUMNS[5:-1]]
            row.append(events.get(float(t[i]), ""))
            w.writerow(row)


def _events(plan: Plan, m: Motion) -> dict[float, str]:
    """Profile time -> what a touch-triggered motion's controller does then (empty for an
    unguarded one)."""
    trig = trigger_dict(plan, m)
    if trig is None:
        return {}
    c = m.command
    assert c is not None
    out = {
        float(c.arm_from): (
            f"guard: {1e3 * trig['guard_speed_mps']:.4g} mm/s, stop on {trig['measure']} force > {trig['threshold_n']:g} N "
            f"(armed until {c.arm_until:.4f} s)"
        )
    }
    if trig["first_contact_s"] is not None:
        out[float(trig["first_contact_s"])] = "touch: first contact"
    if trig["detect_s"] is not None:
        out[float(trig["detect_s"])] = f"detect: the sample over {trig['threshold_n']:g} N"
        out[float(trig["react_s"])] = (
            f"react: crossing {1e3 * trig['crossing']['descent_m']:.4g} mm in {1e3 * trig['crossing']['duration_s']:.4g} ms, "
            f"then {1e3 * trig['finish_speed_mps']:.4g} mm/s to {1e3 * trig['final_depth_m']:.4g} mm"
        )
    return {t: e for t, e in out.items() if 0.0 <= t <= m.cycle_time_s}


def _pick_motion(plan: Plan, motion: str) -> Motion:
    if motion not in MOTIONS:
        raise ParameterError("motion", motion, f"one of {', '.join(MOTIONS)}")
    m: Motion | None = getattr(plan, motion)
    if m is None:
        raise ParameterError("motion", motion, f"a motion the plan has (plan.{motion} is None: {plan.verdict})")
    return m


def _interp(t: NDArray[np.float64], t_s: NDArray[np.float64], v: NDArray[np.float64]) -> NDArray[np.float64]:
    if t_s.size == 0 or v.size == 0:
        return np.full(t.shape, np.nan)
    return np.asarray(np.interp(t, t_s, v), dtype=np.float64)


def _fmt(x: float) -> str:
    """A CSV value: 10 significant digits; empty for NaN."""
    v = float(x)
    return f"{v:.10g}" if math.isfinite(v) else ""


# -- V+ --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class _Move:
    """One straight-line V+ move: phases merged while the command moves on between them at an
    unchanged speed. ``mean_speed``: the command varies within it, and ``speed_percent`` is its
    mean (which keeps its duration)."""

    phases: tuple[str, ...]
    start_s: float
    end_s: float
    depth_from: float
    depth_to: float
    speed_percent: float
    peak_force_n: float
    mean_speed: bool


def _vplus_moves(plan: Plan) -> tuple[Motion, bool, list[_Move]]:
    """The moves of the V+ program: ``(motion, from_segments, moves)``, from ``plan.segments``
    (constant-speed pieces, verified as such) or, failing that, ``plan.varying``.

    Consecutive phases are one move while the command neither stops nor changes speed between
    them (the segments form's touch and chamfer are one piece). A move's speed is its cruise
    speed; a move too short to reach its speed (the triangular full-speed approach) is at full
    speed if it is the approach, else at its peak; a move whose command varies (the varying
    plan's chamfer crossing) is at its mean speed, flagged: that was not verified."""
    s = plan.scenario
    full = s.robot.quill_full_speed
    from_segments = plan.segments is not None
    m = plan.segments if plan.segments is not None else plan.varying
    if m is None:
        raise ParameterError(
            "plan",
            plan.verdict,
            "a plan with a segments or varying-speed motion (plan.segments or plan.varying not None)",
        )
    knots = m.profile.knots
    groups: list[list[Segment]] = []
    for g in m.segments:
        if g.end_s <= g.start_s or abs(g.depth_to - g.depth_from) < 1e-12:
            continue
        at = np.array([g.start_s])
        v_left = float(m.profile.speed_at(at, "left")[0])
        v_right = float(m.profile.speed_at(at, "right")[0])
        moving_on = abs(v_left) > _REST_SPEED and abs(v_left - v_right) <= 1e-9 * max(abs(v_left), 1.0)
        if groups and moving_on and groups[-1][-1].end_s == g.start_s:
            groups[-1].append(g)
        else:
            groups.append([g])
    moves = []
    for grp in groups:
        t0, t1 = grp[0].start_s, grp[-1].end_s
        z0, z1 = grp[0].depth_from, grp[-1].depth_to
        cruise = _cruise_speeds(knots, t0, t1)
        mean = len(cruise) > 1
        if mean:
            speed = (z1 - z0) / (t1 - t0)
        elif cruise:
            speed = cruise[0]
        else:
            speed = full if grp[0].phase == "approach" else m.profile.max_speed(t0, t1)
        peak = max((g.peak_force_n for g in grp if math.isfinite(g.peak_force_n)), default=math.nan)
        moves.append(_Move(tuple(g.phase for g in grp), t0, t1, z0, z1, 100 * speed / full, peak, mean))
    return m, from_segments, moves


def _cruise_speeds(knots: NDArray[np.float64], t0: float, t1: float) -> list[float]:
    """The distinct speeds (m/s) of the constant-speed knot segments starting in ``[t0, t1)``:
    one for a trapezoidal move, none for a triangular one, many for a sampled profile."""
    sel = (knots[:, 0] >= t0 - 1e-12) & (knots[:, 0] < t1) & (knots[:, 3] == 0.0) & (knots[:, 2] > _REST_SPEED)
    return sorted({float(v) for v in knots[sel, 2]})


def _speed_text(percent: float) -> str:
    """A SPEED value: 3 significant figures, rounded down (never faster than verified)."""
    if percent >= 100.0 - 1e-9:
        return "100"
    percent = max(percent, 1e-6)
    digits = max(0, 2 - math.floor(math.log10(percent)))
    scale = 10.0**digits
    v = math.floor(percent * scale + 1e-9) / scale
    return f"{v:.{digits}f}"


_VPLUS_NAME = re.compile(r"[A-Za-z][A-Za-z0-9._]{0,14}")


def vplus_program(plan: Plan, *, name: str = "peg_insert") -> str:
    """An Adept V+ program that performs the plan's constant-speed-segment form.

    Each piece is a straight-line ``MOVES`` down the insertion axis to
    ``SHIFT(hole.approach BY 0, 0, -d)``, ``d`` the distance (mm) from the start height, with a
    one-motion ``SPEED`` (percent of full speed) before it and a ``BREAK`` after it so that the
    robot stops where the plan stops (above all at the stand-off, before contact). Comments give
    the assumed location, the verified numbers and where the syntax comes from. Speeds are
    rounded down to 3 significant figures, so never faster than verified.

    Parameters
    ----------
    plan : Plan
        A plan with ``plan.segments`` (verified as constant-speed pieces) or, failing that,
        ``plan.varying``: its approach, touch and bore are constant-speed pieces, but its chamfer
        crossing is not, and is written at its mean speed, NOT verified as such (said in the
        program).
    name : str, default "peg_insert"
        The program's name: a letter, then up to 14 letters, digits, ``.`` or ``_``.

    Returns
    -------
    str
        The program text, ``.PROGRAM name()`` to ``.END``, newline-terminated. Not run on a
        controller: check it on yours (the 100 % straight-line speed, ACCEL, the tool frame).

    Raises
    ------
    ParameterError
        On ``"name"`` for an invalid program name; on ``"plan"`` when the plan has no motion.
    """
    if not isinstance(name, str) or not _VPLUS_NAME.fullmatch(name):
        raise ParameterError("name", name, "a V+ program name: a letter, then up to 14 letters, digits, '.' or '_'")
    s = plan.scenario
    touch = plan.segments if plan.segments is not None and plan.segments.touch_triggered else plan.varying
    if touch is not None and touch.touch_triggered:
        return _vplus_touch(plan, touch, name)
    m, from_segments, moves = _vplus_moves(plan)
    full_mm = 1e3 * s.robot.quill_full_speed
    z_start = -s.start_height
    form = "constant-speed segments (plan.segments)" if from_segments else "the varying-speed plan (plan.varying)"
    lines = [f".PROGRAM {name}()", f"; peginsert {__version__}: peg insertion, {form}"]
    lines += [f"; {line}" for line in textwrap.wrap(plan.verdict, 94)]
    lines += _margin_comments(plan)
    lines += [
        f"; Robot: {s.robot.name}. Peg {s.peg.width * 1e3:g} mm square into a {s.hole.width * 1e3:g} mm hole,",
        (
            f"; misalignment dx = {float(s.misalignment.dx) * 1e3:g} mm, dy = {float(s.misalignment.dy) * 1e3:g} mm, "
            f"dyaw = {math.degrees(float(s.misalignment.dyaw)):g} deg; friction {s.friction:g}."
        ),
        f"; This program's motion, verified in simulation: cycle {m.cycle_time_s:.3f} s, peak {s.force_limit_kind} force {m.peak_force_n:.4g} N",
        (
            f"; (limit {s.force_limit:g} N), peak wrist-sensor moment {m.peak_sensor_moment_nm:.3g} N m, final depth "
            f"{m.final_depth * 1e3:.3f} mm."
        ),
    ]
    if plan.baseline is not None:
        lines.append(
            f"; The fastest safe constant speed ({100 * _max_speed(plan.baseline, 0.0, plan.baseline.cycle_time_s) / s.robot.quill_full_speed:.3g} %) "
            f"takes {plan.baseline.cycle_time_s:.3f} s."
        )
    if any(mv.mean_speed for mv in moves):
        lines += [
            "; WARNING: no constant-speed form was verified. A piece marked MEAN SPEED runs at the mean speed",
            "; of a varying command, which keeps its duration but was NOT verified as a constant speed.",
        ]
    if not m.safe:
        lines.append("; WARNING: this motion did NOT verify safe.")
    lines += [
        ";",
        "; Assumed location (define before running):",
        f";   hole.approach  the tool pose with the peg tip {s.start_height * 1e3:g} mm above the hole's top face,",
        ";                  centred and aligned over the hole as the robot believes it (world z up).",
        "; Depths below are of the tip below the top face; SHIFT(hole.approach BY 0, 0, -d) is d mm down",
        "; the quill axis (on a SCARA the quill is vertical, so SHIFT's world z is the insertion axis).",
        f"; SPEED n is n % of full speed; the plan takes 100 % = {full_mm:g} mm/s straight-line tool speed and",
        f"; {s.robot.quill_acceleration:g} m/s^2 acceleration: set the controller's 100 % and ACCEL to match (or",
        "; write SPEED v MMPS with the mm/s values given), and the monitor speed to 100.",
        "; Each SPEED is the one-motion form (without ALWAYS): it applies to the next motion only, so the",
        "; speed of every piece is stated right before it. Each BREAK waits until the robot has stopped.",
        ";",
        "; Syntax relied on:",
        *[f";   {line}" for line in _VPLUS_SOURCES],
        "",
        "    MOVE hole.approach          ; to the start, at the current (ALWAYS) speed",
        "    BREAK                       ; at rest: the plan's t = 0",
    ]
    for k, mv in enumerate(moves):
        d_mm = (mv.depth_to - z_start) * 1e3
        speed = _speed_text(mv.speed_percent)
        mmps = float(speed) * full_mm / 100
        what = " + ".join(mv.phases) + (" (MEAN SPEED, not verified)" if mv.mean_speed else "")
        peak = (
            "no contact"
            if not math.isfinite(mv.peak_force_n) or mv.peak_force_n == 0.0
            else f"peak {mv.peak_force_n:.4g} N"
        )
        lines += [
            "",
            (
                f"    ; {k + 1}. {what}: tip from {mv.depth_from * 1e3:.4f} to {mv.depth_to * 1e3:.4f} mm depth, "
                f"{(mv.depth_to - mv.depth_from) * 1e3:.4f} mm travel,"
            ),
            f"    ;    t = {mv.start_s:.4f} to {mv.end_s:.4f} s, {speed} % = {mmps:.4g} mm/s, {peak}",
            f"    SPEED {speed}",
            f"    MOVES SHIFT(hole.approach BY 0, 0, {-d_mm:.4f})",
            "    BREAK" + _break_comment(mv, s.standoff),
        ]
    lines += ["", "    ; Inserted. Release the peg and depart: not part of the plan.", ".END", ""]
    return "\n".join(lines)


#: The digital input the wrist sensor's threshold output is assumed wired to.
VPLUS_TOUCH_SIGNAL = 1001
#: Where the guarded move's syntax and timing come from (cited in the program's header).
_VPLUS_TOUCH_SOURCES = (
    "V+ Language User's Guide (Adept), ch. 3: a reaction (REACT, REACTI) invokes a program as if by",
    "CALL, and RETURN restores the main program's priority; REACTI and BRAKE are the instructions",
    "that may act on a robot another task has attached; a signal transition is seen at the next",
    "major cycle (16 ms). SIG(1001) reads digital input 1001. V+ Language Reference Guide: SPEED",
    "(SPEED v MMPS: linear tool-tip speed, for the next motion only), SHIFT(t BY dx, dy, dz), MOVES,",
    "BREAK, HERE (the current location), SET, REACTI and IGNORE: check their exact forms there.",
)


def _vplus_touch(plan: Plan, m: Motion, name: str) -> str:
    """The V+ program of a touch-triggered motion: the approach, the guarded descent with a
    REACTI on the sensor's threshold signal, and the reaction program doing the crossing (as
    one constant speed, or for a varying crossing as pieces at their mean speeds, said to be
    unverified) and the bore."""
    s, c, sensor = plan.scenario, m.command, plan.scenario.sensor
    assert c is not None and sensor is not None
    trig = trigger_dict(plan, m)
    assert trig is not None
    sig = VPLUS_TOUCH_SIGNAL
    z_start = -s.start_height

    def down(z: float) -> float:
        """mm below the start location."""
        return (z - z_start) * 1e3

    constant = bool(trig["crossing"]["constant_speed"])
    form = "touch-triggered constant-speed segments" if constant else "touch-triggered varying-speed crossing"
    lines = [f".PROGRAM {name}()", f"; peginsert {__version__}: peg insertion, {form}"]
    lines += [f"; {line}" for line in textwrap.wrap(plan.verdict, 94)]
    lines += _margin_comments(plan)
    lines += [
        f"; Robot: {s.robot.name}. Peg {s.peg.width * 1e3:g} mm square into a {s.hole.width * 1e3:g} mm hole.",
        f"; Verified in simulation on the nominal part: cycle {m.cycle_time_s:.3f} s, peak {s.force_limit_kind} force "
        f"{m.peak_force_n:.4g} N (limit {s.force_limit:g} N).",
        ";",
        "; Assumed location and signal (define before running):",
        f";   hole.approach  the tool pose with the peg tip {s.start_height * 1e3:g} mm above the hole's top face, centred",
        ";                  and aligned over the hole as the robot believes it (world z up).",
        f";   input {sig}     the wrist force sensor's threshold output: on while its {sensor.measure} force exceeds",
        f";                  {sensor.threshold_n:g} N (set the threshold in the sensor's controller; {sensor.noise_n:g} N rms noise",
        f";                  and a {1e3 * sensor.sample_period:g} ms sample period were assumed). Change {sig} to your wiring.",
        "; The guarded move: REACTI calls touched() when the signal comes on, stopping the robot; the",
        "; reaction does the crossing from where the robot then is, and the move to the final depth.",
        f"; TIMING: the plan assumed the reaction {1e3 * sensor.latency:g} ms after the detecting sample. V+ sees a signal",
        "; at its next major cycle (16 ms in the V+ Language User's Guide): if your controller reacts later,",
        "; set [sensor] latency to its reaction time and plan again before running this program.",
        "; V+ stops the robot on the reaction and the crossing starts from rest; the verified plan changed",
        f"; speed without stopping (from {1e3 * c.guard_speed:.3g} mm/s, a difference of about "
        f"{1e3 * c.guard_speed / s.robot.quill_acceleration:.2g} ms at {s.robot.quill_acceleration:g} m/s^2).",
    ]
    if not constant:
        lines += [
            "; WARNING: the verified crossing's speed varies with depth; V+ runs it here as pieces at their MEAN",
            "; SPEED, blended without stopping: close to, but NOT verified as, the verified crossing.",
        ]
    if not m.safe:
        lines.append("; WARNING: this motion did NOT verify safe.")
    lines += [";", "; Syntax and timing relied on:", *[f";   {line}" for line in _VPLUS_TOUCH_SOURCES], ""]
    v_guard = _mmps(c.guard_speed)
    lines += [
        "    touch.seen = FALSE",
        "    MOVE hole.approach          ; to the start, at the current (ALWAYS) speed",
        "    BREAK                       ; at rest: the plan's t = 0",
        "",
        f"    ; 1. approach at 100 % to the stand-off, {trig['standoff_depth_m'] * 1e3:.4f} mm depth (no stop: blends into the guard)",
        "    SPEED 100",
        f"    MOVES SHIFT(hole.approach BY 0, 0, {-down(trig['standoff_depth_m']):.4f})",
        "",
        f"    ; 2. guarded descent at {v_guard} mm/s to the no-touch depth {trig['no_touch_depth_m'] * 1e3:.4f} mm: by there every",
        "    ;    part of the design has touched, or has entered without touching",
        f"    REACTI {sig}, touched",
        f"    SPEED {v_guard} MMPS",
        f"    MOVES SHIFT(hole.approach BY 0, 0, {-down(trig['no_touch_depth_m']):.4f})",
        "    BREAK",
        f"    IGNORE {sig}",
        "    IF NOT touch.seen THEN      ; no touch: the peg entered without touching",
        f"        SPEED {_speed_text(100 * c.finish_speed / s.robot.quill_full_speed)}",
        f"        MOVES SHIFT(hole.approach BY 0, 0, {-down(c.target):.4f})",
        "        BREAK",
        "    END",
        "    ; Inserted. Release the peg and depart: not part of the plan.",
        ".END",
        "",
        ".PROGRAM touched()",
        f"; The reaction to the touch signal (REACTI {sig}): the crossing from here, then the bore.",
        "    touch.seen = TRUE",
        f"    IGNORE {sig}",
        "    SET touch.loc = HERE",
    ]
    lines += _crossing_pieces(c, constant)
    lines += [
        f"    ; 4. to the final depth {c.target * 1e3:.4f} mm at {_speed_text(100 * c.finish_speed / s.robot.quill_full_speed)} %",
        f"    SPEED {_speed_text(100 * c.finish_speed / s.robot.quill_full_speed)}",
        f"    MOVES SHIFT(hole.approach BY 0, 0, {-down(c.target):.4f})",
        "    BREAK",
        "    RETURN",
        ".END",
        "",
    ]
    return "\n".join(lines)


def _mmps(v: float) -> str:
    """A SPEED in mm/s: 3 significant figures, rounded down (never faster than verified)."""
    mm = 1e3 * v
    digits = max(0, 2 - math.floor(math.log10(mm)))
    return f"{math.floor(mm * 10.0**digits + 1e-9) / 10.0**digits:.{digits}f}"


def _crossing_pieces(c: Any, constant: bool, pieces: int = 5) -> list[str]:
    """The crossing's MOVES relative to the touch location: one at its speed, or ``pieces`` of
    equal descent at their mean speeds."""
    knots = c.crossing.knots
    total = float(knots[-1, 1])
    if constant:
        v = float(knots[-1, 2])
        return [
            f"    ; 3. the crossing: {total * 1e3:.4f} mm down at {_mmps(v)} mm/s",
            f"    SPEED {_mmps(v)} MMPS",
            f"    MOVES SHIFT(touch.loc BY 0, 0, {-total * 1e3:.4f})",
        ]
    out = [
        f"    ; 3. the crossing: {total * 1e3:.4f} mm down in {pieces} pieces at their MEAN SPEED (not verified as such)"
    ]
    depths = np.linspace(0.0, total, pieces + 1)
    times = np.interp(depths, knots[:, 1], knots[:, 0])
    for k in range(pieces):
        v = (depths[k + 1] - depths[k]) / (times[k + 1] - times[k])
        out += [f"    SPEED {_mmps(v)} MMPS", f"    MOVES SHIFT(touch.loc BY 0, 0, {-depths[k + 1] * 1e3:.4f})"]
    return out


def _break_comment(mv: _Move, standoff: float) -> str:
    if mv.phases[-1] == "approach" or abs(mv.depth_to + standoff) < 1e-9:
        return "                       ; stop at the stand-off, before any contact (essential)"
    return "                       ; stop: the plan's pieces run rest to rest"


def _margin_comments(plan: Plan) -> list[str]:
    """The recommended motion's margins on its assumptions, as V+ comment lines."""
    from peginsert.report import margin_lines

    return [f"; {line}" for line in margin_lines(plan, f"Margins of the {plan.recommended_form} plan: ", "  ")]
