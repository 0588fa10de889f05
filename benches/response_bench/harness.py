"""Timing and checking: a result row, the CPU used by other processes, best-of-N timing and the
comparison of trajectories against peginsert's."""

from __future__ import annotations

import os
import statistics
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

from response_bench.workload import F64, Trajectories


@dataclass
class Row:
    name: str
    engine: str
    frame: str
    threads: int
    n_traj: int
    n_steps: int
    seconds: list[float] = field(default_factory=list)
    correct: bool | None = None
    check: str = ""
    rel_err: float | None = None
    tol: float | None = None
    max_abs_dq: float | None = None
    max_abs_dfinal: float | None = None
    note: str = ""
    other_load: float | None = None  # cores' worth of CPU used by other processes meanwhile

    @property
    def best(self) -> float:
        return min(self.seconds)

    @property
    def steps_per_s(self) -> float:
        return self.n_traj * self.n_steps / self.best

    @property
    def per_core(self) -> float:
        return self.steps_per_s / self.threads

    @property
    def spread(self) -> float:
        return max(self.seconds) / min(self.seconds) - 1.0

    def as_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d.update(
            best_s=self.best,
            median_s=statistics.median(self.seconds),
            spread=self.spread,
            traj_steps_per_s=self.steps_per_s,
            traj_steps_per_s_per_core=self.per_core,
        )
        return d


def _busy_cpu_seconds() -> float | None:
    """CPU time (s) all processes have used on every CPU since boot (Linux), else None."""
    try:
        with open("/proc/stat", encoding="ascii") as f:
            fields = [int(x) for x in f.readline().split()[1:]]
    except (OSError, ValueError):
        return None
    idle = fields[3] + (fields[4] if len(fields) > 4 else 0)  # idle + iowait
    guest = sum(fields[8:10]) if len(fields) > 9 else 0  # already counted in user/nice
    return (sum(fields) - idle - guest) / os.sysconf("SC_CLK_TCK")


def _own_cpu_seconds() -> float:
    t = os.times()
    return t.user + t.system


#: ``--wait-quiet``: other processes count as quiet below this many cores' worth of CPU.
QUIET_CORES = 0.1


def other_load_now(window: float = 0.5) -> float | None:
    """Cores' worth of CPU that other processes use over the next ``window`` s (None off Linux)."""
    busy0, own0 = _busy_cpu_seconds(), _own_cpu_seconds()
    time.sleep(window)
    busy1, own1 = _busy_cpu_seconds(), _own_cpu_seconds()
    if busy0 is None or busy1 is None:
        return None
    return max(0.0, (busy1 - busy0) - (own1 - own0)) / window


def wait_until_quiet(limit: float) -> None:
    """Waits up to ``limit`` s until other processes use < QUIET_CORES cores over 0.5 s."""
    deadline = time.monotonic() + limit
    while time.monotonic() < deadline:
        load = other_load_now()
        if load is None or load < QUIET_CORES:
            return


def timed(
    fn: Callable[[], Any], repeats: int, warmup: Callable[[], Any] | None = None, wait_quiet: float = 0.0
) -> tuple[list[float], Any, float | None]:
    """Runs ``warmup`` (default ``fn``) once, then ``fn`` ``repeats`` times, each time after
    waiting up to ``wait_quiet`` s for a quiet machine. Returns the times, the last result, and
    the share of a core that *other* processes used meanwhile (busy CPU time of the machine
    minus this process's, over the timed wall time; 10 ms resolution)."""
    out = (warmup or fn)()
    times = []
    other_s = 0.0
    measured = True
    for _ in range(repeats):
        if wait_quiet > 0:
            wait_until_quiet(wait_quiet)
        busy0, own0 = _busy_cpu_seconds(), _own_cpu_seconds()
        t = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t)
        busy1, own1 = _busy_cpu_seconds(), _own_cpu_seconds()
        if busy0 is None or busy1 is None:
            measured = False
        else:
            other_s += max(0.0, (busy1 - busy0) - (own1 - own0))
    return times, out, other_s / sum(times) if measured else None


def compare(row: Row, ref: Trajectories, got: Trajectories, q0: F64, tol: float) -> None:
    """Sets the row's error figures and correct flag (rel_err <= tol, everything finite)."""
    scale = float(np.max(np.abs(ref.q - q0[:, None, :])))
    dq = np.abs(got.q - ref.q)
    row.max_abs_dq = float(np.max(dq))
    row.rel_err = row.max_abs_dq / scale
    row.max_abs_dfinal = float(np.max(np.abs(got.deflection[:, -1] - ref.deflection[:, -1])))
    finite = bool(np.all(np.isfinite(got.q)))
    row.tol = tol
    row.correct = finite and row.rel_err <= tol
    row.check = (
        f"max|dq| / max|q-q0| = {row.rel_err:.1e} (tol {tol:.0e}), max|dq| = {row.max_abs_dq:.1e} rad, "
        f"max|d final deflection| = {row.max_abs_dfinal:.1e}, over {row.n_traj} traj x {ref.q.shape[1]} samples"
    )
