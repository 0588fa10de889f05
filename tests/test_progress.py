"""The up-front estimate and progress of long plans (peginsert.progress)."""

from __future__ import annotations

import io

import pytest

from peginsert import progress
from peginsert.planner import plan_insertion
from peginsert.response import simulate_response_batch
from peginsert.scenario import Scenario


class _Terminal(io.StringIO):
    def isatty(self) -> bool:
        return True


class _Counter:
    def __init__(self) -> None:
        self.n = 0.0

    def update(self, k: float) -> None:
        self.n += k


def test_record_counts_the_case_steps_of_each_batch_call() -> None:
    s = Scenario.default()
    counter = _Counter()
    token = progress._METER.set(counter)
    try:
        simulate_response_batch(s.robot, [s.q0] * 3, [[1.0, 0.0, 0.0]] * 3, duration=0.02, dt=1e-4)
    finally:
        progress._METER.reset(token)
    assert counter.n == pytest.approx(3 * 0.02 / 1e-4)


def test_the_default_plan_does_about_the_estimated_work() -> None:
    """The estimate's work (PLAN_CASE_SECONDS / dt) is the default plan's to within 2x, at two steps."""
    for dt in (1e-4, 5e-5):
        s = Scenario.default().replace(dt=dt)
        counter = _Counter()
        token = progress._METER.set(counter)
        try:
            plan_insertion(s)
        finally:
            progress._METER.reset(token)
        estimate, seconds = progress.estimate_plan_seconds(s)
        assert estimate == pytest.approx(progress.PLAN_CASE_SECONDS / dt)
        assert 0.5 < counter.n / estimate < 2.0, (dt, counter.n, estimate)
        assert seconds > 0


def test_a_long_plan_says_so_up_front_and_shows_its_progress() -> None:
    s = Scenario.default().replace(dt=1e-7)
    out = _Terminal()
    with progress.plan_progress(s, stream=out, announce_after_s=0.0):
        progress.record(10, 0.1, 1e-7)
    text = out.getvalue()
    first = text.splitlines()[0]
    assert "dt = 1e-07 s" in first and "6e+09 simulated steps" in first and "expect about" in first
    assert "plan:" in text and "10.0M/6.00G" in text  # tqdm's bar: 1e7 of 6e9 case-steps done


def test_a_short_plan_is_quiet_and_a_disabled_one_does_nothing() -> None:
    out = _Terminal()
    with progress.plan_progress(Scenario.default(), stream=out, announce_after_s=1e9):
        pass
    assert "expect about" not in out.getvalue()
    out = _Terminal()
    with progress.plan_progress(Scenario.default(), stream=out, enabled=False, announce_after_s=0.0):
        progress.record(10, 0.1, 1e-4)
    assert out.getvalue() == ""
    assert progress._METER.get() is None
