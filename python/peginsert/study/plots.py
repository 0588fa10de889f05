"""The distributions of a study: peak force (with the limit), outcomes, and the peak force
against each sampled quantity. Drawn on an Agg canvas, never through pyplot (see
:mod:`peginsert.plots`)."""

from __future__ import annotations

from os import PathLike
from typing import Any

import numpy as np

from peginsert.plots import _matplotlib, _save
from peginsert.study.report import _UNITS
from peginsert.study.runner import StudyResult
from peginsert.study.storage import iter_chunks, read_manifest

__all__ = ["plot_study"]


def plot_study(result: StudyResult, summary: dict[str, Any], path: str | PathLike[str], *, max_points: int = 20000) -> None:
    """Draw a finished study: a histogram of the peak force with the limit, the outcome counts,
    and scatter plots of peak force against each varied quantity (at most ``max_points``
    points, spread evenly over the indices). Needs the study's rows, read from
    ``result.out_dir`` at most 8 bytes a row (``peginsert study --plot`` keeps them in a scratch
    directory when no ``--out`` is given); without them only the summary panels are drawn."""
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
            unit, scale = _UNITS.get(name, ("", 1.0))
            a.scatter(rows["sample"][name] * scale, rows["sample_peak"], s=2, alpha=0.3, color="tab:blue")
            a.axhline(limit, color="tab:red", ls="--", lw=1)
            a.ticklabel_format(axis="x", useOffset=False)
            a.locator_params(axis="x", nbins=3)  # long tick labels (19.9925 mm) stay apart
            a.set_xlabel(f"{name} ({unit})" if unit else name)
            a.set_ylabel("peak force (N)")
    fig.tight_layout()
    _save(fig, path)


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
