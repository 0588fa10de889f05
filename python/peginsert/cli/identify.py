"""``peginsert identify``: fit the servo gains of a robot to push tests, step responses and modal tests."""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

from peginsert.cli.common import exit_codes_text
from peginsert.errors import ParameterError
from peginsert.files import check_input_file, check_output_file, same_file

__all__ = ["add_parser", "run"]


def add_parser(commands: Any) -> None:
    """Add ``identify`` to the command line's subparsers."""
    p = commands.add_parser(
        "identify",
        help="fit the servo stiffness and damping of your robot to push tests, step responses and modal tests",
        description="Fit each joint's servo stiffness Kp (from a static push test, a step response or a modal "
        "test) and damping Kd (from a step response or a modal test; with --fit payload the wrist's mass and "
        "inertia too) by least squares over the robot model (the Rust response model for a step), report "
        "each value with its standard error, the correlations and the residuals, say which parameters the "
        "data does not determine, write the identified robot TOML and plot the measured and fitted "
        "responses. CSV formats: docs/method.md, 'Identification'. " + exit_codes_text(),
    )
    p.add_argument(
        "--static", metavar="FILE.csv", help="static push test: q1_rad,q2_rad,q4_rad,fx_n,fy_n,tz_nm,dx_m,dy_m,dpsi_rad"
    )
    p.add_argument(
        "--step",
        metavar="FILE.csv",
        help="step response, one sample a row: test,t_s,q1_rad,q2_rad,q4_rad,fx_n,fy_n,tz_nm,dx_m,dy_m,dpsi_rad "
        "(a constant wrench from t = 0 per test)",
    )
    p.add_argument(
        "--modal", metavar="FILE.csv", help="modal test: q1_rad,q2_rad,q4_rad,mode,frequency_hz,damping_ratio"
    )
    p.add_argument(
        "--fit",
        action="append",
        choices=["payload"],
        default=[],
        help="also fit 'payload': the wrist axis's mass m4 (kg) and spin inertia I4 (kg m^2); needs --step or --modal",
    )
    p.add_argument(
        "--robot",
        dest="robot_source",
        metavar="NAME|FILE",
        help="the prior robot: a library name (peginsert robots) or a robot TOML (default: adept_one)",
    )
    p.add_argument("--write", metavar="FILE.toml", help="write the identified robot")
    p.add_argument("--plot", metavar="FILE.png", help="draw the measured and fitted responses (needs peginsert[plot])")
    p.add_argument("--force", action="store_true", help="let --write and --plot replace existing files")
    p.add_argument("--json", action="store_true", help="print one JSON object instead of the report")
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    """Run ``peginsert identify``; returns the exit code."""
    from peginsert.errors import ConfigError
    from peginsert.identify import identify
    from peginsert.robot import Scara
    from peginsert.robots import load_robot, robot_names

    if args.static is None and args.modal is None and args.step is None:
        raise ConfigError(
            "--static/--step/--modal",
            None,
            "at least one data file: --static FILE.csv, --step FILE.csv, --modal FILE.csv",
        )
    inputs = [f for f in (args.static, args.step, args.modal) if f is not None]
    for flag, f in (("--static", args.static), ("--step", args.step), ("--modal", args.modal)):
        if f is not None:
            check_input_file(flag, f)
    robot_file = args.robot_source is not None and args.robot_source not in robot_names()
    if robot_file:
        inputs.append(args.robot_source)
    if args.write is not None:
        check_output_file("--write", args.write, overwrite=args.force, inputs=inputs)
    if args.plot is not None:
        from peginsert.plots import check_plot_path

        check_output_file("--plot", args.plot, overwrite=args.force, inputs=inputs)
        if args.write is not None and same_file(args.plot, args.write):
            raise ParameterError("--plot", args.plot, f"another file than --write {args.write} (both would be written)")
        check_plot_path(args.plot, field="--plot")
    if not robot_file or not Path(args.robot_source).exists():
        robot = load_robot(args.robot_source or "adept_one", field="--robot")
    else:
        check_input_file("--robot", args.robot_source)
        robot = Scara.from_toml(args.robot_source)
    report = identify(robot, static=args.static, modal=args.modal, step=args.step, fit=args.fit, progress=True)
    if args.write is not None:
        report.to_toml(args.write)
    if args.plot is not None:
        report.plot(args.plot)
    if args.json:
        out = report.to_dict()
        out["written"] = args.write
        out["plot"] = args.plot
        print(json.dumps(out, indent=2))
    else:
        print("\n".join(report.lines()))
        if args.write is not None:
            print(f"  wrote         {args.write}")
        if args.plot is not None:
            print(f"  plotted       {args.plot}")
    return 0
