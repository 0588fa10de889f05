"""Contact stiffness as a per-case quantity, the log-uniform tolerance, and the plan's margins
on its assumptions (peginsert.planner.margins)."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from typing import Any

import numpy as np
import pytest
from scipy import stats

from peginsert.errors import ParameterError
from peginsert.insertion import SCENARIO_COLUMNS
from peginsert.planner import plan_insertion
from peginsert.planner.verify import verify_rows
from peginsert.scenario import Scenario
from peginsert.study import Tolerance, ToleranceSpec
from peginsert.study.sampling import sample_inputs

K = SCENARIO_COLUMNS.index("contact_stiffness")


@pytest.fixture(scope="module")
def plan(planned: Callable[..., object]) -> object:
    return planned(Scenario.default(), baseline=False)


def _scan(s: Scenario, motion: object, quantity: str, values: np.ndarray) -> np.ndarray:
    """Direct verification of the motion at each value, one case per call (the slow reference):
    the scenario itself changed (``Scenario.replace``, not the margin search's row columns),
    its own row verified."""
    from peginsert.insertion import latest_end

    command = motion.commanded  # type: ignore[attr-defined]
    end = latest_end(command, 0.0 if s.timing is None else s.timing.max_delay)
    safe = []
    for v in values:
        if quantity == "friction":
            changed = s.replace(friction=float(v))
        else:
            field = {"contact_stiffness": "stiffness", "contact_damping": "damping"}[quantity]
            changed = s.replace(contact=dataclasses.replace(s.contact, **{field: float(v)}))
        assert changed.row()[SCENARIO_COLUMNS.index(quantity)] == v
        one = verify_rows(changed, changed.row()[None, :], np.zeros(1, np.uint64), command, motion.window_start, end)  # type: ignore[attr-defined]
        safe.append(bool(one.inserted[0]))
    return np.array(safe)


def test_the_row_carries_the_scenarios_contact() -> None:
    s = Scenario.default()
    row = s.row()
    assert row[K] == s.contact.stiffness and row[K + 1] == s.contact.damping


def test_a_row_with_the_assumed_stiffness_is_the_plain_run_bit_for_bit(plan: object) -> None:
    """Stiffness per row: the assumed value written into the column gives the plan's own
    verification bit for bit, and the column is what the run reads (twice the value, another
    peak)."""
    s = Scenario.default()
    m = plan.recommended  # type: ignore[attr-defined]
    assert m.verified_dt == s.dt
    rows = np.tile(s.row(), (3, 1))
    rows[1, K] = float(s.contact.stiffness)
    rows[2, K] = 2.0 * s.contact.stiffness
    v = verify_rows(s, rows, np.zeros(3, dtype=np.uint64), m.commanded, m.window_start, m.profile.end_time)
    assert v.peak_force_n[0] == v.peak_force_n[1] == m.peak_force_n
    assert v.peak_force_n[2] != v.peak_force_n[0]


def _assert_ends_match_a_scan(s: Scenario, motion: object, m: object) -> None:
    """Each end of a margin against the direct scan, one case per call: at the end safe, one
    resolution step beyond it not (the safe set need not be an interval further out: a peak is
    not monotone in the stiffness, as the impact's timing shifts); an end with nothing unsafe
    beyond it safe at the furthest value tried."""
    from peginsert.planner.margins import NONE_FOUND

    q, r = m.quantity, m.resolution  # type: ignore[attr-defined]
    assert _scan(s, motion, q, np.array([m.assumed])).all()  # type: ignore[attr-defined]
    if m.status_above == NONE_FOUND:  # type: ignore[attr-defined]
        assert _scan(s, motion, q, np.array([m.verified_up_to])).all()  # type: ignore[attr-defined]
    else:
        up = m.upper * np.array([1.0, 1 + r])  # type: ignore[attr-defined]
        assert _scan(s, motion, q, up).tolist() == [True, False], (q, "upper")
    if m.status_below == NONE_FOUND:  # type: ignore[attr-defined]
        assert _scan(s, motion, q, np.array([m.verified_from])).all()  # type: ignore[attr-defined]
    else:
        down = m.lower * np.array([1.0, 1 / (1 + r)])  # type: ignore[attr-defined]
        assert _scan(s, motion, q, down).tolist() == [True, False], (q, "lower")


@pytest.mark.parametrize("variant", ["default", "looser limit"])
def test_the_margin_search_agrees_with_a_direct_scan(variant: str, planned: Callable[..., Any]) -> None:
    s = Scenario.default() if variant == "default" else Scenario.default().replace(force_limit=150.0)
    p = planned(s, baseline=False)
    m = p.margins["contact_stiffness"]
    assert m.assumed == s.contact.stiffness and 1.0 < m.upper_factor < 16.0
    _assert_ends_match_a_scan(s, p.recommended, m)
    assert m.peak_at_half_n < p.recommended.peak_force_n < m.peak_at_double_n


def test_two_sided_margins_with_the_sensor_find_both_ends_and_say_thin_margin() -> None:
    """Issue 24: with the README's [sensor] table the touch-triggered plan is fragile to a softer
    contact as well as to a stiffer one. Both ends of every margin agree with a direct scan, the
    verdict says THIN MARGIN naming the end, and the report and JSON give both ends."""
    from peginsert.report import margin_lines
    from peginsert.sensor import WristSensor

    s = Scenario.default().replace(sensor=WristSensor())
    p = plan_insertion(s, baseline=False)
    assert p.recommended is not None and p.recommended.touch_triggered
    k = p.margins["contact_stiffness"]
    assert 1.0 < k.lower_factor < 1.5 and k.status_below == "over_force_limit"
    for m in p.margins.values():
        _assert_ends_match_a_scan(s, p.recommended, m)
    assert "THIN MARGIN on the contact stiffness (safe only from" in p.verdict
    line = next(x for x in margin_lines(p.margins, "", "") if x.startswith("contact stiffness"))
    assert f"safe from {k.lower:.3g} to {k.upper:.3g} N/m" in line and "over force limit below" in line
    d = k.to_dict()
    assert d["lower"] == {"value": k.lower, "factor": k.lower_factor, "status": "over_force_limit"}
    assert d["upper"]["value"] == k.upper and d["factor"] == min(k.lower_factor, k.upper_factor)


def test_friction_margin_and_the_verdict_names_a_thin_margin(plan: object) -> None:
    f = plan.margins["friction"]  # type: ignore[attr-defined]
    assert f.assumed == Scenario.default().friction and (f.factor > 1.0 or math.isinf(f.factor))
    thin = "THIN MARGIN" in plan.verdict  # type: ignore[attr-defined]
    assert thin == any(m.factor < 1.5 for m in plan.margins.values())  # type: ignore[attr-defined]


def test_a_stiff_contact_is_verified_at_a_finer_step_not_refused(plan: Any) -> None:
    """At dt = 1e-4 the step check refuses 2x the stiffness; the margin's runs resolve it."""
    m = plan.margins["contact_stiffness"]
    assert m.status_at_double in ("ok", "over_limit") and math.isfinite(m.peak_at_double_n)


def test_margins_in_json_and_vplus(plan: object) -> None:
    from peginsert.export import chosen_of_plan, plan_to_dict, vplus_text

    d = plan_to_dict(plan)["margins"]  # type: ignore[arg-type]
    assert set(d) == {"contact_stiffness", "friction", "contact_damping"}
    assert {"contact_stiffness_n_per_m", "peak_at_half_n", "peak_at_double_n"} <= set(d["contact_stiffness"])
    chosen = chosen_of_plan(plan)  # type: ignore[arg-type]
    text = vplus_text(chosen.plan_file, chosen.margins)
    assert "contact stiffness: safe from" in text and "; " in text


def test_loguniform_samples_follow_scipy() -> None:
    spec = ToleranceSpec([Tolerance.loguniform("contact_stiffness", 5e6, 2e7)])
    x = sample_inputs(spec, sampler="random", seed=7, n=4000, start=0, stop=4000)["contact_stiffness"]
    assert x.min() >= 5e6 and x.max() <= 2e7
    p = stats.kstest(x, stats.loguniform(5e6, 2e7).cdf).pvalue
    assert p > 0.01
    # And it is not the uniform on the same bounds.
    assert stats.kstest(x, stats.uniform(5e6, 1.5e7).cdf).pvalue < 1e-6
    assert spec["contact_stiffness"].nominal == pytest.approx(1e7)


@pytest.mark.parametrize(
    ("bounds", "field"), [((0.0, 1e7), "bounds[0]"), ((-1.0, 1e7), "bounds[0]"), ((2e7, 1e7), "bounds")]
)
def test_loguniform_bad_bounds_are_named(bounds: tuple[float, float], field: str) -> None:
    with pytest.raises(ParameterError) as e:
        Tolerance.loguniform("contact_stiffness", *bounds)
    assert e.value.field == f"tolerances.contact_stiffness.{field}"


def test_a_study_with_the_stiffness_varied_fails_where_the_scan_says(plan: object) -> None:
    """Success by stiffness bin matches the per-bin verdicts of the direct scan."""
    from peginsert.study import PlanEvaluator, run_study

    s = Scenario.default()
    m = plan.margins["contact_stiffness"]  # type: ignore[attr-defined]
    lo, hi = 0.5 * m.upper, 2.0 * m.upper
    spec = ToleranceSpec([Tolerance.loguniform("contact_stiffness", lo, hi)])
    evaluator = PlanEvaluator.from_plan(plan)
    result = run_study(spec, evaluator, n=64, sampler="sobol", seed=3, progress=False, out_dir=None)
    assert 0 < result.counts["inserted"] < 64
    from peginsert.study.sampling import sample_inputs as draw

    x = draw(spec, sampler="sobol", seed=3, n=64, start=0, stop=64)["contact_stiffness"]
    out = evaluator.evaluate({"contact_stiffness": x})
    inserted = out["status"] == 0
    boundary = m.upper * (1 + m.resolution)
    assert inserted[x <= m.upper].all() and not inserted[x > boundary].any()
    assert result.counts["inserted"] == int(inserted.sum())
    del s
