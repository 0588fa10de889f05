"""The whole of ``peginsert study`` as one library call (:func:`run`): the nominal plan, the
Monte Carlo study of it, the worst case, the robust plans, the contributors and a what-if. The
command line parses its options into a :class:`~peginsert.study.config.StudyConfig` and the
keywords of :func:`run`, calls it and prints the :class:`StudyReport`: its
:meth:`~StudyReport.to_dict` is ``peginsert study --json`` and :meth:`~StudyReport.summary` the
text summary.
"""

from __future__ import annotations

import contextlib
import tempfile
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field, replace
from os import PathLike
from pathlib import Path
from typing import Any

from peginsert._toml import tomllib
from peginsert.errors import ParameterError
from peginsert.files import check_output_file
from peginsert.planner import Plan, plan_insertion
from peginsert.progress import phase_progress, plan_progress
from peginsert.study.config import StudyConfig
from peginsert.study.contributors import DEFAULT_CONTRIBUTOR_SETTINGS, ContributorsResult, contributors_of
from peginsert.study.evaluator import STUDY_STATUSES
from peginsert.study.plan_evaluator import PlanEvaluator
from peginsert.study.report import study_dict, study_report, what_if_dict
from peginsert.study.robust import RobustForms, find_robust_plans
from peginsert.study.runner import DEFAULT_SCHEDULER_TIMEOUT_S, StudyResult, run_study
from peginsert.study.storage import check_study_directory, read_column
from peginsert.study.tolerances import ToleranceSpec
from peginsert.study.what_if import ReweightedEstimate, apply_changes, reweighted_success
from peginsert.study.worst_case import WorstCaseResult, find_worst_case

__all__ = ["StudyReport", "WhatIf", "run"]


@dataclass(frozen=True)
class WhatIf:
    """The same study run again with changed tolerances (same seed, sampler and ``n``).

    Attributes
    ----------
    change : str
        The change as given (``"peg_chamfer_width.sigma*=0.5"`` or a TOML file's path).
    quantities : tuple of str
        The quantities it changed.
    config : StudyConfig
        The changed study.
    result : StudyResult
        Its summary (its rows are not kept).
    robust : RobustForms or None
        Its robust plans (None when the study designs none).
    reweighted : ReweightedEstimate
        The changed success estimated from the first study's rows, re-weighted.
    """

    change: str
    quantities: tuple[str, ...]
    config: StudyConfig
    result: StudyResult
    robust: RobustForms | None
    reweighted: ReweightedEstimate


@dataclass(frozen=True)
class StudyReport:
    """What :func:`run` found.

    Attributes
    ----------
    config : StudyConfig
        The study as run (the options applied).
    plan : Plan
        The nominal scenario's plan; its ``config.plan`` motion is the one studied.
    result : StudyResult or None
        The Monte Carlo study of that motion; None when the nominal scenario has no such motion
        (then :attr:`reason` says why and nothing else ran).
    worst : WorstCaseResult or None
        The worst case over the tolerance box (None when not searched).
    robust : RobustForms or None
        The robust plans (None when ``config.robust_probability`` is 0).
    contributors : ContributorsResult or None
        What to tighten, from the study's rows.
    what_if : WhatIf or None
        The study again with changed tolerances, when asked for.
    timings_s : dict of str to float
        Wall time of each phase (s): ``plan``, ``study``, ``worst_case``, ``robust``,
        ``contributors``, ``what_if`` (those that ran), and ``total``.
    figures : tuple of str
        The figures written with ``plot`` (:func:`~peginsert.study.plots.study_figure_paths`;
        empty without).
    """

    config: StudyConfig
    plan: Plan
    result: StudyResult | None
    worst: WorstCaseResult | None = None
    robust: RobustForms | None = None
    contributors: ContributorsResult | None = None
    what_if: WhatIf | None = None
    timings_s: dict[str, float] = field(default_factory=dict)
    figures: tuple[str, ...] = ()

    @property
    def studied(self) -> bool:
        """Whether the nominal plan had the motion to study (then :attr:`result` holds it)."""
        return self.result is not None

    @property
    def reason(self) -> str | None:
        """Why nothing was studied (None when it was)."""
        if self.studied:
            return None
        return f"the nominal scenario has no {self.config.plan} plan to study: {self.plan.verdict}"

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON data, what ``peginsert study --json`` prints (see
        :func:`~peginsert.study.report.study_dict`; ``elapsed_s`` is the whole run's, and
        ``timings_s`` has each phase's). Without a studied motion: ``{"studied": False,
        "reason": ...}``."""
        if self.result is None:
            return {"studied": False, "reason": self.reason}
        motion = getattr(self.plan, self.config.plan)
        assert motion is not None
        summary = study_dict(
            self.result,
            plan_cycle_time_s=motion.cycle_time_s,
            force_limit_n=self.config.scenario.force_limit,
            worst=self.worst,
            robust=self.robust,
            plan_form=self.config.plan,
            touch_triggered=motion.touch_triggered,
            simulation=self.config.scenario.simulation_table(),
            contributors=None if self.contributors is None else self.contributors.to_dict(),
        )
        summary["studied"] = True
        summary["cell"] = self._cell()
        summary["controller"] = summary["cell"]["controller"]
        summary["study_elapsed_s"] = summary["elapsed_s"]
        summary["elapsed_s"] = self.timings_s.get("total", summary["elapsed_s"])
        summary["timings_s"] = dict(self.timings_s)
        if self.figures:
            summary["figures"] = list(self.figures)
        if self.what_if is not None:
            w = self.what_if
            changed = study_dict(
                replace(w.result, out_dir=None),
                plan_cycle_time_s=motion.cycle_time_s,
                force_limit_n=self.config.scenario.force_limit,
                worst=None,
                robust=w.robust,
            )
            summary["what_if"] = what_if_dict(w.change, w.quantities, summary, changed, w.reweighted.to_dict())
        return summary

    def _cell(self) -> dict[str, Any]:
        """The sensor and the controller the touch-triggered forms are designed and verified for."""
        s = self.config.scenario
        sensor = self.config.sensor if self.config.sensor is not None else s.sensor
        c = s.controller
        delay = None if sensor is None else c.timing(sensor)
        return {
            "sensor": None if sensor is None else sensor.to_dict(),
            "controller": c.to_dict()
            | ({} if delay is None else {"reaction_delay_s": [delay.min_delay, delay.max_delay]}),
            "sensor_text": "none: the unguarded forms only"
            if sensor is None
            else f"wrist, {sensor.measure} force > {sensor.threshold_n:g} N every {1e3 * sensor.sample_period:g} ms, "
            f"{sensor.noise_n:g} N rms noise, signal {1e3 * sensor.latency:g} ms later",
            "controller_text": c.describe(sensor),
        }

    def summary(self) -> str:
        """The text summary ``peginsert study`` prints (its first line gives the whole run's time)."""
        if self.result is None:
            return f"peginsert study: {self.reason}"
        return study_report(self.to_dict())


def _what_if_change(config: StudyConfig, change: str) -> tuple[str, ToleranceSpec, tuple[str, ...]]:
    spec, names = apply_changes(config.tolerances, change)
    return change, spec, tuple(names)


def run(
    config: StudyConfig,
    *,
    worst_case: bool = True,
    what_if: str | None = None,
    out_dir: str | PathLike[str] | None = None,
    resume: bool = False,
    chunk_size: int | None = None,
    executor: str = "local",
    scheduler: str | None = None,
    scheduler_file: str | None = None,
    scheduler_timeout_s: float = DEFAULT_SCHEDULER_TIMEOUT_S,
    progress: bool = True,
    plot: str | PathLike[str] | None = None,
    overwrite: bool = True,
    plan: Plan | None = None,
    on_phase: Callable[[str], None] | None = None,
) -> StudyReport:
    """Run the study ``config`` as ``peginsert study`` does.

    1. Plan the nominal scenario (``config.scenario``) and take its ``config.plan`` motion.
    2. The Monte Carlo study of that motion over ``config.tolerances``
       (:func:`~peginsert.study.runner.run_study`: ``config.n`` rows, its sampler and seed).
    3. The worst case over the tolerance box (``worst_case``).
    4. The robust plans, when ``config.robust_probability > 0``.
    5. The contributors (what to tighten), from the rows.
    6. With ``what_if``, the same study with changed tolerances, beside the first and the
       first's rows re-weighted.

    Parameters
    ----------
    config : StudyConfig
        The study (``StudyConfig.default()``, ``StudyConfig.from_toml(path)``).
    worst_case : bool, default True
        Search the worst case.
    what_if : str, optional
        A change of the tolerances: ``"QUANTITY.FIELD OP VALUE"`` (comma-separated, e.g.
        ``"peg_chamfer_width.sigma*=0.5"``) or a TOML file's path whose ``[tolerances]`` replace
        those it lists (:func:`~peginsert.study.what_if.apply_changes`); checked before anything
        runs.
    out_dir : path, optional
        Keep the rows as Parquet chunks with a manifest there (resumable); without it they live
        in a scratch directory until the report is built.
    resume : bool, default False
        Continue the study held in ``out_dir``.
    chunk_size : int, optional
        Rows per chunk (default: ``config.chunk_size``, or on a resume the study's own).
    executor, scheduler, scheduler_file, scheduler_timeout_s
        Where the chunks run (:func:`~peginsert.study.runner.run_study`): ``"local"`` (every
        core) or ``"dask"`` on the cluster at ``scheduler`` (``tcp://HOST:PORT``) or of
        ``scheduler_file``.
    progress : bool, default True
        Progress bars (stderr, when a terminal) through every long phase.
    plot : path, optional
        Draw the study (:func:`~peginsert.study.plots.plot_study`: the distributions at
        ``plot``, the contributors and the robust plans beside it) while its rows exist; every
        file is checked before any work.
    overwrite : bool, default True
        Whether the figures may replace existing files (``peginsert study`` passes its
        ``--force``: without it, an existing file is refused before any work).
    plan : Plan, optional
        The nominal scenario's plan, when it is already made (``plan_insertion(config.scenario)``;
        with the baseline for ``config.plan = "baseline"``): step 1 is then skipped.
    on_phase : callable, optional
        Called with each phase's name as it starts (``"plan"``, ``"study"``, ...).

    Returns
    -------
    StudyReport
        Its :meth:`~StudyReport.to_dict` is ``peginsert study --json``. A nominal scenario
        without the motion to study is an outcome, not an error: ``report.studied`` is False
        and ``report.reason`` says why.

    Raises
    ------
    PeginsertError
        On a bad ``what_if``, an ``out_dir`` no study can use, or a ``plan`` of another scenario,
        before any work.
    StudyInterrupted
        Ctrl-C during the Monte Carlo study: the chunks done are kept in ``out_dir``.
    """
    changed = None if what_if is None else _what_if_change(config, what_if)
    if plan is not None and tomllib.loads(plan.scenario.to_toml()) != tomllib.loads(config.scenario.to_toml()):
        raise ParameterError("plan", "a plan of another scenario", "the plan of config.scenario")
    if out_dir is not None:  # a directory no study could use is refused before the nominal plan
        check_study_directory(out_dir, resume=resume)
    if plot is not None:  # every figure's file, before the work
        from peginsert.plots import check_plot_path
        from peginsert.study.plots import study_figure_paths

        inputs = [out_dir, what_if if what_if is not None and Path(what_if).is_file() else None]
        for figure in study_figure_paths(plot).values():
            check_plot_path(figure, field="plot")
            check_output_file("plot", figure, overwrite=overwrite, inputs=inputs)
    timings: dict[str, float] = {}
    start = time.perf_counter()

    @contextlib.contextmanager
    def phase(name: str) -> Iterator[None]:
        if on_phase is not None:
            on_phase(name)
        t0 = time.perf_counter()
        try:
            yield
        finally:
            timings[name] = time.perf_counter() - t0

    if plan is None:
        with phase("plan"), plan_progress(config.scenario, enabled=progress, name="study: the nominal plan"):
            plan = plan_insertion(config.scenario, baseline=config.plan == "baseline")
    if getattr(plan, config.plan) is None:
        timings["total"] = time.perf_counter() - start
        return StudyReport(config, plan, None, timings_s=timings)
    evaluator = PlanEvaluator.from_plan(plan, form=config.plan)
    with contextlib.ExitStack() as scope:
        rows = out_dir
        if rows is None:
            # The contributors and the figure need the rows: without out_dir they stay in a scratch directory.
            rows = scope.enter_context(tempfile.TemporaryDirectory(prefix="peginsert-study-"))
        with phase("study"):
            result = run_study(
                config.tolerances,
                evaluator,
                n=config.n,
                sampler=config.sampler,  # type: ignore[arg-type]
                seed=config.seed,
                chunk_size=config.chunk_size if chunk_size is None and not resume else chunk_size,
                out_dir=rows,
                resume=resume,
                executor=executor,
                scheduler=scheduler,
                scheduler_file=scheduler_file,
                scheduler_timeout_s=scheduler_timeout_s,
                progress=progress,
            )
        worst = None
        if worst_case:
            with phase("worst_case"), phase_progress("study: the worst case", enabled=progress):
                worst = find_worst_case(config.tolerances, evaluator, seed=config.seed)
        robust = None
        if config.robust_probability > 0:
            with phase("robust"), phase_progress("study: the robust plans", enabled=progress):
                robust = find_robust_plans(config)
        kept = result if out_dir is not None else replace(result, out_dir=None)
        probability = (
            config.robust_probability if config.robust_probability > 0 else DEFAULT_CONTRIBUTOR_SETTINGS.probability
        )
        with phase("contributors"), phase_progress("study: what to tighten", enabled=progress):
            found = contributors_of(rows, probability=probability)
        what = None
        if changed is not None:
            with phase("what_if"):
                what = _run_what_if(config, evaluator, rows, changed, progress)
        report = StudyReport(config, plan, kept, worst, robust, found, what, timings)
        if plot is not None:
            from peginsert.study.plots import plot_study

            with phase("plot"), phase_progress("study: the figures", enabled=progress):
                drawn = plot_study(
                    replace(result, out_dir=str(rows)), report.to_dict(), plot, robust=robust, config=config
                )
            report = replace(report, figures=tuple(drawn))
        timings["total"] = time.perf_counter() - start
        return report


def _run_what_if(
    config: StudyConfig,
    evaluator: PlanEvaluator,
    rows: str | PathLike[str],
    changed: tuple[str, ToleranceSpec, tuple[str, ...]],
    progress: bool,
) -> WhatIf:
    change, spec, names = changed
    changed_config = config.replace(tolerances=spec)
    with tempfile.TemporaryDirectory(prefix="peginsert-what-if-") as scratch:
        result = run_study(
            spec,
            evaluator,
            n=config.n,
            sampler=config.sampler,  # type: ignore[arg-type]
            seed=config.seed,
            chunk_size=config.chunk_size,
            out_dir=scratch,
            progress=progress,
        )
    robust = None
    if config.robust_probability > 0:
        with phase_progress("study: the what-if's robust plans", enabled=progress):
            robust = find_robust_plans(changed_config)
    # The studied rows re-weighted to the changed tolerances, beside the simulation.
    columns = {q: read_column(rows, q) for q in names}
    success = read_column(rows, "status") == STUDY_STATUSES.index("inserted")
    estimate = reweighted_success(
        config.tolerances,
        spec,
        columns,
        success,
        change=change,
        min_ess=DEFAULT_CONTRIBUTOR_SETTINGS.min_ess,
        confidence=DEFAULT_CONTRIBUTOR_SETTINGS.confidence,
    )
    return WhatIf(change, names, changed_config, replace(result, out_dir=None), robust, estimate)
