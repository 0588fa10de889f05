"""The arm's compliant response to a step wrench (the paper's eqs 8-10 and Fig. 3).

The servo holds pose ``q0`` and the arm starts there at rest; from ``t = 0`` a constant wrench
``(Fx, Fy, tau_z)`` acts on the tool. Integration is classic RK4 in the Rust core, at a fixed
step or, with :class:`~peginsert.integrator.ErrorControl`, error-controlled steps.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from peginsert import _core
from peginsert._arrays import as_rows, as_vector
from peginsert.errors import ParameterError
from peginsert.integrator import ErrorControl
from peginsert.progress import record
from peginsert.status import Status

__all__ = ["Response", "ResponseBatch", "simulate_response", "simulate_response_batch"]

WrenchFrame = Literal["hand", "base"]


@dataclass(frozen=True)
class Response:
    """One step-wrench response, sampled at ``n`` times.

    Attributes
    ----------
    t : ndarray, shape (n,)
        Sample times (s): step 0, every ``sample_every`` steps, and the last step.
    q, qd : ndarray, shape (n, 3)
        Joint angles (rad) and rates (rad/s), joints (theta1, theta2, theta4).
    deflection : ndarray, shape (n, 3)
        Tool deflection ``(dx, dy, dphi)`` (m, m, rad): the exact tool-point displacement from
        forward kinematics, in the hand frame at ``q0``, and the change of tool yaw.
    deflection_rate : ndarray, shape (n, 3)
        Its time derivative (m/s, m/s, rad/s).
    status : Status
        ``Status.OK``, or why the samples from some time on are NaN.
    steps, rejected : int
        Steps taken (the grid's for the fixed step; 0 when not run) and steps rejected by the
        error control (0 for the fixed step).
    """

    t: NDArray[np.float64]
    q: NDArray[np.float64]
    qd: NDArray[np.float64]
    deflection: NDArray[np.float64]
    deflection_rate: NDArray[np.float64]
    status: Status
    steps: int = 0
    rejected: int = 0

    @property
    def ok(self) -> bool:
        """True when the run reached the end."""
        return self.status is Status.OK

    @property
    def peak_deflection(self) -> NDArray[np.float64]:
        """Per component, the deflection of largest magnitude over the run (signed), shape (3,);
        over the valid samples of a run that failed part-way, and NaN for a case that was not run
        at all (``Status.DT_TOO_COARSE``)."""
        if np.isnan(self.deflection).all():
            return np.full(3, np.nan, dtype=np.float64)
        i = np.nanargmax(np.abs(self.deflection), axis=0)
        return np.asarray(self.deflection[i, np.arange(3)])

    @property
    def final_deflection(self) -> NDArray[np.float64]:
        """Deflection at the last sample, shape (3,)."""
        return np.array(self.deflection[-1], dtype=np.float64)


@dataclass(frozen=True)
class ResponseBatch:
    """``N`` responses on a common time grid: the fields of :class:`Response` with a leading
    ``N`` axis (``t`` is shared), ``status`` an integer array of :class:`Status` codes, and
    ``steps``, ``rejected`` arrays of shape (N,)."""

    t: NDArray[np.float64]
    q: NDArray[np.float64]
    qd: NDArray[np.float64]
    deflection: NDArray[np.float64]
    deflection_rate: NDArray[np.float64]
    status: NDArray[np.uint8]
    steps: NDArray[np.uint32]
    rejected: NDArray[np.uint32]

    def __len__(self) -> int:
        return int(self.status.shape[0])

    def __getitem__(self, i: int) -> Response:
        return Response(
            self.t,
            self.q[i],
            self.qd[i],
            self.deflection[i],
            self.deflection_rate[i],
            Status(int(self.status[i])),
            int(self.steps[i]),
            int(self.rejected[i]),
        )

    @property
    def ok(self) -> NDArray[np.bool_]:
        """Per case: True when the run reached the end."""
        return np.asarray(self.status == Status.OK)


def simulate_response(
    robot: _core.Scara,
    q0: ArrayLike,
    wrench: ArrayLike,
    *,
    duration: float,
    dt: float = 1e-4,
    wrench_frame: WrenchFrame = "hand",
    sample_every: int = 1,
    error_control: ErrorControl | None = None,
) -> Response:
    """Response of ``robot`` holding pose ``q0`` to a step ``wrench``.

    Parameters
    ----------
    robot : Scara
        The robot.
    q0 : array_like, shape (3,)
        Servo setpoint and initial pose (rad), inside the joint limits.
    wrench : array_like, shape (3,)
        ``(Fx, Fy, tau_z)`` on the tool (N, N, N m), from ``t = 0``.
    duration : float
        Simulated time (s); the run takes ``ceil(duration / dt)`` steps.
    dt : float, default 1e-4
        RK4 step (s). A step that does not resolve the fastest mode gives
        ``Status.DT_TOO_COARSE`` rather than numbers.
    wrench_frame : {"hand", "base"}, default "hand"
        ``"hand"``: the wrench is given in the hand frame and turns with the tool
        (``tau = J_H(q)^T F``); ``"base"``: it is fixed in the base frame `0` (``tau = J_0(q)^T F``).
    sample_every : int, default 1
        Steps between samples (the first and last step are always sampled).
    error_control : ErrorControl, optional
        Tolerances of error-controlled steps (``dt`` is then the first step and the sampling
        base); None: the fixed step ``dt``.

    Returns
    -------
    Response
        Identical, bit for bit, to the same case inside :func:`simulate_response_batch`.
    """
    if isinstance(robot, _core.Scara):
        robot.check_pose(as_vector(q0, "q0", 3), "q0")
    q0s = as_vector(q0, "q0", 3)[None, :]
    wrenches = as_vector(wrench, "wrench", 3)[None, :]
    return simulate_response_batch(
        robot,
        q0s,
        wrenches,
        duration=duration,
        dt=dt,
        wrench_frame=wrench_frame,
        sample_every=sample_every,
        error_control=error_control,
    )[0]


def simulate_response_batch(
    robot: _core.Scara,
    q0s: ArrayLike,
    wrenches: ArrayLike,
    *,
    duration: float,
    dt: float = 1e-4,
    wrench_frame: WrenchFrame = "hand",
    sample_every: int = 1,
    error_control: ErrorControl | None = None,
    threads: int | None = None,
) -> ResponseBatch:
    """Responses of ``N`` cases in one call: case ``i`` holds ``q0s[i]`` under ``wrenches[i]``.

    Parameters
    ----------
    q0s, wrenches : array_like, shape (N, 3)
        Poses (rad) and step wrenches (N, N, N m), as in :func:`simulate_response`.
    threads : int or None, default None
        Worker threads; ``None`` uses every core. The result does not depend on it.

    Notes
    -----
    Other parameters are those of :func:`simulate_response`. The whole batch runs in Rust with
    the GIL released; each case is identical, bit for bit, to the case run alone.
    """
    if not isinstance(robot, _core.Scara):
        raise ParameterError("robot", type(robot).__name__, "a peginsert.Scara")
    _check_count("sample_every", sample_every)
    if threads is not None:
        _check_count("threads", threads)
    q0s_a = as_rows(q0s, "q0s", 3)
    wrenches_a = as_rows(wrenches, "wrenches", 3)
    t, q, qd, d, r, status, steps, rejected = _core.simulate_response(
        robot,
        q0s_a,
        wrenches_a,
        duration=_number("duration", duration),
        dt=_number("dt", dt),
        wrench_frame=wrench_frame,
        sample_every=sample_every,
        tolerances=None if error_control is None else error_control.as_core(),
        threads=threads,
    )
    record(q0s_a.shape[0], float(duration), float(dt))
    return ResponseBatch(t, q, qd, d, r, status, steps, rejected)


def _check_count(field: str, value: Any) -> None:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 1:
        raise ParameterError(field, value, "an integer >= 1")


def _number(field: str, value: Any) -> float:
    try:
        return float(value)
    except (TypeError, ValueError):
        raise ParameterError(field, value, "a number") from None
