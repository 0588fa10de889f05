"""The one plan a command's files hold: the recommended form of ``peginsert plan`` or of
``peginsert study`` (or the one ``--form`` names), as a :class:`~peginsert.plan_file.PlanFile`
with the :class:`~peginsert.planner.Motion` verified on the nominal part, from which every file
(V+, CSV, the plan file) is written."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from peginsert.errors import ParameterError
from peginsert.plan_file import PlanFile, nominal_verdict
from peginsert.planner import Motion, Plan, verify_motion
from peginsert.planner.margins import Margin, plan_margins

__all__ = ["Chosen", "chosen_of_plan", "chosen_of_study"]


@dataclass(frozen=True)
class Chosen:
    """The plan to export: the file's content and the motion verified on the nominal part.

    Attributes
    ----------
    plan_file : PlanFile
        What every file holds.
    motion : Motion
        Its verification on the nominal part (the CSV's measured columns).
    margins : dict of str to Margin or None
        Its margins on the assumptions, when computed.
    """

    plan_file: PlanFile
    motion: Motion
    margins: dict[str, Margin] | None


def chosen_of_plan(plan: Plan, form: str | None = None) -> Chosen:
    """The plan's ``form`` (``"varying"``, ``"segments"`` or ``"baseline"``; default: the
    recommended one). ``ParameterError`` on ``"--form"`` when the plan has no such safe motion."""
    name = plan.recommended_form if form is None else form
    if name is None:
        raise ParameterError("--form", form, f"a form the plan verified safe (none did: {plan.verdict})")
    if name not in ("varying", "segments", "baseline"):
        raise ParameterError("--form", name, "varying, segments or baseline")
    motion: Motion | None = getattr(plan, name)
    if motion is None or not motion.safe or motion.program is None:
        why = "it has none" if motion is None else "it did not verify safe"
        raise ParameterError("--form", name, f"a form the plan verified safe ({name}: {why})")
    s = plan.scenario
    margins = plan.margins if name == plan.recommended_form else plan_margins(s, motion)
    key = f"touch_{name}" if motion.touch_triggered and name != "baseline" else name
    program = motion.program
    pf = PlanFile(
        key,
        program,
        s,
        program.window_start(s.timing),
        program.cycle_time(s.timing),
        None,
        nominal_verdict(motion, s),
        margins={q: m.to_dict() for q, m in (margins or {}).items()} or None,
    )
    return Chosen(pf, motion, margins)


def chosen_of_study(report: Any, form: str | None = None) -> Chosen:
    """A study's robust ``form`` (default: the recommended one), verified on the nominal part
    too. ``ParameterError`` on ``"--form"`` when the study designed no such plan, naming why."""
    from peginsert.study.robust import judged_until

    robust = report.robust
    if robust is None:
        raise ParameterError("--form", form, "a study with robust plans (--robust P, P > 0)")
    if form is None:
        best = robust.recommended
        if best is None:
            raise ParameterError(
                "--form",
                None,
                f"a form certified at the request ({100 * robust.probability:g} %, the lower end of its held-out "
                "interval): none is; name one with --form",
            )
        form = best.form
    if form not in robust.forms:
        raise ParameterError("--form", form, f"one of {', '.join(robust.forms)}")
    f = robust.forms[form]
    if not f.achieved or f.program is None:
        raise ParameterError("--form", form, f"a form the study achieved ({form}: {f.reason})")
    config = report.config
    s = config.scenario
    if form.startswith("touch_"):
        s = s.replace(sensor=config.sensor if config.sensor is not None else s.sensor)
    program = f.program
    motion = verify_motion(s, f.command, f.window_start, f.cycle_time_s, program)
    result = report.result
    population = {
        "covers": f"the study's first {f.heldout_samples} rows, held out from its design on {f.design_samples} other parts",
        "probability": robust.probability,
        "success_probability": f.heldout_success,
        "success_ci": list(f.heldout_ci),
        "heldout_samples": f.heldout_samples,
        "design_samples": f.design_samples,
        "design_success": f.design_success,
        "peak_force_p99_n": None if not math.isfinite(f.peak_force_p99_n) else f.peak_force_p99_n,
        "judged": f.judged,
        "certified_by": f.certified_by,
        "rare_event": None if f.rare is None else f.rare.to_dict(),
    }
    study = {
        "config_hash": result.config_hash,
        "seed": config.seed,
        "n": config.n,
        "sampler": config.sampler,
        "design_rows": list(robust.design_rows),
        "heldout_rows": list(robust.heldout_rows),
    }
    pf = PlanFile(
        form,
        program,
        s,
        f.window_start,
        f.cycle_time_s,
        judged_until(f, s),
        nominal_verdict(motion, s),
        population,
        study,
    )
    return Chosen(pf, motion, None)
