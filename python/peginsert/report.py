"""The readable report of ``peginsert plan``: the scenario, capture and margins, the floor force,
the plan's phases with speeds and durations (for a touch-triggered plan, the touch, its detection
and the reaction), the baseline, the speedup, peaks against the limits, and the verdict."""

from __future__ import annotations

import math
from collections.abc import Mapping

from peginsert.geometry import clearance
from peginsert.planner import Motion, Plan
from peginsert.planner.guard import guard_stop
from peginsert.planner.margins import NONE_FOUND, Margin
from peginsert.planner.settings import SETTINGS

__all__ = ["margin_lines", "plan_report"]


def plan_report(plan: Plan, *, title: str = "peginsert plan", form: str | None = None) -> str:
    """The report as text (mm, deg, N, s); ``form``: the plan the command's files hold, when
    not the recommended one."""
    s = plan.scenario
    f = plan.feasibility
    mis = s.misalignment
    peg, hole = s.peg, s.hole
    lines = [f"{title}: {s.robot.name}"]
    peg_txt = f"peg {peg.width * 1e3:.3f} mm square"
    if peg.chamfered:
        peg_txt += f", chamfer {peg.chamfer_width * 1e3:.3f} mm x {math.degrees(peg.chamfer_angle):.1f} deg (tip {peg.tip_width * 1e3:.3f} mm)"
    hole_txt = f"hole {hole.width * 1e3:.3f} mm"
    hole_txt += (
        f", chamfer {hole.chamfer_width * 1e3:.3f} mm x {math.degrees(hole.chamfer_angle):.1f} deg"
        if hole.chamfered
        else ", sharp edge"
    )
    lines += [
        f"  parts         {peg_txt}",
        f"                {hole_txt}; clearance {clearance(peg, hole) * 1e3:.3f} mm per side",
        f"  misalignment  dx = {float(mis.dx) * 1e3:+.3f} mm, dy = {float(mis.dy) * 1e3:+.3f} mm, "
        f"dyaw = {math.degrees(float(mis.dyaw)):+.3f} deg; friction {s.friction:g}",
        f"  limit         {s.force_limit_kind} contact force <= {s.force_limit:g} N"
        + ("" if s.moment_limit is None else f"; sensor moment <= {s.moment_limit:g} N m"),
        f"  robot pose    theta = ({', '.join(f'{math.degrees(v):.1f}' for v in s.insertion_pose)}) deg; "
        f"full quill speed {s.robot.quill_full_speed * 1e3:g} mm/s",
    ]
    if s.sensor is not None:
        ws = s.sensor
        lines.append(
            f"  sensor        wrist: {ws.measure} force > {ws.threshold_n:g} N, sampled every {1e3 * ws.sample_period:g} ms "
            f"with {ws.noise_n:g} N rms noise; its signal reaches the controller {1e3 * ws.latency:g} ms later"
        )
        lines.append(f"  controller    {s.controller.describe(ws)}")
    if float(mis.dz) != 0.0:
        lines.append(
            f"  hole height   dz = {1e3 * float(mis.dz):+.3f} mm: its top face is {1e3 * abs(float(mis.dz)):.3f} mm "
            f"{'above' if float(mis.dz) >= 0 else 'below'} where the robot believes it"
        )
    lines.append("")
    cap = f.capture
    lines.append(
        f"  capture       {'yes' if cap.captured else 'NO'}: margin {cap.margin * 1e3:.3f} mm "
        f"(L_exact {cap.L_exact * 1e3:.3f} mm, L_paper {cap.L_paper * 1e3:.3f} mm)"
    )
    if f.floor_forces_n:
        others = ", ".join(f"{k} {v:.1f} N" for k, v in f.floor_forces_n.items() if k != s.force_limit_kind)
        slack = s.force_limit - f.floor_force_n
        lines.append(
            f"  floor force   {f.floor_force_n:.1f} N {s.force_limit_kind} to centre the peg quasi-statically ({others}): "
            + (f"{slack:.1f} N under the limit" if slack >= 0 else f"{-slack:.1f} N over the limit (an estimate)")
        )
        if not math.isnan(f.creep_peak_force_n):
            lines.append(
                f"  creep check   a constant 0.1 % of full speed verifies at {f.creep_peak_force_n:.1f} N: "
                + (
                    "under the limit, so the estimate was pessimistic"
                    if f.creep_peak_force_n <= s.force_limit
                    else "over the limit"
                )
            )
        c = f.correction
        lines.append(
            f"  correction    the arm must yield dx {c[0] * 1e3:+.3f} mm, dy {c[1] * 1e3:+.3f} mm, "
            f"dyaw {math.degrees(c[2]):+.4f} deg for the peg to enter the bore"
        )
    if plan.step_wrench is not None and plan.response is not None:
        w = plan.step_wrench
        peak = plan.response.peak_deflection
        lines.append(
            f"  step wrench   Fx {w[0]:.1f} N, Fy {w[1]:.1f} N, tau_z {w[2]:.3f} N m (hand frame); "
            f"peak deflection {peak[0] * 1e3:+.3f}, {peak[1] * 1e3:+.3f} mm, {math.degrees(peak[2]):+.4f} deg"
        )
    lines.append("")
    touch = "touch-triggered " if s.sensor is not None else ""
    if plan.varying is not None:
        lines += _motion_table(f"{touch}varying-speed plan (verified)", plan.varying, s.force_limit_kind, s.dt)
        lines += _touch_lines(plan, plan.varying)
    if plan.segments is not None:
        lines += _motion_table(
            f"{touch}constant-speed segments, V+ form (verified)", plan.segments, s.force_limit_kind, s.dt
        )
        lines += _touch_lines(plan, plan.segments)
    if plan.baseline is not None:
        b = plan.baseline
        v = b.segments[0].speed if b.segments else math.nan
        lines.append(
            f"  safe constant speed (baseline): {v * 1e3:.2f} mm/s = {100 * v / s.robot.quill_full_speed:.2f} % of full speed, "
            f"cycle {b.cycle_time_s:.3f} s, verified peak {b.peak_force_n:.1f} N{_converged(b, s.dt)}"
        )
    best = plan.recommended
    if best is not None and plan.baseline is not None and best is not plan.baseline:
        lines.append(
            f"  speedup       {plan.speedup:.1f}x: {plan.baseline.cycle_time_s:.3f} s at the safe constant speed "
            f"against {best.cycle_time_s:.3f} s ({plan.recommended_form})"
        )
    if plan.varying is None and plan.feasibility.feasible:
        lines.append("  note          no step-response crossing profile verified under the limit")
    if best is not None:
        m = best
        lines.append(
            f"  peaks         {s.force_limit_kind} force {m.peak_force_n:.1f} N of {s.force_limit:g} N; "
            f"moment at the wrist sensor {m.peak_sensor_moment_nm:.2f} N m"
            + ("" if s.moment_limit is None else f" of {s.moment_limit:g} N m")
        )
        lines += margin_lines(plan.margins, "  margins       ", "                ")
    chosen = form if form is not None else plan.recommended_form
    if chosen is not None:
        lines.append(f"  files hold    the {chosen} plan" + ("" if form is None else " (--form)"))
    lines += [
        "  population    not judged here: every verdict above is for the nominal part; peginsert study verifies a",
        "                plan over the production spread of parts and misalignments",
        "",
        f"  verdict       {plan.verdict}",
    ]
    return "\n".join(lines)


def _touch_lines(plan: Plan, m: Motion) -> list[str]:
    """The touch of a touch-triggered motion's verification: first contact, detection,
    reaction, and the guard."""
    s, c = plan.scenario, m.command
    if c is None or s.sensor is None:
        return []
    touch_t = m.window_start + m.verification.first_contact
    detect_t = m.detect_time
    guard = f"guard {1e3 * c.guard_speed:.2f} mm/s from {1e3 * c.profile.at(c.arm_from)[0]:.3f} mm"
    if not math.isfinite(detect_t):
        return [f"    touch     {guard}: no touch detected; the no-touch branch went on to the final depth", ""]
    react_t = m.react_time
    z_touch = c.profile.at(touch_t)[0] if math.isfinite(touch_t) else math.nan
    z_react = c.profile.at(react_t)[0]
    stop = guard_stop(s, c.guard_speed)
    how = "the stop, then" if s.controller.stops else "then"
    return [
        f"    touch     {guard}; first contact at {touch_t:.4f} s (command at {1e3 * z_touch:.3f} mm)",
        f"    detected  at {detect_t:.4f} s, the first sample over {s.sensor.threshold_n:g} N "
        f"({1e3 * (detect_t - touch_t):.1f} ms after contact)",
        f"    stop      {m.detect_force_n:.1f} N at detection; the guard's bound {stop.force:.1f} N: impact {stop.impact:.1f} N "
        f"({100 * stop.impact / s.force_limit:.0f} % of the limit), run-on {1e6 * stop.reach:.2f} um",
        f"    reaction  at {react_t:.4f} s ({1e3 * (react_t - detect_t):.1f} ms after detection): {how} the crossing "
        f"from {1e3 * z_react:.3f} mm ({1e3 * c.crossing.end_time:.1f} ms, "
        f"{1e3 * c.crossing.knots[-1, 1]:.3f} mm deeper), then {1e3 * c.finish_speed:.1f} mm/s to {1e3 * c.target:.3f} mm",
        "",
    ]


def _converged(m: Motion, dt: float) -> str:
    """Where a motion was verified at a finer step than the scenario's ``dt``, what and why."""
    if not m.verified_dt < dt:
        return ""
    return (
        f", verified at dt = {m.verified_dt:g} s (its peak within {100 * SETTINGS.converge_band:g} % of the limit at "
        f"{dt:g} s; the verdict no longer changes)"
    )


def _motion_table(title: str, m: Motion, kind: str, dt: float) -> list[str]:
    lines = [
        f"  {title}: cycle {m.cycle_time_s:.3f} s, peak {m.peak_force_n:.1f} N{_converged(m, dt)}",
        f"    {'phase':<10}{'depth (mm)':>20}{'time (s)':>18}{'speed (max)':>22}{f'peak {kind}':>16}",
    ]
    for seg in m.segments:
        if seg.phase == "settle":
            continue
        depth = f"{seg.depth_from * 1e3:7.3f} -> {seg.depth_to * 1e3:7.3f}"
        span = f"{seg.start_s:6.3f} - {seg.end_s:6.3f}"
        speed = f"{seg.max_speed * 1e3:7.2f} mm/s {seg.max_speed_percent:6.2f} %"
        peak = "-" if math.isnan(seg.peak_force_n) else f"{seg.peak_force_n:.1f} N"
        lines.append(f"    {seg.phase:<10}{depth:>20}{span:>18}{speed:>22}{peak:>16}")
    lines.append("")
    return lines


def _peak(x: float, status: str) -> str:
    return f"{x:.0f} N" if math.isfinite(x) else f"not run ({status})"


def margin_lines(margins: Mapping[str, Margin] | None, first: str, rest: str) -> list[str]:
    """A plan's margins on its assumptions, one line each (none without margins): the interval
    of values over which the same motion stays safe, both ends, and the peaks at half and twice
    the assumed value."""
    out: list[str] = []
    for m in (margins or {}).values():
        out.append(
            f"{first if not out else rest}{m.name}: {margin_span(m)}; peak "
            f"{_peak(m.peak_at_half_n, m.status_at_half)} at half, "
            f"{_peak(m.peak_at_double_n, m.status_at_double)} at twice the assumed value"
        )
    return out


def margin_span(m: Margin) -> str:
    """Where a margin's motion stays safe, in words."""
    unit = f" {m.unit}" if m.unit != "1" else ""
    if math.isnan(m.factor):
        return f"not safe at the assumed {m.assumed:.3g}{unit} ({m.status_below.replace('_', ' ')})"
    lo = f"{m.lower:.3g}" + (" (the smallest tried)" if m.status_below == NONE_FOUND and m.lower > 0 else "")
    if m.assumed == 0:
        lo = "0"
    hi = f"{m.verified_up_to:.3g} (the largest tried)" if math.isinf(m.upper) else f"{m.upper:.3g}"
    span = f"safe from {lo} to {hi}{unit}"
    if m.assumed > 0:
        span += f", {m.factors_text()} the assumed {m.assumed:.3g}"
    beyond = [
        f"{status.replace('_', ' ')} {side}"
        for status, side in ((m.status_below, "below"), (m.status_above, "above"))
        if status != NONE_FOUND
    ]
    if beyond:
        span += f" (each end within {100 * m.resolution:.0f} %; beyond it: {', '.join(beyond)})"
    return span
