"""The results' one convention: a Python scalar for scalar input, an array of the input's shape
otherwise (see :mod:`peginsert.geometry`, "Arrays and scalars")."""

from __future__ import annotations

from typing import Any, TypeAlias

import numpy as np
from numpy.typing import NDArray

__all__ = ["BoolOrArray", "FloatOrArray", "bool_out", "float_out"]

FloatOrArray: TypeAlias = float | NDArray[np.float64]
"""A Python float (for scalar input) or a float64 array of the input's shape."""
BoolOrArray: TypeAlias = bool | NDArray[np.bool_]
"""A Python bool (for scalar input) or a bool array of the input's shape."""


def float_out(a: Any) -> FloatOrArray:
    """``a`` as float64: a Python ``float`` if 0-d, else the array."""
    arr = np.asarray(a, dtype=np.float64)
    return float(arr) if arr.ndim == 0 else arr


def bool_out(a: Any) -> BoolOrArray:
    """``a`` as bool: a Python ``bool`` if 0-d, else the array."""
    arr = np.asarray(a, dtype=np.bool_)
    return bool(arr) if arr.ndim == 0 else arr
