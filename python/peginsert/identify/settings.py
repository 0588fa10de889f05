"""The identification's tunables, in one documented settings object."""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["IdentifySettings"]


@dataclass(frozen=True)
class IdentifySettings:
    """Tunables of :func:`peginsert.identify.identify` and of the step-test reader.

    Attributes
    ----------
    dt_s : float, default 1e-4
        The response model's RK4 step (s) for a step test, at most; it is shortened when the
        trial robot's fastest linearised rate needs it (``max_step_rate``). The model is
        sampled at every step and interpolated (cubic Hermite, from the deflection and its
        rate) to the measured times.
    max_step_rate : float, default 0.1
        Upper bound on ``dt * fastest_rate`` (dimensionless) at the step tests' poses: RK4's
        error per step is then far below a micrometre of deflection.
    min_step_samples : int, default 10
        Fewest samples one step test may have.
    pose_tolerance_rad : float, default 1e-9
        How far (rad) a step test's pose may differ between its samples: one test holds one
        pose.
    step_wrench_tolerance : float, default 0.1
        How far a sample's applied wrench may differ from its test's mean (the step that is
        fitted), as a fraction of the mean's magnitude: forces ``|(fx, fy)|`` and the torque
        each on their own, with the floors below. The response model takes a step (a constant
        wrench from t = 0): a wrench that changes more (a tap, a ramp) is refused.
    step_force_floor_n, step_torque_floor_nm : float, default 2.0, 0.2
        The smallest force (N) and torque (N m) deviation ``step_wrench_tolerance`` allows (the
        force gauge's noise about a zero component).
    repeat_pose_tolerance_rad, repeat_load_tolerance : float, default 1e-3, 0.05
        Rows at poses this close in every joint (rad) under loads this close (a fraction of
        the larger, forces and torque each on their own, with the floors above) are one
        experiment repeated (:mod:`peginsert.identify.experiments`): the fit's degrees of
        freedom and rank are judged over distinct experiments.
    tolerances : (float, float), default (1e-8, 1e-10)
        ``xtol``, ``ftol`` and ``gtol`` of the two least-squares stages (weighted by the measured
        values' size, then refitted weighted by each kind's residual RMS): the first only has to
        bring the second near the solution.
    jacobian_step : float, default 1e-6
        Central-difference step in the log parameters for the standard errors.
    threads : int or None, default None
        Worker threads of the response model (None: every core).
    """

    dt_s: float = 1e-4
    max_step_rate: float = 0.1
    min_step_samples: int = 10
    pose_tolerance_rad: float = 1e-9
    step_wrench_tolerance: float = 0.1
    step_force_floor_n: float = 2.0
    step_torque_floor_nm: float = 0.2
    repeat_pose_tolerance_rad: float = 1e-3
    repeat_load_tolerance: float = 0.05
    tolerances: tuple[float, float] = (1e-8, 1e-10)
    jacobian_step: float = 1e-6
    threads: int | None = None
