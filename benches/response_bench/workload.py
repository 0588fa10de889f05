"""The workload of the response bench: seeded poses and step wrenches of the default robot,
and the sampled trajectories every engine is compared on."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

F64 = NDArray[np.float64]

N_TRAJ = 10_000
DT = 1e-4
DURATION = 0.2
N_STEPS = 2_000
SAMPLE_EVERY = 100
SEED = 20240602
#: Tolerances of the correctness check (see bench_response.py's docstring).
TOL_NUMPY = 1e-12
TOL_MUJOCO = 1e-11
TARGET_PER_CORE = 5e7
TARGET_SPEEDUP = 1.8


@dataclass(frozen=True)
class Workload:
    q0: F64  # (N, 3) rad
    wrench: F64  # (N, 3) N, N, N m

    @property
    def n(self) -> int:
        return int(self.q0.shape[0])

    def head(self, k: int) -> Workload:
        return Workload(self.q0[:k].copy(), self.wrench[:k].copy())


def make_workload(n: int, seed: int) -> Workload:
    """Poses spread over the workspace (elbow kept 0.3 rad or more from straight, inside the
    joint limits) and wrenches of up to 40 N and 2 N m in any direction."""
    g = np.random.default_rng(seed)
    q0 = np.column_stack(
        [
            g.uniform(-2.4, 2.4, n),
            g.choice([-1.0, 1.0], n) * g.uniform(0.3, 2.3, n),
            g.uniform(-3.0, 3.0, n),
        ]
    )
    wrench = np.column_stack([g.uniform(-40.0, 40.0, n), g.uniform(-40.0, 40.0, n), g.uniform(-2.0, 2.0, n)])
    return Workload(q0, wrench)


@dataclass
class Trajectories:
    """Joint angles at the sample steps (0, 100, ..., 2000) and the tool deflection there."""

    q: F64  # (N, S, 3)
    deflection: F64  # (N, S, 3)

    def head(self, k: int) -> Trajectories:
        return Trajectories(self.q[:k], self.deflection[:k])


def deflection_from_q(robot: Any, q0: F64, q: F64) -> F64:
    """Tool deflection (dx, dy, dphi) in the hand frame at q0, from forward kinematics, as
    peginsert defines it. q0 (N, 3), q (N, S, 3) -> (N, S, 3)."""
    a1, a2 = robot.link_lengths
    q1, q12 = q[..., 0], q[..., 0] + q[..., 1]
    x = a1 * np.cos(q1) + a2 * np.cos(q12)
    y = a1 * np.sin(q1) + a2 * np.sin(q12)
    x0 = a1 * np.cos(q0[:, 0]) + a2 * np.cos(q0[:, 0] + q0[:, 1])
    y0 = a1 * np.sin(q0[:, 0]) + a2 * np.sin(q0[:, 0] + q0[:, 1])
    phi0 = q0.sum(axis=1)
    cp, sp = np.cos(phi0)[:, None], np.sin(phi0)[:, None]
    dpx, dpy = x - x0[:, None], y - y0[:, None]
    return np.stack([cp * dpx + sp * dpy, cp * dpy - sp * dpx, q.sum(axis=2) - phi0[:, None]], axis=2)
