"""Rare failure rates: the probability that a part of the study's population fails under one
command, estimated by importance sampling where plain Monte Carlo would need hundreds of
thousands of parts (docs/method.md, "Rare failure rates").

The population is the study's tolerance model. Every varied quantity is the inverse CDF of a
uniform, and the uniform is the standard normal CDF of a coordinate ``z``, so a part is a point
``z`` of ``d``-dimensional standard normal space (``d`` varied quantities, independent) and the
population's density there is ``phi(z)``. The estimate:

1. **Where the failures are** (cross-entropy, Rubinstein and Kroese): parts drawn from the
   population are ranked by their *severity* (peak force over the limit; a failed part, whatever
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

The interval is the normal one on the weighted mean (its standard error from the same parts),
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
    "RareEventSettings",
    "Severity",
    "estimate_failure",
    "inputs_of_normals",
    "plan_severity",
    "ppm_text",
    "rare_text",
]

#: ``severity(inputs, keys) -> (failed, severity)``: for N parts (a dict of shape (N,) arrays, one
#: per quantity of the spec, and their noise keys, uint64 shape (N,)), whether each failed (bool,
#: shape (N,)) and how close it came (float, shape (N,): the peak force over the limit, for a
#: plan; a failed part counts as at least 1).
Severity = Callable[[dict[str, NDArray[np.float64]], NDArray[np.uint64]], tuple[NDArray[np.bool_], NDArray[np.float64]]]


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
    design_parts: int = 4096

    def __post_init__(self) -> None:
        for name, lo in (
            ("level_samples", 20),
            ("final_samples", 20),
            ("max_levels", 1),
            ("components", 1),
            ("design_parts", 1),
            ("min_failures", 1),
        ):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < lo:
                raise ParameterError(f"rare.{name}", v, f"an integer >= {lo}")
        for name in ("elite_fraction", "defensive", "confidence"):
            v = getattr(self, name)
            if not (isinstance(v, float | int) and 0.0 < v < 1.0):
                raise ParameterError(f"rare.{name}", v, "a number in (0, 1)")


RARE_SETTINGS = RareEventSettings()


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
        The interval's two-sided confidence.
    n : int
        Parts of the estimate's own sample.
    failures : int
        Of those, failed.
    ess : float
        Effective sample size of the failed parts' weights (``(sum w)^2 / sum w^2``; 0 without
        a failure): the failures the estimate is worth, as plain draws from the failure region.
    simulations : int
        Parts simulated in all (the levels and the estimate).
    levels : int
        Cross-entropy levels run.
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
    return (
        f"{ppm_text(d['failure_probability'])} failing ({100 * d['confidence']:g} % interval "
        f"{ppm_text(lo)} - {ppm_text(hi)}; importance sampling, {d['simulations']} parts simulated, {how})"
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

    def run(z: NDArray[np.float64]) -> tuple[NDArray[np.bool_], NDArray[np.float64]]:
        keys = np.asarray(rng.integers(0, np.iinfo(np.int64).max, size=z.shape[0], dtype=np.int64), dtype=np.uint64)
        failed, sev = severity(inputs_of_normals(spec, z), keys)
        failed = np.asarray(failed, dtype=bool)
        sev = np.asarray(sev, dtype=np.float64)
        sev = np.where(np.isfinite(sev), sev, 0.0)
        return failed, np.where(failed, np.maximum(sev, 1.0), np.minimum(sev, np.nextafter(1.0, 0.0)))

    first = True
    for _ in range(st.max_levels):
        # The first level draws from the population itself; the later ones from the mixture.
        z = rng.standard_normal((st.level_samples, d)) if first else _draw(rng, st.level_samples, mu, pi, a)
        w = np.ones(st.level_samples) if first else _weights(z, mu, pi, a)
        first = False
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

    z = _draw(rng, st.final_samples, mu, pi, a)
    w = _weights(z, mu, pi, a)
    failed, _ = run(z)
    simulations += z.shape[0]
    n = st.final_samples
    x = np.where(failed, w, 0.0)
    p_hat = float(x.mean())
    k = int(failed.sum())
    wf = w[failed]
    ess = float(wf.sum() ** 2 / np.sum(wf * wf)) if k else 0.0
    z_crit = float(special.ndtri(0.5 + st.confidence / 2.0))
    se = float(x.std(ddof=1) / math.sqrt(n))
    bounded = k < st.min_failures
    if bounded:
        # Every weight is at most 1 / a: P(fail) = E_q[w 1_fail] <= Q(fail) / a.
        q_hi = clopper_pearson(k, n, st.confidence)[1]
        ci = (max(0.0, p_hat - z_crit * se), min(1.0, max(p_hat + z_crit * se, q_hi / a)))
    else:
        ci = (max(0.0, p_hat - z_crit * se), min(1.0, p_hat + z_crit * se))
    return FailureEstimate(p_hat, ci, st.confidence, n, k, ess, simulations, levels, reached, bounded, names, mu, pi)


def plan_severity(evaluator: Any, limit: float) -> Severity:
    """The :data:`Severity` of a study evaluator's command (a
    :class:`~peginsert.study.plan_evaluator.PlanEvaluator`): failed unless inserted; the
    severity the peak force over ``limit`` (N), a part that did not run at 0. The sensor's
    noise of each part is keyed by its index in the batch."""
    from peginsert.study.evaluator import STUDY_STATUSES

    inserted = STUDY_STATUSES.index("inserted")

    def severity(
        inputs: Mapping[str, NDArray[np.float64]], keys: NDArray[np.uint64]
    ) -> tuple[NDArray[np.bool_], NDArray[np.float64]]:
        out = evaluator.evaluate(dict(inputs), keys)
        return np.asarray(out["status"] != inserted), np.asarray(out["peak_force_n"]) / limit

    return severity
