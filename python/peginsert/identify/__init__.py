"""Identification: the servo gains of *your* robot from push tests and modal tests.

``identify(robot, static="push.csv", modal="modes.csv")`` fits Kp (and Kd from a modal test) to
the measurements (:mod:`peginsert.identify.data` gives the CSV formats, with units) and returns an
:class:`IdentificationReport`: the values, their standard errors and correlations, the residuals,
and which gains the data does not determine; ``report.to_toml(path)`` writes the robot.
"""

from peginsert.identify.data import (
    MODAL_COLUMNS,
    STATIC_COLUMNS,
    ModalData,
    StaticData,
    read_modal_csv,
    read_static_csv,
)
from peginsert.identify.fit import MAX_CORRELATION, RESIDUAL_KINDS, identify
from peginsert.identify.report import (
    DETERMINED,
    NOT_SEEN,
    UNDETERMINED,
    IdentificationReport,
    ParameterEstimate,
)

__all__ = [
    "DETERMINED",
    "MAX_CORRELATION",
    "MODAL_COLUMNS",
    "NOT_SEEN",
    "RESIDUAL_KINDS",
    "STATIC_COLUMNS",
    "UNDETERMINED",
    "IdentificationReport",
    "ModalData",
    "ParameterEstimate",
    "StaticData",
    "identify",
    "read_modal_csv",
    "read_static_csv",
]
