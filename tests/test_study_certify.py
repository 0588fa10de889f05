"""Certified recommendations (issue 28): a robust form is recommended only when the lower end of
its held-out interval meets the request, and the samples grow so that a high request can be
shown at all."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from peginsert.cli.common import probability
from peginsert.study import StudyConfig
from peginsert.study.certify import (
    HELDOUT_CONFIDENCE,
    certifying_rate,
    design_size,
    design_target,
    heldout_size,
    parts_to_certify,
)
from peginsert.study.evaluator import STUDY_STATUSES
from peginsert.study.report import _robust_lines
from peginsert.study.robust import FORM_NAMES, ROBUST_FORMS, RobustForms, RobustPlan
from peginsert.study.statistics import clopper_pearson

DEFAULT = StudyConfig.default()


def _plan(form: str, cycle: float, k: int, h: int) -> RobustPlan:
    """A judged form: ``k`` of ``h`` held-out parts inserted."""
    return RobustPlan(
        form,
        True,
        None,
        None,
        0.0,
        cycle,
        {},
        1024,
        1.0,
        heldout_samples=h,
        heldout_success=k / h,
        heldout_ci=clopper_pearson(k, h, HELDOUT_CONFIDENCE),
    )


def test_the_default_study_keeps_its_samples_and_a_high_request_grows_them() -> None:
    # At 99 % the configured samples already suffice: the README's figures stand.
    assert design_size(DEFAULT) == DEFAULT.robust_samples == 1024
    assert heldout_size(DEFAULT) == DEFAULT.robust_heldout == 2048
    # At 99.9 %: the design target below 1, the held-out rows enough for zero failures.
    m = design_size(DEFAULT, 0.999)
    assert m == math.ceil(2 * 1.64**2 * 0.999 / 0.001) == 5374
    assert design_target(0.999, m) == pytest.approx(0.999 + 0.001 / math.sqrt(2), rel=1e-6)
    assert design_target(0.999, m) < 1.0 and design_target(0.999, DEFAULT.robust_samples) == 1.0
    # The held-out rows: three times the count that certifies with no failure (3,688 at 99.9 %),
    # as far as the study's n.
    zero = parts_to_certify(1.0, 0.999)
    assert zero == 3688 and clopper_pearson(zero, zero)[0] >= 0.999 > clopper_pearson(zero - 1, zero - 1)[0]
    assert heldout_size(DEFAULT.replace(n=20_000), 0.999) == math.ceil(3 * math.log(0.025) / math.log(0.999))
    # Beyond the study's n the rare-event estimate certifies (test_study_rare.py): the held-out
    # rows stay as configured.
    assert heldout_size(DEFAULT, 0.999) == DEFAULT.robust_heldout == 2048
    # On them a plan may fail a few parts and be certified; on 2,048 it must fail none, and on
    # fewer than 3,688 no plan can be.
    assert certifying_rate(0.999, 10_000) == 0.9997  # three failures
    assert certifying_rate(0.999, 3688) == 1.0 and certifying_rate(0.999, 2048) == math.inf
    # Too few rows to certify: the design demands what it would without them (and the study
    # then says none is certified).
    assert design_target(0.999, 5374, 2048) == design_target(0.999, 5374) < 1.0
    assert design_target(0.99, 1024, 2048) == design_target(0.99, 1024)  # the default: unchanged


@settings(max_examples=40)
@given(p=st.floats(0.5, 0.9995), margin=st.floats(0.05, 0.9))
def test_parts_to_certify_is_the_count_at_which_the_rate_is_certified(p: float, margin: float) -> None:
    """At the returned count, the observed rate's interval certifies ``p``; at half of it, not (the
    failures are rounded, so the count is minimal only to within that rounding)."""
    success = p + margin * (1.0 - p)
    h = parts_to_certify(success, p)
    assert h is not None

    def lower(n: int) -> float:
        return clopper_pearson(n - round((1.0 - success) * n), n, HELDOUT_CONFIDENCE)[0]

    assert lower(h) >= p
    assert lower(max(1, h // 2)) < p
    # A rate that does not exceed the request is never certified.
    assert parts_to_certify(p, p) is None and parts_to_certify(p - 1e-3, p) is None


def test_with_no_failure_the_count_is_the_closed_form() -> None:
    for p in (0.9, 0.99, 0.999, 0.9999):
        assert parts_to_certify(1.0, p) == math.ceil(math.log(0.025) / math.log(p))


@settings(max_examples=40)
@given(p=st.floats(0.5, 0.9995), h=st.integers(10, 20_000))
def test_the_certifying_rate_is_the_least_certified_fraction(p: float, h: int) -> None:
    r = certifying_rate(p, h)
    if math.isinf(r):
        assert clopper_pearson(h, h, HELDOUT_CONFIDENCE)[0] < p
        return
    k = round(r * h)
    assert clopper_pearson(k, h, HELDOUT_CONFIDENCE)[0] >= p
    assert k == 0 or clopper_pearson(k - 1, h, HELDOUT_CONFIDENCE)[0] < p
    # A design that meets its target on the design sample would be certified at that rate.
    assert design_target(p, 1024, h) >= r


@settings(max_examples=60)
@given(
    data=st.lists(
        st.tuples(st.floats(0.3, 30.0), st.integers(0, 40), st.integers(200, 6000)),
        min_size=len(ROBUST_FORMS),
        max_size=len(ROBUST_FORMS),
    ),
    p=st.sampled_from([0.95, 0.99, 0.995, 0.999]),
)
def test_the_recommendation_is_the_fastest_certified_form(data: list[tuple[float, int, int]], p: float) -> None:
    forms = {f: _plan(f, cycle, h - min(fails, h), h) for f, (cycle, fails, h) in zip(ROBUST_FORMS, data)}
    r = RobustForms(p, design_target(p, 1024), 1.0, forms)
    best = r.recommended
    certified = [f for f in forms.values() if f.heldout_ci[0] >= p]
    if not certified:
        assert best is None
    else:
        assert best is not None and best.lower_bound >= p
        assert best.cycle_time_s == min(f.cycle_time_s for f in certified)
    d = r.to_dict()
    for f in d["forms"]:
        assert f["certified"] == (f["lower_bound"] >= p)
        assert f["lower_bound"] == forms[f["form"]].heldout_ci[0]


def test_a_point_estimate_at_the_request_is_not_recommended_and_the_summary_says_why() -> None:
    """2,047 of 2,048 is 99.95 %: short of certifying 99.9 % (lower end 99.73 %)."""
    forms = {
        "touch_varying": _plan("touch_varying", 0.54, 2045, 2048),  # 99.85 %: short of the request
        "touch_segments": _plan("touch_segments", 0.70, 2047, 2048),  # 99.95 %, not certified
    }
    r = RobustForms(0.999, 1.0, 1.0, forms)
    assert r.recommended is None
    need = r.parts_to_certify("touch_segments")
    assert need is not None and need > 2048 and r.parts_to_certify("touch_varying") is None
    d = r.to_dict()
    lines = "\n".join(_robust_lines({"robust_plan": d, "robust": {f["form"]: f for f in d["forms"]}}))
    assert "(short of the request)" in lines and "not certified: lower bound 99.73 %" in lines
    assert "none is certified to insert 99.9 %" in lines and f"about {need} held-out parts" in lines
    # A request of many nines is shown as asked, not rounded to "100 %".
    d = RobustForms(0.9999999, 1.0, 1.0, forms).to_dict()
    lines = "\n".join(_robust_lines({"robust_plan": d, "robust": {f["form"]: f for f in d["forms"]}}))
    assert "99.99999 %" in lines and "100 %" not in lines


def test_a_certified_decision_is_wrong_at_most_at_its_stated_rate() -> None:
    """A synthetic evaluator whose true success is exactly the request: over many seeds of held-out
    rows, the certified decision says yes at most 2.5 % of the time (the interval's one side),
    while the point estimate says yes about half the time."""
    from peginsert.study.judgement import judge_evaluator
    from peginsert.study.robust import _with_judgement

    class Synthetic:
        """Reports ``k`` of the parts asked about inserted, the rest over the force limit."""

        k = 0

        def evaluate(self, inputs: object, keys: np.ndarray) -> dict[str, np.ndarray]:
            status = np.full(keys.size, STUDY_STATUSES.index("over_force_limit"), dtype=np.int8)
            status[: self.k] = STUDY_STATUSES.index("inserted")
            none = np.full(keys.size, math.nan)  # no figures: the decision reads the counts alone
            return {"status": status, "captured": np.ones(keys.size, bool), "peak_force_n": none, "cycle_time_s": none}

    rng = np.random.default_rng(20261224)
    ev = Synthetic()
    for p in (0.999, 0.9999):
        h = heldout_size(DEFAULT.replace(n=10**6), p)
        keys = np.arange(h, dtype=np.uint64)
        k = rng.binomial(h, p, size=4000)
        counts, draw = np.unique(k, return_inverse=True)  # the decision once per count drawn
        said_yes = np.zeros(counts.size, bool)
        for j, x in enumerate(counts):
            ev.k = int(x)
            plan = _with_judgement(_plan("varying", 0.5, 0, 1), judge_evaluator(ev, {}, keys))  # type: ignore[arg-type]
            assert plan.heldout_samples == h and plan.heldout_success == x / h
            said_yes[j] = plan.certifies(p)
            assert said_yes[j] == (RobustForms(p, 1.0, 1.0, {"varying": plan}).recommended is plan)
        wrong = float(np.mean(said_yes[draw]))
        assert wrong <= 0.025 + 3 * math.sqrt(0.025 * 0.975 / k.size), (p, wrong)
        assert np.mean(k / h >= p) > 0.3  # what reading the point estimate would do


def test_the_command_line_reads_a_probability_as_a_fraction_or_a_percentage() -> None:
    assert probability("0.999") == 0.999
    assert probability("99.9%") == 0.999  # as written, not 99.9 * 0.01
    assert probability(" 99.99 % ") == 0.9999
    with pytest.raises(Exception, match="not a probability"):
        probability("high")


def _report(forms: dict[str, RobustPlan], p: float = 0.99) -> str:
    d = RobustForms(p, 1.0, 1.0, forms).to_dict()
    return "\n".join(_robust_lines({"robust_plan": d, "robust": {f["form"]: f for f in d["forms"]}}))


def test_the_summary_says_what_a_cell_without_a_sensor_should_run() -> None:
    """Where the recommended form needs the sensor, the summary names the fastest certified
    unguarded form; where it does not, it adds nothing; where no unguarded form is certified, it
    says so."""
    touch = _plan("touch_varying", 0.40, 2045, 2048)
    slow, fast = _plan("segments", 0.73, 2043, 2048), _plan("varying", 0.49, 2041, 2048)
    text = _report({"touch_varying": touch, "varying": fast, "segments": slow})
    line = next(x for x in text.splitlines() if x.strip().startswith("without a sensor"))
    assert FORM_NAMES["varying"] in line and "0.490 s" in line and "99.66 %" in line
    # The unguarded form recommended: nothing to add.
    assert "without a sensor" not in _report(
        {"touch_varying": _plan("touch_varying", 0.6, 2045, 2048), "varying": fast}
    )
    # No unguarded form certified (2,010 of 2,048 is 98.1 %).
    text = _report({"touch_varying": touch, "varying": _plan("varying", 0.49, 2010, 2048)})
    assert "without a sensor none of the unguarded forms asked for is certified at 99 %" in text
