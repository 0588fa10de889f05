"""The paper's method, made explicit (docs/method.md, "Planning"): feasibility, the step-force
response, the chamfer-crossing profile, the spliced varying-speed plan and its
constant-speed-segment form, the fastest safe constant speed, and with a wrist sensor the
touch-triggered forms -- every motion verified in the closed-loop simulation.

The package, by concern: :mod:`~peginsert.planner.results` (what a plan is),
:mod:`~peginsert.planner.feasibility` (whether any motion can work),
:mod:`~peginsert.planner.crossing` (the paper's crossing profile),
:mod:`~peginsert.planner.motions` (the unguarded programs and their command profiles),
:mod:`~peginsert.planner.touch` (the touch-triggered ones and their design),
:mod:`~peginsert.planner.unguarded_design` (the unguarded varying plan designed on a set of parts),
:mod:`~peginsert.planner.verify` (verifying and judging), :mod:`~peginsert.planner.search`
(the speed searches), :mod:`~peginsert.planner.settings` (the tunables) and
:mod:`~peginsert.planner.plan` (the planner itself).

Depth is the command's, below where the robot believes the hole's top face is (m, positive
down); speeds are quill speeds (m/s), also given as a percentage of the robot's full speed.
"""

from __future__ import annotations

from peginsert.planner.crossing import crossing_profile
from peginsert.planner.feasibility import chamfer_forces, check_feasibility, guiding_chamfer_angle, required_correction
from peginsert.planner.guard import guard_speed_limit, stop_force
from peginsert.planner.motions import (
    PHASES,
    baseline_profile,
    baseline_program,
    segments_profile,
    segments_program,
    varying_profile,
    varying_program,
)
from peginsert.planner.plan import plan_insertion, plan_touch_triggered
from peginsert.planner.results import Feasibility, Motion, Plan, Segment
from peginsert.planner.settings import SETTINGS, PlannerSettings
from peginsert.planner.touch import TOUCH_PHASES, GuardWindow, TouchDesign, design_touch_plan
from peginsert.planner.unguarded_design import VaryingDesign, design_varying_plan
from peginsert.planner.verify import RowVerdicts, verify_motion, verify_rows

__all__ = [
    "PHASES",
    "SETTINGS",
    "TOUCH_PHASES",
    "Feasibility",
    "GuardWindow",
    "Motion",
    "Plan",
    "PlannerSettings",
    "RowVerdicts",
    "Segment",
    "TouchDesign",
    "VaryingDesign",
    "baseline_profile",
    "baseline_program",
    "chamfer_forces",
    "check_feasibility",
    "crossing_profile",
    "design_touch_plan",
    "design_varying_plan",
    "guard_speed_limit",
    "guiding_chamfer_angle",
    "plan_insertion",
    "plan_touch_triggered",
    "required_correction",
    "segments_profile",
    "segments_program",
    "stop_force",
    "varying_profile",
    "varying_program",
    "verify_motion",
    "verify_rows",
]
