"""Where a descent first touches each part: the command's depths of the first contact with the
chamfer and of the end of the crossing, per scenario row (the exact geometry of
:func:`peginsert.geometry.chamfer_depth_arrays`, shifted by the row's hole height ``dz``). The
guard window, the crossing's margins and the order in which a verification runs its parts read
them."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from peginsert.geometry import chamfer_depth_arrays
from peginsert.insertion import SCENARIO_COLUMNS

__all__ = ["contact_depths"]


def contact_depths(rows: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Per scenario row, the command's depths of the first contact with the chamfer (NaN if not
    captured) and of the end of the crossing (m): the real ones less the row's ``dz``."""
    c = {name: rows[:, i] for i, name in enumerate(SCENARIO_COLUMNS)}
    z = chamfer_depth_arrays(
        c["peg_width"],
        c["peg_chamfer_width"],
        c["peg_chamfer_angle"],
        c["hole_width"],
        c["hole_chamfer_width"],
        c["hole_chamfer_angle"],
        c["dx"],
        c["dy"],
        c["dyaw"],
    )
    end = c["peg_chamfer_width"] * np.tan(c["peg_chamfer_angle"]) + c["hole_chamfer_width"] * np.tan(
        c["hole_chamfer_angle"]
    )
    return z - c["dz"], end - c["dz"]
