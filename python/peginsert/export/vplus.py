"""The V+ program of the plan a command exports (``--vplus``)."""

from __future__ import annotations

from collections.abc import Mapping

from peginsert.errors import ParameterError
from peginsert.export.header import header_lines
from peginsert.plan_file import PlanFile
from peginsert.planner.margins import Margin
from peginsert.vplus import write_vplus

__all__ = ["vplus_text"]


def vplus_text(pf: PlanFile, margins: Mapping[str, Margin] | None = None, *, name: str = "peg_insert") -> str:
    """The Adept V+ program of ``pf``: its program, with the header of :func:`header_lines`.
    :func:`peginsert.vplus.read_vplus` reads it back into the same program. A touch-triggered
    plan verified for a real-time controller is refused: V+ would run it otherwise."""
    s = pf.scenario
    if pf.program.touch_triggered and s.controller.kind != "vplus":
        raise ParameterError(
            "--vplus",
            s.controller.kind,
            'a cell whose [controller] kind is "vplus": this touch-triggered plan was verified for a controller that '
            "reacts without stopping, not as V+ runs its REACTI (write --csv or --plan-out for it)",
        )
    sensor_line = ""
    if s.sensor is not None:
        sensor_line = f"on while its {s.sensor.measure} force exceeds {s.sensor.threshold_n:g} N"
    return write_vplus(
        pf.program,
        full_speed=s.robot.quill_full_speed,
        robot_acceleration=s.robot.quill_acceleration,
        header=header_lines(pf, margins),
        name=name,
        sensor_line=sensor_line,
    )
