"""Planning one scenario (docs/method.md, "Planning"): feasibility, the step-force response,
the chamfer-crossing profile, the spliced varying-speed plan and its constant-speed-segment form,
the fastest safe constant speed; with a wrist sensor, the touch-triggered forms. Every motion is
verified in the closed-loop simulation."""

from __future__ import annotations

import dataclasses
import functools
import math

import numpy as np
from numpy.typing import NDArray

from peginsert.errors import ConfigError, ParameterError
from peginsert.planner.crossing import crossing_profile
from peginsert.planner.feasibility import check_feasibility, creep_check, not_run
from peginsert.planner.guard import guard_speed_limit
from peginsert.planner.margins import plan_margins
from peginsert.planner.motions import (
    baseline_profile,
    baseline_program,
    segments_profile,
    segments_program,
    varying_profile,
    varying_program,
)
from peginsert.planner.results import Feasibility, Motion, Plan
from peginsert.planner.search import fastest_verified, search_fastest
from peginsert.planner.settings import SETTINGS
from peginsert.planner.touch import TOUCH_FORMS, GuardWindow, design_touch_plan
from peginsert.planner.verify import row_verdicts, verify_batch, verify_motion
from peginsert.profile import CommandProfile
from peginsert.response import simulate_response_batch
from peginsert.scenario import GUARD_WITHOUT_SENSOR, Scenario
from peginsert.status import Status

__all__ = ["plan_insertion", "plan_touch_triggered"]


def _largest_crossing_scale(s: Scenario, floor_wrench: NDArray[np.float64], settle: float, hi: float) -> float:
    """The largest multiple, at most ``hi``, of the floor wrench whose step response brings the
    peg into the bore (:func:`crossing_profile`), by bisection on the responses alone; 1 if
    none above the floor does."""

    def crosses(scale: float) -> bool:
        batch = simulate_response_batch(
            s.robot,
            s.q0[None, :],
            (floor_wrench * scale)[None, :],
            duration=settle,
            dt=s.dt,
            wrench_frame="hand",
            error_control=s.error_control,
        )
        return math.isfinite(crossing_profile(s, batch[0])[2])

    if hi <= 1.0 or crosses(hi):
        return max(hi, 1.0)
    lo = 1.0
    for _ in range(SETTINGS.crossing_steps):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if crosses(mid) else (lo, mid)
    return lo


def plan_insertion(scenario: Scenario, *, baseline: bool = True) -> Plan:
    """Plan, verify and compare (docs/method.md, "Planning").

    1. Feasibility: capture, ``tan(alpha) > mu``, the quasi-static floor force.
    2. Step wrenches toward the hole centre, from the floor wrench up to (and past) the largest
       the quasi-static estimate allows under the limit, and the arm's response to each at the
       insertion pose (the paper's Fig. 3).
    3. Each response's crossing profile, from its non-decreasing lower envelope and z*; the
       quill leads it by the wrench's axial force over the quill stiffness.
    4. The spliced plan with the fastest crossing whose touch and crossing verify under the
       limit, and the fastest bore speed that verifies safe.
    5. The same plan in constant-speed segments, each speed the fastest that verifies safe
       (tried whether or not a crossing profile verified).
    6. The baseline: the fastest safe constant speed over the whole motion.

    With a wrist sensor (``scenario.sensor``) steps 2-5 are touch-triggered instead
    (:func:`plan_touch_triggered`). Outcomes are data: an infeasible scenario gives a plan whose
    ``feasibility`` says why; the plan's :attr:`~Plan.recommended` motion is the fastest that
    verified safe.
    """
    if not isinstance(scenario, Scenario):
        raise ParameterError(
            "scenario", type(scenario).__name__, "a peginsert.scenario.Scenario (Scenario.from_toml(path) reads a file)"
        )
    if not isinstance(baseline, bool):
        raise ParameterError("baseline", baseline, "True or False: whether to plan the safe constant speed too")
    s = scenario
    if s.sensor is None and s.guard_speed is not None:
        raise ParameterError("guard_speed", s.guard_speed, GUARD_WITHOUT_SENSOR)
    feas = check_feasibility(s)
    if not feas.feasible:
        return Plan(s, feas)
    if s.sensor is not None:
        return plan_touch_triggered(s, feas, baseline=baseline)
    v_full = s.robot.quill_full_speed
    scale_max = s.force_limit / feas.floor_force_n if feas.floor_force_n > 0 else 1.0
    natural, zeta = s.robot.natural_modes(s.q0)
    settle = float(min(3.0, max(0.3, 8.0 / (2 * math.pi * natural[0] * max(zeta[0], 0.02)))))
    z_touch = s.contact_depth
    z_cross = s.crossing_end

    # Step responses to every candidate wrench, in one batched call.
    designs = [1.0 + d * max(scale_max - 1.0, 0.0) for d in SETTINGS.designs]
    top = _largest_crossing_scale(s, feas.floor_wrench, settle, max(designs))
    scales = np.unique([*designs, *(1.0 + f * (top - 1.0) for f in SETTINGS.crossing_designs)])
    wrenches = feas.floor_wrench[None, :] * scales[:, None]
    responses = simulate_response_batch(
        s.robot,
        np.tile(s.q0, (len(scales), 1)),
        wrenches,
        duration=settle,
        dt=s.dt,
        wrench_frame="hand",
        error_control=s.error_control,
    )
    candidates = []
    for i, scale in enumerate(scales):
        t, z, t_cross = crossing_profile(s, responses[i])
        if not math.isfinite(t_cross):
            continue
        t_c, z_c = t, z.copy()
        z_c[0] = z_touch
        lead = feas.floor_forces_n["axial"] * scale / s.robot.quill_stiffness
        candidates.append((t_cross, i, t_c, z_c, lead))

    # The crossing alone, for every candidate and a few touch speeds: keep the fastest safe one.
    chosen = None
    if candidates:
        touch_speeds = [v_full * f for f in (1.0, 0.5, 0.2, 0.1, 0.05, 0.025)]
        trials = [(c, v) for v in touch_speeds for c in candidates]
        built = [varying_profile(s, c[2], c[3], v, None, c[4]) for c, v in trials]
        batch = verify_batch(s, [b[0] for b in built], [b[1] for b in built], [b[2] for b in built], samples=False)
        # The crossing's verdict (its touch and chamfer phases, to the end of the chamfer).
        crossed = row_verdicts(s, batch, np.full(len(trials), z_cross), phases=("touch", "chamfer")).inserted
        for j, ((_, i, t_c, z_c, lead), v_touch) in enumerate(trials):
            if crossed[j]:
                total = built[j][2]
                if chosen is None or total < chosen[0]:
                    chosen = (total, i, t_c, z_c, lead, v_touch)

    slowest = SETTINGS.slowest_fraction * v_full
    varying = None
    response, wrench, crossing = None, None, None
    if chosen is not None:
        _, i, t_c, z_c, lead, v_touch = chosen
        response, wrench, crossing = responses[i], wrenches[i], (t_c, z_c)

        def make(v: float) -> tuple[CommandProfile, float, float]:
            return varying_profile(s, t_c, z_c, v_touch, v, lead)

        found = fastest_verified(make, s, slowest, v_full)
        if found is not None:
            varying = dataclasses.replace(found[1], program=varying_program(s, t_c, z_c, v_touch, found[0], lead))
    elif candidates:
        i = min(candidates, key=lambda c: c[0])[1]
        response, wrench = responses[i], wrenches[i]

    return _with_margins(
        _diagnosed(Plan(s, feas, response, wrench, crossing, varying, _segments(s), _baseline(s) if baseline else None))
    )


def _with_margins(plan: Plan) -> Plan:
    """The plan with its recommended motion's margins on the assumptions (none without one)."""
    best = plan.recommended
    if best is None:
        return plan
    return dataclasses.replace(plan, margins=plan_margins(plan.scenario, best))


def _diagnosed(plan: Plan) -> Plan:
    """The plan, with why its verifying simulation could not run when no motion is safe because
    of that (the slowest constant speed did not run either)."""
    if plan.ok:
        return plan
    _, _, status = creep_check(plan.scenario)
    if status in (Status.OK, Status.OVER_LIMIT):
        return plan
    return dataclasses.replace(plan, not_run=not_run(status, plan.scenario))


def _segments(s: Scenario) -> Motion | None:
    """Constant-speed segments: the fastest safe crossing speed with a gentle bore (0.2 % of full
    speed), then the fastest safe bore speed at that crossing speed and at the slower ones of
    ``SETTINGS.segment_crossing_fractions`` (a slower crossing leaves the arm better centred,
    so the bore may go faster), stopping once the bore reaches full speed or a slower crossing
    no longer shortens the cycle; the quickest."""
    v_full = s.robot.quill_full_speed
    slowest = SETTINGS.slowest_fraction * v_full
    gentle = SETTINGS.gentle_fraction * v_full
    v_cross = search_fastest(lambda v: segments_profile(s, v, gentle), s, slowest, v_full)
    if v_cross is None:
        return None
    best: Motion | None = None
    for fraction in SETTINGS.segment_crossing_fractions:
        vc = max(v_cross * fraction, slowest)
        seg = fastest_verified(functools.partial(_segments_at, s, vc), s, slowest, v_full)
        if seg is not None and best is not None and seg[1].cycle_time_s >= best.cycle_time_s:
            break  # a slower crossing no longer pays for itself
        if seg is not None:
            best = dataclasses.replace(seg[1], program=segments_program(s, vc, seg[0]))
            if seg[0] >= v_full * (1 - 1e-12):
                break  # the bore is at full speed: nothing left to gain
    return best


def _segments_at(s: Scenario, v_cross: float, v_bore: float) -> tuple[CommandProfile, float, float]:
    """The segments profile at crossing speed ``v_cross`` and bore speed ``v_bore`` (m/s)."""
    return segments_profile(s, v_cross, v_bore)


def _baseline(s: Scenario) -> Motion | None:
    """The fastest safe constant speed over the whole motion (unguarded)."""
    v_full = s.robot.quill_full_speed
    found = fastest_verified(lambda v: baseline_profile(s, v), s, SETTINGS.slowest_fraction * v_full, v_full)
    return None if found is None else dataclasses.replace(found[1], program=baseline_program(s, found[0]))


def plan_touch_triggered(s: Scenario, feas: Feasibility, *, baseline: bool = True) -> Plan:
    """The touch-triggered plans of a scenario with a wrist sensor, for its own part: the guard
    from the stand-off above the top face at the scenario's guard speed (or the largest whose
    stop takes ``guard_force_fraction`` of the limit), then the varying (force-margin) and the
    segments crossings, each the fastest whose whole motion verifies safe
    (:func:`~peginsert.planner.touch.design_touch_plan` on the one part); the baseline is the
    unguarded constant speed."""
    sensor = s.sensor
    assert sensor is not None
    window = GuardWindow.nominal(s)
    v_guard = s.guard_speed
    if v_guard is None:
        v_guard = min(guard_speed_limit(s, SETTINGS.guard_force_fraction * s.force_limit), s.robot.quill_full_speed)
    crossing_time = (window.descent - s.force_limit / s.robot.quill_stiffness) / v_guard
    assert s.timing is not None
    if sensor.sample_period + s.timing.max_delay >= crossing_time:
        raise ConfigError(
            "sensor.latency",
            sensor.latency,
            f"sample_period + latency + the controller's signal_cycle < {crossing_time:.4g} s, the time the guarded "
            "descent takes to cross the chamfer (a later reaction comes after the crossing is over)",
        )
    rows = s.row()[None, :]
    keys = np.zeros(1, dtype=np.uint64)
    motions: dict[str, Motion | None] = {}
    for form in TOUCH_FORMS:
        design = design_touch_plan(s, rows, keys, 1.0, form=form, window=window, v_guard=v_guard)
        motions[form] = (
            None
            if design.command is None
            else verify_motion(s, design.command, design.window_start, design.cycle_time_s, design.program)
        )
    return _with_margins(
        _diagnosed(
            Plan(
                s,
                feas,
                varying=motions["varying"],
                segments=motions["segments"],
                baseline=_baseline(s) if baseline else None,
            )
        )
    )
