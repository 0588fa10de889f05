"""The robust plans: for each form of plan, the fastest that inserts under the force limit with
at least a requested probability over the tolerance population, designed on one sample of the
population and judged on another (docs/method.md, "The robust plans").

The forms, side by side:

- ``touch_varying``: touch-triggered, the post-touch crossing's speed following the force margin
  the design parts leave along their descent (:func:`~peginsert.planner.touch.design_touch_plan`);
- ``touch_segments``: touch-triggered, one constant crossing speed after the touch;
- ``segments``: unguarded constant-speed segments (100 % to the population's stand-off, one
  crossing speed through the deepest chamfer end, one bore speed), for a robot without a sensor;
- ``constant``: the robust safe constant speed, one speed over the whole motion.

Each is designed on ``robust_samples`` parts drawn from the study's tolerances at indices from
``n`` on (never the study's own rows), demanding the requested probability plus 1.64 binomial
standard errors of the design sample, so that a plan that just meets it there meets the request
on new parts with about 95 % confidence; then every form is judged on the same held-out rows,
the study's first ``robust_heldout`` rows, with the Clopper-Pearson interval of its success. The
recommendation is the fastest form *certified* at the request, the lower end of that interval at
least the request; both samples grow with a high request (:mod:`peginsert.study.certify`).

A request the study's rows are too few to certify (:func:`~peginsert.study.certify.needs_rare_estimate`: above 99.889 % at
the default ``n``) is certified instead by each form's failure rate estimated by importance
sampling over the population (:mod:`peginsert.study.rare`): the upper end of its interval at
most ``1 - p``. Its designs are then sequential: on ``robust_samples`` design parts demanding
every captured one, the rate estimated, and while it does not certify, on twice as many, up to
:attr:`~peginsert.study.rare.RareEventSettings.design_parts`: the estimate, not the design
sample, shows the rate.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from peginsert._json import finite_or_none
from peginsert.geometry import capture_arrays
from peginsert.insertion import SCENARIO_COLUMNS
from peginsert.plan_file import FORMS, ROBUST_FORMS
from peginsert.planner import (
    SETTINGS,
    GuardWindow,
    baseline_profile,
    baseline_program,
    check_feasibility,
    design_touch_plan,
    design_varying_plan,
    segments_profile,
    segments_program,
)
from peginsert.planner.search import fastest_meeting
from peginsert.planner.verify import verify_rows
from peginsert.program import Program
from peginsert.scenario import Scenario
from peginsert.study.certify import (
    HELDOUT_CONFIDENCE,
    design_size,
    design_target,
    heldout_size,
    needs_rare_estimate,
    parts_to_certify,
)
from peginsert.study.config import StudyConfig
from peginsert.study.judgement import Judgement, first_level_of, heldout_normals, heldout_rows, judge_evaluator
from peginsert.study.plan_evaluator import PlanEvaluator, scenario_rows_of
from peginsert.study.rare import (
    FailureEstimate,
    PopulationSample,
    RareEventSettings,
    estimate_failure,
    plan_severity,
)
from peginsert.study.sampling import case_keys, check_sampler, derived_generator, sample_inputs
from peginsert.trigger import Command, TouchTriggered

__all__ = [
    "FORM_NAMES",
    "ROBUST_FORMS",
    "RobustForms",
    "RobustPlan",
    "find_robust_plans",
    "form_evaluator",
    "judged_until",
    "rare_design_sizes",
]

#: How reports name each robust form, in the order they are reported (the table is
#: :data:`peginsert.plan_file.FORMS`).
FORM_NAMES: dict[str, str] = {f: FORMS[f] for f in ROBUST_FORMS}
#: What of the slow constant-speed form is judged (see ``constant_depth_into_bore``).
_CONSTANT_JUDGED = f"the chamfer crossing and {1e3 * SETTINGS.constant_depth_into_bore:g} mm of the bore"


@dataclass(frozen=True)
class RobustPlan:
    """One robust form: its plan, its design and its judgement on held-out parts.

    Attributes
    ----------
    form : str
        One of :data:`ROBUST_FORMS`.
    achieved : bool
        A plan met the design target on the design sample (then it was judged on the held-out
        rows).
    reason : str or None
        Why not, in words.
    command : CommandProfile or TouchTriggered or None
        The plan's command.
    window_start : float
        Profile time from which it is simulated (s).
    cycle_time_s : float
        Its cycle time (s): for a touch-triggered plan the latest, a touch at the end of its
        armed window; NaN without a plan.
    parameters : dict of str to float
        What was designed (m/s, m/s per N, m): guard, crossing and bore speeds, the margin gain,
        the stand-off.
    design_samples : int
        Parts in the design sample.
    design_success : float
        Its success fraction there.
    heldout_samples : int
        Held-out rows judged.
    heldout_success : float
        Its success fraction on them (NaN without a plan).
    heldout_ci : (float, float)
        Clopper-Pearson 95 % interval of that fraction; its lower end is what certifies the form
        (:attr:`lower_bound`, :meth:`certifies`).
    peak_force_p99_n : float
        99th percentile of the peak force over the held-out rows that ran (N).
    cycle_time_p50_s : float
        Median cycle time of the held-out parts it inserted (s).
    judged : str
        What of the motion the judgement covers.
    tried : list of (str, float, float)
        The design's candidates: what was searched, its value, the design success (NaN where
        only the parts in doubt were simulated).
    program : Program or None
        The controller program of ``command``: what an export writes.
    """

    form: str
    achieved: bool
    reason: str | None
    command: Command | None
    window_start: float
    cycle_time_s: float
    parameters: dict[str, float]
    design_samples: int
    design_success: float
    heldout_samples: int = 0
    heldout_success: float = math.nan
    heldout_ci: tuple[float, float] = (math.nan, math.nan)
    peak_force_p99_n: float = math.nan
    cycle_time_p50_s: float = math.nan
    judged: str = "the whole motion"
    tried: list[tuple[str, float, float]] = field(default_factory=list)
    program: Program | None = None
    rare: FailureEstimate | None = None

    @property
    def lower_bound(self) -> float:
        """The lower end of the held-out success's interval (NaN without a judgement)."""
        return self.heldout_ci[0]

    def certifies(self, probability: float) -> bool:
        """Whether the plan is shown to insert at least ``probability``: with a rare-event
        estimate (a request the held-out rows are too few for), the upper end of its failure
        interval at most ``1 - probability``; otherwise the held-out interval's lower end at
        least ``probability`` (the point estimate alone shows neither)."""
        if not self.achieved:
            return False
        if self.rare is not None:
            return self.rare.certifies(probability)
        return self.lower_bound >= probability

    @property
    def certified_by(self) -> str | None:
        """What certifies the plan: ``"rare-event estimate"`` or ``"held-out rows"`` (None
        without a plan)."""
        if not self.achieved:
            return None
        return "rare-event estimate" if self.rare is not None else "held-out rows"

    def to_dict(self) -> dict[str, Any]:
        """Plain data (NaN as None)."""
        return {
            "form": self.form,
            "name": FORM_NAMES[self.form],
            "achieved": self.achieved,
            "reason": self.reason,
            "cycle_time_s": finite_or_none(self.cycle_time_s),
            "success_probability": finite_or_none(self.heldout_success),
            "success_ci": [finite_or_none(v) for v in self.heldout_ci],
            "lower_bound": finite_or_none(self.lower_bound),
            "peak_force_p99_n": finite_or_none(self.peak_force_p99_n),
            "cycle_time_p50_s": finite_or_none(self.cycle_time_p50_s),
            "design_samples": self.design_samples,
            "design_success": finite_or_none(self.design_success),
            "heldout_samples": self.heldout_samples,
            "judged": self.judged,
            "parameters": {k: finite_or_none(v) for k, v in self.parameters.items()},
            "candidates": [
                {"searched": w, "value": finite_or_none(v), "design_success": finite_or_none(f)}
                for w, v, f in self.tried
            ],
            "certified_by": self.certified_by,
            "rare_event": None if self.rare is None else self.rare.to_dict(),
        }


@dataclass(frozen=True)
class RobustForms:
    """The result of :func:`find_robust_plans`.

    Attributes
    ----------
    probability : float
        The requested success probability.
    design_target : float
        What the designs demanded of the design sample (see the module docstring).
    capture_probability : float
        The design sample's fraction captured: no plan does better.
    forms : dict of str to RobustPlan
        Each form of :data:`ROBUST_FORMS` asked for.
    design_rows, heldout_rows : (int, int)
        The study indices ``[start, stop)`` of the design sample and of the held-out rows:
        disjoint, the held-out rows being the study's own first rows.
    """

    probability: float
    design_target: float
    capture_probability: float
    forms: dict[str, RobustPlan]
    design_rows: tuple[int, int] = (0, 0)
    heldout_rows: tuple[int, int] = (0, 0)

    @property
    def recommended(self) -> RobustPlan | None:
        """The fastest form certified at the request (:meth:`RobustPlan.certifies`: the lower end
        of its held-out interval at least ``probability``); None if none is."""
        ok = [f for f in self.forms.values() if f.certifies(self.probability)]
        return min(ok, key=lambda f: f.cycle_time_s) if ok else None

    def parts_to_certify(self, form: str) -> int | None:
        """Held-out parts that would certify ``form`` at its observed success rate (None: that
        rate does not exceed the request, or the form has no plan)."""
        f = self.forms[form]
        return parts_to_certify(f.heldout_success, self.probability) if f.achieved else None

    @property
    def speedup(self) -> float:
        """The robust constant speed's cycle time over the recommended form's (NaN without
        both): the method's speed-up on real parts."""
        best, base = self.recommended, self.forms.get("constant")
        if best is None or base is None or not base.achieved:
            return math.nan
        return base.cycle_time_s / best.cycle_time_s

    def to_dict(self) -> dict[str, Any]:
        """Plain data: the request, the capture bound, the recommended form and every form."""
        best = self.recommended
        return {
            "probability": self.probability,
            "design_target": self.design_target,
            "capture_probability": self.capture_probability,
            "recommended": None if best is None else best.form,
            "speedup": finite_or_none(self.speedup),
            "design_rows": list(self.design_rows),
            "heldout_rows": list(self.heldout_rows),
            "confidence": HELDOUT_CONFIDENCE,
            "forms": [
                {
                    **f.to_dict(),
                    "certified": f.certifies(self.probability),
                    "parts_to_certify": self.parts_to_certify(f.form),
                }
                for f in self.forms.values()
            ],
        }


def find_robust_plans(
    config: StudyConfig,
    *,
    probability: float | None = None,
    forms: Sequence[str] | None = None,
    threads: int | None = None,
    rare_settings: RareEventSettings | None = None,
) -> RobustForms:
    """Every robust form of ``forms`` for the study ``config`` (see the module docstring):
    designed on ``config.robust_samples`` parts drawn at indices from ``config.n`` on, judged on
    the study's first ``min(config.n, config.robust_heldout)`` rows, each grown for a high request
    (:func:`~peginsert.study.certify.design_size`, :func:`~peginsert.study.certify.heldout_size`).
    The touch-triggered forms use the study's sensor (``config.sensor``); without one they are
    reported as not available. ``forms`` defaults to the study's ``robust_forms``. Where the
    held-out rows are too few to certify the request (:func:`~peginsert.study.certify.needs_rare_estimate`), each form's
    failure rate is estimated by importance sampling (:func:`~peginsert.study.rare.estimate_failure`,
    ``rare_settings``, default the study's ``config.rare``), and that estimate certifies it."""
    rare_settings = config.rare if rare_settings is None else rare_settings
    p = config.robust_probability if probability is None else probability
    forms = config.robust_forms if forms is None else forms
    s = config.scenario
    # Too few rows to certify the request plainly (the study's n caps them): each form's rate is
    # estimated by importance sampling instead, and the design demands every captured part of a
    # design sample of at most rare_settings.design_parts.
    rare = needs_rare_estimate(config, p)
    m = (
        min(design_size(config, p), max(config.robust_samples, rare_settings.design_parts))
        if rare
        else design_size(config, p)
    )
    sampler = check_sampler(config.sampler)
    inputs = sample_inputs(
        config.tolerances, sampler=sampler, seed=config.seed, n=config.n + m, start=config.n, stop=config.n + m
    )
    rows = scenario_rows_of(s, inputs)
    keys = case_keys(config.seed, config.n, config.n + m)
    captured = _captured(rows)
    capture = float(np.mean(captured))
    h = heldout_size(config, p)
    target = capture if rare else design_target(p, m, h)
    rows_c, keys_c = rows[captured], keys[captured]
    # The designs run on the captured parts: the fraction they must insert of those.
    target_c = 1.0 if rare else target * m / max(int(captured.sum()), 1)
    held_inputs, held_keys = heldout_rows(config, h)
    held_normals = heldout_normals(config, h) if rare else np.empty((h, 0))
    feasible = check_feasibility(s)
    out: dict[str, RobustPlan] = {}
    floors: dict[int, float] = {}  # a sequential segments design's crossing speed, by design size
    # The segments form first: its crossing speed is the varying form's floor.
    for form in sorted(forms, key=lambda f: f != "segments"):
        if form not in FORM_NAMES:
            raise ValueError(form)
        if not feasible.feasible:
            out[form] = _failed(form, m, f"the nominal scenario is infeasible: {feasible.reason}")
        elif target_c > 1.0 or (rare and capture < p):
            out[form] = _failed(form, m, f"capture alone allows {100 * capture:.2f} % of the design sample")
        else:
            seg = out.get("segments")
            floor = seg.parameters.get("crossing_speed_mps") if seg is not None and seg.achieved else None
            if rare:
                out[form] = _design_until_certified(
                    form,
                    config,
                    p,
                    (rows, keys, captured),
                    (held_inputs, held_keys, held_normals),
                    threads,
                    floors,
                    rare_settings,
                )
            else:
                plan = _design(form, config, rows_c, keys_c, target_c, m, threads, floor)
                out[form] = _judge(plan, config, held_inputs, held_keys, threads) if plan.achieved else plan
    ordered = {f: out[f] for f in forms}
    return RobustForms(p, target, capture, ordered, (config.n, config.n + m), (0, h))


def _design(
    form: str,
    config: StudyConfig,
    rows: NDArray[np.float64],
    keys: NDArray[np.uint64],
    target: float,
    m: int,
    threads: int | None,
    floor: float | None = None,
) -> RobustPlan:
    s = config.scenario
    if form == "varying":
        return _design_varying(s, rows, keys, target, m, threads, floor)
    if form.startswith("touch_"):
        sensor = config.sensor if config.sensor is not None else s.sensor
        if sensor is None:
            return _failed(form, m, "no wrist sensor: give the study a [sensor] table")
        st = s.replace(sensor=sensor)
        d = design_touch_plan(st, rows, keys, target, form=form.removeprefix("touch_"), threads=threads)
        params = {
            "guard_speed_mps": d.guard_speed,
            "standoff_depth_m": d.window.standoff_depth,
            "no_touch_depth_m": d.window.no_touch_depth,
            "descent_m": d.window.descent,
            "margin_gain_mps_per_n": d.gain,
            "crossing_speed_mps": d.crossing_speed,
            "bore_speed_mps": d.bore_speed,
        }
        if d.command is None:
            return _failed(form, m, "no candidate met the design target", params, d.tried)
        return _achieved(
            form, d.command, d.window_start, d.cycle_time_s, params, m, d.success, rows, d.tried, d.program
        )
    return _design_unguarded(form, s, rows, keys, target, m, threads)


def _design_varying(
    s: Scenario,
    rows: NDArray[np.float64],
    keys: NDArray[np.uint64],
    target: float,
    m: int,
    threads: int | None,
    floor: float | None,
) -> RobustPlan:
    """The unguarded varying form (:func:`~peginsert.planner.unguarded_design.design_varying_plan`),
    its floor the segments form's crossing speed when that was designed."""
    d = design_varying_plan(s, rows, keys, target, floor=floor, threads=threads)
    params = {
        "standoff_depth_m": d.window.standoff_depth,
        "bore_entry_depth_m": d.window.bore_entry_depth,
        "floor_speed_mps": d.floor_speed,
        "margin_gain_mps_per_n": d.gain,
        "slowest_crossing_speed_mps": min(d.crossing_speeds, default=math.nan),
        "fastest_crossing_speed_mps": max(d.crossing_speeds, default=math.nan),
        "bore_speed_mps": d.bore_speed,
    }
    if d.command is None:
        return _failed("varying", m, "no margin gain met the design target", params, d.tried)
    return _achieved(
        "varying", d.command, d.window_start, d.cycle_time_s, params, m, d.success, rows, d.tried, d.program
    )


def _achieved(
    form: str,
    command: Command,
    window_start: float,
    cycle_time_s: float,
    params: dict[str, float],
    m: int,
    success_of_captured: float,
    rows: NDArray[np.float64],
    tried: list[tuple[str, float, float]],
    program: Program | None,
    judged: str = "the whole motion",
) -> RobustPlan:
    """A designed form, before its judgement: its design success as a fraction of all ``m``
    design parts (the search ran on the captured ones, ``rows``)."""
    fraction = success_of_captured * len(rows) / m
    return RobustPlan(
        form,
        True,
        None,
        command,
        window_start,
        cycle_time_s,
        params,
        m,
        fraction,
        judged=judged,
        tried=tried,
        program=program,
    )


def _design_unguarded(
    form: str,
    s: Scenario,
    rows: NDArray[np.float64],
    keys: NDArray[np.uint64],
    target: float,
    m: int,
    threads: int | None,
) -> RobustPlan:
    """The unguarded forms: the stand-off from the population's earliest contact; the segments'
    crossing speed held through its deepest crossing end, then the bore speed; or one constant
    speed, judged to 2 mm into the bore."""
    window = GuardWindow.of_rows(s, rows)
    v_full = s.robot.quill_full_speed
    gentle = SETTINGS.gentle_fraction * v_full
    slowest = SETTINGS.slowest_fraction * v_full
    # The crossing runs to the bore entry: the deepest crossing end and the quill's compression
    # (the command leads the peg), so that no part is still on its chamfer when the bore speeds up.
    margin = max(window.bore_entry_depth - s.crossing_end, 0.0)
    tried: list[tuple[str, float, float]] = []

    def run(
        what: str, value: float, built: tuple[Command, float, float], idx: NDArray[np.intp] | None, whole: bool
    ) -> NDArray[np.bool_]:
        profile, start, end = built
        stop = None if whole else _judged_until(s, profile, window.crossing_end_depth, what)
        sel = slice(None) if idx is None else idx
        ok = verify_rows(
            s, rows[sel], keys[sel], profile, start, end, stop_time=stop, abort=True, threads=threads
        ).inserted
        tried.append((what, value, float(np.mean(ok)) if idx is None else math.nan))
        return ok

    if form == "segments":
        params: dict[str, float] = {"standoff_depth_m": window.standoff_depth, "crossing_margin_m": margin}

        def seg(vc: float, vb: float) -> tuple[Command, float, float]:
            return segments_profile(s, vc, vb, margin, standoff_depth=window.standoff_depth)

        cross = fastest_meeting(
            lambda v, idx: run("crossing speed", v, seg(v, gentle), idx, False), len(rows), slowest, v_full, target
        )
        if cross is None:
            return _failed(form, m, "no crossing speed met the design target", params, tried)
        vc = cross[0]
        bore = fastest_meeting(lambda v, idx: run("bore", v, seg(vc, v), idx, True), len(rows), gentle, v_full, target)
        if bore is None:
            return _failed(form, m, "no bore speed met the design target", params, tried)
        program = segments_program(s, vc, bore[0], margin, standoff_depth=window.standoff_depth)
        params |= {"crossing_speed_mps": program.moves[1].speed, "bore_speed_mps": program.moves[-1].speed}
        command, start, end = seg(vc, bore[0])
        return _achieved(form, command, start, end, params, m, bore[1], rows, tried, program)

    params = {"standoff_depth_m": window.standoff_depth, "crossing_end_m": window.crossing_end_depth}

    def base(v: float) -> tuple[Command, float, float]:
        # At a constant speed the quill tracks its command exactly: the parts are simulated from
        # the stand-off, above every contact, not through the air before it.
        return baseline_profile(s, v, standoff_depth=window.standoff_depth, crossing_end=window.crossing_end_depth)

    found = fastest_meeting(lambda v, idx: run("speed", v, base(v), idx, False), len(rows), slowest, v_full, target)
    if found is None:
        return _failed(form, m, "no constant speed met the design target", params, tried, judged=_CONSTANT_JUDGED)
    program = baseline_program(
        s, found[0], standoff_depth=window.standoff_depth, crossing_end=window.crossing_end_depth
    )
    params["speed_mps"] = program.moves[0].speed
    command, start, end = base(found[0])
    return _achieved(form, command, start, end, params, m, found[1], rows, tried, program, _CONSTANT_JUDGED)


def _judge(
    plan: RobustPlan,
    config: StudyConfig,
    inputs: dict[str, NDArray[np.float64]],
    keys: NDArray[np.uint64],
    threads: int | None,
) -> RobustPlan:
    """The plan judged on the held-out rows by the study's own evaluator (:func:`form_evaluator`)."""
    return _with_judgement(plan, _judgement(plan, config, inputs, keys, threads))


def _judgement(
    plan: RobustPlan,
    config: StudyConfig,
    inputs: dict[str, NDArray[np.float64]],
    keys: NDArray[np.uint64],
    threads: int | None,
) -> Judgement:
    """The plan's :class:`~peginsert.study.judgement.Judgement` on the parts ``inputs``."""
    return judge_evaluator(form_evaluator(plan, config, threads), inputs, keys)


def _with_judgement(plan: RobustPlan, j: Judgement) -> RobustPlan:
    """The plan with its held-out judgement's figures."""
    return dataclasses.replace(
        plan,
        heldout_samples=j.n,
        heldout_success=j.success,
        heldout_ci=j.ci,
        peak_force_p99_n=j.peak_force_p99_n,
        cycle_time_p50_s=j.cycle_time_p50_s,
    )


def form_evaluator(plan: RobustPlan, config: StudyConfig, threads: int | None = None) -> PlanEvaluator:
    """The study's evaluator of an achieved form's command, as its judgement runs it (the
    study's sensor for a touch-triggered form, ``judged_until``)."""
    s = config.scenario
    sensor = config.sensor if config.sensor is not None else s.sensor
    assert plan.command is not None
    return PlanEvaluator.of_command(
        s.replace(sensor=sensor) if plan.form.startswith("touch_") else s,
        plan.command,
        plan.window_start,
        plan.cycle_time_s,
        threads=threads,
        stop_time=judged_until(plan, s),
    )


def rare_design_sizes(config: StudyConfig, largest: int, probability: float | None = None) -> list[int]:
    """The design samples a form is grown through where the rare-event estimate certifies it:
    from ``robust_samples``, doubled while below ``largest``, then ``largest``; the sizes at
    which the request allows fewer than half a failure (``m < 0.5 / (1 - p)``) skipped, as a
    design that passes all of so few parts is rarely certified (at 99.99 % the sequence starts
    at 4,096: measured, the 1,024- and 2,048-part rounds certified no form and doubled the
    run)."""
    p = config.robust_probability if probability is None else probability
    sizes = []
    k = config.robust_samples
    while k < largest:
        if p <= 0.0 or p >= 1.0 or k * (1.0 - p) >= 0.5:
            sizes.append(k)
        k *= 2
    return [*sizes, largest]


def _design_until_certified(
    form: str,
    config: StudyConfig,
    probability: float,
    design: tuple[NDArray[np.float64], NDArray[np.uint64], NDArray[np.bool_]],
    held: tuple[dict[str, NDArray[np.float64]], NDArray[np.uint64], NDArray[np.float64]],
    threads: int | None,
    floors: dict[int, float],
    settings: RareEventSettings,
) -> RobustPlan:
    """The form designed sequentially where the rare-event estimate certifies it: on the first
    :func:`rare_design_sizes` parts of the design sample (nested), demanding every captured one,
    judged and its failure rate estimated; while that estimate does not certify the request, on
    twice as many (a larger sample is a more demanding design, so a slower plan). The segments
    form leaves its crossing speed at each size in ``floors``; the varying form's floor is the one
    of its own size (a speed known to meet the target on those parts), else none. Held to that
    floor and not certified, the varying form is designed once more on the same parts without it
    (slower where the parts need it) before a larger sample (docs/method.md, "Rare failure
    rates", has the default study's case). Its estimate reuses the size's draw, so ``verify
    --study`` reproduces either from the form and the design size. ``held`` is the held-out
    rows' inputs, keys and standard-normal coordinates: their judgement is the estimate's first
    level (:class:`~peginsert.study.rare.PopulationSample`)."""
    rows, keys, captured = design

    def judged(plan: RobustPlan) -> RobustPlan:
        """The design judged on the held-out rows, its failure rate estimated from them on."""
        return _estimate_rare(*_judge_held(plan, config, held, threads), config, probability, threads, settings)

    plan = _failed(form, 0, "no design sample")
    for size in rare_design_sizes(config, rows.shape[0], probability):
        c = captured[:size]
        parts = (rows[:size][c], keys[:size][c])
        floor = floors.get(size)
        plan = _design(form, config, *parts, 1.0, size, threads, floor)
        if not plan.achieved:
            return plan
        if form == "segments":
            floors[size] = plan.parameters["crossing_speed_mps"]
        plan = judged(plan)
        if plan.certifies(probability):
            break
        if floor is not None:
            free = _design(form, config, *parts, 1.0, size, threads, None)
            if free.achieved:
                free = judged(free)
                if free.certifies(probability):
                    return free
    return plan


def _judge_held(
    plan: RobustPlan,
    config: StudyConfig,
    held: tuple[dict[str, NDArray[np.float64]], NDArray[np.uint64], NDArray[np.float64]],
    threads: int | None,
) -> tuple[RobustPlan, PopulationSample | None]:
    """:func:`_judge` on the held-out rows ``held`` (inputs, keys, standard-normal coordinates),
    and that judgement as a rare-event estimate's first level."""
    inputs, keys, normals = held
    j = _judgement(plan, config, inputs, keys, threads)
    return _with_judgement(plan, j), first_level_of(j, normals, config.scenario.force_limit)


def _estimate_rare(
    plan: RobustPlan,
    first_level: PopulationSample | None,
    config: StudyConfig,
    probability: float,
    threads: int | None,
    settings: RareEventSettings,
) -> RobustPlan:
    """The form with its failure rate estimated by importance sampling over the study's
    population, from ``first_level`` (its judgement on the held-out rows) on, deciding whether
    it fails at most ``1 - probability`` (the estimate's ``target``); its randomness
    derived from the study's seed, the form and its design size (each round of a sequential
    design draws afresh)."""
    severity = plan_severity(form_evaluator(plan, config, threads), config.scenario.force_limit)
    rng = derived_generator(config.seed, "rare-event", plan.form, plan.design_samples)
    estimate = estimate_failure(
        severity, config.tolerances, rng=rng, settings=settings, first_level=first_level, target=1.0 - probability
    )
    return dataclasses.replace(plan, rare=estimate)


def judged_until(plan: RobustPlan, s: Scenario) -> float | None:
    """Profile time until which a robust form is judged (s): the constant speed's
    ``constant_depth_into_bore`` past the deepest crossing end; None (the whole motion) for the
    other forms."""
    if plan.form != "constant" or plan.command is None:
        return None
    return _judged_until(s, plan.command, plan.parameters["crossing_end_m"], "speed")


def _judged_until(s: Scenario, profile: Command, crossing_end: float, what: str) -> float:
    """Profile time until which an unguarded candidate is judged: a segments crossing speed
    where its crossing piece ends; a constant speed ``constant_depth_into_bore`` past the deepest
    crossing end ``crossing_end`` (m)."""
    assert not isinstance(profile, TouchTriggered)
    if what == "crossing speed":
        return profile.phase_ends[profile.phase_names.index("chamfer")]
    return profile.time_to_reach(min(crossing_end + SETTINGS.constant_depth_into_bore, s.insertion_depth))


def _failed(
    form: str,
    m: int,
    reason: str,
    params: dict[str, float] | None = None,
    tried: list[tuple[str, float, float]] | None = None,
    judged: str = "the whole motion",
) -> RobustPlan:
    return RobustPlan(
        form, False, reason, None, math.nan, math.nan, params or {}, m, math.nan, judged=judged, tried=tried or []
    )


def _captured(rows: NDArray[np.float64]) -> NDArray[np.bool_]:
    c = {name: rows[:, i] for i, name in enumerate(SCENARIO_COLUMNS)}
    captured, _ = capture_arrays(
        c["peg_width"] - 2 * c["peg_chamfer_width"],
        c["hole_width"] + 2 * c["hole_chamfer_width"],
        c["dx"],
        c["dy"],
        c["dyaw"],
    )
    return captured
