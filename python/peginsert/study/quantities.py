"""The quantities a study may sample: name, unit, meaning and allowed range, derived from the
core's scenario column table (:mod:`peginsert.scenario_columns`).

The names are the keys of a ``[tolerances]`` TOML table, the keys of the input mapping an
:class:`~peginsert.study.evaluator.Evaluator` receives and the column names of the results'
Parquet files. Every value a tolerance specification can produce is checked against the range
given here, which is the range the core accepts in a row.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from peginsert.errors import ConfigError, ParameterError
from peginsert.scenario_columns import COLUMNS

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


#: Every quantity a study may sample, in canonical order (the order of Parquet columns, of
#: evaluator inputs and of the dimensions of the samplers): the scenario row's columns, with
#: the core's ranges (:data:`peginsert.scenario_columns.COLUMNS`).
QUANTITIES: dict[str, Quantity] = {
    c.name: Quantity(c.name, c.unit, c.doc, c.lower, c.upper, c.lower_closed, c.upper_closed) for c in COLUMNS
}
