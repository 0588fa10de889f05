"""Which data rows are one experiment: the same pose under the same load.

A push repeated at one pose with one load, a mode measured twice at one pose, two step tests of
one step at one pose: each repeat measures the instrument's noise again, not the robot at
another point. Repeats are real measurements (they stay in the fit and average the noise), but
they cannot show what the distinct experiments do not: the fit's degrees of freedom and its
rank are judged over one row per experiment (:func:`peginsert.identify.identify`).

A row is the same experiment as an earlier experiment's first row when every joint of their
poses is within ``IdentifySettings.repeat_pose_tolerance_rad``, their loads within
``IdentifySettings.repeat_load_tolerance`` of the first row's (the force ``(fx, fy)`` and the
torque each on their own, relative to the first row's, floored at ``step_force_floor_n`` and
``step_torque_floor_nm``), and their ``exact`` keys (a modal row's mode) are equal. Experiments
are formed in the file's order, each from its first row (a "leader": a sweep of loads in small
steps stays many experiments, not one chain). The neighbours are found with a k-d tree, and a row
with none within the widest tolerance is an experiment alone without a search, so a file of
hundreds of thousands of rows is grouped in seconds.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.spatial import cKDTree  # type: ignore[import-untyped, unused-ignore]

from peginsert.identify.settings import IdentifySettings

__all__ = ["experiment_ids"]


def experiment_ids(
    q: NDArray[np.float64],
    load: NDArray[np.float64] | None,
    settings: IdentifySettings,
    exact: NDArray[np.int64] | None = None,
) -> NDArray[np.int64]:
    """Each row's experiment, numbered 0, 1, ... in the order experiments first appear.

    Parameters
    ----------
    q : ndarray, shape (n, 3)
        The rows' poses (rad).
    load : ndarray, shape (n, 3), or None
        The rows' wrenches (N, N, N m), hand frame; None: no load (a modal test).
    settings : IdentifySettings
        The tolerances (see the module's docstring).
    exact : ndarray of int, shape (n,), optional
        A key that must be equal as well (a modal row's mode).

    Returns
    -------
    ndarray of int, shape (n,)
    """
    n = q.shape[0]
    tol = settings.repeat_load_tolerance
    floors = np.array([settings.step_force_floor_n, settings.step_torque_floor_nm])
    coords: list[NDArray[Any]] = [q / settings.repeat_pose_tolerance_rad]
    if load is not None:
        force = np.hypot(load[:, 0], load[:, 1])
        torque = np.abs(load[:, 2])
        # Each row's reach in the load's coordinates (in floors): its own tolerance, at least 1.
        reach = np.maximum(1.0, np.maximum(tol * force / floors[0], tol * torque / floors[1]))
        coords.append(load / floors[[0, 0, 1]])
    else:
        reach = np.ones(n)
    widest = float(reach.max()) if n else 1.0
    if exact is not None:
        coords.append(exact[:, None] * (4.0 * widest + 4.0))  # different keys never within reach
    x = np.column_stack(coords)
    tree = cKDTree(x)
    nearest, _ = tree.query(x, k=min(2, n), p=np.inf, distance_upper_bound=widest)
    alone = ~(nearest[:, -1] <= widest) if n > 1 else np.ones(n, dtype=bool)
    first = np.where(alone, np.arange(n), -1)
    for i in np.flatnonzero(~alone):
        if first[i] >= 0:
            continue
        ball = np.asarray(tree.query_ball_point(x[i], reach[i], p=np.inf), dtype=np.int64)
        ball = ball[first[ball] < 0]
        same = np.all(np.abs(q[ball] - q[i]) <= settings.repeat_pose_tolerance_rad, axis=1)
        if exact is not None:
            same &= exact[ball] == exact[i]
        if load is not None:
            d = load[ball] - load[i]
            same &= np.hypot(d[:, 0], d[:, 1]) <= max(tol * force[i], floors[0])
            same &= np.abs(d[:, 2]) <= max(tol * torque[i], floors[1])
        first[ball[same]] = i
        first[i] = i
    ids: NDArray[np.int64] = np.unique(first, return_inverse=True)[1].astype(np.int64).reshape(n)
    return ids
