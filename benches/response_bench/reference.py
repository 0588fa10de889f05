"""The numpy reference: a batched classic RK4 of the same model, vectorised over trajectories."""

from __future__ import annotations

from typing import Any

import numpy as np

from response_bench.workload import DT, F64, N_STEPS, SAMPLE_EVERY, Trajectories, Workload, deflection_from_q


def numpy_rk4(robot: Any, w: Workload, hand: bool, solve: str = "closed") -> Trajectories:
    """Classic RK4 of M(q) q'' = J^T F - V(q, w) + Kp (q0 - q) - Kd w, vectorised over the
    trajectories (state arrays of shape (3, N)); samples every SAMPLE_EVERY steps."""
    a1, a2 = robot.link_lengths
    m1, m2, m4 = robot.masses
    r1, r2 = robot.com_distances
    i1, i2, i4 = robot.inertias
    big_a1 = i1 + m1 * r1 * r1 + (m2 + m4) * a1 * a1
    big_a2 = i2 + m2 * r2 * r2 + m4 * a2 * a2
    beta = a1 * (m2 * r2 + m4 * a2)
    kp = np.asarray(robot.servo_stiffness)[:, None]
    kd = np.asarray(robot.servo_damping)[:, None]
    q0 = np.ascontiguousarray(w.q0.T)
    fx, fy, tz = (np.ascontiguousarray(c) for c in w.wrench.T)
    n = w.n

    def deriv(y: F64) -> F64:
        q, v = y[:3], y[3:]
        if hand:  # J_H depends on theta2, theta4
            s = np.sin(q[1:3])
            c = np.cos(q[1:3])
            s2, s4, c2, c4 = s[0], s[1], c[0], c[1]
            s24 = s2 * c4 + c2 * s4
            c24 = c2 * c4 - s2 * s4
            j11, j21, j12, j22 = a1 * s24 + a2 * s4, a1 * c24 + a2 * c4, a2 * s4, a2 * c4
        else:  # J_0 depends on theta1, theta2
            s = np.sin(q[0:2])
            c = np.cos(q[0:2])
            s1, s2, c1, c2 = s[0], s[1], c[0], c[1]
            s12 = s1 * c2 + c1 * s2
            c12 = c1 * c2 - s1 * s2
            j11, j21, j12, j22 = -(a1 * s1 + a2 * s12), a1 * c1 + a2 * c12, -a2 * s12, a2 * c12
        rhs = kp * (q0 - q) - kd * v  # servo K
        rhs[0] += j11 * fx + j21 * fy + tz  # tau = J^T F
        rhs[1] += j12 * fx + j22 * fy + tz
        rhs[2] += tz
        h = beta * s2  # minus V
        rhs[0] += h * v[1] * (2.0 * v[0] + v[1])
        rhs[1] -= h * v[0] * v[0]
        dy = np.empty_like(y)
        dy[:3] = v
        if solve == "closed":  # M = T^T diag([[A1, b c2], [b c2, A2]], I4) T
            y1, y2, y3 = rhs[0] - rhs[1], rhs[1] - rhs[2], rhs[2]
            off = beta * c2
            inv_det = 1.0 / (big_a1 * big_a2 - off * off)
            u1 = (big_a2 * y1 - off * y2) * inv_det
            u2 = (big_a1 * y2 - off * y1) * inv_det
            dy[3] = u1
            dy[4] = u2 - u1
            dy[5] = y3 / i4 - u2
        else:
            m = np.empty((n, 3, 3))
            m[:, 0, 0] = big_a1 + big_a2 + 2.0 * beta * c2 + i4
            m[:, 0, 1] = m[:, 1, 0] = big_a2 + beta * c2 + i4
            m[:, 1, 1] = big_a2 + i4
            m[:, 0, 2] = m[:, 2, 0] = m[:, 1, 2] = m[:, 2, 1] = m[:, 2, 2] = i4
            dy[3:] = np.linalg.solve(m, rhs.T[:, :, None])[:, :, 0].T
        return dy

    y = np.zeros((6, n))
    y[:3] = q0
    h2, h6 = 0.5 * DT, DT / 6.0
    samples = [y[:3].copy()]
    for step in range(1, N_STEPS + 1):
        k1 = deriv(y)
        k2 = deriv(y + h2 * k1)
        k3 = deriv(y + h2 * k2)
        k4 = deriv(y + DT * k3)
        y = y + h6 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
        if step % SAMPLE_EVERY == 0 or step == N_STEPS:
            samples.append(y[:3].copy())
    q = np.stack(samples, axis=0).transpose(2, 0, 1)  # (N, S, 3)
    return Trajectories(q, deflection_from_q(robot, w.q0, q))
