"""Worst case over the tolerance box: misalignment types, complete corners, refinement, replay."""

from __future__ import annotations

import itertools
import json

import numpy as np
import pytest
from study_double import ClosedFormEvaluator, RecordingEvaluator, example_spec

from peginsert import ParameterError
from peginsert.study import Tolerance, ToleranceSpec, find_worst_case, replay, run_study


def test_corners_are_enumerated_completely() -> None:
    spec = example_spec()
    rec = RecordingEvaluator(ClosedFormEvaluator())
    result = find_worst_case(spec, rec, refine=False, batch_size=16)
    varied = spec.varied
    d = len(varied)
    assert result.n_corners == 2**d
    rows = rec.rows()
    limits = spec.limits()
    # Without refinement, the nominal and misalignment cases are single rows, the corners batches.
    corner_calls = [c for c in rec.calls if len(c["dx"]) > 1]
    points = np.column_stack([np.concatenate([c[q] for c in corner_calls]) for q in spec.names])
    assert points.shape[0] == 2**d
    distinct = {tuple(p) for p in points}
    assert len(distinct) == 2**d
    expected = {
        tuple(dict(zip(varied, values)).get(q, spec.nominal()[q]) for q in spec.names)
        for values in itertools.product(*(limits[q] for q in varied))
    }
    assert distinct == expected
    for j, q in enumerate(spec.names):
        lo, hi = limits[q]
        assert np.all((points[:, j] == lo) | (points[:, j] == hi)), q
    # The worst corner is the largest force among the corners.
    assert result.worst_corner is not None
    assert result.worst_corner.outcome.peak_force_n == pytest.approx(
        max(
            float(f)
            for f in ClosedFormEvaluator().evaluate({q: points[:, j] for j, q in enumerate(spec.names)})["peak_force_n"]
            if np.isfinite(f)
        )
    )
    assert result.n_evaluations == rows["dx"].size


def test_misalignment_types_at_every_sign_combination() -> None:
    spec = example_spec()
    result = find_worst_case(spec, ClosedFormEvaluator(), corners=False, refine=False)
    by = {}
    for c in result.misalignment:
        by.setdefault(c.source, []).append(c)
    assert {k: len(v) for k, v in by.items()} == {"translation": 4, "rotation": 2, "combined": 8}
    nominal = spec.nominal()
    limits = spec.limits()
    for kind, axes in {"translation": ("dx", "dy"), "rotation": ("dyaw",), "combined": ("dx", "dy", "dyaw")}.items():
        seen = {tuple(c.inputs[q] for q in axes) for c in by[kind]}
        assert seen == set(itertools.product(*(limits[q] for q in axes)))
        for c in by[kind]:
            for q in spec.names:
                if q not in axes:
                    assert c.inputs[q] == nominal[q], (kind, q)
        assert result.worst_by_type[kind].outcome.peak_force_n == max(c.outcome.peak_force_n for c in by[kind])
    assert result.worst_corner is None and result.n_corners == 0 and not result.refined


def test_refined_worst_case_is_no_better_than_anything_seen_and_replays() -> None:
    # Friction's fake-force bump at 0.25 lies inside its range: the worst case is not a corner.
    spec = ToleranceSpec(
        (
            Tolerance.normal("dx", 0.0, 1e-4),
            Tolerance.uniform("dy", -3e-4, 3e-4),
            Tolerance.uniform("friction", 0.1, 0.3),
            Tolerance.uniform("servo_stiffness_scale", 0.8, 1.2),
        )
    )
    rec = RecordingEvaluator(ClosedFormEvaluator())
    result = find_worst_case(spec, rec, seed=4)
    assert result.refined and result.worst_corner is not None
    worst = result.worst.outcome.peak_force_n
    assert worst == rec.max_force()  # the maximum over every evaluation, refinement included
    assert worst >= result.worst_corner.outcome.peak_force_n
    assert all(worst >= c.outcome.peak_force_n for c in result.misalignment)
    # Here the refinement finds the interior maximum, which no corner reaches.
    assert result.worst.source == "refinement"
    assert worst > result.worst_corner.outcome.peak_force_n * 1.05
    assert result.worst.inputs["friction"] == pytest.approx(0.25, abs=0.02)
    # Every input of the worst case is inside the box.
    for q, (lo, hi) in spec.limits().items():
        assert lo <= result.worst.inputs[q] <= hi
    # Nothing sampled by a study is worse than the worst case.
    study = run_study(spec, ClosedFormEvaluator(), n=4096, sampler="random", seed=1, progress=False)
    assert study.peak_force_n.max <= worst
    # Replay: evaluating the reported inputs alone gives the reported outcome, bit for bit.
    assert replay(ClosedFormEvaluator(), result.worst.inputs) == result.worst.outcome
    assert replay(ClosedFormEvaluator(), result.worst_corner.inputs) == result.worst_corner.outcome
    # Deterministic from the seed.
    again = find_worst_case(spec, ClosedFormEvaluator(), seed=4)
    assert again.worst == result.worst and again.n_evaluations == result.n_evaluations
    d = json.loads(result.to_json())
    assert d["worst"]["inputs"] == result.worst.inputs and d["worst"]["source"] == "refinement"


def test_diverged_cases_are_counted_never_the_worst() -> None:
    spec = ToleranceSpec((Tolerance.uniform("dx", -3e-4, 3e-4), Tolerance.uniform("servo_damping_scale", 0.1, 1.0)))
    result = find_worst_case(spec, ClosedFormEvaluator(), maxiter=5)
    assert result.n_diverged > 0
    assert result.worst.outcome.status != "diverged"
    assert np.isfinite(result.worst.outcome.peak_force_n)


def test_too_many_corners_is_refused_politely() -> None:
    spec = example_spec()
    d = len(spec.varied)
    with pytest.raises(ParameterError, match=f"max_corner_dimensions={d}") as info:
        find_worst_case(spec, ClosedFormEvaluator(), max_corner_dimensions=d - 1)
    assert info.value.field == "corners"
    find_worst_case(spec, ClosedFormEvaluator(), max_corner_dimensions=d - 1, corners=False, maxiter=2)
