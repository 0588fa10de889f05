"""Yaw and offset: a square repeats every 90 deg, so only the yaw reduced into (-45, 45] deg
matters, and only its magnitude, through ``k(psi) = cos|psi| + sin|psi|``; the offset enters
through ``d_inf = max(|dx|, |dy|)``."""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from peginsert.errors import ShapeError
from peginsert.geometry.scalars import FloatOrArray, float_out
from peginsert.geometry.validators import QUARTER_TURN, finite_array

__all__ = ["dominant_offset", "reduce_yaw", "reduce_yaw_array", "yaw_factor", "yaw_factor_array"]

EIGHTH_TURN = math.pi / 4
"""An eighth of a turn (rad): the bound of a reduced yaw."""


def reduce_yaw(psi: ArrayLike) -> FloatOrArray:
    """A yaw reduced modulo 90 deg into (-pi/4, pi/4] (rad).

    Parameters
    ----------
    psi : float or array_like
        Yaw (rad), finite.

    Returns
    -------
    float or ndarray
        ``psi - n*pi/2`` for the integer ``n`` that puts it in (-pi/4, pi/4]; ``psi`` itself,
        unchanged bit for bit, when it is already in that range. Same shape as ``psi``.
    """
    return float_out(reduce_yaw_array(finite_array("psi", psi, "finite (rad)")))


def yaw_factor(psi: ArrayLike) -> FloatOrArray:
    """The yaw factor ``k(psi) = cos|psi| + sin|psi|``, psi reduced into (-45, 45] deg.

    A square of side ``s`` yawed by ``psi`` spans ``s*k(psi)`` along each axis. ``k`` is 1 at
    ``psi = 0`` and ``sqrt(2)`` at 45 deg, and has period 90 deg.

    Parameters
    ----------
    psi : float or array_like
        Yaw (rad), finite.

    Returns
    -------
    float or ndarray
        ``k`` (dimensionless), same shape as ``psi``.
    """
    return float_out(yaw_factor_array(finite_array("psi", psi, "finite (rad)")))


def dominant_offset(dx: ArrayLike, dy: ArrayLike) -> FloatOrArray:
    """The dominant offset ``d_inf = max(|dx|, |dy|)`` (m).

    Parameters
    ----------
    dx, dy : float or array_like
        Offsets (m), finite, of shapes that broadcast together.

    Returns
    -------
    float or ndarray
        ``d_inf`` (m), of the broadcast shape.
    """
    x = finite_array("dx", dx, "finite (m)")
    y = finite_array("dy", dy, "finite (m)")
    try:
        return float_out(np.maximum(np.abs(x), np.abs(y)))
    except ValueError:
        raise ShapeError("dx, dy", (x.shape, y.shape), "shapes that broadcast together") from None


def reduce_yaw_array(psi: NDArray[np.float64]) -> NDArray[np.float64]:
    """:func:`reduce_yaw` on a checked float64 array, without the checks (rad)."""
    r = psi - QUARTER_TURN * np.round(psi / QUARTER_TURN)
    r = np.where(r <= -EIGHTH_TURN, r + QUARTER_TURN, r)
    r = np.where(r > EIGHTH_TURN, r - QUARTER_TURN, r)
    return np.where((psi > -EIGHTH_TURN) & (psi <= EIGHTH_TURN), psi, r)


def yaw_factor_array(psi: NDArray[np.float64]) -> NDArray[np.float64]:
    """:func:`yaw_factor` on a checked float64 array, without the checks."""
    a = np.abs(reduce_yaw_array(psi))
    return np.asarray(np.cos(a) + np.sin(a), dtype=np.float64)
