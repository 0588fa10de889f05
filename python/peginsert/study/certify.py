"""What a robust plan must show to be recommended, and the samples sized to show it
(docs/method.md, "The robust plans": the certified recommendation).

A robust form is *certified* at the request ``p`` when the lower end of its held-out success's
Clopper-Pearson interval (:data:`HELDOUT_CONFIDENCE`, two-sided) is at least ``p``: the point
estimate alone does not show a rate. The samples grow with ``p`` so that the question can be
answered: the design sample keeps the design target (:func:`design_target`) below 1, and the
held-out rows are at least three times the number that certifies ``p`` with no failure at all
(``ln(alpha/2) / ln(p)``: 368 at 99 %, 3,688 at 99.9 %), as far as the study has rows. The design
target is at least the rate that the held-out rows would certify (:func:`certifying_rate`).
"""

from __future__ import annotations

import math

from peginsert.study.config import StudyConfig
from peginsert.study.statistics import clopper_pearson

__all__ = [
    "DESIGN_Z",
    "HELDOUT_CONFIDENCE",
    "HELDOUT_FACTOR",
    "certifying_rate",
    "design_size",
    "design_target",
    "heldout_size",
    "needs_rare_estimate",
    "parts_to_certify",
    "zero_failure_count",
]

#: Standard errors of the design sample's success the design demands above the request.
DESIGN_Z = 1.64
#: Confidence of the held-out interval whose lower end certifies a form.
HELDOUT_CONFIDENCE = 0.95
#: The held-out rows a high request grows to, in units of :func:`zero_failure_count`.
HELDOUT_FACTOR = 3.0


def design_target(probability: float, samples: int, heldout: int | None = None) -> float:
    """What a design demands of its design sample: the request plus 1.64 standard errors, and
    with ``heldout`` rows to be judged on, at least the :func:`certifying_rate` there (so that a
    plan judged at its design success would be certified), unless no rate certifies on so few
    rows (the forms are then designed and judged, and none is certified); at most 1."""
    target = probability + DESIGN_Z * math.sqrt(probability * (1.0 - probability) / samples)
    if heldout is not None:
        rate = certifying_rate(probability, heldout)
        if not math.isinf(rate):
            target = max(target, rate)
    return min(1.0, target)


def certifying_rate(probability: float, heldout: int) -> float:
    """The least success fraction ``k / heldout`` whose interval's lower end is at least
    ``probability`` (``inf`` if even ``k = heldout`` does not certify it)."""
    if clopper_pearson(heldout, heldout, HELDOUT_CONFIDENCE)[0] < probability:
        return math.inf
    lo, hi = 0, heldout  # lower(lo) < p <= lower(hi); the lower end grows with k
    while hi - lo > 1:
        mid = (lo + hi) // 2
        lo, hi = (lo, mid) if clopper_pearson(mid, heldout, HELDOUT_CONFIDENCE)[0] >= probability else (mid, hi)
    return hi / heldout


def design_size(config: StudyConfig, probability: float | None = None) -> int:
    """Parts of the robust plans' design sample: ``config.robust_samples``, grown for a high
    request to at least ``2 z^2 p / (1 - p)`` so that the design target stays at
    ``p + (1 - p) / sqrt(2)`` or below (5,374 at 99.9 %; the default 1,024 grows above 99.48 %)."""
    p = config.robust_probability if probability is None else probability
    if p <= 0.0:
        return config.robust_samples
    return max(config.robust_samples, math.ceil(2.0 * DESIGN_Z**2 * p / (1.0 - p)))


def heldout_size(config: StudyConfig, probability: float | None = None) -> int:
    """The study's first rows a robust form is judged on: ``robust_heldout``, grown to
    :data:`HELDOUT_FACTOR` times the count that certifies ``p`` with no failure (so that a plan
    may fail a few and still be certified), at most the study's ``n``; where the study has too
    few rows for that (:func:`needs_rare_estimate`), ``robust_heldout`` as configured (at most
    ``n``): the rare-event estimate certifies the forms, the held-out rows only show them."""
    p = config.robust_probability if probability is None else probability
    h = config.robust_heldout
    if p > 0.0 and not needs_rare_estimate(config, p):
        h = max(h, math.ceil(HELDOUT_FACTOR * zero_failure_count(p)))
    return min(config.n, h)


def needs_rare_estimate(config: StudyConfig, probability: float | None = None) -> bool:
    """Whether a request ``probability`` (default the study's) needs the rare-event estimate
    (:mod:`peginsert.study.rare`): the held-out rows it would take (:data:`HELDOUT_FACTOR` times
    the zero-failure count) exceed the study's ``n`` (at the default n = 10,000: above
    99.889 %)."""
    p = config.robust_probability if probability is None else probability
    return 0.0 < p < 1.0 and math.ceil(HELDOUT_FACTOR * zero_failure_count(p)) > config.n


def zero_failure_count(probability: float) -> float:
    """Held-out parts that certify ``probability`` when none fails: ``ln(alpha/2) / ln(p)``."""
    return math.log((1.0 - HELDOUT_CONFIDENCE) / 2.0) / math.log(probability)


def parts_to_certify(success: float, probability: float) -> int | None:
    """Held-out parts that would certify ``probability`` for a plan whose success rate is
    ``success`` (its failures in proportion): the smallest such count, or None when the rate does
    not exceed the request (no sample certifies it)."""
    if not success > probability or not 0.0 < probability < 1.0:
        return None

    def certifies(h: int) -> bool:
        k = h - round((1.0 - success) * h)
        return clopper_pearson(k, h, HELDOUT_CONFIDENCE)[0] >= probability

    hi = 1
    while not certifies(hi):
        hi *= 2
        if hi > 1 << 40:
            return None
    lo = hi // 2
    while hi - lo > 1:
        mid = (lo + hi) // 2
        lo, hi = (lo, mid) if certifies(mid) else (mid, hi)
    return hi
