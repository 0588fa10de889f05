"""``peginsert verify FILE``: verify a plan file or an Adept V+ program (one peginsert wrote, or
one edited by hand) on the nominal part of a cell and, with ``--study``, over the population."""

from __future__ import annotations

import argparse
import json
import sys
from typing import Any

from peginsert.cli.common import count, exit_codes_text

__all__ = ["add_parser", "run"]


def add_parser(commands: Any) -> None:
    """Add ``verify`` to the command line's subparsers."""
    p = commands.add_parser(
        "verify",
        help="verify a plan file or a V+ program on the nominal part and over a population",
        description="Read a plan file (peginsert plan/study --plan-out) or an Adept V+ program of the subset "
        "peginsert writes (docs/method.md, 'The V+ subset'; any other line is an error naming it), and verify "
        "the motion it commands in the closed-loop simulation: on the cell's nominal part, and with --study "
        "on the study's held-out rows (or --n rows), with the study's statuses and a Clopper-Pearson interval. "
        + exit_codes_text(),
    )
    p.add_argument("file", metavar="FILE", help="a plan file (.json) or a V+ program")
    p.add_argument(
        "--config",
        metavar="FILE",
        help="scenario TOML: the cell (default: the plan file's own, or for a V+ program the embedded default)",
    )
    p.add_argument(
        "--study",
        metavar="FILE|default",
        help="judge over the population of this study TOML ('default': the embedded default study)",
    )
    p.add_argument("--n", type=count, help="rows judged (default: the study's held-out rows, robust_heldout)")
    p.add_argument("--seed", type=int, help="root seed (default: the study's)")
    p.add_argument("--sampler", choices=("sobol", "lhs", "random"), help="sampler (default: the study's)")
    p.add_argument("--json", action="store_true", help="print one JSON object instead of the report")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    """Run ``peginsert verify``; returns the exit code (0: safe on everything judged; 1: not)."""
    from peginsert.files import check_input_file
    from peginsert.verify import load_plan, verify_plan

    check_input_file("FILE", args.file)
    if args.study is not None and args.study != "default":
        check_input_file("--study", args.study)
    study = None
    if args.study is not None:
        from peginsert.study.config import StudyConfig

        study = StudyConfig.default() if args.study == "default" else StudyConfig.from_toml(args.study)
        changes = {k: v for k, v in (("seed", args.seed), ("sampler", args.sampler)) if v is not None}
        if changes:
            study = study.replace(**changes)
    elif args.n is not None or args.seed is not None or args.sampler is not None:
        from peginsert.errors import ParameterError

        raise ParameterError("--n/--seed/--sampler", None, "with --study: they choose the population's rows")
    if args.n is not None and args.n < 1:
        from peginsert.errors import ParameterError

        raise ParameterError("--n", args.n, ">= 1: the study's rows judged")
    loaded = load_plan(args.file, config=args.config, study=study)
    result = verify_plan(loaded, study=study, n=args.n, progress=not args.no_progress)
    if args.json:
        print(json.dumps(result.to_dict(), indent=2))
    else:
        print("\n".join(result.lines()))
    if not result.safe:
        print(f"peginsert verify: {result.failure}", file=sys.stderr)
    return 0 if result.safe else 1
