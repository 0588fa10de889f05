"""Identification: the servo gains of *your* robot from push tests, step responses and modal tests.

``identify(robot, static="push.csv", step="step.csv", modal="modes.csv")`` fits Kp (and Kd from
a step or modal test; with ``fit=("payload",)`` the payload's mass and inertia too) to the
measurements (:mod:`peginsert.identify.data` gives the CSV formats, with units) and returns an
:class:`IdentificationReport`: the values, their standard errors and correlations, the residuals,
and which parameters the data does not determine; ``report.to_toml(path)`` writes the robot and
``report.plot(path)`` draws the measured and fitted responses.
"""

from peginsert.identify.data import (
    MODAL_COLUMNS,
    STATIC_COLUMNS,
    STEP_COLUMNS,
    ModalData,
    StaticData,
    StepData,
    read_modal_csv,
    read_static_csv,
    read_step_csv,
)
from peginsert.identify.fit import (
    FIT_GROUPS,
    MAX_CORRELATION,
    RESIDUAL_KINDS,
    identify,
    predict_modal,
    predict_static,
    predict_step,
)
from peginsert.identify.report import (
    DETERMINED,
    NOT_SEEN,
    UNDETERMINED,
    IdentificationReport,
    ParameterEstimate,
)
from peginsert.identify.settings import IdentifySettings

__all__ = [
    "DETERMINED",
    "FIT_GROUPS",
    "MAX_CORRELATION",
    "MODAL_COLUMNS",
    "NOT_SEEN",
    "RESIDUAL_KINDS",
    "STATIC_COLUMNS",
    "STEP_COLUMNS",
    "UNDETERMINED",
    "IdentificationReport",
    "IdentifySettings",
    "ModalData",
    "ParameterEstimate",
    "StaticData",
    "StepData",
    "identify",
    "predict_modal",
    "predict_static",
    "predict_step",
    "read_modal_csv",
    "read_static_csv",
    "read_step_csv",
]
