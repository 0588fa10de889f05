"""Figures of a plan, after the paper's Figs. 3 and 4: the arm's step response and the crossing
profile it gives, and the verified force and depth histories of each planned motion.

matplotlib is an optional dependency (``pip install 'peginsert[plot]'``), imported only when a
figure is drawn. Figures are drawn on their own Agg canvas (``matplotlib.figure.Figure`` with
``FigureCanvasAgg``), never through pyplot: nothing here changes the user's backend or opens a
window.
"""

from __future__ import annotations

import math
import textwrap
from os import PathLike, fspath
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from peginsert.errors import ParameterError
from peginsert.files import atomic_path
from peginsert.geometry import crossing_depth
from peginsert.planner import Motion, Plan
from peginsert.response import Response

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

    from peginsert.sensor import WristSensor

__all__ = ["check_plot_path", "matplotlib_classes", "plot_plan", "plot_response", "save_figure"]

#: Figure width (in) and the default resolution (dots per inch).
_WIDTH = 11.0
_DPI = 120
#: Colours: deflection x, y, yaw; force of the limit's kind, axial force; command, actual, speed.
_C = {
    "x": "tab:blue",
    "y": "tab:orange",
    "yaw": "tab:green",
    "force": "tab:blue",
    "axial": "tab:purple",
    "limit": "tab:red",
    "cmd": "0.35",
    "depth": "tab:blue",
    "speed": "tab:green",
    "phase": "0.55",
    "sensor": "tab:brown",
}
#: How long before the first contact the force panels begin (s).
_BEFORE_CONTACT_S = 0.05
_MOTIONS = (
    ("varying", "varying-speed plan"),
    ("segments", "constant-speed segments"),
    ("baseline", "baseline (constant speed)"),
)
#: The shade of each phase behind the force and depth panels.
_PHASE_COLOURS = {
    "approach": "#e8e8e8",
    "guard": "#e8e8e8",
    "touch": "#fde2c8",
    "chamfer": "#fbd0d0",
    "bore": "#d6e9f8",
    "settle": "#e0f0e0",
}


def plot_plan(plan: Plan, path: str | PathLike[str], *, dpi: int = _DPI) -> Figure:
    """Draw a plan into one image file.

    Top row (if the planner got that far): the arm's response to the step wrench at the
    insertion pose, deflection ``x, y`` (mm) and yaw (mrad) in the hand frame against time (the
    paper's Fig. 3), and the chamfer-crossing profile ``z_plan(t)`` it gives (mm), with the
    varying plan's commanded and actual depth through the crossing. Then one row per verified
    motion -- the varying-speed plan, its constant-speed segments, the baseline -- as in the
    paper's Fig. 4: left, the contact force of the limit's kind and the axial force (N) with the
    limit (from 50 ms before the first contact); right, the commanded and actual tip depth (mm)
    and the commanded speed (mm/s, a linear axis: a stop is a zero). Each motion's time axis is
    its own, zero at its first contact; the phases are shaded and named in a legend. A
    touch-triggered motion (a scenario with a wrist sensor) is titled so, and its force panel
    marks the sensor's threshold, the sample that detected the touch and the controller's
    reaction. A plan without a motion (infeasible, or no safe plan)
    gets a panel saying why, with the capture and floor-force numbers.

    Parameters
    ----------
    plan : Plan
        What :func:`~peginsert.planner.plan_insertion` returned.
    path : str or path-like
        The file to write; the format follows the suffix (``.png``, also ``.pdf``, ``.svg``,
        ...; PNG without one).
    dpi : int, default 120
        Resolution of raster formats.

    Returns
    -------
    matplotlib.figure.Figure
        The figure written, on its own Agg canvas: its axes in the order drawn (each panel
        followed by its twin axis, if any), for a caller to inspect or save again.

    Raises
    ------
    ImportError
        When matplotlib is not installed.
    ParameterError
        On ``"path"`` for a suffix matplotlib cannot write.
    """
    figure_cls, canvas_cls = matplotlib_classes()
    motions = [(label, m) for attr, label in _MOTIONS if (m := getattr(plan, attr)) is not None]
    has_top = plan.response is not None
    has_text = plan.varying is None
    rows = int(has_top) + len(motions) + int(has_text)
    heights = [2.3] * (rows - int(has_text)) + [1.9] * int(has_text)
    fig = figure_cls(figsize=(_WIDTH, 1.0 + sum(heights)), dpi=dpi, layout="constrained")
    canvas_cls(fig)
    grid = fig.add_gridspec(rows, 2, height_ratios=heights)
    row = 0
    if has_top:
        assert plan.response is not None
        ax = fig.add_subplot(grid[row, 0])
        _draw_deflection(ax, plan.response, crossing_end=_crossing_end(plan))
        ax.set_title(_wrench_title(plan), fontsize=9)
        _draw_crossing(fig.add_subplot(grid[row, 1]), plan)
        row += 1
    for label, m in motions:
        if m.command is not None:
            label = f"touch-triggered {label}"
        _draw_force(fig.add_subplot(grid[row, 0]), plan, m, label)
        _draw_depth(fig.add_subplot(grid[row, 1]), plan, m)
        row += 1
    if has_text:
        _draw_reasons(fig.add_subplot(grid[row, :]), plan)
    fig.suptitle(_plan_title(plan), fontsize=11)
    save_figure(fig, path)
    return fig


def plot_response(
    response: Response,
    path: str | PathLike[str],
    *,
    wrench: Any = None,
    frame: str = "hand",
    q0: Any = None,
    title: str | None = None,
    dpi: int = _DPI,
) -> Figure:
    """Draw a step response (the paper's Fig. 3): the tool's deflection ``x, y`` (mm) and yaw
    (mrad) against time, and below them their rates (mm/s, mrad/s).

    Parameters
    ----------
    response : Response
        From :func:`~peginsert.response.simulate_response`; samples past a failure (NaN) are
        left out and the status is named in the title.
    path : str or path-like
        The file to write (format from the suffix, PNG without one).
    wrench : array_like, shape (3,), optional
        The step wrench ``(Fx, Fy, tau_z)`` (N, N, N m), for the title.
    frame : str, default "hand"
        The wrench's frame, for the title.
    q0 : array_like, shape (3,), optional
        The pose the servo holds ``(theta1, theta2, theta4)`` (rad), for the title (in degrees).
    title : str, optional
        The figure's title (default: one naming the wrench, the pose and the status).
    dpi : int, default 120
        Resolution of raster formats.

    Returns
    -------
    matplotlib.figure.Figure
        The figure written; its axes: the deflection's, the rates', then the yaw twin of each.

    Raises
    ------
    ImportError
        When matplotlib is not installed.
    ParameterError
        On ``"path"`` for a suffix matplotlib cannot write.
    """
    figure_cls, canvas_cls = matplotlib_classes()
    fig = figure_cls(figsize=(_WIDTH, 7.0), dpi=dpi, layout="constrained")
    canvas_cls(fig)
    top, bottom = fig.subplots(2, 1, sharex=True)
    _draw_deflection(top, response)
    top.set_xlabel("")
    _draw_three(
        bottom,
        response.t,
        response.deflection_rate,
        ("dx/dt", "dy/dt", "dyaw/dt"),
        ("rate x, y (mm/s)", "yaw rate (mrad/s)"),
    )
    bottom.set_xlabel("time since the step (s)")
    if title is None:
        what = (
            "step response"
            if wrench is None
            else "step response to " + _wrench_text(np.asarray(wrench, dtype=float), frame)
        )
        if q0 is not None:
            pose = ", ".join(f"{math.degrees(float(a)):.1f}" for a in np.asarray(q0, dtype=float))
            what += f" at theta = ({pose}) deg"
        title = f"{what}\ntool deflection in the hand frame (cf. the paper's Fig. 3)"
        if not response.ok:
            title += f" -- run ended: {response.status.label}"
    fig.suptitle(title, fontsize=11)
    save_figure(fig, path)
    return fig


# -- panels ----------------------------------------------------------------------------------------


def _draw_deflection(ax: Axes, response: Response, *, crossing_end: float | None = None) -> None:
    _draw_three(ax, response.t, response.deflection, ("x", "y", "yaw"), ("deflection x, y (mm)", "yaw (mrad)"))
    ax.set_xlabel("time since the step (s)")
    if crossing_end is not None and math.isfinite(crossing_end):
        ax.axvline(crossing_end, color=_C["phase"], ls=":", lw=1)
        ax.annotate(
            f"peg enters the bore\nt = {crossing_end * 1e3:.1f} ms",
            (crossing_end, 0.04),
            xycoords=("data", "axes fraction"),
            xytext=(4, 0),
            textcoords="offset points",
            fontsize=7,
            color="0.3",
        )


def _draw_three(
    ax: Axes, t: NDArray[np.float64], v: NDArray[np.float64], names: tuple[str, str, str], labels: tuple[str, str]
) -> None:
    """x and y (m -> mm) on ``ax``, yaw (rad -> mrad) on a twin axis, with one legend."""
    ok = np.isfinite(v).all(axis=1)
    h1 = ax.plot(t[ok], 1e3 * v[ok, 0], color=_C["x"], label=names[0])
    h2 = ax.plot(t[ok], 1e3 * v[ok, 1], color=_C["y"], label=names[1])
    ax.set_ylabel(labels[0])
    ax.axhline(0.0, color="0.8", lw=0.8)
    ax.grid(True, alpha=0.3)
    twin = ax.twinx()
    h3 = twin.plot(t[ok], 1e3 * v[ok, 2], color=_C["yaw"], ls="--", label=names[2])
    twin.set_ylabel(labels[1], color=_C["yaw"])
    twin.tick_params(axis="y", colors=_C["yaw"])
    handles = h1 + h2 + h3
    ax.legend(handles, [str(h.get_label()) for h in handles], fontsize=8, loc="best")
    if t.size:
        ax.set_xlim(float(t[0]), float(t[-1]))


def _draw_crossing(ax: Axes, plan: Plan) -> None:
    s = plan.scenario
    ax.set_title("chamfer crossing: planned tip depth from the response", fontsize=9)
    ax.set_xlabel("time since the peg meets the chamfer (s)")
    ax.set_ylabel("tip depth (mm)")
    ax.grid(True, alpha=0.3)
    z_cross = crossing_depth(s.peg, s.hole)
    ax.axhline(1e3 * z_cross, color=_C["phase"], ls=":", lw=1)
    ax.annotate(
        "end of the chamfer",
        (0.99, 1e3 * z_cross),
        xycoords=("axes fraction", "data"),
        xytext=(0, 3),
        textcoords="offset points",
        fontsize=7,
        color="0.3",
        ha="right",
    )
    if plan.crossing is None:
        ax.text(0.5, 0.5, "no crossing profile", transform=ax.transAxes, ha="center")
        return
    t_c, z_c = plan.crossing
    ax.plot(t_c, 1e3 * z_c, color="k", lw=2, label="z_plan(t): crossing profile")
    t_end = float(t_c[-1]) if t_c.size and float(t_c[-1]) > 0 else 0.1
    lo, hi = -0.08 * t_end, 1.15 * t_end
    shown = [1e3 * z_c, np.array([1e3 * z_cross])]
    m = plan.varying
    if m is not None:
        spans = {name: (a, b) for name, a, b in m.profile.phase_spans(m.cycle_time_s)}
        if "chamfer" in spans:
            t0, _ = spans["chamfer"]
            t_ver = m.verification.t + m.window_start - t0
            sel = (t_ver >= lo) & (t_ver <= hi)
            cmd, actual = 1e3 * m.verification.depth_cmd[sel], 1e3 * m.verification.depth[sel]
            ax.plot(t_ver[sel], cmd, color=_C["cmd"], ls="--", lw=1, label="varying plan: quill command (leads)")
            ax.plot(t_ver[sel], actual, color=_C["depth"], lw=1, label="varying plan: actual tip depth")
            shown += [cmd[t_ver[sel] >= 0], actual[t_ver[sel] >= 0]]
    values = np.concatenate(shown)
    values = values[np.isfinite(values)]
    if values.size:
        pad = 0.1 * max(float(np.ptp(values)), 0.05)
        ax.set_ylim(float(values.min()) - pad, float(values.max()) + 2 * pad)
    ax.set_xlim(lo, hi)
    ax.legend(fontsize=8, loc="upper left")


def _draw_force(ax: Axes, plan: Plan, m: Motion, label: str) -> None:
    s = plan.scenario
    ver = m.verification
    t0 = _contact_time(m)
    t = ver.t + m.window_start - t0
    f = ver.force_hand
    kind = s.force_limit_kind
    measures = {
        "resultant": np.linalg.norm(f, axis=1) if f.size else np.zeros(0),
        "axial": np.abs(f[:, 2]) if f.size else np.zeros(0),
        "lateral": np.hypot(f[:, 0], f[:, 1]) if f.size else np.zeros(0),
    }
    main = kind if kind in measures else "resultant"
    ax.plot(t, measures[main], color=_C["force"], lw=1.4, label=f"{main} |F|" if main == "resultant" else main)
    if main != "axial":
        ax.plot(t, measures["axial"], color=_C["axial"], lw=0.9, alpha=0.8, label="axial |Fz|")
    limit_label = f"limit {s.force_limit:g} N ({kind}" + (
        ", per contact: not sampled)" if kind not in measures else ")"
    )
    ax.axhline(s.force_limit, color=_C["limit"], ls="--", lw=1.2, label=limit_label)
    ax.set_ylabel("contact force (N)")
    ax.set_xlabel(_time_label(m))
    ax.grid(True, alpha=0.3)
    top = max(
        s.force_limit,
        float(np.nanmax(measures[main])) if measures[main].size and np.isfinite(measures[main]).any() else 0.0,
    )
    ax.set_ylim(0.0, 1.22 * top)
    if t.size:
        # From shortly before the first contact: a guarded descent creeps for most of the window.
        ax.set_xlim(max(float(t[0]), -_BEFORE_CONTACT_S), float(t[-1]))
    if m.command is not None and s.sensor is not None:
        _mark_touch(ax, s.sensor, m, t0)
    _mark_phases(ax, m, t0)
    verdict = "safe" if m.safe else "NOT safe"
    ax.set_title(f"{label}: {m.cycle_time_s:.3f} s, verified peak {kind} {m.peak_force_n:.4g} N, {verdict}", fontsize=9)
    ax.legend(fontsize=7, loc="upper right")


def _draw_depth(ax: Axes, plan: Plan, m: Motion) -> None:
    s = plan.scenario
    ver = m.verification
    t0 = _contact_time(m)
    t = ver.t + m.window_start - t0
    ax.plot(t, 1e3 * ver.depth_cmd, color=_C["cmd"], ls="--", lw=1, label="commanded depth")
    ax.plot(t, 1e3 * ver.depth, color=_C["depth"], lw=1.3, label="actual tip depth")
    ax.axhline(0.0, color="0.8", lw=0.8)
    ax.axhline(1e3 * crossing_depth(s.peg, s.hole), color="0.8", lw=0.8, ls=":")
    ax.set_ylabel("tip depth (mm)")
    ax.set_xlabel(_time_label(m))
    ax.grid(True, alpha=0.3)
    if t.size:
        ax.set_xlim(float(t[0]), float(t[-1]))
        # The command's speed, exact at its knots, over the same window.
        lo, hi = float(t[0]) + t0, float(t[-1]) + t0
        knots = m.profile.knots[:, 0]
        tt = np.unique(np.concatenate([np.linspace(lo, hi, 2000), knots[(knots >= lo) & (knots <= hi)]]))
        _, v = m.profile.sample(tt)
        # A linear axis, so that a stop (the varying crossing is stop-and-go) shows as zero.
        twin = ax.twinx()
        twin.plot(tt - t0, 1e3 * v, color=_C["speed"], lw=1, alpha=0.9, label="commanded speed")
        twin.set_ylim(0.0, 1.08 * max(1e3 * float(np.max(v)), 1e-9))
        twin.set_ylabel("commanded speed (mm/s)", color=_C["speed"])
        twin.tick_params(axis="y", colors=_C["speed"])
        h1, l1 = ax.get_legend_handles_labels()
        h2, l2 = twin.get_legend_handles_labels()
        ax.legend(h1 + h2, l1 + l2, fontsize=7, loc="center right")
    _mark_phases(ax, m, t0, labels=False)
    ax.set_title(
        f"depth and speed: final depth {m.final_depth * 1e3:.3f} mm (target {s.insertion_depth * 1e3:g} mm)", fontsize=9
    )


def _draw_reasons(ax: Axes, plan: Plan) -> None:
    """A text panel: why there is no plan, with the numbers."""
    s = plan.scenario
    f = plan.feasibility
    cap = f.capture
    lines = textwrap.wrap(plan.verdict, 110)
    lines += [
        "",
        (
            f"capture: {'yes' if bool(cap.captured) else 'NO'}    margin {float(cap.margin) * 1e3:.3f} mm    "
            f"L_exact {float(cap.L_exact) * 1e3:.3f} mm    L_paper (corrected eq. 1) {float(cap.L_paper) * 1e3:.3f} mm"
        ),
        f"chamfer angle {math.degrees(f.chamfer_angle):.1f} deg, friction {s.friction:g}",
        (
            f"required correction: dx {f.correction[0] * 1e3:.3f} mm, dy {f.correction[1] * 1e3:.3f} mm, "
            f"dyaw {f.correction[2] * 1e3:.3f} mrad"
        ),
    ]
    if f.floor_forces_n:
        forces = ", ".join(f"{k} {v:.1f} N" for k, v in f.floor_forces_n.items())
        lines.append(f"quasi-static floor forces: {forces}")
    lines.append(f"limit: {s.force_limit:g} N ({s.force_limit_kind})")
    ax.axis("off")
    ax.text(0.01, 0.95, "\n".join(lines), transform=ax.transAxes, va="top", ha="left", family="monospace", fontsize=9)


def _mark_touch(ax: Axes, sensor: WristSensor, m: Motion, t0: float) -> None:
    """A touch-triggered motion: the sensor's threshold (of its measure), the sample that
    detected the touch and the controller's reaction, on the force panel's time axis."""
    ax.axhline(
        sensor.threshold_n,
        color=_C["sensor"],
        ls="-.",
        lw=1.0,
        label=f"sensor threshold {sensor.threshold_n:g} N ({sensor.measure})",
    )
    for when, what, style in ((m.detect_time, "detected", "-"), (m.react_time, "reaction", "--")):
        if math.isfinite(when):
            ax.axvline(
                when - t0,
                color=_C["sensor"],
                ls=style,
                lw=1.0,
                label=f"{what} {1e3 * (when - t0):.1f} ms after contact",
            )


def _mark_phases(ax: Axes, m: Motion, t0: float, *, labels: bool = True) -> None:
    """Each phase inside the axes' time range shaded in its own colour (:data:`_PHASE_COLOURS`),
    dotted lines at the boundaries; with ``labels``, the phases named in a legend of their own
    (a name written at its phase would be clipped or overlap where phases are short)."""
    lo, hi = ax.get_xlim()
    handles, names = [], []
    for name, a, b in m.profile.phase_spans(m.cycle_time_s):
        x = a - t0
        if lo < x < hi:
            ax.axvline(x, color=_C["phase"], ls=":", lw=0.9)
        start, end = max(x, lo), min(b - t0, hi)
        if end > start:
            colour = _PHASE_COLOURS.get(name, "0.9")
            # "_": not in the panel's own legend, which the caller draws.
            handles.append(ax.axvspan(start, end, color=colour, alpha=0.35, lw=0, zorder=0, label=f"_{name}"))
            names.append(name)
    if labels and handles:
        phases = ax.legend(handles, names, fontsize=6, loc="lower right", ncol=len(handles))
        ax.add_artist(phases)  # kept when the caller's ax.legend() replaces the axes' legend


# -- helpers ---------------------------------------------------------------------------------------


def _contact_time(m: Motion) -> float:
    """Profile time of first contact; the window's start if the motion never touches."""
    first = m.verification.first_contact
    return m.window_start + (first if math.isfinite(first) else 0.0)


def _time_label(m: Motion) -> str:
    touched = math.isfinite(m.verification.first_contact)
    return "time since first contact (s)" if touched else "time since the verification starts (s), no contact"


def _crossing_end(plan: Plan) -> float | None:
    return None if plan.crossing is None else float(plan.crossing[0][-1])


def _wrench_text(w: NDArray[np.float64], frame: str) -> str:
    return f"(Fx, Fy, tau_z) = ({w[0]:.1f} N, {w[1]:.1f} N, {w[2] * 1e3:.2f} mN m) in the {frame} frame"


def _wrench_title(plan: Plan) -> str:
    if plan.step_wrench is None:
        return "step response at the insertion pose"
    return "step response to " + _wrench_text(plan.step_wrench, "hand")


def _plan_title(plan: Plan) -> str:
    s = plan.scenario
    mis = s.misalignment
    head = (
        f"{s.robot.name}: {s.peg.width * 1e3:g} mm peg, clearance {(s.hole.width - s.peg.width) * 5e2:g} mm/side, "
        f"misalignment ({float(mis.dx) * 1e3:g} mm, {float(mis.dy) * 1e3:g} mm, {math.degrees(float(mis.dyaw)):g} deg), "
        f"limit {s.force_limit:g} N {s.force_limit_kind}"
    )
    if plan.varying is None:
        return head + "\n" + ("INFEASIBLE" if not plan.feasibility.feasible else "NO SAFE PLAN")
    full = s.robot.quill_full_speed
    touch = "touch-triggered " if plan.varying.command is not None else ""
    parts = [f"{touch}varying-speed plan {plan.varying.cycle_time_s:.3f} s"]
    if plan.segments is not None:
        parts.append(f"segments {plan.segments.cycle_time_s:.3f} s")
    if plan.baseline is not None:
        v = float(np.max(np.abs(plan.baseline.profile.knots[:, 2])))
        parts.append(f"constant speed ({100 * v / full:.3g} %) {plan.baseline.cycle_time_s:.3f} s")
        parts.append(f"speedup {plan.speedup:.1f}x")
    return head + "\n" + ", ".join(parts) + ("" if plan.ok else " -- NOT SAFE")


def matplotlib_classes() -> tuple[type[Figure], Any]:
    """matplotlib's ``Figure`` and Agg canvas, or an ImportError that says how to get them."""
    try:
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure
    except ImportError as e:
        raise ImportError(
            "peginsert's plots need matplotlib, an optional dependency: pip install 'peginsert[plot]'",
            name="matplotlib",
        ) from e
    return Figure, FigureCanvasAgg


def check_plot_path(path: str | PathLike[str], *, field: str = "path") -> str:
    """The format a figure written to ``path`` will have (its suffix, ``"png"`` without one),
    checked before any work is done; ``field`` names the path in the error.

    Raises
    ------
    ImportError
        When matplotlib is not installed.
    ParameterError
        On ``field`` for a suffix matplotlib cannot write.
    """
    _, canvas_cls = matplotlib_classes()
    fmt = Path(fspath(path)).suffix.lower().lstrip(".") or "png"
    supported = canvas_cls.get_supported_filetypes()
    if fmt not in supported:
        raise ParameterError(
            field, fspath(path), f"a file name ending in one of {', '.join('.' + k for k in sorted(supported))}"
        )
    return fmt


def save_figure(fig: Figure, path: str | PathLike[str]) -> None:
    """Write ``fig`` in the format of ``path``'s suffix (PNG without one), atomically: a figure
    that fails mid-write leaves the old file as it was."""
    fmt = check_plot_path(path)
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format=fmt)
