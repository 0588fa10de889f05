"""The readable summary of ``peginsert study`` and its JSON object."""

from __future__ import annotations

import math
from typing import Any

from peginsert.scenario_columns import COLUMNS
from peginsert.study.rare import ppm_text, rare_text
from peginsert.study.robust import FORM_NAMES, RobustForms
from peginsert.study.runner import StudyResult
from peginsert.study.worst_case import WorstCaseResult

__all__ = [
    "DISPLAY_UNITS",
    "contributors_lines",
    "study_dict",
    "study_report",
    "trend_word",
    "what_if_dict",
    "what_if_lines",
]

#: How the summary shows each length and angle quantity: (unit, factor from SI), from the
#: core's column units (m in mm, rad in degrees); the others are shown in their own unit.
DISPLAY_UNITS = {
    c.name: ("mm", 1e3) if c.unit == "m" else ("deg", 180 / math.pi) for c in COLUMNS if c.unit in ("m", "rad")
}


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
    contributors: dict[str, Any] | None = None,
) -> dict[str, Any]:
    """One JSON-ready object: the summary statistics (``n``, ``capture_probability``,
    ``capture_ci``, ``success_probability``, ``success_ci``, ``peak_force_n`` with ``p50``,
    ``p99``, ``max``, ``cycle_time_s``, ``counts``), the run (sampler, seed, config hash, output
    directory, elapsed time), the plan studied (``plan_form``: ``"varying"``, ``"segments"`` or
    ``"baseline"``, ``plan_touch_triggered``, and its cycle time), the ``worst_case`` (its inputs
    and outcome), and the robust plans: ``robust``, one entry per form (``cycle_time_s``,
    ``success_probability``, ``success_ci`` and its ``lower_bound`` on the held-out rows,
    ``certified`` (the lower bound at least the request) and ``parts_to_certify`` (held-out parts
    that would certify it at its rate, None if none would), ``peak_force_p99_n``,
    ``design_samples``, ``heldout_samples``, the design's parameters and candidates; see
    :meth:`~peginsert.study.robust.RobustPlan.to_dict`) and ``robust_plan``, the request and
    its answer (``probability``, ``confidence``, ``design_target``, ``capture_probability``,
    ``recommended`` form: the fastest certified, ``speedup`` over the robust safe constant
    speed), and ``simulation``: how its rows were
    simulated (the scenario's ``[simulation]`` table: ``integrator``, ``dt`` and, for
    ``"rk4-adaptive"``, ``rtol``, ``atol``, ``force_tol``), None when not given, and
    ``contributors``: :meth:`~peginsert.study.contributors.ContributorsResult.to_dict`, None
    when not computed."""
    out = result.to_dict()
    out["contributors"] = contributors
    out["simulation"] = None if simulation is None else dict(simulation)
    out["plan_form"] = plan_form
    out["plan_touch_triggered"] = touch_triggered
    out["plan_cycle_time_s"] = plan_cycle_time_s
    out["force_limit_n"] = force_limit_n
    out["worst_case"] = (
        None
        if worst is None
        else {
            "inputs": dict(worst.worst.inputs),
            "outcome": worst.worst.outcome.to_dict(),
            "source": worst.worst.source,
            "n_evaluations": worst.n_evaluations,
            "n_corners": worst.n_corners,
            "by_misalignment_type": {k: c.to_dict() for k, c in worst.worst_by_type.items()},
        }
    )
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
        *contributors_lines(d.get("contributors")),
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
    if d.get("cell"):
        lines.append(f"  sensor           {d['cell']['sensor_text']}")
        lines.append(f"  controller       {d['cell']['controller_text']}")
    w = d.get("worst_case")
    if w:
        o = w["outcome"]
        lines.append(
            f"  worst case       {o['status']}, peak {_f(o['peak_force_n'])} N (found by {w['source']}, "
            f"{w['n_evaluations']} cases evaluated, {w['n_corners']} corners):"
        )
        lines.append("                   " + ", ".join(_quantity(k, v) for k, v in w["inputs"].items()))
    lines += _robust_lines(d)
    if d.get("what_if"):
        lines += what_if_lines(d["what_if"])
    if d.get("figures"):
        lines.append(f"  figures          {', '.join(d['figures'])}")
    return "\n".join(lines)


def _pct(p: float | None, ci: list[float] | None = None) -> str:
    if p is None:
        return "-"
    return f"{100 * p:.2f} %" + ("" if ci is None else f" ({100 * ci[0]:.2f} - {100 * ci[1]:.2f})")


def _share(v: float | None, ci: list[float | None]) -> str:
    if v is None or ci[0] is None or ci[1] is None:
        return "-"
    return f"{v:.3f} ({ci[0]:.3f} - {ci[1]:.3f})"


def _span(name: str, lo: float, hi: float) -> str:
    unit, scale = DISPLAY_UNITS.get(name, ("", 1.0))
    return f"{lo * scale:.5g} - {hi * scale:.5g}{(' ' + unit) if unit else ''}"


def trend_word(q: dict[str, Any]) -> str:
    """What more of a quantity does to failure: hurts, helps, either end (a share resolved
    above 0 without a monotone trend) or no trend."""
    sign = q["failure_sign"]
    if sign == "~":
        lo = q["failure_ci"][0]
        return "either end" if lo is not None and lo > 0 else "no trend"
    return {"+": "hurts", "-": "helps"}.get(sign, "-")


def contributors_lines(c: dict[str, Any] | None) -> list[str]:
    """The contributors table (from ``ContributorsResult.to_dict()``): per quantity, ranked,
    its share of the peak force's variance and of failure with intervals, the signs, and the
    what-if success of the leading ones; then their failure regions."""
    if not c:
        return []
    conf = 100 * c["confidence"]
    k = c["spread_scale"]
    lines = [
        f"  what to tighten  contributors to failure, ranked ({c['note']})",
        f"    {'quantity':<22}{f'peak-force share ({conf:.0f} % CI)':<27}{'sign':<6}{'failure share (CI)':<26}"
        f"{'more of it':<12}{f'success if spread x{k:g} (ESS)'}",
    ]
    for q in c["quantities"]:
        sign = trend_word(q)
        force_sign = q["force_sign"] or "-"
        w = q["what_if"]
        if w is None:
            what = ""
        elif w["refused"]:
            what = f"refused: {w['refused']}"
        else:
            what = f"{_pct(w['success_probability'], w['success_ci'])} ({w['ess']:.0f})"
        lines.append(
            f"    {q['name']:<22}{_share(q['force_share'], q['force_ci']):<27}{force_sign:<6}"
            f"{_share(q['failure_share'], q['failure_ci']):<26}{sign:<12}{what}"
        )
    lines.append(
        f"    (studied success {_pct(c['success_probability'])}; sign: more of it raises (+) or lowers (-) the "
        "peak force, ~ no monotone trend; what-if by re-weighting the rows, same mean)"
    )
    noise = c.get("share_noise") or 0.0
    clipped = (
        f"; estimates below 0 (down to -{noise:.3f} here) and interval ends below 0 are the estimator's noise, "
        "shown as 0"
        if noise
        else ""
    )
    lines.append(
        f"    (a share ranks what makes the force or the outcome vary, not what to tighten first: the what-if "
        f"column, the success with that spread x{k:g}, answers that{clipped})"
    )
    for r in c["regions"]:
        bins = " ".join(f"{100 * s:.0f}" if s is not None else "-" for s in r["success"])
        rng = (
            "none"
            if r["success_range"] is None
            else f"{_span(r['name'], *r['success_range'])} ({_pct(r['range_success'], r['range_ci'])})"
        )
        lines.append(f"    {r['name']:<22}success by decile (%) {bins}; >= {100 * r['probability']:g} % in: {rng}")
    return [line.rstrip() for line in lines]


def what_if_dict(
    change: str,
    quantities: tuple[str, ...],
    studied: dict[str, Any],
    changed: dict[str, Any],
    reweighted: dict[str, Any] | None,
) -> dict[str, Any]:
    """The what-if of ``peginsert study --what-if``: the change, the studied and the changed
    study side by side (``success_probability``, ``success_ci``, ``peak_force_n``, the robust
    plans' request ``robust_probability`` (None: not designed) and the recommended one's
    ``robust_cycle_time_s`` and ``robust_form``), and the re-weighted estimate from the
    studied rows (:meth:`~peginsert.study.what_if.ReweightedEstimate.to_dict`)."""

    def side(d: dict[str, Any]) -> dict[str, Any]:
        r = d.get("robust_plan") or {}
        best = r.get("recommended")
        return {
            "success_probability": d["success_probability"],
            "success_ci": d["success_ci"],
            "peak_force_n": d["peak_force_n"],
            "robust_probability": r.get("probability"),
            "robust_form": best,
            "robust_cycle_time_s": None if best is None else d["robust"][best]["cycle_time_s"],
            "config_hash": d["config_hash"],
        }

    return {
        "change": change,
        "quantities": list(quantities),
        "studied": side(studied),
        "changed": side(changed),
        "reweighted": reweighted,
    }


def what_if_lines(w: dict[str, Any]) -> list[str]:
    """The what-if side by side, as text."""
    a, b = w["studied"], w["changed"]

    def force(s: dict[str, Any]) -> str:
        p = s["peak_force_n"]
        return f"{_f(p['p50'])} / {_f(p['p90'])} / {_f(p['p99'])}"

    def robust(s: dict[str, Any]) -> str:
        if s["robust_cycle_time_s"] is None:
            return "-"
        return f"{s['robust_cycle_time_s']:.3f} ({s['robust_form']})"

    lines = [
        f"  what-if          {w['change']}: the same study (seed, sampler, n) simulated with the changed tolerances",
        f"    {'':<30}{'studied':<32}{'what-if':<32}",
        f"    {'inserted safely (95 % CI)':<30}{_pct(a['success_probability'], a['success_ci']):<32}"
        f"{_pct(b['success_probability'], b['success_ci']):<32}",
        f"    {'peak force p50/p90/p99 (N)':<30}{force(a):<32}{force(b):<32}",
    ]
    if a.get("robust_probability") is not None or b.get("robust_probability") is not None:
        # Only when the robust plans were designed ("-": none met the request).
        lines.append(f"    {'robust plan cycle (s)':<30}{robust(a):<32}{robust(b):<32}")
    r = w.get("reweighted")
    if r:
        est = (
            f"refused: {r['refused']}"
            if r["refused"]
            else (f"{_pct(r['success_probability'], r['success_ci'])}, ESS {r['ess']:.0f} of {r['n']} rows")
        )
        lines.append(f"    {'re-weighted from the rows':<30}{est}")
    return [line.rstrip() for line in lines]


def _robust_lines(d: dict[str, Any]) -> list[str]:
    """The robust plans' table: every form side by side on the same held-out rows."""
    r, forms = d.get("robust_plan"), d.get("robust")
    if not r or not forms:
        return []
    p = f"{100 * r['probability']:.10g}"  # the request as given: 99.99999 % is not "100 %"
    first = next(iter(forms.values()))
    by_estimate = any(f.get("rare_event") is not None for f in forms.values())
    if by_estimate:  # sequential designs: each form on as many parts as its estimate needed
        sizes = sorted({f["design_samples"] for f in forms.values() if f["achieved"]} or {first["design_samples"]})
        designed = (
            f"{sizes[0]}" if len(sizes) == 1 else f"{sizes[0]} to {sizes[-1]}"
        ) + " parts (demanding every captured one, grown until the rate is certified)"
    else:
        designed = f"{first['design_samples']} parts (demanding {100 * r['design_target']:.2f} %)"
    lines = [
        f"  robust plans     the fastest of each form inserting {p} % of the population: designed on "
        f"{designed}, judged on the study's first {first['heldout_samples']} rows"
        + (
            "; each certified by its failure rate's rare-event estimate over the population (too few rows to "
            "certify it plainly)"
            if by_estimate
            else ""
        ),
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
        rare = f.get("rare_event")
        if rare is not None:  # certified by its rare-event estimate, not the held-out rows
            if not f.get("certified", True):
                mark += f"  (not certified: failing up to {ppm_text(rare['failure_ci'][1])})"
            notes.append(f"    ({name}: {rare_text(rare)})")
        elif f["success_probability"] < r["probability"]:
            mark += "  (short of the request)"
        elif not f.get("certified", True):
            mark += f"  (not certified: lower bound {100 * ci[0]:.2f} %)"
        lines.append(f"    {name:<42}{f['cycle_time_s']:>10.3f}   {success:<30}{_f(f['peak_force_p99_n']):>12}{mark}")
        if f["judged"] != "the whole motion":
            notes.append(f"    ({name}: judged on {f['judged']})")
    lines += notes
    rated = [f for f in forms.values() if f["achieved"] and f.get("rare_event") is not None]
    if r["recommended"] is None and rated:
        f = min(rated, key=lambda f: f["rare_event"]["failure_ci"][1])
        allowed = 1.0 - r["probability"]
        lines.append(
            f"  robust plan      none is certified to insert {p} % (failing at most {ppm_text(allowed)}, the upper end "
            f"of its rare-event interval): the closest, {FORM_NAMES[f['form']]}, fails up to "
            f"{ppm_text(f['rare_event']['failure_ci'][1])}"
        )
    elif r["recommended"] is None:
        shown = [f for f in forms.values() if f["achieved"] and f["success_probability"] >= r["probability"]]
        if shown:
            # Meets the request on the point estimate, not on its interval's lower end.
            f = min(shown, key=lambda f: f["cycle_time_s"])
            need = f.get("parts_to_certify")
            lines.append(
                f"  robust plan      none is certified to insert {p} % (the lower end of its held-out interval at "
                f"least {p} %): {FORM_NAMES[f['form']]} shows {100 * f['success_probability']:.2f} %, lower bound "
                f"{100 * f['success_ci'][0]:.2f} %"
                + (
                    f"; about {need} held-out parts at that rate would certify it (robust_heldout, at most n)"
                    if need is not None
                    else ""
                )
            )
        else:
            lines.append(
                f"  robust plan      none inserts {p} % of the held-out parts"
                + (
                    f" (capture alone allows {100 * r['capture_probability']:.2f} %)"
                    if r["capture_probability"] < r["probability"]
                    else ""
                )
            )
    elif r.get("speedup") is not None:
        best = forms[r["recommended"]]
        base = forms["constant"]
        lines.append(
            f"  speed-up         {r['speedup']:.1f}x on real parts: {base['cycle_time_s']:.3f} s at the robust safe constant "
            f"speed against {best['cycle_time_s']:.3f} s ({FORM_NAMES[best['form']]})"
        )
    lines += _without_a_sensor(r, forms)
    return lines


def _without_a_sensor(r: dict[str, Any], forms: dict[str, Any]) -> list[str]:
    """Where the recommendation needs the wrist sensor: what a cell without one should run."""
    best = r["recommended"]
    if best is None or not best.startswith("touch_"):
        return []
    unguarded = [
        f for f in forms.values() if not f["form"].startswith("touch_") and f["achieved"] and f.get("certified", True)
    ]
    if not unguarded:
        return [
            f"  without a sensor none of the unguarded forms asked for is certified at {100 * r['probability']:g} %"
        ]
    f = min(unguarded, key=lambda f: f["cycle_time_s"])
    return [
        f"  without a sensor {FORM_NAMES[f['form']]}, {f['cycle_time_s']:.3f} s "
        f"({100 * f['success_probability']:.2f} % of the held-out parts)"
    ]


def _simulation(sim: dict[str, Any]) -> str:
    if sim["integrator"] == "rk4":
        return f"rk4 at a fixed step of {sim['dt']:g} s"
    return (
        f"{sim['integrator']}: rtol {sim['rtol']:g}, atol {sim['atol']:g} m, force_tol {sim['force_tol']:g} N "
        f"(first step {sim['dt']:g} s)"
    )


def _f(x: float | None, digits: int = 1) -> str:
    return "-" if x is None else f"{x:.{digits}f}"


def _quantity(name: str, value: float) -> str:
    unit, scale = DISPLAY_UNITS.get(name, ("", 1.0))
    return f"{name} {value * scale:.4g}{(' ' + unit) if unit else ''}"
