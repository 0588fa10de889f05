"""Judging one command on a study's parts: the held-out rows a robust form is judged on, and the
judgement itself (success, its Clopper-Pearson interval, the statuses, the peak force), shared
by :func:`~peginsert.study.robust.find_robust_plans` and ``peginsert verify --study``, so that
verifying an exported plan on the same rows gives the study's figure exactly."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy import special  # type: ignore[import-untyped, unused-ignore]

from peginsert._json import finite_or_none
from peginsert.study.certify import HELDOUT_CONFIDENCE, heldout_size
from peginsert.study.config import StudyConfig
from peginsert.study.evaluator import STUDY_STATUSES
from peginsert.study.plan_evaluator import PlanEvaluator
from peginsert.study.rare import MIN_LEVEL_PARTS, PopulationSample, plan_outcome
from peginsert.study.sampling import case_keys, check_sampler, sample_inputs, sample_uniforms
from peginsert.study.statistics import clopper_pearson

__all__ = ["Judgement", "first_level_of", "heldout_normals", "heldout_rows", "judge_evaluator"]


@dataclass(frozen=True)
class Judgement:
    """How one command did on ``n`` parts.

    Attributes
    ----------
    n : int
        Parts judged.
    inserted : int
        Of those, inserted under the limits.
    success : float
        ``inserted / n`` (NaN for no parts).
    ci : (float, float)
        Clopper-Pearson 95 % interval of ``success``.
    counts : dict of str to int
        Parts per study status (:data:`~peginsert.study.evaluator.STUDY_STATUSES`).
    peak_force_p99_n : float
        99th percentile of the peak force over the parts that ran (N).
    cycle_time_p50_s : float
        Median cycle time of the parts inserted (s).
    status : ndarray of int8, shape (n,)
        Each part's status (an index of :data:`~peginsert.study.evaluator.STUDY_STATUSES`).
    peak_force_n : ndarray, shape (n,)
        Each part's peak contact force (N; NaN where it did not run).
    """

    n: int
    inserted: int
    success: float
    ci: tuple[float, float]
    counts: dict[str, int]
    peak_force_p99_n: float
    cycle_time_p50_s: float
    status: NDArray[np.int8] = field(repr=False, compare=False)
    peak_force_n: NDArray[np.float64] = field(repr=False, compare=False)

    def to_dict(self) -> dict[str, Any]:
        """Plain data (NaN as None)."""

        return {
            "n": self.n,
            "inserted": self.inserted,
            "success_probability": finite_or_none(self.success),
            "success_ci": [finite_or_none(v) for v in self.ci],
            "counts": dict(self.counts),
            "peak_force_p99_n": finite_or_none(self.peak_force_p99_n),
            "cycle_time_p50_s": finite_or_none(self.cycle_time_p50_s),
        }


def heldout_rows(
    config: StudyConfig, n: int | None = None
) -> tuple[dict[str, NDArray[np.float64]], NDArray[np.uint64]]:
    """The inputs and case keys of the study's held-out rows: its first
    :func:`~peginsert.study.certify.heldout_size` rows (those a robust form is judged on), or its
    first ``n`` (of a study of ``max(n, config.n)`` rows)."""
    h = heldout_size(config) if n is None else int(n)
    total = max(h, config.n)
    sampler = check_sampler(config.sampler)
    inputs = sample_inputs(config.tolerances, sampler=sampler, seed=config.seed, n=total, start=0, stop=h)
    return inputs, case_keys(config.seed, 0, h)


def heldout_normals(config: StudyConfig, n: int | None = None) -> NDArray[np.float64]:
    """The standard-normal coordinates of :func:`heldout_rows`' parts, shape (rows,
    len(varied)), columns in ``config.tolerances.varied`` order: the inverse normal CDF of their
    uniforms, which :func:`~peginsert.study.rare.inputs_of_normals` maps back to the parts (the
    rare-event estimate's first level, :class:`~peginsert.study.rare.PopulationSample`)."""
    h = heldout_size(config) if n is None else int(n)
    u = sample_uniforms(
        config.tolerances.varied,
        sampler=check_sampler(config.sampler),
        seed=config.seed,
        n=max(h, config.n),
        start=0,
        stop=h,
    )
    tiny = np.finfo(np.float64).tiny
    return np.asarray(special.ndtri(np.clip(u, tiny, 1.0 - np.finfo(np.float64).epsneg)), dtype=np.float64)


def judge_evaluator(
    evaluator: PlanEvaluator, inputs: dict[str, NDArray[np.float64]], keys: NDArray[np.uint64]
) -> Judgement:
    """The :class:`Judgement` of ``evaluator``'s command on the parts ``inputs`` (their noise
    keyed by ``keys``)."""
    out = evaluator.evaluate(inputs, keys)
    n = len(keys)
    status = out["status"]
    ok = status == STUDY_STATUSES.index("inserted")
    k = int(ok.sum())
    peaks = out["peak_force_n"][np.isfinite(out["peak_force_n"])]
    cycles = out["cycle_time_s"][ok]
    return Judgement(
        n,
        k,
        k / n if n else math.nan,
        clopper_pearson(k, n, HELDOUT_CONFIDENCE) if n else (math.nan, math.nan),
        {name: int(np.sum(status == i)) for i, name in enumerate(STUDY_STATUSES)},
        float(np.percentile(peaks, 99)) if peaks.size else math.nan,
        float(np.median(cycles)) if cycles.size else math.nan,
        np.asarray(status, dtype=np.int8),
        np.asarray(out["peak_force_n"], dtype=np.float64),
    )


def first_level_of(j: Judgement, normals: NDArray[np.float64], limit: float) -> PopulationSample | None:
    """The judgement ``j`` of parts at the standard-normal points ``normals`` (their
    :func:`heldout_normals`) as a rare-event estimate's first level, under the force limit
    ``limit`` (N); None for fewer parts than a level takes (20), where the estimate draws its
    own."""
    if j.n < MIN_LEVEL_PARTS:
        return None
    return PopulationSample(normals, *plan_outcome(j.status, j.peak_force_n, limit))
