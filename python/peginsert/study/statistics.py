"""Summary statistics of a study: exact binomial intervals, percentiles, counts by status.

Which rows each statistic uses:

- capture probability: all rows, ``captured`` true;
- success probability: all rows, status ``"inserted"``;
- peak contact force percentiles: rows that were captured and did not diverge, with a finite
  force (the force of a peg that never entered the chamfer, or of a diverged run, says nothing
  about the insertion);
- cycle time percentiles: the successful rows (status ``"inserted"``) with a finite time.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike
from scipy import stats  # type: ignore[import-untyped, unused-ignore]

from peginsert._json import finite_or_none
from peginsert.errors import ParameterError
from peginsert.study.evaluator import STUDY_STATUSES

__all__ = [
    "Percentiles",
    "StudySummary",
    "clopper_pearson",
    "percentiles",
    "status_counts",
    "summarize",
    "summary_from_parts",
]


def clopper_pearson(k: int, n: int, confidence: float = 0.95) -> tuple[float, float]:
    """Exact (Clopper-Pearson) two-sided confidence interval of a binomial proportion.

    Parameters
    ----------
    k : int
        Successes, ``0 <= k <= n``.
    n : int
        Trials, ``>= 1``.
    confidence : float, default 0.95
        Confidence level in (0, 1).

    Returns
    -------
    (float, float)
        ``(lower, upper)``: the ``alpha/2`` quantile of Beta(k, n - k + 1) and the ``1 - alpha/2``
        quantile of Beta(k + 1, n - k), with lower = 0 when k = 0 and upper = 1 when k = n.
    """
    for name, v in (("k", k), ("n", n)):
        if isinstance(v, bool) or not isinstance(v, (int, np.integer)):
            raise ParameterError(name, v, "an integer")
    if n < 1:
        raise ParameterError("n", n, "an integer >= 1")
    if not 0 <= k <= n:
        raise ParameterError("k", k, f"an integer in [0, n = {n}]")
    if not (isinstance(confidence, (int, float)) and 0.0 < confidence < 1.0):
        raise ParameterError("confidence", confidence, "a number in (0, 1)")
    alpha = 1.0 - float(confidence)
    lower = 0.0 if k == 0 else float(stats.beta.ppf(alpha / 2, k, n - k + 1))
    upper = 1.0 if k == n else float(stats.beta.ppf(1 - alpha / 2, k + 1, n - k))
    return (lower, upper)


@dataclass(frozen=True)
class Percentiles:
    """Percentiles of a quantity over the rows a statistic uses.

    Attributes
    ----------
    n : int
        Rows used.
    p50, p90, p99, max : float
        Percentiles (numpy's default linear interpolation) and maximum, in the quantity's
        unit; NaN when ``n`` is 0.
    """

    n: int
    p50: float
    p90: float
    p99: float
    max: float


def percentiles(values: ArrayLike) -> Percentiles:
    """:class:`Percentiles` of the finite entries of ``values`` (any shape)."""
    a = np.asarray(values, dtype=np.float64).ravel()
    a = a[np.isfinite(a)]
    if a.size == 0:
        return Percentiles(0, math.nan, math.nan, math.nan, math.nan)
    p50, p90, p99 = (float(x) for x in np.percentile(a, [50.0, 90.0, 99.0]))
    return Percentiles(int(a.size), p50, p90, p99, float(a.max()))


def status_counts(codes: ArrayLike, statuses: Sequence[str] = STUDY_STATUSES) -> dict[str, int]:
    """Rows per status, every status listed (zeros included), in the order of ``statuses``.

    Parameters
    ----------
    codes : array_like of int, shape (n,)
        Status codes, indices into ``statuses``.
    """
    c = np.asarray(codes).astype(np.int64, copy=False).ravel()
    if c.size and (c.min() < 0 or c.max() >= len(statuses)):
        raise ParameterError("status", int(c.min() if c.min() < 0 else c.max()), f"codes 0..{len(statuses) - 1}")
    counts = np.bincount(c, minlength=len(statuses))
    return {s: int(counts[i]) for i, s in enumerate(statuses)}


@dataclass(frozen=True)
class StudySummary:
    """The summary statistics of a study (see the module docstring for the rows each uses).

    Attributes
    ----------
    n : int
        Rows.
    counts : dict of str to int
        Rows per status, every status listed.
    confidence : float
        Level of the intervals.
    n_captured : int
        Rows with ``captured`` true.
    capture_probability : float
        ``n_captured / n``.
    capture_ci : (float, float)
        Clopper-Pearson interval of the capture probability.
    n_success : int
        Rows with status ``"inserted"``.
    success_probability : float
        ``n_success / n``.
    success_ci : (float, float)
        Clopper-Pearson interval of the success probability.
    peak_force_n : Percentiles
        Peak contact force (N) over captured, not diverged rows.
    cycle_time_s : Percentiles
        Cycle time (s) over successful rows.
    """

    n: int
    counts: dict[str, int]
    confidence: float
    n_captured: int
    capture_probability: float
    capture_ci: tuple[float, float]
    n_success: int
    success_probability: float
    success_ci: tuple[float, float]
    peak_force_n: Percentiles
    cycle_time_s: Percentiles

    def to_dict(self) -> dict[str, Any]:
        """Plain data (tuples as lists, NaN as None)."""
        plain: dict[str, Any] = _plain(asdict(self))
        return plain

    def to_json(self, indent: int | None = 2) -> str:
        """:meth:`to_dict` as JSON text."""
        return json.dumps(self.to_dict(), indent=indent, allow_nan=False)


def _plain(value: Any) -> Any:
    if isinstance(value, float):
        return finite_or_none(value)
    if isinstance(value, Mapping):
        return {str(k): _plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    return value


def summarize(
    status: ArrayLike,
    captured: ArrayLike,
    peak_force_n: ArrayLike,
    cycle_time_s: ArrayLike,
    *,
    statuses: Sequence[str] = STUDY_STATUSES,
    confidence: float = 0.95,
) -> StudySummary:
    """Summary statistics of a study's rows.

    Parameters
    ----------
    status : array_like of int, shape (n,)
        Status codes (indices into ``statuses``).
    captured : array_like of bool, shape (n,)
    peak_force_n, cycle_time_s : array_like of float, shape (n,)
        Peak contact force (N) and cycle time (s).
    statuses : sequence of str
        The status names; must contain ``"inserted"`` and ``"diverged"``.
    confidence : float, default 0.95
        Level of the Clopper-Pearson intervals.
    """
    codes = np.asarray(status).astype(np.int64, copy=False).ravel()
    cap = np.asarray(captured, dtype=bool).ravel()
    force = np.asarray(peak_force_n, dtype=np.float64).ravel()
    time = np.asarray(cycle_time_s, dtype=np.float64).ravel()
    n = int(codes.size)
    if n < 1:
        raise ParameterError("status", "empty", "at least one row")
    for name, a in (("captured", cap), ("peak_force_n", force), ("cycle_time_s", time)):
        if a.size != n:
            raise ParameterError(name, f"{a.size} rows", f"{n} rows, as status")
    inserted = codes == list(statuses).index("inserted")
    diverged = codes == list(statuses).index("diverged")
    return summary_from_parts(
        status_counts(codes, statuses),
        int(cap.sum()),
        force[cap & ~diverged],
        time[inserted],
        statuses=statuses,
        confidence=confidence,
    )


def summary_from_parts(
    counts: Mapping[str, int],
    n_captured: int,
    force_rows: ArrayLike,
    cycle_time_rows: ArrayLike,
    *,
    statuses: Sequence[str] = STUDY_STATUSES,
    confidence: float = 0.95,
) -> StudySummary:
    """The summary from its parts, for a caller that streams over the rows: the counts by
    status, the number captured, and the peak forces and cycle times of the rows each
    statistic uses (captured and not diverged; inserted) -- non-finite values are dropped."""
    n = int(sum(counts.values()))
    if n < 1:
        raise ParameterError("counts", dict(counts), "at least one row")
    n_success = int(counts.get("inserted", 0))
    return StudySummary(
        n=n,
        counts={s: int(counts.get(s, 0)) for s in statuses},
        confidence=float(confidence),
        n_captured=int(n_captured),
        capture_probability=n_captured / n,
        capture_ci=clopper_pearson(int(n_captured), n, confidence),
        n_success=n_success,
        success_probability=n_success / n,
        success_ci=clopper_pearson(n_success, n, confidence),
        peak_force_n=percentiles(force_rows),
        cycle_time_s=percentiles(cycle_time_rows),
    )
