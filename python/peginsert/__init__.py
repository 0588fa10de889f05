"""peginsert: how fast can this robot insert this part without damaging it?"""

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
from peginsert.identify.report import IdentificationReport, ParameterEstimate
from peginsert.response import (
    Response,
    ResponseBatch,
    simulate_response,
    simulate_response_batch,
)
from peginsert.robot import Scara
from peginsert.robots import RobotEntry
from peginsert.status import Status
from peginsert.urdf import robot_from_urdf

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
    "Response",
    "ResponseBatch",
    "RobotEntry",
    "Scara",
    "ShapeError",
    "SingularPoseError",
    "Status",
    "__version__",
    "bore_entry",
    "capture",
    "chamfer_depth",
    "clearance",
    "crossing_depth",
    "depth_increment",
    "dominant_offset",
    "reduce_yaw",
    "robot_from_urdf",
    "simulate_response",
    "simulate_response_batch",
    "yaw_depth",
    "yaw_depth_increment",
    "yaw_factor",
]
