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
from peginsert.scenario_columns import COLUMNS, column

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
        """The allowed range in the core's words, with the unit (``"in [-0.05, 0.05] (m)"``):
        the column's (:attr:`peginsert.scenario_columns.ScenarioColumn.allowed`)."""
        return column(self.name).allowed

    def contains(self, value: float) -> bool:
        """True when ``value`` is finite and inside the range (as the core decides)."""
        return math.isfinite(value) and column(self.name).contains(value)

    def check(self, value: float, field: str, source: str | None = None) -> float:
        """``value`` as a float; raises :class:`~peginsert.ParameterError` (a
        :class:`~peginsert.ConfigError` when ``source`` names a file) naming ``field`` when it is
        outside the range, in the core's words."""
        v = float(value)
        if not self.contains(v):
            allowed = column(self.name).allowed_for(v)
            if source is not None:
                raise ConfigError(field, v, allowed, source)
            raise ParameterError(field, v, allowed)
        return v


#: Every quantity a study may sample, in canonical order (the order of Parquet columns, of
#: evaluator inputs and of the dimensions of the samplers): the scenario row's columns, with
#: the core's ranges (:data:`peginsert.scenario_columns.COLUMNS`).
QUANTITIES: dict[str, Quantity] = {
    c.name: Quantity(c.name, c.unit, c.doc, c.lower, c.upper, c.lower_closed, c.upper_closed) for c in COLUMNS
}
