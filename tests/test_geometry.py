"""Tests of peginsert.geometry: capture, the depth on the chamfer, bore entry and the corrected
eqs 5-7, checked against brute-force geometry that shares no code with the module."""

from __future__ import annotations

import math
from typing import Any, Literal

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from peginsert import ParameterError, ShapeError, _core
from peginsert.geometry import (
    Capture,
    Hole,
    Misalignment,
    Peg,
    bore_entry,
    capture,
    chamfer_depth,
    clearance,
    crossing_depth,
    depth_increment,
    dominant_offset,
    reduce_yaw,
    yaw_depth,
    yaw_depth_increment,
    yaw_factor,
)

FAST = settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
MM = 1e-3

# --------------------------------------------------------------------------------------------
# Independent brute-force geometry (explicit corners and profiles, no k, no d_inf)
# --------------------------------------------------------------------------------------------

_UNIT_CORNERS = np.array([[1.0, 1.0], [1.0, -1.0], [-1.0, -1.0], [-1.0, 1.0]])


def _corners(half: Any, dx: float, dy: float, psi: float) -> tuple[np.ndarray, np.ndarray]:
    """x, y of the corners of a square of half-width ``half`` (array, one row per level),
    rotated by psi about its centre and centred at (dx, dy): shape (levels, 4)."""
    c, s = math.cos(psi), math.sin(psi)
    rx = c * _UNIT_CORNERS[:, 0] - s * _UNIT_CORNERS[:, 1]
    ry = s * _UNIT_CORNERS[:, 0] + c * _UNIT_CORNERS[:, 1]
    h = np.atleast_1d(np.asarray(half, dtype=float))[:, None]
    return dx + h * rx, dy + h * ry


def _square_in_square(half_in: Any, dx: float, dy: float, psi: float, half_out: Any) -> np.ndarray:
    """Per level: is the rotated, offset square inside the axis-aligned square of half-width
    ``half_out``? Corner containment is exact for convex shapes."""
    x, y = _corners(half_in, dx, dy, psi)
    ho = np.atleast_1d(np.asarray(half_out, dtype=float))[:, None]
    return np.asarray(np.all((np.abs(x) <= ho) & (np.abs(y) <= ho), axis=1), dtype=bool)


def _peg_half(p: float, cw: float, angle: float, u: np.ndarray) -> np.ndarray:
    if cw == 0:
        return np.full_like(u, p / 2)
    return np.minimum(p / 2, (p / 2 - cw) + u / math.tan(angle))


def _hole_half(w: float, cw: float, angle: float, zeta: np.ndarray) -> np.ndarray:
    if cw == 0:
        return np.full_like(zeta, w / 2)
    return np.maximum(w / 2, (w / 2 + cw) - zeta / math.tan(angle))


def _fits_at_depth(peg: Peg, hole: Hole, dx: float, dy: float, psi: float, z: float, n: int) -> bool:
    """Brute force: with its tip at depth z, is the peg clear of the hole at n levels in [0, z]?"""
    zeta = np.linspace(0.0, z, n) if z > 0 else np.zeros(1)
    ph = _peg_half(peg.width, peg.chamfer_width, peg.chamfer_angle, z - zeta)
    hh = _hole_half(hole.width, hole.chamfer_width, hole.chamfer_angle, zeta)
    return bool(np.all(_square_in_square(ph, dx, dy, psi, hh)))


def _brute_depth(peg: Peg, hole: Hole, dx: float, dy: float, psi: float, z_end: float, n: int) -> float:
    """Largest z in [0, z_end] at which the peg fits (bisection on the sampled test); NaN if it
    does not fit at z = 0."""
    if not _fits_at_depth(peg, hole, dx, dy, psi, 0.0, n):
        return math.nan
    if _fits_at_depth(peg, hole, dx, dy, psi, z_end, n):
        return z_end
    lo, hi = 0.0, z_end
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        if _fits_at_depth(peg, hole, dx, dy, psi, mid, n):
            lo = mid
        else:
            hi = mid
    return lo


# --------------------------------------------------------------------------------------------
# Strategies
# --------------------------------------------------------------------------------------------

angles = st.floats(math.radians(20), math.radians(70))


@st.composite
def parts(draw: st.DrawFn, arrangement: str) -> tuple[Peg, Hole]:
    p = draw(st.floats(2 * MM, 40 * MM))
    c = p * draw(st.floats(0.001, 0.03))
    peg_cw = p / 2 * draw(st.floats(0.05, 0.6)) if arrangement in ("peg", "both") else 0.0
    hole_cw = p * draw(st.floats(0.02, 0.25)) if arrangement in ("hole", "both") else 0.0
    return Peg(p, peg_cw, draw(angles)), Hole(p + 2 * c, hole_cw, draw(angles))


@st.composite
def cases(draw: st.DrawFn, arrangement: str) -> tuple[Peg, Hole, float, float, float]:
    peg, hole = draw(parts(arrangement))
    # offsets up to a bit beyond capture, yaw mostly small but sometimes any angle at all
    span = 0.6 * (hole.mouth_width - peg.tip_width) + 0.02 * peg.width
    dx = draw(st.floats(-span, span))
    dy = draw(st.floats(-span, span))
    psi = draw(st.one_of(st.floats(-0.4, 0.4), st.floats(-7.0, 7.0)))
    return peg, hole, dx, dy, psi


# --------------------------------------------------------------------------------------------
# Capture
# --------------------------------------------------------------------------------------------


def _entry(peg: Peg, hole: Hole) -> tuple[float, float]:
    lead = peg.width - 2 * peg.chamfer_width
    entry = hole.width + 2 * hole.chamfer_width
    return lead, entry


@FAST
@given(st.sampled_from(["peg", "hole", "both", "none"]).flatmap(cases))
def test_capture_matches_corner_containment(case: tuple[Peg, Hole, float, float, float]) -> None:
    peg, hole, dx, dy, psi = case
    lead, entry = _entry(peg, hole)
    x, y = _corners(lead / 2, dx, dy, psi)
    slack = entry / 2 - max(np.abs(x).max(), np.abs(y).max())  # > 0: strictly inside
    result = capture(peg, hole, Misalignment(dx, dy, psi))
    assert isinstance(result, Capture)
    assert isinstance(result.captured, bool)
    if abs(slack) > 1e-12 * entry:
        assert result.captured == (slack > 0)
    # the margin is the slack as a width: slack = k*margin/2
    k = abs(math.cos(psi)) + abs(math.sin(psi))  # |cos|+|sin| equals k(psi) for any psi
    assert result.margin == pytest.approx(2 * slack / k, rel=1e-9, abs=1e-12 * entry)
    assert result.captured == (result.margin >= 0)


def test_capture_matches_containment_on_many_random_cases() -> None:
    rng = np.random.default_rng(7)
    n = 100_000
    peg, hole = Peg(10 * MM, 0.8 * MM, math.radians(30)), Hole(10.05 * MM, 0.6 * MM, math.radians(50))
    lead, entry = _entry(peg, hole)
    dx, dy = rng.uniform(-1.2 * MM, 1.2 * MM, (2, n))
    psi = np.where(rng.random(n) < 0.8, rng.uniform(-0.2, 0.2, n), rng.uniform(-math.pi, math.pi, n))
    c, s = np.cos(psi), np.sin(psi)
    # corners (+-lead/2, +-lead/2) rotated by psi, explicitly
    xs = dx[:, None] + lead / 2 * (c[:, None] * _UNIT_CORNERS[:, 0] - s[:, None] * _UNIT_CORNERS[:, 1])
    ys = dy[:, None] + lead / 2 * (s[:, None] * _UNIT_CORNERS[:, 0] + c[:, None] * _UNIT_CORNERS[:, 1])
    slack = entry / 2 - np.maximum(np.abs(xs).max(axis=1), np.abs(ys).max(axis=1))
    result = capture(peg, hole, Misalignment(dx, dy, psi))
    assert isinstance(result.captured, np.ndarray) and result.captured.shape == (n,)
    clear = np.abs(slack) > 1e-12 * entry
    assert 0.2 < result.captured.mean() < 0.8  # both outcomes well represented
    np.testing.assert_array_equal(result.captured[clear], slack[clear] > 0)


@FAST
@given(st.sampled_from(["peg", "hole", "both"]).flatmap(cases))
def test_capture_matches_dense_boundary_sampling(case: tuple[Peg, Hole, float, float, float]) -> None:
    """Sample the leading face's outline away from its corners; with N points per edge the
    sampled test can only be wrong within lead/N of the boundary."""
    peg, hole, dx, dy, psi = case
    lead, entry = _entry(peg, hole)
    n = 400
    t = (np.arange(n) + 0.5) / n * 2 - 1  # in (-1, 1), corners excluded
    one = np.ones(n)
    local = np.concatenate(
        [np.stack([t, one], 1), np.stack([t, -one], 1), np.stack([one, t], 1), np.stack([-one, t], 1)]
    ) * (lead / 2)
    c, s = math.cos(psi), math.sin(psi)
    x = dx + c * local[:, 0] - s * local[:, 1]
    y = dy + s * local[:, 0] + c * local[:, 1]
    sampled_inside = bool(np.all((np.abs(x) <= entry / 2) & (np.abs(y) <= entry / 2)))
    result = capture(peg, hole, Misalignment(dx, dy, psi))
    k = abs(math.cos(psi)) + abs(math.sin(psi))
    if k * abs(float(result.margin)) / 2 > lead / n:
        assert result.captured == sampled_inside


def test_capture_reports_exact_and_corrected_paper_widths() -> None:
    peg, hole = Peg(10 * MM, 0.5 * MM), Hole(10.02 * MM, 0.5 * MM)
    entry = hole.mouth_width
    at_zero_yaw = capture(peg, hole, Misalignment(0.3 * MM, -0.1 * MM, 0.0))
    assert at_zero_yaw.L_exact == pytest.approx(entry - 0.6 * MM, rel=1e-12)
    assert at_zero_yaw.L_paper == pytest.approx(at_zero_yaw.L_exact, rel=1e-12)
    psi = 0.05
    k = math.cos(psi) + math.sin(psi)
    yawed = capture(peg, hole, Misalignment(0.3 * MM, -0.1 * MM, psi))
    assert yawed.L_exact == pytest.approx((entry - 0.6 * MM) / k, rel=1e-12)
    assert yawed.L_paper == pytest.approx(entry / k - 0.6 * MM, rel=1e-12)
    assert yawed.L_paper != pytest.approx(yawed.L_exact, rel=1e-9)  # they differ beyond first order
    assert yawed.margin == pytest.approx(yawed.L_exact - peg.tip_width, rel=1e-9)


def test_capture_is_non_strict_at_the_boundary() -> None:
    # a 4 mm face offset by 0.5 mm in a 5 mm opening: the corner is exactly on the edge
    peg, hole = Peg(8 * MM, 2 * MM), Hole(8.5 * MM, 0.0)
    lead = peg.tip_width
    dx = (hole.width - lead) / 2
    assert lead + 2 * dx == hole.width
    mis = Misalignment(dx, 0.0, 0.0)
    assert capture(peg, hole, mis).captured is True
    assert capture(peg, hole, mis).margin == 0.0
    assert chamfer_depth(peg, hole, mis) == 0.0
    assert capture(peg, hole, Misalignment(dx * (1 + 1e-12), 0.0, 0.0)).captured is False
    # bore entry is non-strict too: the body exactly filling the bore enters it
    body = Peg(8 * MM, 1 * MM)
    c = (hole.width - body.width) / 2
    assert body.width + 2 * c == hole.width
    assert bore_entry(body, hole, Misalignment(0.0, -c, 0.0)) is True
    assert chamfer_depth(body, hole, Misalignment(0.0, -c, 0.0)) == body.chamfer_height
    assert bore_entry(body, hole, Misalignment(0.0, -c * (1 + 1e-12), 0.0)) is False


# --------------------------------------------------------------------------------------------
# Depth on the chamfer
# --------------------------------------------------------------------------------------------


def _check_depth_against_brute_force(case: tuple[Peg, Hole, float, float, float]) -> None:
    peg, hole, dx, dy, psi = case
    n = 3001
    z_end = peg.chamfer_height + hole.chamfer_height
    z = chamfer_depth(peg, hole, Misalignment(dx, dy, psi))
    assert isinstance(z, float)
    brute = _brute_depth(peg, hole, dx, dy, psi, z_end, n)
    cap = capture(peg, hole, Misalignment(dx, dy, psi))
    # On the capture boundary the two tests may round differently.
    assume(abs(float(cap.margin)) >= 1e-9 * peg.width)
    if math.isnan(brute):
        assert math.isnan(z) and not cap.captured
        return
    assert cap.captured and 0.0 <= z <= z_end
    # Sampling the levels only relaxes the test, so brute >= z*; it overshoots by at most the
    # profiles' slope times the sampling step over the slowest rate at which the test tightens.
    k = abs(math.cos(psi)) + abs(math.sin(psi))
    slopes = []
    if peg.chamfered:
        slopes.append(k / math.tan(peg.chamfer_angle))
    if hole.chamfered:
        slopes.append(1 / math.tan(hole.chamfer_angle))
    step = z_end / (n - 1)
    overshoot = sum(slopes) * step / min(slopes)
    final_slack = hole.width / 2 - (k * peg.width / 2 + max(abs(dx), abs(dy)))
    if -2 * sum(slopes) * step < final_slack < 0:
        return  # within sampling error of bore entry, the sampled test may accept z_end
    tol = 1e-12 * z_end + 1e-15
    assert z <= brute + tol
    assert brute - z <= overshoot + tol


@FAST
@given(cases("peg"))
def test_chamfer_depth_brute_force_peg_chamfer(case: tuple[Peg, Hole, float, float, float]) -> None:
    _check_depth_against_brute_force(case)


@FAST
@given(cases("hole"))
def test_chamfer_depth_brute_force_hole_chamfer(case: tuple[Peg, Hole, float, float, float]) -> None:
    _check_depth_against_brute_force(case)


@FAST
@given(cases("both"))
def test_chamfer_depth_brute_force_both_chamfered(case: tuple[Peg, Hole, float, float, float]) -> None:
    _check_depth_against_brute_force(case)


def test_chamfer_depth_brute_force_both_chamfered_covers_every_regime() -> None:
    """A fixed grid through not captured, resting on the chamfers (with either constraint
    binding) and saturated, checked against the brute force."""
    peg = Peg(10 * MM, 0.4 * MM, math.radians(60))
    hole = Hole(10.04 * MM, 0.7 * MM, math.radians(35))
    z_end = crossing_depth(peg, hole)
    results = []
    for d in np.linspace(0.0, 1.3 * MM, 27):
        for psi in (0.0, 0.03, 0.09):
            z = chamfer_depth(peg, hole, Misalignment(d, 0.4 * d, psi))
            brute = _brute_depth(peg, hole, d, 0.4 * d, psi, z_end, 4001)
            results.append(z)
            if math.isnan(brute):
                assert math.isnan(z)
            else:
                assert brute - 2e-3 * z_end <= z <= brute + 1e-12
    zs = np.array(results)
    assert np.isnan(zs).any() and (zs == z_end).any()
    assert ((zs > 0.05 * z_end) & (zs < 0.95 * z_end)).sum() >= 10


@FAST
@given(st.sampled_from(["peg", "hole", "both"]).flatmap(cases))
def test_bore_entry_matches_brute_force_deep_in_the_bore(case: tuple[Peg, Hole, float, float, float]) -> None:
    peg, hole, dx, dy, psi = case
    deep = 3 * crossing_depth(peg, hole) + peg.width
    x, y = _corners(peg.width / 2, dx, dy, psi)
    slack = hole.width / 2 - max(np.abs(x).max(), np.abs(y).max())
    mis = Misalignment(dx, dy, psi)
    enters = bore_entry(peg, hole, mis)
    assert isinstance(enters, bool)
    if abs(slack) > 1e-12 * hole.width:
        assert enters == _fits_at_depth(peg, hole, dx, dy, psi, deep, 2001)
    if enters:
        assert chamfer_depth(peg, hole, mis) == crossing_depth(peg, hole)
        assert capture(peg, hole, mis).captured


def test_chamfer_depth_single_chamfer_formulas() -> None:
    """The closed forms of docs/method.md, "Geometry of the chamfer crossing", written out here
    independently."""
    p, w = 10 * MM, 10.04 * MM
    a = math.radians(40)
    d, psi = 0.3 * MM, 0.07
    k = math.cos(psi) + math.sin(psi)
    peg = Peg(p, 0.8 * MM, a)
    expected = min(peg.chamfer_height, ((w / 2 - d) / k - peg.tip_width / 2) * math.tan(a))
    assert expected < peg.chamfer_height
    assert chamfer_depth(peg, Hole(w), Misalignment(d, -0.1 * MM, psi)) == pytest.approx(expected, rel=1e-12)
    hole = Hole(w, 0.8 * MM, a)
    expected = min(hole.chamfer_height, (hole.mouth_width / 2 - d - p / 2 * k) * math.tan(a))
    assert expected < hole.chamfer_height
    assert chamfer_depth(Peg(p), hole, Misalignment(-0.1 * MM, d, -psi)) == pytest.approx(expected, rel=1e-12)


def test_chamfer_depth_is_continuous_at_bore_entry_when_both_chamfered() -> None:
    peg, hole = Peg(10 * MM, 0.5 * MM, math.radians(55)), Hole(10.06 * MM, 0.4 * MM, math.radians(35))
    c = clearance(peg, hole)
    z_end = crossing_depth(peg, hole)
    assert z_end == peg.chamfer_height + hole.chamfer_height
    just_out = c * np.array([1 + 1e-3, 1 + 1e-6, 1 + 1e-9])
    z = chamfer_depth(peg, hole, Misalignment(just_out, 0.0, 0.0))
    assert isinstance(z, np.ndarray)
    assert np.all(z < z_end)
    np.testing.assert_allclose(z, z_end, rtol=0, atol=2e-3 * c)
    assert np.all(np.diff(z) > 0)  # rising towards z_end as the offset shrinks
    assert chamfer_depth(peg, hole, Misalignment(c * (1 - 1e-9), 0.0, 0.0)) == z_end


def test_chamfer_depth_without_chamfers() -> None:
    peg, hole = Peg(10 * MM), Hole(10.1 * MM)
    assert crossing_depth(peg, hole) == 0.0
    assert chamfer_depth(peg, hole, Misalignment(0.01 * MM, 0.0, 0.0)) == 0.0
    assert math.isnan(chamfer_depth(peg, hole, Misalignment(0.06 * MM, 0.0, 0.0)))


def test_chamfer_depth_is_nan_exactly_where_not_captured() -> None:
    rng = np.random.default_rng(3)
    peg, hole = Peg(6 * MM, 0.5 * MM, math.radians(50)), Hole(6.03 * MM, 0.3 * MM, math.radians(40))
    dx, dy = rng.uniform(-1.2 * MM, 1.2 * MM, (2, 50_000))
    mis = Misalignment(dx, dy, rng.uniform(-0.5, 0.5, 50_000))
    z = chamfer_depth(peg, hole, mis)
    cap = capture(peg, hole, mis)
    assert isinstance(z, np.ndarray) and isinstance(cap.captured, np.ndarray)
    np.testing.assert_array_equal(np.isnan(z), ~cap.captured)
    assert np.all(z[cap.captured] >= 0) and np.all(z[cap.captured] <= crossing_depth(peg, hole))
    enters = bore_entry(peg, hole, mis)
    assert isinstance(enters, np.ndarray)
    assert np.all(z[enters] == crossing_depth(peg, hole))
    assert np.all(z[cap.captured & ~enters] < crossing_depth(peg, hole))


# --------------------------------------------------------------------------------------------
# Bore entry
# --------------------------------------------------------------------------------------------


def test_bore_entry_pure_translation_needs_offset_within_clearance() -> None:
    peg, hole = Peg(12 * MM, 0.5 * MM), Hole(12.05 * MM, 0.5 * MM)
    c = clearance(peg, hole)
    assert c == pytest.approx(0.025 * MM, rel=1e-12)
    d = np.linspace(0, 2 * c, 2001)
    d = d[np.abs(d - c) > 1e-12 * MM]
    for dx, dy in ((d, 0.3 * d), (-0.5 * d, -d), (d, -d)):
        got = bore_entry(peg, hole, Misalignment(dx, dy, 0.0))
        np.testing.assert_array_equal(got, np.maximum(np.abs(dx), np.abs(dy)) <= c)


def test_bore_entry_pure_yaw_is_about_two_clearances_over_width() -> None:
    for p, w in ((12 * MM, 12.05 * MM), (5 * MM, 5.002 * MM), (30 * MM, 30.6 * MM)):
        peg, hole = Peg(p, 0.5 * MM), Hole(w)
        c = clearance(peg, hole)
        # exact limit: (p/2)(cos + sin - 1) = c, with cos + sin = sqrt(2) sin(psi + 45 deg)
        psi_max = math.asin((1 + 2 * c / p) / math.sqrt(2)) - math.pi / 4
        assert 0 <= psi_max / (2 * c / p) - 1 <= 2 * c / p
        for sign in (1, -1):
            assert bore_entry(peg, hole, Misalignment(0.0, 0.0, sign * psi_max * (1 - 1e-9)))
            assert not bore_entry(peg, hole, Misalignment(0.0, 0.0, sign * psi_max * (1 + 1e-9)))
            assert bore_entry(peg, hole, Misalignment(0.0, 0.0, sign * 2 * c / p))
            assert bore_entry(peg, hole, Misalignment(0.0, 0.0, sign * psi_max * (1 - 1e-9) + math.pi / 2))


# --------------------------------------------------------------------------------------------
# Yaw and offset
# --------------------------------------------------------------------------------------------


@FAST
@given(st.floats(-50.0, 50.0), st.integers(-20, 20))
def test_yaw_reduction_and_factor(psi: float, turns: int) -> None:
    r = reduce_yaw(psi)
    assert isinstance(r, float)
    assert -math.pi / 4 < r <= math.pi / 4
    assert math.isclose(math.remainder(psi - r, math.pi / 2), 0.0, abs_tol=1e-12)
    k = yaw_factor(psi)
    assert isinstance(k, float)
    assert 1.0 <= k <= math.sqrt(2) + 1e-15
    assert k == pytest.approx(abs(math.cos(psi)) + abs(math.sin(psi)), rel=1e-12)
    assert yaw_factor(psi + turns * math.pi / 2) == pytest.approx(k, rel=1e-10)
    if -math.pi / 4 < psi <= math.pi / 4:
        assert r == psi


def test_yaw_reduction_edges_and_dominant_offset() -> None:
    assert reduce_yaw(-math.pi / 4) == math.pi / 4
    assert reduce_yaw(math.pi / 4) == math.pi / 4
    assert reduce_yaw(math.pi) == pytest.approx(0.0, abs=1e-15)
    assert yaw_factor(0.0) == 1.0
    assert yaw_factor(math.pi / 4) == pytest.approx(math.sqrt(2), rel=1e-15)
    assert dominant_offset(-3.0, 2.0) == 3.0
    np.testing.assert_array_equal(dominant_offset([1.0, -0.5], [0.9, 0.8]), [1.0, 0.8])
    mis = Misalignment(1.0 * MM, -0.9 * MM, -0.2)
    assert mis.d_inf == 1.0 * MM
    assert mis.k == yaw_factor(0.2)


# --------------------------------------------------------------------------------------------
# The corrected eqs 5, 6 and 7
# --------------------------------------------------------------------------------------------


def _printed_eq6(b: float, alpha: float, psi: float, dpsi: float) -> float:
    c, s = math.cos(psi), math.sin(psi)
    return b * math.tan(alpha) / 2 * (1 - (s - c) / (c + s) ** 2) * dpsi


@FAST
@given(
    st.floats(2 * MM, 40 * MM),
    angles,
    st.one_of(st.floats(0.01, 0.77), st.floats(-0.77, -0.01)),
    st.sampled_from(["peg", "hole"]),
)
def test_eq6_corrected_is_the_derivative_of_eq5(
    width: float, alpha: float, psi: float, chamfer: Literal["peg", "hole"]
) -> None:
    h = 1e-6
    up = yaw_depth(width, alpha, psi + h, chamfer=chamfer)
    down = yaw_depth(width, alpha, psi - h, chamfer=chamfer)
    fd = (up - down) / (2 * h)
    slope = yaw_depth_increment(width, alpha, psi, 1.0, chamfer=chamfer)
    scale = width * math.tan(alpha) / 2
    assert slope == pytest.approx(fd, rel=1e-6, abs=1e-9 * scale)
    small = 1e-4
    stepped = yaw_depth_increment(width, alpha, psi, small, chamfer=chamfer)
    assert stepped == pytest.approx(slope * small, rel=1e-12)
    if chamfer == "peg" and psi > 0:
        # The printed eq 6 is not the derivative: it is off by the whole factor b tan(alpha)/2.
        printed = _printed_eq6(width, alpha, psi, 1.0)
        assert printed != pytest.approx(fd, rel=1e-3)
        assert printed - fd == pytest.approx(scale, rel=1e-5)


def test_eq5_values_and_the_kink_at_zero_yaw() -> None:
    w, a = 10 * MM, math.radians(45)
    assert yaw_depth(w, a, 0.0) == 0.0
    assert yaw_depth(w, a, math.pi / 4) == pytest.approx(w / 2 * (1 - 1 / math.sqrt(2)), rel=1e-12)
    hole_45 = yaw_depth(w, a, math.pi / 4, chamfer="hole")
    assert hole_45 == pytest.approx(w / 2 * (math.sqrt(2) - 1), rel=1e-12)
    # |psi| matters and the period is 90 deg
    assert yaw_depth(w, a, -0.2) == yaw_depth(w, a, 0.2)
    assert yaw_depth(w, a, 0.2 + math.pi / 2) == pytest.approx(yaw_depth(w, a, 0.2), rel=1e-12)
    # at zero yaw the one-sided slope in the direction of the step is +1 * b tan(a)/2
    assert yaw_depth_increment(w, a, 0.0, 1e-3) == pytest.approx(w / 2 * 1e-3, rel=1e-12)
    assert yaw_depth_increment(w, a, 0.0, -1e-3) == pytest.approx(w / 2 * 1e-3, rel=1e-12)
    # the printed eq 6 gives twice the slope at zero yaw
    assert _printed_eq6(w, a, 0.0, 1e-3) == pytest.approx(2 * yaw_depth_increment(w, a, 0.0, 1e-3), rel=1e-12)


def test_eq7_uses_the_change_of_the_dominant_offset() -> None:
    """docs/method.md: from (1.0, 0.9) mm to (0.5, 0.8) mm the dominant offset falls by 0.2 mm."""
    a = math.radians(45)
    start, end = Misalignment(1.0 * MM, 0.9 * MM, 0.0), Misalignment(0.5 * MM, 0.8 * MM, 0.0)
    assert start.d_inf - end.d_inf == pytest.approx(0.2 * MM, rel=1e-12)
    peg_case = depth_increment(start, end, 10.1 * MM, a, chamfer="peg")
    hole_case = depth_increment(start, end, 10.0 * MM, a, chamfer="hole")
    assert peg_case == pytest.approx(0.2 * MM * math.tan(a), rel=1e-12)
    assert hole_case == pytest.approx(0.2 * MM * math.tan(a), rel=1e-12)
    # the printed max(change of dx, change of dy) = 0.5 mm is wrong
    assert peg_case != pytest.approx(0.5 * MM * math.tan(a), rel=1e-3)
    # and it is what the exact depth on the chamfer does (peg resting on the chamfer throughout)
    peg, hole = Peg(10 * MM, 1.5 * MM, a), Hole(10.1 * MM)
    assert not bore_entry(peg, hole, end)
    moved = chamfer_depth(peg, hole, end) - chamfer_depth(peg, hole, start)
    assert moved == pytest.approx(peg_case, rel=1e-9)


@st.composite
def chamfer_cases(draw: st.DrawFn, arrangement: str) -> tuple[Peg, Hole, float, float, float]:
    """Cases that mostly rest on the chamfer: offsets within the capture span at small yaw, the
    yaw near any multiple of 90 deg (the depth's period). :func:`cases` also draws far beyond
    capture and at any yaw, so about two in three of its cases are off the chamfer, and with a
    random seed hypothesis's filter health check then failed 4 runs in 100 (seeds 0-99 of
    ``hypothesis.seed``, 150 examples; with these cases, none of 400 seeds)."""
    peg, hole = draw(parts(arrangement))
    span = 0.5 * (hole.mouth_width - peg.tip_width)
    dx = draw(st.floats(-span, span))
    dy = draw(st.floats(-span, span))
    psi = draw(st.floats(-0.3, 0.3)) + (math.pi / 2) * draw(st.integers(-4, 4))
    return peg, hole, dx, dy, psi


@FAST
@given(st.sampled_from(["peg", "hole"]).flatmap(chamfer_cases), st.floats(-0.3, 0.3), st.floats(0.0, 1.0))
def test_eq7_corrected_equals_the_change_of_the_exact_depth(
    case: tuple[Peg, Hole, float, float, float], dpsi: float, shrink: float
) -> None:
    peg, hole, dx, dy, psi = case
    start = Misalignment(dx, dy, psi)
    end = Misalignment(dx * shrink, dy * (1 - 0.5 * shrink), psi + dpsi)
    z0, z1 = chamfer_depth(peg, hole, start), chamfer_depth(peg, hole, end)
    assert isinstance(z0, float) and isinstance(z1, float)
    z_end = crossing_depth(peg, hole)
    on_chamfer = [not math.isnan(z) and 1e-9 * z_end < z < z_end * (1 - 1e-9) for z in (z0, z1)]
    assume(all(on_chamfer))
    if peg.chamfered:
        inc = depth_increment(start, end, hole.width, peg.chamfer_angle, chamfer="peg")
    else:
        inc = depth_increment(start, end, peg.width, hole.chamfer_angle, chamfer="hole")
    assert inc == pytest.approx(z1 - z0, rel=1e-7, abs=1e-12 * z_end)


def test_eq5_is_the_depth_held_up_by_yaw_for_a_chamfered_hole() -> None:
    peg, hole = Peg(10 * MM), Hole(10.02 * MM, 1.0 * MM, math.radians(40))
    d = 0.3 * MM
    for psi in (0.0, 0.01, 0.05, 0.1, -0.1 + math.pi):
        lost = chamfer_depth(peg, hole, Misalignment(d, 0.0, 0.0)) - chamfer_depth(peg, hole, Misalignment(d, 0.0, psi))
        expected = yaw_depth(peg.width, hole.chamfer_angle, psi, chamfer="hole")
        assert lost == pytest.approx(expected, rel=1e-9, abs=1e-15)


# --------------------------------------------------------------------------------------------
# Vectorised calls equal loops of scalar calls, exactly
# --------------------------------------------------------------------------------------------


def test_vectorised_calls_equal_scalar_loops_exactly() -> None:
    rng = np.random.default_rng(11)
    shape = (12, 25)
    dx = rng.uniform(-1.5 * MM, 1.5 * MM, shape)
    dy = rng.uniform(-1.5 * MM, 1.5 * MM, shape)
    dyaw = rng.uniform(-4.0, 4.0, shape)
    dyaw[0, :5] = [0.0, math.pi / 4, -math.pi / 4, math.pi / 2, 1e-12]
    mis = Misalignment(dx, dy, dyaw)
    mis2 = Misalignment(0.5 * dx, dy[0], 0.0)  # broadcasting a row and a scalar
    assert mis.shape == shape and mis2.shape == shape
    for peg, hole in (
        (Peg(10 * MM, 0.6 * MM, 0.7), Hole(10.03 * MM)),
        (Peg(10 * MM), Hole(10.03 * MM, 0.9 * MM, 0.9)),
        (Peg(10 * MM, 0.4 * MM, 1.1), Hole(10.03 * MM, 0.5 * MM, 0.5)),
        (Peg(10 * MM), Hole(10.03 * MM)),
    ):
        vec = {
            "captured": capture(peg, hole, mis).captured,
            "margin": capture(peg, hole, mis).margin,
            "L_exact": capture(peg, hole, mis).L_exact,
            "L_paper": capture(peg, hole, mis).L_paper,
            "z": chamfer_depth(peg, hole, mis),
            "bore": bore_entry(peg, hole, mis),
            "inc_peg": depth_increment(mis, mis2, hole.width, 0.7),
            "inc_hole": depth_increment(mis, mis2, peg.width, 0.9, chamfer="hole"),
        }
        for name, v in vec.items():
            assert isinstance(v, np.ndarray) and v.shape == shape, name
        for i in np.ndindex(shape):
            one = Misalignment(float(dx[i]), float(dy[i]), float(dyaw[i]))
            two = Misalignment(*(float(np.asarray(f)[i]) for f in (mis2.dx, mis2.dy, mis2.dyaw)))
            cap = capture(peg, hole, one)
            scalar = {
                "captured": cap.captured,
                "margin": cap.margin,
                "L_exact": cap.L_exact,
                "L_paper": cap.L_paper,
                "z": chamfer_depth(peg, hole, one),
                "bore": bore_entry(peg, hole, one),
                "inc_peg": depth_increment(one, two, hole.width, 0.7),
                "inc_hole": depth_increment(one, two, peg.width, 0.9, chamfer="hole"),
            }
            for name, s in scalar.items():
                assert type(s) is (bool if name in ("captured", "bore") else float), name
                v = vec[name][i]  # type: ignore[index]
                assert (s == v) or (math.isnan(s) and math.isnan(v)), (name, i, s, v)
    for fn in (
        reduce_yaw,
        yaw_factor,
        lambda x: yaw_depth(9 * MM, 0.6, x),
        lambda x: yaw_depth_increment(9 * MM, 0.6, x, 1e-3),
    ):
        out = fn(dyaw)
        assert isinstance(out, np.ndarray) and out.shape == shape
        loop = np.array([fn(float(v)) for v in dyaw.ravel()]).reshape(shape)
        np.testing.assert_array_equal(out, loop)
    pairs = zip(dx.ravel(), dy.ravel(), strict=True)
    loop = np.array([dominant_offset(float(a), float(b)) for a, b in pairs]).reshape(shape)
    np.testing.assert_array_equal(dominant_offset(dx, dy), loop)


def test_misalignment_arrays_are_copied_and_read_only() -> None:
    dx = np.array([0.1, 0.2]) * MM
    mis = Misalignment(dx, 0.0, [0.0, 0.1])
    dx[0] = 5.0
    assert mis.dx[0] == 0.1 * MM  # type: ignore[index]
    assert isinstance(mis.dy, np.ndarray) and mis.dy.shape == (2,)
    with pytest.raises(ValueError):
        mis.dy[0] = 1.0
    scalar = Misalignment(np.float32(1.0), 2, np.array(0.5))
    assert type(scalar.dx) is float and type(scalar.dy) is float and type(scalar.dyaw) is float
    assert scalar == Misalignment(1.0, 2.0, 0.5) and hash(scalar) == hash(Misalignment(1.0, 2.0, 0.5))
    assert mis == Misalignment([0.1 * MM, 0.2 * MM], [0.0, 0.0], [0.0, 0.1])
    assert mis != Misalignment([0.1 * MM, 0.3 * MM], 0.0, [0.0, 0.1])
    with pytest.raises(TypeError):
        hash(mis)


# --------------------------------------------------------------------------------------------
# Bad inputs
# --------------------------------------------------------------------------------------------

_OK_PEG, _OK_HOLE, _OK_MIS = Peg(10 * MM, 0.5 * MM), Hole(10.05 * MM, 0.5 * MM), Misalignment(0.0, 0.0, 0.0)

BAD = [
    (lambda: Peg(0.0), "peg.width"),
    (lambda: Peg(-1 * MM), "peg.width"),
    (lambda: Peg(math.nan), "peg.width"),
    (lambda: Peg(math.inf), "peg.width"),
    (lambda: Peg("10"), "peg.width"),  # type: ignore[arg-type]
    (lambda: Peg(True), "peg.width"),
    (lambda: Peg(10 * MM, 5 * MM), "peg.chamfer_width"),
    (lambda: Peg(10 * MM, -0.1 * MM), "peg.chamfer_width"),
    (lambda: Peg(10 * MM, math.nan), "peg.chamfer_width"),
    (lambda: Peg(10 * MM, 1 * MM, 0.0), "peg.chamfer_angle"),
    (lambda: Peg(10 * MM, 1 * MM, math.pi / 2), "peg.chamfer_angle"),
    (lambda: Peg(10 * MM, 0.0, -0.3), "peg.chamfer_angle"),
    (lambda: Hole(0.0), "hole.width"),
    (lambda: Hole(math.inf), "hole.width"),
    (lambda: Hole(10 * MM, -1e-9), "hole.chamfer_width"),
    (lambda: Hole(10 * MM, math.inf), "hole.chamfer_width"),
    (lambda: Hole(10 * MM, 1 * MM, 2.0), "hole.chamfer_angle"),
    (lambda: Hole(10 * MM, 1 * MM, math.nan), "hole.chamfer_angle"),
    (lambda: Misalignment(math.nan, 0.0, 0.0), "mis.dx"),
    (lambda: Misalignment(0.0, [0.0, math.inf], 0.0), "mis.dy[1]"),
    (lambda: Misalignment(0.0, 0.0, [[0.0, 0.0], [0.0, math.nan]]), "mis.dyaw[1][1]"),
    (lambda: Misalignment("a", 0.0, 0.0), "mis.dx"),
    (lambda: Misalignment(0.0, None, 0.0), "mis.dy"),  # type: ignore[arg-type]
    (lambda: Misalignment([0.0, 1.0], [0.0, 1.0, 2.0], 0.0), "mis"),
    (lambda: capture(_OK_PEG, Hole(10 * MM), _OK_MIS), "hole.width"),
    (lambda: capture(_OK_PEG, Hole(9 * MM, 2 * MM), _OK_MIS), "hole.width"),
    (lambda: chamfer_depth(_OK_PEG, Hole(9 * MM), _OK_MIS), "hole.width"),
    (lambda: bore_entry(_OK_PEG, Hole(9 * MM), _OK_MIS), "hole.width"),
    (lambda: clearance(_OK_PEG, Hole(10 * MM)), "hole.width"),
    (lambda: crossing_depth(_OK_PEG, Hole(10 * MM)), "hole.width"),
    (lambda: capture("peg", _OK_HOLE, _OK_MIS), "peg"),  # type: ignore[arg-type]
    (lambda: chamfer_depth(_OK_PEG, _OK_PEG, _OK_MIS), "hole"),  # type: ignore[arg-type]
    (lambda: bore_entry(_OK_PEG, _OK_HOLE, (0.0, 0.0, 0.0)), "mis"),  # type: ignore[arg-type]
    (lambda: yaw_depth(0.0, 0.5, 0.1), "width"),
    (lambda: yaw_depth(10 * MM, 0.0, 0.1), "alpha"),
    (lambda: yaw_depth(10 * MM, 0.5, math.nan), "psi"),
    (lambda: yaw_depth(10 * MM, 0.5, 0.1, chamfer="both"), "chamfer"),  # type: ignore[arg-type]
    (lambda: yaw_depth_increment(10 * MM, 0.5, 0.1, [0.0, math.inf]), "dpsi[1]"),
    (lambda: yaw_depth_increment(10 * MM, 0.5, [0.1, 0.2], [0.0, 0.1, 0.2]), "psi, dpsi"),
    (lambda: depth_increment(_OK_MIS, 0.0, 10 * MM, 0.5), "mis_to"),  # type: ignore[arg-type]
    (
        lambda: depth_increment(Misalignment([0.0, 1.0], 0, 0), Misalignment([0.0] * 3, 0, 0), 10 * MM, 0.5),
        "mis_from, mis_to",
    ),
    (lambda: yaw_factor(math.inf), "psi"),
    (lambda: reduce_yaw([0.0, math.nan]), "psi[1]"),
    (lambda: dominant_offset(0.0, math.nan), "dy"),
    (lambda: _OK_PEG.half_width(-1.0), "u"),
    (lambda: _OK_HOLE.half_width([0.0, -1.0]), "zeta"),
]


@pytest.mark.parametrize(("call", "field"), BAD, ids=[f"{i}-{f}" for i, (_, f) in enumerate(BAD)])
def test_bad_inputs_raise_parameter_error_naming_the_field(call: Any, field: str) -> None:
    with pytest.raises(ParameterError) as info:
        call()
    assert info.value.field == field
    assert info.value.allowed
    assert field in str(info.value)
    assert isinstance(info.value, ValueError)


def test_shape_errors_are_shape_errors() -> None:
    with pytest.raises(ShapeError):
        Misalignment([0.0, 1.0], [0.0, 1.0, 2.0], 0.0)


def test_errors_report_the_value_and_range() -> None:
    with pytest.raises(ParameterError) as info:
        Peg(10 * MM, 6 * MM)
    # The parts' ranges are the scenario row's, in the core's words (one source per quantity).
    assert info.value.value == 6 * MM
    assert info.value.allowed == _core.rule_allowed("peg_chamfer_width", 10 * MM) == "in [0, peg_width/2 = 0.005) (m)"
    with pytest.raises(ParameterError) as info:
        Hole(10 * MM, 0.5 * MM, math.radians(90))
    assert info.value.value == math.radians(90)
    assert info.value.allowed == _core.column_allowed("hole_chamfer_angle") == "in (0, pi/2) (rad)"
    with pytest.raises(ParameterError) as info:
        Peg(2.0)
    assert (info.value.field, info.value.allowed) == ("peg.width", _core.column_allowed("peg_width"))


def test_parts_accessors_and_profiles() -> None:
    peg = Peg(10 * MM, 1 * MM, math.radians(30))
    assert peg.tip_width == pytest.approx(8 * MM) and peg.chamfered
    assert peg.chamfer_height == pytest.approx(1 * MM * math.tan(math.radians(30)))
    hole = Hole(10.1 * MM, 0.5 * MM, math.radians(60))
    assert hole.mouth_width == pytest.approx(11.1 * MM)
    assert hole.chamfer_height == pytest.approx(0.5 * MM * math.tan(math.radians(60)))
    assert Peg(10 * MM).chamfer_height == 0.0 and not Peg(10 * MM).chamfered
    assert peg.half_width(0.0) == pytest.approx(4 * MM)
    assert peg.half_width(peg.chamfer_height) == pytest.approx(5 * MM)
    assert peg.half_width(1.0) == 5 * MM
    profile = hole.half_width([0.0, hole.chamfer_height, 1.0])
    np.testing.assert_allclose(profile, [5.55 * MM, 5.05 * MM, 5.05 * MM])
    assert clearance(peg, hole) == pytest.approx(0.05 * MM)
