"""Verifying commanded motions in the closed-loop simulation, and judging verified runs: one
motion with samples (:func:`verify_motion`), candidate motions of a search
(:func:`verify_batch`, :func:`judge`), and one command over many parts (:func:`verify_rows`, the
judgement the study's evaluator and the robust designs share)."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from peginsert.controller import reaction_times
from peginsert.insertion import InsertionBatch
from peginsert.planner.contact_depth import contact_depths
from peginsert.planner.resolved import simulate_resolved
from peginsert.planner.results import Motion, Segment
from peginsert.planner.settings import SETTINGS
from peginsert.profile import CommandProfile
from peginsert.program import Program
from peginsert.scenario import Scenario
from peginsert.status import Status
from peginsert.trigger import Command, TouchTriggered

__all__ = ["RowVerdicts", "command_depth", "judge", "row_verdicts", "verify_batch", "verify_motion", "verify_rows"]


def react_times(scenario: Scenario, detect_time: NDArray[np.float64], keys: NDArray[np.uint64]) -> NDArray[np.float64]:
    """When each case's controller reacted to its touch detected at ``detect_time`` (s, the
    simulation's clock; NaN: none), as the core scheduled it."""
    s = scenario
    if s.sensor is None:
        return np.full(np.shape(detect_time), math.nan)
    return reaction_times(s.sensor, s.controller, detect_time, keys, dt=s.dt)


def _sensor_for(scenario: Scenario, commands: Sequence[Command]) -> object:
    return scenario.sensor if any(isinstance(c, TouchTriggered) for c in commands) else None


def verify_batch(
    scenario: Scenario,
    profiles: Sequence[Command],
    starts: Sequence[float],
    ends: Sequence[float],
    *,
    samples: bool,
    settle: float | None = None,
) -> InsertionBatch:
    """Verify commands on the scenario's part in one batch, each from its window start; the batch
    runs to the latest end plus ``settle`` (default: the scenario's settle time). A
    touch-triggered command reacts to the scenario's sensor (noise key 0)."""
    windows = [p.window(t0) for p, t0 in zip(profiles, starts)]
    duration = max(e - t0 for e, t0 in zip(ends, starts)) + (scenario.settle_time if settle is None else settle)
    return simulate_resolved(
        scenario,
        np.tile(scenario.row(), (len(windows), 1)),
        windows,
        command_ids=np.arange(len(windows)),
        sensor=_sensor_for(scenario, profiles),
        duration=duration,
        sample_every=10 if samples else None,
    )


def judge(scenario: Scenario, batch: InsertionBatch, i: int, depth: float | None = None) -> tuple[bool, float, float]:
    """(safe, peak force of the limit's kind, peak sensor moment) of case ``i``: the one rule of
    :func:`row_verdicts` (ran to the end, under the limits, and not shallower than ``depth``,
    default the final depth, by more than the depth tolerance). The peaks are NaN for a run that
    did not go on (see :class:`~peginsert.Status`)."""
    target = scenario.insertion_depth if depth is None else depth
    v = row_verdicts(scenario, batch, np.full(batch.status.shape, target))
    return bool(v.inserted[i]), float(v.peak_force_n[i]), float(v.peak_moment_nm[i])


def _converged(
    scenario: Scenario, command: Command, start: float, end: float
) -> tuple[Scenario, InsertionBatch, tuple[bool, float, float]]:
    """The verification of ``command`` at the scenario's step and, where its peak comes within
    ``SETTINGS.converge_band`` of the force limit (either side), again at half the step, a
    quarter, ... (at most ``SETTINGS.converge_halvings`` times) until two successive steps give
    the same verdict and the peak moves less between them than its distance to the limit: the
    scenario at the step used, its batch and ``judge``'s verdict there. Under error-controlled
    steps, the scenario's own (its tolerances decide the step)."""
    batch = verify_batch(scenario, [command], [start], [end], samples=True)
    verdict = judge(scenario, batch, 0)
    if scenario.error_control is not None:
        return scenario, batch, verdict
    limit = scenario.force_limit
    s = scenario
    for _ in range(SETTINGS.converge_halvings):
        peak = verdict[1]
        if not (math.isfinite(peak) and abs(peak - limit) <= SETTINGS.converge_band * limit):
            break
        finer = s.replace(dt=s.dt / 2)
        finer_batch = verify_batch(finer, [command], [start], [end], samples=True)
        finer_verdict = judge(finer, finer_batch, 0)
        stable = finer_verdict[0] == verdict[0] and abs(finer_verdict[1] - peak) < abs(peak - limit)
        s, batch, verdict = finer, finer_batch, finer_verdict
        if stable:
            break
    return s, batch, verdict


def verify_motion(
    scenario: Scenario, command: Command, start: float, end: float, program: Program | None = None
) -> Motion:
    """Verify one command on the scenario's part with samples and package it (with the
    ``program`` it comes from, if given). For a touch-triggered command ``end`` is its latest
    end; the motion's profile, cycle time and phases are those the verified case followed, with
    its reaction."""
    scenario, batch, (safe, peak, moment) = _converged(scenario, command, start, end)
    run = batch[0]
    triggered = command if isinstance(command, TouchTriggered) else None
    react = math.nan
    if triggered is not None:
        react = start + float(react_times(scenario, np.array([run.detect_time]), np.zeros(1, np.uint64))[0])
    profile = command if isinstance(command, CommandProfile) else command.reacted(react)
    if triggered is not None:
        end = profile.end_time
    by_phase = {name: math.nan for name in profile.phase_names}
    k = scenario.force_limit_kind
    by_phase.update(run.peaks_by_phase(k))
    segments = []
    full = scenario.robot.quill_full_speed
    for name, t0, t1 in profile.phase_spans(end):
        z0, _ = profile.at(t0)
        z1, _ = profile.at(t1)
        speed = (z1 - z0) / (t1 - t0) if t1 > t0 else 0.0
        top = profile.max_speed(t0, t1)
        segments.append(
            Segment(
                name, t0, t1, z0, z1, speed, 100 * speed / full, top, 100 * top / full, by_phase.get(name, math.nan)
            )
        )
    return Motion(
        profile,
        run,
        start,
        end,
        peak,
        by_phase,
        moment,
        run.final_depth,
        safe,
        segments,
        triggered,
        program,
        react,
        scenario.dt,
    )


@dataclass(frozen=True)
class RowVerdicts:
    """How each of ``N`` parts did under one command.

    Attributes
    ----------
    status : ndarray of uint8, shape (N,)
        The simulation's :class:`~peginsert.Status` codes (``OVER_LIMIT``: stopped at the force
        limit by ``abort``).
    peak_force_n : ndarray, shape (N,)
        Peak contact force of the scenario's limit kind (N; NaN where the run did not finish).
    peak_moment_nm : ndarray, shape (N,)
        Peak sensor moment (N m; NaN where the run did not finish).
    over_limit : ndarray of bool, shape (N,)
        Over the force limit, or the sensor moment over its limit.
    stalled : ndarray of bool, shape (N,)
        Ended shallower than its command then, or than its own bore's entry, by more than the
        depth tolerance.
    cycle_time_s : ndarray, shape (N,)
        Each part's cycle time (s, profile time): the plan's, or for a touch-triggered command
        the end of its finish after its own reaction.
    detect_time_s : ndarray, shape (N,)
        Profile time of the sample that detected each part's touch (s; NaN: none).
    """

    status: NDArray[np.uint8]
    peak_force_n: NDArray[np.float64]
    peak_moment_nm: NDArray[np.float64]
    over_limit: NDArray[np.bool_]
    stalled: NDArray[np.bool_]
    cycle_time_s: NDArray[np.float64]
    detect_time_s: NDArray[np.float64]

    @property
    def inserted(self) -> NDArray[np.bool_]:
        """Ran to the end, under the limits, and reached its commanded depth."""
        return np.asarray((self.status == Status.OK) & ~self.over_limit & ~self.stalled)

    @property
    def failed_to_run(self) -> NDArray[np.bool_]:
        """Did not run to the end for a reason other than the force limit (diverged, a joint
        limit, a step too coarse)."""
        return np.asarray((self.status != Status.OK) & (self.status != Status.OVER_LIMIT))


def verify_rows(
    scenario: Scenario,
    rows: NDArray[np.float64],
    keys: NDArray[np.uint64],
    command: Command,
    window_start: float,
    cycle_time_s: float,
    *,
    stop_time: float | None = None,
    settle: float = 0.01,
    abort: bool = False,
    crossing_only: bool = False,
    threads: int | None = None,
) -> RowVerdicts:
    """Verify ``command`` on the parts of scenario rows ``rows`` (N, 15), their sensor noise
    keyed by ``keys`` (N,), simulated from profile time ``window_start`` until ``cycle_time_s``
    (the command's latest end) or ``stop_time`` if sooner, plus ``settle``; each part is judged
    against where its own command then is. With ``abort``, a part stops as soon as its force
    passes the limit (its peak is then only known to exceed it): for searches.

    A touch-triggered command's parts that react are each judged at their own end: ``settle``
    after their finish comes to rest, or with ``crossing_only`` (for searches of the crossing)
    ``settle`` after their crossing ends, where each part's finish starts; the parts that do not
    react, at the run's end (with ``crossing_only``, the latest reaction's crossing end). The
    parts run in the order of their first contact, so that the core's blocks of parts that end
    together stop together; each part's result does not depend on the order."""
    s = scenario
    triggered = command if isinstance(command, TouchTriggered) else None
    if crossing_only and triggered is not None:
        assert s.timing is not None
        stop_time = triggered.arm_until + s.timing.max_delay + triggered.crossing.end_time
    stop = cycle_time_s if stop_time is None else min(stop_time, cycle_time_s)
    # NaN (not captured: it lands on the top face) sorts last.
    order = None if triggered is None else np.argsort(contact_depths(rows)[0], kind="stable")
    batch = simulate_resolved(
        s,
        rows if order is None else rows[order],
        [command.window(window_start)],
        sensor=_sensor_for(s, [command]),
        case_keys=keys if order is None else np.asarray(keys)[order],
        duration=stop - window_start + settle,
        abort_above=(s.force_limit_kind, s.force_limit) if abort else None,
        threads=threads,
        reacted_end=None if triggered is None else (("crossing" if crossing_only else "finish"), settle),
    )
    if order is not None:
        batch = batch.take(np.argsort(order))
    detect = batch.detect_time + window_start
    react_at = react_times(s, batch.detect_time, np.asarray(keys, dtype=np.uint64)) + window_start
    reacted = np.isfinite(react_at)
    at = np.full(len(rows), stop + settle)
    cycle = np.full(len(rows), cycle_time_s)
    if triggered is not None:
        if crossing_only:
            at[reacted] = react_at[reacted] + triggered.crossing.end_time + settle
        cycle[reacted] = triggered.finish_ends(react_at[reacted])
        cycle[~reacted] = triggered.profile.end_time
    target = np.full(len(rows), s.insertion_depth) if stop_time is None else command_depth(command, react_at, at)
    return row_verdicts(s, batch, target, cycle_time_s=cycle, detect_time_s=detect, bore_entry=contact_depths(rows)[1])


def row_verdicts(
    scenario: Scenario,
    batch: InsertionBatch,
    target: NDArray[np.float64],
    *,
    phases: Sequence[str] | None = None,
    cycle_time_s: NDArray[np.float64] | None = None,
    detect_time_s: NDArray[np.float64] | None = None,
    bore_entry: NDArray[np.float64] | None = None,
) -> RowVerdicts:
    """The verdict of every case of ``batch`` (N cases) under ``scenario``'s limits: the one rule
    every verification reads (the plan's, a search's, a study's rows, a margin's scan).

    A case is *inserted* when it ran to the end (``Status.OK``), its peak force of the limit's
    kind is at most the force limit and its peak sensor moment at most the moment limit (when
    set), and it did not end shallower than its ``target`` depth (m, shape (N,)) by more than
    ``SETTINGS.depth_tolerance``, nor than its own bore's entry, ``bore_entry`` (m, the
    command's depth where its chamfer crossing ends, shape (N,); default the scenario's
    :attr:`~peginsert.scenario.Scenario.crossing_end`): a tip that reached a command short of a
    lower hole's bore is *stalled*, not inserted. The peaks are over the whole run, or over the
    named ``phases`` only (the crossing alone, when the run goes on past it); NaN for a run that
    did not go on. ``cycle_time_s`` and ``detect_time_s`` (shape (N,), default NaN) are carried
    into the record."""
    s = scenario
    status = np.asarray(batch.status)
    ran = (status == Status.OK) | (status == Status.OVER_LIMIT)

    def peak_of(kind: str) -> NDArray[np.float64]:
        if phases is None:
            return batch.peak(kind)
        # As batch.peak: a phase without a peak (NaN) adds none.
        return np.asarray(np.fmax.reduce([batch.peak(kind, p) for p in phases], axis=0, initial=-np.inf))

    peak = np.where(ran, peak_of(s.force_limit_kind), math.nan)
    moment = np.where(ran, peak_of("sensor_moment"), math.nan)
    over = (peak > s.force_limit) | (status == Status.OVER_LIMIT)
    if s.moment_limit is not None:
        over |= moment > s.moment_limit
    bore = np.full(status.shape, s.crossing_end) if bore_entry is None else np.asarray(bore_entry, dtype=np.float64)
    final = np.asarray(batch.final_depth)
    stalled = (final < target - SETTINGS.depth_tolerance) | (final < bore - SETTINGS.depth_tolerance)
    nan = np.full(status.shape, math.nan)
    return RowVerdicts(
        status,
        peak,
        moment,
        np.asarray(over),
        np.asarray(stalled),
        nan if cycle_time_s is None else cycle_time_s,
        nan.copy() if detect_time_s is None else detect_time_s,
    )


def command_depth(
    command: Command, react_at: NDArray[np.float64], t: float | NDArray[np.float64]
) -> NDArray[np.float64]:
    """The commanded depth at profile time ``t`` of each case (m; ``t`` one time, or one per
    case): for a touch-triggered command, after its case's reaction at ``react_at`` (NaN: none)
    when that came before ``t``."""
    if isinstance(command, CommandProfile):
        times = np.broadcast_to(np.asarray(t, dtype=np.float64), react_at.shape)
        return np.asarray(command.sample(times.ravel())[0], dtype=np.float64).reshape(react_at.shape)
    return command.depth_at(t, react_at)
