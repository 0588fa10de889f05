"""The robust plan: the fastest varying-speed plan that inserts under the force limit with at
least a requested probability over the tolerance population.

Why this plan family: along the chamfer the quill is position-controlled against a stiff
surface, so a command shaped for the nominal geometry (the step-response crossing profile)
presses parts that meet the chamfer earlier or leave it later by the quill stiffness times the
difference: at 2e6 N/m, 25 um is 50 N. A constant-speed crossing does not depend on where the
contact happens. The robust plan is therefore the paper's experimental form, as a V+ program sets
it: the full-speed approach to the stand-off and stop, a constant crossing speed through the
deepest chamfer end of the population, and a constant bore speed. The search: the fastest
crossing speed at which the success fraction of a sample of the population (with a gentle bore)
meets the request; then, for that speed and a few slower ones (a slower crossing leaves the arm
better centred, so the bore may go faster), the fastest bore speed that still meets it; the pair
of least cycle time wins.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from peginsert.geometry import capture_arrays, crossing_depth
from peginsert.insertion import SCENARIO_COLUMNS
from peginsert.planner import Motion, _motion, check_feasibility, segments_profile
from peginsert.study.config import StudyConfig
from peginsert.study.evaluator import STUDY_STATUSES
from peginsert.study.plan_evaluator import PlanEvaluator
from peginsert.study.sampling import check_sampler, sample_inputs
from peginsert.study.statistics import clopper_pearson

__all__ = ["RobustCandidate", "RobustPlan", "find_robust_plan"]

#: Geometric bisection steps per speed.
_STEPS = 6
#: The searches simulate each candidate until its command is this far (m) into the bore; the
#: plan they pick is then evaluated whole.
_INTO_BORE = 2e-3
#: The slowest speed considered, and the gentle bore speed of the crossing search, as fractions
#: of full speed.
_SLOWEST = 1e-3
_GENTLE = 2e-3
#: The crossing speeds tried, as fractions of the fastest whose crossing alone meets the
#: request: a slower crossing may allow a faster bore.
_CROSSING_FRACTIONS = (1.0, 0.7, 0.5, 0.35, 0.25)


@dataclass(frozen=True)
class RobustCandidate:
    """One plan tried: its crossing and bore speeds (m/s), cycle time (s) and the fraction of the
    sample it inserted."""

    crossing_speed_mps: float
    bore_speed_mps: float
    cycle_time_s: float
    success_probability: float

    def to_dict(self) -> dict[str, float]:
        """Plain data."""
        return dict(vars(self))


@dataclass(frozen=True)
class RobustPlan:
    """The result of :func:`find_robust_plan`.

    Attributes
    ----------
    probability : float
        The requested success probability.
    achieved : bool
        Whether some plan reached it.
    motion : Motion or None
        The fastest plan that did, verified on the nominal scenario.
    crossing_speed_mps, bore_speed_mps : float
        Its constant speeds (m/s; NaN without a plan).
    crossing_margin_m : float
        How much deeper than the nominal chamfer end its crossing speed holds (m): to the
        deepest end in the sample.
    success_probability, success_ci : float, (float, float)
        Its success fraction on the sample and the Clopper-Pearson interval.
    capture_probability : float
        The sample's fraction captured: no plan can do better than this.
    n_samples : int
    candidates : list of RobustCandidate
        Every plan tried, in order.
    """

    probability: float
    achieved: bool
    motion: Motion | None
    crossing_speed_mps: float
    bore_speed_mps: float
    crossing_margin_m: float
    success_probability: float
    success_ci: tuple[float, float]
    capture_probability: float
    n_samples: int
    candidates: list[RobustCandidate] = field(default_factory=list)

    @property
    def cycle_time_s(self) -> float:
        """The robust plan's cycle time (s; NaN without one)."""
        return math.nan if self.motion is None else self.motion.cycle_time

    def to_dict(self) -> dict[str, object]:
        """Plain data (NaN as None)."""

        def finite(x: float) -> float | None:
            return x if math.isfinite(x) else None

        return {
            "probability": self.probability,
            "achieved": self.achieved,
            "cycle_time_s": finite(self.cycle_time_s),
            "crossing_speed_mps": finite(self.crossing_speed_mps),
            "bore_speed_mps": finite(self.bore_speed_mps),
            "crossing_margin_m": finite(self.crossing_margin_m),
            "success_probability": finite(self.success_probability),
            "success_ci": [finite(v) for v in self.success_ci],
            "capture_probability": self.capture_probability,
            "n_samples": self.n_samples,
            "peak_force_n": None if self.motion is None else finite(self.motion.peak_force),
            "candidates": [{k: finite(v) for k, v in c.to_dict().items()} for c in self.candidates],
        }


def find_robust_plan(config: StudyConfig, *, probability: float | None = None, samples: int | None = None) -> RobustPlan:
    """The fastest constant-speed-segment plan inserting with at least ``probability`` (default:
    the config's ``robust_probability``), judged on ``samples`` (default: ``robust_samples``)
    scenarios drawn from the study's tolerances with its sampler and seed, at indices from
    ``config.n`` on (so they are not the study's own rows). See the module docstring."""
    p = config.robust_probability if probability is None else probability
    m = config.robust_samples if samples is None else samples
    s = config.scenario
    inputs = sample_inputs(
        config.tolerances, sampler=check_sampler(config.sampler), seed=config.seed, n=config.n + m, start=config.n, stop=config.n + m
    )
    nominal_row = s.row()
    col = {c: np.asarray(inputs.get(c, np.full(m, nominal_row[i])), dtype=np.float64) for i, c in enumerate(SCENARIO_COLUMNS)}
    captured, _ = capture_arrays(
        col["peg_width"] - 2 * col["peg_chamfer_width"],
        col["hole_width"] + 2 * col["hole_chamfer_width"],
        col["dx"],
        col["dy"],
        col["dyaw"],
    )
    captured_fraction = float(np.mean(captured))
    margin = max(float(np.max(_crossing_depths(col))) - crossing_depth(s.peg, s.hole), 0.0)
    v_full = s.robot.quill_full_speed
    inserted = STUDY_STATUSES.index("inserted")
    tried: list[RobustCandidate] = []

    z_check = min(crossing_depth(s.peg, s.hole) + margin + _INTO_BORE, s.insertion_depth)

    def success(v_cross: float, v_bore: float, *, whole: bool = False) -> float:
        profile, start, end = segments_profile(s, v_cross, v_bore, margin)
        evaluator = PlanEvaluator(
            s.to_toml(),
            tuple(tuple(float(x) for x in row) for row in profile.knots),  # type: ignore[misc]
            profile.phase_names,
            profile.phase_ends,
            start,
            end,
            stop_time=None if whole else profile.time_to_reach(z_check),
        )
        fraction = float(np.mean(evaluator.evaluate(inputs)["status"] == inserted))
        tried.append(RobustCandidate(v_cross, v_bore, end, fraction))
        return fraction

    def fastest(judge: float, *, which: str) -> float | None:
        lo, hi = _GENTLE * v_full, v_full

        def run(v: float) -> float:
            return success(v, _GENTLE * v_full) if which == "cross" else success(judge, v)

        if run(hi) >= p:
            return hi
        if run(lo) < p:
            hi, lo = lo, _SLOWEST * v_full
            if run(lo) < p:
                return None
        for _ in range(_STEPS):
            mid = math.sqrt(lo * hi)
            if run(mid) >= p:
                lo = mid
            else:
                hi = mid
        return lo

    failed = RobustPlan(p, False, None, math.nan, math.nan, margin, math.nan, (math.nan, math.nan), captured_fraction, m, tried)
    if not check_feasibility(s).feasible or captured_fraction < p:
        return failed
    v_cross_max = fastest(0.0, which="cross")
    if v_cross_max is None:
        return failed
    # A slower crossing leaves the arm better centred, so the bore may go faster: the fastest
    # bore speed for each of a few crossing speeds, and the pair of least cycle time.
    best: tuple[float, float, float] | None = None
    crossing_speeds = dict.fromkeys(max(v_cross_max * f, _SLOWEST * v_full) for f in _CROSSING_FRACTIONS)
    for v_cross in crossing_speeds:
        v_bore = fastest(v_cross, which="bore")
        if v_bore is not None:
            cycle = segments_profile(s, v_cross, v_bore, margin)[2]
            if best is None or cycle < best[0]:
                best = (cycle, v_cross, v_bore)
            if v_bore >= v_full:
                break  # the bore at full speed already: a slower crossing only adds time
    if best is None:
        return failed
    _, v_cross, v_bore = best
    achieved = success(v_cross, v_bore, whole=True)
    motion = _motion(s, *segments_profile(s, v_cross, v_bore, margin))
    k = round(achieved * m)
    return RobustPlan(
        p, achieved >= p, motion, v_cross, v_bore, margin, achieved, clopper_pearson(k, m), captured_fraction, m, tried
    )


def _crossing_depths(col: dict[str, NDArray[np.float64]]) -> NDArray[np.float64]:
    """Depth at which each sample's chamfer crossing ends, ``h_peg + h_hole`` (m)."""
    return np.asarray(
        col["peg_chamfer_width"] * np.tan(col["peg_chamfer_angle"])
        + col["hole_chamfer_width"] * np.tan(col["hole_chamfer_angle"]),
        dtype=np.float64,
    )
