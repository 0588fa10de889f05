"""Progress of long plans: an estimate from the step count, said up front, and a bar on stderr.

A plan is some tens of batched simulations whose total work, in case-steps (cases times steps),
scales with ``1 / dt``: the default plan simulates about :data:`PLAN_CASE_SECONDS` seconds of
motion over all its cases. :func:`plan_progress` estimates the plan's time from that and a short
timed probe of the arm's step on this machine, says so on stderr when the estimate exceeds
``announce_after_s``, and shows a tqdm bar of the case-steps done (stderr a terminal only). The
batch wrappers (:func:`peginsert.insertion.simulate_insertion_batch`,
:func:`peginsert.response.simulate_response_batch`) report each call's case-steps with
:func:`record`; outside :func:`plan_progress` that costs one context-variable lookup.
"""

from __future__ import annotations

import contextlib
import contextvars
import sys
import threading
import time
from collections.abc import Iterator
from typing import Any, TextIO

import numpy as np

__all__ = [
    "PLAN_CASE_SECONDS",
    "EvaluationMeter",
    "estimate_plan_seconds",
    "phase_progress",
    "plan_progress",
    "record",
    "ticking",
]

#: Simulated seconds of motion, summed over the cases, of one plan (measured on the default
#: scenario with and without the baseline: 585 s; scenarios with slow constant speeds simulate more).
PLAN_CASE_SECONDS = 600.0
#: Cases and steps of the timing probe (the arm's free response, batched on all cores).
_PROBE_CASES, _PROBE_STEPS = 16, 5000
#: A plan's case-step costs about this many of the probe's (measured: 1.0-1.3 on the default
#: scenario at dt = 1e-4 and 2e-5, AVX2, 2 cores).
_PLAN_STEP_COST = 1.0

_METER: contextvars.ContextVar[Any] = contextvars.ContextVar("peginsert_plan_meter", default=None)


def record(n_cases: int, duration: float, dt: float) -> None:
    """Count ``n_cases * duration / dt`` case-steps toward the plan in progress, if any."""
    bar = _METER.get()
    if bar is not None and dt > 0:  # the probe itself runs before the bar exists
        bar.update(n_cases * duration / dt)


def estimate_plan_seconds(scenario: Any) -> tuple[float, float]:
    """``(case_steps, seconds)``: the work of planning ``scenario`` and its estimated wall time
    on this machine (from :data:`PLAN_CASE_SECONDS`, the scenario's ``dt`` and a timed probe of
    a few thousand steps of the arm)."""
    from peginsert.response import simulate_response_batch

    dt = float(scenario.dt)
    q0s = np.tile(scenario.q0, (_PROBE_CASES, 1))
    t0 = time.perf_counter()
    simulate_response_batch(scenario.robot, q0s, np.zeros((_PROBE_CASES, 3)), duration=_PROBE_STEPS * dt, dt=dt)
    per_step = (time.perf_counter() - t0) / (_PROBE_CASES * _PROBE_STEPS) * _PLAN_STEP_COST
    case_steps = PLAN_CASE_SECONDS / dt
    return case_steps, case_steps * per_step


def _duration(seconds: float) -> str:
    if seconds < 120:
        return f"{seconds:.0f} s"
    if seconds < 7200:
        return f"{seconds / 60:.0f} min"
    return f"{seconds / 3600:.1f} h"


@contextlib.contextmanager
def plan_progress(
    scenario: Any,
    *,
    enabled: bool = True,
    announce_after_s: float = 20.0,
    stream: TextIO | None = None,
    name: str = "plan",
) -> Iterator[None]:
    """Within this block, planning ``scenario`` says up front when it will take longer than
    ``announce_after_s`` (s), and shows a progress bar of its case-steps on ``stream``
    (default stderr) when that is a terminal. ``enabled=False`` does nothing."""
    if not enabled:
        yield
        return
    out = sys.stderr if stream is None else stream
    case_steps, seconds = estimate_plan_seconds(scenario)
    if seconds > announce_after_s:
        print(
            f"peginsert {name}: [simulation] dt = {scenario.dt:g} s means about {case_steps:.2g} simulated steps; "
            f"expect about {_duration(seconds)} (a coarser dt is faster: the step check refines where needed)",
            file=out,
            flush=True,
        )
    from tqdm import tqdm  # type: ignore[import-untyped, unused-ignore]

    disable = not (hasattr(out, "isatty") and out.isatty())
    with tqdm(
        total=case_steps,
        unit="step",
        unit_scale=True,
        desc=name,
        file=out,
        disable=disable,
        leave=False,
        mininterval=0.0,
    ) as bar:
        token = _METER.set(bar)
        try:
            yield
        finally:
            _METER.reset(token)


#: Seconds between refreshes of :func:`phase_progress`'s line.
_PHASE_REFRESH_S = 0.5


@contextlib.contextmanager
def phase_progress(name: str, *, enabled: bool = True, stream: TextIO | None = None) -> Iterator[None]:
    """Within this block, a line on ``stream`` (default stderr, a terminal only) with the phase's
    ``name`` and its elapsed time, refreshed every :data:`_PHASE_REFRESH_S` s: for the phases whose
    work is not counted in steps (the worst-case search, the robust designs). ``enabled=False``,
    or a stream that is not a terminal, shows nothing."""
    out = sys.stderr if stream is None else stream
    if not enabled or not (hasattr(out, "isatty") and out.isatty()):
        yield
        return
    from tqdm import tqdm  # type: ignore[import-untyped, unused-ignore]

    with tqdm(total=None, desc=name, file=out, leave=False, bar_format="{desc}: {elapsed}") as bar, ticking(bar):
        yield


@contextlib.contextmanager
def ticking(bar: Any) -> Iterator[Any]:
    """Within this block, ``bar`` (a tqdm bar) is redrawn every :data:`_PHASE_REFRESH_S` s from a
    thread of its own, so that its elapsed time moves while the work between its updates runs
    (one chunk of a study can take many seconds). A disabled bar is left alone."""
    if getattr(bar, "disable", True):
        yield bar
        return
    done = threading.Event()

    def tick() -> None:
        while not done.wait(_PHASE_REFRESH_S):
            bar.refresh()

    ticker = threading.Thread(target=tick, name="peginsert-progress-ticker", daemon=True)
    ticker.start()
    try:
        yield bar
    finally:
        done.set()
        ticker.join()


class EvaluationMeter:
    """Progress of a fit: a count of its model evaluations, each timed by the caller.

    The first :meth:`evaluated` gives the estimate: that evaluation's time times
    ``expected_evaluations``; past ``announce_after_s`` (s) it is said on ``stream`` (default
    stderr) with ``hint``, and a bar of the evaluations shows there when it is a terminal.
    ``enabled=False`` does nothing. Thread-safe (a fit's finite differences evaluate on several
    threads); use it as a context manager, which closes the bar.
    """

    def __init__(
        self,
        name: str,
        expected_evaluations: int,
        *,
        enabled: bool = True,
        announce_after_s: float = 20.0,
        stream: TextIO | None = None,
        hint: str = "",
    ) -> None:
        self.name = name
        self.expected_evaluations = expected_evaluations
        self.enabled = enabled
        self.announce_after_s = announce_after_s
        self.stream = stream
        self.hint = hint
        self._lock = threading.Lock()
        self._bar: Any = None
        self._seen = False
        #: Evaluations counted so far.
        self.evaluations = 0

    def evaluated(self, seconds: float) -> None:
        """Count one evaluation that took ``seconds`` (s)."""
        if not self.enabled:
            return
        with self._lock:
            self.evaluations += 1
            if self._seen:
                if self._bar is not None:
                    self._bar.update(1)
                return
            self._seen = True
            out = sys.stderr if self.stream is None else self.stream
            total = seconds * self.expected_evaluations
            if total > self.announce_after_s:
                print(
                    f"peginsert {self.name}: one evaluation of the model over the data takes {seconds:.2g} s and "
                    f"the fit takes about {self.expected_evaluations} of them: expect about {_duration(total)}"
                    + (f" ({self.hint})" if self.hint else ""),
                    file=out,
                    flush=True,
                )
            if hasattr(out, "isatty") and out.isatty():
                from tqdm import tqdm  # type: ignore[import-untyped, unused-ignore]

                self._bar = tqdm(
                    total=self.expected_evaluations, unit="eval", desc=self.name, file=out, leave=False, initial=1
                )

    def __enter__(self) -> EvaluationMeter:
        return self

    def __exit__(self, *exc: object) -> None:
        if self._bar is not None:
            self._bar.close()
