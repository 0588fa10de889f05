"""Verifying a plan that comes as a file (``peginsert verify``): a plan file or an Adept V+
program read into the controller :class:`~peginsert.program.Program` it runs, its command
verified on the cell's nominal part and, with a study, judged on the study's parts exactly as
the study judges its robust forms."""

from __future__ import annotations

from dataclasses import dataclass
from os import PathLike
from typing import Any

from peginsert.errors import ConfigError, ParameterError
from peginsert.files import read_text_checked
from peginsert.plan_file import FORMS, PlanFile, nominal_verdict
from peginsert.planner import Motion, verify_motion
from peginsert.program import Program
from peginsert.scenario import Scenario
from peginsert.study.rare import (
    RareEventSettings,
    estimate_failure,
    plan_severity,
    ppm_text,
    rare_certifies,
    rare_text,
)
from peginsert.vplus import read_vplus

__all__ = ["LoadedPlan", "Verification", "load_plan", "verify_plan"]


@dataclass(frozen=True)
class LoadedPlan:
    """A plan read from a file, in the cell it is verified in.

    Attributes
    ----------
    source : str
        The file.
    kind : {"plan file", "V+ program"}
    form : str or None
        The plan file's form (None for a V+ program).
    program : Program
    scenario : Scenario
        The cell: the plan file's own, ``--config``'s, or the study's (with its sensor).
    window_start_s, cycle_time_s : float
        When its verification starts and its latest cycle time (s).
    judged_until_s : float or None
        Until when a population judgement simulates it (None: the whole motion).
    plan_file : PlanFile or None
        The plan file as read.
    """

    source: str
    kind: str
    form: str | None
    program: Program
    scenario: Scenario
    window_start_s: float
    cycle_time_s: float
    judged_until_s: float | None
    plan_file: PlanFile | None = None


def load_plan(path: str | PathLike[str], *, config: str | PathLike[str] | None = None, study: Any = None) -> LoadedPlan:
    """Read ``path``, a plan file (JSON) or a V+ program, and the cell to verify it in: the
    scenario TOML ``config`` if given; else a plan file's own cell; else (a V+ program) the
    study's nominal scenario with its sensor, or the embedded default scenario.

    Raises
    ------
    ConfigError
        On a malformed file (naming its key, or a V+ program's line), or a program that reacts
        to a sensor in a cell without one.
    """
    source = str(path)
    text = read_text_checked("FILE", path)
    cell = None if config is None else Scenario.from_toml(config)
    if text.lstrip().startswith("{"):
        pf = PlanFile.read(path)
        s = pf.scenario if cell is None else cell
        program = pf.program
        kind, form, judged = "plan file", pf.form, pf.judged_until_s
    else:
        if cell is not None:
            s = cell
        elif study is not None:
            s = study.scenario.replace(sensor=study.sensor if study.sensor is not None else study.scenario.sensor)
        else:
            s = Scenario.default()
        program = read_vplus(
            text, full_speed=s.robot.quill_full_speed, robot_acceleration=s.robot.quill_acceleration, source=source
        )
        pf, kind, form, judged = None, "V+ program", None, None
    if program.touch_triggered and s.sensor is None:
        raise ConfigError(
            "[sensor]",
            None,
            f"a cell with a wrist sensor: the program reacts to signal {program.reaction.signal if program.reaction else ''} "
            "(give --config a scenario with a [sensor] table)",
            source,
        )
    return LoadedPlan(
        source, kind, form, program, s, program.window_start(s.timing), program.cycle_time(s.timing), judged, pf
    )


@dataclass(frozen=True)
class Verification:
    """What :func:`verify_plan` found.

    Attributes
    ----------
    plan : LoadedPlan
    motion : Motion
        The verification on the cell's nominal part.
    nominal : dict
        Its verdict (:func:`~peginsert.plan_file.nominal_verdict`).
    population : dict or None
        With a study: the rows judged (``covers``, ``n``, ``seed``, ``sampler``, ``config``), the
        success, its interval, the statuses and the peak p99
        (:meth:`~peginsert.study.judgement.Judgement.to_dict`), and the study's request.
    """

    plan: LoadedPlan
    motion: Motion
    nominal: dict[str, Any]
    population: dict[str, Any] | None

    @property
    def safe(self) -> bool:
        """Safe on the nominal part and, with a study that asks for a probability, inserting at
        least that fraction of the rows judged; for a request the rows are too few to show
        (:func:`~peginsert.study.certify.needs_rare_estimate`), certified by the failure rate's
        importance-sampling estimate instead: the upper end of its interval at most ``1 - p``."""
        if not self.nominal["safe"]:
            return False
        p = self.population
        if p is None or not p["probability"]:
            return True
        rare = p.get("rare_event")
        if rare is not None:
            return rare_certifies(rare, p["probability"])
        return bool(p["success_probability"] is not None and p["success_probability"] >= p["probability"])

    @property
    def failure(self) -> str:
        """Why not :attr:`safe`, in words (empty when safe)."""
        if not self.nominal["safe"]:
            n = self.nominal
            return f"NOT SAFE on the nominal part: {n['status']}, peak {_fmt(n['peak_force_n'], '.4g')} N of {n['force_limit_n']:g} N"
        p = self.population
        if p is not None and not self.safe:
            rare = p.get("rare_event")
            if rare is not None:
                return (
                    f"NOT CERTIFIED on the population: {ppm_text(rare['failure_ci'][1])} failing at the upper end "
                    f"of the estimate's interval, at most {ppm_text(1.0 - p['probability'])} allowed "
                    f"({100 * p['probability']:g} % asked for)"
                )
            return (
                f"SHORT on the population: {100 * p['success_probability']:.2f} % of {p['n']} parts inserted, "
                f"{100 * p['probability']:g} % asked for"
            )
        return ""

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON data: the file, its kind and form, the program's moves, both verdicts."""
        lp = self.plan
        return {
            "file": lp.source,
            "kind": lp.kind,
            "form": lp.form,
            "touch_triggered": lp.program.touch_triggered,
            "window_start_s": lp.window_start_s,
            "cycle_time_s": lp.cycle_time_s,
            "safe": self.safe,
            "nominal": self.nominal,
            "population": self.population,
        }

    def lines(self) -> list[str]:
        """The report as text."""
        lp, n = self.plan, self.nominal
        s = lp.scenario
        what = (
            FORMS[lp.form] if lp.form else ("a touch-triggered program" if lp.program.touch_triggered else "a program")
        )
        moves = len(lp.program.moves) + (0 if lp.program.reaction is None else len(lp.program.reaction.crossing) + 1)
        out = [
            f"peginsert verify: {lp.source} ({lp.kind}: {what}, {moves} moves)",
            f"  cell          {s.robot.name}; force limit {s.force_limit:g} N {s.force_limit_kind}"
            + ("" if s.sensor is None else f"; wrist sensor; controller {s.controller.describe(s.sensor)}"),
            f"  nominal part  {'SAFE' if n['safe'] else 'NOT SAFE'} ({n['status']}): cycle {_fmt(n['cycle_time_s'], '.3f')} s, "
            f"peak {_fmt(n['peak_force_n'], '.4g')} N of {s.force_limit:g} N",
        ]
        p = self.population
        if p is None:
            out.append("  population    not judged (--study FILE|default judges it over a study's population)")
        else:
            lo, hi = p["success_ci"]
            out.append(
                f"  population    {100 * p['success_probability']:.2f} % inserted (95 % CI {100 * lo:.2f} - {100 * hi:.2f} %) "
                f"of {p['covers']}; peak p99 {_fmt(p['peak_force_p99_n'], '.4g')} N"
            )
            out.append("                " + ", ".join(f"{k} {v}" for k, v in p["counts"].items()))
            if p.get("rare_event") is not None:
                out.append(f"  failure rate  {rare_text(p['rare_event'])}")
            if p["probability"]:
                out.append(
                    f"                the study asks for {100 * p['probability']:g} %"
                    + (
                        f": more than its {p['n']} rows can show, so the estimate's upper end decides"
                        if p.get("rare_event") is not None
                        else ""
                    )
                )
        out.append(f"  verdict       {'SAFE' if self.safe else self.failure}")
        return out


def verify_plan(
    plan: LoadedPlan,
    *,
    study: Any = None,
    n: int | None = None,
    progress: bool = True,
    rare_settings: RareEventSettings | None = None,
) -> Verification:
    """Verify ``plan`` on its cell's nominal part and, with a ``study``
    (:class:`~peginsert.study.StudyConfig`), judge it on the study's held-out rows (its first
    :func:`~peginsert.study.certify.heldout_size`; ``n`` rows instead when given), as the study judges a robust
    form: the same rows and noise keys, the same evaluator, so the same figure. Where the study's
    request is more than its rows can show (:func:`~peginsert.study.certify.needs_rare_estimate`),
    the plan's failure rate is also estimated by importance sampling over the population
    (:func:`~peginsert.study.rare.estimate_failure`, ``rare_settings``, default the study's ``rare``), from the stream the study
    drew its own estimate of the form from (its seed, the plan file's form and design size), so a
    plan the study exported gets the study's figure; that estimate decides :attr:`Verification.safe`."""
    if n is not None and not (isinstance(n, int) and n >= 1):
        raise ParameterError("n", n, "a whole number >= 1 (the study's rows judged), or None for its held-out rows")
    s = plan.scenario
    motion = verify_motion(s, plan.program.command(s.timing), plan.window_start_s, plan.cycle_time_s, plan.program)
    nominal = nominal_verdict(motion, s)
    population = None
    if study is not None:
        from peginsert.progress import phase_progress
        from peginsert.study.certify import needs_rare_estimate
        from peginsert.study.judgement import first_level_of, heldout_normals, heldout_rows, judge_evaluator
        from peginsert.study.plan_evaluator import PlanEvaluator

        inputs, keys = heldout_rows(study, n)
        evaluator = PlanEvaluator.of_command(
            s, plan.program.command(s.timing), plan.window_start_s, plan.cycle_time_s, stop_time=plan.judged_until_s
        )
        with phase_progress(f"verify: {len(keys)} parts of the study", enabled=progress):
            j = judge_evaluator(evaluator, inputs, keys)
        population = {
            "covers": f"the study's first {j.n} rows (seed {study.seed}, {study.sampler})",
            "seed": study.seed,
            "sampler": study.sampler,
            "probability": study.robust_probability,
            **j.to_dict(),
            "rare_event": None,
        }
        if needs_rare_estimate(study):
            # The rows it was judged on are the estimate's first level, as in the study.
            first = first_level_of(j, heldout_normals(study, n), s.force_limit)
            with phase_progress("verify: the failure rate, by importance sampling", enabled=progress):
                estimate = estimate_failure(
                    plan_severity(evaluator, s.force_limit),
                    study.tolerances,
                    rng=_rare_stream(plan, study),
                    settings=study.rare if rare_settings is None else rare_settings,
                    first_level=first,
                    target=1.0 - study.robust_probability,
                )
            population["rare_event"] = estimate.to_dict()
    return Verification(plan, motion, nominal, population)


def _fmt(x: float | None, spec: str) -> str:
    """A figure of the report, or ``n/a`` where there is none (a run that did not finish)."""
    return "n/a" if x is None else format(x, spec)


def _rare_stream(plan: LoadedPlan, study: Any) -> Any:
    """The generator of a plan's rare-event estimate: the one the study drew its estimate of the
    plan file's form from (its seed, the form, the design size), so that an exported plan gets
    the study's figure; for a V+ program (no form, no design), a stream of its own."""
    from peginsert.study.sampling import derived_generator

    pf = plan.plan_file
    population = pf.population if pf is not None else None
    if pf is not None and population is not None and population.get("design_samples") is not None:
        return derived_generator(study.seed, "rare-event", pf.form, int(population["design_samples"]))
    return derived_generator(study.seed, "rare-event", "verify", plan.source)
