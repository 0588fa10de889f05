"""Argument checks for the geometry: real numbers, lengths, chamfer angles and finite arrays,
refused with a :class:`~peginsert.errors.ParameterError` that names the field, the value and
the allowed range."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import NDArray

from peginsert.errors import ParameterError

__all__ = [
    "ANGLE_RANGE",
    "QUARTER_TURN",
    "finite_array",
    "first_flagged",
    "open_quarter_angle",
    "positive_length",
    "real_number",
]

QUARTER_TURN = math.pi / 2
"""A quarter turn (rad): the period of a square's yaw, and the bound of a chamfer angle."""
ANGLE_RANGE = "finite and in (0, pi/2) rad, i.e. strictly between 0 and 90 deg from the horizontal"
"""The allowed range of a chamfer angle, as error messages state it."""


def real_number(field: str, value: Any, allowed: str) -> float:
    """``value`` as a float: a finite real number (not a bool); ``allowed`` completes the message."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise ParameterError(field, value, f"a real number, {allowed}")
    v = float(value)
    if not math.isfinite(v):
        raise ParameterError(field, v, f"finite, {allowed}")
    return v


def positive_length(field: str, value: Any) -> float:
    """``value`` as a float: a finite length > 0 (m)."""
    v = real_number(field, value, "> 0 (m)")
    if not v > 0:
        raise ParameterError(field, v, "finite and > 0 (m)")
    return v


def open_quarter_angle(field: str, value: Any) -> float:
    """``value`` as a float: an angle in (0, pi/2) rad."""
    v = real_number(field, value, "in (0, pi/2) rad")
    if not 0.0 < v < QUARTER_TURN:
        raise ParameterError(field, v, ANGLE_RANGE)
    return v


def finite_array(field: str, value: Any, allowed: str) -> NDArray[np.float64]:
    """``value`` as a float64 array of finite real numbers; a bad entry is named by its index
    (``"mis.dx[12]"``)."""
    try:
        raw = np.asarray(value)
    except (TypeError, ValueError):
        raise ParameterError(field, value, f"a number or array of numbers, {allowed}") from None
    if raw.dtype.kind not in "iuf":
        raise ParameterError(field, value, f"a number or array of real numbers, {allowed}")
    a = raw.astype(np.float64, copy=False)
    bad = ~np.isfinite(a)
    if np.any(bad):
        if a.ndim == 0:
            raise ParameterError(field, float(a), allowed)
        index = np.unravel_index(int(np.flatnonzero(bad)[0]), a.shape)
        raise ParameterError(field + "".join(f"[{i}]" for i in index), float(a[index]), allowed)
    return a


def first_flagged(a: NDArray[np.float64], mask: NDArray[np.bool_]) -> float:
    """The first entry of ``a`` where ``mask`` holds (``a`` itself if 0-d)."""
    return float(a[mask].flat[0]) if a.ndim else float(a)
