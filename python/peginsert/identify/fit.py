"""The fit: servo gains by weighted, log-parametrised least squares over the Rust model.

The model's static deflection of a push is ``compliance_hand(q) @ wrench_hand`` (m, m, rad) and
its modes are ``natural_modes(q)`` (Hz, dimensionless), both from ``_core.Scara`` built with the
trial gains. The parameters are ``log Kp`` (and ``log Kd``) so that they stay positive; their
covariance is ``inv(J^T J) s^2`` at the solution (``J`` the Jacobian of the weighted residuals,
``s^2`` their variance, sum of squares over n - p), carried to the gains by ``se(K) = K se(log K)``.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from os import PathLike
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import least_squares  # type: ignore[import-untyped, unused-ignore]

from peginsert import _core
from peginsert.errors import ConfigError
from peginsert.identify.data import ModalData, StaticData, read_modal_csv, read_static_csv
from peginsert.identify.report import (
    DETERMINED,
    NOT_SEEN,
    UNDETERMINED,
    IdentificationReport,
    ParameterEstimate,
)
from peginsert.robot import Scara

__all__ = ["MAX_CORRELATION", "RESIDUAL_KINDS", "identify"]

_F64 = NDArray[np.float64]

#: Above this |correlation| with another fitted parameter a parameter is undetermined.
MAX_CORRELATION = 0.95
#: The residual kinds, each weighted by its own estimated noise, and their units.
RESIDUAL_KINDS: dict[str, str] = {
    "static deflection": "m",
    "static rotation": "rad",
    "modal frequency": "Hz",
    "modal damping ratio": "dimensionless",
}
_JOINTS = ("1", "2", "4")
#: The model's range of a gain (N m/rad or N m s/rad), as log bounds.
_LOG_BOUNDS = (math.log(1e-3), math.log(1e9))
_FIELDS = {"servo_stiffness": ("Kp", "N m/rad"), "servo_damping": ("Kd", "N m s/rad")}


def identify(
    robot: _core.Scara | None = None,
    *,
    static: StaticData | str | PathLike[str] | None = None,
    modal: ModalData | str | PathLike[str] | None = None,
) -> IdentificationReport:
    """Fit the servo stiffness Kp (and, from a modal test, the damping Kd) of each joint.

    Parameters
    ----------
    robot : Scara, optional
        The prior robot (default: the embedded Adept One): its gains are the fit's start, and
        every other value (masses, inertias, link lengths) is taken as known.
    static : StaticData or path, optional
        A static push test (see :mod:`peginsert.identify.data`): determines Kp.
    modal : ModalData or path, optional
        A modal test: its frequencies determine Kp (given the robot's masses and inertias), its
        damping ratios Kd.

    Returns
    -------
    IdentificationReport
        The identified robot, each gain's value and standard error, their correlations, the
        residual RMS per kind, and which gains the data does not determine. A gain the data
        cannot see (Kd from static data only) is left at its prior value.

    Raises
    ------
    ConfigError
        Bad data (see the readers), no data, or fewer rows than fitted parameters.
    """
    prior = Scara.adept_one() if robot is None else robot
    if static is None and modal is None:
        raise ConfigError("data", None, "a static push test or a modal test (or both)")
    s = static if isinstance(static, StaticData) or static is None else read_static_csv(static, prior)
    m = modal if isinstance(modal, ModalData) or modal is None else read_modal_csv(modal, prior)
    fitted = [("servo_stiffness", j) for j in range(3)]
    if m is not None:
        fitted += [("servo_damping", j) for j in range(3)]
    _check_counts(s, m, len(fitted))

    base: dict[str, Any] = prior.to_dict()
    x0 = np.log([base[f][j] for f, j in fitted])

    def robot_at(x: _F64) -> _core.Scara:
        gains = {f: list(base[f]) for f in _FIELDS}
        for (f, j), v in zip(fitted, np.exp(x)):
            gains[f][j] = float(v)
        return _core.Scara(**{**base, **{k: tuple(v) for k, v in gains.items()}})

    def raw(x: _F64) -> tuple[_F64, NDArray[np.int64]]:
        return _residuals(robot_at(x), s, m)

    r0, kinds = raw(x0)
    # Stage 1 weights: each kind by its measured values' size; stage 2: by its residual RMS at
    # the stage-1 solution (its noise), floored so that exact data does not divide by zero.
    scale = _kind_scales(s, m)
    result = None
    for _ in range(2):
        sigma = scale[kinds]
        result = least_squares(lambda x: raw(x)[0] / sigma, x0, method="trf", bounds=_LOG_BOUNDS,
                               xtol=1e-12, ftol=1e-12, gtol=1e-12)  # fmt: skip
        x0 = result.x
        rk = raw(x0)[0]
        scale = np.array([max(_rms(rk[kinds == k]), 1e-9 * _measured_scale(s, m, k)) if np.any(kinds == k) else 1.0
                          for k in range(len(RESIDUAL_KINDS))])  # fmt: skip
    assert result is not None
    x = result.x
    sigma = scale[kinds]
    jac = _jacobian(lambda y: raw(y)[0] / sigma, x)
    r_w = raw(x)[0] / sigma
    n, p = r_w.size, x.size
    s2 = float(r_w @ r_w) / max(n - p, 1)
    se_log, corr, unseen = _covariance(jac, s2)
    values = np.exp(x)
    se = values * se_log  # delta method through K = exp(log K)

    estimates = []
    names = []
    for field, (symbol, unit) in _FIELDS.items():
        for j in range(3):
            label = f"{symbol}{_JOINTS[j]}"
            name = f"{field}[{j}]"
            prior_value = float(base[field][j])
            if (field, j) not in fitted:
                estimates.append(ParameterEstimate(name, label, unit, prior_value, prior_value, math.nan, NOT_SEEN,
                                                   "no data of this kind sees it: left at its prior value"))  # fmt: skip
                continue
            i = fitted.index((field, j))
            names.append(label)
            reasons = []
            if unseen[i]:
                reasons.append("the data does not see it: a null direction of the residuals' Jacobian")
            elif not se[i] <= values[i]:
                reasons.append(f"standard error {se[i]:.3g} > value {values[i]:.3g}")
            for k in range(p):
                if k != i and np.isfinite(corr[i, k]) and abs(corr[i, k]) > MAX_CORRELATION:
                    other = fitted[k]
                    reasons.append(f"correlation {corr[i, k]:+.3f} with {_FIELDS[other[0]][0]}{_JOINTS[other[1]]}")
            status = UNDETERMINED if reasons else DETERMINED
            estimates.append(ParameterEstimate(name, label, unit, prior_value, float(values[i]), float(se[i]), status, "; ".join(reasons)))

    identified = robot_at(x)
    r_units = raw(x)[0]
    residual_rms = {kind: _rms(r_units[kinds == k]) for k, kind in enumerate(RESIDUAL_KINDS) if np.any(kinds == k)}
    rows = {}
    sources = []
    if s is not None:
        rows["static"] = int(s.q.shape[0])
        sources.append(s.source)
    if m is not None:
        rows["modal"] = int(m.q.shape[0])
        sources.append(m.source)
    name = f"{prior.name}, servo gains identified"
    robot_out = Scara.from_mapping({**identified.to_dict(), "name": name})
    return IdentificationReport(
        robot=robot_out,
        prior_name=prior.name,
        parameters=tuple(estimates),
        correlation_names=tuple(names),
        correlation=corr,
        residual_rms=residual_rms,
        residual_units={k: RESIDUAL_KINDS[k] for k in residual_rms},
        rows=rows,
        sources=tuple(sources),
        residual_dof=n - p,
        converged=bool(result.success),
        message=str(result.message),
    )


def _covariance(jac: _F64, s2: float) -> tuple[_F64, _F64, NDArray[np.bool_]]:
    """Standard errors and correlations of the log parameters from the weighted residuals'
    Jacobian ``jac`` (n, p): ``inv(J^T J) s^2`` over the directions the data sees (singular
    values above 1e-8 of the largest); a parameter with a share of a null direction gets an
    infinite standard error and NaN correlations, and is flagged in the third array."""
    _, sv, vt = np.linalg.svd(jac, full_matrices=False)
    p = jac.shape[1]
    keep = sv > 1e-8 * (sv[0] if sv.size and sv[0] > 0 else 1.0)
    cov = (vt[keep].T / sv[keep] ** 2) @ vt[keep] * s2
    unseen = np.sum(vt[~keep] ** 2, axis=0) > 1e-6 if np.any(~keep) else np.zeros(p, dtype=bool)
    se_log = np.where(unseen, math.inf, np.sqrt(np.clip(np.diag(cov), 0.0, None)))
    corr = np.full((p, p), math.nan)
    ok = ~unseen & (se_log > 0)
    corr[np.ix_(ok, ok)] = cov[np.ix_(ok, ok)] / np.outer(se_log[ok], se_log[ok])
    return se_log, corr, unseen


def _residuals(robot: _core.Scara, s: StaticData | None, m: ModalData | None) -> tuple[_F64, NDArray[np.int64]]:
    """Model minus measurement, in the data's units, and each entry's kind (index into
    ``RESIDUAL_KINDS``)."""
    parts: list[_F64] = []
    kinds: list[NDArray[np.int64]] = []
    if s is not None:
        d = np.array([robot.compliance_hand(q) @ w for q, w in zip(s.q, s.wrench_hand)]) - s.deflection_hand
        parts.append(d.ravel())
        kinds.append(np.tile(np.array([0, 0, 1]), s.q.shape[0]))
    if m is not None:
        f = np.empty(m.q.shape[0])
        z = np.empty(m.q.shape[0])
        for i, q in enumerate(m.q):
            freq, zeta = robot.natural_modes(q)
            order = np.argsort(freq)
            f[i] = freq[order][m.mode[i]]
            z[i] = zeta[order][m.mode[i]]
        parts += [f - m.frequency_hz, z - m.damping_ratio]
        kinds += [np.full(f.size, 2), np.full(z.size, 3)]
    return np.concatenate(parts), np.concatenate(kinds)


def _measured_scale(s: StaticData | None, m: ModalData | None, kind: int) -> float:
    if kind in (0, 1) and s is not None:
        v = s.deflection_hand[:, :2] if kind == 0 else s.deflection_hand[:, 2]
    elif kind == 2 and m is not None:
        v = m.frequency_hz
    elif kind == 3 and m is not None:
        v = m.damping_ratio
    else:
        return 1.0
    size = _rms(np.asarray(v, dtype=float))
    return size if size > 0 else 1.0


def _kind_scales(s: StaticData | None, m: ModalData | None) -> _F64:
    return np.array([_measured_scale(s, m, k) for k in range(len(RESIDUAL_KINDS))])


def _rms(v: _F64) -> float:
    return float(np.sqrt(np.mean(np.square(v)))) if v.size else 0.0


def _jacobian(fun: Callable[[_F64], _F64], x: _F64, step: float = 1e-6) -> _F64:
    """Central differences in the log parameters, shape (n residuals, p)."""
    cols = []
    for i in range(x.size):
        e = np.zeros_like(x)
        e[i] = step
        cols.append((fun(x + e) - fun(x - e)) / (2 * step))
    return np.column_stack(cols)


def _check_counts(s: StaticData | None, m: ModalData | None, n_params: int) -> None:
    n_rows = (0 if s is None else s.q.shape[0]) + (0 if m is None else m.q.shape[0])
    sources: Sequence[str] = [d.source for d in (s, m) if d is not None]
    if n_rows < n_params:
        raise ConfigError(
            "rows", n_rows,
            f"at least {n_params} data rows in all, one per fitted parameter (Kp1, Kp2, Kp4"
            f"{', Kd1, Kd2, Kd4' if n_params > 3 else ''}); add rows at other poses", ", ".join(sources),
        )  # fmt: skip
    if m is not None and m.q.shape[0] < 3:
        raise ConfigError("rows", int(m.q.shape[0]), "at least 3 modal rows: the damping ratios alone determine Kd1, Kd2, Kd4", m.source)
