"""Whether any motion can insert the peg under the limit (docs/method.md, "Planning", step 1):
capture, the friction condition and the quasi-static floor force, with a creeping constant speed
verified when the floor estimate exceeds the limit."""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from peginsert.errors import SingularPoseError
from peginsert.geometry import capture
from peginsert.planner.guard import guard_speed_limit, guard_stop
from peginsert.planner.motions import baseline_profile
from peginsert.planner.results import Feasibility
from peginsert.planner.settings import SETTINGS
from peginsert.planner.verify import judge, verify_batch
from peginsert.scenario import Scenario
from peginsert.status import Status

__all__ = [
    "chamfer_forces",
    "check_feasibility",
    "guiding_chamfer_angle",
    "hand_to_hole",
    "hole_to_hand",
    "required_correction",
]


def required_correction(scenario: Scenario, k_hand: NDArray[np.float64] | None = None) -> NDArray[np.float64]:
    """The deflection ``(dx, dy, dyaw)`` (hole frame, m, m, rad) that brings the peg from its
    misalignment into the bore-entry region ``p k(psi) + 2 max(|x|, |y|) <= W`` (docs/method.md, "Geometry of the chamfer
    crossing") at the least quasi-static contact force of the scenario's limit kind: a grid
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
    d = np.stack(
        [np.broadcast_to(x_t - dx, shape), np.broadcast_to(y_t - dy, shape), np.broadcast_to(psi_t - psi, shape)],
        axis=-1,
    )
    cost = _floor_cost(s, k_hand, d.reshape(-1, 3))
    best = d.reshape(-1, 3)[int(np.argmin(cost))]
    # The misalignment itself may already be inside the region.
    if p * (math.cos(psi) + math.sin(abs(psi))) + 2 * max(abs(dx), abs(dy)) <= w:
        return np.zeros(3)
    return np.asarray(best, dtype=np.float64)


def hole_to_hand(dyaw: float, v: NDArray[np.float64]) -> NDArray[np.float64]:
    """Hole-frame (x, y, yaw) vectors, shape (..., 3), into the hand frame at q0: turn by -dyaw."""
    c, sn = math.cos(dyaw), math.sin(dyaw)
    return np.stack([c * v[..., 0] + sn * v[..., 1], -sn * v[..., 0] + c * v[..., 1], v[..., 2]], axis=-1)


def hand_to_hole(dyaw: float, v: NDArray[np.float64]) -> NDArray[np.float64]:
    """Hand-frame vectors at q0 into the hole frame: turn by +dyaw."""
    return hole_to_hand(-dyaw, v)


def _floor_cost(s: Scenario, k_hand: NDArray[np.float64], corrections: NDArray[np.float64]) -> NDArray[np.float64]:
    """The limit-kind chamfer force of the static wrench that holds each correction (M, 3)."""
    dyaw = float(s.misalignment.dyaw)
    wrench = hole_to_hand(dyaw, corrections) @ k_hand.T
    w_hole = hand_to_hole(dyaw, wrench)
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


def _chamfer_forces_array(
    w: NDArray[np.float64], alpha: float, mu: float, lever: float
) -> dict[str, NDArray[np.float64]]:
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
    (docs/method.md, "Planning"): whether any motion, however slow, stays under the limit."""
    s = scenario
    cap = capture(s.peg, s.hole, s.misalignment)
    alpha = guiding_chamfer_angle(s)
    dyaw = float(s.misalignment.dyaw)
    try:
        k_hand = s.robot.stiffness_hand(s.q0)
    except SingularPoseError as e:
        raise SingularPoseError("insertion_pose[1] (theta2)", e.value, e.allowed) from None
    correction = required_correction(s, k_hand)
    wrench = k_hand @ hole_to_hand(dyaw, correction)
    w_hole = hand_to_hole(dyaw, wrench)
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
    if reason is None and s.sensor is not None:
        reason = _guard_reason(s)
    creep = math.nan
    if reason is None and floor > s.force_limit:
        # The estimate says no; the closed loop decides: a creeping constant speed.
        creep_safe, creep, status = creep_check(s)
        if status not in (Status.OK, Status.OVER_LIMIT):
            reason = (
                f"the quasi-static floor {s.force_limit_kind} force {floor:.1f} N exceeds the limit {s.force_limit:g} N, "
                f"and the creeping constant speed that would decide it did not run: {not_run(status, s)}"
            )
        elif not creep_safe:
            reason = (
                f"the quasi-static floor {s.force_limit_kind} force {floor:.1f} N exceeds the limit {s.force_limit:g} N "
                f"by {floor - s.force_limit:.1f} N, and a creeping constant speed ({100 * SETTINGS.slowest_fraction:g} % of full "
                f"speed) verifies at {creep:.1f} N: no motion, however slow, stays under it"
            )
    return Feasibility(reason is None, reason, cap, alpha, correction, wrench, forces, floor, creep)


def _guard_reason(s: Scenario) -> str | None:
    """Why no guarded descent can stop under the limit after a touch, or None."""
    sensor = s.sensor
    assert sensor is not None
    fits = guard_speed_limit(s, s.force_limit)
    if fits <= 0:
        return (
            f"the sensor's threshold {sensor.threshold_n:g} N is not under the force limit {s.force_limit:g} N: "
            "no touch can be detected before the limit is reached"
        )
    if s.guard_speed is not None and s.guard_speed > fits:
        stop = guard_stop(s, s.guard_speed)
        return (
            f"the guard speed {1e3 * s.guard_speed:.3g} mm/s meets the part with an impact of {stop.impact:.1f} N and "
            f"runs on {1e6 * stop.reach:.3g} um after the force crosses the threshold: its stop presses up to "
            f"{stop.force:.1f} N (limit {s.force_limit:g} N); the largest guard speed that fits is {1e3 * fits:.3g} mm/s"
        )
    return None


def not_run(status: Status, s: Scenario) -> str:
    """Why a verifying simulation did not run to the end, and what to change."""
    if status == Status.DT_TOO_COARSE:
        return (
            f"the step does not resolve this scenario's fastest mode even at [simulation] dt = {s.dt:g} s / "
            f"{2**SETTINGS.step_halvings}; lower dt, or check the servo gains and the contact stiffness"
        )
    if status == Status.TOLERANCE_UNMET:
        return "the error-controlled step could not meet its tolerances; loosen [simulation] rtol/atol/force_tol"
    return f"the simulation stopped ({status.name.lower()}); check the robot's servo gains and the scenario"


def creep_check(s: Scenario) -> tuple[bool, float, Status]:
    """Verify the slowest constant speed the searches consider, through the chamfer and into the
    bore: (safe, peak force of the limit's kind, NaN if it did not run; the run's status)."""
    profile, start, end = baseline_profile(s, SETTINGS.slowest_fraction * s.robot.quill_full_speed)
    z_check = min(s.crossing_end + SETTINGS.search_depth_into_bore, s.insertion_depth)
    stop = min(end, profile.time_to_reach(z_check))
    batch = verify_batch(s, [profile], [start], [stop], samples=False, settle=0.02)
    safe, peak, _ = judge(s, batch, 0, depth=profile.at(stop + 0.02)[0])
    return safe, peak, Status(int(batch.status[0]))
