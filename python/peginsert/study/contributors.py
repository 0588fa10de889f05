"""What to tighten: each varied quantity's share of the peak force's and of the outcome's
variation, from a study's rows (no new simulation); the success by bin of the leading
contributors with the range in which the plan meets a requested probability; and the success
if a leading contributor's spread were halved, by re-weighting the rows.

Method (docs/method.md, "What to tighten"):

- **Shares**: the first-order Sobol' index ``S1_i = Var(E[Y | x_i]) / Var(Y)`` of ``Y`` the peak
  force (over the rows whose force is meaningful: captured, not diverged, finite) and ``Y`` the
  failure indicator (``status != "inserted"``, every row), estimated on the given rows by
  RBD-FAST (``SALib.analyze.rbd_fast``: sort the rows by ``x_i``, read ``Y`` in that order, the
  power of the first ``harmonics`` Fourier harmonics over the total, bias-corrected), with
  SALib's bootstrap half-width as the interval (``S1 +- conf``), computed with the bootstrap's
  periodograms batched (:mod:`peginsert.study.rbd_fast`: SALib's numbers to the bit). Sobol' total indices need a
  design of their own and are not claimed. Without SALib (``pip install 'peginsert[analysis]'``)
  the share is the squared Spearman rank correlation, with a Fisher-z interval, and the result
  says so.
- **Sign**: the Spearman rank correlation of ``x_i`` with ``Y``, ``+`` when its interval is above
  0 (more of the quantity, more force or more failures), ``-`` below, ``~`` when no monotone
  trend is resolved (the quantity may still matter, at both ends).
- **Failure regions**: the success fraction in each of ``bins`` equal-count bins of a leading
  contributor, with Clopper-Pearson intervals, and the widest run of adjacent bins whose pooled
  success has its lower confidence bound at or above the requested probability.
- **What-if**: see :mod:`peginsert.study.what_if`.

Every number depends only on the rows, in index order, and the study's seed (the bootstrap's
generator derives from it): a study run with any thread count, chunk size or resumption gives
the same result.
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy import stats  # type: ignore[import-untyped, unused-ignore]

from peginsert._json import finite_or_none
from peginsert.errors import ParameterError, PeginsertError
from peginsert.study.quantities import QUANTITIES
from peginsert.study.rbd_fast import first_order_indices
from peginsert.study.sampling import derived_generator
from peginsert.study.statistics import clopper_pearson
from peginsert.study.storage import StudyDirectoryError, iter_chunks, read_manifest, status_codes
from peginsert.study.tolerances import ToleranceSpec
from peginsert.study.what_if import ReweightedEstimate, reweighted_success, scaled_spread

__all__ = [
    "CONTRIBUTOR_METHODS",
    "DEFAULT_CONTRIBUTOR_SETTINGS",
    "ContributorSettings",
    "ContributorsResult",
    "FailureRegion",
    "contributors_of",
    "find_contributors",
    "min_rows",
    "salib_available",
]

#: ``"auto"``: RBD-FAST when SALib is installed, else rank correlations.
CONTRIBUTOR_METHODS: tuple[str, ...] = ("auto", "rbd_fast", "spearman")


@dataclass(frozen=True)
class ContributorSettings:
    """The tunables of the contributors analysis, with their defaults.

    Attributes
    ----------
    method : {"auto", "rbd_fast", "spearman"}, default "auto"
        How the shares are estimated (see the module docstring).
    resamples : int, default 100
        Bootstrap resamples of SALib's interval.
    confidence : float, default 0.95
        Level of every interval.
    harmonics : int, default 10
        RBD-FAST's interference parameter ``M`` (harmonics summed).
    max_rows : int, default 10000
        Rows given to RBD-FAST: the study's first (a prefix of a Sobol', Latin hypercube or
        random sample is a sample of the same population). Its cost grows with them and its
        interval shrinks as ``1/sqrt(rows)``; the signs, bins and what-ifs use every row.
    bins : int, default 10
        Equal-count bins of a leading contributor (deciles).
    leading : int, default 3
        Contributors given failure regions and a what-if.
    probability : float, default 0.99
        Success the failure regions' range must meet (at its lower confidence bound).
    spread_scale : float, default 0.5
        The what-if's factor on a leading contributor's spread (same mean).
    min_ess : float, default 100
        Fewer effective rows than this and the what-if is refused.
    """

    method: str = "auto"
    resamples: int = 100
    confidence: float = 0.95
    harmonics: int = 10
    max_rows: int = 10000
    bins: int = 10
    leading: int = 3
    probability: float = 0.99
    spread_scale: float = 0.5
    min_ess: float = 100.0

    def __post_init__(self) -> None:
        if self.method not in CONTRIBUTOR_METHODS:
            raise ParameterError("method", self.method, f"one of {', '.join(CONTRIBUTOR_METHODS)}")
        for name, low in (("resamples", 2), ("harmonics", 1), ("max_rows", 100), ("bins", 2), ("leading", 1)):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < low:
                raise ParameterError(name, v, f"an integer >= {low}")
        for name in ("confidence", "probability"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not 0.0 < v < 1.0:
                raise ParameterError(name, v, "a number in (0, 1)")
        if not (
            isinstance(self.spread_scale, (int, float)) and 0.0 < self.spread_scale and math.isfinite(self.spread_scale)
        ):
            raise ParameterError("spread_scale", self.spread_scale, "finite and > 0")
        if not (isinstance(self.min_ess, (int, float)) and self.min_ess >= 1.0):
            raise ParameterError("min_ess", self.min_ess, "a number >= 1 (rows)")


#: The defaults.
DEFAULT_CONTRIBUTOR_SETTINGS = ContributorSettings()


@dataclass(frozen=True)
class FailureRegion:
    """The success by bin of one quantity.

    Attributes
    ----------
    name : str
    edges : ndarray, shape (bins + 1,)
        Bin edges in the quantity's unit (quantiles of the rows).
    n, k : ndarray of int, shape (bins,)
        Rows and successes per bin.
    success : ndarray, shape (bins,)
        ``k / n``.
    ci : ndarray, shape (bins, 2)
        Clopper-Pearson intervals.
    probability : float
        The requested success.
    success_range : (float, float) or None
        The widest run of adjacent bins whose pooled success's lower bound is >= ``probability``
        (the quantity's unit); None when there is none.
    range_success : float or None
        The pooled success in that range.
    range_ci : (float, float) or None
    """

    name: str
    edges: NDArray[np.float64]
    n: NDArray[np.int64]
    k: NDArray[np.int64]
    success: NDArray[np.float64]
    ci: NDArray[np.float64]
    probability: float
    success_range: tuple[float, float] | None
    range_success: float | None
    range_ci: tuple[float, float] | None

    def to_dict(self) -> dict[str, Any]:
        """Plain data."""
        return {
            "name": self.name,
            "edges": self.edges.tolist(),
            "n": self.n.tolist(),
            "k": self.k.tolist(),
            "success": self.success.tolist(),
            "ci": self.ci.tolist(),
            "probability": self.probability,
            "success_range": None if self.success_range is None else list(self.success_range),
            "range_success": self.range_success,
            "range_ci": None if self.range_ci is None else list(self.range_ci),
        }


@dataclass(frozen=True)
class ContributorsResult:
    """The contributors of a study, ranked (largest share of failure first; by force share
    when nothing fails or everything does).

    Attributes
    ----------
    method : {"rbd_fast", "spearman"}
        How the shares were estimated.
    note : str
        What the shares are, and when SALib was missing, that they are rank correlations alone.
    names : tuple of str, length d
        The varied quantities, ranked.
    force_share, failure_share : ndarray, shape (d,)
        First-order shares (dimensionless, nominally in [0, 1]; an estimate may be slightly
        negative) of the peak force and of failure; NaN when that output does not vary.
    force_ci, failure_ci : ndarray, shape (d, 2)
        Their intervals.
    force_rho, failure_rho : ndarray, shape (d,)
        Spearman rank correlations with the peak force and with failure.
    force_sign, failure_sign : tuple of str
        ``"+"``, ``"-"`` or ``"~"`` (see the module docstring); ``""`` when the output does not vary.
    n : int
        Rows.
    n_force : int
        Rows with a meaningful peak force.
    rows_analysed : int
        Rows given to the share estimate.
    n_success : int
        Rows inserted.
    regions : tuple of FailureRegion
        Of the leading contributors, in rank order.
    what_if : tuple of ReweightedEstimate
        The leading contributors' spread scaled by ``settings.spread_scale``, in rank order.
    settings : ContributorSettings
    """

    method: str
    note: str
    names: tuple[str, ...]
    force_share: NDArray[np.float64]
    force_ci: NDArray[np.float64]
    force_rho: NDArray[np.float64]
    force_sign: tuple[str, ...]
    failure_share: NDArray[np.float64]
    failure_ci: NDArray[np.float64]
    failure_rho: NDArray[np.float64]
    failure_sign: tuple[str, ...]
    n: int
    n_force: int
    rows_analysed: int
    n_success: int
    regions: tuple[FailureRegion, ...]
    what_if: tuple[ReweightedEstimate, ...]
    settings: ContributorSettings = field(default=DEFAULT_CONTRIBUTOR_SETTINGS)

    @property
    def leading(self) -> tuple[str, ...]:
        """The leading contributors (those with failure regions and a what-if)."""
        return tuple(r.name for r in self.regions)

    def to_dict(self) -> dict[str, Any]:
        """Plain data (NaN as None): ``method``, ``note``, the counts, ``quantities`` (one entry
        per quantity, ranked), ``regions`` and ``what_if``. The shares and their intervals are
        clipped at 0 (a share of variance is not negative: an estimate below 0 is the
        estimator's noise), each share's own estimate kept as ``*_share_estimate``, and
        ``share_noise`` is the largest excursion of an estimate below 0 (0 if none)."""
        what = {w.quantities[0]: w for w in self.what_if if w.quantities}
        rows = []
        for i, name in enumerate(self.names):
            w = what.get(name)
            rows.append(
                {
                    "name": name,
                    "unit": QUANTITIES[name].unit,
                    "force_share": _at_least_zero(self.force_share[i]),
                    "force_ci": [_at_least_zero(x) for x in self.force_ci[i]],
                    "force_share_estimate": finite_or_none(self.force_share[i]),
                    "force_rho": finite_or_none(self.force_rho[i]),
                    "force_sign": self.force_sign[i],
                    "failure_share": _at_least_zero(self.failure_share[i]),
                    "failure_ci": [_at_least_zero(x) for x in self.failure_ci[i]],
                    "failure_share_estimate": finite_or_none(self.failure_share[i]),
                    "failure_rho": finite_or_none(self.failure_rho[i]),
                    "failure_sign": self.failure_sign[i],
                    "what_if": None if w is None else w.to_dict(),
                }
            )
        estimates = np.concatenate([self.force_share, self.failure_share])
        below = estimates[np.isfinite(estimates) & (estimates < 0)]
        return {
            "method": self.method,
            "note": self.note,
            "share_noise": float(-below.min()) if below.size else 0.0,
            "n": self.n,
            "n_force_rows": self.n_force,
            "rows_analysed": self.rows_analysed,
            "n_success": self.n_success,
            "success_probability": self.n_success / self.n,
            "confidence": self.settings.confidence,
            "spread_scale": self.settings.spread_scale,
            "quantities": rows,
            "regions": [r.to_dict() for r in self.regions],
            "what_if": [w.to_dict() for w in self.what_if],
        }


def salib_available() -> bool:
    """Whether SALib can be imported (``pip install 'peginsert[analysis]'``)."""
    try:
        import SALib.analyze.rbd_fast  # type: ignore[import-untyped, unused-ignore]  # noqa: F401
    except ImportError:
        return False
    return True


def _ranks(a: NDArray[np.float64]) -> NDArray[np.float64]:
    return np.asarray(stats.rankdata(a), dtype=np.float64)


def _input_ranks(a: NDArray[np.float64]) -> NDArray[np.float64]:
    """Ranks of a sampled quantity: ordinal (one sort) where its values are distinct, as the
    samplers' continuous values are; averaged over ties otherwise."""
    order = np.argsort(a)
    s = a[order]
    if s.size > 1 and not bool(np.all(s[1:] > s[:-1])):
        return _ranks(a)
    r = np.empty(a.size, dtype=np.float64)
    r[order] = np.arange(1, a.size + 1, dtype=np.float64)
    return r


def _column_ranks(x: NDArray[np.float64]) -> NDArray[np.float64]:
    """Ranks of each column of ``x`` (n, d), ties averaged, centred: shape (n, d)."""
    r = np.column_stack([_input_ranks(x[:, i]) for i in range(x.shape[1])]) if x.shape[1] else np.empty(x.shape)
    return np.asarray(r - (x.shape[0] + 1) / 2.0, dtype=np.float64)


def _spearman(rx: NDArray[np.float64], y_ranks: NDArray[np.float64]) -> float:
    """Spearman correlation from the centred ranks ``rx`` of x and the ranks of y."""
    ry = y_ranks - y_ranks.mean()
    den = math.sqrt(float(np.dot(rx, rx)) * float(np.dot(ry, ry)))
    return float(np.dot(rx, ry)) / den if den > 0 else math.nan


def _rho_ci(rho: float, n: int, confidence: float) -> tuple[float, float]:
    """Fisher-z interval of a Spearman correlation (standard error sqrt(1.06 / (n - 3)))."""
    if not math.isfinite(rho) or n < 5:
        return (math.nan, math.nan)
    z = math.atanh(min(max(rho, -0.999999), 0.999999))
    h = float(stats.norm.ppf(0.5 + confidence / 2)) * math.sqrt(1.06 / (n - 3))
    return (math.tanh(z - h), math.tanh(z + h))


def _sign(rho: float, n: int, confidence: float) -> str:
    lo, hi = _rho_ci(rho, n, confidence)
    if not math.isfinite(lo):
        return ""
    return "+" if lo > 0 else "-" if hi < 0 else "~"


def min_rows(settings: ContributorSettings) -> int:
    """The fewest rows RBD-FAST is given shares for: ten per harmonic (its bootstrap uses half
    of them, and its bias correction ``2 M / rows`` must stay small)."""
    return 10 * settings.harmonics


def _shares(
    x: NDArray[np.float64],
    rx: NDArray[np.float64],
    y: NDArray[np.float64],
    names: tuple[str, ...],
    method: str,
    settings: ContributorSettings,
    seed: int,
    purpose: str,
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64], int]:
    """Shares (d,), their intervals (d, 2), Spearman rhos (d,) over every row (``rx``: the
    centred ranks of ``x``), and the rows the shares used."""
    d = len(names)
    nan = np.full(d, math.nan)
    if y.size < 5 or np.ptp(y) == 0:
        return nan, np.full((d, 2), math.nan), nan.copy(), int(y.size)
    y_ranks = _ranks(y)
    rho = np.array([_spearman(rx[:, i], y_ranks) for i in range(d)])
    m = min(int(y.size), settings.max_rows)
    xs, ys = x[:m], y[:m]
    if method == "rbd_fast" and m < min_rows(settings):
        return nan, np.full((d, 2), math.nan), rho, m
    if method == "spearman" or np.ptp(ys) == 0:
        ci = np.array([_rho_ci(r, int(y.size), settings.confidence) for r in rho])
        share = rho**2
        sq = np.sort(ci**2, axis=1)
        sq[(ci[:, 0] < 0) & (ci[:, 1] > 0), 0] = 0.0
        return share, sq, rho, int(y.size)
    s1, conf = first_order_indices(
        xs,
        ys,
        harmonics=settings.harmonics,
        resamples=settings.resamples,
        confidence=settings.confidence,
        seed=derived_generator(seed, "contributors", purpose),
    )
    return s1, np.column_stack([s1 - conf, s1 + conf]), rho, m


def _region(
    name: str, x: NDArray[np.float64], ok: NDArray[np.bool_], settings: ContributorSettings, probability: float
) -> FailureRegion:
    b = settings.bins
    edges = np.asarray(np.quantile(x, np.linspace(0.0, 1.0, b + 1)), dtype=np.float64)
    which = np.clip(np.searchsorted(edges[1:-1], x, side="right"), 0, b - 1)
    n = np.bincount(which, minlength=b).astype(np.int64)
    k = np.bincount(which, weights=ok.astype(np.float64), minlength=b).round().astype(np.int64)
    c = settings.confidence
    ci = np.array([clopper_pearson(int(k[i]), int(n[i]), c) if n[i] else (math.nan, math.nan) for i in range(b)])
    success = np.where(n > 0, k / np.maximum(n, 1), math.nan)
    best: tuple[int, float, int, int] | None = None  # (rows, success, first bin, last bin)
    ck, cn = np.concatenate([[0], np.cumsum(k)]), np.concatenate([[0], np.cumsum(n)])
    for i in range(b):
        for j in range(i, b):
            kk, nn = int(ck[j + 1] - ck[i]), int(cn[j + 1] - cn[i])
            if nn == 0 or clopper_pearson(kk, nn, c)[0] < probability:
                continue
            cand = (nn, kk / nn, i, j)
            if best is None or cand[:2] > best[:2]:
                best = cand
    if best is None:
        return FailureRegion(name, edges, n, k, success, ci, probability, None, None, None)
    nn, p, i, j = best
    kk = int(ck[j + 1] - ck[i])
    return FailureRegion(
        name,
        edges,
        n,
        k,
        success,
        ci,
        probability,
        (float(edges[i]), float(edges[j + 1])),
        p,
        clopper_pearson(kk, nn, c),
    )


def find_contributors(
    spec: ToleranceSpec,
    columns: Mapping[str, ArrayLike],
    success: ArrayLike,
    peak_force_n: ArrayLike,
    force_rows: ArrayLike | None = None,
    *,
    seed: int = 0,
    settings: ContributorSettings = DEFAULT_CONTRIBUTOR_SETTINGS,
    probability: float | None = None,
) -> ContributorsResult:
    """The contributors of a study given its rows (see the module docstring).

    Parameters
    ----------
    spec : ToleranceSpec
        The studied tolerances (the what-ifs re-weight by their densities).
    columns : mapping of str to array_like, shape (n,)
        Every varied quantity's values, rows in index order (the quantity's unit).
    success : array_like of bool, shape (n,)
        Whether each row inserted.
    peak_force_n : array_like, shape (n,)
        Peak contact force (N).
    force_rows : array_like of bool, shape (n,), optional
        Rows whose force is meaningful (default: those with a finite force).
    seed : int, default 0
        The study's seed (the bootstrap's generator derives from it).
    settings : ContributorSettings
    probability : float, optional
        The failure regions' requested success (default ``settings.probability``).

    Raises
    ------
    ParameterError
        No rows, arrays of different lengths, a missing column.
    ImportError
        ``settings.method`` ``"rbd_fast"`` without SALib.
    """
    names = tuple(q for q in spec.varied if q in columns and np.ptp(np.asarray(columns[q], dtype=np.float64)) > 0)
    missing = [q for q in spec.varied if q not in columns]
    if missing:
        raise ParameterError("columns", missing[0], f"a column of every varied quantity ({', '.join(spec.varied)})")
    ok = np.asarray(success, dtype=bool).ravel()
    n = int(ok.size)
    if n < 1:
        raise ParameterError("success", "empty", "at least one row")
    force = np.asarray(peak_force_n, dtype=np.float64).ravel()
    frows = (
        np.isfinite(force) if force_rows is None else np.asarray(force_rows, dtype=bool).ravel() & np.isfinite(force)
    )
    for label, a in (
        ("peak_force_n", force),
        ("force_rows", frows),
        *((q, np.asarray(columns[q]).ravel()) for q in names),
    ):
        if a.size != n:
            raise ParameterError(label, f"{a.size} rows", f"{n} rows, as success")
    p_req = settings.probability if probability is None else probability
    if not (isinstance(p_req, (int, float)) and 0.0 < p_req < 1.0):
        raise ParameterError("probability", p_req, "a number in (0, 1)")
    method = settings.method
    have_salib = salib_available()
    if method == "rbd_fast" and not have_salib:
        raise ImportError("the rbd_fast contributors need SALib: pip install 'peginsert[analysis]'")
    if method == "auto":
        method = "rbd_fast" if have_salib else "spearman"
    x = (
        np.column_stack([np.asarray(columns[q], dtype=np.float64).ravel() for q in names])
        if names
        else np.empty((n, 0))
    )
    fail = (~ok).astype(np.float64)
    rx = _column_ranks(x)
    every = bool(frows.all())
    xf = x if every else x[frows]
    rx_force = rx if every else _column_ranks(xf)
    f_share, f_ci, f_rho, m_force = _shares(
        xf, rx_force, force if every else force[frows], names, method, settings, seed, "force"
    )
    del xf, rx_force
    s_share, s_ci, s_rho, m_fail = _shares(x, rx, fail, names, method, settings, seed, "failure")
    del rx
    key = (
        np.where(np.isfinite(s_share), s_share, -np.inf)
        if np.isfinite(s_share).any()
        else np.nan_to_num(f_share, nan=-np.inf)
    )
    order = np.argsort(-key, kind="stable")
    ranked = tuple(names[i] for i in order)
    c = settings.confidence
    n_force = int(frows.sum())
    if (
        method == "rbd_fast"
        and min(m_force, m_fail) < min_rows(settings)
        and not (np.isfinite(f_share).any() and np.isfinite(s_share).any())
    ):
        note = (
            f"too few rows for RBD-FAST shares (fewer than {min_rows(settings)} of an output): "
            "only the signs, bins and what-ifs are given"
        )
    elif method == "rbd_fast":
        note = (
            f"first-order Sobol' shares by RBD-FAST (SALib) on the study's first {max(m_force, m_fail)} rows, "
            f"{100 * c:g} % bootstrap intervals; signs: Spearman rank correlations over every row"
        )
    else:
        note = (
            "SALib is not installed (pip install 'peginsert[analysis]'): shares are squared Spearman rank "
            "correlations alone (monotone effects only), Fisher-z intervals"
        )
    leading = ranked[: settings.leading]
    regions = tuple(_region(q, np.asarray(columns[q], dtype=np.float64).ravel(), ok, settings, p_req) for q in leading)
    what = []
    for q in leading:
        new = ToleranceSpec(tuple(scaled_spread(t, settings.spread_scale) if t.name == q else t for t in spec))
        what.append(
            reweighted_success(
                spec,
                new,
                {q: np.asarray(columns[q], dtype=np.float64).ravel()},
                ok,
                change=f"{q}.sigma*={settings.spread_scale:g}",
                min_ess=settings.min_ess,
                confidence=c,
            )
        )
    return ContributorsResult(
        method=method,
        note=note,
        names=ranked,
        force_share=f_share[order],
        force_ci=f_ci[order],
        force_rho=f_rho[order],
        force_sign=tuple(_sign(float(f_rho[i]), n_force, c) for i in order),
        failure_share=s_share[order],
        failure_ci=s_ci[order],
        failure_rho=s_rho[order],
        failure_sign=tuple(_sign(float(s_rho[i]), n, c) for i in order),
        n=n,
        n_force=n_force,
        rows_analysed=max(m_force, m_fail),
        n_success=int(ok.sum()),
        regions=regions,
        what_if=tuple(what),
        settings=settings,
    )


def contributors_of(
    out_dir: str | os.PathLike[str],
    *,
    settings: ContributorSettings = DEFAULT_CONTRIBUTOR_SETTINGS,
    probability: float | None = None,
) -> ContributorsResult:
    """The contributors of the study held in ``out_dir``, reading only the columns they need
    (the varied quantities, ``status``, ``captured``, ``peak_force_n``), chunk by chunk.

    Raises
    ------
    StudyDirectoryError
        The directory holds no study, or a study without rows yet.
    """
    manifest = read_manifest(out_dir)
    if not manifest.get("chunks"):
        raise StudyDirectoryError(out_dir, "holds no rows yet (no chunk is done): run or resume the study first")
    config = manifest.get("config")
    tolerances = config.get("tolerances") if isinstance(config, dict) else None
    if not isinstance(tolerances, dict):
        raise StudyDirectoryError(
            out_dir,
            "manifest.json holds no config.tolerances (the quantities the study varied): not a study of "
            "peginsert study's, or a damaged one",
        )
    try:
        spec = ToleranceSpec.from_mapping(tolerances)
    except PeginsertError as e:
        raise StudyDirectoryError(out_dir, f"manifest.json: config.tolerances: {e}") from None
    statuses = list(manifest["statuses"])
    inserted, diverged = statuses.index("inserted"), statuses.index("diverged")
    names = list(spec.varied)
    parts: dict[str, list[NDArray[Any]]] = {k: [] for k in [*names, "status", "captured", "peak_force_n"]}
    for table in iter_chunks(out_dir, list(parts)):
        for k, part in parts.items():
            col = table.column(k)
            part.append(status_codes(col, statuses) if k == "status" else col.to_numpy())
    cols = {k: np.concatenate(parts.pop(k)) for k in list(parts)}  # each column's chunks freed as it is joined
    codes = cols.pop("status")
    captured = cols.pop("captured")
    force = cols.pop("peak_force_n")
    return find_contributors(
        spec,
        cols,
        codes == inserted,
        force,
        captured & (codes != diverged),
        seed=int(manifest["seed"]),
        settings=settings,
        probability=probability,
    )


def _at_least_zero(x: float) -> float | None:
    """A share (or an interval end) for display: NaN as None, below 0 as 0."""
    v = finite_or_none(x)
    return None if v is None else max(v, 0.0)
