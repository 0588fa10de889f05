"""Verifying simulations at a step that resolves each case (docs/method.md, "The step check").

The core's step check bounds a case's fastest linearised mode a priori, and the friction's
regularisation makes that bound grow with the normal force (``mu N / friction_velocity`` acts as
a viscous coefficient). Checking against the force limit refuses a case whose forces never come
near a loose limit, so a looser limit could turn a safe plan into "no safe plan". Instead each
case runs once, from the start, at its own step:

1. a case starts at the first of ``dt``, ``dt/2``, ... (up to ``SETTINGS.step_halvings``
   halvings) that resolves its row at all and, where half of it would resolve the force limit,
   resolves the limit: ``F_dt``, the largest normal force a step resolves for a row
   (:func:`peginsert._core.resolved_force_scales`), at least the limit (a loose limit, beyond
   what the next step resolves too, does not hold a case back: its forces seldom come near
   it); the cases of one step run in one batch, with the force scale ``min(limit, F_dt)``;
2. a case is trusted when its peak resultant force stayed within what its step resolves, or it
   passed the limit while still resolved (its verdict, over the limit, is then certain);
3. the others run again at half the step, while halvings remain; a case still unresolved is
   ``Status.DT_TOO_COARSE``. The samples are at the times of ``dt`` whatever the
   case's step.

Each case's result depends on its own row only, so a batch is the same case by case as its
cases run alone. With the default scenario (``F_dt`` above the limit for the nominal row) the
nominal case is one run at ``dt``, bit for bit the plain
:func:`~peginsert.insertion.simulate_insertion_batch`. Before, every case ran at ``dt`` first and
the unresolved ones (the stiffer contacts, about a tenth of the default population, which
``dt`` does not resolve at all) ran again: those now run once.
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
    reacted_end: tuple[str, float] | None = None,
) -> InsertionBatch:
    """:func:`~peginsert.insertion.simulate_insertion_batch` of ``rows`` (N, 15) under
    ``scenario``'s robot, pose, contact, step and integrator, each case at the first of ``dt``,
    ``dt/2``, ... that resolves the forces it may reach (see the module docstring). The samples,
    when asked for, are at the times of ``dt`` and ``sample_every`` whatever the case's step.
    A touch-triggered command reacts to ``sensor`` as the scenario's controller times it;
    ``reacted_end`` as :func:`~peginsert.insertion.simulate_insertion_batch` has it."""
    s = scenario
    n = rows.shape[0]
    ids = np.zeros(n, dtype=np.int64) if command_ids is None else np.asarray(command_ids, dtype=np.int64)
    keys = np.zeros(n, dtype=np.uint64) if case_keys is None else np.asarray(case_keys, dtype=np.uint64)
    limit = s.force_limit
    last = SETTINGS.step_halvings
    todo = np.arange(n)  # the cases not yet resolved, in order
    merged: dict[str, NDArray[np.generic]] = {}
    result: InsertionBatch | None = None
    for halving in range(last + 1):
        dt = s.dt / 2**halving
        every = None if sample_every is None else sample_every * 2**halving
        f_dt = resolved_force_scales(s, rows[todo], dt)
        now = ~_waits(f_dt, resolved_force_scales(s, rows[todo], dt / 2) if halving < last else None, limit)
        run, f_run = todo[now], f_dt[now]
        reach = f_run[f_run > -np.inf]
        batch = simulate_insertion_batch(
            s.robot,
            s.q0,
            rows[run],
            list(commands),
            s.contact,
            command_ids=ids[run],
            sensor=sensor,  # type: ignore[arg-type]
            controller=s.controller,
            case_keys=keys[run],
            duration=duration,
            dt=dt,
            sample_every=every,
            force_scale=max(float(min(limit, reach.min())) if reach.size else limit, 0.0),
            abort_above=abort_above,
            tolerances=s.step_tolerances,
            threads=threads,
            reacted_end=reacted_end,
        )
        peak = batch.peak("resultant")
        read = np.isin(batch.status, _READ)
        unresolved = (batch.status == Status.DT_TOO_COARSE) | (read & (f_run < limit) & (peak > f_run))
        if result is None:
            if run.size == n and not unresolved.any():  # every case at dt: the plain batch, as it is
                return batch
            result = batch
            merged = {name: _empty(getattr(batch, name), n) for name in _ROW_FIELDS}
        if halving == last:  # the finest step: what it does not resolve is dt_too_coarse
            _put(merged, run, batch, np.ones(run.size, dtype=bool))
            todo = run[unresolved]
            break
        _put(merged, run[~unresolved], batch, ~unresolved)
        todo = np.sort(np.concatenate([todo[~now], run[unresolved]]))
        if todo.size == 0:
            break
    assert result is not None
    if todo.size:
        merged["status"][todo] = Status.DT_TOO_COARSE
        merged["peaks"][todo] = np.nan
    return dataclasses.replace(result, **merged)  # type: ignore[arg-type]


def _waits(f_dt: NDArray[np.float64], f_half: NDArray[np.float64] | None, limit: float) -> NDArray[np.bool_]:
    """Which rows skip a step, given the forces it resolves (``f_dt``) and half of it resolves
    (``f_half``; None at the last step): a row the step does not resolve at all, whose run the
    core would refuse, and a row the step resolves only below the limit where half of it
    resolves the limit, since the forces a plan is checked against come near its limit. A row
    whose limit lies beyond both (a loose limit) runs, and runs again only if its forces pass
    what its step resolves."""
    if f_half is None:
        return np.zeros(f_dt.shape, dtype=bool)
    waits: NDArray[np.bool_] = (f_dt == -np.inf) | ((f_dt < limit) & (f_half >= limit))
    return waits


#: The fields of a batch that hold one entry per case (the others: the sample times, the phases).
_ROW_FIELDS = tuple(f.name for f in dataclasses.fields(InsertionBatch) if f.name not in ("t", "phase_names"))


def _empty(a: NDArray[np.generic], n: int) -> NDArray[np.generic]:
    """An array for ``n`` cases shaped as ``a``'s rows: NaN for floats, zero otherwise."""
    out = np.zeros((n, *a.shape[1:]), dtype=a.dtype)
    if np.issubdtype(a.dtype, np.floating):
        out.fill(np.nan)
    return out


def _put(
    merged: dict[str, NDArray[np.generic]], at: NDArray[np.intp], batch: InsertionBatch, keep: NDArray[np.bool_]
) -> None:
    """Writes the kept cases of ``batch`` into the cases ``at`` of ``merged``; samples at a finer
    step fall at the same times, maybe one fewer or more (the rest stay NaN)."""
    for name, a in merged.items():
        b = np.asarray(getattr(batch, name))[keep]
        if a.ndim >= 2 and a.shape[1] != b.shape[1]:
            width = min(a.shape[1], b.shape[1])
            a[at, :width] = b[:, :width]
        else:
            a[at] = b
