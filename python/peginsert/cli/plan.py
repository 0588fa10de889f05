"""``peginsert plan``: plan, verify and compare the insertion of one scenario, and write the one
plan it recommends (or ``--form``) to every file asked for."""

from __future__ import annotations

import argparse
import json
import sys
from typing import TYPE_CHECKING, Any

from peginsert.cli.common import add_force_option, exit_codes_text, refuse_with_write_config
from peginsert.cli.exports import add_export_options, wants_exports, write_exports
from peginsert.plan_file import PLAN_FORMS

if TYPE_CHECKING:
    from peginsert.scenario import Scenario

__all__ = ["add_parser", "optional_keys", "run"]


def add_parser(commands: Any) -> None:
    """Add ``plan`` to the command line's subparsers."""
    p = commands.add_parser(
        "plan",
        help="plan, verify and compare a fast insertion (the main job)",
        description="Decide capture and the quasi-static floor force, synthesise the varying-speed "
        "insertion from the robot's step-force response, verify it and its constant-speed-segment "
        "form in the closed-loop contact simulation, and compare with the fastest safe constant "
        "speed, on the scenario's own part (peginsert study judges a population). The files written "
        "(--vplus, --csv, --plan-out, and --json's plan) all hold one plan: the recommended one, or "
        "--form. With no options: the embedded default scenario. " + exit_codes_text(),
    )
    p.add_argument("--config", metavar="FILE", help="scenario TOML (default: the embedded default scenario)")
    p.add_argument("--write-config", metavar="FILE", help="write the default scenario as a starting point, and exit")
    add_force_option(p, "--write-config", "--plot", "--vplus", "--csv", "--plan-out")
    p.add_argument("--json", action="store_true", help="print one JSON object instead of the report")
    p.add_argument("--plot", metavar="FILE.png", help="draw the step responses and verified force histories")
    add_export_options(p, PLAN_FORMS, "the recommended one")
    p.add_argument("--no-baseline", action="store_true", help="skip the safe-constant-speed search")
    p.add_argument("--no-progress", action="store_true", help="no estimate or progress bar on stderr for a long plan")
    p.set_defaults(run=run, defaults={a.dest: a.default for a in p._actions})


def optional_keys(s: Scenario) -> dict[str, tuple[str, dict[str, Any]]]:
    """The keys a scenario file may add to ``s``'s, as ``--write-config`` writes them (commented
    out): the moment limit (here the force limit's moment at the sensor's height), the guard
    speed (the one a plan with the default sensor takes), the error-controlled integrator's
    tolerances (their defaults) and a ``[sensor]`` table (the sensor's defaults)."""
    from peginsert.integrator import ErrorControl
    from peginsert.planner import SETTINGS, guard_speed_limit
    from peginsert.sensor import WristSensor

    uncomment = 'remove "# " to use'
    sensed = s.replace(sensor=WristSensor())
    v_guard = min(guard_speed_limit(sensed, SETTINGS.guard_force_fraction * s.force_limit), s.robot.quill_full_speed)
    return {
        "limits": (f"optional ({uncomment}): a limit on the moment at the wrist sensor; without it, reported only",
                   {"moment": s.force_limit * s.contact.sensor_height}),
        "motion": (f"optional ({uncomment}), with a [sensor]: without it, the largest whose stop takes "
                   f"{100 * SETTINGS.guard_force_fraction:g} % of the limit (this value)", {"guard_speed": v_guard}),
        "simulation": (f'optional ({uncomment}), with integrator = "rk4-adaptive": its tolerances (their defaults)',
                       ErrorControl().to_dict()),
        "sensor": (f"optional ({uncomment}): a wrist force sensor, for touch-triggered plans (its defaults)",
                   WristSensor().to_dict()),
    }  # fmt: skip


def run(args: argparse.Namespace) -> int:
    """Run ``peginsert plan``; returns the exit code."""
    from peginsert.errors import ConfigError, ParameterError
    from peginsert.export import chosen_of_plan, plan_to_dict
    from peginsert.planner import plan_insertion
    from peginsert.progress import plan_progress
    from peginsert.report import plan_report
    from peginsert.scenario import GUARD_WITHOUT_SENSOR, Scenario

    if args.write_config:
        refuse_with_write_config(args)
        default = Scenario.default()
        default.to_toml(args.write_config, commented=optional_keys(default))
        print(f"wrote the default scenario to {args.write_config}")
        return 0
    if args.form == "baseline" and args.no_baseline:
        raise ParameterError("--form", "baseline", "a form that is planned (not with --no-baseline)")
    if args.form and not (wants_exports(args) or args.json):
        raise ParameterError(
            "--form", args.form, "with --vplus, --csv, --plan-out or --json: it names the plan they hold"
        )
    scenario = Scenario.default() if args.config is None else Scenario.from_toml(args.config)
    if scenario.sensor is None and scenario.guard_speed is not None:  # named in the file, before any work
        raise ConfigError("motion.guard_speed", scenario.guard_speed, GUARD_WITHOUT_SENSOR, args.config)
    with plan_progress(scenario, enabled=not args.no_progress):
        plan = plan_insertion(scenario, baseline=not args.no_baseline)
    chosen = None
    refused = None
    if wants_exports(args) or args.form is not None:
        try:
            chosen = chosen_of_plan(plan, args.form)
        except ParameterError as e:
            refused = str(e)
    written = write_exports(args, chosen) if chosen is not None else []
    if args.json:
        d = plan_to_dict(plan, form=None if chosen is None else args.form)
        d["files"] = written
        print(json.dumps(d, indent=2))
    else:
        print(plan_report(plan, form=args.form))
        for line in written:
            print(f"  wrote         {line}")
    if args.plot:
        from peginsert.plots import plot_plan

        plot_plan(plan, args.plot)
    if refused is not None:
        print(f"peginsert plan: nothing written: {refused}", file=sys.stderr)
        return 1
    return 0 if plan.ok else 1
