"""Planar dynamics (docs/method.md, "The arm"): the mass matrix against the kinetic energy of the three
bodies, Coriolis and bias torques against Lagrange's equations, the passivity property, joint
accelerations, and the linearised modes against scipy."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg
from _reference import (
    Params,
    bias_torques,
    central_difference,
    mass_matrix,
    mass_matrix_from_energy,
    servo_and_friction,
)
from _strategies import POSE, poses, robots, vectors
from hypothesis import given, settings

import peginsert as pg


@settings(max_examples=60)
@given(robots(), poses())
def test_mass_matrix_is_symmetric_positive_definite(robot: pg.Scara, q: np.ndarray) -> None:
    m = robot.mass_matrix(q)
    assert np.array_equal(m, m.T)
    np.linalg.cholesky(m)  # raises unless positive definite
    assert np.linalg.eigvalsh(m).min() > 0


@settings(max_examples=60)
@given(robots(), poses())
def test_mass_matrix_equals_the_kinetic_energy_of_the_three_bodies(robot: pg.Scara, q: np.ndarray) -> None:
    p = Params.of(robot)
    want = mass_matrix_from_energy(p, q)
    got = robot.mass_matrix(q)
    np.testing.assert_allclose(got, want, rtol=1e-7, atol=1e-8 * np.abs(want).max())
    # And the closed form of docs/method.md, "The arm", to rounding.
    np.testing.assert_allclose(got, mass_matrix(p, q), rtol=1e-14, atol=1e-15)


@settings(max_examples=60)
@given(robots(), poses(), vectors(5.0))
def test_kinetic_energy_quadratic_form(robot: pg.Scara, q: np.ndarray, qd: np.ndarray) -> None:
    from _reference import kinetic_energy

    t = kinetic_energy(Params.of(robot), q, qd)
    assert 0.5 * qd @ robot.mass_matrix(q) @ qd == pytest.approx(t, rel=1e-7, abs=1e-12)


def mass_matrix_rate(robot: pg.Scara, q: np.ndarray, qd: np.ndarray, h: float = 1e-6) -> np.ndarray:
    """dM/dt = sum_k dM/dq_k qd_k, by a central difference of step ``h`` (rad) along the unit
    direction of qd, times |qd|: its error is then in proportion to |qd| (a step of ``h qd``
    would lose every digit to rounding for a tiny qd)."""
    speed = float(np.linalg.norm(qd))
    if speed == 0.0:
        return np.zeros((3, 3))
    u = qd / speed
    return speed * (robot.mass_matrix(q + h * u) - robot.mass_matrix(q - h * u)) / (2 * h)


@settings(max_examples=60)
@given(robots(), poses(), vectors(5.0))
def test_mdot_minus_2c_is_skew_symmetric(robot: pg.Scara, q: np.ndarray, qd: np.ndarray) -> None:
    n = mass_matrix_rate(robot, q, qd) - 2 * robot.coriolis_matrix(q, qd)
    scale = np.abs(robot.mass_matrix(q)).max() * max(np.abs(qd).max(), 1e-3)
    np.testing.assert_allclose(n + n.T, 0.0, atol=1e-7 * scale)


@settings(max_examples=60)
@given(robots(), poses(), vectors(5.0))
def test_coriolis_matrix_times_qd_is_the_bias(robot: pg.Scara, q: np.ndarray, qd: np.ndarray) -> None:
    v = robot.bias_torques(q, qd)
    scale = np.abs(robot.mass_matrix(q)).max() * max(np.abs(qd).max(), 1e-3) ** 2
    np.testing.assert_allclose(robot.coriolis_matrix(q, qd) @ qd, v, rtol=0, atol=1e-13 * scale)
    np.testing.assert_allclose(v, bias_torques(Params.of(robot), q, qd), rtol=0, atol=1e-13 * scale)


@settings(max_examples=60)
@given(robots(), poses(), vectors(5.0))
def test_bias_torques_follow_from_lagranges_equations(robot: pg.Scara, q: np.ndarray, qd: np.ndarray) -> None:
    # d/dt (dT/dqd) - dT/dq = M qdd + V, so V = Mdot qd - 0.5 d/dq (qd^T M(q) qd).
    grad = central_difference(lambda x: np.array([0.5 * qd @ robot.mass_matrix(x) @ qd]), q)[0]
    want = mass_matrix_rate(robot, q, qd) @ qd - grad
    scale = np.abs(robot.mass_matrix(q)).max() * max(np.abs(qd).max(), 1e-3) ** 2
    np.testing.assert_allclose(robot.bias_torques(q, qd), want, rtol=0, atol=1e-7 * scale)


def test_bias_torques_vanish_at_rest_and_with_the_elbow_straight(adept: pg.Scara) -> None:
    assert np.array_equal(adept.bias_torques(POSE, [0.0, 0.0, 0.0]), np.zeros(3))
    assert np.abs(adept.bias_torques([0.4, 0.0, 0.2], [1.0, -2.0, 3.0])).max() < 1e-15
    # The wrist rate never enters V (the wrist body is a spinning point mass on its axis).
    np.testing.assert_array_equal(adept.bias_torques(POSE, [1.0, 0.5, 0.0]), adept.bias_torques(POSE, [1.0, 0.5, 7.0]))


@settings(max_examples=60)
@given(robots(friction=True, integral=True), poses(), vectors(3.0), vectors(0.3), vectors(0.01), vectors(50.0))
def test_joint_acceleration_matches_a_numpy_reimplementation(
    robot: pg.Scara, q: np.ndarray, qd: np.ndarray, dq0: np.ndarray, e: np.ndarray, tau_ext: np.ndarray
) -> None:
    p = Params.of(robot)
    q0 = q + dq0
    want = np.linalg.solve(mass_matrix(p, q), servo_and_friction(p, q, qd, e, q0) + tau_ext - bias_torques(p, q, qd))
    got = robot.joint_acceleration(q, qd, q0, tau_ext, integral=e)
    np.testing.assert_allclose(got, want, rtol=1e-9, atol=1e-9 * np.abs(want).max())


def test_joint_acceleration_integral_defaults_to_zero(adept: pg.Scara) -> None:
    robot = adept.replace(servo_integral=(100.0, 50.0, 1.0))
    args = (POSE, [0.1, -0.2, 0.3], POSE + 0.01, [1.0, 2.0, 0.1])
    np.testing.assert_array_equal(robot.joint_acceleration(*args), robot.joint_acceleration(*args, integral=[0, 0, 0]))
    assert not np.array_equal(robot.joint_acceleration(*args), robot.joint_acceleration(*args, integral=[1, 0, 0]))


@settings(max_examples=60)
@given(robots(), poses())
def test_natural_frequencies_match_the_generalised_eigenproblem(robot: pg.Scara, q: np.ndarray) -> None:
    m = mass_matrix(Params.of(robot), q)
    kp = np.diag(robot.servo_stiffness)
    lam = scipy.linalg.eigh(kp, m, eigvals_only=True)
    want = np.sqrt(lam) / (2 * np.pi)
    got = robot.natural_frequencies(q)
    assert np.all(np.diff(got) >= 0)
    np.testing.assert_allclose(got, want, rtol=1e-9)


@settings(max_examples=60)
@given(robots(friction=True), poses())
def test_modal_damping_ratios_of_mass_normalised_modes(robot: pg.Scara, q: np.ndarray) -> None:
    m = mass_matrix(Params.of(robot), q)
    kp = np.diag(robot.servo_stiffness)
    d = np.diag(np.add(robot.servo_damping, robot.viscous_friction))
    lam, phi = scipy.linalg.eigh(kp, m)  # phi^T M phi = I
    omega = np.sqrt(lam)
    want = np.einsum("ik,ij,jk->k", phi, d, phi) / (2 * omega)
    freq, zeta = robot.natural_modes(q)
    np.testing.assert_allclose(freq, omega / (2 * np.pi), rtol=1e-9)
    # Nearly repeated frequencies leave the mode shapes (and so the ratios) ill-defined.
    gaps = np.diff(omega) / omega[1:]
    if gaps.min() > 1e-3:
        np.testing.assert_allclose(zeta, want, rtol=1e-6, atol=1e-9)


@settings(max_examples=60)
@given(robots(friction=True, integral=True), poses())
def test_fastest_rate_is_the_spectral_radius_of_the_linearised_state_matrix(robot: pg.Scara, q: np.ndarray) -> None:
    m_inv = np.linalg.inv(mass_matrix(Params.of(robot), q))
    k = np.diag(robot.servo_stiffness)
    d = np.diag(
        np.add(robot.servo_damping, robot.viscous_friction) + np.array(robot.coulomb_friction) / robot.friction_velocity
    )
    ki = np.diag(robot.servo_integral)
    z, i3 = np.zeros((3, 3)), np.eye(3)
    # State (q - q0, w, e) with e' = q0 - q.
    a = np.block([[z, i3, z], [-m_inv @ k, -m_inv @ d, m_inv @ ki], [-i3, z, z]])
    if not np.any(robot.servo_integral):
        a = a[:6, :6]
    want = np.abs(np.linalg.eigvals(a)).max()
    assert robot.fastest_rate(q) == pytest.approx(want, rel=1e-7)
