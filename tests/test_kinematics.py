"""Kinematics of the planar SCARA (docs/method.md, "The arm"): forward kinematics, the base- and
hand-frame Jacobians against finite differences, det J_H, the tool compliance and stiffness,
and the elbow singularity."""

from __future__ import annotations

import math

import numpy as np
import pytest
from _reference import Params, central_difference, jacobian_base, rot, tool_pose
from _strategies import POSE, finite, poses, robots, vectors
from hypothesis import given, settings

import peginsert as pg


@settings(max_examples=60)
@given(robots(), poses())
def test_forward_kinematics_matches_the_two_link_formula(robot: pg.Scara, q: np.ndarray) -> None:
    np.testing.assert_allclose(robot.forward_kinematics(q), tool_pose(Params.of(robot), q), rtol=0, atol=1e-14)


@settings(max_examples=60)
@given(robots(), poses())
def test_jacobian_base_is_the_derivative_of_forward_kinematics(robot: pg.Scara, q: np.ndarray) -> None:
    fd = central_difference(robot.forward_kinematics, q)
    np.testing.assert_allclose(robot.jacobian_base(q), fd, rtol=0, atol=1e-8)
    np.testing.assert_allclose(robot.jacobian_base(q), jacobian_base(Params.of(robot), q), rtol=0, atol=1e-14)


def hand_frame_jacobian_fd(robot: pg.Scara, q: np.ndarray) -> np.ndarray:
    """J_H by finite differences: the tool-point velocity is R(phi)^T times the base velocity,
    with phi = q1 + q2 + q4 taken at q (the hand frame's orientation at the instant)."""
    j0 = central_difference(robot.forward_kinematics, q)
    phi = float(q.sum())
    return np.vstack([rot(phi).T @ j0[:2], j0[2:]])


@settings(max_examples=60)
@given(robots(), poses())
def test_jacobian_hand_matches_finite_differences_in_the_hand_frame(robot: pg.Scara, q: np.ndarray) -> None:
    np.testing.assert_allclose(robot.jacobian_hand(q), hand_frame_jacobian_fd(robot, q), rtol=0, atol=1e-8)


@settings(max_examples=60)
@given(robots(), poses(), finite(-3.0, 3.0))
def test_jacobian_hand_does_not_depend_on_theta1(robot: pg.Scara, q: np.ndarray, theta1: float) -> None:
    moved = np.array([theta1, q[1], q[2]])
    np.testing.assert_allclose(robot.jacobian_hand(moved), robot.jacobian_hand(q), rtol=0, atol=1e-14)


@settings(max_examples=60)
@given(robots(), poses())
def test_det_jacobian_hand_is_a1_a2_sin_theta2(robot: pg.Scara, q: np.ndarray) -> None:
    a1, a2 = robot.link_lengths
    want = a1 * a2 * math.sin(q[1])
    assert np.linalg.det(robot.jacobian_hand(q)) == pytest.approx(want, abs=1e-13)
    assert np.linalg.det(robot.jacobian_base(q)) == pytest.approx(want, abs=1e-13)


@settings(max_examples=60)
@given(robots(), poses(), vectors(1.0), vectors(100.0))
def test_virtual_work_tau_dot_qd_equals_force_dot_hand_velocity(
    robot: pg.Scara, q: np.ndarray, qd: np.ndarray, wrench: np.ndarray
) -> None:
    # tau = J_H^T F_H (eq 8) does the same work as F_H on the tool moving at v_H, the hand-frame
    # velocity measured independently (finite differences of forward kinematics, rotated).
    tau = robot.jacobian_hand(q).T @ wrench
    v_hand = hand_frame_jacobian_fd(robot, q) @ qd
    scale = np.abs(wrench).sum() * np.abs(qd).sum()
    assert tau @ qd == pytest.approx(wrench @ v_hand, abs=1e-7 * max(scale, 1.0))


@settings(max_examples=60)
@given(robots(), poses())
def test_compliance_hand_is_j_kp_inverse_jt(robot: pg.Scara, q: np.ndarray) -> None:
    j = hand_frame_jacobian_fd(robot, q)
    want = j @ np.diag(1.0 / np.array(robot.servo_stiffness)) @ j.T
    got = robot.compliance_hand(q)
    np.testing.assert_allclose(got, got.T, rtol=0, atol=0)
    np.testing.assert_allclose(got, want, rtol=1e-6, atol=1e-9 * np.abs(want).max())
    # Positive semi-definite everywhere; definite away from the elbow singularity.
    eig = np.linalg.eigvalsh(got)
    assert eig.min() >= -1e-15 * eig.max()
    if abs(math.sin(q[1])) > 1e-3:
        assert eig.min() > 0


@settings(max_examples=60)
@given(robots(), poses(min_abs_sin2=0.05))
def test_stiffness_hand_is_the_inverse_of_compliance(robot: pg.Scara, q: np.ndarray) -> None:
    k = robot.stiffness_hand(q)
    c = robot.compliance_hand(q)
    np.testing.assert_allclose(k @ c, np.eye(3), rtol=0, atol=1e-9 / abs(math.sin(q[1])) ** 2)
    np.testing.assert_allclose(k, k.T, rtol=1e-12, atol=1e-12 * np.abs(k).max())
    # And it equals J_H^-T Kp J_H^-1 built from the finite-difference Jacobian.
    j_inv = np.linalg.inv(hand_frame_jacobian_fd(robot, q))
    want = j_inv.T @ np.diag(robot.servo_stiffness) @ j_inv
    np.testing.assert_allclose(k, want, rtol=1e-5, atol=1e-7 * np.abs(want).max())


@pytest.mark.parametrize("theta2", [0.0, 0.009, -0.0099, math.pi, math.pi - 0.005, -math.pi + 1e-3])
def test_stiffness_hand_refuses_the_elbow_singularity(adept: pg.Scara, theta2: float) -> None:
    q = [0.2, theta2, -0.4]
    with pytest.raises(pg.SingularPoseError) as info:
        adept.stiffness_hand(q)
    err = info.value
    assert isinstance(err, pg.PeginsertError)
    assert err.field == "q[1] (theta2)"
    assert err.value == theta2
    assert "0.01" in err.allowed and "sin(theta2)" in err.allowed
    assert "q[1] (theta2)" in str(err) and "singularity" in str(err)
    # Compliance exists there; it is only its inverse that does not.
    assert np.all(np.isfinite(adept.compliance_hand(q)))


@pytest.mark.parametrize("theta2", [0.0101, -0.0101, math.pi - 0.0101])
def test_stiffness_hand_is_defined_just_outside_the_guard(adept: pg.Scara, theta2: float) -> None:
    k = adept.stiffness_hand([0.2, theta2, -0.4])
    assert np.all(np.isfinite(k))


def test_small_deflection_is_j_h_times_joint_deviation(adept: pg.Scara) -> None:
    # Eq 10: dX_H = J_H (theta - theta0) for small deviations, with dX_H the tool displacement
    # expressed in the hand frame at theta0.
    q0 = POSE
    p0 = adept.forward_kinematics(q0)
    for scale in (1e-3, 1e-4):
        dq = scale * np.array([0.7, -0.4, 0.9])
        p = adept.forward_kinematics(q0 + dq)
        dx_hand = np.concatenate([rot(p0[2]).T @ (p[:2] - p0[:2]), [p[2] - p0[2]]])
        err = np.abs(dx_hand - adept.jacobian_hand(q0) @ dq).max()
        assert err < 2.0 * scale**2, (scale, err)
