"""The fit: servo gains by weighted, log-parametrised least squares over the Rust model.

The model's static deflection of a push is ``compliance_hand(q) @ wrench_hand`` (m, m, rad), its
modes are ``natural_modes(q)`` (Hz, dimensionless), and its step response is the Rust response
model's (:func:`peginsert.simulate_response_batch`, every test in one batch call), all from
``_core.Scara`` built with the trial parameters. The parameters are ``log Kp`` (and ``log Kd``,
and with ``fit=("payload",)`` the payload mass ``log m4`` and wrist inertia ``log I4``) so that
they stay positive; their
covariance is ``inv(J^T J) s^2`` at the solution (``J`` the Jacobian of the weighted residuals,
``s^2`` their variance, sum of squares over n - p), carried to the gains by ``se(K) = K se(log K)``.
"""

from __future__ import annotations

import math
import os
import time
from collections.abc import Callable, Sequence
from concurrent.futures import ThreadPoolExecutor
from os import PathLike
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import least_squares  # type: ignore[import-untyped, unused-ignore]

from peginsert import _core
from peginsert.errors import ConfigError
from peginsert.identify.data import (
    ModalData,
    StaticData,
    StepData,
    read_modal_csv,
    read_static_csv,
    read_step_csv,
)
from peginsert.identify.experiments import experiment_ids
from peginsert.identify.report import (
    DETERMINED,
    NOT_SEEN,
    UNDETERMINED,
    IdentificationReport,
    ParameterEstimate,
)
from peginsert.identify.settings import IdentifySettings
from peginsert.progress import EvaluationMeter
from peginsert.response import simulate_response_batch
from peginsert.robot import Scara

__all__ = [
    "EVALUATIONS_PER_PARAMETER",
    "FIT_GROUPS",
    "MAX_CORRELATION",
    "RESIDUAL_KINDS",
    "identify",
    "predict_modal",
    "predict_static",
    "predict_step",
]

_F64 = NDArray[np.float64]

#: Evaluations of the model over the data a fit takes, per fitted parameter, for its run-time
#: estimate (measured on the examples: 17 for a push test, 41-43 for a step response).
EVALUATIONS_PER_PARAMETER = 40
#: Above this |correlation| with another fitted parameter a parameter is undetermined.
MAX_CORRELATION = 0.95
#: The residual kinds, each weighted by its own estimated noise, and their units.
RESIDUAL_KINDS: dict[str, str] = {
    "static deflection": "m",
    "static rotation": "rad",
    "modal frequency": "Hz",
    "modal damping ratio": "dimensionless",
    "step deflection": "m",
    "step rotation": "rad",
}
#: The optional parameter groups ``identify(fit=...)`` (``--fit``) adds: ``"payload"``, the mass
#: on the wrist axis ``masses[2]`` (m4, kg) and the wrist spin inertia ``inertias[2]`` (I4, kg m^2).
FIT_GROUPS: dict[str, tuple[tuple[str, int], ...]] = {"payload": (("masses", 2), ("inertias", 2))}
#: Every parameter the fit can take: (robot field, index) -> (label, unit, the model's range).
_PARAMETERS: dict[tuple[str, int], tuple[str, str, tuple[float, float]]] = {
    ("servo_stiffness", 0): ("Kp1", "N m/rad", (1e-3, 1e9)),
    ("servo_stiffness", 1): ("Kp2", "N m/rad", (1e-3, 1e9)),
    ("servo_stiffness", 2): ("Kp4", "N m/rad", (1e-3, 1e9)),
    ("servo_damping", 0): ("Kd1", "N m s/rad", (1e-3, 1e9)),
    ("servo_damping", 1): ("Kd2", "N m s/rad", (1e-3, 1e9)),
    ("servo_damping", 2): ("Kd4", "N m s/rad", (1e-3, 1e9)),
    ("masses", 2): ("m4", "kg", (1e-3, 1e4)),
    ("inertias", 2): ("I4", "kg m^2", (1e-6, 1e4)),
}
_EPS_SQRT = math.sqrt(float(np.finfo(float).eps))
_GAINS = tuple(k for k in _PARAMETERS if k[0] in ("servo_stiffness", "servo_damping"))


def identify(
    robot: _core.Scara | None = None,
    *,
    static: StaticData | str | PathLike[str] | None = None,
    modal: ModalData | str | PathLike[str] | None = None,
    step: StepData | str | PathLike[str] | None = None,
    fit: Sequence[str] = (),
    settings: IdentifySettings | None = None,
    progress: bool = False,
) -> IdentificationReport:
    """Fit the servo stiffness Kp and (from a step or modal test) the damping Kd of each joint.

    Parameters
    ----------
    robot : Scara, optional
        The prior robot (default: the embedded Adept One): its values are the fit's start, and
        every value not fitted (masses, inertias, link lengths) is taken as known.
    static : StaticData or path, optional
        A static push test (see :mod:`peginsert.identify.data`): determines Kp.
    modal : ModalData or path, optional
        A modal test: its frequencies determine Kp (given the robot's masses and inertias), its
        damping ratios Kd.
    step : StepData or path, optional
        A step response: its final deflection determines Kp, its transient Kd (and, fitted, the
        payload's mass and inertia).
    fit : sequence of str, default ()
        Parameter groups fitted besides the gains (``FIT_GROUPS``): ``"payload"``, the wrist
        axis's mass m4 (kg) and spin inertia I4 (kg m^2); needs a step or modal test.
    settings : IdentifySettings, optional
        The tunables (default ``IdentifySettings()``).
    progress : bool, default False
        Say on stderr, after the first evaluation of the model, how long the fit will take when
        that is over 20 s, and show a bar of its evaluations there (a terminal only).

    Returns
    -------
    IdentificationReport
        The identified robot, each parameter's value and standard error, their correlations,
        the residual RMS per kind, and which parameters the data does not determine. A gain the
        data cannot see (Kd from static data only) is left at its prior value. The report keeps
        the data, for :meth:`IdentificationReport.figure`.

    Raises
    ------
    ConfigError
        Bad data (see the readers), no data, fewer data rows than fitted parameters, or an
        unknown ``fit`` group.
    """
    cfg = IdentifySettings() if settings is None else settings
    prior = Scara.adept_one() if robot is None else robot
    if static is None and modal is None and step is None:
        raise ConfigError("data", None, "a static push test, a step response or a modal test (or several)")
    groups = (fit,) if isinstance(fit, str) else tuple(fit)
    for g in groups:
        if g not in FIT_GROUPS:
            raise ConfigError("fit", g, f"one of {', '.join(repr(k) for k in FIT_GROUPS)}")
    s = static if isinstance(static, StaticData) or static is None else read_static_csv(static, prior)
    m = modal if isinstance(modal, ModalData) or modal is None else read_modal_csv(modal, prior)
    st = step if isinstance(step, StepData) or step is None else read_step_csv(step, prior, cfg)
    # A row that repeats an earlier one exactly is a copy, not a second measurement: counted
    # once, so that copies neither shrink the standard errors nor count as data.
    duplicates: dict[str, tuple[int, ...]] = {}
    if s is not None:
        s, duplicates["static"] = _distinct(s, np.column_stack([s.q, s.wrench_hand, s.deflection_hand]))
    if m is not None:
        m, duplicates["modal"] = _distinct(m, np.column_stack([m.q, m.mode, m.frequency_hz, m.damping_ratio]))
    duplicates = {k: v for k, v in duplicates.items() if v}
    fitted: list[tuple[str, int]] = [("servo_stiffness", j) for j in range(3)]
    if m is not None or st is not None:
        fitted += [("servo_damping", j) for j in range(3)]
    if groups and m is None and st is None:
        raise ConfigError(
            "fit", groups[0], "a step response or a modal test as well: a static push does not see the payload"
        )
    for g in dict.fromkeys(groups):
        fitted += list(FIT_GROUPS[g])
    _check_counts(s, m, st, fitted, duplicates)

    with EvaluationMeter(
        "identify",
        EVALUATIONS_PER_PARAMETER * len(fitted),
        enabled=progress,
        hint=_cost_hint(st, len(s.q) if s is not None else 0, len(m.q) if m is not None else 0),
    ) as meter:
        return _fit(prior, s, m, st, fitted, duplicates, cfg, meter)


def _fit(
    prior: _core.Scara,
    s: StaticData | None,
    m: ModalData | None,
    st: StepData | None,
    fitted: list[tuple[str, int]],
    duplicates: dict[str, tuple[int, ...]],
    cfg: IdentifySettings,
    meter: EvaluationMeter,
) -> IdentificationReport:
    """The least squares, the covariance and the report of :func:`identify` (its data read
    and checked)."""
    base: dict[str, Any] = prior.to_dict()
    x0 = np.log([base[f][j] for f, j in fitted])
    lower = np.log([_PARAMETERS[k][2][0] for k in fitted])
    upper = np.log([_PARAMETERS[k][2][1] for k in fitted])

    def robot_at(x: _F64) -> _core.Scara:
        values = {f: list(base[f]) for f, _ in fitted}
        for (f, j), v in zip(fitted, np.exp(x)):
            values[f][j] = float(v)
        return _core.Scara(**{**base, **{k: tuple(v) for k, v in values.items()}})

    def raw(x: _F64) -> tuple[_F64, NDArray[np.int64]]:
        t0 = time.perf_counter()
        out = _residuals(robot_at(x), s, m, st, cfg)
        meter.evaluated(time.perf_counter() - t0)
        return out

    _, kinds = raw(x0)
    # Stage 1 weights: each kind by its measured values' size; stage 2: by its residual RMS at
    # the stage-1 solution (its noise), floored so that exact data does not divide by zero.
    scale = _kind_scales(s, m, st)
    result = None
    r_units = np.zeros(kinds.size)
    workers = _workers(cfg)
    for tol in cfg.tolerances:
        sigma = scale[kinds]
        last: dict[str, _F64] = {}

        def weighted(x: _F64, sigma: _F64 = sigma, last: dict[str, _F64] = last) -> _F64:
            r = raw(x)[0] / sigma
            last["x"], last["r"] = x.copy(), r
            return r

        def forward(x: _F64, sigma: _F64 = sigma, last: dict[str, _F64] = last) -> _F64:
            # scipy's "2-point" steps, the p evaluations on `workers` threads.
            f0 = last["r"] if "x" in last and np.array_equal(last["x"], x) else weighted(x)
            h = _EPS_SQRT * np.maximum(1.0, np.abs(x))
            h = np.where(x + h > upper, -h, h)
            return _columns(lambda y: raw(y)[0] / sigma, x, h, f0, workers)

        result = least_squares(
            weighted, x0, jac=forward, method="trf", bounds=(lower, upper), xtol=tol, ftol=tol, gtol=tol
        )
        x0 = result.x
        r_units = result.fun * sigma  # the residuals at result.x, in the data's units
        scale = np.array(
            [
                max(_rms(r_units[kinds == k]), 1e-9 * _measured_scale(s, m, st, k)) if np.any(kinds == k) else 1.0
                for k in range(len(RESIDUAL_KINDS))
            ]
        )
    assert result is not None
    x = result.x
    sigma = scale[kinds]
    jac = _jacobian(lambda y: raw(y)[0] / sigma, x, cfg.jacobian_step, workers, (lower, upper))
    r_w = r_units / sigma
    n, p = r_w.size, x.size
    s2 = float(r_w @ r_w) / (n - p) if n > p else math.nan
    inputs = None
    if st is not None and st.wrench_covariance is not None:
        a = np.zeros((n, 3 * len(st.tests)))
        a[n - 3 * st.t_s.size :] = _wrench_sensitivity(robot_at(x), st, cfg) / sigma[n - 3 * st.t_s.size :, None]
        blocks = np.zeros((3 * len(st.tests), 3 * len(st.tests)))
        for k in range(len(st.tests)):
            blocks[3 * k : 3 * k + 3, 3 * k : 3 * k + 3] = st.wrench_covariance[k]
        inputs = (a, blocks)
    se_log, corr, unseen = _covariance(jac, s2, inputs)
    distinct, one_each = _distinct_experiments(s, m, st, cfg)
    n_one = one_each.size
    unseen_once = _covariance(jac[one_each], 1.0)[2] if n_one > p else np.ones(p, dtype=bool)
    repeats = any(k < rows_n for rows_n, k in distinct.values())
    values = np.exp(x)
    se = values * se_log  # delta method through K = exp(log K)

    estimates = []
    names = []
    for key in _GAINS + tuple(k for k in fitted if k not in _GAINS):
        field, j = key
        label, unit, _ = _PARAMETERS[key]
        name = f"{field}[{j}]"
        prior_value = float(base[field][j])
        if key not in fitted:
            estimates.append(
                ParameterEstimate(
                    name,
                    label,
                    unit,
                    prior_value,
                    prior_value,
                    math.nan,
                    NOT_SEEN,
                    "no data of this kind sees it: left at its prior value",
                )
            )
            continue
        i = fitted.index(key)
        names.append(label)
        reasons = []
        if n <= p:
            reasons.append(
                f"no residual degrees of freedom ({n} residuals for {p} parameters): the fit is exact and its "
                "uncertainty unknown; add tests at other poses or loads"
            )
        elif unseen[i]:
            reasons.append("the data does not see it: a null direction of the residuals' Jacobian")
        elif repeats and n_one <= p:
            reasons.append(
                f"exact over the distinct experiments ({n_one} residuals for {p} parameters; the other rows "
                "repeat them: see repeats)"
            )
        elif repeats and unseen_once[i]:
            reasons.append("the distinct experiments do not see it, only their repeats' noise does (see repeats)")
        elif not se[i] <= values[i]:
            reasons.append(f"standard error {se[i]:.3g} > value {values[i]:.3g}")
        end = _at_bound(x[i], lower[i], upper[i], cfg.jacobian_step)
        if end is not None:
            reasons.append(
                f"at the model's {end} bound {math.exp(lower[i] if end == 'lower' else upper[i]):g} {unit}: the fit "
                "ran into the edge of the range it searches, and a standard error there means nothing"
            )
        for k in range(p):
            if k != i and np.isfinite(corr[i, k]) and abs(corr[i, k]) > MAX_CORRELATION:
                reasons.append(f"correlation {corr[i, k]:+.3f} with {_PARAMETERS[fitted[k]][0]}")
        status = UNDETERMINED if reasons else DETERMINED
        estimates.append(
            ParameterEstimate(
                name, label, unit, prior_value, float(values[i]), float(se[i]), status, "; ".join(reasons)
            )
        )

    identified = robot_at(x)
    residual_rms = {kind: _rms(r_units[kinds == k]) for k, kind in enumerate(RESIDUAL_KINDS) if np.any(kinds == k)}
    rows = {}
    sources = []
    for kind, d in (("static", s), ("step", st), ("modal", m)):
        if d is not None:
            rows[kind] = int(d.rows.size)
            sources.append(d.source)
    what = "servo gains" if len(fitted) <= 6 else "servo gains and payload"
    robot_out = Scara.from_mapping({**identified.to_dict(), "name": f"{prior.name}, {what} identified"})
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
        static=s,
        modal=m,
        step=st,
        settings=cfg,
        duplicate_rows=duplicates,
        distinct_experiments=distinct,
    )


def predict_static(robot: _core.Scara, data: StaticData) -> _F64:
    """The model's deflection of each push, ``compliance_hand(q) @ wrench_hand``, shape (N, 3)
    (m, m, rad), hand frame; the compliance once per distinct pose."""
    poses, inverse = np.unique(data.q, axis=0, return_inverse=True)
    compliance = np.array([robot.compliance_hand(q) for q in poses]).reshape(-1, 3, 3)
    out: _F64 = np.matmul(compliance[inverse.reshape(-1)], data.wrench_hand[:, :, None])[:, :, 0]
    return out


def predict_modal(robot: _core.Scara, data: ModalData) -> tuple[_F64, _F64]:
    """The model's frequency (Hz) and damping ratio of each row's mode, each shape (N,)."""
    f = np.empty(data.q.shape[0])
    z = np.empty(data.q.shape[0])
    for i, q in enumerate(data.q):
        freq, zeta = robot.natural_modes(q)
        order = np.argsort(freq)
        f[i] = freq[order][data.mode[i]]
        z[i] = zeta[order][data.mode[i]]
    return f, z


def predict_step(robot: _core.Scara, data: StepData, settings: IdentifySettings | None = None) -> _F64:
    """The Rust response model's deflection at every sample, shape (N, 3) (m, m, rad), hand frame.

    Every test runs in one :func:`peginsert.simulate_response_batch` call (its pose, its step,
    from rest), at a step of at most ``min(settings.dt_s, settings.max_step_rate / fastest
    rate)``. When the measured times are multiples of one spacing (a sampled record), the step
    divides that spacing and the model is sampled at the measured times themselves; otherwise
    it is sampled at every step and interpolated to the measured times (cubic Hermite, from the
    deflection and its rate). NaN where the model failed (status not OK).
    """
    cfg = IdentifySettings() if settings is None else settings
    rate = max(robot.fastest_rate(q) for q in data.q)
    dt = min(cfg.dt_s, cfg.max_step_rate / rate) if rate > 0 else cfg.dt_s
    duration = max(float(data.t_s.max()), dt)
    k = data.test_index
    spacing = _common_spacing(data.t_s)
    if spacing is not None:
        every = max(1, math.ceil(spacing / dt - 1e-9))
        b = simulate_response_batch(
            robot,
            data.q,
            data.wrench_hand,
            duration=duration,
            dt=spacing / every,
            sample_every=every,
            threads=cfg.threads,
        )
        j = np.rint(data.t_s / spacing).astype(np.int64)
        if int(j.max()) < b.t.size and np.all(np.abs(b.t[j] - data.t_s) <= 1e-9 * spacing):
            on_grid: _F64 = b.deflection[k, j]
            return on_grid
    b = simulate_response_batch(robot, data.q, data.wrench_hand, duration=duration, dt=dt, threads=cfg.threads)
    t = b.t
    j = np.clip(np.searchsorted(t, data.t_s, side="right") - 1, 0, t.size - 2)
    h = (t[j + 1] - t[j])[:, None]
    u = (data.t_s - t[j])[:, None] / h
    y0, y1 = b.deflection[k, j], b.deflection[k, j + 1]
    v0, v1 = b.deflection_rate[k, j], b.deflection_rate[k, j + 1]
    u2, u3 = u * u, u * u * u
    out: _F64 = (2 * u3 - 3 * u2 + 1) * y0 + (u3 - 2 * u2 + u) * h * v0 + (3 * u2 - 2 * u3) * y1 + (u3 - u2) * h * v1
    return out


def _common_spacing(t_s: _F64) -> float | None:
    """The spacing (s) of which every time in ``t_s`` is a multiple (to 1e-6 of it), or None."""
    gaps = np.diff(np.unique(t_s))
    if gaps.size == 0 or not gaps[0] >= 0:
        return None
    spacing = float(gaps.min())
    if not spacing > 0:
        return None
    r = t_s / spacing
    return spacing if bool(np.all(np.abs(r - np.rint(r)) < 1e-6)) else None


def _covariance(jac: _F64, s2: float, inputs: tuple[_F64, _F64] | None = None) -> tuple[_F64, _F64, NDArray[np.bool_]]:
    """Standard errors and correlations of the log parameters from the weighted residuals'
    Jacobian ``jac`` (n, p): ``inv(J^T J) s^2`` over the directions the data sees (singular
    values above 1e-8 of the largest); a parameter with a share of a null direction gets an
    infinite standard error and NaN correlations, and is flagged in the third array.

    ``inputs``, ``(A, S)``: the weighted residuals' derivative ``A`` (n, m) with respect to
    ``m`` inputs the fit took as known but that were estimated (a step test's wrench, the mean of
    its readings), and those estimates' covariance ``S`` (m, m): their error moves the solution
    by ``G = -pinv(J) A``, and ``G S G^T`` is added to the covariance.
    """
    u, sv, vt = np.linalg.svd(jac, full_matrices=False)
    p = jac.shape[1]
    keep = sv > 1e-8 * (sv[0] if sv.size and sv[0] > 0 else 1.0)
    cov = (vt[keep].T / sv[keep] ** 2) @ vt[keep] * s2
    if inputs is not None:
        g = ((vt[keep].T / sv[keep]) @ u[:, keep].T) @ inputs[0]
        cov = cov + g @ inputs[1] @ g.T
    unseen = np.sum(vt[~keep] ** 2, axis=0) > 1e-6 if np.any(~keep) else np.zeros(p, dtype=bool)
    se_log = np.where(unseen, math.inf, np.sqrt(np.clip(np.diag(cov), 0.0, None)))
    corr = np.full((p, p), math.nan)
    ok = ~unseen & (se_log > 0)
    corr[np.ix_(ok, ok)] = cov[np.ix_(ok, ok)] / np.outer(se_log[ok], se_log[ok])
    return se_log, corr, unseen


def _wrench_sensitivity(robot: _core.Scara, st: StepData, settings: IdentifySettings) -> _F64:
    """The step model's deflection's derivative with respect to each test's wrench, shape
    (N * 3, T * 3): central differences, every test and every component perturbed both ways in
    one batch call of the response model."""
    n_tests = len(st.tests)
    h = 1e-3 * np.maximum(np.abs(st.wrench_hand), np.array([1.0, 1.0, 0.1]))
    qs: list[_F64] = []
    ws: list[_F64] = []
    index: list[NDArray[np.int64]] = []
    times: list[_F64] = []
    for k in range(n_tests):
        samples = st.samples(k)
        for c in range(3):
            for sign in (1.0, -1.0):
                w = st.wrench_hand[k].copy()
                w[c] += sign * h[k, c]
                index.append(np.full(samples.size, len(qs), dtype=np.int64))
                times.append(st.t_s[samples])
                qs.append(st.q[k])
                ws.append(w)
    t_all = np.concatenate(times)
    zeros = np.zeros((t_all.size, 3))
    cases = StepData(
        st.source,
        tuple(str(i) for i in range(len(qs))),
        np.array(qs),
        np.array(ws),
        np.concatenate(index),
        t_all,
        zeros,
        np.zeros(t_all.size, dtype=np.int64),
    )
    pred = predict_step(robot, cases, settings)
    out = np.zeros((st.t_s.size, 3, 3 * n_tests))
    case = 0
    for k in range(n_tests):
        samples = st.samples(k)
        for c in range(3):
            plus = pred[cases.samples(case)]
            minus = pred[cases.samples(case + 1)]
            out[samples, :, 3 * k + c] = (plus - minus) / (2 * h[k, c])
            case += 2
    return out.reshape(-1, 3 * n_tests)


def _residuals(
    robot: _core.Scara, s: StaticData | None, m: ModalData | None, st: StepData | None, settings: IdentifySettings
) -> tuple[_F64, NDArray[np.int64]]:
    """Model minus measurement, in the data's units, and each entry's kind (index into
    ``RESIDUAL_KINDS``). A step the model could not run (NaN) counts as a 1 m or 1 rad miss, so
    that the least squares steps back from it."""
    parts: list[_F64] = []
    kinds: list[NDArray[np.int64]] = []
    if s is not None:
        parts.append((predict_static(robot, s) - s.deflection_hand).ravel())
        kinds.append(np.tile(np.array([0, 0, 1]), s.q.shape[0]))
    if m is not None:
        f, z = predict_modal(robot, m)
        parts += [f - m.frequency_hz, z - m.damping_ratio]
        kinds += [np.full(f.size, 2), np.full(z.size, 3)]
    if st is not None:
        d = (predict_step(robot, st, settings) - st.deflection_hand).ravel()
        parts.append(np.where(np.isfinite(d), d, 1.0))
        kinds.append(np.tile(np.array([4, 4, 5]), st.t_s.size))
    return np.concatenate(parts), np.concatenate(kinds)


def _measured_scale(s: StaticData | None, m: ModalData | None, st: StepData | None, kind: int) -> float:
    v: Any
    if kind in (0, 1) and s is not None:
        v = s.deflection_hand[:, :2] if kind == 0 else s.deflection_hand[:, 2]
    elif kind == 2 and m is not None:
        v = m.frequency_hz
    elif kind == 3 and m is not None:
        v = m.damping_ratio
    elif kind in (4, 5) and st is not None:
        v = st.deflection_hand[:, :2] if kind == 4 else st.deflection_hand[:, 2]
    else:
        return 1.0
    size = _rms(np.asarray(v, dtype=float))
    return size if size > 0 else 1.0


def _kind_scales(s: StaticData | None, m: ModalData | None, st: StepData | None) -> _F64:
    return np.array([_measured_scale(s, m, st, k) for k in range(len(RESIDUAL_KINDS))])


def _rms(v: _F64) -> float:
    return float(np.sqrt(np.mean(np.square(v)))) if v.size else 0.0


def _jacobian(
    fun: Callable[[_F64], _F64],
    x: _F64,
    step: float = 1e-6,
    workers: int = 1,
    bounds: tuple[_F64, _F64] | None = None,
) -> _F64:
    """Central differences in the log parameters, shape (n residuals, p); the evaluations on
    ``workers`` threads (the response model releases the GIL). A parameter within ``step`` of
    one of its ``bounds`` (lower, upper), where the model is not defined beyond, gets the
    one-sided difference that stays inside."""
    h = np.full(x.size, step)
    if bounds is None:
        return _columns(fun, x, h, None, workers)
    lower, upper = bounds
    plus = np.where(x + h <= upper, x + h, x)
    minus = np.where(x - h >= lower, x - h, x)
    points = []
    for i in range(x.size):
        for end in (plus, minus):
            y = x.copy()
            y[i] = end[i]
            points.append(y)
    values = _map(fun, points, workers)
    return np.column_stack([(values[2 * i] - values[2 * i + 1]) / (plus[i] - minus[i]) for i in range(x.size)])


def _map(fun: Callable[[_F64], _F64], points: list[_F64], workers: int) -> list[_F64]:
    """``fun`` at each of ``points``, on ``workers`` threads."""
    if workers > 1:
        with ThreadPoolExecutor(max_workers=workers) as pool:
            return list(pool.map(fun, points))
    return [fun(y) for y in points]


def _columns(fun: Callable[[_F64], _F64], x: _F64, h: _F64, f0: _F64 | None, workers: int) -> _F64:
    """Finite-difference columns of ``fun`` at ``x`` with steps ``h`` (p,): forward from ``f0``,
    or central when ``f0`` is None; the evaluations run on ``workers`` threads."""
    points = []
    for i in range(x.size):
        e = np.zeros_like(x)
        e[i] = h[i]
        points += [x + e] if f0 is not None else [x + e, x - e]
    values = _map(fun, points, workers)
    if f0 is not None:
        return np.column_stack([(v - f0) / h[i] for i, v in enumerate(values)])
    return np.column_stack([(values[2 * i] - values[2 * i + 1]) / (2 * h[i]) for i in range(x.size)])


def _cost_hint(st: StepData | None, n_static: int, n_modal: int) -> str:
    """What a fit's time is in proportion to, for its run-time estimate."""
    if st is not None:
        return (
            f"the model runs each of the {len(st.tests)} step tests for the whole record, "
            f"{float(st.t_s.max()):g} s of motion: a record cut to the transient and a little of the settled "
            "deflection fits faster in proportion"
        )
    return f"the model is evaluated at each of the {n_static + n_modal} rows: fewer rows fit faster in proportion"


def _distinct_experiments(
    s: StaticData | None, m: ModalData | None, st: StepData | None, settings: IdentifySettings
) -> tuple[dict[str, tuple[int, int]], NDArray[np.int64]]:
    """Per kind of data, ``(rows, distinct experiments)``, and the residuals' indices (in
    :func:`_residuals`' order) of one row per experiment, its first (see
    :mod:`peginsert.identify.experiments`)."""
    counts: dict[str, tuple[int, int]] = {}
    keep: list[NDArray[np.int64]] = []
    offset = 0
    if s is not None:
        first = _firsts(experiment_ids(s.q, s.wrench_hand, settings))
        counts["static"] = (s.q.shape[0], first.size)
        keep.append(offset + (3 * first[:, None] + np.arange(3)).ravel())
        offset += 3 * s.q.shape[0]
    if m is not None:
        n = m.q.shape[0]
        first = _firsts(experiment_ids(m.q, None, settings, exact=m.mode))
        counts["modal"] = (n, first.size)
        keep += [offset + first, offset + n + first]
        offset += 2 * n
    if st is not None:
        first = _firsts(experiment_ids(st.q, st.wrench_hand, settings))
        counts["step"] = (len(st.tests), first.size)
        samples = np.flatnonzero(np.isin(st.test_index, first))
        keep.append(offset + (3 * samples[:, None] + np.arange(3)).ravel())
    return counts, np.sort(np.concatenate(keep))


def _firsts(ids: NDArray[np.int64]) -> NDArray[np.int64]:
    """The index of each experiment's first row."""
    return np.unique(ids, return_index=True)[1]


def _at_bound(x: float, lower: float, upper: float, step: float) -> str | None:
    """``"lower"`` or ``"upper"`` when the log parameter ``x`` is within ``step`` of that bound."""
    if x - lower <= step:
        return "lower"
    if upper - x <= step:
        return "upper"
    return None


def _workers(settings: IdentifySettings) -> int:
    return max(1, settings.threads if settings.threads is not None else (os.cpu_count() or 1))


def _distinct(data: Any, key: _F64) -> tuple[Any, tuple[int, ...]]:
    """``data`` (static or modal) without the rows whose ``key`` row repeats an earlier one
    exactly, and the file row numbers of those left out."""
    _, first = np.unique(key, axis=0, return_index=True)
    keep = np.sort(first)
    if keep.size == key.shape[0]:
        return data, ()
    dropped = np.setdiff1d(np.arange(key.shape[0]), keep)
    fields = {f: getattr(data, f) for f in data.__dataclass_fields__}
    out = type(data)(**{f: v[keep] if isinstance(v, np.ndarray) else v for f, v in fields.items()})
    return out, tuple(int(r) for r in data.rows[dropped])


def _check_counts(
    s: StaticData | None,
    m: ModalData | None,
    st: StepData | None,
    fitted: list[tuple[str, int]],
    duplicates: dict[str, tuple[int, ...]] | None = None,
) -> None:
    data = [d for d in (s, st, m) if d is not None]
    n_rows = sum(int(d.rows.size) for d in data)
    sources: Sequence[str] = [d.source for d in data]
    n_params = len(fitted)
    if n_rows < n_params:
        labels = ", ".join(_PARAMETERS[k][0] for k in fitted)
        copies = sum(len(v) for v in (duplicates or {}).values())
        also = f" (besides {copies} rows that repeat an earlier row exactly, counted once)" if copies else ""
        raise ConfigError(
            "rows",
            n_rows,
            f"at least {n_params} distinct data rows in all{also}, one per fitted parameter ({labels}); "
            "add rows at other poses",
            ", ".join(sources),
        )
    if m is not None and st is None and m.q.shape[0] < 3:
        raise ConfigError(
            "rows",
            int(m.q.shape[0]),
            "at least 3 modal rows: the damping ratios alone determine Kd1, Kd2, Kd4",
            m.source,
        )
