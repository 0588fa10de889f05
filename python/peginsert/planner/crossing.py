"""The paper's chamfer-crossing profile from a step response (docs/method.md, "Planning",
step 3)."""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from peginsert.geometry import Misalignment, chamfer_depth, crossing_depth
from peginsert.planner.feasibility import hand_to_hole
from peginsert.response import Response
from peginsert.scenario import Scenario

__all__ = ["crossing_profile"]


def crossing_profile(scenario: Scenario, response: Response) -> tuple[NDArray[np.float64], NDArray[np.float64], float]:
    """The chamfer-crossing depth ``z_plan(t)`` from a step response (docs/method.md, "Planning", step 3): the
    depth the chamfer allows, ``z*``, along the deflected misalignment, replaced by its
    non-decreasing lower envelope (an overshoot must not lift the peg), until the deflected peg
    first enters the bore at ``t_cross``. Returns ``(t, z, t_cross)`` up to ``t_cross``;
    ``t_cross`` is inf if the response never gets there, or did not run (a response that
    diverged or reached a joint limit crosses nothing)."""
    s = scenario
    if not response.ok:
        return response.t, np.full(response.t.shape, -np.inf), math.inf
    mis = s.misalignment
    d = hand_to_hole(float(mis.dyaw), response.deflection)
    moved = Misalignment(float(mis.dx) + d[:, 0], float(mis.dy) + d[:, 1], float(mis.dyaw) + d[:, 2])
    z_star = np.asarray(chamfer_depth(s.peg, s.hole, moved), dtype=np.float64)
    z_star = np.where(np.isnan(z_star), -np.inf, z_star)
    z_end = crossing_depth(s.peg, s.hole)
    # The crossing ends the first time the deflected peg can enter the bore; after that the bore
    # walls, not the chamfer, guide it, so the free response no longer matters.
    entered = np.flatnonzero(z_star >= z_end - 1e-12)
    # The command's depths are below where the robot believes the top face is: dz less.
    dz = float(mis.dz)
    if entered.size == 0:
        return response.t, np.minimum.accumulate(z_star[::-1])[::-1] - dz, math.inf
    # A peg that can enter at once (aligned within the clearance) still gets a two-sample
    # crossing: from the touch to the crossing's end within one sample.
    last = max(int(entered[0]), 1) if response.t.size > 1 else 0
    envelope = np.minimum.accumulate(z_star[: last + 1][::-1])[::-1]
    z = np.minimum(np.maximum(envelope, envelope[0]), z_end)
    return response.t[: last + 1], z - dz, float(response.t[last])
