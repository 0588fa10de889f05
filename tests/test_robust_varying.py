"""The robust unguarded varying-speed form (issue 25): for a cell without a sensor, a speed that
varies with the commanded depth over the population's contact window, designed on the design
sample and judged on the held-out rows; never slower than the constant-speed segments, within the
quill's speed and acceleration everywhere, and meeting its design target on the parts it claims."""

from __future__ import annotations

import numpy as np
import pytest
from quill_limits import assert_within_quill_limits

from peginsert.planner import SETTINGS, GuardWindow, design_varying_plan, segments_profile
from peginsert.planner.verify import verify_rows
from peginsert.study import StudyConfig, ToleranceSpec, find_robust_plans
from peginsert.study.plan_evaluator import scenario_rows_of
from peginsert.study.robust import RobustForms
from peginsert.study.sampling import case_keys, sample_inputs

DEFAULT = StudyConfig.default()


def _variant(**tolerances: dict[str, object]) -> StudyConfig:
    """The default study with changed tolerances, designed and judged on 1,024 parts each."""
    spec = ToleranceSpec.from_mapping({**DEFAULT.tolerances.to_mapping(), **tolerances})
    return DEFAULT.replace(tolerances=spec, robust_samples=1024, robust_heldout=1024)


# The default study's own are checked on its every form (tests/test_study_robust.py).
CONFIGS = {
    "clearance 40 um": _variant(hole_width={"distribution": "uniform", "bounds": [0.02007, 0.02009]}),
    # The contact's stiffness known only to within 2x either way (the default: 25 %).
    "contact stiffness within 2x": _variant(contact_stiffness={"distribution": "loguniform", "bounds": [5e6, 2e7]}),
}


@pytest.fixture(scope="module", params=list(CONFIGS))
def unguarded(request: pytest.FixtureRequest) -> tuple[StudyConfig, RobustForms]:
    config = CONFIGS[request.param]
    return config, find_robust_plans(config, forms=["varying", "segments"])


@pytest.mark.slow  # with its group: the fixture takes a minute or more
def test_the_varying_form_holds_on_held_out_parts(unguarded: tuple[StudyConfig, RobustForms]) -> None:
    config, r = unguarded
    f = r.forms["varying"]
    assert f.achieved, f.reason
    assert f.design_success >= r.design_target
    assert f.heldout_success >= config.robust_probability, f
    assert f.peak_force_p99_n <= config.scenario.force_limit
    (d0, d1), (h0, h1) = r.design_rows, r.heldout_rows
    assert set(range(d0, d1)).isdisjoint(range(h0, h1)) and f.heldout_samples == h1 - h0


def test_the_varying_form_is_never_slower_than_the_segments(unguarded: tuple[StudyConfig, RobustForms]) -> None:
    _, r = unguarded
    v, seg = r.forms["varying"], r.forms["segments"]
    assert v.achieved and seg.achieved
    assert v.cycle_time_s <= seg.cycle_time_s + 1e-9
    # Its floor is the segments' crossing speed, and its crossing is nowhere slower than it.
    assert v.parameters["floor_speed_mps"] == seg.parameters["crossing_speed_mps"]
    assert v.parameters["slowest_crossing_speed_mps"] >= seg.parameters["crossing_speed_mps"] - 1e-12


def test_the_profile_respects_the_quill_limits(unguarded: tuple[StudyConfig, RobustForms]) -> None:
    config, r = unguarded
    robot = config.scenario.robot
    for form in ("varying", "segments"):
        assert_within_quill_limits(
            r.forms[form].command, robot.quill_full_speed, robot.quill_acceleration, config.scenario.insertion_depth
        )


def _design_parts(n: int) -> tuple[StudyConfig, np.ndarray, np.ndarray]:
    s = DEFAULT.scenario
    inputs = sample_inputs(
        DEFAULT.tolerances, sampler="sobol", seed=DEFAULT.seed, n=DEFAULT.n + n, start=DEFAULT.n, stop=DEFAULT.n + n
    )
    return DEFAULT, scenario_rows_of(s, inputs), case_keys(DEFAULT.seed, DEFAULT.n, DEFAULT.n + n)


def test_the_design_meets_its_target_on_the_parts_it_claims() -> None:
    """Re-verified whole, without the search's abort or its monotone screening, the design inserts
    the fraction it reports of its own parts, at least the target; the margin it was shaped by is
    at most the limit and positive where no part is on its chamfer."""
    config, rows, keys = _design_parts(256)
    s = config.scenario
    d = design_varying_plan(s, rows, keys, 0.95)
    assert d.command is not None and d.program is not None
    again = verify_rows(s, rows, keys, d.command, d.window_start, d.cycle_time_s)
    assert float(np.mean(again.inserted)) == d.success >= 0.95
    assert np.all(again.peak_force_n[again.inserted] <= s.force_limit)
    m = d.margin
    assert m.depth[0] == d.window.standoff_depth and m.depth[-1] == d.window.bore_entry_depth
    assert np.all((0 <= m.margin_n) & (m.margin_n <= s.force_limit)) and m.margin_n[0] == s.force_limit
    # The program is what was verified: its moves' speeds are the design's, its crossing ends at
    # the bore entry.
    assert tuple(mv.speed for mv in d.program.moves[1:-1]) == d.crossing_speeds
    assert d.program.moves[-2].to == pytest.approx(d.window.bore_entry_depth + s.start_height, abs=1e-6)


def test_the_bore_speeds_up_only_below_the_bore_entry() -> None:
    """Why the unguarded bore had to be slow: begun at the deepest crossing end, the bore's
    acceleration drives the parts that end deepest into their chamfer's edge, because the command
    leads the peg by the quill's compression. Begun at the bore entry (that end plus the
    compression at the limit) it does not."""
    config, rows, keys = _design_parts(512)
    s = config.scenario
    w = GuardWindow.of_rows(s, rows)
    assert w.bore_entry_depth == pytest.approx(w.crossing_end_depth + s.force_limit / s.robot.quill_stiffness)
    v_cross, v_full = 1.5e-3, s.robot.quill_full_speed

    def inserted(crossing_end: float) -> np.ndarray:
        margin = crossing_end - s.crossing_end
        command, start, end = segments_profile(s, v_cross, v_full, margin, standoff_depth=w.standoff_depth)
        return verify_rows(s, rows, keys, command, start, end).inserted

    early = inserted(w.crossing_end_depth - SETTINGS.touch_margin)
    late = inserted(w.bore_entry_depth)
    # Every part the early bore inserts the late one does too, and more.
    assert np.all(late[early]) and late.sum() > early.sum()
