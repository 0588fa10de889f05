"""The step-wrench response (eqs 8-10, batched RK4 in the Rust core): energy conservation,
fourth-order convergence, agreement with scipy's DOP853 on an independent right-hand side, the
deflection outputs, the static limit, bit-for-bit reproducibility (batch vs single, thread
counts, SIMD instruction sets), statuses and sampling."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest
from _reference import Params, mass_matrix, rhs, rot, tool_pose
from _strategies import POSE, poses, resolving_dt, robots, vectors
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from scipy.integrate import solve_ivp

import peginsert as pg
from peginsert import _core

FIELDS = ("q", "qd", "deflection", "deflection_rate")
WRENCH = np.array([30.0, -20.0, 2.0])


def total_energy(robot: pg.Scara, q0: np.ndarray, wrench: np.ndarray, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
    """0.5 qd^T M qd + 0.5 sum Kp (q - q0)^2 - F . (p(q) - p(q0)) - tau_z (phi - phi0) per
    sample: the energy of the undamped arm under a constant base-frame wrench (whose potential
    is -F . p)."""
    p = Params.of(robot)
    kinetic = np.array([0.5 * w @ mass_matrix(p, x) @ w for x, w in zip(q, qd)])
    servo = 0.5 * np.sum(np.array(robot.servo_stiffness) * (q - q0) ** 2, axis=1)
    pose = np.array([tool_pose(p, x) for x in q])
    work = (pose - tool_pose(p, q0)) @ wrench
    return kinetic + servo - work


def undamped(robot: pg.Scara) -> pg.Scara:
    return robot.replace(servo_damping=(0.0, 0.0, 0.0), viscous_friction=(0.0, 0.0, 0.0), coulomb_friction=(0.0,) * 3)


# --- energy and convergence -------------------------------------------------------------------


@pytest.mark.parametrize(
    "q0, wrench",
    [(POSE, WRENCH), (np.array([-1.0, -2.0, 2.5]), np.array([-60.0, 10.0, -4.0]))],
)
def test_energy_is_conserved_to_rk4_accuracy(adept: pg.Scara, q0: np.ndarray, wrench: np.ndarray) -> None:
    robot = undamped(adept)
    rate = robot.fastest_rate(q0)
    drift = []
    for dt in (0.15 / rate, 0.075 / rate):
        res = pg.simulate_response(robot, q0, wrench, duration=0.5, dt=dt, wrench_frame="base")
        assert res.ok
        e = total_energy(robot, q0, wrench, res.q, res.qd)
        # The energy sloshes between kinetic and potential; the total stays put.
        swing = np.ptp(0.5 * np.sum(np.array(robot.servo_stiffness) * (res.q - q0) ** 2, axis=1))
        assert swing > 0
        drift.append(np.abs(e - e[0]).max() / swing)
    assert drift[0] < 1e-4, drift
    # RK4: the drift shrinks at least 2^4 = 16 times when dt halves (about 2^5 here, as its energy
    # error on a near-linear oscillator is O(dt^5) per unit time).
    order = np.log2(drift[0] / drift[1])
    assert 3.5 < order < 5.5, (drift, order)


@settings(max_examples=20)
@given(robots(), poses(), vectors(40.0))
def test_energy_is_conserved_on_random_robots(robot: pg.Scara, q0: np.ndarray, wrench: np.ndarray) -> None:
    robot = undamped(robot)
    dt = 0.05 / robot.fastest_rate(q0)
    res = pg.simulate_response(robot, q0, wrench, duration=0.2, dt=dt, wrench_frame="base", sample_every=10)
    # An undamped swing may reach a joint's limit (twice the static deflection from a pose near
    # it): the run then stops there, and energy is not the question.
    assume(res.status is not pg.Status.JOINT_LIMIT)
    assert res.ok
    e = total_energy(robot, q0, wrench, res.q, res.qd)
    swing = np.ptp(0.5 * np.sum(np.array(robot.servo_stiffness) * (res.q - q0) ** 2, axis=1))
    assert np.abs(e - e[0]).max() <= 1e-5 * swing + 1e-15


@pytest.mark.parametrize("frame", ["hand", "base"])
def test_rk4_converges_with_order_four(adept: pg.Scara, frame: str) -> None:
    dt, duration = 2e-3, 0.2
    ref = pg.simulate_response(adept, POSE, WRENCH, duration=duration, dt=dt / 16, wrench_frame=frame, sample_every=16)
    errors = []
    for k in (1, 2):
        res = pg.simulate_response(
            adept, POSE, WRENCH, duration=duration, dt=dt / k, wrench_frame=frame, sample_every=k
        )
        np.testing.assert_allclose(res.t, ref.t, rtol=1e-12)
        errors.append(
            max(np.abs(getattr(res, f) - getattr(ref, f)).max() / np.abs(getattr(ref, f)).max() for f in FIELDS)
        )
    order = np.log2(errors[0] / errors[1])
    assert 3.5 < order < 4.5, (errors, order)


# --- agreement with an independent integrator --------------------------------------------------


def solve_reference(robot: pg.Scara, q0: np.ndarray, wrench: np.ndarray, frame: str, t: np.ndarray) -> np.ndarray:
    y0 = np.concatenate([q0, np.zeros(6)])
    sol = solve_ivp(
        rhs(Params.of(robot), q0, wrench, frame), (0.0, t[-1]), y0, method="DOP853", rtol=1e-11, atol=1e-14, t_eval=t
    )
    assert sol.success, sol.message
    return sol.y.T


@settings(max_examples=40)
@given(
    robots(friction=True, integral=True) | robots(),
    poses(),
    # Not vanishingly small: the reference's absolute tolerance (1e-14) must sit far below the
    # deflection.
    vectors(50.0).map(lambda f: f * np.array([1.0, 1.0, 0.05])).filter(lambda f: np.abs(f).max() >= 0.5),
    st.sampled_from(["hand", "base"]),
)
def test_agrees_with_scipy_dop853(robot: pg.Scara, q0: np.ndarray, wrench: np.ndarray, frame: str) -> None:
    dt = resolving_dt(robot, q0, 0.03)
    res = pg.simulate_response(robot, q0, wrench, duration=0.15, dt=dt, wrench_frame=frame, sample_every=25)
    assert res.ok
    y = solve_reference(robot, q0, wrench, frame, res.t)
    q, qd = y[:, :3], y[:, 3:6]
    # Floors at rounding level: at a singular pose a wrench along the arm does no work, and the
    # deflection is exactly zero in the package but rounding noise (~1e-17) in the reference.
    q_scale = max(np.abs(q - q0).max(), 1e-7)
    qd_scale = max(np.abs(qd).max(), 1e-4)
    # RK4 at |lambda| dt = 0.03 over up to ~50 periods of an undamped mode: ~1e-6 relative.
    np.testing.assert_allclose(res.q - q0, q - q0, rtol=0, atol=1e-5 * q_scale)
    np.testing.assert_allclose(res.qd, qd, rtol=0, atol=1e-5 * qd_scale)
    # The deflection is the forward-kinematics displacement in the hand frame at q0.
    p = Params.of(robot)
    p0 = tool_pose(p, q0)
    d = np.array([np.concatenate([rot(p0[2]).T @ (tool_pose(p, x)[:2] - p0[:2]), [x.sum() - p0[2]]]) for x in q])
    np.testing.assert_allclose(res.deflection, d, rtol=0, atol=1e-5 * max(np.abs(d).max(), 1e-7))


@pytest.mark.parametrize("frame", ["hand", "base"])
def test_agrees_with_scipy_dop853_on_the_default_robot_tightly(adept: pg.Scara, frame: str) -> None:
    res = pg.simulate_response(adept, POSE, WRENCH, duration=0.3, dt=1e-4, wrench_frame=frame, sample_every=50)
    y = solve_reference(adept, POSE, WRENCH, frame, res.t)
    np.testing.assert_allclose(res.q, y[:, :3], rtol=0, atol=1e-10)
    np.testing.assert_allclose(res.qd, y[:, 3:6], rtol=0, atol=1e-8)


def test_hand_and_base_frames_differ_only_by_the_rotation_at_the_start(adept: pg.Scara) -> None:
    # A hand-frame wrench turns with the tool: at t = 0 it equals the base-frame wrench
    # R(phi0) F_H, and the two responses agree to first order in the (small) deflection.
    phi0 = POSE.sum()
    world = np.concatenate([rot(phi0) @ WRENCH[:2], WRENCH[2:]])
    hand = pg.simulate_response(adept, POSE, WRENCH, duration=0.05, wrench_frame="hand")
    base = pg.simulate_response(adept, POSE, world, duration=0.05, wrench_frame="base")
    np.testing.assert_allclose(hand.qd[:2], base.qd[:2], rtol=1e-6, atol=1e-12)
    peak = np.abs(hand.deflection).max()
    assert 0 < np.abs(hand.deflection - base.deflection).max() < 0.05 * peak


# --- the outputs -------------------------------------------------------------------------------


@pytest.mark.parametrize("frame", ["hand", "base"])
def test_deflection_is_forward_kinematics_in_the_hand_frame_at_q0(adept: pg.Scara, frame: str) -> None:
    q0 = np.array([-0.6, 1.9, 1.4])
    res = pg.simulate_response(adept, q0, [-40.0, 25.0, 3.0], duration=0.1, wrench_frame=frame, sample_every=7)
    p0 = adept.forward_kinematics(q0)
    r0 = rot(p0[2])
    for q, qd, d, v in zip(res.q, res.qd, res.deflection, res.deflection_rate):
        p = adept.forward_kinematics(q)
        np.testing.assert_allclose(d[:2], r0.T @ (p[:2] - p0[:2]), rtol=0, atol=1e-15)
        assert d[2] == pytest.approx(p[2] - p0[2], abs=1e-15)
        np.testing.assert_allclose(
            v, np.vstack([r0.T @ adept.jacobian_base(q)[:2], [1, 1, 1]]) @ qd, rtol=0, atol=1e-14
        )
    assert np.abs(res.deflection).max() > 1e-4


def test_zero_wrench_keeps_the_arm_exactly_at_rest(adept: pg.Scara) -> None:
    res = pg.simulate_response(adept, POSE, [0.0, 0.0, 0.0], duration=0.05)
    assert res.ok
    assert np.array_equal(res.q, np.broadcast_to(POSE, res.q.shape))
    for f in ("qd", "deflection", "deflection_rate"):
        assert np.array_equal(getattr(res, f), np.zeros_like(getattr(res, f)))


def test_static_deflection_is_compliance_times_wrench_to_first_order(adept: pg.Scara) -> None:
    c = adept.compliance_hand(POSE)
    scales = np.array([1.0, 0.1, 0.01])
    batch = pg.simulate_response_batch(
        adept, np.tile(POSE, (3, 1)), scales[:, None] * WRENCH, duration=2.0, dt=2e-4, sample_every=100
    )
    assert batch.ok.all()
    rel = []
    for i, s in enumerate(scales):
        want = c @ (s * WRENCH)
        final = batch.deflection[i, -1]
        # Settled: the last two samples (0.02 s apart) agree far below the deflection.
        assert np.abs(final - batch.deflection[i, -2]).max() < 1e-5 * np.abs(want).max()
        rel.append(np.linalg.norm(final - want) / np.linalg.norm(want))
    assert rel[0] < 1e-2
    # The error is second order in F, so relative to C F it shrinks in proportion to F.
    for a, b in zip(rel, rel[1:]):
        assert 7 < a / b < 13, rel


def test_response_properties(adept: pg.Scara) -> None:
    res = pg.simulate_response(adept, POSE, WRENCH, duration=0.3, sample_every=10)
    assert isinstance(res.status, pg.Status) and res.status is pg.Status.OK and res.ok
    n = res.t.size
    assert res.q.shape == res.qd.shape == res.deflection.shape == res.deflection_rate.shape == (n, 3)
    i = np.argmax(np.abs(res.deflection), axis=0)
    np.testing.assert_array_equal(res.peak_deflection, res.deflection[i, [0, 1, 2]])
    np.testing.assert_array_equal(res.final_deflection, res.deflection[-1])
    # The step response overshoots (the servo is under-damped).
    assert np.all(np.abs(res.peak_deflection) > np.abs(res.final_deflection))


# --- reproducibility ---------------------------------------------------------------------------


def random_cases(n: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    q0s = rng.uniform([-2.0, -2.4, -4.0], [2.0, 2.4, 4.0], size=(n, 3))
    wrenches = rng.uniform(-60.0, 60.0, size=(n, 3)) * [1.0, 1.0, 0.1]
    if n > 3:
        # A case that leaves its joint range part-way (theta4 pushed past +277 deg).
        q0s[2] = [0.0, 1.5, 4.5]
        wrenches[2] = [0.0, 0.0, 200.0]
    return q0s, wrenches


def same_bits(a: np.ndarray, b: np.ndarray) -> bool:
    return a.dtype == b.dtype and a.shape == b.shape and a.tobytes() == b.tobytes()


@pytest.mark.parametrize("n", [1, 7, 8, 9, 13, 17])
@pytest.mark.parametrize("threads", [1, 2])
def test_batch_equals_a_loop_of_single_runs_bit_for_bit(adept: pg.Scara, n: int, threads: int) -> None:
    q0s, wrenches = random_cases(n, seed=n)
    kw: dict = dict(duration=0.04, dt=1e-4, sample_every=3)
    batch = pg.simulate_response_batch(adept, q0s, wrenches, threads=threads, **kw)
    assert len(batch) == n and batch.status.shape == (n,) and batch.status.dtype == np.uint8
    if n > 3:
        assert batch.status[2] == pg.Status.JOINT_LIMIT
    for i in range(n):
        one = pg.simulate_response(adept, q0s[i], wrenches[i], **kw)
        assert one.status == batch.status[i]
        assert same_bits(one.t, batch.t)
        for f in FIELDS:
            got, want = getattr(batch, f)[i], getattr(one, f)
            assert np.array_equal(got, want, equal_nan=True), (i, f)
            assert same_bits(np.ascontiguousarray(got), want), (i, f)
        # And the batch's own view of case i.
        assert batch[i].status == one.status


def test_results_do_not_depend_on_thread_count_or_batch_order(adept: pg.Scara) -> None:
    q0s, wrenches = random_cases(21, seed=5)
    kw: dict = dict(duration=0.03, dt=1e-4, wrench_frame="base")
    runs = [pg.simulate_response_batch(adept, q0s, wrenches, threads=t, **kw) for t in (None, 1, 2)]
    perm = np.random.default_rng(0).permutation(21)
    shuffled = pg.simulate_response_batch(adept, q0s[perm], wrenches[perm], threads=2, **kw)
    for f in (*FIELDS, "status"):
        for r in runs[1:]:
            assert same_bits(getattr(runs[0], f), getattr(r, f)), f
        assert same_bits(np.ascontiguousarray(getattr(runs[0], f)[perm]), getattr(shuffled, f)), f


def test_mixed_statuses_in_one_batch(adept: pg.Scara) -> None:
    # dt = 2.8 ms resolves the arm with the elbow bent but not with it straight (the fastest
    # mode is stiffer there); the coarse case is not run, and the others are unaffected.
    dt = 2.8e-3
    assert adept.fastest_rate([0, 1.57, 0]) * dt <= _core.MAX_RATE_DT < adept.fastest_rate([0, 0, 0]) * dt
    q0s = np.array([[0.0, 1.57, 0.0], [0.0, 0.0, 0.0], [0.0, 1.5, 4.5], [0.3, -1.2, 0.4]])
    wrenches = np.array([[10.0, 0.0, 0.0], [10.0, 0.0, 0.0], [0.0, 0.0, 200.0], [0.0, 5.0, 0.1]])
    batch = pg.simulate_response_batch(adept, q0s, wrenches, duration=0.3, dt=dt)
    assert batch.status.tolist() == [pg.Status.OK, pg.Status.DT_TOO_COARSE, pg.Status.JOINT_LIMIT, pg.Status.OK]
    np.testing.assert_array_equal(batch.ok, [True, False, False, True])
    for i in (0, 3):
        alone = pg.simulate_response(adept, q0s[i], wrenches[i], duration=0.3, dt=dt)
        assert same_bits(np.ascontiguousarray(batch.q[i]), alone.q)


def test_empty_batch(adept: pg.Scara) -> None:
    batch = pg.simulate_response_batch(adept, np.zeros((0, 3)), np.zeros((0, 3)), duration=0.01, dt=1e-3)
    assert len(batch) == 0
    assert batch.q.shape == (0, 11, 3) and batch.t.shape == (11,)


SIMD_SCRIPT = textwrap.dedent(
    """
    import sys
    import numpy as np
    import peginsert as pg
    from peginsert import _core
    inputs = np.load(sys.argv[1])
    robot = pg.Scara.adept_one().replace(servo_integral=(50.0, 20.0, 0.5), coulomb_friction=(0.5, 0.2, 0.01),
                                         friction_velocity=1.0)
    out = {"isa": np.array(_core.simd_isa())}
    for frame in ("hand", "base"):
        b = pg.simulate_response_batch(robot, inputs["q0s"], inputs["wrenches"], duration=0.02, dt=1e-4,
                                       wrench_frame=frame, sample_every=4, threads=1)
        for f in ("q", "qd", "deflection", "deflection_rate", "status"):
            out[frame + "_" + f] = getattr(b, f)
    np.savez(sys.argv[2], **out)
    """
)


def run_with_simd(tmp_path: Path, isa: str | None) -> dict[str, np.ndarray]:
    inputs = tmp_path / "inputs.npz"
    if not inputs.exists():
        q0s, wrenches = random_cases(11, seed=11)
        np.savez(inputs, q0s=q0s, wrenches=wrenches)
    script = tmp_path / "simd.py"
    script.write_text(SIMD_SCRIPT)
    output = tmp_path / f"out-{isa}.npz"
    env = {k: v for k, v in os.environ.items() if k != "PEGINSERT_SIMD"}
    if isa is not None:
        env["PEGINSERT_SIMD"] = isa
    subprocess.run([sys.executable, str(script), str(inputs), str(output)], env=env, check=True, timeout=300)
    with np.load(output) as data:
        return {k: data[k] for k in data.files}


def test_results_are_identical_on_every_simd_instruction_set(tmp_path: Path) -> None:
    default = run_with_simd(tmp_path, None)
    portable = run_with_simd(tmp_path, "portable")
    avx2 = run_with_simd(tmp_path, "avx2")
    assert str(portable["isa"]) == "portable"
    best = str(default["isa"])
    assert best in ("portable", "avx2", "avx512")
    assert str(avx2["isa"]) == ("portable" if best == "portable" else "avx2")
    assert (default["hand_status"] == pg.Status.JOINT_LIMIT).sum() == 1
    for key in default:
        if key != "isa":
            assert same_bits(default[key], portable[key]), key
            assert same_bits(default[key], avx2[key]), key


def test_select_simd_isa_in_process_gives_the_same_bits(adept: pg.Scara) -> None:
    q0s, wrenches = random_cases(9, seed=9)
    before = _core.simd_isa()
    try:
        runs = {}
        for isa in ("portable", "avx2", "avx512", "auto"):
            chosen = _core.select_simd_isa(isa)
            assert chosen == _core.simd_isa()
            runs[chosen] = pg.simulate_response_batch(adept, q0s, wrenches, duration=0.01, dt=1e-4, threads=1)
        assert "portable" in runs
    finally:
        _core.select_simd_isa(before)
    first = next(iter(runs.values()))
    for r in runs.values():
        for f in (*FIELDS, "status"):
            assert same_bits(getattr(first, f), getattr(r, f)), f


# --- statuses ----------------------------------------------------------------------------------


def test_dt_too_coarse_runs_nothing(adept: pg.Scara) -> None:
    dt = 0.01
    assert adept.fastest_rate(POSE) * dt > _core.MAX_RATE_DT
    res = pg.simulate_response(adept, POSE, WRENCH, duration=0.2, dt=dt)
    assert res.status is pg.Status.DT_TOO_COARSE and not res.ok
    np.testing.assert_allclose(res.t, np.arange(21) * dt, rtol=1e-15)
    for f in FIELDS:
        assert np.isnan(getattr(res, f)).all(), f
    # The summaries say "no value" rather than raising.
    assert np.isnan(res.peak_deflection).all() and res.peak_deflection.shape == (3,)
    assert np.isnan(res.final_deflection).all()


def test_summaries_of_a_run_that_failed_part_way(adept: pg.Scara) -> None:
    res = pg.simulate_response(adept, [0.0, 1.5, 4.5], [0.0, 0.0, 200.0], duration=0.1)
    assert res.status is pg.Status.JOINT_LIMIT
    valid = ~np.isnan(res.deflection[:, 0])
    i = np.argmax(np.abs(res.deflection[valid]), axis=0)
    np.testing.assert_array_equal(res.peak_deflection, res.deflection[valid][i, [0, 1, 2]])
    assert np.isnan(res.final_deflection).all()


def test_dt_at_the_resolution_limit(adept: pg.Scara) -> None:
    limit = _core.MAX_RATE_DT / adept.fastest_rate(POSE)
    ok = pg.simulate_response(adept, POSE, WRENCH, duration=0.05, dt=limit * 0.999)
    coarse = pg.simulate_response(adept, POSE, WRENCH, duration=0.05, dt=limit * 1.001)
    assert ok.status is pg.Status.OK and np.isfinite(ok.q).all()
    assert coarse.status is pg.Status.DT_TOO_COARSE


def check_failure_part_way(robot: pg.Scara, q0: list[float], wrench: list[float], dt: float = 1e-4) -> int:
    """The samples are valid up to some step k and NaN from it on; the valid part equals, bit for
    bit, a run stopped just before the failure. Returns k."""
    res = pg.simulate_response(robot, q0, wrench, duration=0.3, dt=dt)
    bad = np.isnan(res.q).any(axis=1)
    assert bad.any() and not bad[0]
    k = int(np.argmax(bad))
    for f in FIELDS:
        a = getattr(res, f)
        assert np.isfinite(a[:k]).all() and np.isnan(a[k:]).all(), f
    before = pg.simulate_response(robot, q0, wrench, duration=(k - 1) * dt, dt=dt)
    assert before.ok and before.t.size == k
    for f in FIELDS:
        assert same_bits(getattr(res, f)[:k], getattr(before, f)), f
    return k


@pytest.mark.parametrize(
    "q0, wrench, joint",
    [
        ([0.0, 1.5, 4.5], [0.0, 0.0, 200.0], 2),  # the wrist pushed past +277 deg
        ([0.0, 2.4, 0.0], [0.0, 3000.0, 0.0], 1),  # the elbow pushed past +147 deg
    ],
)
def test_joint_limit(adept: pg.Scara, q0: list[float], wrench: list[float], joint: int) -> None:
    res = pg.simulate_response(adept, q0, wrench, duration=0.3)
    assert res.status is pg.Status.JOINT_LIMIT
    k = check_failure_part_way(adept, q0, wrench)
    lo, hi = adept.joint_limits[joint]
    last = res.q[k - 1, joint]
    assert lo <= last <= hi and hi - last < 0.05  # it was about to leave the range


def test_diverged_when_a_joint_swings_half_a_turn(adept: pg.Scara) -> None:
    # Joint ranges wide enough that no limit is hit: a 2000 N m yaw torque drives the wrist more
    # than pi from its setpoint (its servo holds 300 N m/rad).
    robot = adept.replace(joint_limits=((-10.0, 10.0),) * 3)
    q0, wrench = [0.0, 1.5, 0.0], [0.0, 0.0, 2000.0]
    res = pg.simulate_response(robot, q0, wrench, duration=0.3)
    assert res.status is pg.Status.DIVERGED
    k = check_failure_part_way(robot, q0, wrench)
    assert np.pi - 0.5 < res.q[k - 1, 2] - q0[2] <= np.pi
    # With the default (Adept One) ranges, from a setpoint 2 rad below the wrist's upper limit,
    # the same push meets the limit before it swings half a turn.
    assert pg.simulate_response(adept, [0.0, 1.5, 2.8], wrench, duration=0.3).status is pg.Status.JOINT_LIMIT


# --- sampling ----------------------------------------------------------------------------------


@pytest.mark.parametrize("k", [1, 2, 3, 7, 50, 499, 500, 10_000])
def test_sampling_picks_steps_of_the_full_run_bit_for_bit(adept: pg.Scara, k: int) -> None:
    dt, n_steps = 1e-4, 500
    full = pg.simulate_response(adept, POSE, WRENCH, duration=n_steps * dt, dt=dt)
    assert full.t.size == n_steps + 1
    res = pg.simulate_response(adept, POSE, WRENCH, duration=n_steps * dt, dt=dt, sample_every=k)
    steps = list(range(0, n_steps + 1, k))
    if steps[-1] != n_steps:
        steps.append(n_steps)
    assert same_bits(res.t, np.array(steps) * dt)
    assert same_bits(res.t, full.t[steps])
    for f in FIELDS:
        assert same_bits(getattr(res, f), np.ascontiguousarray(getattr(full, f)[steps])), f


@pytest.mark.parametrize(
    "duration, dt, n_steps",
    [(0.05, 1e-4, 500), (0.00105, 1e-4, 11), (0.001, 3e-4, 4), (1e-6, 1e-4, 1), (0.3, 0.1, 3)],
)
def test_time_grid_covers_the_duration(adept: pg.Scara, duration: float, dt: float, n_steps: int) -> None:
    res = pg.simulate_response(adept, POSE, WRENCH, duration=duration, dt=dt)
    assert res.t.size == n_steps + 1
    assert res.t[0] == 0.0 and res.t[-1] == n_steps * dt
    assert res.t[-1] >= duration * (1 - 1e-9) and res.t[-1] - dt < duration
