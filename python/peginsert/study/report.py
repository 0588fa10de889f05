"""The readable summary of ``peginsert study`` and its JSON object."""

from __future__ import annotations

import math
from typing import Any

from peginsert.study.robust import RobustPlan
from peginsert.study.runner import StudyResult
from peginsert.study.worst_case import WorstCaseResult

__all__ = ["study_dict", "study_report"]

_UNITS = {"dx": ("mm", 1e3), "dy": ("mm", 1e3), "dyaw": ("deg", 180 / math.pi), "peg_width": ("mm", 1e3),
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
    robust: RobustPlan | None,
    plan_form: str = "varying",
) -> dict[str, Any]:
    """One JSON-ready object: the summary statistics (``n``, ``capture_probability``,
    ``capture_ci``, ``success_probability``, ``success_ci``, ``peak_force_n`` with ``p50``,
    ``p99``, ``max``, ``cycle_time_s``, ``counts``), the run (sampler, seed, config hash, output
    directory, elapsed time), the plan studied (``plan_form``: ``"varying"``, ``"segments"`` or
    ``"baseline"``, and its cycle time), the ``worst_case`` (its inputs and outcome) and the
    ``robust_plan``."""
    out = result.to_dict()
    out["plan_form"] = plan_form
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
    out["robust_plan"] = None if robust is None else robust.to_dict()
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
        f"  plan studied     the nominal plan, {_FORMS[d['plan_form']]}: "
        f"cycle {d['plan_cycle_time_s']:.3f} s; force limit {d['force_limit_n']:g} N",
        f"  captured         {100 * d['capture_probability']:.2f} % ({conf:.0f} % CI {100 * ci[0]:.2f} - {100 * ci[1]:.2f} %)",
        f"  inserted safely  {100 * d['success_probability']:.2f} % ({conf:.0f} % CI {100 * sci[0]:.2f} - {100 * sci[1]:.2f} %)",
        "  outcomes         " + ", ".join(f"{k} {v}" for k, v in d["counts"].items()),
        f"  peak force (N)   p50 {_f(pk['p50'])}, p90 {_f(pk['p90'])}, p99 {_f(pk['p99'])}, max {_f(pk['max'])}",
        f"  cycle time (s)   p50 {_f(ct['p50'], 3)}, max {_f(ct['max'], 3)} (inserted cases)",
    ]
    w = d.get("worst_case")
    if w:
        o = w["outcome"]
        lines.append(
            f"  worst case       {o['status']}, peak {_f(o['peak_force_n'])} N (found by {w['source']}, "
            f"{w['n_evaluations']} cases evaluated, {w['n_corners']} corners):"
        )
        lines.append("                   " + ", ".join(_quantity(k, v) for k, v in w["inputs"].items()))
    r = d.get("robust_plan")
    if r:
        if r["achieved"]:
            rci = r["success_ci"]
            lines.append(
                f"  robust plan      inserts {100 * r['success_probability']:.2f} % (CI {100 * rci[0]:.2f} - {100 * rci[1]:.2f} %, "
                f"asked {100 * r['probability']:g} %) in {r['cycle_time_s']:.3f} s: crossing at "
                f"{1e3 * r['crossing_speed_mps']:.2f} mm/s to {1e3 * r['crossing_margin_m']:.3f} mm past the nominal "
                f"chamfer, bore at {1e3 * r['bore_speed_mps']:.2f} mm/s"
            )
        else:
            lines.append(
                f"  robust plan      none inserts {100 * r['probability']:g} % of the population "
                f"(capture alone allows {100 * r['capture_probability']:.2f} %)"
            )
    return "\n".join(lines)


def _f(x: float | None, digits: int = 1) -> str:
    return "-" if x is None else f"{x:.{digits}f}"


def _quantity(name: str, value: float) -> str:
    unit, scale = _UNITS.get(name, ("", 1.0))
    return f"{name} {value * scale:.4g}{(' ' + unit) if unit else ''}"
