"""The scenario row's columns as Python objects: name, unit, allowed range and meaning.

The table is the Rust core's (``_core.scenario_columns()``, ``_core.scenario_rules()``), the one
that checks every row a batch simulates; the study's quantities, :class:`~peginsert.Scenario`
and the geometry classes check their values against it, so a value Python accepts is one the
core accepts.
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from peginsert import _core
from peginsert.errors import ParameterError

__all__ = ["COLUMNS", "RULES", "ColumnRule", "ScenarioColumn", "check_column", "check_rules", "column"]


@dataclass(frozen=True)
class ScenarioColumn:
    """One column of a scenario row.

    Attributes
    ----------
    name : str
        The column's name (a study quantity's, a results' Parquet column's).
    unit : str
        SI unit, ``"1"`` for a dimensionless column.
    lower, upper : float
        The range's limits; ``-inf`` / ``inf`` where there is none on that side.
    lower_closed, upper_closed : bool
        Whether the limit itself is allowed.
    doc : str
        What the column holds, in one line.
    """

    name: str
    unit: str
    lower: float
    upper: float
    lower_closed: bool
    upper_closed: bool
    doc: str

    def contains(self, value: float) -> bool:
        """True when ``value`` is finite and inside the range (as the core decides)."""
        above = value >= self.lower if self.lower_closed else value > self.lower
        below = value <= self.upper if self.upper_closed else value < self.upper
        return above and below

    @property
    def allowed(self) -> str:
        """The range in the core's words: ``"in [-0.05, 0.05] (m)"``, ``"> 0 (N/m)"``, ``">= 0"``
        (no unit for a dimensionless column)."""
        return _core.column_allowed(self.name)

    def allowed_for(self, value: float) -> str:
        """What the core says is allowed when it refuses ``value``: ``"finite (m)"`` for a NaN
        or an infinity, else :attr:`allowed`."""
        return _core.column_allowed(self.name, float(value))


@dataclass(frozen=True)
class ColumnRule:
    """A limit one column puts on another: ``row[column] < factor * row[of]``.

    Attributes
    ----------
    column, of : str
        The column limited and the one limiting it.
    factor : float
        The factor on ``of``.
    words : str
        The limit as messages write it (``"peg_width/2"``).
    doc : str
        Why, in one line.
    """

    column: str
    factor: float
    of: str
    words: str
    doc: str

    def limit(self, of_value: float) -> float:
        """The exclusive upper limit of :attr:`column` when :attr:`of` is ``of_value``."""
        return self.factor * of_value

    def holds(self, value: float, of_value: float) -> bool:
        """True when ``value < factor * of_value`` (False for a NaN), as the core decides."""
        return value < self.factor * of_value

    def allowed(self, of_value: float) -> str:
        """The allowed range in the core's words: ``"in [0, peg_width/2 = 0.01) (m)"``."""
        return _core.rule_allowed(self.column, float(of_value))

    def allowed_of(self, value: float) -> str:
        """The allowed range of :attr:`of` in the core's words when :attr:`column` holds
        ``value``: ``"> peg_chamfer_width / 0.5 = 0.002 (m)"``."""
        return _core.rule_allowed(self.column, float(value), "of")


#: Every column, in row order.
COLUMNS: tuple[ScenarioColumn, ...] = tuple(ScenarioColumn(*c) for c in _core.scenario_columns())
#: The rules between columns, each checked after its column's own range.
RULES: tuple[ColumnRule, ...] = tuple(ColumnRule(*r) for r in _core.scenario_rules())

_BY_NAME = {c.name: c for c in COLUMNS}


def column(name: str) -> ScenarioColumn:
    """The column called ``name`` (a ``KeyError`` for another name)."""
    return _BY_NAME[name]


def check_column(name: str, value: float, field: str | None = None) -> float:
    """``value`` as a float when column ``name`` allows it; else raises
    :class:`~peginsert.ParameterError` naming ``field`` (default: ``name``) with the allowed
    range in words."""
    c = _BY_NAME[name]
    where = name if field is None else field
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Real):
        raise ParameterError(where, value, c.allowed)
    v = float(value)
    if not (math.isfinite(v) and c.contains(v)):
        raise ParameterError(where, v, c.allowed_for(v))
    return v


def check_rules(values: Mapping[str, float], fields: Mapping[str, str] | None = None) -> None:
    """Checks every rule whose two columns are in ``values`` (name -> value); raises
    :class:`~peginsert.ParameterError` naming ``fields[column]`` (default: the column) for the
    first that fails."""
    for r in RULES:
        if r.column in values and r.of in values and not r.holds(float(values[r.column]), float(values[r.of])):
            field = r.column if fields is None else fields.get(r.column, r.column)
            raise ParameterError(field, float(values[r.column]), r.allowed(float(values[r.of])))
