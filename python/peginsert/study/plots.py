"""The figures of a study, one question each (:func:`plot_study`): how the peak force and the
outcomes are distributed (with the peak force against each sampled quantity); what to tighten
(:func:`plot_contributors`: a tornado chart and the success by decile of the leading
contributors); and the robust plans (each form's force histories, and success against cycle
time). Drawn on an Agg canvas, never through pyplot (see :mod:`peginsert.plots`)."""

from __future__ import annotations

from os import PathLike
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from peginsert.insertion import simulate_insertion_batch
from peginsert.plots import matplotlib_classes as _matplotlib
from peginsert.plots import save_figure as _save
from peginsert.study.plan_evaluator import scenario_rows_of
from peginsert.study.report import DISPLAY_UNITS, trend_word
from peginsert.study.runner import StudyResult
from peginsert.study.sampling import case_keys, sample_inputs
from peginsert.study.storage import iter_chunks, read_manifest
from peginsert.trigger import TouchTriggered

if TYPE_CHECKING:
    from matplotlib.figure import Figure

    from peginsert.study.config import StudyConfig
    from peginsert.study.robust import RobustForms

#: Held-out parts whose force histories the figure draws, per robust form.
HISTORY_PARTS = 4
#: The colour of each robust form, in both panels.
_FORM_COLOURS = {
    "touch_varying": "tab:green",
    "touch_segments": "tab:blue",
    "varying": "tab:purple",
    "segments": "tab:orange",
    "constant": "tab:gray",
}

__all__ = ["plot_contributors", "plot_study", "study_figure_paths"]


def study_figure_paths(path: str | PathLike[str]) -> dict[str, Path]:
    """The files :func:`plot_study` writes for ``path``, by what they show: ``"distributions"``
    at ``path`` itself, ``"contributors"`` and ``"robust"`` beside it as
    ``<stem>-contributors<suffix>`` and ``<stem>-robust<suffix>`` (the same format)."""
    p = Path(path)
    return {
        "distributions": p,
        "contributors": p.with_name(f"{p.stem}-contributors{p.suffix}"),
        "robust": p.with_name(f"{p.stem}-robust{p.suffix}"),
    }


def plot_study(
    result: StudyResult,
    summary: dict[str, Any],
    path: str | PathLike[str],
    *,
    max_points: int = 20000,
    robust: RobustForms | None = None,
    config: StudyConfig | None = None,
) -> dict[str, Figure]:
    """Draw a finished study as a set of figures, one question each (their files:
    :func:`study_figure_paths`):

    - **distributions** (at ``path``): how the peak force is spread against the limit (a
      histogram), the outcome counts, and the peak force against each varied quantity (at most
      ``max_points`` points, spread evenly over the indices). Needs the study's rows, read from
      ``result.out_dir`` at most 8 bytes a row (``peginsert study --plot`` keeps them in a
      scratch directory when no ``--out`` is given); without them only the summary panels;
    - **contributors**, with the summary's contributors: what to tighten
      (:func:`plot_contributors`);
    - **robust**, with the study's ``robust`` plans and ``config``: each achieved form's force
      histories over the same few held-out parts (re-simulated with samples), one panel per form
      on a linear time axis, and each form's held-out success with its interval against its
      cycle time.

    Returns the figures written, by file name (matplotlib's ``Figure``, each on its own Agg
    canvas)."""
    paths = study_figure_paths(path)
    limit = summary["force_limit_n"]
    out = {str(paths["distributions"]): _distributions_figure(result, summary, max_points)}
    _save(out[str(paths["distributions"])], paths["distributions"])
    contrib = summary.get("contributors")
    if contrib and contrib["quantities"]:
        rows = f"the {summary['n']} rows of the study"
        out[str(paths["contributors"])] = plot_contributors(contrib, paths["contributors"], source=rows)
    if robust is not None and config is not None and any(f.achieved for f in robust.forms.values()):
        out[str(paths["robust"])] = _robust_figure(robust, config, limit)
        _save(out[str(paths["robust"])], paths["robust"])
    return out


def _distributions_figure(result: StudyResult, summary: dict[str, Any], max_points: int) -> Figure:
    """The peak force's histogram with the limit, the outcomes, and the scatter plots."""
    figure_cls, canvas_cls = _matplotlib()
    rows = None if result.out_dir is None else _plot_rows(result.out_dir, max_points)
    varied = [] if rows is None else [k for k in rows["sample"] if np.ptp(rows["sample"][k]) > 0]
    n_scatter = len(varied)
    cols = 3
    n_rows = 1 + (n_scatter + cols - 1) // cols
    fig = figure_cls(figsize=(11.0, 3.2 * n_rows))
    canvas_cls(fig)
    ax = fig.add_subplot(n_rows, cols, (1, 2))
    limit = summary["force_limit_n"]
    if rows is not None:
        peak = rows["peak_force_n"]
        ax.hist(peak[np.isfinite(peak)], bins=80, color="tab:blue", alpha=0.8)
    pk = summary["peak_force_n"]
    ax.axvline(limit, color="tab:red", ls="--", label=f"limit {limit:g} N")
    for q in ("p50", "p99"):
        if pk.get(q) is not None:
            ax.axvline(pk[q], color="0.4", ls=":", label=f"{q} {pk[q]:.1f} N")
    ax.set_xlabel("verified peak contact force (N)")
    ax.set_ylabel("cases")
    ax.set_title(f"{summary['n']} cases: {100 * summary['success_probability']:.1f} % inserted under the limit")
    ax.legend(fontsize=8)
    ax2 = fig.add_subplot(n_rows, cols, 3)
    counts = summary["counts"]
    ax2.barh(list(counts), list(counts.values()), color="tab:gray")
    ax2.set_xlabel("cases")
    ax2.set_title("outcomes")
    if rows is not None:
        for i, name in enumerate(varied):
            a = fig.add_subplot(n_rows, cols, cols + 1 + i)
            unit, scale = DISPLAY_UNITS.get(name, ("", 1.0))
            a.scatter(rows["sample"][name] * scale, rows["sample_peak"], s=2, alpha=0.3, color="tab:blue")
            a.axhline(limit, color="tab:red", ls="--", lw=1)
            a.ticklabel_format(axis="x", useOffset=False)
            a.locator_params(axis="x", nbins=3)  # long tick labels (19.9925 mm) stay apart
            a.set_xlabel(f"{name} ({unit})" if unit else name)
            a.set_ylabel("peak force (N)")
    fig.suptitle(f"the study's {summary['n']} cases: the peak force and the outcomes", fontsize=10)
    fig.tight_layout()
    return fig


def plot_contributors(contributors: dict[str, Any], path: str | PathLike[str], *, source: str) -> Figure:
    """Draw what to tighten, from a contributors table (``ContributorsResult.to_dict()``, as
    ``peginsert study --analyze DIR --json`` prints it): the tornado chart of every varied
    quantity's share of failure and of the peak force's variance, then the success by decile of
    each leading contributor with the requested probability. ``source`` says what the rows are
    (in the title). Returns the figure written (on its own Agg canvas)."""
    figure_cls, canvas_cls = _matplotlib()
    regions = contributors["regions"]
    cols = 3
    bin_rows = (len(regions) + cols - 1) // cols
    n_quantities = max(len(contributors["quantities"]), 1)
    tornado_height = max(3.2, 0.45 * n_quantities + 1.2)
    fig = figure_cls(figsize=(11.0, tornado_height + 3.2 * bin_rows))
    canvas_cls(fig)
    grid = fig.add_gridspec(1 + bin_rows, cols, height_ratios=[tornado_height] + [3.2] * bin_rows)
    _plot_tornado(fig.add_subplot(grid[0, :]), contributors)
    for i, region in enumerate(regions):
        _plot_bins(fig.add_subplot(grid[1 + i // cols, i % cols]), region, contributors["confidence"])
    fig.suptitle(f"what to tighten: {source}", fontsize=10)
    fig.tight_layout()
    _save(fig, path)
    return fig


def _plot_tornado(ax: Any, c: dict[str, Any]) -> None:
    """The contributors as a tornado chart: per quantity (ranked, largest at the top), its share
    of failure and of the peak force's variance, with their intervals."""
    qs = c["quantities"]
    y = np.arange(len(qs))[::-1]
    for offset, key, colour, label in (
        (0.2, "failure", "tab:red", "share of failure"),
        (-0.2, "force", "tab:blue", "share of peak-force variance"),
    ):
        v = np.array([np.nan if q[f"{key}_share"] is None else q[f"{key}_share"] for q in qs], dtype=float)
        lo = np.array([np.nan if q[f"{key}_ci"][0] is None else q[f"{key}_ci"][0] for q in qs], dtype=float)
        hi = np.array([np.nan if q[f"{key}_ci"][1] is None else q[f"{key}_ci"][1] for q in qs], dtype=float)
        ax.barh(y + offset, np.nan_to_num(v), height=0.38, color=colour, alpha=0.8, label=label)
        ax.errorbar(
            np.nan_to_num(v),
            y + offset,
            xerr=[np.nan_to_num(v - lo), np.nan_to_num(hi - v)],
            fmt="none",
            ecolor="0.2",
            capsize=2,
            lw=0.8,
        )
    ax.set_yticks(y)
    ax.set_yticklabels([f"{q['name']} (more: {trend_word(q)})" for q in qs], fontsize=9)
    ax.axvline(0.0, color="0.3", lw=0.8)
    ax.set_xlabel(f"first-order share ({100 * c['confidence']:.0f} % CI)")
    ax.set_title(f"what to tighten: contributors to failure and to peak force ({c['method']})")
    ax.legend(fontsize=7, loc="lower right")


def _plot_bins(ax: Any, r: dict[str, Any], confidence: float) -> None:
    """Success by decile of one leading contributor with Clopper-Pearson intervals, the requested
    probability, and the range meeting it when there is one."""
    unit, scale = DISPLAY_UNITS.get(r["name"], ("", 1.0))
    edges = np.asarray(r["edges"], dtype=float) * scale
    mid = 0.5 * (edges[1:] + edges[:-1])
    s = 100 * np.asarray(r["success"], dtype=float)
    ci = 100 * np.asarray(r["ci"], dtype=float)
    ax.errorbar(mid, s, yerr=[s - ci[:, 0], ci[:, 1] - s], fmt="o-", ms=3, capsize=2, color="tab:green")
    ax.axhline(100 * r["probability"], color="tab:red", ls="--", lw=1, label=f"requested {100 * r['probability']:g} %")
    if r["success_range"] is not None:
        ax.axvspan(
            r["success_range"][0] * scale,
            r["success_range"][1] * scale,
            color="tab:green",
            alpha=0.15,
            label="range meeting it",
        )
    ax.ticklabel_format(axis="x", useOffset=False)
    ax.locator_params(axis="x", nbins=3)
    ax.set_xlabel(f"{r['name']} ({unit})" if unit else r["name"])
    ax.set_ylabel(f"success (%, {100 * confidence:.0f} % CI)")
    ax.set_title(f"success by decile: {r['name']}", fontsize=8)
    ax.legend(fontsize=6)


def _robust_figure(robust: RobustForms, config: StudyConfig, limit: float) -> Figure:
    """Each achieved form's force histories (a panel each, linear time) and the success
    against cycle time."""
    from peginsert.study.robust import FORM_NAMES

    figure_cls, canvas_cls = _matplotlib()
    histories = _form_histories(robust, config)
    cols = 3
    n_rows = (len(histories) + 1 + cols - 1) // cols
    fig = figure_cls(figsize=(11.0, 3.4 * n_rows))
    canvas_cls(fig)
    parts = 0
    for i, (form, runs) in enumerate(histories.items()):
        ax = fig.add_subplot(n_rows, cols, i + 1)
        for t_ms, force in runs:
            ax.plot(t_ms, force, color=_FORM_COLOURS[form], lw=0.8, alpha=0.8)
        parts = max(parts, len(runs))
        ax.axhline(limit, color="tab:red", ls="--", lw=1, label=f"limit {limit:g} N")
        ax.set_xlabel("time from first contact (ms)")
        ax.set_ylabel("resultant contact force (N)")
        ax.set_title(FORM_NAMES[form], fontsize=8)
        ax.legend(fontsize=6, loc="lower right")
    _plot_tradeoff(fig.add_subplot(n_rows, cols, len(histories) + 1), robust)
    fig.suptitle(
        f"robust plans ({100 * robust.probability:g} % requested): force histories on {parts} held-out parts, "
        "and held-out success against cycle time",
        fontsize=10,
    )
    fig.tight_layout()
    return fig


def _form_histories(robust: RobustForms, config: StudyConfig) -> dict[str, list[tuple[NDArray[Any], NDArray[Any]]]]:
    """Per achieved form, the resultant contact force (N) against the time from first contact
    (ms, from 5 ms before it) on the study's first :data:`HISTORY_PARTS` rows (held-out
    parts), re-simulated with samples; parts that never touch are left out."""
    s = config.scenario
    inputs = sample_inputs(
        config.tolerances,
        sampler=config.sampler,  # type: ignore[arg-type]
        seed=config.seed,
        n=config.n,
        start=0,
        stop=min(HISTORY_PARTS, config.n),
    )
    rows = scenario_rows_of(s, inputs)
    keys = case_keys(config.seed, 0, len(rows))
    sensor = config.sensor if config.sensor is not None else s.sensor
    out: dict[str, list[tuple[NDArray[Any], NDArray[Any]]]] = {}
    for plan in robust.forms.values():
        if not plan.achieved or plan.command is None:
            continue
        command = plan.command
        end = plan.cycle_time_s
        if not isinstance(command, TouchTriggered):
            # The unguarded forms: from 5 ms before the earliest contact to 0.1 s after the latest.
            end = min(end, command.time_to_reach(plan.parameters["standoff_depth_m"] + 1.5e-3) + 0.1)
        batch = simulate_insertion_batch(
            s.robot,
            s.q0,
            rows,
            [command.window(plan.window_start)],
            s.contact,
            sensor=sensor if isinstance(command, TouchTriggered) else None,
            controller=s.controller,
            case_keys=keys,
            duration=end - plan.window_start + 0.01,
            dt=s.dt,
            sample_every=10,
            force_scale=s.force_limit,
            tolerances=s.step_tolerances,
        )
        force = np.linalg.norm(batch.force_hand, axis=2)
        runs = []
        for i in range(len(rows)):
            t0 = batch.first_contact[i]
            if np.isfinite(t0):
                keep = batch.t >= t0 - 5e-3
                runs.append((1e3 * (batch.t[keep] - t0), force[i][keep]))
        out[plan.form] = runs
    return out


def _plot_tradeoff(ax: Any, robust: RobustForms) -> None:
    """Held-out success (with its interval) against cycle time, one point per achieved form."""
    from peginsert.study.robust import FORM_NAMES

    for plan in robust.forms.values():
        if not plan.achieved:
            continue
        lo, hi = plan.heldout_ci
        y = 100 * plan.heldout_success
        ax.errorbar(
            [plan.cycle_time_s],
            [y],
            yerr=[[y - 100 * lo], [100 * hi - y]],
            fmt="o",
            capsize=3,
            color=_FORM_COLOURS[plan.form],
            label=FORM_NAMES[plan.form],
        )
    ax.axhline(
        100 * robust.probability, color="tab:red", ls="--", lw=1, label=f"requested {100 * robust.probability:g} %"
    )
    ax.set_xscale("log")
    ax.set_xlabel("cycle time (s, log)")
    ax.set_ylabel("held-out success (%, 95 % CI)")
    ax.set_title("success against cycle time")
    # Below the axes, so that no interval is hidden.
    ax.legend(fontsize=6, loc="upper center", bbox_to_anchor=(0.5, -0.22), ncol=2)


def _plot_rows(out_dir: str, max_points: int) -> dict[str, Any]:
    """What the figure needs from a study directory, in one pass over its chunks and at most 8
    bytes a row: every peak force, and the sampled quantities of at most ``max_points`` rows
    spread evenly over the indices (with their peak forces)."""
    manifest = read_manifest(out_dir)
    quantities, n = list(manifest["quantities"]), int(manifest["n"])
    pick = np.unique(np.linspace(0, n - 1, min(n, max_points)).astype(np.int64))
    peaks: list[np.ndarray] = []
    parts: dict[str, list[np.ndarray]] = {q: [] for q in ["peak_force_n", *quantities]}
    for table in iter_chunks(out_dir, ["index", *parts]):
        keep = np.isin(table.column("index").to_numpy(), pick, assume_unique=True)
        peaks.append(table.column("peak_force_n").to_numpy())
        for q, part in parts.items():
            part.append(table.column(q).to_numpy()[keep])
    sample = {q: np.concatenate(v) if v else np.empty(0) for q, v in parts.items()}
    return {
        "peak_force_n": np.concatenate(peaks) if peaks else np.empty(0),
        "sample_peak": sample.pop("peak_force_n"),
        "sample": sample,
    }
