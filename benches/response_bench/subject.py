"""peginsert, the engine under test: imported with retries (the extension may be being rebuilt),
and its batch call on a workload."""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from response_bench.workload import DT, DURATION, SAMPLE_EVERY, Trajectories, Workload


def import_peginsert() -> Any:
    """Imports peginsert, retrying for a while: the extension may be being rebuilt."""
    deadline = time.monotonic() + 120.0
    while True:
        try:
            import peginsert

            return peginsert
        except ImportError:
            if time.monotonic() > deadline:
                raise
            time.sleep(5.0)


pi = import_peginsert()
core = pi._core


def run_peginsert(
    robot: Any, w: Workload, threads: int, frame: str = "hand", dt: float = DT, duration: float = DURATION
) -> Any:
    return pi.simulate_response_batch(
        robot,
        w.q0,
        w.wrench,
        duration=duration,
        dt=dt,
        wrench_frame=frame,
        sample_every=round(SAMPLE_EVERY * DT / dt),
        threads=threads,
    )


def as_trajectories(batch: Any) -> Trajectories:
    return Trajectories(np.asarray(batch.q), np.asarray(batch.deflection))
