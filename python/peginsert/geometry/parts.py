"""The parts and their relative pose: a square :class:`Peg` and :class:`Hole`, each optionally
chamfered, and the :class:`Misalignment` of the peg relative to the hole at first contact (SI
units, the hole frame of :mod:`peginsert.geometry`)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from peginsert.errors import ParameterError, ShapeError
from peginsert.geometry.scalars import FloatOrArray, float_out
from peginsert.geometry.validators import (
    finite_array,
    first_flagged,
)
from peginsert.geometry.yaw import dominant_offset, yaw_factor, yaw_factor_array
from peginsert.scenario_columns import check_column, check_rules

__all__ = ["Hole", "Misalignment", "Peg", "check_misalignment", "check_parts", "factor_and_offset"]


@dataclass(frozen=True)
class Peg:
    """A square peg, optionally chamfered on its four leading edges; immutable.

    Parameters
    ----------
    width : float
        Body width ``p`` (m), in (0, 1] (the scenario row's ``peg_width``: every range here is
        its column's in :mod:`peginsert.scenario_columns`, in the core's words).
    chamfer_width : float, default 0.0
        Horizontal width of the chamfer on each side (m), in [0, 1] and < ``width/2``; 0 is
        a sharp peg. The leading face (tip) is ``B = width - 2*chamfer_width`` wide.
    chamfer_angle : float, default radians(45)
        Angle of the chamfer faces from the horizontal (rad), in (0, pi/2). Checked, but
        unused, for a sharp peg.

    Raises
    ------
    ParameterError
        Naming the field (``"peg.chamfer_width"``), the value and the allowed range.
    """

    width: float
    chamfer_width: float = 0.0
    chamfer_angle: float = math.radians(45)

    def __post_init__(self) -> None:
        # The scenario row's columns and rule, in the core's words: one range per quantity.
        width = check_column("peg_width", self.width, "peg.width")
        cw = check_column("peg_chamfer_width", self.chamfer_width, "peg.chamfer_width")
        check_rules({"peg_chamfer_width": cw, "peg_width": width}, {"peg_chamfer_width": "peg.chamfer_width"})
        angle = check_column("peg_chamfer_angle", self.chamfer_angle, "peg.chamfer_angle")
        object.__setattr__(self, "width", width)
        object.__setattr__(self, "chamfer_width", cw)
        object.__setattr__(self, "chamfer_angle", angle)

    @property
    def chamfered(self) -> bool:
        """True when ``chamfer_width > 0``."""
        return self.chamfer_width > 0.0

    @property
    def tip_width(self) -> float:
        """Width of the leading face, ``B = width - 2*chamfer_width`` (m); ``width`` if sharp."""
        return self.width - 2.0 * self.chamfer_width

    @property
    def chamfer_height(self) -> float:
        """Vertical extent of the chamfer, ``h = chamfer_width*tan(chamfer_angle)`` (m), the
        paper's eq 3; 0 for a sharp peg."""
        return self.chamfer_width * math.tan(self.chamfer_angle) if self.chamfered else 0.0

    def half_width(self, u: ArrayLike) -> FloatOrArray:
        """Half-width ``P(u)`` of the peg's section at height ``u`` above its tip (m).

        ``P(u) = min(width/2, tip_width/2 + u/tan(chamfer_angle))`` for ``u >= 0``; ``u``
        (m, finite, >= 0) may be an array.
        """
        uu = finite_array("u", u, "finite and >= 0 (m)")
        if np.any(uu < 0):
            raise ParameterError("u", first_flagged(uu, uu < 0), "finite and >= 0 (m)")
        if self.chamfered:
            out = np.minimum(self.width / 2, self.tip_width / 2 + uu / math.tan(self.chamfer_angle))
        else:
            out = np.full(uu.shape, self.width / 2)
        return float_out(out)


@dataclass(frozen=True)
class Hole:
    """A square hole, optionally chamfered at its mouth; immutable.

    Parameters
    ----------
    width : float
        Bore width ``W`` (m), in (0, 1] (the scenario row's ``hole_width``).
    chamfer_width : float, default 0.0
        Horizontal width of the chamfer on each side (m), in [0, 1]; 0 is a sharp hole.
        The mouth (the opening in the top face) is ``b = width + 2*chamfer_width`` wide.
    chamfer_angle : float, default radians(45)
        Angle of the chamfer faces from the horizontal (rad), in (0, pi/2). Checked, but
        unused, for a sharp hole.

    Raises
    ------
    ParameterError
        Naming the field (``"hole.width"``), the value and the allowed range.
    """

    width: float
    chamfer_width: float = 0.0
    chamfer_angle: float = math.radians(45)

    def __post_init__(self) -> None:
        width = check_column("hole_width", self.width, "hole.width")
        cw = check_column("hole_chamfer_width", self.chamfer_width, "hole.chamfer_width")
        angle = check_column("hole_chamfer_angle", self.chamfer_angle, "hole.chamfer_angle")
        object.__setattr__(self, "width", width)
        object.__setattr__(self, "chamfer_width", cw)
        object.__setattr__(self, "chamfer_angle", angle)

    @property
    def chamfered(self) -> bool:
        """True when ``chamfer_width > 0``."""
        return self.chamfer_width > 0.0

    @property
    def mouth_width(self) -> float:
        """Width of the opening in the top face, ``b = width + 2*chamfer_width`` (m); ``width``
        if sharp."""
        return self.width + 2.0 * self.chamfer_width

    @property
    def chamfer_height(self) -> float:
        """Depth of the chamfer, ``chamfer_width*tan(chamfer_angle)`` (m): the straight bore
        starts at this depth below the top face; 0 for a sharp hole."""
        return self.chamfer_width * math.tan(self.chamfer_angle) if self.chamfered else 0.0

    def half_width(self, zeta: ArrayLike) -> FloatOrArray:
        """Half-width ``H(zeta)`` of the hole's opening at depth ``zeta`` below its top face (m).

        ``H(zeta) = max(width/2, mouth_width/2 - zeta/tan(chamfer_angle))`` for ``zeta >= 0``;
        ``zeta`` (m, finite, >= 0) may be an array.
        """
        zz = finite_array("zeta", zeta, "finite and >= 0 (m)")
        if np.any(zz < 0):
            raise ParameterError("zeta", first_flagged(zz, zz < 0), "finite and >= 0 (m)")
        if self.chamfered:
            out = np.maximum(self.width / 2, self.mouth_width / 2 - zz / math.tan(self.chamfer_angle))
        else:
            out = np.full(zz.shape, self.width / 2)
        return float_out(out)


@dataclass(frozen=True, eq=False, init=False)
class Misalignment:
    """Pose of the peg relative to the hole when it first meets the chamfer; immutable.

    Parameters
    ----------
    dx, dy : float or array_like
        Offset of the peg axis from the hole axis along the hole frame's x and y (m), finite.
    dyaw : float or array_like
        Yaw of the peg relative to the hole (rad), finite, any value: it is reduced modulo
        90 deg where it is used (see :func:`reduce_yaw`).
    dz : float or array_like, default 0
        Height of the hole's top face above (+) or below (-) where the robot believes it (m),
        finite: the peg meets the hole ``dz`` earlier along its command. The lateral geometry
        (capture, :func:`chamfer_depth`, measured from the real top face) does not depend on it;
        a depth in the robot's frame is the real one minus ``dz``.

    Raises
    ------
    ParameterError
        For a non-numeric or non-finite entry, naming it (``"mis.dx"``, or ``"mis.dx[12]"`` for
        one entry of an array).
    ShapeError
        When the fields' shapes do not broadcast together (``field`` is ``"mis"``).

    Notes
    -----
    The four fields may be numbers or arrays of any shapes that broadcast together; that is
    how many misalignments are passed at once (e.g. ``Misalignment(dx, dy, dyaw)`` with three
    arrays of shape ``(10**6,)``). On construction, if the common shape is ``()`` the fields
    become Python floats; otherwise each becomes a read-only float64 array of the common shape
    (a copy: changing the caller's arrays later does not change the misalignment).

    Two misalignments are equal when their fields are equal elementwise and of equal shape; a
    scalar misalignment is hashable, an array-valued one is not.
    """

    dx: float | NDArray[np.float64]
    dy: float | NDArray[np.float64]
    dyaw: float | NDArray[np.float64]
    dz: float | NDArray[np.float64]

    def __init__(self, dx: ArrayLike, dy: ArrayLike, dyaw: ArrayLike, dz: ArrayLike = 0.0) -> None:
        arrays = [
            finite_array("mis.dx", dx, "finite (m)"),
            finite_array("mis.dy", dy, "finite (m)"),
            finite_array("mis.dyaw", dyaw, "finite (rad)"),
            finite_array("mis.dz", dz, "finite (m)"),
        ]
        try:
            shape = np.broadcast_shapes(*(a.shape for a in arrays))
        except ValueError:
            raise ShapeError(
                "mis", tuple(a.shape for a in arrays), "shapes of dx, dy, dyaw and dz that broadcast together"
            ) from None
        for name, a in zip(("dx", "dy", "dyaw", "dz"), arrays, strict=True):
            value: float | NDArray[np.float64]
            if shape == ():
                value = float(a)
            else:
                value = np.array(np.broadcast_to(a, shape), dtype=np.float64, copy=True)
                value.flags.writeable = False
            object.__setattr__(self, name, value)

    @property
    def shape(self) -> tuple[int, ...]:
        """Common shape of the fields; ``()`` for a single misalignment."""
        return np.shape(self.dx)

    @property
    def d_inf(self) -> FloatOrArray:
        """``max(|dx|, |dy|)`` (m): see :func:`dominant_offset`."""
        return dominant_offset(self.dx, self.dy)

    @property
    def k(self) -> FloatOrArray:
        """``k(dyaw) = cos|psi| + sin|psi|`` with ``psi`` the reduced yaw: see :func:`yaw_factor`."""
        return yaw_factor(self.dyaw)

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Misalignment):
            return NotImplemented
        return all(
            np.shape(a) == np.shape(b) and bool(np.array_equal(a, b))
            for a, b in ((self.dx, other.dx), (self.dy, other.dy), (self.dyaw, other.dyaw), (self.dz, other.dz))
        )

    def __hash__(self) -> int:
        if self.shape != ():
            raise TypeError("an array-valued Misalignment is unhashable")
        return hash((self.dx, self.dy, self.dyaw, self.dz))


def check_parts(peg: Any, hole: Any) -> None:
    """Refuse anything but a :class:`Peg` and a :class:`Hole` whose bore the peg fits."""
    if not isinstance(peg, Peg):
        raise ParameterError("peg", type(peg).__name__, "a peginsert.Peg")
    if not isinstance(hole, Hole):
        raise ParameterError("hole", type(hole).__name__, "a peginsert.Hole")
    if not peg.width < hole.width:
        raise ParameterError("hole.width", hole.width, f"> peg.width = {peg.width!r} m (the peg must fit the bore)")


def check_misalignment(field: str, mis: Any) -> None:
    """Refuse anything but a :class:`Misalignment`, naming ``field``."""
    if not isinstance(mis, Misalignment):
        raise ParameterError(field, type(mis).__name__, "a peginsert.Misalignment")


def factor_and_offset(mis: Misalignment) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """``(k, d_inf)`` of ``mis`` as float64 arrays: its yaw factor and dominant offset (m)."""
    dx = np.asarray(mis.dx, dtype=np.float64)
    dy = np.asarray(mis.dy, dtype=np.float64)
    return yaw_factor_array(np.asarray(mis.dyaw, dtype=np.float64)), np.maximum(np.abs(dx), np.abs(dy))
