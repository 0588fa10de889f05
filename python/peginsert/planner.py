"""The paper's method, made explicit (DESIGN.md section 5): feasibility, the step-force response,
the chamfer-crossing profile, the spliced varying-speed plan and its constant-speed-segment form,
and the fastest safe constant speed -- every motion verified in the closed-loop simulation.

Depth is the tip's depth below the hole's top face (m, positive down); speeds are quill speeds
(m/s), also given as a percentage of the robot's full speed.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from peginsert.errors import ParameterError, SingularPoseError
from peginsert.geometry import (
    Capture,
    Misalignment,
    capture,
    chamfer_depth,
    crossing_depth,
)
from peginsert.insertion import Insertion, InsertionBatch, simulate_insertion_batch
from peginsert.profile import CommandProfile
from peginsert.response import Response, simulate_response_batch
from peginsert.scenario import Scenario

__all__ = ["Feasibility", "Motion", "Plan", "Segment", "check_feasibility", "plan_insertion", "required_correction"]

#: Phases of every planned motion, in order.
PHASES = ("approach", "touch", "chamfer", "bore", "settle")
#: Speeds tried per round of a search (two blocks of SIMD lanes).
_SEARCH_WIDTH = 16
_SEARCH_ROUNDS = 3
#: The slowest speed a search considers, as a fraction of full speed (0.1 %).
_SLOWEST = 1e-3
#: A search simulates each candidate until the command is this far (m) into the bore; the
#: motion it picks is then verified whole.
_SEARCH_DEPTH_INTO_BORE = 2e-3
#: How close (m) to the commanded final depth a verified motion must end.
_DEPTH_TOLERANCE = 5e-5
#: Time over which the quill's lead on the crossing profile builds up after contact (s).
_LEAD_RAMP = 2e-3
#: How long a crossing-only check holds at the crossing depth (s).
_HOLD = 0.03
#: Sizes of the step wrench tried, as fractions of the way from the floor wrench to the one the
#: limit allows by the quasi-static estimate (beyond 1: more than the estimate allows; the
#: verifier decides).
_DESIGNS = (0.3, 0.5, 0.7, 0.85, 1.0, 1.25, 1.6, 2.0)
#: Also tried: these fractions of the way from the floor wrench to the largest one whose step
#: response still brings the peg into the bore. A wrench much above the floor deflects the arm
#: past the clearance window, so with a limit far above the floor force every design may miss.
_CROSSING_DESIGNS = (0.25, 0.5, 0.75, 1.0)
#: Bisection steps for that largest crossing wrench.
_CROSSING_STEPS = 12


@dataclass(frozen=True)
class Feasibility:
    """Whether any motion can insert the peg under the limit, and why not.

    Attributes
    ----------
    feasible : bool
        Captured, chamfer steep enough for the friction, and the quasi-static floor force under
        the limit.
    reason : str or None
        Why not, in words, with the amounts.
    capture : Capture
        The exact capture test and its margins.
    chamfer_angle : float
        The chamfer angle that guides the peg (rad): the hole's if chamfered, else the peg's.
    correction : ndarray, shape (3,)
        Deflection ``(dx, dy, dyaw)`` the arm must make for the peg to enter the bore, hole
        frame (m, m, rad).
    floor_wrench : ndarray, shape (3,)
        The static wrench ``(Fx, Fy, tau_z)`` on the tool that makes that deflection, hand frame
        (N, N, N m): the arm's stiffness times the correction.
    floor_forces : dict
        The contact forces that wrench implies on the chamfer, by kind (N).
    floor_force : float
        The one of the limit's kind (N). It is an estimate (it adds both sides' chamfer forces
        as if they acted at once), so when it exceeds the limit the verdict is left to the
        verifier: ``creep_peak_force`` is then the verified peak of a creeping constant speed
        (0.1 % of full speed), and only if that too exceeds the limit is the scenario infeasible.
    creep_peak_force : float
        That verified peak (N); NaN when the estimate was under the limit.
    """

    feasible: bool
    reason: str | None
    capture: Capture
    chamfer_angle: float
    correction: NDArray[np.float64]
    floor_wrench: NDArray[np.float64]
    floor_forces: dict[str, float]
    floor_force: float
    creep_peak_force: float = math.nan


@dataclass(frozen=True)
class Segment:
    """One phase of a motion: its span (s, profile time), depths (m), mean speed ``speed``
    (m/s; the distance over the duration, acceleration included), the largest commanded speed
    ``max_speed`` (m/s; what a speed setting programs for a constant-speed piece), both also as
    percentages of full speed, and the verified peak force of the limit's kind (N)."""

    phase: str
    start_s: float
    end_s: float
    depth_from: float
    depth_to: float
    speed: float
    speed_percent: float
    max_speed: float
    max_speed_percent: float
    peak_force_n: float


@dataclass(frozen=True)
class Motion:
    """A commanded motion and its closed-loop verification.

    Attributes
    ----------
    profile : CommandProfile
        The depth command from the start height to the final depth.
    verification : Insertion
        The verifying simulation (its time axis starts at ``window_start`` of the profile).
    window_start : float
        Profile time at which the verification starts (s); before it the motion is free of
        contact and the arm at rest. For motions that stop at the stand-off it is the stop,
        where the quill is at rest on its command; otherwise the command cruises there, 1 mm
        above the stand-off, and the quill tracks it exactly.
    cycle_time : float
        Time from the start to the command's arrival at the final depth (s).
    peak_force : float
        Verified peak contact force of the scenario's limit kind (N).
    peak_by_phase : dict
        Verified peak of that kind per phase (N); NaN for a phase outside the window.
    peak_sensor_moment : float
        Verified peak moment at the wrist sensor (N m).
    final_depth : float
        Where the tip ended (m).
    safe : bool
        Verified: under the force (and moment) limit, ran to the end, reached the final depth.
    segments : list of Segment
        The phases with their depths, speeds and peaks.
    """

    profile: CommandProfile
    verification: Insertion
    window_start: float
    cycle_time: float
    peak_force: float
    peak_by_phase: dict[str, float]
    peak_sensor_moment: float
    final_depth: float
    safe: bool
    segments: list[Segment] = field(default_factory=list)


@dataclass(frozen=True)
class Plan:
    """The result of :func:`plan_insertion`.

    Attributes
    ----------
    scenario : Scenario
    feasibility : Feasibility
    response : Response or None
        The arm's response to the step wrench at the insertion pose (the paper's Fig. 3).
    step_wrench : ndarray or None, shape (3,)
        That wrench, hand frame (N, N, N m): the largest the limit allows toward the hole centre.
    crossing : tuple of ndarray or None
        ``(t, depth)``: the chamfer-crossing profile from the response's lower envelope (s, m).
    varying : Motion or None
        The varying-speed plan: full-speed approach, stop at the stand-off, touch, the crossing
        profile, the bore at the fastest safe speed.
    segments : Motion or None
        The same plan with constant-speed pieces (speed percentages, as a V+ program sets them).
    baseline : Motion or None
        The fastest safe constant speed over the whole motion.
    """

    scenario: Scenario
    feasibility: Feasibility
    response: Response | None = None
    step_wrench: NDArray[np.float64] | None = None
    crossing: tuple[NDArray[np.float64], NDArray[np.float64]] | None = None
    varying: Motion | None = None
    segments: Motion | None = None
    baseline: Motion | None = None

    @property
    def recommended_form(self) -> str | None:
        """Which motion to use: ``"varying"`` or ``"segments"``, whichever verified safe and is
        faster; ``"baseline"`` if only the constant speed is safe; None if nothing is."""
        safe = [(m.cycle_time, name) for name, m in (("varying", self.varying), ("segments", self.segments)) if m is not None and m.safe]
        if safe:
            return min(safe)[1]
        return "baseline" if self.baseline is not None and self.baseline.safe else None

    @property
    def recommended(self) -> Motion | None:
        """The motion of :attr:`recommended_form`."""
        form = self.recommended_form
        return None if form is None else getattr(self, form)

    @property
    def ok(self) -> bool:
        """True when a verified safe motion exists."""
        return self.recommended is not None

    @property
    def speedup(self) -> float:
        """Baseline cycle time over the recommended motion's (NaN without both)."""
        best = self.recommended
        if best is None or self.baseline is None:
            return math.nan
        return self.baseline.cycle_time / best.cycle_time

    @property
    def verdict(self) -> str:
        """One line: what the planner concluded."""
        s = self.scenario
        if not self.feasibility.feasible:
            return f"INFEASIBLE: {self.feasibility.reason}"
        best = self.recommended
        if best is None:
            return "NO SAFE PLAN: the verified motions exceed the limit or do not reach the final depth"
        name = {
            "varying": "the varying-speed plan",
            "segments": "the constant-speed-segment plan",
            "baseline": "only the safe constant speed",
        }[self.recommended_form or "baseline"]
        base = (
            ""
            if self.baseline is None or best is self.baseline
            else f", {self.speedup:.1f}x faster than the safe constant speed"
        )
        return (
            f"SAFE: {name} inserts in {best.cycle_time:.3f} s with a verified peak "
            f"{s.force_limit_kind} force of {best.peak_force:.1f} N (limit {s.force_limit:g} N){base}"
        )


# -- feasibility -------------------------------------------------------------------------------


def required_correction(scenario: Scenario, k_hand: NDArray[np.float64] | None = None) -> NDArray[np.float64]:
    """The deflection ``(dx, dy, dyaw)`` (hole frame, m, m, rad) that brings the peg from its
    misalignment into the bore-entry region ``p k(psi) + 2 max(|x|, |y|) <= W`` (DESIGN.md
    section 2) at the least quasi-static contact force of the scenario's limit kind: a grid
    search over the region's yaw and offsets, with the arm's tool stiffness ``k_hand`` (hand
    frame; default: at the insertion pose)."""
    s = scenario
    p, w = s.peg.width, s.hole.width
    mis = s.misalignment
    dx, dy, psi = float(mis.dx), float(mis.dy), float(mis.dyaw)
    k_hand = s.robot.stiffness_hand(s.q0) if k_hand is None else k_hand
    psi_max = math.asin(min(w / (p * math.sqrt(2.0)), 1.0)) - math.pi / 4
    # Candidate targets: yaw across the region, then offsets within the clearance it leaves.
    psi_t = np.linspace(-psi_max, psi_max, 41)[:, None, None]
    c_t = np.maximum(0.5 * (w - p * (np.cos(psi_t) + np.sin(np.abs(psi_t)))), 0.0)
    u = np.linspace(-1.0, 1.0, 21)
    x_t = c_t * u[None, :, None]
    y_t = c_t * u[None, None, :]
    shape = np.broadcast_shapes(psi_t.shape, x_t.shape, y_t.shape)
    d = np.stack([np.broadcast_to(x_t - dx, shape), np.broadcast_to(y_t - dy, shape), np.broadcast_to(psi_t - psi, shape)], axis=-1)
    cost = _floor_cost(s, k_hand, d.reshape(-1, 3))
    best = d.reshape(-1, 3)[int(np.argmin(cost))]
    # The misalignment itself may already be inside the region.
    if p * (math.cos(psi) + math.sin(abs(psi))) + 2 * max(abs(dx), abs(dy)) <= w:
        return np.zeros(3)
    return np.asarray(best, dtype=np.float64)


def _to_hand(dyaw: float, v: NDArray[np.float64]) -> NDArray[np.float64]:
    """Hole-frame (x, y, yaw) vectors, shape (..., 3), into the hand frame at q0: turn by -dyaw."""
    c, sn = math.cos(dyaw), math.sin(dyaw)
    return np.stack([c * v[..., 0] + sn * v[..., 1], -sn * v[..., 0] + c * v[..., 1], v[..., 2]], axis=-1)


def _to_hole(dyaw: float, v: NDArray[np.float64]) -> NDArray[np.float64]:
    """Hand-frame vectors at q0 into the hole frame: turn by +dyaw."""
    return _to_hand(-dyaw, v)


def _floor_cost(s: Scenario, k_hand: NDArray[np.float64], corrections: NDArray[np.float64]) -> NDArray[np.float64]:
    """The limit-kind chamfer force of the static wrench that holds each correction (M, 3)."""
    dyaw = float(s.misalignment.dyaw)
    wrench = _to_hand(dyaw, corrections) @ k_hand.T
    w_hole = _to_hole(dyaw, wrench)
    alpha = guiding_chamfer_angle(s)
    if math.tan(alpha) <= s.friction:
        return np.full(len(corrections), math.inf)
    return np.asarray(_chamfer_forces_array(w_hole, alpha, s.friction, 0.5 * s.peg.width)[s.force_limit_kind])


def guiding_chamfer_angle(scenario: Scenario) -> float:
    """The chamfer angle that guides the peg (rad): the hole's if it is chamfered, else the
    peg's; with both, the shallower (the harder to slide on)."""
    peg, hole = scenario.peg, scenario.hole
    if hole.chamfered and peg.chamfered:
        return min(hole.chamfer_angle, peg.chamfer_angle)
    return hole.chamfer_angle if hole.chamfered else peg.chamfer_angle


def chamfer_forces(wrench_hole: NDArray[np.float64], alpha: float, mu: float, lever: float) -> dict[str, float]:
    """Quasi-static contact forces (N) that supply a lateral wrench ``(Fx, Fy, tau_z)`` (hole
    frame) by sliding on a chamfer of angle ``alpha`` with friction ``mu``: per side the normal
    force ``N = F_lat / (sin a - mu cos a)`` and the axial force ``N (cos a + mu sin a)``; the
    torque is carried by corners at ``lever`` from the axis. Keys as FORCE_LIMIT_KINDS."""
    forces = _chamfer_forces_array(np.asarray(wrench_hole, dtype=np.float64)[None, :], alpha, mu, lever)
    return {k: float(v[0]) for k, v in forces.items()}


def _chamfer_forces_array(w: NDArray[np.float64], alpha: float, mu: float, lever: float) -> dict[str, NDArray[np.float64]]:
    sa, ca = math.sin(alpha), math.cos(alpha)
    denom = sa - mu * ca
    fx, fy, tz = np.abs(w[:, 0]), np.abs(w[:, 1]), np.abs(w[:, 2])
    n_x, n_y, n_t = fx / denom, fy / denom, tz / (lever * denom)
    axial = (n_x + n_y + n_t) * (ca + mu * sa)
    lateral = np.hypot(fx, fy) + n_t * denom
    return {
        "resultant": np.hypot(lateral, axial),
        "axial": axial,
        "lateral": lateral,
        "normal": np.maximum(n_x, n_y) / 2 + n_t / 4,
    }


def check_feasibility(scenario: Scenario) -> Feasibility:
    """Capture, the friction condition ``tan(alpha) > mu``, and the quasi-static floor force
    (DESIGN.md section 5.1): whether any motion, however slow, stays under the limit."""
    s = scenario
    cap = capture(s.peg, s.hole, s.misalignment)
    alpha = guiding_chamfer_angle(s)
    dyaw = float(s.misalignment.dyaw)
    try:
        k_hand = s.robot.stiffness_hand(s.q0)
    except SingularPoseError as e:
        raise SingularPoseError("insertion_pose[1] (theta2)", e.value, e.allowed) from None
    correction = required_correction(s, k_hand)
    wrench = k_hand @ _to_hand(dyaw, correction)
    w_hole = _to_hole(dyaw, wrench)
    lever = 0.5 * s.peg.width
    forces = chamfer_forces(w_hole, alpha, s.friction, lever) if math.tan(alpha) > s.friction else {}
    floor = forces.get(s.force_limit_kind, math.inf)
    reason = None
    if not cap.captured:
        reason = (
            f"not captured: the peg's leading face needs {(-cap.margin) * 1e3:.3f} mm more room than the entry "
            f"opening gives at this misalignment (L_exact = {cap.L_exact * 1e3:.3f} mm)"
        )
    elif math.tan(alpha) <= s.friction:
        reason = (
            f"the chamfer cannot centre the peg: tan({math.degrees(alpha):.1f} deg) = {math.tan(alpha):.3f} "
            f"<= friction {s.friction:g}"
        )
    creep = math.nan
    if reason is None and floor > s.force_limit:
        # The estimate says no; the closed loop decides: a creeping constant speed.
        creep_safe, creep = _creep_check(s)
        if not creep_safe:
            reason = (
                f"the quasi-static floor {s.force_limit_kind} force {floor:.1f} N exceeds the limit {s.force_limit:g} N "
                f"by {floor - s.force_limit:.1f} N, and a creeping constant speed ({100 * _SLOWEST:g} % of full "
                f"speed) verifies at {creep:.1f} N: no motion, however slow, stays under it"
            )
    return Feasibility(reason is None, reason, cap, alpha, correction, wrench, forces, floor, creep)


def _creep_check(s: Scenario) -> tuple[bool, float]:
    """Verify the slowest constant speed the searches consider, through the chamfer and into the
    bore: (safe, peak force of the limit's kind)."""
    profile, start, end = baseline_profile(s, _SLOWEST * s.robot.quill_full_speed)
    z_check = min(crossing_depth(s.peg, s.hole) + _SEARCH_DEPTH_INTO_BORE, s.insertion_depth)
    stop = min(end, profile.time_to_reach(z_check))
    batch = _verify(s, [profile], [start], [stop], samples=False, settle=0.02)
    safe, peak, _ = _judge(s, batch, 0, depth=profile.at(stop + 0.02)[0])
    return safe, peak


# -- the crossing profile ----------------------------------------------------------------------


def crossing_profile(
    scenario: Scenario, response: Response
) -> tuple[NDArray[np.float64], NDArray[np.float64], float]:
    """The chamfer-crossing depth ``z_plan(t)`` from a step response (DESIGN.md 5.3-5.4): the
    depth the chamfer allows, ``z*``, along the deflected misalignment, replaced by its
    non-decreasing lower envelope (an overshoot must not lift the peg), until the deflected peg
    first enters the bore at ``t_cross``. Returns ``(t, z, t_cross)`` up to ``t_cross``;
    ``t_cross`` is inf if the response never gets there."""
    s = scenario
    mis = s.misalignment
    d = _to_hole(float(mis.dyaw), response.deflection)
    moved = Misalignment(float(mis.dx) + d[:, 0], float(mis.dy) + d[:, 1], float(mis.dyaw) + d[:, 2])
    z_star = np.asarray(chamfer_depth(s.peg, s.hole, moved), dtype=np.float64)
    z_star = np.where(np.isnan(z_star), -np.inf, z_star)
    z_end = crossing_depth(s.peg, s.hole)
    # The crossing ends the first time the deflected peg can enter the bore; after that the bore
    # walls, not the chamfer, guide it, so the free response no longer matters.
    entered = np.flatnonzero(z_star >= z_end - 1e-12)
    if entered.size == 0:
        return response.t, np.minimum.accumulate(z_star[::-1])[::-1], math.inf
    last = int(entered[0])
    envelope = np.minimum.accumulate(z_star[: last + 1][::-1])[::-1]
    z = np.minimum(np.maximum(envelope, envelope[0]), z_end)
    return response.t[: last + 1], z, float(response.t[last])


# -- motions -----------------------------------------------------------------------------------


def _verify(
    scenario: Scenario,
    profiles: Sequence[CommandProfile],
    starts: Sequence[float],
    ends: Sequence[float],
    *,
    samples: bool,
    settle: float | None = None,
) -> InsertionBatch:
    """Verify profiles in one batch, each from its window start; the batch runs to the latest
    end plus ``settle`` (default: the scenario's settle time)."""
    windows = [p.window(t0) for p, t0 in zip(profiles, starts)]
    duration = max(e - t0 for e, t0 in zip(ends, starts)) + (scenario.settle_time if settle is None else settle)
    return simulate_insertion_batch(
        scenario.robot,
        scenario.q0,
        np.tile(scenario.row(), (len(windows), 1)),
        windows,
        scenario.contact,
        profile_ids=np.arange(len(windows)),
        duration=duration,
        dt=scenario.dt,
        sample_every=10 if samples else None,
        force_scale=scenario.force_limit,
    )


def _judge(scenario: Scenario, batch: InsertionBatch, i: int, depth: float | None = None) -> tuple[bool, float, float]:
    """(safe, peak force of the limit's kind, peak sensor moment) of case ``i``: ran to the end,
    under the limits, and the tip ended within tolerance of ``depth`` (default: the final
    depth)."""
    s = scenario
    peak = float(batch.peak(s.force_limit_kind)[i])
    moment = float(batch.peak("sensor_moment")[i])
    target = s.insertion_depth if depth is None else depth
    reached = abs(float(batch.final_depth[i]) - target) <= _DEPTH_TOLERANCE
    safe = bool(batch.status[i] == 0) and reached and peak <= s.force_limit
    if s.moment_limit is not None:
        safe = safe and moment <= s.moment_limit
    return safe, peak, moment


def _motion(scenario: Scenario, profile: CommandProfile, start: float, end: float) -> Motion:
    """Verify one profile with samples and package it."""
    batch = _verify(scenario, [profile], [start], [end], samples=True)
    safe, peak, moment = _judge(scenario, batch, 0)
    run = batch[0]
    by_phase = {name: math.nan for name in profile.phase_names}
    k = scenario.force_limit_kind
    by_phase.update(run.peaks_by_phase(k))
    segments = []
    full = scenario.robot.quill_full_speed
    for name, t0, t1 in profile.phase_spans(end):
        z0, _ = profile.at(t0)
        z1, _ = profile.at(t1)
        speed = (z1 - z0) / (t1 - t0) if t1 > t0 else 0.0
        top = profile.max_speed(t0, t1)
        segments.append(
            Segment(name, t0, t1, z0, z1, speed, 100 * speed / full, top, 100 * top / full, by_phase.get(name, math.nan))
        )
    return Motion(profile, run, start, end, peak, by_phase, moment, run.final_depth, safe, segments)


def _search_fastest(
    make: Callable[[float], tuple[CommandProfile, float, float]],
    scenario: Scenario,
    lo: float,
    hi: float,
) -> float | None:
    """The largest speed in [lo, hi] whose motion verifies safe, by multi-section search on a
    geometric grid: ``make(v)`` gives ``(profile, window_start, end)``. Each candidate is
    simulated until its command is ``_SEARCH_DEPTH_INTO_BORE`` into the bore (where the peaks of
    these motions happen) and judged against where its command then is. Every speed below the
    returned one that was tried also verified safe; None if the slowest fails."""
    s = scenario
    z_check = min(crossing_depth(s.peg, s.hole) + _SEARCH_DEPTH_INTO_BORE, s.insertion_depth)
    best: float | None = None
    for _ in range(_SEARCH_ROUNDS):
        speeds = np.geomspace(lo, hi, _SEARCH_WIDTH)
        built = [make(float(v)) for v in speeds]
        stops = [min(end, p.time_to_reach(z_check)) for p, _, end in built]
        batch = _verify(s, [b[0] for b in built], [b[1] for b in built], stops, samples=False, settle=0.02)
        # The batch runs to the latest stop: each case is judged where its own command then is.
        duration = max(stop - b[1] for stop, b in zip(stops, built)) + 0.02
        safe = [_judge(s, batch, i, depth=b[0].at(b[1] + duration)[0])[0] for i, b in enumerate(built)]
        if all(safe):
            return float(speeds[-1]) if best is None or speeds[-1] > best else best
        first_bad = safe.index(False)
        if first_bad == 0:
            return best
        best = float(speeds[first_bad - 1])
        lo, hi = best, float(speeds[first_bad])
    return best


def _fastest_verified(
    make: Callable[[float], tuple[CommandProfile, float, float]], scenario: Scenario, lo: float, hi: float
) -> tuple[float, Motion] | None:
    """:func:`_search_fastest`, then the whole motion verified; should a peak beyond the
    searched window fail it, 10 % slower until it passes (at most a few times)."""
    v = _search_fastest(make, scenario, lo, hi)
    for _ in range(6):
        if v is None or v < lo:
            return None
        motion = _motion(scenario, *make(v))
        if motion.safe:
            return v, motion
        v *= 0.9
    return None


def _approach(s: Scenario, depth_to: float) -> CommandProfile:
    """Full-speed approach from the start height to ``depth_to``, stopping there."""
    return CommandProfile.move(-s.start_height, depth_to, s.robot.quill_full_speed, s.robot.quill_acceleration, name="approach")


def _window_start(profile: CommandProfile, depth: float, lead: float = 0.01) -> float:
    """When to start verifying: ``lead`` seconds before the command first reaches ``depth``, at
    the latest while it still cruises (so that the quill tracks its command exactly)."""
    t = profile.time_to_reach(depth)
    return max(0.0, (t if math.isfinite(t) else 0.0) - lead)


def baseline_profile(s: Scenario, v: float) -> tuple[CommandProfile, float, float]:
    """Constant speed ``v`` from the start height to the final depth (accelerating and braking at
    the robot's acceleration), with the phases marked where the command crosses the stand-off,
    the top face, and the end of the chamfer."""
    a = s.robot.quill_acceleration
    move = CommandProfile.cruise(-s.start_height, s.insertion_depth, v, a)
    marks = [move.time_to_reach(z) for z in (-s.standoff, 0.0, crossing_depth(s.peg, s.hole))]
    end = move.end_time
    marks = [min(m, end) for m in marks] + [end]
    marks = list(np.maximum.accumulate(marks))
    eps = 1e-9
    ends = tuple(m + eps * (i + 1) for i, m in enumerate(marks))
    profile = CommandProfile(move.knots, PHASES, ends)
    return profile, _window_start(profile, -s.standoff - 1e-3), end


def varying_profile(
    s: Scenario,
    t_cross: NDArray[np.float64],
    z_cross: NDArray[np.float64],
    v_touch: float,
    v_bore: float | None,
    lead: float = 0.0,
) -> tuple[CommandProfile, float, float]:
    """The spliced varying-speed motion: approach at full speed to the stand-off and stop; touch
    at ``v_touch`` down to the contact depth; follow the crossing profile ``(t, z)`` until the
    peg enters the bore, the quill commanded ``lead`` (m) deeper than the peg so that its servo
    presses with the designed axial force; then the bore at ``v_bore`` to the final depth
    (``None``: hold at the crossing's end instead, to check the crossing alone)."""
    a = s.robot.quill_acceleration
    z_touch = float(z_cross[0])
    approach = _approach(s, -s.standoff)
    touch = CommandProfile.cruise(-s.standoff, z_touch, v_touch, a, name="touch")
    tau = t_cross - t_cross[0]
    # The lead builds up over the first few milliseconds of contact, as the force does.
    ramp = np.minimum(tau / _LEAD_RAMP, 1.0)
    z_cmd = z_cross + lead * ramp
    crossing = CommandProfile.from_samples(tau, z_cmd, name="chamfer")
    z_end = float(z_cmd[-1])
    if v_bore is None:
        bore = CommandProfile.hold(z_end, name="bore")
        motion = approach.then(touch).then(crossing).then(bore)
        end = motion.end_time + _HOLD
    else:
        bore = CommandProfile.cruise(z_end, s.insertion_depth, max(v_bore, 1e-6), a, name="bore")
        motion = approach.then(touch).then(crossing).then(bore)
        end = motion.end_time
    profile = motion.then(CommandProfile.hold(motion.at(end)[0], name="settle"), after=end)
    return profile, approach.end_time, end


def segments_profile(
    s: Scenario, v_cross: float, v_bore: float, crossing_margin: float = 0.0
) -> tuple[CommandProfile, float, float]:
    """Constant-speed pieces as a V+ program sets them: the approach at 100 % to the stand-off
    and stop; ``v_cross`` from there through the chamfer to where the peg enters the bore (and
    ``crossing_margin`` (m) deeper: room for parts whose chamfer ends deeper; touch and
    crossing are one piece); ``v_bore`` to the final depth."""
    if not (math.isfinite(crossing_margin) and crossing_margin >= 0):
        raise ParameterError("crossing_margin", crossing_margin, ">= 0 (m)")
    a = s.robot.quill_acceleration
    z_cross = crossing_depth(s.peg, s.hole) + crossing_margin
    approach = _approach(s, -s.standoff)
    piece = CommandProfile.cruise(-s.standoff, z_cross, v_cross, a, name="chamfer")
    z_touch = float(chamfer_depth(s.peg, s.hole, s.misalignment))
    t_touch = piece.time_to_reach(z_touch)
    piece = CommandProfile(piece.knots, ("touch", "chamfer"), (t_touch,))
    bore = CommandProfile.cruise(z_cross, s.insertion_depth, v_bore, a, name="bore")
    motion = approach.then(piece).then(bore)
    end = motion.end_time
    profile = motion.then(CommandProfile.hold(s.insertion_depth, name="settle"), after=end)
    return profile, approach.end_time, end


# -- the planner -------------------------------------------------------------------------------


def _largest_crossing_scale(s: Scenario, floor_wrench: NDArray[np.float64], settle: float, hi: float) -> float:
    """The largest multiple, at most ``hi``, of the floor wrench whose step response brings the
    peg into the bore (:func:`crossing_profile`), by bisection on the responses alone; 1 if
    none above the floor does."""

    def crosses(scale: float) -> bool:
        batch = simulate_response_batch(
            s.robot, s.q0[None, :], (floor_wrench * scale)[None, :], duration=settle, dt=s.dt, wrench_frame="hand"
        )
        return math.isfinite(crossing_profile(s, batch[0])[2])

    if hi <= 1.0 or crosses(hi):
        return max(hi, 1.0)
    lo = 1.0
    for _ in range(_CROSSING_STEPS):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if crosses(mid) else (lo, mid)
    return lo


def plan_insertion(scenario: Scenario, *, baseline: bool = True) -> Plan:
    """Plan, verify and compare (DESIGN.md section 5).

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
    Outcomes are data: an infeasible scenario gives a plan whose ``feasibility`` says why; the
    plan's :attr:`~Plan.recommended` motion is the fastest that verified safe.
    """
    s = scenario
    feas = check_feasibility(s)
    if not feas.feasible:
        return Plan(s, feas)
    v_full = s.robot.quill_full_speed
    scale_max = s.force_limit / feas.floor_force if feas.floor_force > 0 else 1.0
    natural, zeta = s.robot.natural_modes(s.q0)
    settle = float(min(3.0, max(0.3, 8.0 / (2 * math.pi * natural[0] * max(zeta[0], 0.02)))))
    z_touch = float(chamfer_depth(s.peg, s.hole, s.misalignment))
    z_cross = crossing_depth(s.peg, s.hole)

    # Step responses to every candidate wrench, in one batched call.
    designs = [1.0 + d * max(scale_max - 1.0, 0.0) for d in _DESIGNS]
    top = _largest_crossing_scale(s, feas.floor_wrench, settle, max(designs))
    scales = np.unique([*designs, *(1.0 + f * (top - 1.0) for f in _CROSSING_DESIGNS)])
    wrenches = feas.floor_wrench[None, :] * scales[:, None]
    responses = simulate_response_batch(
        s.robot, np.tile(s.q0, (len(scales), 1)), wrenches, duration=settle, dt=s.dt, wrench_frame="hand"
    )
    candidates = []
    for i, scale in enumerate(scales):
        t, z, t_cross = crossing_profile(s, responses[i])
        if not math.isfinite(t_cross):
            continue
        t_c, z_c = t, z.copy()
        z_c[0] = z_touch
        lead = feas.floor_forces["axial"] * scale / s.robot.quill_stiffness
        candidates.append((t_cross, i, t_c, z_c, lead))

    # The crossing alone, for every candidate and a few touch speeds: keep the fastest safe one.
    chosen = None
    if candidates:
        touch_speeds = [v_full * f for f in (1.0, 0.5, 0.2, 0.1, 0.05, 0.025)]
        trials = [(c, v) for v in touch_speeds for c in candidates]
        built = [varying_profile(s, c[2], c[3], v, None, c[4]) for c, v in trials]
        batch = _verify(s, [b[0] for b in built], [b[1] for b in built], [b[2] for b in built], samples=False)
        k = s.force_limit_kind
        for j, ((t_cross, i, t_c, z_c, lead), v_touch) in enumerate(trials):
            crossed = float(batch.final_depth[j]) >= z_cross - _DEPTH_TOLERANCE
            peak = max(float(batch.peak(k, "touch")[j]), float(batch.peak(k, "chamfer")[j]))
            if batch.status[j] == 0 and crossed and peak <= s.force_limit:
                total = built[j][2]
                if chosen is None or total < chosen[0]:
                    chosen = (total, i, t_c, z_c, lead, v_touch)

    slowest = _SLOWEST * v_full
    varying = None
    response, wrench, crossing = None, None, None
    if chosen is not None:
        _, i, t_c, z_c, lead, v_touch = chosen
        response, wrench, crossing = responses[i], wrenches[i], (t_c, z_c)

        def make(v: float) -> tuple[CommandProfile, float, float]:
            return varying_profile(s, t_c, z_c, v_touch, v, lead)

        found = _fastest_verified(make, s, slowest, v_full)
        varying = None if found is None else found[1]
    elif candidates:
        i = min(candidates, key=lambda c: c[0])[1]
        response, wrench = responses[i], wrenches[i]

    # Constant-speed segments: the fastest safe crossing speed with a gentle bore (0.2 % of full
    # speed), then the fastest safe bore speed with that crossing speed.
    gentle = 2 * _SLOWEST * v_full
    v_cross = _search_fastest(lambda v: segments_profile(s, v, gentle), s, slowest, v_full)
    segments = None
    if v_cross is not None:
        seg = _fastest_verified(lambda v: segments_profile(s, v_cross, v), s, slowest, v_full)
        segments = None if seg is None else seg[1]

    base = None
    if baseline:
        found_base = _fastest_verified(lambda v: baseline_profile(s, v), s, slowest, v_full)
        base = None if found_base is None else found_base[1]
    return Plan(s, feas, response, wrench, crossing, varying, segments, base)
