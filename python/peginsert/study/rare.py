"""Rare failure rates: the probability that a part of the study's population fails under one
command, estimated by importance sampling where plain Monte Carlo would need hundreds of
thousands of parts (docs/method.md, "Rare failure rates").

The population is the study's tolerance model. Every varied quantity is the inverse CDF of a
uniform, and the uniform is the standard normal CDF of a coordinate ``z``, so a part is a point
``z`` of ``d``-dimensional standard normal space (``d`` varied quantities, independent) and the
population's density there is ``phi(z)``. The estimate:

1. **Where the failures are** (cross-entropy, Rubinstein and Kroese): parts drawn from the
   population (or a :class:`PopulationSample` already simulated, such as the held-out rows a
   plan was judged on) are ranked by their *severity* (peak force over the limit; a failed part, whatever
   its cause, at least 1); the worst :attr:`RareEventSettings.elite_fraction` of them move a
   mixture of :attr:`~RareEventSettings.components` unit-covariance Gaussians onto them
   (weighted EM), and the next level draws from that mixture, until a level's elite are all
   failures or :attr:`~RareEventSettings.max_levels` are spent. A mixture, not one shift: a
   population may fail in two places (a misalignment of either sign), and one shift would find
   one of them.
2. **The estimate**: :attr:`~RareEventSettings.final_samples` fresh parts from the *defensive*
   proposal ``q = a phi + (1 - a) sum_k pi_k phi(z - mu_k)`` (``a`` =
   :attr:`~RareEventSettings.defensive`), each weighted ``w = phi(z) / q(z) <= 1 / a``; the
   failure probability is the mean of ``w`` over the parts, counting only the failed ones. It is
   unbiased for the population whatever the proposal (``q > 0`` everywhere), and the bounded
   weights keep a failure region the mixture missed in the estimate at weight at most ``1 / a``.

The interval holds the rates ``p`` with ``|p_hat - p| <= z r p``, ``r`` the weighted mean's
relative standard error from the same parts (the plain ``p_hat +- z se`` is short above when
the estimate is low, as its error estimate scales with it). Deciding a request (``target``), the
parts are drawn in :attr:`~RareEventSettings.looks` parts and the estimate stops at the first
look that decides, each look's interval at its Bonferroni share of the error. It is
reported with the effective sample size of the failed parts' weights and their count; with
fewer than :attr:`~RareEventSettings.min_failures` failures it is widened to the bound the
bounded weights give (``P <= Q(fail) / a``, ``Q(fail)`` at its Clopper-Pearson upper end).
What it can miss: a failure region far from every region the levels found, of probability
comparable to the estimate, is sampled only through the defensive share; the estimate stays
unbiased but its interval may be too narrow. Cross-check a new population with plain Monte Carlo
at a rate it can show (``benches/bench_rare.py``).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy import special  # type: ignore[import-untyped, unused-ignore]

from peginsert._json import finite_or_none
from peginsert.errors import ParameterError
from peginsert.study.statistics import clopper_pearson
from peginsert.study.tolerances import ToleranceSpec

__all__ = [
    "RARE_SETTINGS",
    "FailureEstimate",
    "PopulationSample",
    "RareEventSettings",
    "Severity",
    "estimate_failure",
    "inputs_of_normals",
    "plan_outcome",
    "plan_severity",
    "ppm_text",
    "rare_text",
]

#: ``severity(inputs, keys) -> (failed, severity)``: for N parts (a dict of shape (N,) arrays, one
#: per quantity of the spec, and their noise keys, uint64 shape (N,)), whether each failed (bool,
#: shape (N,)) and how close it came (float, shape (N,): the peak force over the limit, for a
#: plan; a failed part counts as at least 1).
Severity = Callable[[dict[str, NDArray[np.float64]], NDArray[np.uint64]], tuple[NDArray[np.bool_], NDArray[np.float64]]]


#: The fewest parts a cross-entropy level takes (``level_samples``, a first level given).
MIN_LEVEL_PARTS = 20


@dataclass(frozen=True)
class RareEventSettings:
    """The rare-event estimator's tunables (see the module docstring).

    Attributes
    ----------
    level_samples : int, default 1000
        Parts simulated per cross-entropy level.
    final_samples : int, default 4000
        Parts simulated for the estimate itself.
    elite_fraction : float, default 0.1
        The share of a level's parts, the most severe, the next level moves onto.
    max_levels : int, default 8
        Levels at most (each takes the rate down by about ``elite_fraction``: 8 levels reach
        about 1e-8).
    components : int, default 2
        Gaussians of the proposal's mixture.
    defensive : float, default 0.1
        The proposal's share drawn from the population itself (bounds every weight by
        ``1 / defensive``).
    min_failures : int, default 10
        Failed parts of the final sample below which the normal interval is not trusted and
        the bounded-weight bound is reported instead.
    confidence : float, default 0.95
        Two-sided confidence of the interval.
    looks : int, default 2
        Where the estimate decides a target (a request to certify): the parts of its final sample
        at which it looks, stopping at the first that decides, each look's interval at
        ``1 - (1 - confidence) / looks`` (:func:`estimate_failure`'s ``target``; 1: one look at
        ``confidence``).
    design_parts : int, default 4096
        The robust plans' design sample where the estimate certifies them (at most; the design
        demands every captured part of it): the size that keeps a design search within about a
        minute on two cores (:func:`~peginsert.study.robust.find_robust_plans`).
    """

    level_samples: int = 1000
    final_samples: int = 4000
    elite_fraction: float = 0.1
    max_levels: int = 8
    components: int = 2
    defensive: float = 0.1
    min_failures: int = 10
    confidence: float = 0.95
    looks: int = 2
    design_parts: int = 4096

    def __post_init__(self) -> None:
        for name, lo in (
            ("level_samples", MIN_LEVEL_PARTS),
            ("final_samples", 20),
            ("max_levels", 1),
            ("components", 1),
            ("looks", 1),
            ("design_parts", 1),
            ("min_failures", 1),
        ):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < lo:
                raise ParameterError(f"rare.{name}", v, f"an integer >= {lo}")
        if self.final_samples < 20 * self.looks:
            raise ParameterError("rare.looks", self.looks, f"at most final_samples / 20 = {self.final_samples // 20}")
        for name in ("elite_fraction", "defensive", "confidence"):
            v = getattr(self, name)
            if not (isinstance(v, float | int) and 0.0 < v < 1.0):
                raise ParameterError(f"rare.{name}", v, "a number in (0, 1)")


RARE_SETTINGS = RareEventSettings()


@dataclass(frozen=True)
class PopulationSample:
    """Parts drawn from the population itself and already simulated under the estimate's
    command: :func:`estimate_failure`'s first cross-entropy level in place of
    :attr:`~RareEventSettings.level_samples` new parts (each of weight 1, as a level drawn from
    the population). The held-out rows a robust form was judged on are one
    (:func:`~peginsert.study.judgement.heldout_normals`): any sample of the population serves,
    Sobol', Latin hypercube or random, since a level only moves the proposal and the estimate
    draws its own parts afresh.

    Attributes
    ----------
    normals : ndarray, shape (N, d)
        The parts' standard-normal coordinates, columns in the spec's ``varied`` order
        (:func:`inputs_of_normals` maps them to the parts).
    failed : ndarray of bool, shape (N,)
        Whether each failed.
    severity : ndarray, shape (N,)
        How close each came, as a :data:`Severity` gives it (:func:`plan_outcome`).
    """

    normals: NDArray[np.float64] = field(repr=False)
    failed: NDArray[np.bool_] = field(repr=False)
    severity: NDArray[np.float64] = field(repr=False)

    def __post_init__(self) -> None:
        z = np.asarray(self.normals)
        if z.ndim != 2 or z.shape[0] < MIN_LEVEL_PARTS or not np.all(np.isfinite(z)):
            raise ParameterError(
                "first_level.normals", z.shape, f"a finite array of shape (N, d), N >= {MIN_LEVEL_PARTS}"
            )
        for name in ("failed", "severity"):
            if np.shape(getattr(self, name)) != (z.shape[0],):
                raise ParameterError(f"first_level.{name}", np.shape(getattr(self, name)), f"shape ({z.shape[0]},)")


@dataclass(frozen=True)
class FailureEstimate:
    """A failure probability of the population, estimated by importance sampling.

    Attributes
    ----------
    probability : float
        The estimate (unbiased for the population).
    ci : (float, float)
        Its interval at ``confidence`` (see the module docstring; clipped to [0, 1]).
    confidence : float
        The interval's two-sided confidence (deciding a target in several looks, each look's:
        see :func:`estimate_failure`).
    n : int
        Parts of the estimate's own sample (as many as its looks took).
    failures : int
        Of those, failed.
    ess : float
        Effective sample size of the failed parts' weights (``(sum w)^2 / sum w^2``; 0 without
        a failure): the failures the estimate is worth, as plain draws from the failure region.
    simulations : int
        Parts simulated in all (the levels and the estimate), not counting a first level given.
    levels : int
        Cross-entropy levels run (a first level given among them).
    reached_failures : bool
        Whether the last level's elite were all failures (otherwise the proposal stopped short
        of the failure region after ``max_levels``).
    bounded : bool
        Whether the interval is the bounded-weight bound (fewer than ``min_failures`` failures).
    names : tuple of str
        The varied quantities: the columns of ``shifts``.
    shifts : ndarray, shape (components, len(names))
        The proposal's Gaussian means, in standard-normal units of each quantity.
    mixture : ndarray, shape (components,)
        Their weights.
    reused : int, default 0
        Parts of a first level given (:class:`PopulationSample`), simulated before and not by
        the estimate.
    """

    probability: float
    ci: tuple[float, float]
    confidence: float
    n: int
    failures: int
    ess: float
    simulations: int
    levels: int
    reached_failures: bool
    bounded: bool
    names: tuple[str, ...]
    shifts: NDArray[np.float64] = field(repr=False)
    mixture: NDArray[np.float64] = field(repr=False)
    reused: int = 0

    def certifies(self, probability: float) -> bool:
        """Whether the interval shows a success rate of at least ``probability``: its upper end
        of the failure rate at most ``1 - probability``."""
        return self.ci[1] <= 1.0 - probability

    def to_dict(self) -> dict[str, Any]:
        """Plain data: the rate and its interval as fractions and in ppm, the diagnostics, and
        each shift by quantity."""
        return {
            "method": "importance sampling (cross-entropy Gaussian mixture, defensive)",
            "failure_probability": finite_or_none(self.probability),
            "failure_ci": [finite_or_none(v) for v in self.ci],
            "failure_ppm": finite_or_none(1e6 * self.probability),
            "failure_ci_ppm": [finite_or_none(1e6 * v) for v in self.ci],
            "confidence": self.confidence,
            "n": self.n,
            "failures": self.failures,
            "effective_failures": finite_or_none(self.ess),
            "simulations": self.simulations,
            "reused": self.reused,
            "levels": self.levels,
            "reached_failures": self.reached_failures,
            "bounded": self.bounded,
            "shifts": [
                {"weight": float(pi), "mean": dict(zip(self.names, map(float, mu)))}
                for pi, mu in zip(self.mixture, self.shifts)
            ],
        }

    def summary(self) -> str:
        """One line: the rate in ppm with its interval, and what it rests on."""
        return rare_text(self.to_dict())


def rare_text(d: Mapping[str, Any]) -> str:
    """The line of a :meth:`FailureEstimate.to_dict`: the rate in ppm with its interval, and
    what it rests on."""
    lo, hi = d["failure_ci"]
    how = (
        f"bounded: only {d['failures']} failures in its sample"
        if d["bounded"]
        else f"{d['failures']} failures, worth {d['effective_failures']:.0f} plain draws"
    )
    reused = d.get("reused") or 0
    parts = f"{d['simulations']} parts simulated" + (f" (and {reused} already, its first level)" if reused else "")
    return (
        f"{ppm_text(d['failure_probability'])} failing ({100 * d['confidence']:g} % interval "
        f"{ppm_text(lo)} - {ppm_text(hi)}; importance sampling, {parts}, {how})"
    )


def rare_certifies(d: Mapping[str, Any], probability: float) -> bool:
    """Whether the estimate :meth:`FailureEstimate.to_dict` ``d`` certifies ``probability``:
    the upper end of its failure interval at most ``1 - probability``."""
    hi = d["failure_ci"][1]
    return hi is not None and hi <= 1.0 - probability


def ppm_text(p: float) -> str:
    """A small rate in ppm (``"87 ppm"``), a larger one in percent as well."""
    if not math.isfinite(p):
        return "-"
    ppm = 1e6 * p
    text = f"{ppm:.3g} ppm" if ppm < 1000 else f"{ppm:.4g} ppm"
    return text if p < 1e-3 else f"{text} ({100 * p:.3g} %)"


def inputs_of_normals(spec: ToleranceSpec, z: NDArray[np.float64]) -> dict[str, NDArray[np.float64]]:
    """The evaluator inputs of parts at standard-normal points ``z`` (shape (N, len(spec.varied)),
    columns in ``spec.varied`` order): each varied quantity the inverse CDF of ``Phi(z)``, the
    fixed ones constant, as :func:`~peginsert.study.sampling.sample_inputs` maps its uniforms."""
    from peginsert.study.sampling import inputs_of_uniforms

    u = special.ndtr(np.asarray(z, dtype=np.float64))
    tiny = np.finfo(np.float64).tiny
    return inputs_of_uniforms(spec, np.clip(u, tiny, 1.0 - np.finfo(np.float64).epsneg))


def _log_ratio(z: NDArray[np.float64], mu: NDArray[np.float64]) -> NDArray[np.float64]:
    """``log(phi(z - mu_k) / phi(z))`` for every part and component, shape (N, K)."""
    return np.asarray(z @ mu.T - 0.5 * np.sum(mu * mu, axis=1)[None, :])


def _weights(z: NDArray[np.float64], mu: NDArray[np.float64], pi: NDArray[np.float64], a: float) -> NDArray[np.float64]:
    """``phi(z) / q(z)`` for ``q = a phi + (1 - a) sum_k pi_k phi(z - mu_k)``, shape (N,)."""
    log_mix = special.logsumexp(_log_ratio(z, mu), axis=1, b=pi[None, :])
    # 1 / (a + (1 - a) exp(log_mix)), without overflow.
    return np.asarray(np.exp(-np.logaddexp(math.log(a), math.log1p(-a) + log_mix)))


def _draw(
    rng: np.random.Generator, n: int, mu: NDArray[np.float64], pi: NDArray[np.float64], a: float
) -> NDArray[np.float64]:
    """``n`` points of the defensive mixture (``a`` from the population)."""
    d = mu.shape[1]
    z = rng.standard_normal((n, d))
    which = rng.choice(mu.shape[0] + 1, size=n, p=np.concatenate([[a], (1.0 - a) * pi]))
    shifted = which > 0
    z[shifted] += mu[which[shifted] - 1]
    return z


def _fit_mixture(
    z: NDArray[np.float64], w: NDArray[np.float64], k: int
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Means and weights of ``k`` unit-covariance Gaussians fitted to the points ``z`` weighted
    ``w`` (weighted EM, started from the points farthest apart)."""
    n = z.shape[0]
    k = min(k, n)
    first = int(np.argmax(w))
    centres = [z[first]]
    for _ in range(1, k):  # farthest-point start: the failure regions' far ends
        d2 = np.min([np.sum((z - c) ** 2, axis=1) for c in centres], axis=0)
        centres.append(z[int(np.argmax(d2))])
    mu = np.array(centres)
    pi = np.full(k, 1.0 / k)
    ws = w / w.sum()
    for _ in range(30):
        log_r = _log_ratio(z, mu) + np.log(pi)[None, :]
        log_r -= special.logsumexp(log_r, axis=1)[:, None]
        r = np.exp(log_r) * ws[:, None]
        mass = r.sum(axis=0)
        keep = mass > 1e-12
        mu_new = (r[:, keep].T @ z) / mass[keep][:, None]
        pi_new = mass[keep] / mass[keep].sum()
        if mu_new.shape == mu.shape and np.allclose(mu_new, mu, atol=1e-6):
            mu, pi = mu_new, pi_new
            break
        mu, pi = mu_new, pi_new
    return np.asarray(mu), np.asarray(pi)


def estimate_failure(
    severity: Severity,
    spec: ToleranceSpec,
    *,
    rng: np.random.Generator | int,
    settings: RareEventSettings = RARE_SETTINGS,
    first_level: PopulationSample | None = None,
    target: float | None = None,
) -> FailureEstimate:
    """The probability that a part of ``spec``'s population fails, by importance sampling.

    Parameters
    ----------
    severity : callable
        ``severity(inputs, keys) -> (failed, severity)`` for a batch of parts (see
        :data:`Severity`); the keys are drawn from ``rng``.
    spec : ToleranceSpec
        The population (its varied quantities are the dimensions).
    rng : numpy.random.Generator or int
        The randomness of every draw (an int seeds a new generator): the same ``rng`` state
        gives the same estimate.
    settings : RareEventSettings, default RARE_SETTINGS
    first_level : PopulationSample, optional
        Parts of the population already simulated under the same ``severity``: the first
        level, in place of ``settings.level_samples`` new ones (counted in
        :attr:`FailureEstimate.reused`, not in its ``simulations``). The estimate stays unbiased
        whatever they are: only the proposal depends on them.
    target : float, optional
        The failure rate the estimate is to decide (``1 - p`` for a request ``p``). Given, the
        estimate's parts are drawn in :attr:`~RareEventSettings.looks` equal parts, and it stops
        at the first look whose interval lies on one side of ``target`` (its upper end at most
        ``target``, or its lower end above it); every look's interval is at the confidence
        ``1 - (1 - confidence) / looks`` (Bonferroni), so that over all the looks a rate above
        ``target`` is shown below it with probability at most the interval's one-sided
        ``(1 - confidence) / 2``. Without it, one look at ``confidence``.

    Returns
    -------
    FailureEstimate
    """
    rng = np.random.default_rng(rng)
    names = tuple(spec.varied)
    d = len(names)
    if d == 0:
        raise ParameterError("spec", "no varied quantity", "a population with at least one varied quantity")
    st = settings
    a = float(st.defensive)
    mu = np.zeros((1, d))
    pi = np.ones(1)
    simulations = 0
    levels = 0
    reached = False

    if first_level is not None and first_level.normals.shape[1] != d:
        raise ParameterError("first_level.normals", first_level.normals.shape, f"{d} columns, one per varied quantity")

    def run(z: NDArray[np.float64]) -> tuple[NDArray[np.bool_], NDArray[np.float64]]:
        keys = np.asarray(rng.integers(0, np.iinfo(np.int64).max, size=z.shape[0], dtype=np.int64), dtype=np.uint64)
        return _ranked(*severity(inputs_of_normals(spec, z), keys))

    for level in range(st.max_levels):
        # The first level is the population itself (given, or drawn); the later ones the mixture.
        if level == 0 and first_level is not None:
            z = np.asarray(first_level.normals, dtype=np.float64)
            w = np.ones(z.shape[0])
            failed, sev = _ranked(first_level.failed, first_level.severity)
        else:
            z = rng.standard_normal((st.level_samples, d)) if level == 0 else _draw(rng, st.level_samples, mu, pi, a)
            w = np.ones(st.level_samples) if level == 0 else _weights(z, mu, pi, a)
            failed, sev = run(z)
            simulations += z.shape[0]
        levels += 1
        gamma = min(1.0, float(np.quantile(sev, 1.0 - st.elite_fraction)))
        elite = sev >= gamma
        reached = gamma >= 1.0
        if elite.sum() == 0 or w[elite].sum() <= 0:
            break
        mu, pi = _fit_mixture(z[elite], w[elite], st.components)
        if reached:
            break

    # The estimate's own parts, in `looks` equal parts where it decides a target: it stops at
    # the first look whose interval (each at its share of the error) is on one side of it.
    looks = 1 if target is None else st.looks
    confidence = 1.0 - (1.0 - st.confidence) / looks
    ends = [round(st.final_samples * (i + 1) / looks) for i in range(looks)]
    w = np.empty(0)
    failed = np.empty(0, dtype=bool)
    for look, end in enumerate(ends):
        z = _draw(rng, end - w.size, mu, pi, a)
        w = np.concatenate([w, _weights(z, mu, pi, a)])
        failed = np.concatenate([failed, run(z)[0]])
        simulations += z.shape[0]
        p_hat, ci, bounded = _interval(w, failed, confidence, st)
        if target is not None and look < looks - 1 and (ci[1] <= target or ci[0] > target):
            break
    k = int(failed.sum())
    wf = w[failed]
    ess = float(wf.sum() ** 2 / np.sum(wf * wf)) if k else 0.0
    reused = 0 if first_level is None else int(first_level.normals.shape[0])
    return FailureEstimate(
        p_hat, ci, confidence, w.size, k, ess, simulations, levels, reached, bounded, names, mu, pi, reused
    )


def _interval(
    w: NDArray[np.float64], failed: NDArray[np.bool_], confidence: float, st: RareEventSettings
) -> tuple[float, tuple[float, float], bool]:
    """The estimate of parts weighted ``w`` that ``failed``, its interval at ``confidence`` and
    whether that is the bounded-weight bound (see the module docstring)."""
    n = w.size
    x = np.where(failed, w, 0.0)
    p_hat = float(x.mean())
    k = int(failed.sum())
    z_crit = float(special.ndtri(0.5 + confidence / 2.0))
    se = float(x.std(ddof=1) / math.sqrt(n))
    # The interval of |p_hat - p| <= z r p, r = se / p_hat the relative standard error: the
    # estimate's spread scales with the rate, and its estimated error with the estimate, so the
    # plain p_hat +- z se is short above when the estimate is low.
    zr = z_crit * se / p_hat if p_hat > 0.0 else math.inf
    lo = p_hat / (1.0 + zr) if p_hat > 0.0 else 0.0
    hi = p_hat / (1.0 - zr) if zr < 1.0 else 1.0
    bounded = k < st.min_failures
    if bounded:
        # Every weight is at most 1 / a: P(fail) = E_q[w 1_fail] <= Q(fail) / a.
        hi = max(hi, clopper_pearson(k, n, confidence)[1] / st.defensive)
    return p_hat, (max(0.0, lo), min(1.0, hi)), bounded


def _ranked(failed: Any, severity: Any) -> tuple[NDArray[np.bool_], NDArray[np.float64]]:
    """A level's parts as the levels rank them: a failed part at least 1, one that did not fail
    below 1, a non-finite severity 0."""
    failed = np.asarray(failed, dtype=bool)
    sev = np.asarray(severity, dtype=np.float64)
    sev = np.where(np.isfinite(sev), sev, 0.0)
    return failed, np.where(failed, np.maximum(sev, 1.0), np.minimum(sev, np.nextafter(1.0, 0.0)))


def plan_severity(evaluator: Any, limit: float) -> Severity:
    """The :data:`Severity` of a study evaluator's command (a
    :class:`~peginsert.study.plan_evaluator.PlanEvaluator`): failed unless inserted; the
    severity the peak force over ``limit`` (N), a part that did not run at 0. The sensor's
    noise of each part is keyed by its index in the batch."""

    def severity(
        inputs: Mapping[str, NDArray[np.float64]], keys: NDArray[np.uint64]
    ) -> tuple[NDArray[np.bool_], NDArray[np.float64]]:
        out = evaluator.evaluate(dict(inputs), keys)
        return plan_outcome(out["status"], out["peak_force_n"], limit)

    return severity


def plan_outcome(
    status: NDArray[np.integer[Any]], peak_force_n: NDArray[np.float64], limit: float
) -> tuple[NDArray[np.bool_], NDArray[np.float64]]:
    """:func:`plan_severity`'s ``(failed, severity)`` of parts a study evaluator ran: failed
    unless their status (an index of :data:`~peginsert.study.evaluator.STUDY_STATUSES`, shape
    (N,)) is ``inserted``; the severity the peak force (N, shape (N,)) over ``limit`` (N)."""
    from peginsert.study.evaluator import STUDY_STATUSES

    return np.asarray(status != STUDY_STATUSES.index("inserted")), np.asarray(peak_force_n) / limit
