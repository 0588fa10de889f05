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


@pytest.mark.slow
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


def test_a_ticking_bar_is_redrawn_while_the_work_between_its_updates_runs() -> None:
    """One chunk of a study can take many seconds: its bar's elapsed time still moves (issue 27:
    `peginsert study` was silent for 7 s in its one chunk). A disabled bar is left alone."""
    import time

    from tqdm import tqdm

    out = _Terminal()
    with tqdm(total=10, file=out, mininterval=0.0, ncols=80) as bar, progress.ticking(bar):
        drawn = out.getvalue().count("\r")
        time.sleep(6 * progress._PHASE_REFRESH_S)
        redrawn = out.getvalue().count("\r") - drawn
    assert redrawn >= 3, out.getvalue()
    quiet = _Terminal()
    with tqdm(total=10, file=quiet, disable=True) as bar, progress.ticking(bar):
        time.sleep(2 * progress._PHASE_REFRESH_S)
    assert quiet.getvalue() == ""


def test_every_phase_of_a_study_shows_its_progress(monkeypatch: pytest.MonkeyPatch) -> None:
    """Each phase of `peginsert study` that has no bar of its own (the plan and the Monte Carlo
    study have theirs) runs inside a phase line, so that stderr is never silent for long."""
    from peginsert.study import StudyConfig, run, workflow

    lines: list[str] = []
    real = workflow.phase_progress

    def recording(name: str, **kw: object):  # type: ignore[no-untyped-def]
        lines.append(name)
        return real(name, **kw)  # type: ignore[arg-type]

    monkeypatch.setattr(workflow, "phase_progress", recording)
    config = StudyConfig.default().replace(n=64, robust_probability=0.0)
    report = run(config, progress=True, what_if="dx.sigma*=0.5")
    phases = set(report.timings_s) - {"total", "plan", "study"}
    assert phases == {"worst_case", "contributors", "what_if"}, phases
    shown = {"worst_case": "study: the worst case", "contributors": "study: what to tighten"}
    for phase, line in shown.items():
        assert line in lines, (phase, lines)
    # The what-if's own study has the study's bar (its robust plans, here none, a phase line).


@pytest.mark.slow
@pytest.mark.skipif(not hasattr(__import__("os"), "fork"), reason="needs a pseudo-terminal (POSIX)")
def test_peginsert_study_is_never_silent_for_long_on_a_terminal() -> None:
    """`peginsert study` under a pseudo-terminal: after its first line, stderr is never silent for
    5 s (issue 27; its one chunk of 10,000 rows was 7 s of silence, the contributors 3-4 s). The
    start-up (imports, the plan's probe) is not counted: it is the same with or without a bar."""
    import fcntl
    import os
    import pty
    import select
    import struct
    import sys
    import termios
    import time

    pid, fd = pty.fork()
    if pid == 0:  # the child: a terminal 100 columns wide (tqdm draws nothing at width 0)
        fcntl.ioctl(0, termios.TIOCSWINSZ, struct.pack("HHHH", 24, 100, 0, 0))
        args = ["study", "--n", "10000", "--robust", "0", "--no-worst-case"]
        os.execv(sys.executable, [sys.executable, "-m", "peginsert.cli", *args])
    reads: list[float] = []
    text = b""
    while True:
        ready, _, _ = select.select([fd], [], [], 60.0)
        if not ready:
            break
        try:
            data = os.read(fd, 4096)
        except OSError:  # the child closed its end
            break
        if not data:
            break
        reads.append(time.monotonic())
        text += data
    _, status = os.waitpid(pid, 0)
    assert os.waitstatus_to_exitcode(status) == 0, text[-2000:]
    assert b"inserted safely" in text and b"study" in text
    gaps = [b - a for a, b in zip(reads, reads[1:])]
    assert len(reads) > 10 and max(gaps) < 5.0, (max(gaps), len(reads))
