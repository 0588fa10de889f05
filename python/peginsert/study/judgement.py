"""Judging one command on a study's parts: the held-out rows a robust form is judged on, and the
judgement itself (success, its Clopper-Pearson interval, the statuses, the peak force), shared
by :func:`~peginsert.study.robust.find_robust_plans` and ``peginsert verify --study``, so that
verifying an exported plan on the same rows gives the study's figure exactly."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from peginsert._json import finite_or_none
from peginsert.study.certify import HELDOUT_CONFIDENCE, heldout_size
from peginsert.study.config import StudyConfig
from peginsert.study.evaluator import STUDY_STATUSES
from peginsert.study.plan_evaluator import PlanEvaluator
from peginsert.study.sampling import case_keys, check_sampler, sample_inputs
from peginsert.study.statistics import clopper_pearson

__all__ = ["Judgement", "heldout_rows", "judge_evaluator"]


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
    """

    n: int
    inserted: int
    success: float
    ci: tuple[float, float]
    counts: dict[str, int]
    peak_force_p99_n: float
    cycle_time_p50_s: float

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
    )
