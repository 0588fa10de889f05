"""The measured and the fitted responses of an identification (``peginsert identify --plot``).

matplotlib is an optional dependency (``pip install 'peginsert[plot]'``), imported only when a
figure is drawn, on its own Agg canvas (never through pyplot).

Panels, one per kind of data present, in this order, each with a residual panel below it
(measured minus fitted, in the same units, on the same horizontal axis):

- **static push**: each push's measured deflection ``dx, dy`` (um, hand frame; markers) and the
  identified robot's (crosses), against the push's number;
- **step response**, one panel per test: the measured ``dx, dy`` (um, thin) and the fitted
  response (the Rust response model at the identified robot, solid) against time (s);
- **modal**: each row's measured natural frequency (Hz; markers) and the fitted one (crosses).
"""

from __future__ import annotations

from os import PathLike
from typing import TYPE_CHECKING

import numpy as np

from peginsert.identify.fit import predict_modal, predict_static, predict_step

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

    from peginsert.identify.report import IdentificationReport

__all__ = ["identification_figure", "plot_identification"]

_UM = 1e6
_MEASURED = {"dx": "#1f77b4", "dy": "#d62728"}


def identification_figure(report: IdentificationReport) -> Figure:
    """The figure of ``report``: one axes per panel (see the module's docstring), each titled
    ``"static push: ..."``, ``"step response <test>: ..."`` or ``"modal: ..."``, then the
    residual axes in the same order (titled ``"residual"``). The lines carry labels
    ``"measured dx"``, ``"fitted dx"``, ``"residual dx"``... and their data are the measured
    values, the identified robot's predictions and their difference in the plotted units
    (um, s, Hz).

    Raises
    ------
    ImportError
        When matplotlib is not installed.
    ValueError
        When the report carries no data (built by hand without it).
    """
    from peginsert.plots import matplotlib_classes

    figure_cls, canvas_cls = matplotlib_classes()
    robot = report.robot
    panels = (1 if report.static is not None else 0) + (len(report.step.tests) if report.step is not None else 0)
    panels += 1 if report.modal is not None else 0
    if panels == 0:
        raise ValueError("the report carries no data to plot")
    fig = figure_cls(figsize=(8.0, 3.6 * panels + 0.6), layout="constrained")
    canvas_cls(fig)
    grid = fig.add_gridspec(2 * panels, 1, height_ratios=[2.6, 1.0] * panels)
    axes = [fig.add_subplot(grid[2 * i, 0]) for i in range(panels)]
    residual_axes = [fig.add_subplot(grid[2 * i + 1, 0], sharex=axes[i]) for i in range(panels)]
    a = 0
    if report.static is not None:
        ax = axes[a]
        a += 1
        s = report.static
        fitted = predict_static(robot, s)
        n = np.arange(1, s.q.shape[0] + 1, dtype=float)
        for c, name in enumerate(("dx", "dy")):
            ax.plot(n, _UM * s.deflection_hand[:, c], "o", color=_MEASURED[name], mfc="none", label=f"measured {name}")
            ax.plot(n, _UM * fitted[:, c], "x", color=_MEASURED[name], label=f"fitted {name}")
        rms = report.residual_rms.get("static deflection", float("nan"))
        ax.set_title(f"static push: deflection, measured and fitted (residual RMS {rms * _UM:.3g} um)", fontsize=9)
        ax.set_ylabel("deflection, hand frame (um)")
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=7, ncols=2)
        res = residual_axes[a - 1]
        for c, name in enumerate(("dx", "dy")):
            res.plot(n, _UM * (s.deflection_hand[:, c] - fitted[:, c]), "o", ms=3, color=_MEASURED[name],
                     label=f"residual {name}")  # fmt: skip
        _residual_panel(res, "push (data row order)", "measured - fitted (um)")
    if report.step is not None:
        st = report.step
        fitted = predict_step(robot, st, report.settings)
        for k, test in enumerate(st.tests):
            ax = axes[a]
            a += 1
            i = st.samples(k)
            t = st.t_s[i]
            for c, name in enumerate(("dx", "dy")):
                ax.plot(
                    t,
                    _UM * st.deflection_hand[i, c],
                    color=_MEASURED[name],
                    lw=0.6,
                    alpha=0.5,
                    label=f"measured {name}",
                )
                ax.plot(t, _UM * fitted[i, c], color=_MEASURED[name], lw=1.4, label=f"fitted {name}")
            w = st.wrench_hand[k]
            rms = float(np.sqrt(np.mean(np.square(fitted[i, :2] - st.deflection_hand[i, :2]))))
            ax.set_title(
                f"step response {test}: q = ({', '.join(f'{np.degrees(v):.0f}' for v in st.q[k])}) deg, "
                f"step ({w[0]:.3g} N, {w[1]:.3g} N, {w[2]:.3g} N m), residual RMS {rms * _UM:.3g} um",
                fontsize=9,
            )
            ax.set_ylabel("deflection, hand frame (um)")
            ax.grid(True, alpha=0.3)
            ax.legend(fontsize=7, ncols=2)
            res = residual_axes[a - 1]
            for c, name in enumerate(("dx", "dy")):
                res.plot(t, _UM * (st.deflection_hand[i, c] - fitted[i, c]), color=_MEASURED[name], lw=0.7,
                         label=f"residual {name}")  # fmt: skip
            _residual_panel(res, "time since the step (s)", "measured - fitted (um)")
    if report.modal is not None:
        ax = axes[a]
        m = report.modal
        f, _ = predict_modal(robot, m)
        n = np.arange(1, m.q.shape[0] + 1, dtype=float)
        ax.plot(n, m.frequency_hz, "o", color="0.2", mfc="none", label="measured frequency")
        ax.plot(n, f, "x", color="#2ca02c", label="fitted frequency")
        ax.set_title("modal: natural frequencies, measured and fitted", fontsize=9)
        ax.set_ylabel("frequency (Hz)")
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=7)
        res = residual_axes[a]
        res.plot(n, m.frequency_hz - f, "o", ms=3, color="#2ca02c", label="residual frequency")
        _residual_panel(res, "mode (data row order)", "measured - fitted (Hz)")
    fig.suptitle(f"peginsert identify: {robot.name}", fontsize=10)
    return fig


def _residual_panel(ax: Axes, xlabel: str, ylabel: str) -> None:
    """The residual panel's zero line, labels and legend."""
    ax.axhline(0.0, color="0.4", lw=0.8)
    ax.set_title("residual", fontsize=8, loc="left")
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel, fontsize=8)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=6, ncols=2)


def plot_identification(report: IdentificationReport, path: str | PathLike[str]) -> None:
    """Write :func:`identification_figure` to ``path`` (its suffix gives the format; PNG
    without one), atomically."""
    from peginsert.plots import save_figure

    save_figure(identification_figure(report), path)
