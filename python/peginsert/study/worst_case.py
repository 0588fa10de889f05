"""The worst case over the tolerance box: the largest peak contact force under an evaluator.

:func:`find_worst_case` evaluates, in order:

1. the paper's misalignment types, every sign combination at the bounds of the misalignment
   quantities of the specification: ``"translation"`` (dx, dy), ``"rotation"`` (dyaw) and
   ``"combined"`` (dx, dy, dyaw), the other quantities at their nominal values;
2. all ``2**d`` corners of the tolerance box over the ``d`` varied quantities;
3. a refinement by ``scipy.optimize.differential_evolution`` over the box, its whole population
   one evaluator call per generation, seeded from the root seed, its initial population
   holding the worst corner and the worst misalignment case.

The box is each tolerance's :attr:`~peginsert.study.tolerances.Tolerance.limits` (the bounds,
or mean +- 4 sigma for a normal without bounds). Quantities the specification does not list
keep the evaluator's nominal scenario; fixed ones their value. The reported worst case is the
maximum over **everything** evaluated, so the refinement can never report a case better than one
already seen; rows whose force is not finite (diverged runs) are counted but never the maximum.
A case is replayed by :func:`replay`, which evaluates its inputs alone and gives the same
outcome bit for bit (evaluators are deterministic whatever the chunking).
"""

from __future__ import annotations

import itertools
import json
import math
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy import optimize  # type: ignore[import-untyped, unused-ignore]

from peginsert._json import finite_or_none
from peginsert.errors import ParameterError
from peginsert.study.evaluator import (
    STUDY_STATUSES,
    Evaluator,
    check_outputs,
    evaluator_config,
)
from peginsert.study.sampling import check_seed, derived_generator, sample_uniforms
from peginsert.study.tolerances import ToleranceSpec, check_spec_not_empty

__all__ = ["MISALIGNMENT_TYPES", "Case", "Outcome", "WorstCaseResult", "find_worst_case", "replay"]

#: The paper's misalignment types and the quantities each puts at their bounds.
MISALIGNMENT_TYPES: dict[str, tuple[str, ...]] = {
    "translation": ("dx", "dy"),
    "rotation": ("dyaw",),
    "combined": ("dx", "dy", "dyaw"),
}


def _same(a: float, b: float) -> bool:
    return a == b or (math.isnan(a) and math.isnan(b))


@dataclass(frozen=True, eq=False)
class Outcome:
    """What the evaluator found for one scenario.

    Attributes
    ----------
    status : str
        One of :data:`~peginsert.study.evaluator.STUDY_STATUSES`.
    captured : bool
        Whether the peg entered the chamfer.
    peak_force_n : float
        Peak contact force (N); NaN if the run diverged.
    cycle_time_s : float
        Cycle time (s).

    Two outcomes are equal when every field is (NaN equal to NaN).
    """

    status: str
    captured: bool
    peak_force_n: float
    cycle_time_s: float

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Outcome):
            return NotImplemented
        return (
            self.status == other.status
            and self.captured == other.captured
            and _same(self.peak_force_n, other.peak_force_n)
            and _same(self.cycle_time_s, other.cycle_time_s)
        )

    def __hash__(self) -> int:
        return hash((self.status, self.captured, repr(self.peak_force_n), repr(self.cycle_time_s)))

    def to_dict(self) -> dict[str, Any]:
        """Plain data (NaN as None)."""
        return {
            "status": self.status,
            "captured": self.captured,
            "peak_force_n": finite_or_none(self.peak_force_n),
            "cycle_time_s": finite_or_none(self.cycle_time_s),
        }


@dataclass(frozen=True)
class Case:
    """One evaluated scenario.

    Attributes
    ----------
    inputs : dict of str to float
        The evaluator inputs (every quantity of the specification); pass them to
        :func:`replay` to evaluate the case again.
    outcome : Outcome
        What the evaluator found.
    source : str
        Where it was evaluated: ``"translation"``, ``"rotation"``, ``"combined"``,
        ``"corner"``, ``"refinement"`` or ``"nominal"``.
    """

    inputs: dict[str, float]
    outcome: Outcome
    source: str

    def to_dict(self) -> dict[str, Any]:
        """Plain data."""
        return {"inputs": dict(self.inputs), "outcome": self.outcome.to_dict(), "source": self.source}


@dataclass(frozen=True)
class WorstCaseResult:
    """The outcome of :func:`find_worst_case`.

    Attributes
    ----------
    worst : Case
        The case of largest finite peak contact force over everything evaluated.
    misalignment : tuple of Case
        Every misalignment-type case (``source`` names its type), in evaluation order.
    worst_by_type : dict of str to Case
        The worst case of each misalignment type evaluated.
    worst_corner : Case or None
        The worst corner of the tolerance box (None if corners were not enumerated).
    n_corners : int
        Corners evaluated (``2**d``, or 0).
    refined : bool
        Whether the differential-evolution refinement ran.
    n_evaluations : int
        Scenarios evaluated in all.
    n_diverged : int
        Of those, scenarios with status ``"diverged"`` or a non-finite force.
    config_hash : str
        Hex sha256 of the specification, evaluator and search settings.
    """

    worst: Case
    misalignment: tuple[Case, ...]
    worst_by_type: dict[str, Case]
    worst_corner: Case | None
    n_corners: int
    refined: bool
    n_evaluations: int
    n_diverged: int
    config_hash: str = field(default="")

    def to_dict(self) -> dict[str, Any]:
        """Plain data."""
        return {
            "worst": self.worst.to_dict(),
            "misalignment": [c.to_dict() for c in self.misalignment],
            "worst_by_type": {k: c.to_dict() for k, c in self.worst_by_type.items()},
            "worst_corner": None if self.worst_corner is None else self.worst_corner.to_dict(),
            "n_corners": self.n_corners,
            "refined": self.refined,
            "n_evaluations": self.n_evaluations,
            "n_diverged": self.n_diverged,
            "config_hash": self.config_hash,
        }

    def to_json(self, indent: int | None = 2) -> str:
        """:meth:`to_dict` as JSON text."""
        return json.dumps(self.to_dict(), indent=indent, allow_nan=False)


def _outcome(outputs: Mapping[str, NDArray[Any]], i: int) -> Outcome:
    return Outcome(
        status=STUDY_STATUSES[int(outputs["status"][i])],
        captured=bool(outputs["captured"][i]),
        peak_force_n=float(outputs["peak_force_n"][i]),
        cycle_time_s=float(outputs["cycle_time_s"][i]),
    )


def replay(evaluator: Evaluator, inputs: Mapping[str, float]) -> Outcome:
    """Evaluate one scenario: ``inputs`` (quantity name -> value) as a chunk of one row."""
    arrays = {k: np.array([float(v)], dtype=np.float64) for k, v in inputs.items()}
    return _outcome(check_outputs(evaluator.evaluate(arrays), 1, STUDY_STATUSES), 0)


class _Search:
    """Evaluates points of the box in batches and keeps the maximum over all of them."""

    def __init__(self, spec: ToleranceSpec, evaluator: Evaluator, batch_size: int) -> None:
        self.spec = spec
        self.evaluator = evaluator
        self.batch_size = batch_size
        self.names = spec.names
        self.nominal = spec.nominal()
        self.best: Case | None = None
        self.best_score = -math.inf
        self.n_evaluations = 0
        self.n_diverged = 0

    def evaluate(self, points: NDArray[np.float64], source: str) -> tuple[NDArray[np.float64], list[Case]]:
        """Evaluate ``points`` (shape (m, len(names))); returns the scores (finite force or
        -inf) and, per batch, the best case of each batch."""
        m = points.shape[0]
        scores = np.empty(m, dtype=np.float64)
        best_cases: list[Case] = []
        for a in range(0, m, self.batch_size):
            b = min(a + self.batch_size, m)
            inputs = {q: np.ascontiguousarray(points[a:b, j]) for j, q in enumerate(self.names)}
            out = check_outputs(self.evaluator.evaluate(inputs), b - a, STUDY_STATUSES)
            force = out["peak_force_n"]
            diverged = (out["status"] == STUDY_STATUSES.index("diverged")) | ~np.isfinite(force)
            # A peg that is not captured is driven into the hole's top face: its force says
            # nothing about the plan (the summary's force statistics leave it out too).
            s = np.where(diverged | ~out["captured"], -math.inf, force)
            scores[a:b] = s
            self.n_evaluations += b - a
            self.n_diverged += int(diverged.sum())
            k = int(np.argmax(s))
            case = Case({q: float(points[a + k, j]) for j, q in enumerate(self.names)}, _outcome(out, k), source)
            best_cases.append(case)
            if self.best is None or s[k] > self.best_score:
                self.best, self.best_score = case, float(s[k])
        return scores, best_cases

    def cases(self, points: NDArray[np.float64], source: str) -> list[Case]:
        """Evaluate ``points`` and return every case (for the short misalignment list)."""
        out: list[Case] = []
        for i in range(points.shape[0]):
            _, (case,) = self.evaluate(points[i : i + 1], source)
            out.append(case)
        return out

    def point(self, overrides: Mapping[str, float]) -> NDArray[np.float64]:
        return np.array([overrides.get(q, self.nominal[q]) for q in self.names], dtype=np.float64)


def _best(cases: Sequence[Case]) -> Case:
    def key(c: Case) -> float:
        f = c.outcome.peak_force_n
        return f if math.isfinite(f) and c.outcome.status != "diverged" and c.outcome.captured else -math.inf

    best = cases[0]
    for c in cases[1:]:
        if key(c) > key(best):
            best = c
    return best


def find_worst_case(
    spec: ToleranceSpec | Mapping[str, Any] | str | os.PathLike[str],
    evaluator: Evaluator,
    *,
    seed: int = 0,
    corners: bool = True,
    refine: bool = True,
    max_corner_dimensions: int = 16,
    maxiter: int = 30,
    popsize: int = 15,
    tol: float = 0.01,
    batch_size: int = 4096,
) -> WorstCaseResult:
    """The worst case (largest peak contact force) over the tolerance box.

    Parameters
    ----------
    spec : ToleranceSpec, mapping or path
        The tolerances; the box is their :attr:`~peginsert.study.tolerances.Tolerance.limits`.
    evaluator : Evaluator
        Evaluates chunks of scenarios.
    seed : int, default 0
        Root seed of the refinement (and of its initial population).
    corners : bool, default True
        Enumerate all ``2**d`` corners of the box over the ``d`` varied quantities.
    refine : bool, default True
        Refine by differential evolution, maximising the peak force.
    max_corner_dimensions : int, default 16
        Refuse to enumerate corners over more varied quantities than this (``2**d``
        evaluations); raise it to enumerate anyway, or pass ``corners=False``.
    maxiter, popsize, tol : int, int, float
        ``scipy.optimize.differential_evolution`` settings (the population has
        ``max(5, popsize * d)`` members).
    batch_size : int, default 4096
        Largest evaluator call for the corners.

    Returns
    -------
    WorstCaseResult
        The worst case, the misalignment cases, the worst corner and counts.
    """
    spec = ToleranceSpec.coerce(spec)
    check_spec_not_empty(spec)
    seed = check_seed(seed)
    for name, v in (
        ("max_corner_dimensions", max_corner_dimensions),
        ("maxiter", maxiter),
        ("popsize", popsize),
        ("batch_size", batch_size),
    ):
        if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < (0 if name == "maxiter" else 1):
            raise ParameterError(name, v, "an integer >= " + ("0" if name == "maxiter" else "1"))
    varied = spec.varied
    d = len(varied)
    if corners and d > max_corner_dimensions:
        raise ParameterError(
            "corners",
            f"2**{d} = {2**d} corners",
            f"at most 2**max_corner_dimensions = 2**{max_corner_dimensions}: {d} quantities are varied; pass "
            f"max_corner_dimensions={d} to enumerate them all, or corners=False to go straight to the refinement",
        )
    search = _Search(spec, evaluator, int(batch_size))
    limits = spec.limits()

    # The nominal scenario first, so that there is always a case.
    (nominal_case,) = search.cases(search.point({})[None, :], "nominal")

    # 1. Misalignment types.
    misalignment: list[Case] = []
    by_type: dict[str, Case] = {}
    present = {q for q in ("dx", "dy", "dyaw") if q in varied}
    for kind, axes in MISALIGNMENT_TYPES.items():
        used = [q for q in axes if q in present]
        if not used or (kind == "combined" and not ({"dx", "dy"} & present and "dyaw" in present)):
            continue
        points = np.array(
            [search.point(dict(zip(used, values))) for values in itertools.product(*(limits[q] for q in used))]
        )
        cases = search.cases(points, kind)
        misalignment.extend(cases)
        by_type[kind] = _best(cases)

    # 2. Corners.
    worst_corner: Case | None = None
    n_corners = 0
    if corners and d > 0:
        lo = np.array([limits[q][0] for q in varied])
        hi = np.array([limits[q][1] for q in varied])
        cols = [spec.names.index(q) for q in varied]
        base = search.point({})
        corner_best: list[Case] = []
        total = 2**d
        for a in range(0, total, int(batch_size)):
            b = min(a + int(batch_size), total)
            bits = (np.arange(a, b, dtype=np.int64)[:, None] >> np.arange(d, dtype=np.int64)) & 1
            points = np.tile(base, (b - a, 1))
            points[:, cols] = np.where(bits == 1, hi, lo)
            _, best = search.evaluate(points, "corner")
            corner_best.extend(best)
        n_corners = total
        worst_corner = _best(corner_best)

    # 3. Refinement.
    refined = False
    if refine and d > 0 and maxiter > 0:
        refined = True
        cols = [spec.names.index(q) for q in varied]
        base = search.point({})
        lo = np.array([limits[q][0] for q in varied])
        hi = np.array([limits[q][1] for q in varied])
        size = max(5, int(popsize) * d)
        u = sample_uniforms(varied, sampler="lhs", seed=seed, n=size, start=0, stop=size)
        init = lo + u * (hi - lo)
        seeds = [c for c in (worst_corner, _best(misalignment) if misalignment else None) if c is not None]
        for row, case in enumerate(seeds):
            init[row] = [case.inputs[q] for q in varied]

        def objective(x: NDArray[np.float64]) -> NDArray[np.float64]:
            x2 = np.atleast_2d(np.asarray(x, dtype=np.float64).T)  # (S, d)
            points = np.tile(base, (x2.shape[0], 1))
            points[:, cols] = np.clip(x2, lo, hi)
            scores, _ = search.evaluate(points, "refinement")
            return -scores

        settings: dict[str, Any] = {
            "maxiter": int(maxiter),
            "popsize": int(popsize),
            "tol": float(tol),
            "init": init,
            "polish": False,
            "updating": "deferred",
            "vectorized": True,
        }
        rng = derived_generator(seed, "worst-case", "differential-evolution")
        try:
            optimize.differential_evolution(objective, list(zip(lo.tolist(), hi.tolist())), rng=rng, **settings)
        except TypeError as e:  # pragma: no cover - scipy < 1.15 calls it ``seed``
            if "rng" not in str(e):
                raise
            optimize.differential_evolution(objective, list(zip(lo.tolist(), hi.tolist())), seed=rng, **settings)

    worst = search.best if search.best is not None else nominal_case
    config_hash = spec.config_hash(
        {
            "purpose": "worst_case",
            "evaluator": evaluator_config(evaluator),
            "seed": seed,
            "corners": corners,
            "refine": refine,
            "maxiter": int(maxiter),
            "popsize": int(popsize),
            "tol": float(tol),
        }
    )
    return WorstCaseResult(
        worst=worst,
        misalignment=tuple(misalignment),
        worst_by_type=by_type,
        worst_corner=worst_corner,
        n_corners=n_corners,
        refined=refined,
        n_evaluations=search.n_evaluations,
        n_diverged=search.n_diverged,
        config_hash=config_hash,
    )
