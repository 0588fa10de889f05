"""The rare-event estimator (peginsert.study.rare, issue 28) on synthetic populations whose
failure probability is known in closed form: its interval covers the truth at about its stated
rate over seeds, the estimate is unbiased, two failure regions are both found, and a rate it
cannot resolve is bounded, not reported as zero."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import special

from peginsert.errors import ConfigError, ParameterError
from peginsert.study import StudyConfig, Tolerance, ToleranceSpec
from peginsert.study.certify import HELDOUT_CONFIDENCE, HELDOUT_FACTOR, needs_rare_estimate
from peginsert.study.rare import (
    FailureEstimate,
    PopulationSample,
    RareEventSettings,
    estimate_failure,
    inputs_of_normals,
    ppm_text,
)
from peginsert.study.report import _robust_lines
from peginsert.study.robust import ROBUST_FORMS, RobustForms, RobustPlan, rare_design_sizes
from peginsert.study.statistics import clopper_pearson

#: Four independent normal quantities (their own units): the population of the synthetic tests.
SPEC = ToleranceSpec(
    [
        Tolerance.normal("dx", 0.0, 2e-4),
        Tolerance.normal("dy", 1e-5, 3e-4),
        Tolerance.normal("friction", 0.15, 0.01),
        Tolerance.normal("servo_stiffness_scale", 1.0, 0.05),
    ]
)
FAST = RareEventSettings(level_samples=500, final_samples=2000)


def _standard(inputs: dict[str, np.ndarray]) -> np.ndarray:
    """The parts back in standard-normal units, shape (N, 4)."""
    return np.column_stack([(inputs[t.name] - t.mean) / t.sigma for t in SPEC])


def _half_space(beta: float, direction: np.ndarray):
    """Fails where ``e . z > beta`` (``e`` a unit vector): P = Phi(-beta)."""
    e = direction / np.linalg.norm(direction)

    def severity(inputs: dict[str, np.ndarray], keys: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        g = _standard(inputs) @ e
        return g > beta, g / beta

    return severity


def _two_sided(beta: float):
    """Fails where ``|z_dy| > beta``, both signs: P = 2 Phi(-beta)."""

    def severity(inputs: dict[str, np.ndarray], keys: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        g = np.abs(_standard(inputs)[:, 1])
        return g > beta, g / beta

    return severity


def test_normals_map_to_the_populations_inverse_cdf() -> None:
    z = np.array([[0.0, 0.0, 0.0, 0.0], [1.0, -2.0, 0.5, 3.0]])
    inputs = inputs_of_normals(SPEC, z)
    np.testing.assert_allclose(_standard(inputs), z, rtol=1e-9, atol=1e-9)


@pytest.mark.parametrize("p", [1e-3, 1e-4, 1e-5])
def test_the_interval_covers_a_known_rate_at_about_its_stated_rate(p: float) -> None:
    """Over 40 seeds the 95 % interval covers the truth at least 34 times (the binomial's 1 %
    lower tail at 0.95 is 34 of 40), and the estimates' mean is within 4 of its standard errors
    of the truth (unbiased)."""
    beta = -float(special.ndtri(p))
    severity = _half_space(beta, np.array([1.0, 2.0, -0.5, 1.0]))
    estimates = [estimate_failure(severity, SPEC, rng=seed, settings=FAST) for seed in range(40)]
    covered = sum(e.ci[0] <= p <= e.ci[1] for e in estimates)
    assert covered >= 34, [(e.probability, e.ci) for e in estimates]
    values = np.array([e.probability for e in estimates])
    assert abs(values.mean() - p) <= 4 * values.std(ddof=1) / math.sqrt(values.size)
    # Far fewer parts than plain Monte Carlo would need to see the rate at all (3 / p).
    assert all(e.simulations < 0.5 * 3 / p for e in estimates if p <= 1e-4)
    assert all(not e.bounded and e.reached_failures and e.ess > 10 for e in estimates)


def _population_sample(severity, n: int, seed: int) -> PopulationSample:
    """``n`` parts of the population simulated before (drawn from ``seed``), as a first level."""
    z = np.random.default_rng(seed).standard_normal((n, len(SPEC.varied)))
    failed, sev = severity(inputs_of_normals(SPEC, z), np.zeros(n, dtype=np.uint64))
    return PopulationSample(z, np.asarray(failed), np.asarray(sev, dtype=np.float64))


@pytest.mark.parametrize("p", [1e-3, 1e-5])
def test_a_first_level_given_keeps_the_coverage_and_is_not_simulated_again(p: float) -> None:
    """With parts already simulated as its first level (as the held-out rows a plan was judged
    on), the interval still covers the truth at about its stated rate over 40 seeds, the mean is
    unbiased, and the estimate simulates one level fewer than it ran."""
    beta = -float(special.ndtri(p))
    severity = _half_space(beta, np.array([1.0, 2.0, -0.5, 1.0]))
    estimates = [
        estimate_failure(
            severity, SPEC, rng=seed, settings=FAST, first_level=_population_sample(severity, 800, 1000 + seed)
        )
        for seed in range(40)
    ]
    covered = sum(e.ci[0] <= p <= e.ci[1] for e in estimates)
    assert covered >= 34, [(e.probability, e.ci) for e in estimates]
    values = np.array([e.probability for e in estimates])
    assert abs(values.mean() - p) <= 4 * values.std(ddof=1) / math.sqrt(values.size)
    for e in estimates:
        assert e.reused == 800 and e.simulations == (e.levels - 1) * FAST.level_samples + FAST.final_samples
        assert e.to_dict()["reused"] == 800 and "simulated (and 800 already, its first level)" in e.summary()
    # The first level is used, not ignored: with it as the only level, the proposal is fitted to
    # its elite, so its main shift points along the failure direction (about 1.75 standard units
    # out, the mean of the top tenth); the same parts with their severities reversed fit the
    # opposite way.
    direction = np.array([1.0, 2.0, -0.5, 1.0]) / np.linalg.norm([1.0, 2.0, -0.5, 1.0])
    first = _population_sample(severity, 800, 1000)
    one = dataclasses.replace(FAST, max_levels=1)
    for sign in (1.0, -1.0):
        level = PopulationSample(first.normals, first.failed, sign * first.severity)
        e = estimate_failure(severity, SPEC, rng=0, settings=one, first_level=level)
        main = e.shifts[int(np.argmax(e.mixture))]
        assert sign * (main @ direction) / np.linalg.norm(main) > 0.9, (sign, main)
    alone = estimate_failure(severity, SPEC, rng=0, settings=FAST)
    assert alone.reused == 0 and alone.probability != estimates[0].probability


@pytest.mark.slow
def test_a_target_is_decided_at_the_first_look_that_can_and_its_error_is_kept() -> None:
    """Deciding a target in two looks: a rate far from it stops at half the final sample, a rate
    at it takes them all; each look's interval is at 97.5 %, so over seeds a rate exactly at the
    target is shown below it no more often than the one-sided 2.5 % allows (binomial 99 % upper
    quantile of 400 trials at 2.5 %: 18), and without a target one look at 95 % is made."""
    p = 1e-4
    beta = -float(special.ndtri(p))
    severity = _half_space(beta, np.array([1.0, -1.0, 0.5, 2.0]))
    half = FAST.final_samples // 2
    far = estimate_failure(severity, SPEC, rng=3, settings=FAST, target=10 * p)
    assert far.n == half and far.confidence == pytest.approx(0.975) and far.certifies(1 - 10 * p)
    assert far.simulations == far.levels * FAST.level_samples + half
    hopeless = estimate_failure(severity, SPEC, rng=3, settings=FAST, target=p / 10)
    assert hopeless.n == half and hopeless.ci[0] > p / 10 and not hopeless.certifies(1 - p / 10)
    plain = estimate_failure(severity, SPEC, rng=3, settings=FAST)
    assert plain.n == FAST.final_samples and plain.confidence == FAST.confidence
    one = estimate_failure(severity, SPEC, rng=3, settings=dataclasses.replace(FAST, looks=1), target=10 * p)
    assert (one.probability, one.ci, one.n) == (plain.probability, plain.ci, plain.n)
    at = [estimate_failure(severity, SPEC, rng=seed, settings=FAST, target=p) for seed in range(400)]
    assert any(e.n == FAST.final_samples for e in at) and any(e.n == half for e in at)
    shown = sum(e.certifies(1 - p) for e in at)
    assert shown <= 18, shown
    covered = sum(e.ci[0] <= p <= e.ci[1] for e in at)
    assert covered >= 0.95 * 400 - 3 * math.sqrt(400 * 0.05 * 0.95), covered


def test_a_first_level_of_the_wrong_shape_is_refused() -> None:
    severity = _half_space(3.0, np.array([1.0, 0.0, 0.0, 0.0]))
    good = _population_sample(severity, 100, 0)
    with pytest.raises(ParameterError, match="first_level.normals"):
        estimate_failure(
            severity,
            SPEC,
            rng=0,
            settings=FAST,
            first_level=PopulationSample(good.normals[:, :3], good.failed, good.severity),
        )
    with pytest.raises(ParameterError, match="first_level.normals"):
        PopulationSample(good.normals[:5], good.failed[:5], good.severity[:5])
    with pytest.raises(ParameterError, match="first_level.severity"):
        PopulationSample(good.normals, good.failed, good.severity[:-1])
    bad = good.normals.copy()
    bad[3, 1] = np.inf
    with pytest.raises(ParameterError, match="first_level.normals"):
        PopulationSample(bad, good.failed, good.severity)


def test_the_heldout_normals_are_the_heldout_rows() -> None:
    """The held-out rows' standard-normal coordinates map back to the rows themselves, for
    every sampler (the estimate's first level is the parts the plan was judged on)."""
    from peginsert.study.judgement import heldout_normals, heldout_rows

    for sampler in ("sobol", "lhs", "random"):
        config = StudyConfig.default().replace(sampler=sampler)
        inputs, keys = heldout_rows(config, 300)
        z = heldout_normals(config, 300)
        assert z.shape == (300, len(config.tolerances.varied)) and np.all(np.isfinite(z))
        back = inputs_of_normals(config.tolerances, z)
        for name, v in inputs.items():
            np.testing.assert_allclose(back[name], v, rtol=1e-9, atol=1e-15, err_msg=f"{sampler} {name}")


def test_two_failure_regions_are_both_found() -> None:
    """A single shift would find one sign of dy and report half the rate; the mixture covers
    both."""
    p = 2e-4
    beta = -float(special.ndtri(p / 2))
    estimates = [estimate_failure(_two_sided(beta), SPEC, rng=seed, settings=FAST) for seed in range(30)]
    covered = sum(e.ci[0] <= p <= e.ci[1] for e in estimates)
    assert covered >= 25, [(e.probability, e.ci) for e in estimates]
    for e in estimates:
        signs = {int(np.sign(mu[1])) for mu, w in zip(e.shifts, e.mixture) if w > 0.1}
        assert signs == {-1, 1}, e.shifts


def test_a_rate_beyond_reach_is_bounded_not_zero() -> None:
    """Nothing fails within reach of the levels: the estimate is not an interval of zero width
    at 0 but the bound the weights give (at most 1 / defensive times the proposal's rate)."""
    never = _half_space(40.0, np.array([1.0, 0.0, 0.0, 0.0]))
    e = estimate_failure(never, SPEC, rng=1, settings=FAST)
    assert e.failures == 0 and e.probability == 0.0 and e.bounded and not e.reached_failures
    assert e.ci[0] == 0.0 and 0.0 < e.ci[1] <= 1.0
    assert not e.certifies(0.9999)


def test_the_same_rng_gives_the_same_estimate_and_the_dict_is_plain() -> None:
    severity = _half_space(3.5, np.array([0.0, 1.0, 1.0, 0.0]))
    a = estimate_failure(severity, SPEC, rng=np.random.default_rng(7), settings=FAST)
    b = estimate_failure(severity, SPEC, rng=7, settings=FAST)
    assert a.probability == b.probability and a.ci == b.ci
    d = a.to_dict()
    assert d["failure_ppm"] == pytest.approx(1e6 * a.probability)
    assert [s["mean"].keys() for s in d["shifts"]] == [set(SPEC.varied)] * len(d["shifts"])
    assert "ppm" in a.summary()


def test_ppm_text_and_the_settings_are_checked() -> None:
    assert ppm_text(8.7e-5) == "87 ppm"
    assert ppm_text(2.5e-3) == "2500 ppm (0.25 %)"
    for bad in ({"level_samples": 5}, {"defensive": 0.0}, {"elite_fraction": 1.5}, {"components": True}):
        with pytest.raises(ParameterError, match="rare."):
            RareEventSettings(**bad)  # type: ignore[arg-type]
    for looks in (0, 201):  # each look needs 20 parts of the 4,000
        with pytest.raises(ParameterError, match="rare.looks") as e:
            RareEventSettings(looks=looks)
        assert e.value.value == looks


# -- the robust plans certified by it ----------------------------------------------------------


def _estimate(upper: float) -> FailureEstimate:
    """An estimate whose interval ends at ``upper`` (failure probability)."""
    return FailureEstimate(
        0.5 * upper, (0.25 * upper, upper), 0.95, 4000, 900, 300.0, 7000, 4, True, False, ("dy",),
        np.zeros((2, 1)), np.full(2, 0.5),
    )  # fmt: skip


def _judged(form: str, cycle: float, upper: float | None) -> RobustPlan:
    """A form judged on 10,000 flawless held-out rows (certifying 99.96 % plainly), with a
    rare-event estimate ending at ``upper`` (None: none)."""
    return RobustPlan(
        form, True, None, None, 0.0, cycle, {}, 5000, 1.0, heldout_samples=10_000, heldout_success=1.0,
        heldout_ci=clopper_pearson(10_000, 10_000, HELDOUT_CONFIDENCE),
        rare=None if upper is None else _estimate(upper),
    )  # fmt: skip


def test_the_rare_estimate_is_needed_exactly_where_the_rows_cannot_certify() -> None:
    """At n rows the plain certification runs out where 3 ln(alpha/2) / ln(p) exceeds n: p above
    exp(3 ln(0.025) / n), 99.889 % at the default 10,000."""
    config = StudyConfig.default()
    edge = math.exp(HELDOUT_FACTOR * math.log((1 - HELDOUT_CONFIDENCE) / 2) / config.n)
    assert round(100 * edge, 3) == 99.889
    assert not needs_rare_estimate(config, 0.99) and not needs_rare_estimate(config, edge * (1 - 1e-6))
    assert needs_rare_estimate(config, edge * (1 + 1e-7)) and needs_rare_estimate(config, 0.9999)
    assert not needs_rare_estimate(config.replace(n=10**6), 0.9999) and not needs_rare_estimate(config, 0.0)
    # A sequential design grows from robust_samples, doubling, to the largest sample.
    assert rare_design_sizes(config, 4096, 0.999) == [1024, 2048, 4096]
    assert rare_design_sizes(config, 3000, 0.999) == [1024, 2048, 3000]
    assert rare_design_sizes(config, 1024, 0.999) == [1024]
    # ... from the size at which the request allows half a failure: 5,000 parts at 99.99 %.
    assert rare_design_sizes(config, 4096, 0.9999) == [4096]
    assert rare_design_sizes(config, 8192, 0.9998) == [4096, 8192]


@pytest.mark.parametrize("free_certifies", [True, False])
def test_a_floored_varying_design_not_certified_is_designed_again_without_its_floor(
    monkeypatch: pytest.MonkeyPatch, free_certifies: bool
) -> None:
    """The sequential design's order, with the designs and estimates replaced by stand-ins that
    log their calls: the varying form held to the segments' floor and not certified is designed
    again on the same parts without it; that design, certified, is the answer, before any larger
    sample; not certified, the doubling goes on (the larger sizes have no floor)."""
    import peginsert.study.robust as robust

    calls: list[tuple[int, float | None]] = []

    class Stand:
        achieved = True

        def __init__(self, size: int, floor: float | None) -> None:
            self.size, self.floor, self.parameters = size, floor, {"crossing_speed_mps": 1e-3}

        def certifies(self, p: float) -> bool:
            return self.size == 4096 or (self.floor is None and free_certifies)

    def design(form: str, config: object, rows: object, keys: object, target: float, size: int, *a: object) -> Stand:
        calls.append((size, a[-1]))  # type: ignore[arg-type]
        return Stand(size, a[-1])  # type: ignore[arg-type]

    monkeypatch.setattr(robust, "_design", design)
    monkeypatch.setattr(robust, "_judge_held", lambda plan, *a: (plan, None))
    monkeypatch.setattr(robust, "_estimate_rare", lambda plan, *a: plan)
    config = StudyConfig.default()
    n = 4096
    design_rows = (np.zeros((n, 15)), np.zeros(n, dtype=np.uint64), np.ones(n, dtype=bool))
    got = robust._design_until_certified(
        "varying",
        config,
        0.999,
        design_rows,
        ({}, np.zeros(0, dtype=np.uint64), np.zeros((0, 0))),
        None,
        {1024: 2e-3},
        config.rare,
    )
    if free_certifies:
        assert calls == [(1024, 2e-3), (1024, None)] and got.size == 1024 and got.floor is None
    else:
        assert calls == [(1024, 2e-3), (1024, None), (2048, None), (4096, None)] and got.size == 4096
    # Without a floor at a size there is no second design there.
    calls.clear()
    robust._design_until_certified(
        "varying", config, 0.999, design_rows, ({}, np.zeros(0, dtype=np.uint64)), None, {}, config.rare
    )
    assert calls == ([(1024, None)] if free_certifies else [(1024, None), (2048, None), (4096, None)])


@settings(max_examples=60)
@given(
    uppers=st.lists(st.floats(1e-6, 1e-3), min_size=len(ROBUST_FORMS), max_size=len(ROBUST_FORMS)),
    cycles=st.lists(st.floats(0.3, 30.0), min_size=len(ROBUST_FORMS), max_size=len(ROBUST_FORMS)),
    p=st.sampled_from([0.999, 0.9999, 0.99999]),
)
def test_the_recommendation_never_names_a_form_its_estimate_does_not_certify(
    uppers: list[float], cycles: list[float], p: float
) -> None:
    """With a rare-event estimate, it decides: the held-out rows (all flawless here) do not
    certify a form whose failure interval reaches past 1 - p."""
    forms = {f: _judged(f, c, u) for f, c, u in zip(ROBUST_FORMS, cycles, uppers)}
    r = RobustForms(p, 1.0, 1.0, forms)
    ok = [f for f in forms.values() if f.rare is not None and f.rare.ci[1] <= 1 - p]
    best = r.recommended
    assert (best is None) == (not ok)
    if best is not None:
        assert best.rare is not None and best.rare.ci[1] <= 1 - p
        assert best.cycle_time_s == min(f.cycle_time_s for f in ok)
    for f in r.to_dict()["forms"]:
        assert f["certified_by"] == "rare-event estimate"
        assert f["certified"] == (f["rare_event"]["failure_ci"][1] <= 1 - p)
        assert f["rare_event"]["failure_ci_ppm"][1] == pytest.approx(1e6 * f["rare_event"]["failure_ci"][1])


def test_the_summary_gives_the_rates_in_ppm_and_says_when_none_is_certified() -> None:
    forms = {"varying": _judged("varying", 0.49, 2e-4), "segments": _judged("segments", 0.73, 5e-5)}
    d = RobustForms(0.9999, 1.0, 1.0, forms).to_dict()
    text = "\n".join(_robust_lines({"robust_plan": d, "robust": {f["form"]: f for f in d["forms"]}}))
    assert d["recommended"] == "segments"
    assert "certified by its failure rate's rare-event estimate" in text
    assert "not certified: failing up to 200 ppm" in text and "95 % interval 50 ppm - 200 ppm" in text
    d = RobustForms(0.99999, 1.0, 1.0, forms).to_dict()
    text = "\n".join(_robust_lines({"robust_plan": d, "robust": {f["form"]: f for f in d["forms"]}}))
    assert d["recommended"] is None
    assert "none is certified to insert 99.999 % (failing at most 10 ppm" in text and "fails up to 50 ppm" in text


@pytest.mark.slow
def test_a_study_beyond_its_rows_certifies_by_the_estimate_reproducibly() -> None:
    """End to end on a small study (2,000 rows cannot certify 99.9 %): the form carries its
    rare-event estimate, is certified exactly when that estimate's upper end is at most 0.1 %,
    is judged on ``robust_heldout`` rows, and the same study gives the same estimate."""
    from peginsert.study import find_robust_plans

    config = StudyConfig.default().replace(n=2000, robust_probability=0.999, robust_samples=256, robust_heldout=256)
    small = RareEventSettings(level_samples=200, final_samples=400, design_parts=256)
    assert needs_rare_estimate(config)
    runs = [find_robust_plans(config, forms=["segments"], rare_settings=small) for _ in range(2)]
    f = runs[0].forms["segments"]
    assert f.achieved and f.rare is not None and f.heldout_samples == 256 and f.design_samples == 256
    assert f.certifies(0.999) == (f.rare.ci[1] <= 0.001) and f.certified_by == "rare-event estimate"
    # Its first level is the held-out rows' judgement: 256 parts reused, not simulated again.
    # ... and it decides 99.9 % in two looks, at half its 400 parts or at all of them.
    assert f.rare.reused == 256 and f.rare.n in (200, 400) and f.rare.confidence == pytest.approx(0.975)
    assert f.rare.simulations == (f.rare.levels - 1) * 200 + f.rare.n
    again = runs[1].forms["segments"].rare
    assert again is not None and (again.probability, again.ci) == (f.rare.probability, f.rare.ci)
    d = runs[0].to_dict()["forms"][0]
    assert d["rare_event"]["n"] == f.rare.n and d["certified"] == f.certifies(0.999)


def test_verify_gives_an_exported_plan_the_studys_failure_rate(tmp_path: Path) -> None:
    """``peginsert verify --study`` of a plan a study exported at a request its rows cannot show:
    the same rare-event estimate as the study's (the same stream: its seed, the form, the design
    size), recorded in the plan file, and that estimate decides the verdict; a request the rows
    can show gets no estimate. The estimator's settings are the study's (``config.rare``, a
    study file's ``[rare]`` table), for the study and for verify alike."""
    from types import SimpleNamespace

    from peginsert.export.forms import chosen_of_study
    from peginsert.plan_file import PlanFile
    from peginsert.study import find_robust_plans
    from peginsert.verify import load_plan, verify_plan

    small = RareEventSettings(level_samples=200, final_samples=400, design_parts=256)
    config = StudyConfig.default().replace(
        n=2000, robust_probability=0.999, robust_samples=256, robust_heldout=256, rare=small
    )
    r = find_robust_plans(config, forms=["segments"])  # the study's own settings, config.rare
    f = r.forms["segments"]
    assert f.achieved and f.rare is not None
    report = SimpleNamespace(robust=r, config=config, result=SimpleNamespace(config_hash="0" * 64))
    path = tmp_path / "segments.json"
    chosen_of_study(report, "segments").plan_file.write(path)
    stored = PlanFile.read(path).population
    assert stored is not None and stored["certified_by"] == "rare-event estimate"
    assert stored["rare_event"]["failure_probability"] == f.rare.probability
    from peginsert.export.header import header_lines

    (line,) = [x for x in header_lines(PlanFile.read(path)) if x.startswith("Its failure rate")]
    assert f.rare.summary() in line and ("NOT certified" in line) != f.certifies(0.999)
    # verify takes the study's settings too: with the defaults it would draw another estimate.
    v = verify_plan(load_plan(path, study=config), study=config, progress=False)
    assert v.population is not None
    got = v.population["rare_event"]
    assert got is not None and (got["failure_probability"], got["failure_ci"]) == (f.rare.probability, list(f.rare.ci))
    assert v.population["success_probability"] == f.heldout_success
    assert v.safe == (v.nominal["safe"] and f.certifies(0.999))
    text = "\n".join(v.lines())
    assert "failure rate  " in text and "the estimate's upper end decides" in text
    if not v.safe and v.nominal["safe"]:
        assert "NOT CERTIFIED on the population" in v.failure
    plain = config.replace(robust_probability=0.9)
    v = verify_plan(load_plan(path, study=plain), study=plain, progress=False)
    assert v.population is not None and v.population["rare_event"] is None


def test_a_study_files_rare_table_sets_the_estimators_settings(tmp_path: Path) -> None:
    """``[rare]`` in a study TOML: its keys are :class:`RareEventSettings`' fields, the others
    keep their defaults; an unknown key or a value out of range names ``rare.KEY`` and the file."""
    from importlib import resources

    text = resources.files("peginsert").joinpath("data/default_study.toml").read_text(encoding="utf-8")
    path = tmp_path / "study.toml"
    path.write_text(text + "\n[rare]\nfinal_samples = 600\nlevel_samples = 300\n", encoding="utf-8")
    rare = StudyConfig.from_toml(path).rare
    assert (rare.final_samples, rare.level_samples, rare.max_levels) == (600, 300, RareEventSettings().max_levels)
    assert StudyConfig.default().rare == RareEventSettings()
    for table, field in (("samples = 600", "rare.samples"), ("final_samples = 1", "rare.final_samples")):
        path.write_text(text + f"\n[rare]\n{table}\n", encoding="utf-8")
        with pytest.raises(ConfigError) as e:
            StudyConfig.from_toml(path)
        assert e.value.field == field and e.value.source == str(path)
