"""``peginsert plan``: plan, verify and compare the insertion of one scenario."""

from __future__ import annotations

import argparse
import json
from typing import Any

from peginsert.cli.common import exit_codes_text
from peginsert.files import write_text_atomic

__all__ = ["add_parser", "run"]


def add_parser(commands: Any) -> None:
    """Add ``plan`` to the command line's subparsers."""
    p = commands.add_parser(
        "plan",
        help="plan, verify and compare a fast insertion (the main job)",
        description="Decide capture and the quasi-static floor force, synthesise the varying-speed "
        "insertion from the robot's step-force response, verify it and its constant-speed-segment "
        "form in the closed-loop contact simulation, and compare with the fastest safe constant "
        "speed. With no options: the embedded default scenario. " + exit_codes_text(),
    )
    p.add_argument("--config", metavar="FILE", help="scenario TOML (default: the embedded default scenario)")
    p.add_argument("--write-config", metavar="FILE", help="write the default scenario as a starting point, and exit")
    p.add_argument("--force", action="store_true", help="let --write-config replace an existing file")
    p.add_argument("--json", action="store_true", help="print one JSON object instead of the report")
    p.add_argument("--plot", metavar="FILE.png", help="draw the step responses and verified force histories")
    p.add_argument("--csv", metavar="FILE", help="write the time-stamped plan")
    p.add_argument("--vplus", metavar="FILE", help="write the plan as an Adept V+ program")
    p.add_argument("--no-baseline", action="store_true", help="skip the safe-constant-speed search")
    p.add_argument("--no-progress", action="store_true", help="no estimate or progress bar on stderr for a long plan")
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    """Run ``peginsert plan``; returns the exit code."""
    from peginsert.export import plan_to_dict, vplus_program, write_plan_csv
    from peginsert.planner import plan_insertion
    from peginsert.progress import plan_progress
    from peginsert.report import plan_report
    from peginsert.scenario import Scenario

    if args.write_config:
        Scenario.default().to_toml(args.write_config)
        print(f"wrote the default scenario to {args.write_config}")
        return 0
    scenario = Scenario.default() if args.config is None else Scenario.from_toml(args.config)
    with plan_progress(scenario, enabled=not args.no_progress):
        plan = plan_insertion(scenario, baseline=not args.no_baseline)
    if args.json:
        print(json.dumps(plan_to_dict(plan), indent=2))
    else:
        print(plan_report(plan))
    if args.csv and plan.recommended_form is not None:
        write_plan_csv(plan, args.csv, motion=plan.recommended_form)
    if args.vplus and (plan.segments is not None or plan.varying is not None):
        write_text_atomic(args.vplus, vplus_program(plan))
    if args.plot:
        from peginsert.plots import plot_plan

        plot_plan(plan, args.plot)
    return 0 if plan.ok else 1
