"""Summary statistics: exact intervals against scipy, percentiles, counts, row selection."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from scipy import stats

from peginsert import ParameterError
from peginsert.study import STUDY_STATUSES, clopper_pearson, percentiles, status_counts, summarize


@pytest.mark.parametrize("n", [1, 2, 5, 10, 37, 1000, 123457])
@pytest.mark.parametrize("confidence", [0.9, 0.95, 0.999])
def test_clopper_pearson_matches_binomtest(n: int, confidence: float) -> None:
    for k in sorted({0, 1, n // 3, n // 2, n - 1, n}):
        if not 0 <= k <= n:
            continue
        ref = stats.binomtest(k, n).proportion_ci(confidence_level=confidence, method="exact")
        lo, hi = clopper_pearson(k, n, confidence)
        # binomtest finds the limits with brentq (xtol 2e-12): agree to that.
        assert lo == pytest.approx(ref.low, rel=1e-9, abs=5e-12)
        assert hi == pytest.approx(ref.high, rel=1e-9, abs=5e-12)
        assert 0.0 <= lo <= k / n <= hi <= 1.0


def test_clopper_pearson_closed_forms() -> None:
    # k = 1: 1 - (1 - p)^n = alpha/2; k = n - 1 symmetric.
    n, alpha = 123457, 0.1
    exact = -np.expm1(np.log1p(-alpha / 2) / n)
    assert clopper_pearson(1, n, 0.9)[0] == pytest.approx(exact, rel=1e-12)
    assert clopper_pearson(n - 1, n, 0.9)[1] == pytest.approx(1 - exact, rel=1e-12)


def test_clopper_pearson_edges() -> None:
    lo, hi = clopper_pearson(0, 20)
    assert lo == 0.0 and hi == pytest.approx(1 - 0.025 ** (1 / 20))
    lo, hi = clopper_pearson(20, 20)
    assert hi == 1.0 and lo == pytest.approx(0.025 ** (1 / 20))
    for bad in [(-1, 10), (11, 10), (0, 0), (1.5, 10)]:
        with pytest.raises(ParameterError):
            clopper_pearson(*bad)  # type: ignore[arg-type]
    with pytest.raises(ParameterError):
        clopper_pearson(1, 10, 1.0)


def test_percentiles() -> None:
    p = percentiles([np.nan, 1.0, 2.0, 3.0, 4.0, np.inf])
    assert p.n == 4 and p.p50 == 2.5 and p.max == 4.0
    assert p.p99 == pytest.approx(np.percentile([1, 2, 3, 4], 99))
    e = percentiles([])
    assert e.n == 0 and math.isnan(e.p50) and math.isnan(e.max)


def test_status_counts_lists_every_status() -> None:
    c = status_counts(np.array([0, 0, 3], dtype=np.int8))
    assert list(c) == list(STUDY_STATUSES)
    assert c == {
        "inserted": 2,
        "not_captured": 0,
        "over_force_limit": 0,
        "diverged": 1,
        "stalled": 0,
        "dt_too_coarse": 0,
    }
    with pytest.raises(ParameterError):
        status_counts([len(STUDY_STATUSES)])
    # A longer status list (a later "jammed") is counted without code changes.
    longer = (*STUDY_STATUSES, "jammed")
    assert status_counts([len(STUDY_STATUSES)] * 2, longer)["jammed"] == 2


def test_summarize_selects_rows() -> None:
    ins, nc, over, div = range(4)
    status = np.array([ins, ins, nc, over, div, ins], dtype=np.int8)
    captured = np.array([True, True, False, True, True, True])
    force = np.array([10.0, 20.0, 999.0, 80.0, np.nan, 30.0])
    cycle = np.array([1.0, 2.0, 50.0, 3.0, np.nan, 4.0])
    s = summarize(status, captured, force, cycle)
    assert s.n == 6
    assert s.counts == {
        "inserted": 3,
        "not_captured": 1,
        "over_force_limit": 1,
        "diverged": 1,
        "stalled": 0,
        "dt_too_coarse": 0,
    }
    assert s.n_captured == 5 and s.capture_probability == 5 / 6
    assert s.n_success == 3 and s.success_probability == 0.5
    assert s.capture_ci == clopper_pearson(5, 6) and s.success_ci == clopper_pearson(3, 6)
    # Force: captured and not diverged (not the uncaptured 999, not the diverged NaN).
    assert s.peak_force_n.n == 4 and s.peak_force_n.max == 80.0
    # Cycle time: inserted rows only.
    assert s.cycle_time_s.n == 3 and s.cycle_time_s.max == 4.0 and s.cycle_time_s.p50 == 2.0
    d = json.loads(s.to_json())
    assert d["capture_ci"] == list(s.capture_ci) and d["peak_force_n"]["max"] == 80.0


def test_summarize_json_has_no_nan() -> None:
    s = summarize([1, 1], [False, False], [1.0, 2.0], [1.0, 1.0])
    d = json.loads(s.to_json())
    assert d["peak_force_n"]["p50"] is None and d["cycle_time_s"]["n"] == 0
