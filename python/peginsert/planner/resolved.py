"""Verifying simulations at a step that resolves each case (docs/method.md, "The step check").

The core's step check bounds a case's fastest linearised mode a priori, and the friction's
regularisation makes that bound grow with the normal force (``mu N / friction_velocity`` acts as
a viscous coefficient). Checking against the force limit refuses a case whose forces never come
near a loose limit, so a looser limit could turn a safe plan into "no safe plan". Instead:

1. the batch runs at the scenario's ``dt`` with the force scale ``min(limit, F_dt)``, ``F_dt``
   the largest normal force that ``dt`` resolves for every row
   (:func:`peginsert._core.resolved_force_scales`);
2. a case is trusted when its peak resultant force stayed within what its step resolves, or it
   passed the limit while still resolved (its verdict, over the limit, is then certain);
3. the others run again at half the step (the same sample times), up to
   ``SETTINGS.step_halvings`` times; a case still unresolved is ``Status.DT_TOO_COARSE``.

Each case's result depends on its own row only, so a batch is the same case by case as its
cases run alone. With the default scenario (``F_dt`` above the limit) this is one run, bit for
bit the plain :func:`~peginsert.insertion.simulate_insertion_batch`.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from peginsert import _core
from peginsert.insertion import InsertionBatch, simulate_insertion_batch
from peginsert.planner.settings import SETTINGS
from peginsert.scenario import Scenario
from peginsert.status import Status
from peginsert.trigger import Command

__all__ = ["resolved_force_scales", "simulate_resolved"]

#: Statuses after which a case's forces are read: the peaks of a run that went on, or was
#: stopped at the limit, say whether its step resolved it.
_READ = (Status.OK, Status.OVER_LIMIT)


def resolved_force_scales(scenario: Scenario, rows: NDArray[np.float64], dt: float) -> NDArray[np.float64]:
    """The largest total normal force (N) at which the step ``dt`` (s) resolves each scenario
    row (shape (N, 15)) of ``scenario``'s robot, pose and contact, shape (N,): ``inf`` for a
    frictionless row, ``-inf`` where ``dt`` does not resolve the row even without a force."""
    c = scenario.contact
    return np.asarray(
        _core.resolved_force_scales(
            scenario.robot,
            scenario.q0,
            np.ascontiguousarray(rows, dtype=np.float64),
            friction_velocity=c.friction_velocity,
            dt=float(dt),
        )
    )


def simulate_resolved(
    scenario: Scenario,
    rows: NDArray[np.float64],
    commands: Sequence[Command],
    *,
    command_ids: NDArray[np.int64] | None = None,
    case_keys: NDArray[np.uint64] | None = None,
    sensor: object = None,
    duration: float,
    sample_every: int | None = None,
    abort_above: tuple[str, float] | None = None,
    threads: int | None = None,
) -> InsertionBatch:
    """:func:`~peginsert.insertion.simulate_insertion_batch` of ``rows`` (N, 15) under
    ``scenario``'s robot, pose, contact, step and integrator, each case at the first of ``dt``,
    ``dt/2``, ... that resolves the forces it reaches (see the module docstring). The samples,
    when asked for, are at the times of ``dt`` and ``sample_every`` whatever the case's step.
    A touch-triggered command reacts to ``sensor`` as the scenario's controller times it."""
    s = scenario
    n = rows.shape[0]
    ids = np.zeros(n, dtype=np.int64) if command_ids is None else np.asarray(command_ids, dtype=np.int64)
    keys = np.zeros(n, dtype=np.uint64) if case_keys is None else np.asarray(case_keys, dtype=np.uint64)
    limit = s.force_limit
    todo = np.arange(n)
    dt, every = s.dt, sample_every
    merged: dict[str, NDArray[np.generic]] | None = None
    result: InsertionBatch | None = None
    for halving in range(SETTINGS.step_halvings + 1):
        sub = rows[todo]
        f_dt = resolved_force_scales(s, sub, dt)
        reach = f_dt[f_dt > -np.inf]
        scale = float(min(limit, reach.min())) if reach.size else limit
        batch = simulate_insertion_batch(
            s.robot,
            s.q0,
            sub,
            list(commands),
            s.contact,
            command_ids=ids[todo],
            sensor=sensor,  # type: ignore[arg-type]
            controller=s.controller,
            case_keys=keys[todo],
            duration=duration,
            dt=dt,
            sample_every=every,
            force_scale=max(scale, 0.0),
            abort_above=abort_above,
            tolerances=s.step_tolerances,
            threads=threads,
        )
        peak = batch.peak("resultant")
        read = np.isin(batch.status, _READ)
        unresolved = (batch.status == Status.DT_TOO_COARSE) | (read & (f_dt < limit) & (peak > f_dt))
        if result is None:
            result = batch
            if not unresolved.any():
                return batch
            merged = {
                f.name: np.array(getattr(batch, f.name))
                for f in dataclasses.fields(batch)
                if f.name not in ("t", "phase_names")
            }
        else:
            assert merged is not None
            keep = ~unresolved if halving < SETTINGS.step_halvings else np.ones(todo.size, dtype=bool)
            for name, a in merged.items():
                b = getattr(batch, name)
                if a.ndim >= 2 and a.shape[1] != b.shape[1]:  # samples: the same times, maybe one fewer or more
                    width = min(a.shape[1], b.shape[1])
                    a[todo[keep]] = np.nan
                    a[todo[keep], :width] = b[keep][:, :width]
                else:
                    a[todo[keep]] = b[keep]
        todo = todo[unresolved]
        if todo.size == 0:
            break
        dt, every = dt / 2, None if every is None else every * 2
    assert result is not None and merged is not None
    if todo.size:
        merged["status"][todo] = Status.DT_TOO_COARSE
        merged["peaks"][todo] = np.nan
    return dataclasses.replace(result, **merged)  # type: ignore[arg-type]
