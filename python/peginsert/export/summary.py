"""The plan as plain JSON data (``peginsert plan --json``): every motion with its phases, the
trigger of a touch-triggered one, the feasibility, the margins.

Units follow the key names: ``_m`` metres, ``_mm`` millimetres, ``_s`` seconds, ``_mps`` m/s,
``_n`` newtons, ``_nm`` newton metres, ``_rad``/``_deg`` angles, ``_percent`` percent of the
robot's full quill speed (``robot.quill_full_speed``, what "100 %" means). Depth is the tip's
depth below the hole's top face, positive down.
"""

from __future__ import annotations

import json
import math
from os import PathLike
from typing import Any

import numpy as np

from peginsert._core import __version__
from peginsert._json import finite_or_none
from peginsert.files import write_text_atomic
from peginsert.geometry import clearance, crossing_depth
from peginsert.planner import Motion, Plan, Segment
from peginsert.planner.guard import guard_stop
from peginsert.scenario import Scenario

__all__ = ["finite_or_none", "plan_to_dict", "trigger_dict", "write_plan_json"]


def plan_to_dict(plan: Plan, *, form: str | None = None) -> dict[str, Any]:
    """The plan as plain JSON data: ``str``, ``bool``, ``float``, ``int``, ``None``, lists and
    dicts only; NaN and infinities become ``None``.

    Parameters
    ----------
    plan : Plan
        What :func:`~peginsert.planner.plan_insertion` returned, feasible or not.
    form : {"varying", "segments", "baseline"}, optional
        The motion under ``plan`` and ``plan_form`` (default: the recommended one).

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
        ``step_wrench`` (hand frame) or None; ``plan`` (the motion of ``plan_form``, which the
        command's files hold), ``varying_plan`` (the varying-speed motion), ``segments_plan``
        (its constant-speed-segment form) and ``baseline`` (the fastest safe constant speed), each a
        motion dict or None; ``speedup`` (baseline cycle time over the plan's) or None.

        ``controller``: the ``[controller]`` table and, with a sensor, ``reaction_delay_s``
        (shortest, longest, from the detecting sample). With a sensor, ``scenario`` has ``sensor``
        (its fields) and the varying and segments motions are touch-triggered. A motion dict has ``touch_triggered``, ``trigger`` (for a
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
    chosen_form = plan.recommended_form if form is None else form
    chosen = None if chosen_form is None else getattr(plan, chosen_form)
    return {
        "peginsert_version": __version__,
        "verdict": plan.verdict,
        "ok": bool(plan.ok),
        "margins": None if plan.margins is None else {q: m.to_dict() for q, m in plan.margins.items()},
        "reason": reason,
        "scenario": {
            "robot": s.robot.name,
            "peg_width_m": finite_or_none(s.peg.width),
            "peg_chamfer_width_m": finite_or_none(s.peg.chamfer_width),
            "peg_chamfer_angle_deg": finite_or_none(math.degrees(s.peg.chamfer_angle)),
            "hole_width_m": finite_or_none(s.hole.width),
            "hole_chamfer_width_m": finite_or_none(s.hole.chamfer_width),
            "hole_chamfer_angle_deg": finite_or_none(math.degrees(s.hole.chamfer_angle)),
            "clearance_m": finite_or_none(clearance(s.peg, s.hole)),
            "crossing_depth_m": finite_or_none(crossing_depth(s.peg, s.hole)),
            "misalignment": {
                "dx_m": finite_or_none(mis.dx),
                "dy_m": finite_or_none(mis.dy),
                "dyaw_rad": finite_or_none(dyaw),
                "dyaw_deg": finite_or_none(math.degrees(dyaw)),
            },
            "friction": finite_or_none(s.friction),
            "insertion_pose_rad": [finite_or_none(q) for q in s.insertion_pose],
            "start_height_m": finite_or_none(s.start_height),
            "standoff_m": finite_or_none(s.standoff),
            "insertion_depth_m": finite_or_none(s.insertion_depth),
            "full_speed_mps": finite_or_none(s.robot.quill_full_speed),
            "acceleration_mps2": finite_or_none(s.robot.quill_acceleration),
            "hole_height_error_m": finite_or_none(mis.dz),
            "sensor": None if s.sensor is None else s.sensor.to_dict(),
            "controller": s.controller.to_dict(),
        },
        "capture": {
            "captured": bool(cap.captured),
            "margin_m": finite_or_none(cap.margin),
            "L_exact_m": finite_or_none(cap.L_exact),
            "L_paper_m": finite_or_none(cap.L_paper),
        },
        "feasibility": {
            "feasible": bool(feas.feasible),
            "reason": feas.reason,
            "chamfer_angle_deg": finite_or_none(math.degrees(feas.chamfer_angle)),
            "floor_force_n": finite_or_none(feas.floor_force_n),
            "floor_forces_n": {k: finite_or_none(v) for k, v in feas.floor_forces_n.items()},
            "correction": {
                "dx_m": finite_or_none(corr[0]),
                "dy_m": finite_or_none(corr[1]),
                "dyaw_rad": finite_or_none(corr[2]),
            },
            "floor_wrench": {
                "fx_n": finite_or_none(wrench[0]),
                "fy_n": finite_or_none(wrench[1]),
                "tau_z_nm": finite_or_none(wrench[2]),
            },
        },
        "controller": s.controller.to_dict()
        | (
            {}
            if s.timing is None
            else {"reaction_delay_s": [finite_or_none(s.timing.min_delay), finite_or_none(s.timing.max_delay)]}
        ),
        "force_limit_n": finite_or_none(s.force_limit),
        "force_limit_kind": s.force_limit_kind,
        "moment_limit_nm": None if s.moment_limit is None else finite_or_none(s.moment_limit),
        "step_wrench": None
        if plan.step_wrench is None
        else {
            "fx_n": finite_or_none(plan.step_wrench[0]),
            "fy_n": finite_or_none(plan.step_wrench[1]),
            "tau_z_nm": finite_or_none(plan.step_wrench[2]),
        },
        "plan": None if chosen is None else _motion_dict(plan, chosen),
        "plan_form": chosen_form,
        "varying_plan": None if plan.varying is None else _motion_dict(plan, plan.varying),
        "segments_plan": None if plan.segments is None else _motion_dict(plan, plan.segments),
        "baseline": None if plan.baseline is None else _motion_dict(plan, plan.baseline),
        "speedup": finite_or_none(plan.speedup),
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
        "trigger": trigger_dict(plan.scenario, m),
        "cycle_time_s": finite_or_none(m.cycle_time_s),
        "peak_force_n": finite_or_none(m.peak_force_n),
        "peak_force_kind": plan.scenario.force_limit_kind,
        "peak_by_phase_n": {k: finite_or_none(v) for k, v in m.peak_by_phase_n.items()},
        "peak_sensor_moment_nm": finite_or_none(m.peak_sensor_moment_nm),
        "final_depth_m": finite_or_none(m.final_depth),
        "safe": bool(m.safe),
        "status": m.verification.status.label,
        "window_start_s": finite_or_none(m.window_start),
        "first_contact_s": finite_or_none(m.window_start + first),
        "speed_mps": finite_or_none(v_max),
        "speed_percent": finite_or_none(100 * v_max / full),
        "segments": [_segment_dict(m, g, full) for g in m.segments],
    }


def trigger_dict(scenario: Scenario, m: Motion) -> dict[str, Any] | None:
    """The trigger of a touch-triggered motion as plain data, None for an unguarded one.

    Keys: the sensor (``measure``, ``threshold_n``, ``sample_period_s``, ``noise_n``,
    ``latency_s``), the ``controller`` table and ``reaction_delay_s`` (shortest, longest); the guard (``guard_speed_mps``/``guard_speed_percent``, ``standoff_depth_m``
    where it starts, ``no_touch_depth_m`` where it ends, ``armed_from_s``/``armed_until_s``);
    what follows a detected touch (``crossing``: ``duration_s``, ``descent_m``,
    ``max_speed_mps``, ``min_speed_mps``, ``constant_speed``; ``finish_speed_mps``,
    ``final_depth_m``); and the verification's touch (``first_contact_s``, ``detect_s``,
    ``react_s``, ``react_depth_m``; profile times, s); the stop of the guard
    (:func:`~peginsert.planner.guard.guard_stop`: ``stop_bound_n``, ``impact_n``, ``run_on_m``)
    and the verification's force at detection, ``force_at_detection_n``.
    """
    c, sensor = m.command, scenario.sensor
    if c is None or sensor is None:
        return None
    full = scenario.robot.quill_full_speed
    speeds = c.crossing.knots[:, 2]
    react = m.react_time
    timing = scenario.timing
    assert timing is not None
    stop = guard_stop(scenario, c.guard_speed)
    return {
        "measure": sensor.measure,
        "threshold_n": finite_or_none(sensor.threshold_n),
        "sample_period_s": finite_or_none(sensor.sample_period),
        "noise_n": finite_or_none(sensor.noise_n),
        "latency_s": finite_or_none(sensor.latency),
        "controller": scenario.controller.to_dict(),
        "reaction_delay_s": [finite_or_none(timing.min_delay), finite_or_none(timing.max_delay)],
        "guard_speed_mps": finite_or_none(c.guard_speed),
        "guard_speed_percent": finite_or_none(100 * c.guard_speed / full),
        "standoff_depth_m": finite_or_none(c.profile.at(c.arm_from)[0]),
        "no_touch_depth_m": finite_or_none(c.profile.at(c.arm_until + timing.max_delay)[0]),
        "armed_from_s": finite_or_none(c.arm_from),
        "armed_until_s": finite_or_none(c.arm_until),
        "crossing": {
            "duration_s": finite_or_none(c.crossing.end_time),
            "descent_m": finite_or_none(c.crossing.knots[-1, 1]),
            "max_speed_mps": finite_or_none(float(np.max(speeds))),
            "min_speed_mps": finite_or_none(float(np.min(speeds))),
            "constant_speed": bool(np.ptp(speeds[1:]) < 1e-12) if speeds.size > 1 else True,
        },
        "stop_bound_n": finite_or_none(stop.force),
        "impact_n": finite_or_none(stop.impact),
        "run_on_m": finite_or_none(stop.reach),
        "force_at_detection_n": finite_or_none(m.detect_force_n),
        "finish_speed_mps": finite_or_none(c.finish_speed),
        "final_depth_m": finite_or_none(c.target),
        "first_contact_s": finite_or_none(m.window_start + m.verification.first_contact),
        "detect_s": finite_or_none(m.detect_time),
        "react_s": finite_or_none(react),
        "react_depth_m": finite_or_none(c.profile.at(react)[0]) if math.isfinite(react) else None,
    }


def _segment_dict(m: Motion, g: Segment, full: float) -> dict[str, Any]:
    v_max = g.max_speed
    return {
        "phase": g.phase,
        "start_s": finite_or_none(g.start_s),
        "end_s": finite_or_none(g.end_s),
        "depth_from_m": finite_or_none(g.depth_from),
        "depth_to_m": finite_or_none(g.depth_to),
        "speed_mps": finite_or_none(g.speed),
        "speed_percent": finite_or_none(g.speed_percent),
        "max_speed_mps": finite_or_none(v_max),
        "max_speed_percent": finite_or_none(100 * v_max / full),
        "peak_force_n": finite_or_none(g.peak_force_n),
    }


def _max_speed(m: Motion, t0: float, t1: float) -> float:
    """The largest commanded speed of ``m`` over ``[t0, t1]`` (m/s)."""
    return m.profile.max_speed(t0, t1)
