"""The planner (:mod:`peginsert.planner`): verified plans stay under the limit, the baseline is
the tight fastest safe constant speed, infeasible scenarios say why with the amounts, the
crossing profile is the lower envelope of z* along the step response, and the correction lands
in the bore-entry region. Each scenario is planned once per module."""

from __future__ import annotations

import math
import re
from collections.abc import Callable

import numpy as np
import pytest

from peginsert.geometry import (
    Hole,
    Misalignment,
    Peg,
    bore_entry,
    chamfer_depth,
    crossing_depth,
)
from peginsert.insertion import simulate_insertion
from peginsert.planner import (
    PHASES,
    SETTINGS,
    Motion,
    Plan,
    baseline_profile,
    check_feasibility,
    crossing_profile,
    plan_insertion,
    required_correction,
    search,
    verify,
)
from peginsert.profile import CommandProfile
from peginsert.program import program_speed
from peginsert.scenario import Scenario

DEFAULT = Scenario.default()
VARIANTS = {
    "default": DEFAULT,
    "chamfered_hole": DEFAULT.replace(hole=Hole(0.02005, 0.0005, math.radians(45))),
    "sharp_peg_chamfered_hole": DEFAULT.replace(peg=Peg(0.020), hole=Hole(0.02005, 0.001, math.radians(45))),
    "axial_limit": DEFAULT.replace(force_limit_kind="axial", force_limit=80.0),
    "other_misalignment": DEFAULT.replace(misalignment=Misalignment(0.0003, 0.0001, -0.0017)),
    "high_limit": DEFAULT.replace(force_limit=200.0),
}
INFEASIBLE = {
    "not_captured": DEFAULT.replace(misalignment=Misalignment(-0.0012, -0.0001, 0.0017)),
    "floor_over_limit": DEFAULT.replace(force_limit=10.0),
    "high_friction": DEFAULT.replace(friction=1.2),
    "shallow_chamfer": DEFAULT.replace(peg=Peg(0.020, 0.001, math.radians(5))),
}


@pytest.fixture(scope="module")
def plans() -> dict[str, Plan]:
    """Every feasible variant, planned once (about 3 s in all)."""
    return {name: plan_insertion(s) for name, s in VARIANTS.items()}


@pytest.fixture(scope="module")
def infeasible() -> dict[str, Plan]:
    return {name: plan_insertion(s) for name, s in INFEASIBLE.items()}


def base_speed(m: Motion) -> float:
    """The constant speed of a baseline motion: its largest commanded speed."""
    return float(np.abs(m.profile.knots[:, 2]).max())


# -- verified plans ------------------------------------------------------------------------------


@pytest.mark.parametrize("limit", [130.0, 200.0, 400.0])
def test_a_higher_limit_never_loses_the_varying_plan_or_slows_it(plans: dict[str, Plan], limit: float) -> None:
    """Far above the floor force, every step wrench of the designs deflects the arm past the
    clearance window; the wrenches up to the largest that still crosses keep a varying plan."""
    plan = plan_insertion(DEFAULT.replace(force_limit=limit), baseline=False)
    assert plan.varying is not None, plan.verdict
    assert plan.recommended_form == "varying"
    # Within the bore-speed search's resolution (1e-6 s here).
    assert plan.varying.cycle_time_s <= plans["default"].varying.cycle_time_s + 1e-6  # type: ignore[union-attr]
    assert reverify(plan.scenario, plan.varying) <= limit


def reverify(s: Scenario, m: Motion) -> float:
    """Run the motion again, alone, through the public simulator: its peak of the limit's kind,
    after checking that it ran to the end and reached the final depth."""
    window = m.profile.window(m.window_start)
    run = simulate_insertion(
        s.robot,
        s.q0,
        s.row(),
        window,
        s.contact,
        duration=m.cycle_time_s - m.window_start + s.settle_time,
        dt=s.dt,
        sample_every=None,
        force_scale=s.force_limit,
    )
    assert run.ok
    assert abs(run.final_depth - s.insertion_depth) <= 5e-5
    return run.peak(s.force_limit_kind)


@pytest.mark.parametrize("name", sorted(VARIANTS))
def test_the_verified_plans_are_under_the_limit(plans: dict[str, Plan], name: str) -> None:
    p, s = plans[name], VARIANTS[name]
    assert p.ok and p.feasibility.feasible and p.verdict.startswith("SAFE")
    assert p.varying is not None and p.segments is not None and p.baseline is not None
    for m in (p.varying, p.segments, p.baseline):
        assert m.safe
        assert m.peak_force_n <= s.force_limit
        assert m.verification.ok
        # The same number again from an independent run of the same command, at the step it
        # was verified at (finer than the scenario's where its peak came near the limit).
        assert m.verified_dt <= s.dt and reverify(s.replace(dt=m.verified_dt), m) == m.peak_force_n
        assert max(v for v in m.peak_by_phase_n.values() if not math.isnan(v)) == m.peak_force_n
    # The varying plan is the point: faster than the safe constant speed.
    assert p.varying.cycle_time_s < p.baseline.cycle_time_s and p.speedup > 1.0
    assert p.speedup == p.baseline.cycle_time_s / p.varying.cycle_time_s
    # It ends where it should, and its phases are in order.
    assert [g.phase for g in p.varying.segments] == list(PHASES)
    assert p.varying.profile.at(p.varying.cycle_time_s)[0] == pytest.approx(s.insertion_depth, abs=1e-12)


@pytest.mark.parametrize("name", sorted(VARIANTS))
def test_ten_percent_above_the_baseline_speed_is_over_the_limit(plans: dict[str, Plan], name: str) -> None:
    """The baseline is tight: the same constant-speed motion 10 % faster, verified the same way,
    exceeds the force limit."""
    p, s = plans[name], VARIANTS[name]
    assert p.baseline is not None
    v = base_speed(p.baseline)
    for factor, safe in ((1.0, True), (1.1, False)):
        profile, start, end = baseline_profile(s, factor * v)
        batch = verify.verify_batch(s, [profile], [start], [end], samples=False)
        ok, peak, _ = verify.judge(s, batch, 0)
        assert ok is safe, (factor, peak)
    assert peak > s.force_limit, "fails for the force, not for the depth"


def spy_search(
    monkeypatch: pytest.MonkeyPatch,
    make: Callable[[float], tuple[CommandProfile, float, float]],
    s: Scenario,
    lo: float,
    hi: float,
) -> tuple[float | None, list[tuple[float, bool]]]:
    """Run :func:`search.search_fastest` with the real verifier, recording each speed tried
    and whether it was judged safe."""
    tried: list[float] = []
    judged: list[tuple[float, bool]] = []
    real_judge = search.judge

    def recording_make(v: float) -> tuple[CommandProfile, float, float]:
        tried.append(v)
        return make(v)

    def recording_judge(s: Scenario, batch: object, i: int, depth: float | None = None) -> tuple[bool, float, float]:
        result = real_judge(s, batch, i, depth)  # type: ignore[arg-type]
        judged.append((tried[len(tried) - len(batch) + i], result[0]))  # type: ignore[arg-type]
        return result

    monkeypatch.setattr(search, "judge", recording_judge)
    found = search.search_fastest(recording_make, s, lo, hi)
    return found, judged


def test_every_speed_the_baseline_search_tried_below_its_result_verified_safe(
    plans: dict[str, Plan], monkeypatch: pytest.MonkeyPatch
) -> None:
    """The peak is not monotonic in speed near the limit (the bore-entry impact varies), so the
    search guarantees less than a bisection would: every speed it tried below the one it returns
    was judged safe. And the whole motion at each of those speeds down to a quarter of the
    baseline's verifies safe too."""
    s = DEFAULT
    p = plans["default"]
    assert p.baseline is not None
    full = s.robot.quill_full_speed
    found, judged = spy_search(monkeypatch, lambda v: baseline_profile(s, v), s, SETTINGS.slowest_fraction * full, full)
    monkeypatch.undo()
    assert found is not None and len(judged) >= SETTINGS.search_width
    assert (found, True) in judged
    below = sorted(v for v, _ in judged if v <= found)
    assert all(safe for v, safe in judged if v <= found)
    # Something just above it failed: the search stopped for a reason.
    assert any(not safe and found < v <= 1.05 * found for v, safe in judged)
    # The baseline is the result, or 10 % steps below it if the whole motion failed.
    v_base = base_speed(p.baseline)
    assert any(v_base == program_speed(found * 0.9**k, full) for k in range(6))  # as the program writes it
    # The whole motion at every tried speed in [v_base / 4, v_base].
    speeds = [v for v in below if v_base / 4 <= v <= v_base]
    assert len(speeds) >= 3
    built = [baseline_profile(s, v) for v in speeds]
    batch = verify.verify_batch(s, [b[0] for b in built], [b[1] for b in built], [b[2] for b in built], samples=False)
    for i, v in enumerate(speeds):
        ok, peak, _ = verify.judge(s, batch, i)
        assert ok, (v, peak)


def fake_search(
    monkeypatch: pytest.MonkeyPatch, safe: Callable[[float], bool], lo: float = 1e-3, hi: float = 1.0
) -> tuple[float | None, list[float]]:
    """:func:`search.search_fastest` on a synthetic judge: each candidate is a hold at depth
    v (so that the judge can read its speed back) and safe(v) decides it."""
    tried: list[float] = []

    def make(v: float) -> tuple[CommandProfile, float, float]:
        return CommandProfile.hold(v), 0.0, 1.0

    def verify(s: Scenario, profiles: list[CommandProfile], *args: object, **kwargs: object) -> list[CommandProfile]:
        return profiles

    def judge(
        s: Scenario, batch: list[CommandProfile], i: int, depth: float | None = None
    ) -> tuple[bool, float, float]:
        v = float(batch[i].knots[0, 1])
        tried.append(v)
        return safe(v), 0.0, 0.0

    monkeypatch.setattr(search, "verify_batch", verify)
    monkeypatch.setattr(search, "judge", judge)
    return search.search_fastest(make, DEFAULT, lo, hi), tried


def test_search_on_a_monotone_judge_converges_to_the_threshold(monkeypatch: pytest.MonkeyPatch) -> None:
    for threshold in (0.0123, 0.5, 0.99):

        def below(v: float, th: float = threshold) -> bool:
            return v <= th

        found, tried = fake_search(monkeypatch, below)
        assert found is not None
        # Three rounds of 16 on a geometric grid over a factor 1000: within 0.3 %.
        assert threshold / 1.003 <= found <= threshold
        assert len(tried) == SETTINGS.search_width * SETTINGS.search_rounds
    assert fake_search(monkeypatch, lambda v: True)[0] == pytest.approx(1.0)
    assert fake_search(monkeypatch, lambda v: False)[0] is None
    assert fake_search(monkeypatch, lambda v: v < 1e-3 * 1.0001)[0] == pytest.approx(1e-3)


def test_search_on_a_non_monotone_judge_returns_a_speed_with_every_slower_tried_speed_safe(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """Unsafe in a window (0.05, 0.07) below a threshold 0.3: the result is below the window, and
    every tried speed at or below it was safe."""

    def safe(v: float) -> bool:
        return v <= 0.3 and not 0.05 < v < 0.07

    found, tried = fake_search(monkeypatch, safe)
    assert found is not None and safe(found)
    assert all(safe(v) for v in tried if v <= found)
    assert found <= 0.05


# -- infeasible scenarios ----------------------------------------------------------------------


def mm(x: float) -> str:
    return f"{x * 1e3:.3f} mm"


@pytest.mark.parametrize("name", sorted(INFEASIBLE))
def test_infeasible_scenarios_say_why_with_the_amounts(infeasible: dict[str, Plan], name: str) -> None:
    p, s = infeasible[name], INFEASIBLE[name]
    f = p.feasibility
    assert not p.ok and not f.feasible
    assert p.varying is None and p.segments is None and p.baseline is None and p.response is None
    assert f.reason is not None and p.verdict == f"INFEASIBLE: {f.reason}"
    assert check_feasibility(s).reason == f.reason
    if name == "not_captured":
        assert not f.capture.captured and f.capture.margin < 0
        assert f.reason.startswith("not captured")
        assert mm(-float(f.capture.margin)) in f.reason and mm(float(f.capture.L_exact)) in f.reason
    elif name == "floor_over_limit":
        assert f.capture.captured and f.floor_force_n > s.force_limit
        assert "floor resultant force" in f.reason
        assert f"{f.floor_force_n:.1f} N" in f.reason and "limit 10 N" in f.reason
        assert f"by {f.floor_force_n - s.force_limit:.1f} N" in f.reason
    else:
        alpha = f.chamfer_angle
        assert math.tan(alpha) <= s.friction
        assert f"tan({math.degrees(alpha):.1f} deg) = {math.tan(alpha):.3f}" in f.reason
        assert f"friction {s.friction:g}" in f.reason
        assert f.floor_forces_n == {} and f.floor_force_n == math.inf


def test_the_floor_force_is_the_chamfer_force_of_the_correcting_wrench() -> None:
    """docs/method.md, "Planning" in numbers for the default: the floor forces follow from the floor wrench by
    N = F_lat / (sin a - mu cos a) per axis and F_z = N (cos a + mu sin a)."""
    s = DEFAULT
    f = check_feasibility(s)
    a, mu = f.chamfer_angle, s.friction
    c, sn = math.cos(float(s.misalignment.dyaw)), math.sin(float(s.misalignment.dyaw))
    wx, wy, tz = f.floor_wrench
    fx, fy = c * wx - sn * wy, sn * wx + c * wy  # hand frame at q0 -> hole frame
    denom = math.sin(a) - mu * math.cos(a)
    n = (abs(fx) + abs(fy) + abs(tz) / (0.5 * s.peg.width)) / denom
    assert f.floor_forces_n["axial"] == pytest.approx(n * (math.cos(a) + mu * math.sin(a)), rel=1e-12)
    assert f.floor_force_n == f.floor_forces_n["resultant"] < s.force_limit
    np.testing.assert_allclose(
        f.floor_wrench,
        s.robot.stiffness_hand(s.q0)
        @ np.array(
            [c * f.correction[0] + sn * f.correction[1], -sn * f.correction[0] + c * f.correction[1], f.correction[2]]
        ),
        rtol=1e-12,
    )


def test_a_scenario_infeasible_for_its_floor_has_no_safe_slow_motion() -> None:
    # Both the quasi-static estimate and the creeping constant speed exceed 40 N.
    s = DEFAULT.replace(force_limit=40.0)
    f = check_feasibility(s)
    assert not f.feasible and "floor" in (f.reason or "") and f.creep_peak_force_n > s.force_limit
    built = [baseline_profile(s, v) for v in (0.0005, 0.001)]
    batch = verify.verify_batch(s, [b[0] for b in built], [b[1] for b in built], [b[2] for b in built], samples=False)
    verdicts = [verify.judge(s, batch, i) for i in range(len(built))]
    assert not any(ok for ok, _, _ in verdicts), verdicts


@pytest.mark.slow
def test_a_pessimistic_floor_estimate_is_overruled_by_the_verified_creep() -> None:
    # The estimate adds both sides' chamfer forces as if they acted at once (68.6 N), but slow
    # motions peak near 57 N: with a 64 N limit the scenario is feasible and gets a safe motion.
    s = DEFAULT.replace(force_limit=64.0)
    f = check_feasibility(s)
    assert f.floor_force_n > s.force_limit >= f.creep_peak_force_n
    assert f.feasible and f.reason is None
    p = plan_insertion(s)
    assert p.ok and p.recommended is not None and p.recommended.peak_force_n <= s.force_limit


@pytest.mark.slow
def test_a_scenario_with_a_safe_constant_speed_gets_a_safe_plan() -> None:
    # No step-response crossing verifies here, yet constant speeds do: the plan must find them.
    s = DEFAULT.replace(misalignment=Misalignment(0.0002, -0.0004, 0.0))
    assert check_feasibility(s).feasible
    built = [baseline_profile(s, v) for v in (0.0005, 0.001, 0.002, 0.004)]
    batch = verify.verify_batch(s, [b[0] for b in built], [b[1] for b in built], [b[2] for b in built], samples=False)
    assert any(verify.judge(s, batch, i)[0] for i in range(len(built))), "some constant speed is safe"
    p = plan_insertion(s)
    assert p.ok and p.recommended is not None and p.recommended.safe, p.verdict


# -- the crossing profile and the correction ---------------------------------------------------


def deflected(s: Scenario, deflection: np.ndarray) -> Misalignment:
    """The misalignment moved by a hand-frame deflection (turned into the hole frame by +dyaw)."""
    mis = s.misalignment
    c, sn = math.cos(float(mis.dyaw)), math.sin(float(mis.dyaw))
    dx = c * deflection[:, 0] - sn * deflection[:, 1]
    dy = sn * deflection[:, 0] + c * deflection[:, 1]
    return Misalignment(float(mis.dx) + dx, float(mis.dy) + dy, float(mis.dyaw) + deflection[:, 2])


@pytest.mark.parametrize("name", sorted(VARIANTS))
def test_the_crossing_profile_is_the_lower_envelope_of_the_chamfer_depth(plans: dict[str, Plan], name: str) -> None:
    p, s = plans[name], VARIANTS[name]
    assert p.response is not None and p.crossing is not None
    t, z, t_cross = crossing_profile(s, p.response)
    z_touch = float(chamfer_depth(s.peg, s.hole, s.misalignment))
    z_end = crossing_depth(s.peg, s.hole)
    assert math.isfinite(t_cross) and t[-1] == t_cross and t[0] == 0.0
    assert np.all(np.diff(z) >= 0), "non-decreasing"
    assert z[0] == pytest.approx(z_touch, abs=1e-12), "starts at z* of the misalignment"
    assert z[-1] == pytest.approx(z_end, abs=1e-12), "ends at the crossing depth"
    z_star = np.asarray(chamfer_depth(s.peg, s.hole, deflected(s, p.response.deflection[: len(t)])))
    assert not np.isnan(z_star).any(), "the deflected peg stays captured"
    assert np.all(z <= z_star + 1e-12), "never deeper than the deflected pose allows"
    # The largest such profile: each value is reached by z* at that time or later.
    later_min = np.minimum.accumulate(z_star[::-1])[::-1]
    assert np.all(z >= np.minimum(later_min, z_end) - 1e-12)
    # The deflected peg first fits the bore at t_cross, not before.
    assert np.asarray(bore_entry(s.peg, s.hole, deflected(s, p.response.deflection[len(t) - 1 : len(t)]))).all()
    assert not np.asarray(bore_entry(s.peg, s.hole, deflected(s, p.response.deflection[: len(t) - 1]))).any()
    # The plan follows it from the touch-down depth.
    t_c, z_c = p.crossing
    np.testing.assert_array_equal(t_c, t)
    assert z_c[0] == z_touch
    np.testing.assert_array_equal(z_c[1:], z[1:])


MISALIGNMENTS = [
    Misalignment(-0.0003, -0.0001, 0.0017),
    Misalignment(0.0006, 0.0, 0.0),
    Misalignment(0.0, -0.0005, -0.004),
    Misalignment(0.0002, 0.0002, 0.008),
    Misalignment(-0.00002, 0.0, 0.006),  # inside in offset, out in yaw
]


@pytest.mark.parametrize("mis", MISALIGNMENTS, ids=range(len(MISALIGNMENTS)))
@pytest.mark.parametrize("name", ["default", "chamfered_hole", "axial_limit"])
def test_the_correction_lands_in_the_bore_entry_region(name: str, mis: Misalignment) -> None:
    s = VARIANTS[name].replace(misalignment=mis)
    assert not bore_entry(s.peg, s.hole, mis)
    c = required_correction(s)
    moved = Misalignment(float(mis.dx) + c[0], float(mis.dy) + c[1], float(mis.dyaw) + c[2])
    assert bore_entry(s.peg, s.hole, moved)
    # The least force: no smaller than the part of the offset beyond the clearance.
    clearance = (s.hole.width - s.peg.width) / 2
    assert max(abs(float(mis.dx) + c[0]), abs(float(mis.dy) + c[1])) <= clearance
    assert np.abs(c[:2]).max() >= max(abs(float(mis.dx)), abs(float(mis.dy))) - clearance - 1e-12


@pytest.mark.parametrize(
    "mis", [Misalignment(0.0, 0.0, 0.0), Misalignment(1.5e-5, -2e-5, 0.0), Misalignment(-5e-6, 5e-6, 0.002)]
)
def test_no_correction_when_the_peg_already_fits(mis: Misalignment) -> None:
    s = DEFAULT.replace(misalignment=mis)
    assert bore_entry(s.peg, s.hole, mis)
    np.testing.assert_array_equal(required_correction(s), np.zeros(3))
    f = check_feasibility(s)
    assert f.feasible and f.floor_force_n == 0.0
    np.testing.assert_array_equal(f.floor_wrench, np.zeros(3))


def test_reasons_quote_numbers_that_match_the_feasibility(infeasible: dict[str, Plan]) -> None:
    """The amounts in the words are the amounts in the data (not stale or swapped)."""
    f = infeasible["floor_over_limit"].feasibility
    assert f.reason is not None
    numbers = [float(x) for x in re.findall(r"\d+\.\d+|\d+", f.reason)]
    assert round(f.floor_force_n, 1) in numbers and 10.0 in numbers
