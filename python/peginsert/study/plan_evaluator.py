"""The study's real evaluator: sampled scenarios under one fixed insertion plan.

Each sample changes some of the scenario's quantities (misalignment, hole height, part
dimensions, friction, servo gains; see :data:`~peginsert.study.quantities.QUANTITIES`); the rest
keep the nominal scenario's values. Per sample: the exact geometric capture test, then the plan's
command (a profile, or a touch-triggered command reacting to the scenario's wrist sensor, its
noise keyed by the row's key) verified in the closed-loop contact simulation (one batched Rust
call per chunk, all cores, GIL released), and the outcome:

- ``not_captured``: the peg's leading face misses the entry opening (decided geometrically);
- ``diverged``: the simulation did not run to the end (non-finite state or a joint limit);
- ``dt_too_coarse``: the scenario's step does not resolve this sample's stiffest mode (high
  friction makes the regularised friction stiff), so it was not run: use a finer ``dt``; or the
  error-controlled step could not meet its tolerance;
- ``over_force_limit``: the verified peak force of the limit's kind exceeds the limit (or the
  sensor moment its limit);
- ``stalled``: under the limits, but the tip did not reach the final depth (held up, jammed),
  or it did and that is short of its own bore (a hole lower, ``dz``, than the command reaches);
- ``inserted``: all good; ``cycle_time_s`` is then the plan's cycle time (for a touch-triggered
  plan, this sample's: its reaction time plus the post-touch profile).

The evaluator is plain configuration (the scenario as TOML text and the plan's knots), so a Dask
worker can unpickle it and build the Rust objects itself; they are cached per process.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from functools import lru_cache
from typing import Any

import numpy as np
from numpy.typing import NDArray

from peginsert._toml import tomllib
from peginsert.errors import ParameterError
from peginsert.geometry import capture_arrays
from peginsert.insertion import SCENARIO_COLUMNS
from peginsert.planner import Plan
from peginsert.planner.verify import verify_rows
from peginsert.profile import CommandProfile
from peginsert.scenario import Scenario
from peginsert.status import Status
from peginsert.study.evaluator import STUDY_STATUSES
from peginsert.study.sampling import input_keys
from peginsert.trigger import Command, TouchTriggered

__all__ = ["PlanEvaluator", "scenario_rows_of"]


@dataclass(frozen=True)
class PlanEvaluator:
    """Evaluates sampled scenarios under a fixed command profile (see the module docstring).

    Attributes
    ----------
    scenario_toml : str
        The nominal scenario, as written by :meth:`Scenario.to_toml`.
    knots : tuple of (t, z, v, a)
        The plan's command profile (s, m, m/s, m/s^2): for a touch-triggered plan, the one
        followed until the reaction.
    phase_names, phase_ends : tuple
        Its phases.
    window_start : float
        Profile time from which each sample is simulated (s); before it the motion is free of
        contact for every sample (the approach stops above the hole's top face).
    cycle_time_s : float
        The plan's cycle time (s): when its command reaches the final depth (for a
        touch-triggered plan, the latest it can: a reaction at the end of the armed window).
    settle_time : float, default 0.01
        Simulated time after the cycle (s).
    threads : int or None, default None
        Threads of the Rust batch (None: every core).
    stop_time : float or None, default None
        Profile time at which to stop simulating (s; default: the cycle time): a shorter run
        judges the peg against where its command then is, for searches that only need the
        chamfer crossing and bore entry.
    crossing_knots, crossing_phase_ends : tuple, optional
        The post-touch crossing of a touch-triggered plan (its phases come before the last two
        of ``phase_names``); None for a plain profile.
    arm : (float, float), optional
        The armed window of a touch-triggered plan (profile times, s).
    finish : (float, float, float), optional
        Its move to the final depth: speed (m/s), acceleration (m/s^2), target depth (m).
    """

    scenario_toml: str
    knots: tuple[tuple[float, float, float, float], ...]
    phase_names: tuple[str, ...]
    phase_ends: tuple[float, ...]
    window_start: float
    cycle_time_s: float
    settle_time: float = 0.01
    threads: int | None = None
    stop_time: float | None = None
    crossing_knots: tuple[tuple[float, float, float, float], ...] | None = None
    crossing_phase_ends: tuple[float, ...] = ()
    arm: tuple[float, float] | None = None
    finish: tuple[float, float, float] | None = None

    @classmethod
    def from_plan(
        cls,
        plan: Plan,
        *,
        form: str = "varying",
        scenario: Scenario | None = None,
        settle_time: float = 0.01,
        threads: int | None = None,
    ) -> PlanEvaluator:
        """The evaluator of a plan's ``"varying"`` (default) or ``"segments"`` motion, or of its
        ``"baseline"``, judged against ``scenario`` (default: the plan's own; give the real one
        when the plan was synthesised for a stricter design limit)."""
        motion = getattr(plan, form, None)
        if motion is None:
            raise ParameterError("plan", form, f"a plan with a {form} motion ({plan.verdict})")
        return cls.of_command(
            (plan.scenario if scenario is None else scenario),
            motion.commanded,
            motion.window_start,
            motion.cycle_time_s,
            settle_time=settle_time,
            threads=threads,
        )

    @classmethod
    def of_command(
        cls,
        scenario: Scenario,
        command: Command,
        window_start: float,
        cycle_time_s: float,
        *,
        settle_time: float = 0.01,
        threads: int | None = None,
        stop_time: float | None = None,
    ) -> PlanEvaluator:
        """The evaluator of ``command`` (a profile or a touch-triggered command) judged against
        ``scenario`` (whose sensor a touch-triggered command reacts to), simulated from profile
        time ``window_start``; ``cycle_time_s`` as the attribute."""
        p = command if isinstance(command, CommandProfile) else command.profile
        extra: dict[str, Any] = {}
        if isinstance(command, TouchTriggered):
            extra = {
                "crossing_knots": _rows(command.crossing.knots),
                "crossing_phase_ends": command.crossing.phase_ends,
                "arm": (command.arm_from, command.arm_until),
                "finish": (command.finish_speed, command.acceleration, command.target),
            }
        return cls(
            scenario_toml=scenario.to_toml(),
            knots=_rows(p.knots),
            phase_names=p.phase_names,
            phase_ends=p.phase_ends,
            window_start=window_start,
            cycle_time_s=cycle_time_s,
            settle_time=settle_time,
            threads=threads,
            stop_time=stop_time,
            **extra,
        )

    def config(self) -> dict[str, Any]:
        """What determines the results (enters the study's configuration hash). The scenario
        enters as its parsed table, so that how :meth:`Scenario.to_toml` lays the file out
        (comments, line breaks) does not change the hash."""
        return {
            "scenario": tomllib.loads(self.scenario_toml),
            "knots": [list(k) for k in self.knots],
            "phase_names": list(self.phase_names),
            "phase_ends": list(self.phase_ends),
            "window_start": self.window_start,
            "cycle_time_s": self.cycle_time_s,
            "settle_time": self.settle_time,
            "stop_time": self.stop_time,
        } | (
            {}
            if self.arm is None
            else {
                "crossing_knots": [list(k) for k in self.crossing_knots or ()],
                "crossing_phase_ends": list(self.crossing_phase_ends),
                "arm": list(self.arm),
                "finish": list(self.finish or ()),
            }
        )

    @property
    def command(self) -> Command:
        """The plan's command (built once per process)."""
        return _command(
            self.knots,
            self.phase_names,
            self.phase_ends,
            self.crossing_knots,
            self.crossing_phase_ends,
            self.arm,
            self.finish,
        )

    @property
    def scenario(self) -> Scenario:
        """The nominal scenario (built once per process)."""
        return _scenario(self.scenario_toml)

    def rows(self, inputs: Mapping[str, NDArray[np.float64]]) -> NDArray[np.float64]:
        """Scenario rows (n, 15): the nominal row with the sampled columns replaced."""
        return scenario_rows_of(self.scenario, inputs)

    def evaluate(
        self, inputs: Mapping[str, NDArray[np.float64]], case_keys: NDArray[np.uint64] | None = None
    ) -> dict[str, NDArray[Any]]:
        """Outcomes of the sampled scenarios (see the module docstring); ``case_keys`` (uint64,
        one per row; default: derived from the inputs) key the sensor noise."""
        rows = self.rows(inputs)
        n = rows.shape[0]
        col = {c: rows[:, i] for i, c in enumerate(SCENARIO_COLUMNS)}
        lead = col["peg_width"] - 2.0 * col["peg_chamfer_width"]
        entry = col["hole_width"] + 2.0 * col["hole_chamfer_width"]
        captured, _ = capture_arrays(lead, entry, col["dx"], col["dy"], col["dyaw"])
        status = np.zeros(n, dtype=np.int8)
        peak = np.full(n, math.nan)
        cycle = np.full(n, self.cycle_time_s)
        if n:
            keys = input_keys(inputs) if case_keys is None else np.ascontiguousarray(case_keys, dtype=np.uint64)
            v = verify_rows(
                self.scenario,
                rows,
                keys,
                self.command,
                self.window_start,
                self.cycle_time_s,
                stop_time=self.stop_time,
                settle=self.settle_time,
                threads=self.threads,
            )
            code = {name: np.int8(i) for i, name in enumerate(STUDY_STATUSES)}
            status = np.select(
                [~captured, np.isin(v.status, _UNRESOLVED), v.failed_to_run, v.over_limit, v.stalled],
                [
                    code["not_captured"],
                    code["dt_too_coarse"],
                    code["diverged"],
                    code["over_force_limit"],
                    code["stalled"],
                ],
                default=code["inserted"],
            ).astype(np.int8)
            peak, cycle = v.peak_force_n, v.cycle_time_s
        cycle = np.where(status == STUDY_STATUSES.index("inserted"), cycle, math.nan)
        return {"status": status, "captured": captured, "peak_force_n": peak, "cycle_time_s": cycle}


#: The simulation statuses a study counts as ``dt_too_coarse``: the step did not resolve the
#: case (the fixed step is too coarse, or the error-controlled one could not meet its tolerance).
_UNRESOLVED = (Status.DT_TOO_COARSE, Status.TOLERANCE_UNMET)


def scenario_rows_of(scenario: Scenario, inputs: Mapping[str, NDArray[np.float64]]) -> NDArray[np.float64]:
    """Scenario rows (n, 15): the scenario's row with the sampled columns of ``inputs``
    (quantity name -> array of shape (n,)) replaced."""
    n = len(next(iter(inputs.values()))) if inputs else 0
    rows = np.tile(scenario.row(), (n, 1))
    for name, values in inputs.items():
        rows[:, SCENARIO_COLUMNS.index(name)] = values
    return rows


def _rows(a: NDArray[np.float64]) -> tuple[tuple[float, float, float, float], ...]:
    return tuple(tuple(float(x) for x in row) for row in a)  # type: ignore[misc]


@lru_cache(maxsize=8)
def _scenario(text: str) -> Scenario:
    return Scenario.from_mapping(tomllib.loads(text), source="<study scenario>")


@lru_cache(maxsize=8)
def _command(
    knots: tuple[tuple[float, float, float, float], ...],
    names: tuple[str, ...],
    ends: tuple[float, ...],
    crossing_knots: tuple[tuple[float, float, float, float], ...] | None,
    crossing_ends: tuple[float, ...],
    arm: tuple[float, float] | None,
    finish: tuple[float, float, float] | None,
) -> Command:
    profile = CommandProfile(np.array(knots, dtype=np.float64), names, ends)
    if crossing_knots is None or arm is None or finish is None:
        return profile
    n = len(crossing_ends) + 1
    crossing = CommandProfile(np.array(crossing_knots, dtype=np.float64), names[-n - 2 : -2], crossing_ends)
    return TouchTriggered(profile, crossing, arm[0], arm[1], *finish)
