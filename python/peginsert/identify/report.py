"""What an identification found: each parameter with its standard error, the robot TOML and
the figure of the measured and fitted responses."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from os import PathLike
from typing import TYPE_CHECKING, Any

import numpy as np
import tomli_w
from numpy.typing import NDArray

from peginsert.files import write_text_atomic
from peginsert.identify.data import ModalData, StaticData, StepData
from peginsert.identify.settings import IdentifySettings
from peginsert.robot import ROBOT_FIELDS, Scara

if TYPE_CHECKING:
    from matplotlib.figure import Figure

__all__ = ["DETERMINED", "NOT_SEEN", "UNDETERMINED", "IdentificationReport", "ParameterEstimate"]

DETERMINED = "determined"
#: Standard error > value, or |correlation| > 0.95 with another fitted gain.
UNDETERMINED = "undetermined"
#: No data of the kinds given sees the gain (Kd from a static test): left at its prior value.
NOT_SEEN = "not determined by this data"


@dataclass(frozen=True)
class ParameterEstimate:
    """One gain: ``name`` the robot field (``"servo_stiffness[0]"``), ``label`` (``"Kp1"``),
    ``unit``, ``prior`` the starting value, ``value`` the fitted one (the prior when not fitted),
    ``standard_error`` (same unit; NaN when not fitted), ``status`` (``DETERMINED``,
    ``UNDETERMINED`` or ``NOT_SEEN``) and ``reason`` (why, in words)."""

    name: str
    label: str
    unit: str
    prior: float
    value: float
    standard_error: float
    status: str
    reason: str

    def to_dict(self) -> dict[str, Any]:
        """The estimate as JSON-ready values (NaN as None)."""
        se = self.standard_error
        return {
            "name": self.name,
            "label": self.label,
            "unit": self.unit,
            "prior": self.prior,
            "value": self.value,
            "standard_error": se if math.isfinite(se) else (None if math.isnan(se) else "inf"),
            "status": self.status,
            "reason": self.reason,
        }


@dataclass(frozen=True)
class IdentificationReport:
    """The result of :func:`peginsert.identify.identify`.

    Attributes
    ----------
    robot : Scara
        The identified robot: the prior with the fitted gains.
    prior_name : str
        The prior robot's name.
    parameters : tuple of ParameterEstimate
        Kp1, Kp2, Kp4, Kd1, Kd2, Kd4, fitted or not, then m4 and I4 when the payload is fitted.
    correlation_names, correlation : tuple of str, (p, p) array
        The fitted gains' labels and their correlation matrix (of the log gains, equal to that of
        the gains to first order).
    residual_rms, residual_units : dict
        Per residual kind (``"static deflection"``...), the RMS of model minus measurement at the
        solution and its unit.
    rows : dict
        Data rows per input kind (``"static"``, ``"step"``, ``"modal"``; a step test's samples).
    sources : tuple of str
        The data files.
    residual_dof : int
        Residuals minus fitted parameters.
    converged : bool
        Whether the least squares met its tolerances; ``message`` its reason.
    static, modal, step : data or None
        The data fitted (for :meth:`figure`).
    settings : IdentifySettings
        The tunables of the fit (the step model's time step).
    duplicate_rows : dict of str to tuple of int
        Per kind of data, the file rows left out as exact repeats of an earlier row.
    distinct_experiments : dict of str to (int, int)
        Per kind of data, its rows (a step test's tests) and how many distinct experiments
        they are (same pose and load: :mod:`peginsert.identify.experiments`).
    """

    robot: Scara
    prior_name: str
    parameters: tuple[ParameterEstimate, ...]
    correlation_names: tuple[str, ...]
    correlation: NDArray[np.float64]
    residual_rms: dict[str, float]
    residual_units: dict[str, str]
    rows: dict[str, int]
    sources: tuple[str, ...]
    residual_dof: int
    converged: bool
    message: str
    static: StaticData | None = None
    modal: ModalData | None = None
    step: StepData | None = None
    settings: IdentifySettings = IdentifySettings()
    duplicate_rows: dict[str, tuple[int, ...]] = field(default_factory=dict)
    distinct_experiments: dict[str, tuple[int, int]] = field(default_factory=dict)

    def parameter(self, label: str) -> ParameterEstimate:
        """The estimate labelled ``label`` (``"Kp1"``)."""
        for p in self.parameters:
            if p.label == label:
                return p
        raise KeyError(label)

    @property
    def undetermined(self) -> tuple[str, ...]:
        """Labels of the fitted gains the data does not determine."""
        return tuple(p.label for p in self.parameters if p.status == UNDETERMINED)

    @property
    def not_seen(self) -> tuple[str, ...]:
        """Labels of the gains no data of the kinds given sees (left at their prior)."""
        return tuple(p.label for p in self.parameters if p.status == NOT_SEEN)

    def figure(self) -> Figure:
        """The measured and the fitted responses, one panel per kind of data (see
        :func:`peginsert.identify.plot.identification_figure`); needs matplotlib."""
        from peginsert.identify.plot import identification_figure

        return identification_figure(self)

    def plot(self, path: str | PathLike[str]) -> None:
        """Write :meth:`figure` to ``path`` (its suffix gives the format; PNG without one)."""
        from peginsert.identify.plot import plot_identification

        plot_identification(self, path)

    def to_dict(self) -> dict[str, Any]:
        """The report as JSON-ready values."""
        corr = [[None if not math.isfinite(v) else float(v) for v in row] for row in self.correlation]
        return {
            "prior_robot": self.prior_name,
            "robot": self.robot.name,
            "sources": list(self.sources),
            "rows": dict(self.rows),
            "parameters": [p.to_dict() for p in self.parameters],
            "correlation": {"names": list(self.correlation_names), "matrix": corr},
            "residual_rms": {k: {"value": v, "unit": self.residual_units[k]} for k, v in self.residual_rms.items()},
            "residual_dof": self.residual_dof,
            "undetermined": list(self.undetermined),
            "not_determined_by_this_data": list(self.not_seen),
            "converged": self.converged,
            "message": self.message,
            "duplicate_rows": {k: list(v) for k, v in self.duplicate_rows.items()},
            "distinct_experiments": {k: {"rows": n, "distinct": d} for k, (n, d) in self.distinct_experiments.items()},
        }

    def lines(self) -> list[str]:
        """The report as text lines."""
        data = ", ".join(f"{s} ({n} rows)" for s, n in zip(self.sources, self.rows.values()))
        out = [f"peginsert identify: {self.prior_name}", f"  data          {data}"]
        out.append(f"  {'param':<6}{'prior':>12}{'identified':>14}{'std error':>12}  unit        status")
        for p in self.parameters:
            se = f"{p.standard_error:12.4g}" if not math.isnan(p.standard_error) else f"{'-':>12}"
            why = f" ({p.reason})" if p.reason and p.status != NOT_SEEN else ""
            out.append(f"  {p.label:<6}{p.prior:12.5g}{p.value:14.6g}{se}  {p.unit:<11} {p.status}{why}")
        for kind, v in self.residual_rms.items():
            out.append(f"  residual RMS  {kind}: {v:.3g} {self.residual_units[kind]}")
        names = self.correlation_names
        if len(names) > 1:
            out.append("  correlation   " + " ".join(f"{n:>7}" for n in names))
            for n, row in zip(names, self.correlation):
                out.append(f"  {n:>12}  " + " ".join(f"{v:+7.3f}" for v in row))
        if self.undetermined:
            out.append(f"  undetermined  {', '.join(self.undetermined)}: fix them, or add tests at other poses")
        if self.not_seen:
            out.append(f"  not determined by this data  {', '.join(self.not_seen)} (left at the prior's values)")
        for kind, rows in self.duplicate_rows.items():
            out.append(
                f"  duplicates    {kind}: rows {', '.join(map(str, rows))} repeat an earlier row exactly: counted once"
            )
        for kind, (n_rows, n_distinct) in self.distinct_experiments.items():
            if n_distinct < n_rows:
                what = "tests" if kind == "step" else "rows"
                plural = "s" if n_distinct > 1 else ""
                out.append(
                    f"  repeats       {kind}: {n_rows} {what} are {n_distinct} distinct experiment{plural} (same pose "
                    "and load, IdentifySettings.repeat_*): repeats average the noise but show nothing the "
                    "distinct experiments do not; degrees of freedom and rank are judged over these"
                )
        if not self.converged:
            out.append(f"  warning       the fit did not converge: {self.message}")
        return out

    def to_toml(self, path: str | PathLike[str] | None = None) -> str:
        """The identified robot as a robot TOML (every key, as ``data/adept_one.toml``): the
        fitted gains carry ``# identified: value +- se``, the header gives the data files, the
        residuals and the undetermined gains. Written to ``path`` too when given."""
        head = [
            f"# peginsert robot: {self.robot.name}",
            "#",
            "# SI units (m, kg, kg m^2, N m/rad, N m s/rad, N/m, N s/m, rad); joint order theta1 (shoulder),",
            "# theta2 (elbow), theta4 (wrist roll).",
            "#",
            "# IDENTIFIED by peginsert identify from: "
            + ", ".join(f"{s} ({n} rows, {k})" for s, (k, n) in zip(self.sources, self.rows.items())),
            f"# The other values are those of the prior robot, {self.prior_name}, taken as known.",
            "# Residual RMS (model - measurement): "
            + "; ".join(f"{k} {v:.3g} {self.residual_units[k]}" for k, v in self.residual_rms.items()),
            f"# Undetermined (standard error > value, or |correlation| > 0.95): {', '.join(self.undetermined) or 'none'}",
            f"# Not determined by this data (left at the prior's values): {', '.join(self.not_seen) or 'none'}",
            "",
        ]
        data = self.robot.to_dict()
        body = []
        for key in ROBOT_FIELDS:
            value = data[key]
            line = f"{key} = {_toml_value(value)}"
            estimates = [p for p in self.parameters if p.name.startswith(key + "[")]
            if estimates:
                line += "  # " + _gain_comment(estimates)
            body.append(line)
        text = "\n".join(head + body) + "\n"
        if path is not None:
            write_text_atomic(path, text)
        return text


def _gain_comment(estimates: list[ParameterEstimate]) -> str:
    if all(p.status == "not determined by this data" for p in estimates):
        return f"not determined by this data: the prior's values ({estimates[0].unit})"
    parts = []
    for p in estimates:
        if p.status == NOT_SEEN:
            parts.append(f"{p.label} prior")
        else:
            flag = " undetermined" if p.status == UNDETERMINED else ""
            parts.append(f"{p.label} {p.value:.6g} +- {p.standard_error:.3g}{flag}")
    return f"identified: {', '.join(parts)} ({estimates[0].unit})"


def _toml_value(value: Any) -> str:
    if isinstance(value, (tuple, list)):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    return tomli_w.dumps({"v": value}).split(" = ", 1)[1].strip()
