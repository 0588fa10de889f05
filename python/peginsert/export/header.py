"""What every exported file says of the plan it holds: the form, each verdict with what it
covers, where the plan came from, its margins and the cell (the header of a V+ program and of
a CSV file)."""

from __future__ import annotations

import math
from collections.abc import Mapping

from peginsert._core import __version__
from peginsert.plan_file import FORMS, PlanFile
from peginsert.planner.margins import Margin
from peginsert.report import margin_lines
from peginsert.study.rare import ppm_text, rare_certifies, rare_text

__all__ = ["header_lines"]


def header_lines(pf: PlanFile, margins: Mapping[str, Margin] | None = None) -> list[str]:
    """The header of a file holding ``pf``: one statement a line, without a comment marker."""
    s = pf.scenario
    nominal = pf.nominal or {}
    lines = [f"peginsert {__version__}: peg insertion, {FORMS[pf.form]} (form {pf.form})."]
    if nominal:
        word = "SAFE" if nominal["safe"] else "NOT SAFE"
        lines.append(
            f"Verified in simulation on the nominal part: {word}, cycle {nominal['cycle_time_s']:.3f} s, peak "
            f"{s.force_limit_kind} force {nominal['peak_force_n']:.4g} N (limit {s.force_limit:g} N)."
        )
    p = pf.population
    if p is not None:
        lo, hi = p["success_ci"]
        study = pf.study or {}
        lines.append(
            f"On the production population: inserts {100 * p['success_probability']:.2f} % of {p['heldout_samples']} "
            f"held-out parts (95 % CI {100 * lo:.2f} - {100 * hi:.2f} %; requested {100 * p['probability']:g} %), designed on "
            f"{p['design_samples']} other parts; peak p99 {_f(p['peak_force_p99_n'])} N; judged on {p['judged']}."
        )
        rare = p.get("rare_event")
        if rare is not None:
            lines.append(
                f"Its failure rate, beyond what the held-out parts can show: {rare_text(rare)}; "
                f"{'certified' if rare_certifies(rare, p['probability']) else 'NOT certified'} at "
                f"{100 * p['probability']:g} % (the interval's upper end at most {ppm_text(1.0 - p['probability'])})."
            )
        lines.append(
            f"From the study with config hash {str(study.get('config_hash', ''))[:16]}, seed {study.get('seed')}, "
            f"n {study.get('n')}, sampler {study.get('sampler')}."
        )
    else:
        lines.append(
            "Not verified on a population: that is peginsert study's job (peginsert verify --study judges this file)."
        )
    lines += margin_lines(margins, "Margins: ", "Margins: ")
    mis = s.misalignment
    lines += [
        f"Cell: {s.robot.name}; peg {1e3 * s.peg.width:g} mm square into a {1e3 * s.hole.width:g} mm hole; "
        f"misalignment dx = {1e3 * float(mis.dx):g} mm, dy = {1e3 * float(mis.dy):g} mm, "
        f"dyaw = {math.degrees(float(mis.dyaw)):g} deg; friction {s.friction:g}; contact stiffness {s.contact.stiffness:g} N/m.",
        "Every speed and distance below is the verified motion's, rounded as written (speeds down, never faster).",
    ]
    if pf.program.touch_triggered and s.sensor is not None:
        sensor = s.sensor
        lines += [
            f"Timing verified: the sensor samples every {1e3 * sensor.sample_period:g} ms, its signal reaches the controller "
            f"{1e3 * sensor.latency:g} ms after the detecting sample; controller {s.controller.describe(sensor)}. "
            "If your cell reacts later, set [sensor] latency and [controller] to its timing and plan again.",
        ]
    return lines


def _f(x: float | None) -> str:
    return "-" if x is None else f"{x:.4g}"
