"""peginsert: how fast can this robot insert this part without damaging it?

The workflow starts here: a :class:`Scenario` (the robot, the parts, the misalignment, the
sensor; ``Scenario.default()`` or ``Scenario.from_toml(path)``) is planned by
:func:`plan_insertion` into a :class:`Plan`, and a Monte Carlo study of a plan over a
:class:`ToleranceSpec` is :func:`run_study` with a :class:`PlanEvaluator` (a whole study as
``peginsert study`` runs it is a :class:`StudyConfig`, run end to end by
:func:`peginsert.study.run` into a :class:`StudyReport`). The geometry, the robot and its
step-force response are exported too.

The study's and the identification's names are imported on first use (they pull in pyarrow
and scipy), so ``import peginsert`` and the command line stay quick to start.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

from peginsert._core import __version__
from peginsert.errors import (
    ConfigError,
    ParameterError,
    PeginsertError,
    ShapeError,
    SingularPoseError,
)
from peginsert.geometry import (
    Capture,
    Hole,
    Misalignment,
    Peg,
    bore_entry,
    capture,
    chamfer_depth,
    clearance,
    crossing_depth,
    depth_increment,
    dominant_offset,
    reduce_yaw,
    yaw_depth,
    yaw_depth_increment,
    yaw_factor,
)
from peginsert.planner.plan import plan_insertion
from peginsert.planner.results import Plan
from peginsert.response import (
    Response,
    ResponseBatch,
    simulate_response,
    simulate_response_batch,
)
from peginsert.robot import Scara
from peginsert.robots import RobotEntry
from peginsert.scenario import Scenario
from peginsert.status import Status
from peginsert.urdf import robot_from_urdf

if TYPE_CHECKING:
    from peginsert.identify.report import (
        IdentificationReport,
        ParameterEstimate,
    )
    from peginsert.study.config import StudyConfig
    from peginsert.study.contributors import contributors_of
    from peginsert.study.plan_evaluator import PlanEvaluator
    from peginsert.study.robust import find_robust_plans
    from peginsert.study.runner import (
        StudyResult,
        run_study,
    )
    from peginsert.study.tolerances import (
        Tolerance,
        ToleranceSpec,
    )
    from peginsert.study.workflow import StudyReport
    from peginsert.study.worst_case import find_worst_case

_LAZY = {
    "IdentificationReport": "peginsert.identify.report",
    "ParameterEstimate": "peginsert.identify.report",
    "PlanEvaluator": "peginsert.study.plan_evaluator",
    "StudyConfig": "peginsert.study.config",
    "StudyReport": "peginsert.study.workflow",
    "StudyResult": "peginsert.study.runner",
    "Tolerance": "peginsert.study.tolerances",
    "ToleranceSpec": "peginsert.study.tolerances",
    "contributors_of": "peginsert.study.contributors",
    "find_robust_plans": "peginsert.study.robust",
    "find_worst_case": "peginsert.study.worst_case",
    "run_study": "peginsert.study.runner",
}
"""The names imported on first use, by the module that defines each (the imports under
``TYPE_CHECKING`` above state the same for type checkers; a test checks they agree)."""

__all__ = [
    "Capture",
    "ConfigError",
    "Hole",
    "IdentificationReport",
    "Misalignment",
    "ParameterError",
    "ParameterEstimate",
    "Peg",
    "PeginsertError",
    "Plan",
    "PlanEvaluator",
    "Response",
    "ResponseBatch",
    "RobotEntry",
    "Scara",
    "Scenario",
    "ShapeError",
    "SingularPoseError",
    "Status",
    "StudyConfig",
    "StudyReport",
    "StudyResult",
    "Tolerance",
    "ToleranceSpec",
    "__version__",
    "bore_entry",
    "capture",
    "chamfer_depth",
    "clearance",
    "contributors_of",
    "crossing_depth",
    "depth_increment",
    "dominant_offset",
    "find_robust_plans",
    "find_worst_case",
    "plan_insertion",
    "reduce_yaw",
    "robot_from_urdf",
    "run_study",
    "simulate_response",
    "simulate_response_batch",
    "yaw_depth",
    "yaw_depth_increment",
    "yaw_factor",
]


def __getattr__(name: str) -> Any:
    """Imports a name of :data:`_LAZY` from its module on first use (PEP 562)."""
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module 'peginsert' has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_LAZY))
