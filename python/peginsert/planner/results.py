"""What the planner returns: the feasibility verdict, the verified motions with their phases,
and the plan that packages them."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from peginsert.geometry import Capture
from peginsert.insertion import Insertion
from peginsert.profile import CommandProfile
from peginsert.program import Program
from peginsert.response import Response
from peginsert.scenario import Scenario
from peginsert.trigger import Command, TouchTriggered

if TYPE_CHECKING:
    from peginsert.planner.margins import Margin

__all__ = ["Feasibility", "Motion", "Plan", "Segment"]


@dataclass(frozen=True)
class Feasibility:
    """Whether any motion can insert the peg under the limit, and why not.

    Attributes
    ----------
    feasible : bool
        Captured, chamfer steep enough for the friction, and the quasi-static floor force under
        the limit.
    reason : str or None
        Why not, in words, with the amounts.
    capture : Capture
        The exact capture test and its margins.
    chamfer_angle : float
        The chamfer angle that guides the peg (rad): the hole's if chamfered, else the peg's.
    correction : ndarray, shape (3,)
        Deflection ``(dx, dy, dyaw)`` the arm must make for the peg to enter the bore, hole
        frame (m, m, rad).
    floor_wrench : ndarray, shape (3,)
        The static wrench ``(Fx, Fy, tau_z)`` on the tool that makes that deflection, hand frame
        (N, N, N m): the arm's stiffness times the correction.
    floor_forces_n : dict
        The contact forces that wrench implies on the chamfer, by kind (N).
    floor_force_n : float
        The one of the limit's kind (N). It is an estimate (it adds both sides' chamfer forces
        as if they acted at once), so when it exceeds the limit the verdict is left to the
        verifier: ``creep_peak_force_n`` is then the verified peak of a creeping constant speed
        (0.1 % of full speed), and only if that too exceeds the limit is the scenario infeasible.
    creep_peak_force_n : float
        That verified peak (N); NaN when the estimate was under the limit.
    """

    feasible: bool
    reason: str | None
    capture: Capture
    chamfer_angle: float
    correction: NDArray[np.float64]
    floor_wrench: NDArray[np.float64]
    floor_forces_n: dict[str, float]
    floor_force_n: float
    creep_peak_force_n: float = math.nan


@dataclass(frozen=True)
class Segment:
    """One phase of a motion: its span (s, profile time), depths (m), mean speed ``speed``
    (m/s; the distance over the duration, acceleration included), the largest commanded speed
    ``max_speed`` (m/s; what a speed setting programs for a constant-speed piece), both also as
    percentages of full speed, and the verified peak force of the limit's kind (N)."""

    phase: str
    start_s: float
    end_s: float
    depth_from: float
    depth_to: float
    speed: float
    speed_percent: float
    max_speed: float
    max_speed_percent: float
    peak_force_n: float


@dataclass(frozen=True)
class Motion:
    """A commanded motion and its closed-loop verification.

    Attributes
    ----------
    profile : CommandProfile
        The depth command from the start height to the final depth, as the verified case
        followed it (for a touch-triggered motion: with its reaction where the verification
        detected the touch).
    verification : Insertion
        The verifying simulation (its time axis starts at ``window_start`` of the profile).
    window_start : float
        Profile time at which the verification starts (s); before it the motion is free of
        contact and the arm at rest. For motions that stop at the stand-off it is the stop,
        where the quill is at rest on its command; otherwise the command cruises there, 1 mm
        above the stand-off, and the quill tracks it exactly.
    cycle_time_s : float
        Time from the start to the command's arrival at the final depth (s).
    peak_force_n : float
        Verified peak contact force of the scenario's limit kind (N).
    peak_by_phase_n : dict
        Verified peak of that kind per phase (N); NaN for a phase outside the window.
    peak_sensor_moment_nm : float
        Verified peak moment at the wrist sensor (N m).
    final_depth : float
        Where the tip ended (m).
    safe : bool
        Verified: under the force (and moment) limit, ran to the end, reached the final depth.
    segments : list of Segment
        The phases with their depths, speeds and peaks.
    command : CommandProfile or TouchTriggered or None
        What the quill is commanded: a touch-triggered command (guarded move and post-touch
        profile), or None when it is ``profile`` itself.
    program : Program or None
        The controller program that runs it (:mod:`peginsert.program`): its exports write this,
        and its command is the one verified.
    react_time : float
        Profile time at which the controller reacted to the detected touch (s; NaN if none).
    verified_dt : float
        The step of the verification (s): the scenario's, or a fraction of it where the peak
        came within ``SETTINGS.converge_band`` of the limit (NaN: not recorded).
    """

    profile: CommandProfile
    verification: Insertion
    window_start: float
    cycle_time_s: float
    peak_force_n: float
    peak_by_phase_n: dict[str, float]
    peak_sensor_moment_nm: float
    final_depth: float
    safe: bool
    segments: list[Segment] = field(default_factory=list)
    command: TouchTriggered | None = None
    program: Program | None = None
    react_time: float = math.nan
    verified_dt: float = math.nan

    @property
    def touch_triggered(self) -> bool:
        """Whether the motion reacts to the wrist sensor."""
        return self.command is not None

    @property
    def commanded(self) -> Command:
        """The command a controller runs: the touch-triggered one, or the profile."""
        return self.profile if self.command is None else self.command

    @property
    def detect_time(self) -> float:
        """Profile time of the sensor sample that detected the touch (s; NaN if none)."""
        return self.window_start + self.verification.detect_time

    @property
    def detect_force_n(self) -> float:
        """The resultant contact force at the detecting sample (N, from the verification's
        samples; NaN if no touch was detected)."""
        v = self.verification
        if not (math.isfinite(v.detect_time) and v.t.size):
            return math.nan
        return float(np.interp(v.detect_time, v.t, np.linalg.norm(v.force_hand, axis=1)))


@dataclass(frozen=True)
class Plan:
    """The result of :func:`plan_insertion`.

    Attributes
    ----------
    scenario : Scenario
    feasibility : Feasibility
    response : Response or None
        The arm's response to the step wrench at the insertion pose (the paper's Fig. 3).
    step_wrench : ndarray or None, shape (3,)
        That wrench, hand frame (N, N, N m): the largest the limit allows toward the hole centre.
    crossing : tuple of ndarray or None
        ``(t, depth)``: the chamfer-crossing profile from the response's lower envelope (s, m).
    varying : Motion or None
        The varying-speed plan: full-speed approach, stop at the stand-off, touch, the crossing
        profile, the bore at the fastest safe speed. With a wrist sensor, touch-triggered: the
        approach, a guarded descent, and from the detected touch on a force-margin crossing
        profile and the bore.
    segments : Motion or None
        The same plan with constant-speed pieces (speed percentages, as a V+ program sets them);
        with a sensor, touch-triggered too.
    baseline : Motion or None
        The fastest safe constant speed over the whole motion.
    not_run : str or None
        When no motion verified safe because the verifying simulation could not run (a step that
        resolves nothing, a divergence): why, and what to change.
    margins : dict of str to Margin or None
        The recommended motion's margins on the contact stiffness and the friction coefficient
        (:mod:`peginsert.planner.margins`); None without a safe motion.
    """

    scenario: Scenario
    feasibility: Feasibility
    response: Response | None = None
    step_wrench: NDArray[np.float64] | None = None
    crossing: tuple[NDArray[np.float64], NDArray[np.float64]] | None = None
    varying: Motion | None = None
    segments: Motion | None = None
    baseline: Motion | None = None
    not_run: str | None = None
    margins: dict[str, Margin] | None = None

    @property
    def recommended_form(self) -> str | None:
        """Which motion to use: the fastest that verified safe, ``"varying"``, ``"segments"`` or
        ``"baseline"`` (the constant speed: under a limit loose enough, nothing is faster than
        full speed all the way); None if nothing is. A tie goes to the earlier of that order."""
        forms = (("varying", self.varying), ("segments", self.segments), ("baseline", self.baseline))
        safe = [(m.cycle_time_s, i, name) for i, (name, m) in enumerate(forms) if m is not None and m.safe]
        return min(safe)[2] if safe else None

    @property
    def recommended(self) -> Motion | None:
        """The motion of :attr:`recommended_form`."""
        form = self.recommended_form
        return None if form is None else getattr(self, form)

    @property
    def ok(self) -> bool:
        """True when a verified safe motion exists."""
        return self.recommended is not None

    @property
    def speedup(self) -> float:
        """Baseline cycle time over the recommended motion's (NaN without both)."""
        best = self.recommended
        if best is None or self.baseline is None:
            return math.nan
        return self.baseline.cycle_time_s / best.cycle_time_s

    @property
    def _only_baseline(self) -> bool:
        return not any(m is not None and m.safe for m in (self.varying, self.segments))

    @property
    def verdict(self) -> str:
        """One line: what the planner concluded."""
        s = self.scenario
        if not self.feasibility.feasible:
            return f"INFEASIBLE: {self.feasibility.reason}"
        best = self.recommended
        if best is None:
            if self.not_run is not None:
                return f"NO SAFE PLAN: the verifying simulation did not run: {self.not_run}"
            return "NO SAFE PLAN: the verified motions exceed the limit or do not reach the final depth"
        name = {
            "varying": "the varying-speed plan",
            "segments": "the constant-speed-segment plan",
            "baseline": "only the safe constant speed" if self._only_baseline else "the constant-speed plan",
        }[self.recommended_form or "baseline"]
        if best.touch_triggered:
            name = name.replace("the ", "the touch-triggered ", 1)
        base = (
            ""
            if self.baseline is None or best is self.baseline
            else f", {self.speedup:.1f}x faster than the safe constant speed"
        )
        return (
            f"SAFE on the nominal part: {name} inserts in {best.cycle_time_s:.3f} s with a verified peak "
            f"{s.force_limit_kind} force of {best.peak_force_n:.1f} N (limit {s.force_limit:g} N){base}"
            f"{self._thin_margins()}"
        )

    def _thin_margins(self) -> str:
        """The verdict's warning for margins under ``SETTINGS.margin_warn_factor``."""
        from peginsert.planner.settings import SETTINGS

        thin = [
            f"the {m.name} (safe only from {m.factors_text()} the assumed value)"
            for m in (self.margins or {}).values()
            if not m.factor >= SETTINGS.margin_warn_factor
        ]
        return f"; THIN MARGIN on {' and '.join(thin)}" if thin else ""
