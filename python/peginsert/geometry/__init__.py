"""Geometry of the chamfer-crossing stage: capture, the depth available on the chamfer, bore
entry, and the paper's eqs 1-7 as corrected in docs/method.md, "Geometry of the chamfer crossing".

Frames and units
----------------
SI units throughout (m, rad). The hole frame has its origin at the centre of the hole's top
face, ``z`` along the insertion axis pointing down into the hole, ``x`` and ``y`` along the
hole's sides. A :class:`Misalignment` ``(dx, dy, dyaw)`` is the offset of the peg axis from the
hole axis in that frame and the peg's yaw relative to the hole. The peg is vertical (no tilt).

A square repeats every 90 deg, so only the yaw reduced into (-45, 45] deg matters, and only
its magnitude: ``k(psi) = cos|psi| + sin|psi|`` (:func:`yaw_factor`, 1 <= k <= sqrt 2), and the
offset enters through ``d_inf = max(|dx|, |dy|)`` (:func:`dominant_offset`). A square of side
``s`` yawed by ``psi`` and offset by ``(dx, dy)`` lies inside an axis-aligned square of side
``S`` if and only if ``s*k + 2*d_inf <= S``.

Modules
-------
:mod:`~peginsert.geometry.parts` holds the parts and the misalignment, :mod:`~peginsert.geometry.yaw`
the yaw factor and the dominant offset, :mod:`~peginsert.geometry.chamfer` the exact geometry
(capture, the depth on the chamfer and the parts' half-width profiles), :mod:`~peginsert.geometry.paper`
the paper's eqs 5-7 as corrected, :mod:`~peginsert.geometry.validators` the argument checks and
:mod:`~peginsert.geometry.scalars` the scalar-or-array convention of results. Every public name is
re-exported here.

Arrays and scalars
------------------
:class:`Peg` and :class:`Hole` hold numbers. A :class:`Misalignment` holds either three numbers
or three arrays (broadcast to a common shape on construction): that is the one way to pass many
misalignments. Every function is vectorised over it (no Python loop over samples) and returns
arrays of the misalignment's shape; a misalignment of shape ``()`` gives Python ``float`` and
``bool`` results. A vectorised call equals the loop of scalar calls exactly.
"""

from __future__ import annotations

from peginsert.geometry.chamfer import (
    Capture,
    bore_entry,
    capture,
    capture_arrays,
    chamfer_depth,
    chamfer_depth_arrays,
    clearance,
    crossing_depth,
)
from peginsert.geometry.paper import (
    ChamferedPart,
    depth_increment,
    yaw_depth,
    yaw_depth_increment,
)
from peginsert.geometry.parts import (
    Hole,
    Misalignment,
    Peg,
)
from peginsert.geometry.scalars import (
    BoolOrArray,
    FloatOrArray,
)
from peginsert.geometry.yaw import (
    dominant_offset,
    reduce_yaw,
    yaw_factor,
)

__all__ = [
    "BoolOrArray",
    "Capture",
    "ChamferedPart",
    "FloatOrArray",
    "Hole",
    "Misalignment",
    "Peg",
    "bore_entry",
    "capture",
    "capture_arrays",
    "chamfer_depth",
    "chamfer_depth_arrays",
    "clearance",
    "crossing_depth",
    "depth_increment",
    "dominant_offset",
    "reduce_yaw",
    "yaw_depth",
    "yaw_depth_increment",
    "yaw_factor",
]
