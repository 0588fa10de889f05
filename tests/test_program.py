"""The controller's moves (peginsert.profile.CommandProfile.moves) and programs
(peginsert.program): the motion a path of straight-line moves makes, against its invariants and
a slow step-by-step reference; the numbers a program writes and reads back."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from peginsert.controller import Timing
from peginsert.errors import ParameterError
from peginsert.profile import CommandProfile
from peginsert.program import Move, Program, Reaction, distance_text, program_distance, program_speed, speed_text
from peginsert.trigger import TouchTriggered

A = 10.0  # m/s^2


@st.composite
def paths(
    draw: st.DrawFn, length: tuple[float, float] = (1e-6, 0.02), speed: tuple[float, float] = (1e-4, 0.5)
) -> tuple[float, list[float], list[float], list[bool]]:
    k = draw(st.integers(1, 6))
    lengths = draw(st.lists(st.floats(*length), min_size=k, max_size=k))
    speeds = draw(st.lists(st.floats(*speed), min_size=k, max_size=k))
    stops = draw(st.lists(st.booleans(), min_size=k, max_size=k))
    v0 = draw(st.sampled_from([0.0, speeds[0], 0.5 * speeds[0], min(0.5, 2 * speeds[0])]))
    # Room to slow down in the first move from v0: v0^2 <= 2 a L (to rest at worst).
    v0 = min(v0, math.sqrt(2 * A * lengths[0]))
    return v0, list(np.cumsum(lengths)), speeds, stops


def _reference(z0: float, v0: float, targets: list[float], speeds: list[float], stops: list[bool], a: float, dt: float):
    """The same path, step by step: at each step the fastest speed that respects the move's cap
    (after reaching it), the acceleration, and the room to slow down for every boundary ahead."""
    z, v, t = z0, v0, 0.0
    bounds = [0.0 if s else min(c, n) for c, n, s in zip(speeds, [*speeds[1:], speeds[-1]], stops, strict=True)]
    bounds[-1] = 0.0 if stops[-1] else speeds[-1]
    out_t, out_z = [0.0], [z0]
    k = 0
    while k < len(targets):
        cap = speeds[k]
        ahead = z + 0.5 * v * dt  # the room left at the middle of the step (braking from its start overshoots)
        allowed = [math.sqrt(max(bounds[j] ** 2 + 2 * a * (targets[j] - ahead), 0.0)) for j in range(k, len(targets))]
        want = min(cap, *allowed)
        if v > want:  # slow down (a move slower than the speed it starts with)
            v = max(v - a * dt, want)
        else:
            v = min(v + a * dt, want)
        z += v * dt
        t += dt
        while k < len(targets) and z >= targets[k] - 1e-12:
            k += 1
        out_t.append(t)
        out_z.append(z)
    return np.array(out_t), np.array(out_z)


@settings(max_examples=120, deadline=None)
@given(paths())
def test_moves_obey_their_speeds_the_acceleration_and_stop_on_their_targets(path) -> None:
    v0, targets, speeds, stops = path
    p = CommandProfile.moves(0.0, v0, targets, speeds, stops, A)
    k = p.knots
    # Continuous in position and speed from knot to knot, at most the acceleration in between.
    for row, nxt in zip(k[:-1], k[1:], strict=True):
        dt = nxt[0] - row[0]
        assert dt > 0
        assert abs(row[3]) <= A * (1 + 1e-12)
        assert row[1] + row[2] * dt + 0.5 * row[3] * dt * dt == pytest.approx(nxt[1], abs=1e-12)
        assert row[2] + row[3] * dt == pytest.approx(nxt[2], abs=1e-9)
    t = np.linspace(0.0, p.end_time, 4001)
    z, v = p.sample(t)
    assert np.all(np.diff(z) >= -1e-15) and np.all(v >= -1e-12)
    # Each move reaches its target (exactly, at a knot) and ends at rest where it stops.
    for target, stop in zip(targets, stops, strict=True):
        when = p.time_to_reach(target)
        assert math.isfinite(when)
        i = int(np.flatnonzero(k[:, 1] == target)[0])
        if stop:
            assert k[i, 2] == 0.0
    # Never faster than a move's speed inside it (but at the start of the first, from v0).
    starts = [0.0, *targets[:-1]]
    for lo, hi, cap in zip(starts, targets, speeds, strict=True):
        inside = (z > lo) & (z < hi)
        if lo == 0.0 and v0 > cap:
            continue
        assert np.all(v[inside] <= cap * (1 + 1e-9))


@settings(max_examples=30, deadline=None)
@given(paths(length=(1e-4, 2e-3), speed=(0.02, 0.5)))
def test_moves_equal_a_step_by_step_reference(path) -> None:
    v0, targets, speeds, stops = path
    p = CommandProfile.moves(0.0, v0, targets, speeds, stops, A)
    dt = 1e-5
    t_ref, z_ref = _reference(0.0, v0, targets, speeds, stops, A, dt)
    # The arrival at the last target, and the depth all along, agree to the reference's step.
    assert p.time_to_reach(targets[-1]) == pytest.approx(t_ref[-1], abs=20 * dt)
    z, _ = p.sample(t_ref)
    assert np.max(np.abs(z - z_ref)) <= 20 * dt * max(speeds)


def test_a_stop_is_a_trapezoid_and_a_continuous_path_changes_speed_at_the_boundary() -> None:
    p = CommandProfile.moves(0.0, 0.0, [0.01, 0.02], [0.2, 0.1], [False, True], A)
    # Accelerate to 0.2, cruise, slow to 0.1 ending at 0.01, cruise, stop at 0.02.
    np.testing.assert_allclose(p.knots[:, 2], [0.0, 0.2, 0.2, 0.1, 0.1, 0.0], atol=1e-15)
    assert p.knots[3, 1] == 0.01
    one = CommandProfile.moves(0.0, 0.0, [0.02], [0.2], [True], A)
    np.testing.assert_allclose(one.knots, CommandProfile.move(0.0, 0.02, 0.2, A).knots, atol=1e-15)
    # Faster after the boundary: the speeding up begins there.
    q = CommandProfile.moves(0.0, 0.0, [0.01, 0.02], [0.1, 0.2], [False, True], A)
    i = int(np.flatnonzero(q.knots[:, 1] == 0.01)[0])
    assert q.knots[i, 2] == pytest.approx(0.1) and q.knots[i, 3] == A


def test_moves_refuse_what_no_controller_runs() -> None:
    with pytest.raises(ParameterError, match="targets"):
        CommandProfile.moves(0.0, 0.0, [0.01, 0.005], [0.1, 0.1], [False, True], A)
    with pytest.raises(ParameterError, match="speeds"):
        CommandProfile.moves(0.0, 0.0, [0.01], [0.0], [True], A)
    with pytest.raises(ParameterError, match="v0"):
        CommandProfile.moves(0.0, 1.0, [1e-6], [0.1], [True], A)  # no room to stop


@given(st.floats(1e-5, 0.499))
def test_a_written_speed_is_never_faster_and_reads_back_exactly(v: float) -> None:
    full = 0.5
    q = program_speed(v, full)
    # Four significant figures, rounded down (to within the last digits of v, so that a speed
    # whose decimal is exact is not rounded one unit below it).
    assert v * (1 - 1e-3) <= q <= v * (1 + 1e-12)
    assert program_speed(q, full) == q  # a program value is its own text
    assert speed_text(q, full) == speed_text(v, full)
    assert speed_text(full, full) == "100" and program_speed(full, full) == full


@given(st.floats(0.0, 1.0))
def test_a_written_distance_reads_back_exactly(d: float) -> None:
    q = program_distance(d)
    assert abs(q - d) <= 5e-10 and program_distance(q) == q and distance_text(q) == distance_text(d)


def _touch_program() -> Program:
    return Program(
        0.025,
        A,
        (Move(0.0245, 0.5, False, "approach"), Move(0.026, 0.01, True, "guard")),
        Reaction(1001, (Move(0.0002, 0.008, False, "chamfer"), Move(0.0005, 0.004, False, "chamfer")),
                 Move(0.035, 0.5, True, "bore"), (Move(0.035, 0.5, True, "bore"),)),
    )  # fmt: skip


REALTIME = Timing(0.002, 0.002, False)
VPLUS = Timing(0.002, 0.018, True)


@pytest.mark.parametrize("timing", [REALTIME, VPLUS], ids=["realtime", "vplus"])
def test_a_guarded_program_is_armed_while_its_descent_cruises(timing: Timing) -> None:
    p = _touch_program()
    c = p.command(timing)
    assert isinstance(c, TouchTriggered)
    d = timing.max_delay
    # Armed from the descent's start, at its speed, until the longest delay before it brakes.
    assert c.profile.at(c.arm_from) == pytest.approx((0.0245 - 0.025, 0.01))
    assert c.profile.at(c.arm_until + d)[1] == pytest.approx(0.01)
    assert c.profile.at(c.arm_until + d + 0.01 / A)[1] == pytest.approx(0.0, abs=1e-12)
    # The crossing starts at the guard's speed (under V+, stopping first: REACTI) and ends at the
    # bore's lower speed cap, its moves below where the robot is when they start.
    stop = 0.01**2 / (2 * A) if timing.stops else 0.0
    assert c.crossing.knots[0, 2] == 0.01 and c.crossing.knots[-1, 1] == pytest.approx(stop + 0.0005, abs=1e-15)
    at_rest = c.crossing.knots[:, 2] == 0.0
    assert at_rest.any() == timing.stops
    if timing.stops:
        k = int(np.flatnonzero(at_rest)[0])
        assert c.crossing.knots[k, 0] == pytest.approx(0.01 / A) and c.crossing.knots[k, 1] == pytest.approx(stop)
    assert c.finish_speed == 0.5 and c.target == pytest.approx(0.01)
    assert c.profile.phase_names == ("approach", "guard", "chamfer", "bore", "settle")
    # The cycle is the latest a part can finish: touched at the end of the armed window, reacting
    # the longest delay later, the profile it then follows run to its end.
    assert p.window_start(timing) == c.arm_from
    assert p.cycle_time(timing) == pytest.approx(c.reacted(c.arm_until + d).end_time, rel=1e-12)
    with pytest.raises(ParameterError, match="timing"):
        p.command(None)
