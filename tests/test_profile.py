"""Commanded quill motions (:class:`peginsert.profile.CommandProfile`): trapezoidal moves reach
their end depth at rest within their speed and acceleration, positions are continuous, and
``then``, ``window``, ``time_to_reach`` and ``sample`` agree with one another."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from peginsert.errors import ParameterError
from peginsert.insertion import simulate_insertion
from peginsert.profile import CommandProfile
from peginsert.scenario import Scenario

EXAMPLES = settings(max_examples=60)


def finite(lo: float, hi: float) -> st.SearchStrategy[float]:
    return st.floats(lo, hi, allow_nan=False, allow_infinity=False)


@st.composite
def moves(draw: Any) -> tuple[CommandProfile, float, float, float, float, float]:
    """``(profile, z0, z1, v, a, v_start)``: a move or a cruise (from speed v_start), long or so
    short that it is triangular."""
    z0 = draw(finite(-0.05, 0.01))
    d = draw(st.one_of(finite(1e-6, 1e-4), finite(1e-4, 0.05), st.just(0.0)))
    v = draw(finite(1e-3, 1.0))
    a = draw(finite(0.1, 50.0))
    if draw(st.booleans()):
        return CommandProfile.move(z0, z0 + d, v, a), z0, z0 + d, v, a, 0.0
    # From at most the speed that just leaves room to stop.
    v_start = draw(finite(0.0, 1.0)) * min(v, math.sqrt(2 * a * d))
    return CommandProfile.cruise(z0, z0 + d, v, a, v_start=v_start), z0, z0 + d, v, a, v_start


def left_limits(p: CommandProfile) -> tuple[np.ndarray, np.ndarray]:
    """``(z, v)`` at each knot after the first, reached along the previous segment."""
    k = p.knots
    tau = np.diff(k[:, 0])
    prev = k[:-1]
    return prev[:, 1] + prev[:, 2] * tau + 0.5 * prev[:, 3] * tau**2, prev[:, 2] + prev[:, 3] * tau


def check_profile(p: CommandProfile) -> None:
    k = p.knots
    assert k[0, 0] == 0.0
    assert np.all(np.diff(k[:, 0]) > 1e-12)
    z_left, _ = left_limits(p)
    np.testing.assert_allclose(z_left, k[1:, 1], rtol=0, atol=1e-12)


@EXAMPLES
@given(moves())
def test_moves_reach_their_depth_at_rest_within_speed_and_acceleration(case: Any) -> None:
    p, z0, z1, v, a, v_start = case
    check_profile(p)
    assert p.at(0.0) == pytest.approx((z0, v_start), abs=1e-12)
    z_end, v_end = p.at(p.end_time)
    assert z_end == pytest.approx(z1, abs=1e-12) and v_end == 0.0
    # After the last knot it holds still.
    assert p.at(p.end_time + 10.0) == (pytest.approx(z1, abs=1e-12), 0.0)
    k = p.knots
    assert np.all(np.abs(k[:, 3]) <= a * (1 + 1e-12))
    t = np.linspace(0.0, p.end_time, 2001)
    z, speed = p.sample(t)
    assert np.all(speed >= -1e-12) and np.all(speed <= v * (1 + 1e-9))
    assert np.all(np.diff(z) >= -1e-15), "moves go down only"
    assert np.all((z >= z0 - 1e-12) & (z <= z1 + 1e-12))
    # Speed continuous too (rest-to-rest or from v_start): no jump at any knot.
    _, v_left = left_limits(p)
    np.testing.assert_allclose(v_left, k[1:, 2], rtol=0, atol=1e-9 * max(v, 1.0))
    # The speed is reached exactly when the distance allows it.
    if z1 - z0 > (v * v - v_start * v_start) / (2 * a) + v * v / (2 * a) + 1e-9:
        assert speed.max() == pytest.approx(v, rel=1e-3)
        assert np.abs(p.knots[:, 2]).max() == pytest.approx(v, rel=1e-12)


@EXAMPLES
@given(moves(), moves(), finite(0.0, 1.0))
def test_then_joins_two_moves_where_the_first_is(first: Any, second: Any, frac: float) -> None:
    a = first[0]
    z_end = a.at(a.end_time)[0]
    shift = z_end - second[1]
    b = CommandProfile(second[0].knots + np.array([0.0, shift, 0.0, 0.0]), ("second",))
    joined = a.then(b)
    check_profile(joined)
    assert joined.phase_names == (*a.phase_names, "second")
    assert joined.phase_ends == (a.end_time,)
    t_join = a.end_time
    t1 = np.linspace(0.0, t_join, 300)[:-1]
    if t_join > 0:
        np.testing.assert_allclose(np.column_stack(joined.sample(t1)), np.column_stack(a.sample(t1)), atol=1e-12)
    # At the join the position is continuous (the speed may step: b may start moving).
    assert joined.at(t_join)[0] == pytest.approx(z_end, abs=1e-12)
    t2 = t_join + np.linspace(0.0, b.end_time + 0.1, 300)
    np.testing.assert_allclose(np.column_stack(joined.sample(t2)), np.column_stack(b.sample(t2 - t_join)), atol=1e-12)
    assert joined.end_time == pytest.approx(t_join + b.end_time, abs=1e-12)
    # Joined early: the first until then, the second from where the first is.
    after = frac * a.end_time
    z_here = a.at(after)[0]
    hold = CommandProfile.hold(z_here, name="hold")
    early = a.then(hold, after=after)
    check_profile(early)
    if after > 1e-12:
        t3 = np.linspace(0.0, after, 100)
        np.testing.assert_allclose(early.sample(t3)[0], a.sample(t3)[0], atol=1e-12)
    assert early.at(after + 1.0) == (pytest.approx(z_here, abs=1e-12), 0.0)
    assert early.phase_at(after + 1e-9) == "hold"


def test_then_refuses_a_jump() -> None:
    a = CommandProfile.move(0.0, 0.01, 0.1, 1.0)
    with pytest.raises(ParameterError, match="z"):
        a.then(CommandProfile.hold(0.02))


@EXAMPLES
@given(moves(), moves(), finite(0.0, 1.2))
def test_window_is_the_profile_from_a_time_on(first: Any, second: Any, frac: float) -> None:
    a = CommandProfile(first[0].knots, ("one",))
    b = CommandProfile(second[0].knots + np.array([0.0, a.at(a.end_time)[0] - second[1], 0.0, 0.0]), ("two",))
    p = a.then(b)
    t0 = frac * p.end_time
    w = p.window(t0)
    assert w.knots[0, 0] == 0.0
    assert np.all(np.diff(w.knots[:, 0]) > 1e-12)
    t = np.linspace(0.0, p.end_time - t0 + 0.1, 400)
    np.testing.assert_allclose(np.column_stack(w.sample(t)), np.column_stack(p.sample(t + t0)), atol=1e-11)
    # The phases still running at t0, re-based.
    if t0 < p.phase_ends[0]:
        assert w.phase_names == ("one", "two") and w.phase_ends == pytest.approx((p.phase_ends[0] - t0,))
    else:
        assert w.phase_names == ("two",) and w.phase_ends == ()
    for tau in t[::37]:
        assert w.phase_at(tau) == p.phase_at(tau + t0)


@EXAMPLES
@given(moves(), finite(-0.2, 1.2))
def test_time_to_reach_is_the_first_time_the_command_gets_there(case: Any, frac: float) -> None:
    p, z0, z1, *_ = case
    depth = z0 + frac * (z1 - z0)
    t = p.time_to_reach(depth)
    if depth <= z0:
        assert t == 0.0
    elif depth > z1 + 1e-12:
        assert t == math.inf
    else:
        assert 0.0 <= t <= p.end_time + 1e-12
        assert p.at(t)[0] == pytest.approx(depth, abs=1e-11)
        earlier = np.linspace(0.0, t, 200)[:-1]
        assert np.all(p.sample(earlier)[0] < depth + 1e-11)


def test_time_to_reach_on_a_profile_that_runs_on() -> None:
    """A last segment that keeps moving reaches any depth beyond its knot."""
    p = CommandProfile(np.array([[0.0, 0.0, 0.01, 0.0]]))
    assert p.time_to_reach(0.005) == pytest.approx(0.5)
    assert CommandProfile.hold(0.0).time_to_reach(0.001) == math.inf


def test_sample_is_vectorised_at() -> None:
    p = CommandProfile.move(-0.02, 0.01, 0.2, 5.0).then(CommandProfile.hold(0.01, name="hold"))
    t = np.linspace(-0.1, p.end_time + 0.2, 501)
    z, v = p.sample(t)
    assert z.shape == v.shape == t.shape
    for i in range(0, 501, 25):
        assert (z[i], v[i]) == p.at(float(t[i]))
    zi, _ = p.sample(0.05)
    assert np.ndim(zi) == 0 and float(zi) == p.at(0.05)[0]


def test_from_samples_is_piecewise_linear_then_holds() -> None:
    p = CommandProfile.from_samples([0.0, 0.1, 0.3], [0.0, 0.002, 0.003])
    assert p.at(0.05) == pytest.approx((0.001, 0.02))
    assert p.at(0.2) == pytest.approx((0.0025, 0.005))
    assert p.at(1.0) == pytest.approx((0.003, 0.0))
    with pytest.raises(ParameterError):
        CommandProfile.from_samples([0.0], [0.0])


def test_knots_closer_than_1e_12_s_are_merged_and_the_core_accepts_them() -> None:
    knots = np.array(
        [
            [0.0, 0.0, 0.0, 0.0],
            [4e-13, 0.0, 0.01, 0.0],  # a leftover: 0.4 ps after the first
            [0.1, 0.001, 0.01, 0.0],
            [0.1 + 5e-13, 0.001, 0.0, 0.0],  # and another
        ]
    )
    p = CommandProfile(knots)
    assert p.knots.shape == (2, 4)
    np.testing.assert_array_equal(p.knots[:, 0], [0.0, 0.1 + 5e-13])
    assert p.knots[0, 2] == 0.01
    assert not p.knots.flags.writeable
    # Spaced 2 ps apart, knots stay.
    assert CommandProfile(np.array([[0.0, 0.0, 0.0, 0.0], [2e-12, 0.0, 0.0, 0.0]])).knots.shape == (2, 4)
    # A join a rounding error after a move's last knot leaves no sub-picosecond segment.
    move = CommandProfile.move(-0.001, 0.001, 0.02, 2.0)
    joined = move.then(CommandProfile.hold(move.at(move.end_time)[0], name="hold"), after=move.end_time + 3e-13)
    assert np.all(np.diff(joined.knots[:, 0]) > 1e-12)
    s = Scenario.default()
    run = simulate_insertion(s.robot, s.q0, s.row(), joined, s.contact, sample_every=None)
    assert run.ok


def test_a_cruise_too_fast_to_stop_in_its_distance_is_refused() -> None:
    """Braking from v_start at a_max takes v_start^2 / (2 a_max): a shorter move cannot end at
    rest within its limits (it used to come out starting 0.25 m above z0)."""
    with pytest.raises(ParameterError) as e:
        CommandProfile.cruise(0.0, 1e-4, 1.0, 1.0, v_start=1.0)
    assert e.value.field == "v_start" and "stop" in e.value.allowed
    with pytest.raises(ParameterError, match="v_start"):
        CommandProfile.cruise(0.0, 0.0, 0.1, 1.0, v_start=0.05)
    # Just room to stop: all braking, from z0 at v_start.
    p = CommandProfile.cruise(0.0, 0.005, 0.2, 4.0, v_start=0.2)
    assert p.at(0.0) == pytest.approx((0.0, 0.2), abs=1e-15)
    assert p.at(p.end_time) == pytest.approx((0.005, 0.0), abs=1e-15)
    assert p.end_time == pytest.approx(0.05)


@pytest.mark.parametrize(
    "call, field",
    [
        (lambda: CommandProfile.move(0.0, 0.01, 0.0, 1.0), "v_max"),
        (lambda: CommandProfile.move(0.0, 0.01, 0.1, math.nan), "a_max"),
        (lambda: CommandProfile.move(0.01, 0.0, 0.1, 1.0), "z1"),
        (lambda: CommandProfile.cruise(0.0, 0.01, 0.1, 1.0, v_start=0.2), "v_start"),
        (lambda: CommandProfile(np.zeros((0, 4))), "knots"),
        (lambda: CommandProfile(np.zeros((2, 4)) + [[0, 0, 0, 0], [1, 0, 0, 0]], ("a", "b")), "phase_ends"),
    ],
)
def test_bad_profiles_raise_parameter_error_naming_the_field(call: Any, field: str) -> None:
    with pytest.raises(ParameterError) as e:
        call()
    assert e.value.field == field
