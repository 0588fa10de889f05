"""Slow, independent numpy reimplementations of the robot model (docs/method.md, "The arm"), used as
references by the tests. Nothing here calls the package's numerics: only the robot's parameters
are read from it.

Bodies (all turning about vertical axes, so gravity does no work in the plane):
link 1 (m1, COM at r1 from joint 1, inertia I1 about its COM), link 2 (m2, COM at r2 from
joint 2, I2), and the wrist body on the wrist axis at a2 from joint 2 (point mass m4 with spin
inertia I4).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

F64 = NDArray[np.float64]


@dataclass(frozen=True)
class Params:
    a1: float
    a2: float
    m1: float
    m2: float
    m4: float
    r1: float
    r2: float
    i1: float
    i2: float
    i4: float
    kp: F64
    kd: F64
    ki: F64
    fc: F64
    fv: F64
    eps: float

    @classmethod
    def of(cls, robot: Any) -> Params:
        a1, a2 = robot.link_lengths
        m1, m2, m4 = robot.masses
        r1, r2 = robot.com_distances
        i1, i2, i4 = robot.inertias
        return cls(
            a1,
            a2,
            m1,
            m2,
            m4,
            r1,
            r2,
            i1,
            i2,
            i4,
            np.array(robot.servo_stiffness),
            np.array(robot.servo_damping),
            np.array(robot.servo_integral),
            np.array(robot.coulomb_friction),
            np.array(robot.viscous_friction),
            robot.friction_velocity,
        )


def rot(phi: float) -> F64:
    """Planar rotation by phi."""
    c, s = np.cos(phi), np.sin(phi)
    return np.array([[c, -s], [s, c]])


def tool_pose(p: Params, q: F64) -> F64:
    """(x, y, phi) of the tool in the base frame."""
    x = p.a1 * np.cos(q[0]) + p.a2 * np.cos(q[0] + q[1])
    y = p.a1 * np.sin(q[0]) + p.a2 * np.sin(q[0] + q[1])
    return np.array([x, y, q[0] + q[1] + q[2]])


def jacobian_base(p: Params, q: F64) -> F64:
    """Analytic J_0 (derived by hand from tool_pose)."""
    s1, c1 = np.sin(q[0]), np.cos(q[0])
    s12, c12 = np.sin(q[0] + q[1]), np.cos(q[0] + q[1])
    return np.array(
        [[-p.a1 * s1 - p.a2 * s12, -p.a2 * s12, 0.0], [p.a1 * c1 + p.a2 * c12, p.a2 * c12, 0.0], [1.0, 1.0, 1.0]]
    )


def central_difference(f: Callable[[F64], F64], x: F64, h: float = 1e-6) -> F64:
    """d f / d x by central differences, columns per component of x."""
    x = np.asarray(x, dtype=float)
    cols = []
    for j in range(x.size):
        e = np.zeros_like(x)
        e[j] = h
        cols.append((np.asarray(f(x + e)) - np.asarray(f(x - e))) / (2 * h))
    return np.stack(cols, axis=-1)


def body_points(p: Params, q: F64) -> tuple[F64, F64, F64]:
    """Planar positions of the COMs of link 1, link 2, and the wrist body."""
    e1 = np.array([np.cos(q[0]), np.sin(q[0])])
    e12 = np.array([np.cos(q[0] + q[1]), np.sin(q[0] + q[1])])
    return p.r1 * e1, p.a1 * e1 + p.r2 * e12, p.a1 * e1 + p.a2 * e12


def kinetic_energy(p: Params, q: F64, qd: F64, h: float = 1e-6) -> float:
    """0.5 sum (m |v_c|^2 + I w^2) over the three bodies, with the COM velocities from central
    differences of the body positions along qd (the positions are smooth, so this is accurate
    to O(h^2))."""
    qd = np.asarray(qd, dtype=float)
    plus, minus = body_points(p, q + h * qd), body_points(p, q - h * qd)
    v = [(a - b) / (2 * h) for a, b in zip(plus, minus)]
    w1, w12, w124 = qd[0], qd[0] + qd[1], qd[0] + qd[1] + qd[2]
    return 0.5 * (
        p.m1 * v[0] @ v[0] + p.i1 * w1**2 + p.m2 * v[1] @ v[1] + p.i2 * w12**2 + p.m4 * v[2] @ v[2] + p.i4 * w124**2
    )


def mass_matrix_from_energy(p: Params, q: F64) -> F64:
    """M from the kinetic energy by polarisation: T(qd) = 0.5 qd^T M qd, so
    M_ij = T(e_i + e_j) - T(e_i) - T(e_j) for i != j and M_ii = 2 T(e_i)."""
    eye = np.eye(3)
    t = [kinetic_energy(p, q, eye[i]) for i in range(3)]
    m = np.empty((3, 3))
    for i in range(3):
        m[i, i] = 2 * t[i]
        for j in range(i + 1, 3):
            m[i, j] = m[j, i] = kinetic_energy(p, q, eye[i] + eye[j]) - t[i] - t[j]
    return m


def mass_matrix(p: Params, q: F64) -> F64:
    """M in the closed form of docs/method.md, "The arm"."""
    big_a1 = p.i1 + p.m1 * p.r1**2 + (p.m2 + p.m4) * p.a1**2
    big_a2 = p.i2 + p.m2 * p.r2**2 + p.m4 * p.a2**2
    b = p.a1 * (p.m2 * p.r2 + p.m4 * p.a2) * np.cos(q[1])
    i4 = p.i4
    return np.array(
        [[big_a1 + big_a2 + 2 * b + i4, big_a2 + b + i4, i4], [big_a2 + b + i4, big_a2 + i4, i4], [i4, i4, i4]]
    )


def bias_torques(p: Params, q: F64, w: F64) -> F64:
    """V of docs/method.md, "The arm"."""
    beta = p.a1 * (p.m2 * p.r2 + p.m4 * p.a2)
    s2 = np.sin(q[1])
    return np.array([-beta * s2 * (2 * w[0] * w[1] + w[1] ** 2), beta * s2 * w[0] ** 2, 0.0])


def servo_and_friction(p: Params, q: F64, w: F64, e: F64, q0: F64) -> F64:
    """K of eq 9 (servo holding q0 at rest: velocity setpoint zero) plus joint friction."""
    coulomb = p.fc * w / np.sqrt(w * w + p.eps**2)
    return p.kp * (q0 - q) + p.ki * e - p.kd * w - p.fv * w - coulomb


def wrench_torques(p: Params, q: F64, wrench: F64, frame: str) -> F64:
    """tau = J^T F: a hand-frame wrench is first turned into the base frame with R(phi)."""
    f = np.asarray(wrench, dtype=float)
    if frame == "hand":
        f = np.concatenate([rot(q[0] + q[1] + q[2]) @ f[:2], f[2:]])
    return jacobian_base(p, q).T @ f


def rhs(p: Params, q0: F64, wrench: F64, frame: str) -> Callable[[float, F64], F64]:
    """State derivative of (q, w, integral of q0 - q) for solve_ivp (eq 9)."""
    q0 = np.asarray(q0, dtype=float)

    def f(_t: float, y: F64) -> F64:
        q, w, e = y[:3], y[3:6], y[6:9]
        tau = servo_and_friction(p, q, w, e, q0) + wrench_torques(p, q, wrench, frame) - bias_torques(p, q, w)
        a = np.linalg.solve(mass_matrix(p, q), tau)
        return np.concatenate([w, a, q0 - q])

    return f
