"""The files ``peginsert plan`` and ``peginsert study`` write (``--vplus``, ``--csv``,
``--plan-out``): one plan in all of them."""

from __future__ import annotations

import argparse
from typing import Any

from peginsert.files import write_text_atomic

__all__ = ["add_export_options", "write_exports", "wants_exports"]


def add_export_options(p: Any, forms: tuple[str, ...], default: str) -> None:
    """``--form``, ``--vplus``, ``--csv`` and ``--plan-out`` on a command's parser."""
    p.add_argument("--form", choices=forms, help=f"which plan the files hold (default: {default})")
    p.add_argument("--vplus", metavar="FILE", help="write the plan as an Adept V+ program")
    p.add_argument("--csv", metavar="FILE", help="write the time-stamped plan (the command and its verification)")
    p.add_argument("--plan-out", metavar="FILE", help="write the plan file (JSON) that peginsert verify reads")


def wants_exports(args: argparse.Namespace) -> bool:
    """Whether any file is asked for."""
    return any(getattr(args, k, None) for k in ("vplus", "csv", "plan_out"))


def write_exports(args: argparse.Namespace, chosen: Any) -> list[str]:
    """Write the files asked for, each holding ``chosen``; returns one line per file for the
    report."""
    from peginsert.export import header_lines, vplus_text, write_motion_csv
    from peginsert.plan_file import FORMS

    pf = chosen.plan_file
    what = f"{FORMS[pf.form]} (form {pf.form}), cycle {pf.cycle_time_s:.3f} s"
    lines = []
    if args.vplus:
        write_text_atomic(args.vplus, vplus_text(pf, chosen.margins))
        lines.append(f"{args.vplus}: the Adept V+ program of {what}")
    if args.csv:
        write_motion_csv(pf.scenario, chosen.motion, args.csv, header=header_lines(pf, chosen.margins))
        lines.append(f"{args.csv}: the time-stamped command of {what}, verified on the nominal part")
    if args.plan_out:
        pf.write(args.plan_out)
        lines.append(f"{args.plan_out}: the plan file of {what} (peginsert verify {args.plan_out})")
    return lines
