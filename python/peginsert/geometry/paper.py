"""The paper's eqs 5-7, as corrected in docs/method.md: the depth held up by yaw on a single
chamfer (eq 5, :func:`yaw_depth`), its first-order increment for a yaw step (eq 6,
:func:`yaw_depth_increment`) and the change of the resting depth from one misalignment to
another (eq 7, :func:`depth_increment`).

They are kept for comparison with the paper; the planner uses the exact geometry of
:mod:`peginsert.geometry.chamfer`, which they agree with where both apply.
"""

from __future__ import annotations

import math
from typing import Any, Literal, TypeAlias

import numpy as np
from numpy.typing import ArrayLike

from peginsert.errors import ParameterError, ShapeError
from peginsert.geometry.parts import Misalignment, check_misalignment, factor_and_offset
from peginsert.geometry.scalars import FloatOrArray, float_out
from peginsert.geometry.validators import finite_array, open_quarter_angle, positive_length
from peginsert.geometry.yaw import reduce_yaw_array, yaw_factor_array

__all__ = ["ChamferedPart", "depth_increment", "yaw_depth", "yaw_depth_increment"]

ChamferedPart: TypeAlias = Literal["peg", "hole"]
"""Which part carries the chamfer in eqs 5-7."""


def yaw_depth(width: float, alpha: float, psi: ArrayLike, *, chamfer: ChamferedPart = "peg") -> FloatOrArray:
    """Depth held up by yaw, ``z_r(psi)``: the paper's eq 5, corrected (m).

    How much less deep the tip rests on a single chamfer at yaw ``psi`` than at zero yaw, the
    offset being the same and the depth below the chamfer height.

    Parameters
    ----------
    width : float
        The width the formula scales with (m), finite and > 0. **Not** the same part in the two
        cases:

        - ``chamfer="peg"`` (chamfered peg, sharp hole): the hole's width ``W``. The paper's
          eq 5 calls it "the width of the peg b"; it is right only with ``b = W``.
        - ``chamfer="hole"`` (sharp peg, chamfered hole): the peg's width ``p``.
    alpha : float
        Angle of the chamfer that is present (rad), in (0, pi/2): the peg's for ``"peg"``,
        the hole's for ``"hole"``.
    psi : float or array_like
        Yaw (rad), finite; reduced modulo 90 deg and only ``|psi|`` matters.
    chamfer : {"peg", "hole"}, default "peg"
        Which part is chamfered.

    Returns
    -------
    float or ndarray
        ``"peg"``: ``(W tan(alpha)/2) (1 - 1/k(psi))`` (eq 5 with ``b = W``).
        ``"hole"``: ``(p/2) (k(psi) - 1) tan(alpha)``. Same shape as ``psi``.

    Notes
    -----
    For the hole chamfer, :func:`chamfer_depth` is exactly ``const - d_inf tan(alpha) - z_r``.
    For the peg chamfer it is ``const - d_inf tan(alpha)/k - z_r``, so the two effects are
    not quite separable (see :func:`depth_increment`); ``z_r`` is the yaw effect at zero offset.
    """
    w, a, kind = _formula_args(width, alpha, chamfer)
    k = yaw_factor_array(finite_array("psi", psi, "finite (rad)"))
    if kind == "peg":
        return float_out(w * math.tan(a) / 2 * (1.0 - 1.0 / k))
    return float_out(w / 2 * (k - 1.0) * math.tan(a))


def yaw_depth_increment(
    width: float, alpha: float, psi: ArrayLike, dpsi: ArrayLike, *, chamfer: ChamferedPart = "peg"
) -> FloatOrArray:
    """First-order change of :func:`yaw_depth` for a yaw step ``dpsi``: eq 6, corrected (m).

    Parameters
    ----------
    width, alpha, chamfer
        As for :func:`yaw_depth`.
    psi : float or array_like
        Current yaw (rad), finite.
    dpsi : float or array_like
        Yaw increment (rad), finite; broadcast with ``psi``.

    Returns
    -------
    float or ndarray
        With ``r`` the reduced yaw, ``a = |r|`` and ``s = sign(r)`` (``sign(dpsi)`` when
        ``r == 0``, the one-sided derivative in the direction of the step):

        - ``"peg"``: ``(W tan(alpha)/2) (cos a - sin a)/(cos a + sin a)^2 * s * dpsi``, the
          derivative of eq 5. The printed eq 6, ``(b tan(alpha)/2)(1 - (sin - cos)/(cos +
          sin)^2) dpsi``, is wrong: it is not the derivative of eq 5 (at zero yaw it gives
          twice the slope).
        - ``"hole"``: ``(p/2) tan(alpha) (cos a - sin a) * s * dpsi``.

        Same shape as ``broadcast(psi, dpsi)``. The increment of depth *held up*: the tip
        goes deeper by minus this amount.
    """
    w, a, kind = _formula_args(width, alpha, chamfer)
    r = reduce_yaw_array(finite_array("psi", psi, "finite (rad)"))
    step = finite_array("dpsi", dpsi, "finite (rad)")
    try:
        r, step = np.broadcast_arrays(r, step)
    except ValueError:
        shapes = (np.shape(r), np.shape(step))
        raise ShapeError("psi, dpsi", shapes, "shapes that broadcast together") from None
    mag = np.abs(r)
    cos, sin = np.cos(mag), np.sin(mag)
    sign = np.where(r != 0.0, np.sign(r), np.sign(step))
    if kind == "peg":
        slope = w * math.tan(a) / 2 * (cos - sin) / (cos + sin) ** 2
    else:
        slope = w / 2 * math.tan(a) * (cos - sin)
    return float_out(slope * sign * step)


def depth_increment(
    mis_from: Misalignment,
    mis_to: Misalignment,
    width: float,
    alpha: float,
    *,
    chamfer: ChamferedPart = "peg",
) -> FloatOrArray:
    """Change of the resting depth on a single chamfer from one misalignment to another: the
    paper's eq 7, corrected (m; positive = the tip goes deeper).

    The paper's eq 7 adds the translation term of eq 4 to the yaw term of eq 6. Corrected:

    - the translation term uses the change of the dominant offset, ``d_inf = max(|dx|, |dy|)``,
      not ``max(change of dx, change of dy)`` (from (1.0, 0.9) mm to (0.5, 0.8) mm ``d_inf``
      falls by 0.2 mm, not 0.5 mm);
    - the yaw term is the exact change of eq 5 over the step, not eq 6's linearisation;
    - for a chamfered peg the offset counts ``1/k`` times (the peg's flank is ``k`` times as
      wide along the axis), which is the paper's ``tan(alpha)`` at zero yaw.

    So, with ``z_r`` of :func:`yaw_depth` and subscripts 0 and 1 for ``mis_from``, ``mis_to``:

    - ``"hole"``: ``(d_inf_0 - d_inf_1) tan(alpha) + z_r(psi_0) - z_r(psi_1)``
    - ``"peg"``: ``(d_inf_0/k_0 - d_inf_1/k_1) tan(alpha) + z_r(psi_0) - z_r(psi_1)``

    which is exactly ``chamfer_depth(mis_to) - chamfer_depth(mis_from)`` while both rest on the
    chamfer (captured, not entering the bore). Prefer that difference, as docs/method.md advises:
    evaluate ``z(t) = chamfer_depth(state(t))`` directly rather than summing increments; it also
    handles saturation, non-capture and chamfers on both parts.

    Parameters
    ----------
    mis_from, mis_to : Misalignment
        Start and end misalignments; their shapes broadcast together.
    width, alpha, chamfer
        As for :func:`yaw_depth` (``width`` is the hole's width ``W`` for ``"peg"``, the peg's
        width ``p`` for ``"hole"``).

    Returns
    -------
    float or ndarray
        Of the broadcast shape of the two misalignments.
    """
    w, a, kind = _formula_args(width, alpha, chamfer)
    check_misalignment("mis_from", mis_from)
    check_misalignment("mis_to", mis_to)
    try:
        np.broadcast_shapes(mis_from.shape, mis_to.shape)
    except ValueError:
        raise ShapeError("mis_from, mis_to", (mis_from.shape, mis_to.shape), "shapes that broadcast together") from None
    k0, d0 = factor_and_offset(mis_from)
    k1, d1 = factor_and_offset(mis_to)
    tan_a = math.tan(a)
    if kind == "peg":
        translation = (d0 / k0 - d1 / k1) * tan_a
        yaw = w * tan_a / 2 * ((1.0 - 1.0 / k0) - (1.0 - 1.0 / k1))
    else:
        translation = (d0 - d1) * tan_a
        yaw = w / 2 * ((k0 - 1.0) - (k1 - 1.0)) * tan_a
    return float_out(translation + yaw)


def _formula_args(width: Any, alpha: Any, chamfer: Any) -> tuple[float, float, ChamferedPart]:
    """``(width, alpha, chamfer)`` checked."""
    if chamfer not in ("peg", "hole"):
        raise ParameterError("chamfer", chamfer, "'peg' or 'hole'")
    w = positive_length("width", width)
    a = open_quarter_angle("alpha", alpha)
    return w, a, "peg" if chamfer == "peg" else "hole"
