"""The quantities a study may sample: name, unit, meaning and allowed range, in one table.

The names are the keys of a ``[tolerances]`` TOML table, the keys of the input mapping an
:class:`~peginsert.study.evaluator.Evaluator` receives and the column names of the results'
Parquet files. Every value a tolerance specification can produce is checked against the range
given here.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from peginsert import _core
from peginsert.errors import ConfigError, ParameterError

__all__ = ["QUANTITIES", "Quantity"]


@dataclass(frozen=True)
class Quantity:
    """One sampled quantity.

    Attributes
    ----------
    name : str
        Key in TOML, input name of the evaluator, Parquet column name.
    unit : str
        SI unit (``"m"``, ``"rad"``, ``"1"`` for dimensionless).
    description : str
        What it is, in a few words.
    lower, upper : float
        Range limits; ``-inf`` / ``inf`` where there is none on that side.
    lower_inclusive, upper_inclusive : bool
        Whether the limit itself is allowed.
    """

    name: str
    unit: str
    description: str
    lower: float = -math.inf
    upper: float = math.inf
    lower_inclusive: bool = False
    upper_inclusive: bool = False

    @property
    def allowed(self) -> str:
        """The allowed range in words, with the unit (``"finite and > 0 (m)"``)."""
        parts = []
        if math.isfinite(self.lower):
            parts.append(f"{'>=' if self.lower_inclusive else '>'} {_num(self.lower)}")
        if math.isfinite(self.upper):
            parts.append(f"{'<=' if self.upper_inclusive else '<'} {_num(self.upper)}")
        rng = " and ".join(parts)
        return f"finite{' and ' + rng if rng else ''} ({self.unit})"

    def contains(self, value: float) -> bool:
        """True when ``value`` is finite and inside the range."""
        if not math.isfinite(value):
            return False
        above = value >= self.lower if self.lower_inclusive else value > self.lower
        below = value <= self.upper if self.upper_inclusive else value < self.upper
        return above and below

    def check(self, value: float, field: str, source: str | None = None) -> float:
        """``value`` as a float; raises :class:`~peginsert.ParameterError` (a
        :class:`~peginsert.ConfigError` when ``source`` names a file) naming ``field`` when it is
        outside the range."""
        v = float(value)
        if not self.contains(v):
            if source is not None:
                raise ConfigError(field, v, self.allowed, source)
            raise ParameterError(field, v, self.allowed)
        return v


def _num(x: float) -> str:
    for name, v in (("pi/2", math.pi / 2), ("pi/4", math.pi / 4), ("-pi/4", -math.pi / 4)):
        if x == v:
            return name
    return f"{x:g}"


_HALF_PI = math.pi / 2
_MAX_ABS_DZ = float(_core.MAX_ABS_DZ)
_QUARTER_PI = math.pi / 4

#: Every quantity a study may sample, in canonical order (the order of Parquet columns, of
#: evaluator inputs and of the dimensions of the samplers).
QUANTITIES: dict[str, Quantity] = {
    q.name: q
    for q in (
        Quantity("dx", "m", "offset of the peg axis from the hole axis along the hole's x side", -0.05, 0.05, True, True),
        Quantity("dy", "m", "offset of the peg axis from the hole axis along the hole's y side", -0.05, 0.05, True, True),
        # Exclusive, as the core's scenario check: at +-pi/4 the square peg meets the hole corner first.
        Quantity("dyaw", "rad", "yaw of the peg relative to the hole", -_QUARTER_PI, _QUARTER_PI),
        Quantity(
            "dz",
            "m",
            "height of the hole's top face above (+) or below where the robot believes it",
            -_MAX_ABS_DZ,
            _MAX_ABS_DZ,
            True,
            True,
        ),
        Quantity("peg_width", "m", "peg body width p", 0.0),
        Quantity(
            "peg_chamfer_width",
            "m",
            "horizontal width of the peg's chamfer per side, (p - B)/2",
            0.0,
            lower_inclusive=True,
        ),
        Quantity("peg_chamfer_angle", "rad", "peg chamfer angle from the horizontal", 0.0, _HALF_PI),
        Quantity("hole_width", "m", "hole bore width W", 0.0),
        Quantity(
            "hole_chamfer_width",
            "m",
            "horizontal width of the hole's chamfer per side, (b - W)/2",
            0.0,
            lower_inclusive=True,
        ),
        Quantity("hole_chamfer_angle", "rad", "hole chamfer angle from the horizontal", 0.0, _HALF_PI),
        Quantity("friction", "1", "Coulomb friction coefficient between peg and hole", 0.0, lower_inclusive=True),
        Quantity("servo_stiffness_scale", "1", "multiplier of the robot's servo stiffness Kp", 0.0),
        Quantity("servo_damping_scale", "1", "multiplier of the robot's servo damping Kd", 0.0),
        Quantity(
            "contact_stiffness",
            "N/m",
            "penalty stiffness of each contact: the series compliance of holder, parts and fixture",
            0.0,
        ),
        Quantity("contact_damping", "N s/m", "penalty damping of each contact", 0.0, lower_inclusive=True),
    )
}
