"""The robust plans (peginsert.study.robust): per form, the fastest plan inserting a requested
fraction of the population, designed on one sample and judged on the study's own rows; the
monotone-cached search they use; the report and JSON of every form side by side."""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
import pytest
from quill_limits import assert_within_quill_limits

from peginsert.planner import SETTINGS, Plan
from peginsert.planner.search import fastest_meeting
from peginsert.planner.verify import verify_rows
from peginsert.study import ROBUST_FORMS, PlanEvaluator, StudyConfig, ToleranceSpec, find_robust_plans
from peginsert.study.certify import design_target
from peginsert.study.evaluator import STUDY_STATUSES
from peginsert.study.plan_evaluator import scenario_rows_of
from peginsert.study.report import study_report
from peginsert.study.robust import FORM_NAMES, RobustForms
from peginsert.study.sampling import case_keys, sample_inputs

DEFAULT = StudyConfig.default()


# -- the search ----------------------------------------------------------------------------------


def test_fastest_meeting_finds_the_quantile_and_simulates_only_the_parts_in_doubt() -> None:
    """Part i succeeds exactly when x <= threshold[i]: the search returns the largest grid value
    whose fraction meets the target; after its first steps it asks about ever fewer parts."""
    rng = np.random.default_rng(1)
    threshold = np.exp(rng.uniform(np.log(1e-3), np.log(1.0), 1000))
    asked: list[int] = []

    def evaluate(x: float, idx: np.ndarray | None) -> np.ndarray:
        sel = slice(None) if idx is None else idx
        asked.append(len(threshold[sel]))
        return x <= threshold[sel]

    for target in (0.5, 0.9, 0.99):
        asked.clear()
        found = fastest_meeting(evaluate, len(threshold), 1e-4, 1.0, target)
        assert found is not None
        x, fraction = found
        assert fraction == np.mean(x <= threshold) >= target
        # One more bisection step up would not have met it.
        step = (1.0 / 1e-4) ** (1.0 / 2**SETTINGS.search_steps)
        assert np.mean(x * step <= threshold) < target
        # The cache: the first question is about every part, later ones about far fewer.
        assert asked[0] == 1000 and sum(asked[1:-1]) < 1000 * (len(asked) - 2) / 2
    # Nothing meets the target: None.
    assert fastest_meeting(lambda x, idx: np.zeros(10 if idx is None else len(idx), bool), 10, 1e-3, 1.0, 0.5) is None
    # Everything does: the top of the range, asked once about every part, and that answer (all of
    # them, no assumption) is its verification.
    calls: list[tuple[float, np.ndarray | None]] = []

    def every(x: float, idx: np.ndarray | None) -> np.ndarray:
        calls.append((x, idx))
        return np.ones(5 if idx is None else len(idx), bool)

    assert fastest_meeting(every, 5, 1e-3, 1.0, 0.9) == (1.0, 1.0)
    assert calls == [(1.0, None)]


def test_the_design_demands_more_than_the_request() -> None:
    assert design_target(0.99, 1024) == pytest.approx(0.99 + 1.64 * math.sqrt(0.99 * 0.01 / 1024))
    assert design_target(0.5, 10) < 1.0 and design_target(0.999, 100) == 1.0


# -- the forms on the default study and two variants ---------------------------------------------


@pytest.fixture(scope="module")
def default_forms() -> RobustForms:
    """Every form on the default study (the README's table): the tests that read it share one
    xdist group, so it is computed once. What each form's design was given is kept in
    :data:`DESIGNED`, to check it against the rows the result reports."""
    import peginsert.study.robust as robust

    design = robust._design

    def recording(form: str, config: StudyConfig, rows: np.ndarray, keys: np.ndarray, *args: object) -> object:
        DESIGNED[form] = (rows.copy(), keys.copy())
        return design(form, config, rows, keys, *args)  # type: ignore[arg-type]

    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(robust, "_design", recording)
        return find_robust_plans(DEFAULT)


#: Per form, the design parts (scenario rows, case keys) ``default_forms``' designs were given.
DESIGNED: dict[str, tuple[np.ndarray, np.ndarray]] = {}


def _variant(**tolerances: dict[str, object]) -> StudyConfig:
    """The default study with changed tolerances, designed and judged on 1,024 parts each."""
    spec = ToleranceSpec.from_mapping({**DEFAULT.tolerances.to_mapping(), **tolerances})
    return DEFAULT.replace(tolerances=spec, robust_samples=1024, robust_heldout=1024)


@pytest.mark.slow
@pytest.mark.parametrize(
    "config",
    [
        _variant(hole_width={"distribution": "uniform", "bounds": [0.02007, 0.02009]}),
        _variant(friction={"distribution": "uniform", "bounds": [0.12, 0.18]}),
    ],
    ids=["clearance 40 um", "friction 0.12-0.18"],
)
def test_the_touch_triggered_plan_holds_on_held_out_parts_of_variants(config: StudyConfig) -> None:
    r = find_robust_plans(config, forms=["touch_varying"])
    f = r.forms["touch_varying"]
    assert f.achieved and f.design_success >= r.design_target
    assert f.heldout_success >= config.robust_probability, f


@pytest.mark.slow  # with its group: the fixture takes a minute or more
def test_every_form_holds_on_the_default_study_and_the_unguarded_varying_one_is_fastest(
    default_forms: RobustForms,
) -> None:
    r = default_forms
    p = DEFAULT.robust_probability
    assert list(r.forms) == list(ROBUST_FORMS)
    for f in r.forms.values():
        assert f.achieved, f
        assert f.design_samples == DEFAULT.robust_samples and f.heldout_samples == min(
            DEFAULT.n, DEFAULT.robust_heldout
        )
        assert f.heldout_success >= p and f.heldout_ci[0] <= f.heldout_success <= f.heldout_ci[1]
        assert f.peak_force_p99_n <= DEFAULT.scenario.force_limit
    # The unguarded varying speed (issue 25): faster than the touch-triggered plan under V+, which
    # waits for its signal's major cycle and stops; within the paper's 1.2 s.
    best = r.recommended
    assert best is not None and best.form == "varying" and best.cycle_time_s <= 1.2
    # The touch-triggered target under the Adept One's V+ timing (a signal seen at the next 16 ms
    # major cycle, REACTI stopping the robot): at most 0.7 s at 99 % held out.
    assert DEFAULT.scenario.controller.kind == "vplus" and DEFAULT.scenario.controller.cycle == 0.016
    times = {f.form: f.cycle_time_s for f in r.forms.values()}
    assert times["touch_varying"] <= 0.7
    assert times["touch_varying"] < times["touch_segments"] < times["constant"]
    assert times["varying"] <= times["segments"] < times["constant"]
    assert r.speedup == pytest.approx(times["constant"] / times["varying"])


def test_the_unguarded_varying_form_on_the_default_study(default_forms: RobustForms) -> None:
    """Issue 25's target at 99 %: at most the paper's 1.2 s, certified, with the bore at full
    speed (the crossing ends at the bore entry); never slower than the segments, whose crossing
    speed is its floor; both within the quill's limits."""
    s = DEFAULT.scenario
    v, seg = default_forms.forms["varying"], default_forms.forms["segments"]
    assert v.cycle_time_s <= 1.2 and v.certifies(DEFAULT.robust_probability)
    assert v.parameters["bore_speed_mps"] == seg.parameters["bore_speed_mps"] == s.robot.quill_full_speed
    assert v.cycle_time_s <= seg.cycle_time_s
    assert v.parameters["slowest_crossing_speed_mps"] >= seg.parameters["crossing_speed_mps"] - 1e-12
    for f in (v, seg):
        assert_within_quill_limits(f.command, s.robot.quill_full_speed, s.robot.quill_acceleration, s.insertion_depth)


def test_design_and_held_out_rows_do_not_overlap_and_the_judgement_is_reproducible(default_forms: RobustForms) -> None:
    r = default_forms
    (d0, d1), (h0, h1) = r.design_rows, r.heldout_rows
    assert (d0, d1) == (DEFAULT.n, DEFAULT.n + DEFAULT.robust_samples) and (h0, h1) == (
        0,
        min(DEFAULT.n, DEFAULT.robust_heldout),
    )
    assert set(range(d0, d1)).isdisjoint(range(h0, h1))
    # What the designs were given are those rows: the captured ones of d0..d1 with their keys,
    # none of them a held-out row.
    design_keys, held_keys = case_keys(DEFAULT.seed, d0, d1), case_keys(DEFAULT.seed, h0, h1)
    sampled = scenario_rows_of(
        DEFAULT.scenario,
        sample_inputs(DEFAULT.tolerances, sampler=DEFAULT.sampler, seed=DEFAULT.seed, n=d1, start=d0, stop=d1),
    )
    assert set(DESIGNED) == set(ROBUST_FORMS)
    position = {int(k): i for i, k in enumerate(design_keys)}
    for form, (rows, keys) in DESIGNED.items():
        index = np.array([position.get(int(k), -1) for k in keys])
        assert (index >= 0).all() and np.array_equal(rows, sampled[index]), form
        assert len(keys) > 0.95 * (d1 - d0) and not np.isin(keys, held_keys).any(), form
    # The held-out verdict is the study evaluator's on those rows with their study keys.
    f = r.forms["touch_varying"]
    assert f.command is not None
    s = DEFAULT.scenario.replace(sensor=DEFAULT.sensor)
    ev = PlanEvaluator.of_command(s, f.command, f.window_start, f.cycle_time_s)
    inputs = sample_inputs(DEFAULT.tolerances, sampler="sobol", seed=DEFAULT.seed, n=DEFAULT.n, start=h0, stop=h1)
    out = ev.evaluate(inputs, case_keys(DEFAULT.seed, h0, h1))
    assert np.mean(out["status"] == STUDY_STATUSES.index("inserted")) == f.heldout_success
    # Inserted parts finish by the plan's cycle time, which is the latest (a touch at the end of
    # its armed window); they do not all take it.
    done = out["cycle_time_s"][np.isfinite(out["cycle_time_s"])]
    assert done.max() <= f.cycle_time_s + 1e-12 and np.median(done) == f.cycle_time_p50_s < f.cycle_time_s


def test_the_constant_speed_is_judged_where_it_peaks(default_forms: RobustForms) -> None:
    """The robust constant speed is judged until 0.5 mm past the deepest crossing end: on held-out
    parts its verdicts are those of the whole motion."""
    f = default_forms.forms["constant"]
    assert f.command is not None and "0.5 mm of the bore" in f.judged
    s = DEFAULT.scenario
    inputs = sample_inputs(DEFAULT.tolerances, sampler="sobol", seed=DEFAULT.seed, n=DEFAULT.n, start=0, stop=64)
    rows = scenario_rows_of(s, inputs)
    keys = case_keys(DEFAULT.seed, 0, 64)
    z = f.parameters["crossing_end_m"] + SETTINGS.constant_depth_into_bore
    short = verify_rows(s, rows, keys, f.command, f.window_start, f.cycle_time_s, stop_time=f.command.time_to_reach(z))  # type: ignore[union-attr]
    whole = verify_rows(s, rows, keys, f.command, f.window_start, f.cycle_time_s)
    assert np.array_equal(short.inserted, whole.inserted)
    np.testing.assert_allclose(short.peak_force_n, whole.peak_force_n, rtol=0, atol=1e-9)


def test_the_report_and_json_put_every_form_side_by_side(
    default_forms: RobustForms, planned: Callable[..., Plan]
) -> None:
    from peginsert.study.report import study_dict

    d = default_forms.to_dict()
    assert d["recommended"] == "varying" and d["probability"] == DEFAULT.robust_probability
    forms = {f["form"]: f for f in d["forms"]}
    for f in forms.values():
        for key in (
            "cycle_time_s",
            "success_probability",
            "success_ci",
            "peak_force_p99_n",
            "design_samples",
            "heldout_samples",
        ):
            assert f[key] is not None, key
    # Through the study summary: the JSON keys the issue names, and the printed table.
    from peginsert.study import run_study

    result = run_study(
        DEFAULT.tolerances,
        PlanEvaluator.from_plan(planned(DEFAULT.scenario, baseline=False)),
        n=16,
        progress=False,
    )
    summary = study_dict(result, plan_cycle_time_s=0.28, force_limit_n=100.0, worst=None, robust=default_forms)
    assert set(summary["robust"]) == set(ROBUST_FORMS)
    text = study_report(summary)
    for form in ROBUST_FORMS:
        line = next(x for x in text.splitlines() if x.strip().startswith(FORM_NAMES[form]))
        f = forms[form]
        assert f"{f['cycle_time_s']:.3f}" in line and f"{100 * f['success_probability']:.2f} %" in line
    assert "<- recommended" in next(x for x in text.splitlines() if x.strip().startswith(FORM_NAMES["varying"]))
    assert f"{default_forms.speedup:.1f}x on real parts" in text


def test_without_a_sensor_the_touch_triggered_forms_say_why() -> None:
    # At 90 %: 128 held-out rows can certify it (at 99 % they cannot, and the rare-event
    # estimate would run for the segments form: 30 s for nothing this test reads).
    small = DEFAULT.replace(n=256, robust_samples=128, robust_heldout=128, sensor=None, robust_probability=0.9)
    r = find_robust_plans(small, forms=["touch_varying", "segments"])
    assert not r.forms["touch_varying"].achieved and "no wrist sensor" in (r.forms["touch_varying"].reason or "")
    assert r.forms["segments"].achieved and r.forms["segments"].certified_by == "held-out rows"


def test_the_study_figure_draws_every_form(
    default_forms: RobustForms, monkeypatch: pytest.MonkeyPatch, planned: Callable[..., Plan]
) -> None:
    """The last row of the study figure: each form's force histories on the same held-out parts,
    and its held-out success (with the interval) against its cycle time."""
    pytest.importorskip("matplotlib")
    import peginsert.study.plots as study_plots
    from peginsert.study import run_study
    from peginsert.study.report import study_dict

    drawn: list[object] = []
    monkeypatch.setattr(study_plots, "_save", lambda fig, path: drawn.append(fig))
    result = run_study(
        DEFAULT.tolerances,
        PlanEvaluator.from_plan(planned(DEFAULT.scenario, baseline=False)),
        n=16,
        progress=False,
    )
    summary = study_dict(result, plan_cycle_time_s=0.28, force_limit_n=100.0, worst=None, robust=default_forms)
    written = study_plots.plot_study(result, summary, "unused.png", robust=default_forms, config=DEFAULT)
    # The distributions, then the robust plans' own figure beside them (no contributors here).
    assert list(written) == ["unused.png", "unused-robust.png"] and list(written.values()) == drawn
    fig = drawn[-1]
    *histories, tradeoff = fig.axes  # type: ignore[attr-defined]
    assert tradeoff.get_title() == "success against cycle time"
    assert "force histories on 4 held-out parts" in fig._suptitle.get_text()  # type: ignore[attr-defined]
    # A panel per form, on a linear time axis: its own parts' histories, under the limit.
    assert [ax.get_title() for ax in histories] == [FORM_NAMES[f] for f in ROBUST_FORMS]
    for ax, form in zip(histories, ROBUST_FORMS, strict=True):
        lines = [ln for ln in ax.get_lines() if ln.get_color() == study_plots._FORM_COLOURS[form]]
        assert len(lines) == study_plots.HISTORY_PARTS, form
        assert max(float(np.max(ln.get_ydata())) for ln in lines) <= DEFAULT.scenario.force_limit
        assert ax.get_xscale() == "linear" and ax.get_xlabel() == "time from first contact (ms)"
    # The legend of the trade-off sits below its axes: no interval is hidden behind it.
    fig.canvas.draw()  # type: ignore[attr-defined]
    box, legend = tradeoff.get_window_extent(), tradeoff.get_legend().get_window_extent()
    assert legend.y1 <= box.y0
    points = {c.get_label(): c for c in tradeoff.containers}
    for form in ROBUST_FORMS:
        f = default_forms.forms[form]
        (x,), (y,) = points[FORM_NAMES[form]].lines[0].get_data()
        assert (x, y) == (f.cycle_time_s, 100 * f.heldout_success)
