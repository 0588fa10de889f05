"""The readable summary of ``peginsert study`` and its JSON object."""

from __future__ import annotations

import math
from typing import Any

from peginsert.study.robust import FORM_NAMES, RobustForms
from peginsert.study.runner import StudyResult
from peginsert.study.worst_case import WorstCaseResult

__all__ = ["study_dict", "study_report"]

_UNITS = {"dx": ("mm", 1e3), "dy": ("mm", 1e3), "dyaw": ("deg", 180 / math.pi), "dz": ("mm", 1e3), "peg_width": ("mm", 1e3),
          "peg_chamfer_width": ("mm", 1e3), "peg_chamfer_angle": ("deg", 180 / math.pi), "hole_width": ("mm", 1e3),
          "hole_chamfer_width": ("mm", 1e3), "hole_chamfer_angle": ("deg", 180 / math.pi)}


#: How the summary names each form of the nominal plan.
_FORMS = {"varying": "varying speed", "segments": "constant-speed segments", "baseline": "safe constant speed"}


def study_dict(
    result: StudyResult,
    *,
    plan_cycle_time_s: float,
    force_limit_n: float,
    worst: WorstCaseResult | None,
    robust: RobustForms | None,
    plan_form: str = "varying",
    touch_triggered: bool = False,
    simulation: dict[str, Any] | None = None,
) -> dict[str, Any]:
    """One JSON-ready object: the summary statistics (``n``, ``capture_probability``,
    ``capture_ci``, ``success_probability``, ``success_ci``, ``peak_force_n`` with ``p50``,
    ``p99``, ``max``, ``cycle_time_s``, ``counts``), the run (sampler, seed, config hash, output
    directory, elapsed time), the plan studied (``plan_form``: ``"varying"``, ``"segments"`` or
    ``"baseline"``, ``plan_touch_triggered``, and its cycle time), the ``worst_case`` (its inputs
    and outcome), and the robust plans: ``robust``, one entry per form (``cycle_time_s``,
    ``success_probability`` and ``success_ci`` on the held-out rows, ``peak_force_p99_n``,
    ``design_samples``, ``heldout_samples``, the design's parameters and candidates; see
    :meth:`~peginsert.study.robust.RobustPlan.to_dict`) and ``robust_plan``, the request and
    its answer (``probability``, ``design_target``, ``capture_probability``, ``recommended``
    form, ``speedup`` over the robust safe constant speed), and ``simulation``: how its rows were
    simulated (the scenario's ``[simulation]`` table: ``integrator``, ``dt`` and, for
    ``"rk4-adaptive"``, ``rtol``, ``atol``, ``force_tol``), None when not given."""
    out = result.to_dict()
    out["simulation"] = None if simulation is None else dict(simulation)
    out["plan_form"] = plan_form
    out["plan_touch_triggered"] = touch_triggered
    out["plan_cycle_time_s"] = plan_cycle_time_s
    out["force_limit_n"] = force_limit_n
    out["worst_case"] = None if worst is None else {
        "inputs": dict(worst.worst.inputs),
        "outcome": worst.worst.outcome.to_dict(),
        "source": worst.worst.source,
        "n_evaluations": worst.n_evaluations,
        "n_corners": worst.n_corners,
        "by_misalignment_type": {k: c.to_dict() for k, c in worst.worst_by_type.items()},
    }
    if robust is None:
        out["robust"], out["robust_plan"] = None, None
    else:
        d = robust.to_dict()
        out["robust"] = {f["form"]: f for f in d.pop("forms")}
        out["robust_plan"] = d
    return out


def study_report(d: dict[str, Any]) -> str:
    """The summary as text, from :func:`study_dict`'s object."""
    ci = d["capture_ci"]
    sci = d["success_ci"]
    pk = d["peak_force_n"]
    ct = d["cycle_time_s"]
    conf = 100 * d["confidence"]
    lines = [
        f"peginsert study: {d['n']} cases ({d['sampler']}, seed {d['seed']}) in {d['elapsed_s']:.1f} s"
        + (f", rows in {d['out_dir']}" if d.get("out_dir") else ""),
        f"  plan studied     the nominal plan, {'touch-triggered ' if d.get('plan_touch_triggered') else ''}{_FORMS[d['plan_form']]}: "
        f"cycle {d['plan_cycle_time_s']:.3f} s; force limit {d['force_limit_n']:g} N",
        f"  captured         {100 * d['capture_probability']:.2f} % ({conf:.0f} % CI {100 * ci[0]:.2f} - {100 * ci[1]:.2f} %)",
        f"  inserted safely  {100 * d['success_probability']:.2f} % ({conf:.0f} % CI {100 * sci[0]:.2f} - {100 * sci[1]:.2f} %)",
        "  outcomes         " + ", ".join(f"{k} {v}" for k, v in d["counts"].items()),
        f"  peak force (N)   p50 {_f(pk['p50'])}, p90 {_f(pk['p90'])}, p99 {_f(pk['p99'])}, max {_f(pk['max'])}",
        f"  cycle time (s)   p50 {_f(ct['p50'], 3)}, max {_f(ct['max'], 3)} (inserted cases)",
    ]
    sim = d.get("simulation")
    if sim:
        lines.append(f"  simulated with   {_simulation(sim)}")
    w = d.get("worst_case")
    if w:
        o = w["outcome"]
        lines.append(
            f"  worst case       {o['status']}, peak {_f(o['peak_force_n'])} N (found by {w['source']}, "
            f"{w['n_evaluations']} cases evaluated, {w['n_corners']} corners):"
        )
        lines.append("                   " + ", ".join(_quantity(k, v) for k, v in w["inputs"].items()))
    lines += _robust_lines(d)
    return "\n".join(lines)


def _robust_lines(d: dict[str, Any]) -> list[str]:
    """The robust plans' table: every form side by side on the same held-out rows."""
    r, forms = d.get("robust_plan"), d.get("robust")
    if not r or not forms:
        return []
    p = 100 * r["probability"]
    first = next(iter(forms.values()))
    lines = [
        f"  robust plans     the fastest of each form inserting {p:g} % of the population: designed on "
        f"{first['design_samples']} parts (demanding {100 * r['design_target']:.2f} %), judged on the study's first "
        f"{first['heldout_samples']} rows",
        f"    {'form':<42}{'cycle (s)':>10}   {'held-out success (95 % CI)':<30}{'peak p99 (N)':>12}",
    ]
    notes = []
    for f in forms.values():
        name = FORM_NAMES[f["form"]]
        if not f["achieved"]:
            lines.append(f"    {name:<42}{'-':>10}   none: {f['reason']}")
            continue
        ci = f["success_ci"]
        success = f"{100 * f['success_probability']:.2f} % ({100 * ci[0]:.2f} - {100 * ci[1]:.2f})"
        mark = "  <- recommended" if f["form"] == r["recommended"] else ""
        if f["success_probability"] < r["probability"]:
            mark += "  (short of the request)"
        lines.append(f"    {name:<42}{f['cycle_time_s']:>10.3f}   {success:<30}{_f(f['peak_force_p99_n']):>12}{mark}")
        if f["judged"] != "the whole motion":
            notes.append(f"    ({name}: judged on {f['judged']})")
    lines += notes
    if r["recommended"] is None:
        lines.append(
            f"  robust plan      none inserts {p:g} % of the held-out parts"
            + (f" (capture alone allows {100 * r['capture_probability']:.2f} %)" if r["capture_probability"] < r["probability"] else "")
        )
    elif r.get("speedup") is not None:
        best = forms[r["recommended"]]
        base = forms["constant"]
        lines.append(
            f"  speed-up         {r['speedup']:.1f}x on real parts: {base['cycle_time_s']:.3f} s at the robust safe constant "
            f"speed against {best['cycle_time_s']:.3f} s ({FORM_NAMES[best['form']]})"
        )
    return lines


def _simulation(sim: dict[str, Any]) -> str:
    if sim["integrator"] == "rk4":
        return f"rk4 at a fixed step of {sim['dt']:g} s"
    return (f"{sim['integrator']}: rtol {sim['rtol']:g}, atol {sim['atol']:g} m, force_tol {sim['force_tol']:g} N "
            f"(first step {sim['dt']:g} s)")


def _f(x: float | None, digits: int = 1) -> str:
    return "-" if x is None else f"{x:.{digits}f}"


def _quantity(name: str, value: float) -> str:
    unit, scale = _UNITS.get(name, ("", 1.0))
    return f"{name} {value * scale:.4g}{(' ' + unit) if unit else ''}"
