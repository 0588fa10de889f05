"""What-if changes of a study's tolerances: their text form, the changed specification, and the
estimate of a changed study's success from the existing rows by importance re-weighting.

A change is written ``QUANTITY.FIELD OP VALUE`` (several separated by ``,`` or ``;``)::

    peg_chamfer_width.sigma*=0.5       halve the spread, same mean
    dy.mean+=2e-5                      shift the distribution by 20 um
    dz.bounds=[-6e-5, 6e-5]            new truncation (normal) or range (uniform)

``FIELD`` is ``sigma`` (a normal's standard deviation; for a uniform its standard deviation
``(hi - lo)/sqrt(12)``: the range is scaled about its midpoint), ``mean`` (a normal's mean; a
uniform's range is shifted) or ``bounds`` (only ``=``); ``OP`` is ``=``, ``*=``, ``+=`` or
``-=``. Alternatively a TOML file whose ``[tolerances]`` table replaces the tolerances it lists.
A change may only name quantities the study varies, and must leave a valid distribution
(positive sigma, lower < upper, mean inside the bounds): otherwise a
:class:`~peginsert.ConfigError` or :class:`~peginsert.ParameterError` names the field, the
value and what is allowed, before anything is run.

Re-weighting (:func:`reweighted_success`): the rows were drawn from the densities ``p_i`` of the
studied tolerances; under the changed ones ``q_i`` each row has weight
``w = prod_i q_i(x_i) / p_i(x_i)`` and the changed success is the self-normalised mean
``sum w s / sum w``. Its precision is that of ``ESS = (sum w)^2 / sum w^2`` rows (Kish's effective
sample size); the interval is the Clopper-Pearson interval with the effective counts
(Korn and Graubard, 1998). The estimate is refused, with the reason, when the ESS is under a
threshold or when the changed distribution reaches where the study has no rows.
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from os import PathLike
from pathlib import Path
from typing import Any, cast

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy import stats  # type: ignore[import-untyped, unused-ignore]

from peginsert.errors import ConfigError, ParameterError
from peginsert.study.tolerances import Tolerance, ToleranceSpec

__all__ = [
    "FIELDS",
    "OPERATORS",
    "Change",
    "ReweightedEstimate",
    "apply_changes",
    "density_ratio",
    "describe",
    "effective_interval",
    "parse_changes",
    "reweighted_success",
    "scaled_spread",
]

#: The fields a change may set.
FIELDS: tuple[str, ...] = ("sigma", "mean", "bounds")
#: The operators of a change.
OPERATORS: tuple[str, ...] = ("*=", "+=", "-=", "=")

_SYNTAX = (
    'QUANTITY.FIELD OP VALUE, e.g. "peg_chamfer_width.sigma*=0.5" (FIELD one of sigma, mean, bounds; '
    "OP one of =, *=, +=, -=; bounds only with = [LO, HI]), several separated by ',' or ';', or a TOML file "
    "with a [tolerances] table"
)
_CHANGE = re.compile(r"^\s*([A-Za-z_][A-Za-z0-9_]*)\.([A-Za-z_]+)\s*(\*=|\+=|-=|=)\s*(.+?)\s*$")
_PAIR = re.compile(r"^\[\s*([^,\]]+?)\s*,\s*([^,\]]+?)\s*\]$")
_SQRT12 = math.sqrt(12.0)


@dataclass(frozen=True)
class Change:
    """One change of one tolerance.

    Attributes
    ----------
    quantity : str
        The quantity (a varied one of the study).
    field : {"sigma", "mean", "bounds"}
    op : {"=", "*=", "+=", "-="}
    value : float or (float, float)
        In the quantity's unit (a factor for ``*=``); a pair for ``bounds``.
    """

    quantity: str
    field: str
    op: str
    value: float | tuple[float, float]

    def __str__(self) -> str:
        v = self.value
        text = f"[{v[0]!r}, {v[1]!r}]" if isinstance(v, tuple) else f"{v:g}"
        return f"{self.quantity}.{self.field}{self.op}{text}"


def _float(text: str, where: str, field: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise ConfigError("what_if", where, _SYNTAX) from None
    if not math.isfinite(v):
        raise ParameterError(field, v, "a finite number")
    return v


def parse_changes(text: str) -> tuple[Change, ...]:
    """The changes of a what-if written as text (see the module docstring).

    Raises
    ------
    ConfigError
        ``field`` ``"what_if"``: malformed text, an unknown field or operator.
    """
    if not isinstance(text, str) or not text.strip():
        raise ConfigError("what_if", text, _SYNTAX)
    parts = [p for p in re.split(r"[;,](?![^\[]*\])", text) if p.strip()]
    out = []
    for part in parts:
        m = _CHANGE.match(part)
        if m is None:
            raise ConfigError("what_if", part.strip(), _SYNTAX)
        name, field, op, raw = m.groups()
        if field not in FIELDS:
            raise ConfigError(f"what_if.{name}", field, f"a field, one of {', '.join(FIELDS)}")
        value: float | tuple[float, float]
        if field == "bounds":
            pair = _PAIR.match(raw)
            if op != "=" or pair is None:
                raise ConfigError(f"what_if.{name}.bounds", f"{op}{raw}", "= [LO, HI] (bounds are set, not scaled)")
            where = part.strip()
            value = (
                _float(pair.group(1), where, f"what_if.{name}.bounds[0]"),
                _float(pair.group(2), where, f"what_if.{name}.bounds[1]"),
            )
        else:
            value = _float(raw, part.strip(), f"what_if.{name}.{field}")
        out.append(Change(name, field, op, value))
    return tuple(out)


def _op(old: float, op: str, v: float) -> float:
    return {"=": v, "*=": old * v, "+=": old + v, "-=": old - v}[op]


def scaled_spread(t: Tolerance, factor: float) -> Tolerance:
    """``t`` with its spread multiplied by ``factor`` and the same mean: a normal's sigma (its
    bounds kept), a uniform's range about its midpoint. Raises
    :class:`~peginsert.ParameterError` for a factor that is not finite and > 0 or a fixed ``t``."""
    if not (isinstance(factor, (int, float)) and math.isfinite(factor) and factor > 0):
        raise ParameterError(f"what_if.{t.name}.sigma", factor, "a factor finite and > 0")
    return _apply(t, Change(t.name, "sigma", "*=", float(factor)))


def _apply(t: Tolerance, c: Change) -> Tolerance:
    field = f"what_if.{t.name}.{c.field}"
    if not t.varied:
        raise ConfigError("what_if", t.name, "a quantity the study varies (this one is fixed)")
    try:
        if c.field == "bounds":
            lo, hi = cast(tuple[float, float], c.value)
            if t.distribution in ("uniform", "loguniform"):
                return Tolerance(t.name, t.distribution, bounds=(lo, hi))
            return Tolerance.normal(t.name, cast(float, t.mean), cast(float, t.sigma), (lo, hi))
        v = cast(float, c.value)
        if t.distribution == "normal":
            mean, sigma = cast(float, t.mean), cast(float, t.sigma)
            if c.field == "sigma":
                new_sigma = _op(sigma, c.op, v)
                if not new_sigma > 0:
                    raise ParameterError(field, new_sigma, f"finite and > 0 (sigma {sigma:g} {c.op} {v:g})")
                return Tolerance.normal(t.name, mean, new_sigma, t.bounds)
            return Tolerance.normal(t.name, _op(mean, c.op, v), sigma, t.bounds)
        lo, hi = cast(tuple[float, float], t.bounds)
        if t.distribution == "loguniform":
            if c.field != "sigma" or c.op != "*=":
                raise ParameterError(
                    field, v, "a log-uniform tolerance changes by its bounds or by sigma*=FACTOR (its log-width)"
                )
            centre, half_log = math.sqrt(lo) * math.sqrt(hi), 0.5 * math.log(hi / lo) * v
            return Tolerance.loguniform(t.name, centre * math.exp(-half_log), centre * math.exp(half_log))
        mid, half = 0.5 * (lo + hi), 0.5 * (hi - lo)
        if c.field == "sigma":
            new_sigma = _op((hi - lo) / _SQRT12, c.op, v)
            if not new_sigma > 0:
                raise ParameterError(
                    field, new_sigma, f"finite and > 0 (the uniform's sigma {(hi - lo) / _SQRT12:g} {c.op} {v:g})"
                )
            half = 0.5 * new_sigma * _SQRT12
        else:
            mid = _op(mid, c.op, v)
        return Tolerance.uniform(t.name, mid - half, mid + half)
    except ParameterError as e:
        if e.field.startswith("what_if."):
            raise
        raise ParameterError(field, e.value, e.allowed) from None


def apply_changes(
    spec: ToleranceSpec, changes: str | PathLike[str] | Sequence[Change] | ToleranceSpec
) -> tuple[ToleranceSpec, tuple[str, ...]]:
    """The specification ``spec`` with ``changes`` applied, and the changed quantities.

    Parameters
    ----------
    spec : ToleranceSpec
        The studied tolerances.
    changes : str, path, sequence of Change or ToleranceSpec
        Text (:func:`parse_changes`), a TOML file (a path ending in ``.toml``, or an existing
        file) whose ``[tolerances]`` table replaces the tolerances it lists, parsed changes, or
        the replacing tolerances.

    Raises
    ------
    ConfigError
        A change naming a quantity the study does not vary, or malformed text.
    ParameterError
        A change leaving an invalid distribution (sigma <= 0, reversed bounds, a mean outside
        the bounds); ``field`` ``"what_if.QUANTITY.FIELD"``.
    """
    varied = spec.varied
    allowed = f"a quantity the study varies, one of {', '.join(varied)}"
    if isinstance(changes, ToleranceSpec) or (
        isinstance(changes, (str, PathLike)) and (str(changes).endswith(".toml") or Path(changes).is_file())
    ):
        new = changes if isinstance(changes, ToleranceSpec) else ToleranceSpec.from_toml(changes)
        for t in new:
            if t.name not in varied:
                raise ConfigError("what_if", t.name, allowed)
        names = tuple(t.name for t in new if t != spec[t.name])
        by_name = {t.name: t for t in spec} | {t.name: t for t in new}
        return ToleranceSpec(tuple(by_name.values())), names
    parsed = parse_changes(changes) if isinstance(changes, str) else tuple(cast(Sequence[Change], changes))
    if not parsed:
        raise ConfigError("what_if", "", _SYNTAX)
    current = {t.name: t for t in spec}
    for c in parsed:
        if c.quantity not in varied:
            raise ConfigError("what_if", c.quantity, allowed)
        current[c.quantity] = _apply(current[c.quantity], c)
    new_spec = ToleranceSpec(tuple(current.values()))
    return new_spec, tuple(t.name for t in new_spec if t != spec[t.name])


def _logpdf(t: Tolerance, x: NDArray[np.float64]) -> NDArray[np.float64]:
    if t.distribution == "uniform":
        lo, hi = cast(tuple[float, float], t.bounds)
        return np.where((x >= lo) & (x <= hi), -math.log(hi - lo), -np.inf)
    if t.distribution == "loguniform":
        lo, hi = cast(tuple[float, float], t.bounds)
        with np.errstate(divide="ignore", invalid="ignore"):
            inside = -np.log(x) - math.log(math.log(hi / lo))
        return np.where((x >= lo) & (x <= hi), inside, -np.inf)
    mean, sigma = cast(float, t.mean), cast(float, t.sigma)
    if t.bounds is None:
        return np.asarray(stats.norm.logpdf(x, mean, sigma), dtype=np.float64)
    lo, hi = t.bounds
    mass = float(stats.norm.cdf(hi, mean, sigma) - stats.norm.cdf(lo, mean, sigma))
    norm = sigma * math.sqrt(2.0 * math.pi) * mass
    if not (math.isfinite(norm) and norm > 0):
        # The bounds hold a sliver of the normal (a sigma of 1e300 about them, or bounds far in
        # its tail) and the plain mass underflows: scipy's truncated normal works in logs.
        a, b = (lo - mean) / sigma, (hi - mean) / sigma
        if b - a < 1e-6:  # the normal is flat over the bounds: uniform on them, to 1e-12
            return np.where((x >= lo) & (x <= hi), -math.log(hi - lo), -np.inf)
        return np.asarray(stats.truncnorm.logpdf(x, a, b, loc=mean, scale=sigma), dtype=np.float64)
    z = (x - mean) / sigma
    inside = -0.5 * z * z - math.log(norm)
    return np.where((x >= lo) & (x <= hi), inside, -np.inf)


def _mass_outside(new: Tolerance, old: Tolerance) -> float:
    """The probability the changed tolerance puts outside the studied one's support."""
    if old.bounds is None:
        return 0.0
    lo, hi = old.bounds
    if new.distribution == "uniform":
        a, b = cast(tuple[float, float], new.bounds)
        return (max(0.0, lo - a) + max(0.0, b - hi)) / (b - a)
    if new.distribution == "loguniform":
        a, b = cast(tuple[float, float], new.bounds)
        log = math.log
        below = log(min(lo, b) / a) if lo > a else 0.0
        above = log(b / max(hi, a)) if b > hi else 0.0
        return (below + above) / log(b / a)
    mean, sigma = cast(float, new.mean), cast(float, new.sigma)
    if new.bounds is None:
        return float(stats.norm.cdf(lo, mean, sigma) + stats.norm.sf(hi, mean, sigma))
    a, b = new.bounds
    if a >= lo and b <= hi:
        return 0.0
    dist = stats.truncnorm((a - mean) / sigma, (b - mean) / sigma, mean, sigma)
    return float(dist.cdf(lo) + dist.sf(hi))


def density_ratio(old: Tolerance, new: Tolerance, x: ArrayLike) -> NDArray[np.float64]:
    """``q(x) / p(x)``, the changed tolerance's density over the studied one's, at the studied
    rows ``x`` (shape (n,), the quantity's unit); 0 where the changed one has no density."""
    xa = np.asarray(x, dtype=np.float64)
    return np.asarray(np.exp(_logpdf(new, xa) - _logpdf(old, xa)), dtype=np.float64)


def effective_interval(p: float, n_eff: float, confidence: float = 0.95) -> tuple[float, float]:
    """Clopper-Pearson interval of a proportion ``p`` estimated with the precision of ``n_eff``
    rows (effective counts ``p n_eff`` of ``n_eff``; Korn and Graubard, 1998)."""
    alpha = 1.0 - confidence
    k = p * n_eff
    lower = 0.0 if k <= 0 else float(stats.beta.ppf(alpha / 2, k, n_eff - k + 1))
    upper = 1.0 if k >= n_eff else float(stats.beta.ppf(1 - alpha / 2, k + 1, n_eff - k))
    return (lower, upper)


@dataclass(frozen=True)
class ReweightedEstimate:
    """The success of a changed study estimated from the studied rows.

    Attributes
    ----------
    change : str
        What was changed (``"peg_chamfer_width.sigma*=0.5"``).
    quantities : tuple of str
        The changed quantities.
    n : int
        Rows re-weighted.
    ess : float
        Kish's effective sample size of the weights (rows).
    success : float or None
        Estimated success probability; None when refused.
    ci : (float, float) or None
        Its interval at the settings' confidence; None when refused.
    refused : str or None
        Why no estimate is given (too few effective rows, mass outside the rows), else None.
    """

    change: str
    quantities: tuple[str, ...]
    n: int
    ess: float
    success: float | None
    ci: tuple[float, float] | None
    refused: str | None

    def to_dict(self) -> dict[str, Any]:
        """Plain data."""
        return {
            "change": self.change,
            "quantities": list(self.quantities),
            "n": self.n,
            "ess": self.ess,
            "success_probability": self.success,
            "success_ci": None if self.ci is None else list(self.ci),
            "refused": self.refused,
        }


def reweighted_success(
    old: ToleranceSpec,
    new: ToleranceSpec,
    columns: Mapping[str, ArrayLike],
    success: ArrayLike,
    *,
    change: str,
    min_ess: float = 100.0,
    confidence: float = 0.95,
) -> ReweightedEstimate:
    """Success under the tolerances ``new`` from rows drawn under ``old`` (see the module
    docstring).

    Parameters
    ----------
    old, new : ToleranceSpec
        The studied and the changed tolerances (same quantities).
    columns : mapping of str to array_like, shape (n,)
        The studied rows' values of (at least) every quantity whose tolerance differs.
    success : array_like of bool, shape (n,)
        Whether each row inserted.
    change : str
        How to name the change in the result.
    min_ess : float, default 100
        Refuse when the effective sample size is below this (rows).
    confidence : float, default 0.95
        Level of the interval.
    """
    s = np.asarray(success, dtype=np.float64).ravel()
    n = int(s.size)
    names = tuple(t.name for t in new if t.name in old and t != old[t.name])
    for name in names:
        if name not in columns or np.asarray(columns[name]).size != n:
            raise ParameterError(
                f"columns[{name!r}]",
                "missing" if name not in columns else np.asarray(columns[name]).size,
                f"the {n} studied values of every changed quantity",
            )
    logw = np.zeros(n)
    for name in names:
        o, q = old[name], new[name]
        outside = _mass_outside(q, o)
        if outside > 1e-9:
            lo, hi = cast(tuple[float, float], o.bounds)
            return ReweightedEstimate(
                change,
                names,
                n,
                0.0,
                None,
                None,
                f"the changed {name} puts {100 * outside:.2g} % of parts outside the studied range "
                f"[{lo:g}, {hi:g}], where the study has no rows",
            )
        if not q.varied:
            return ReweightedEstimate(
                change, names, n, 0.0, None, None, f"{name} fixed has no density to re-weight by: simulate it instead"
            )
        logw += _logpdf(q, np.asarray(columns[name], dtype=np.float64)) - _logpdf(
            o, np.asarray(columns[name], dtype=np.float64)
        )
    w = np.exp(logw - (np.max(logw) if n and np.isfinite(np.max(logw)) else 0.0))
    sw, sw2 = float(w.sum()), float(np.dot(w, w))
    ess = sw * sw / sw2 if sw2 > 0 else 0.0
    if ess < min_ess:
        return ReweightedEstimate(
            change,
            names,
            n,
            ess,
            None,
            None,
            f"effective sample size {ess:.0f} rows < {min_ess:g}: the changed distribution "
            "weighs too few of the study's rows; simulate it (peginsert study --what-if)",
        )
    p = float(np.dot(w, s) / sw)
    var = float(np.dot(w * w, (s - p) ** 2)) / (sw * sw)
    n_eff = ess if var <= 0 else min(ess, p * (1 - p) / var)
    return ReweightedEstimate(change, names, n, ess, p, effective_interval(p, n_eff, confidence), None)


def describe(changes: str | PathLike[str] | Sequence[Change] | ToleranceSpec) -> str:
    """A short text naming ``changes``."""
    if isinstance(changes, ToleranceSpec):
        return ", ".join(changes.names)
    if isinstance(changes, (str, PathLike)):
        return str(changes)
    return ", ".join(str(c) for c in changes)
