"""Plain JSON values: what every ``to_dict`` and ``--json`` writes for a float (strict JSON has no
NaN or infinity)."""

from __future__ import annotations

import math
from typing import Any

__all__ = ["finite_or_none"]


def finite_or_none(x: Any) -> float | None:
    """``x`` as a plain float, or None for NaN and infinities."""
    v = float(x)
    return v if math.isfinite(v) else None
