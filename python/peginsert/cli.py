"""The ``peginsert`` command line.

Exit codes: 0 success; 1 the scenario has no safe outcome (the reason is printed); 2 bad input
(a malformed config or argument, an input that is not a regular file, an output path that
cannot be written, named in the message, all checked before any work); 3 a file could not be
read or written (the operating system's reason, in one line); 130 interrupted (Ctrl-C); 141
the reader of the output went away (``peginsert study | head``), without a traceback. Every
file the commands write is written atomically: a failure leaves the old file as it was.
"""

from __future__ import annotations

import argparse
import contextlib
import functools
import json
import math
import os
import re
import sys
import tempfile
import warnings
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from peginsert._core import __version__
from peginsert.errors import ParameterError, PeginsertError
from peginsert.files import check_input_file, check_output_file, write_text_atomic
from peginsert.response import simulate_response
from peginsert.robot import Scara

__all__ = ["main"]

#: The pose of ``peginsert response`` when none is given (deg): elbow bent 90 deg, tool yaw 0.
DEFAULT_POSE_DEG = (0.0, 90.0, -90.0)
#: The step wrench of ``peginsert response`` when none is given (N, N, N m), hand frame.
DEFAULT_WRENCH = (20.0, 0.0, 0.0)


def _timeout(text: str) -> float:
    """Seconds in (0, 3600]."""
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not 0 < value <= 3600:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number of seconds in (0, 3600]")
    return value


def _count(text: str) -> int:
    """A whole number, written as digits or in scientific notation (``1e6``)."""
    try:
        return int(text)
    except ValueError:
        pass
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a whole number (e.g. 100000 or 1e5)") from None
    if not value.is_integer() or abs(value) > 2**62:
        raise argparse.ArgumentTypeError(f"{text!r} is not a whole number (e.g. 100000 or 1e5)")
    return int(value)


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; returns the exit code."""
    parser = _parser()
    args = parser.parse_args(argv)
    if not hasattr(args, "run"):
        parser.print_help()
        print("peginsert: error: a command is required (see peginsert --help)", file=sys.stderr)
        return 2
    run: Callable[[argparse.Namespace], int] = args.run
    with warnings.catch_warnings():
        warnings.showwarning = functools.partial(_show_warning, args.command)
        return _run_command(run, args)


def _show_warning(command: str, message: Warning | str, category: type[Warning], *_: object, **__: object) -> None:
    """A warning as one line naming the command, not as a source location."""
    print(f"peginsert {command}: warning: {message}", file=sys.stderr)


def _run_command(run: Callable[[argparse.Namespace], int], args: argparse.Namespace) -> int:
    try:
        if getattr(args, "plot", None):
            # Before the work, not after it: a study can take hours.
            from peginsert.plots import check_plot_path

            check_plot_path(args.plot, field="--plot")
        _check_paths(args)
        code = run(args)
        sys.stdout.flush()  # a closed pipe shows here rather than at exit
        return code
    except BrokenPipeError:
        # What remains buffered for the gone reader goes nowhere, not into a traceback at exit.
        with contextlib.suppress(OSError, ValueError):
            os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 141
    except PeginsertError as e:
        print(f"peginsert {args.command}: error: {e}", file=sys.stderr)
        return 2
    except UnicodeDecodeError as e:
        print(
            f"peginsert {args.command}: error: a file is not UTF-8 text ({e.reason} at byte {e.start})", file=sys.stderr
        )
        return 2
    except OSError as e:
        where = f"{e.filename}: " if e.filename else ""
        print(f"peginsert {args.command}: error: {where}{e.strerror or e}", file=sys.stderr)
        return 3
    except ImportError as e:
        print(f"peginsert {args.command}: error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"peginsert {args.command}: interrupted", file=sys.stderr)
        return 130


#: The study's fields that ``peginsert study`` options override, and their options.
_STUDY_OPTIONS = {
    "n": "--n",
    "sampler": "--sampler",
    "seed": "--seed",
    "chunk_size": "--chunk-size",
    "robust_probability": "--robust",
}

#: The arguments of ``simulate_response`` that ``peginsert response`` options give (the pose in
#: radians, as the error's range is).
_RESPONSE_OPTIONS = {"q0": "--pose", "wrench": "--wrench", "duration": "--duration", "dt": "--dt"}

#: The file arguments the commands read, and those they write (with their flags).
_INPUTS = (("config", "--config"), ("robot", "--robot"))
_OUTPUTS = (("csv", "--csv"), ("vplus", "--vplus"), ("plot", "--plot"), ("write_config", "--write-config"))


def _check_paths(args: argparse.Namespace) -> None:
    """Inputs are regular files; outputs can be written, are not an input, and (for
    ``--write-config`` without ``--force``) do not exist yet: refused before any work."""
    inputs = [getattr(args, name, None) for name, _ in _INPUTS]
    for (_, flag), value in zip(_INPUTS, inputs):
        if value is not None:
            check_input_file(flag, value)
    for name, flag in _OUTPUTS:
        value = getattr(args, name, None)
        if value is not None:
            overwrite = name != "write_config" or bool(getattr(args, "force", False))
            check_output_file(flag, value, overwrite=overwrite, inputs=inputs)


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="peginsert",
        description="How fast can this robot insert this part without damaging it?",
    )
    parser.add_argument("--version", action="version", version=f"peginsert {__version__}")
    commands = parser.add_subparsers(dest="command", metavar="COMMAND")

    response = commands.add_parser(
        "response",
        help="the robot's compliant response to a step wrench (the paper's Fig. 3)",
        description="Simulate the robot holding a pose under a step wrench at the tool, and "
        "print its modes, tool stiffness and deflection (peak, final, static).",
    )
    response.add_argument("--robot", metavar="FILE", help="robot TOML (default: the embedded Adept One)")
    response.add_argument(
        "--pose",
        nargs=3,
        type=float,
        metavar=("T1", "T2", "T4"),
        default=DEFAULT_POSE_DEG,
        help="joint angles held by the servo, in degrees (default: %(default)s)",
    )
    response.add_argument(
        "--wrench",
        nargs=3,
        type=float,
        metavar=("FX", "FY", "TZ"),
        default=DEFAULT_WRENCH,
        help="step wrench on the tool: N, N, N m (default: %(default)s)",
    )
    response.add_argument("--frame", choices=("hand", "base"), default="hand", help="frame of the wrench")
    response.add_argument("--duration", type=float, default=0.5, help="simulated time, s (default: 0.5)")
    response.add_argument("--dt", type=float, default=1e-4, help="RK4 step, s (default: 1e-4)")
    response.add_argument("--json", action="store_true", help="print one JSON object instead of a table")
    response.add_argument("--plot", metavar="FILE.png", help="draw the response (like the paper's Fig. 3)")
    response.set_defaults(run=_run_response)

    plan = commands.add_parser(
        "plan",
        help="plan, verify and compare a fast insertion (the main job)",
        description="Decide capture and the quasi-static floor force, synthesise the varying-speed "
        "insertion from the robot's step-force response, verify it and its constant-speed-segment "
        "form in the closed-loop contact simulation, and compare with the fastest safe constant "
        "speed. With no options: the embedded default scenario. Exit code 0: a safe plan exists; "
        "1: the scenario is infeasible or no verified plan is safe (the reason is printed); 2: bad "
        "configuration.",
    )
    plan.add_argument("--config", metavar="FILE", help="scenario TOML (default: the embedded default scenario)")
    plan.add_argument("--write-config", metavar="FILE", help="write the default scenario as a starting point, and exit")
    plan.add_argument("--force", action="store_true", help="let --write-config replace an existing file")
    plan.add_argument("--json", action="store_true", help="print one JSON object instead of the report")
    plan.add_argument("--plot", metavar="FILE.png", help="draw the step responses and verified force histories")
    plan.add_argument("--csv", metavar="FILE", help="write the time-stamped plan")
    plan.add_argument("--vplus", metavar="FILE", help="write the plan as an Adept V+ program")
    plan.add_argument("--no-baseline", action="store_true", help="skip the safe-constant-speed search")
    plan.add_argument(
        "--no-progress", action="store_true", help="no estimate or progress bar on stderr for a long plan"
    )
    plan.set_defaults(run=_run_plan)

    study = commands.add_parser(
        "study",
        help="worst case and Monte Carlo tolerance study of the plan",
        description="Plan the nominal scenario, then verify that plan over the tolerance population: "
        "a Monte Carlo study (all cores, or a Dask cluster; resumable), the worst case over the "
        "tolerance box (misalignment types, all corners, differential evolution), and the fastest "
        "plan that inserts with a requested probability. With no options: the embedded default study.",
    )
    study.add_argument("--config", metavar="FILE", help="study TOML: [study] and [tolerances] (default: embedded)")
    study.add_argument("--write-config", metavar="FILE", help="write the default study as a starting point, and exit")
    study.add_argument("--force", action="store_true", help="let --write-config replace an existing file")
    study.add_argument("--n", type=_count, help="samples, e.g. 100000 or 1e5 (default: the config's)")
    study.add_argument("--sampler", choices=("sobol", "lhs", "random"), help="sampler (default: the config's)")
    study.add_argument("--seed", type=int, help="root seed (default: the config's)")
    study.add_argument(
        "--chunk-size", type=_count, help="samples per chunk (default: the config's; with --resume, the study's)"
    )
    study.add_argument("--out", metavar="DIR", help="keep the rows as Parquet chunks with a manifest in DIR")
    study.add_argument("--resume", action="store_true", help="continue the study held in --out DIR")
    study.add_argument("--scheduler", metavar="ADDR", help="run the chunks on a Dask cluster at tcp://HOST:PORT")
    study.add_argument(
        "--scheduler-file", metavar="FILE", help="run the chunks on the Dask cluster of this scheduler file"
    )
    study.add_argument(
        "--scheduler-timeout",
        metavar="S",
        type=_timeout,
        default=10.0,
        help="seconds to wait for the Dask scheduler to answer before giving up (default: 10)",
    )
    study.add_argument(
        "--robust",
        type=float,
        metavar="P",
        help="design, per form, the fastest plan inserting with probability P, judged on held-out rows (0 to skip)",
    )
    study.add_argument("--no-worst-case", action="store_true", help="skip the worst-case search")
    study.add_argument(
        "--what-if",
        action="append",
        metavar="CHANGE",
        help="also run the same study (seed, sampler, n) with changed tolerances and print both side by side: "
        '"QUANTITY.FIELD OP VALUE" such as "peg_chamfer_width.sigma*=0.5" (FIELD sigma, mean or bounds; OP =, *=, +=, -=; '
        "repeat or separate with commas), or a TOML file whose [tolerances] replace those it lists",
    )
    study.add_argument(
        "--analyze",
        metavar="DIR",
        help="no simulation: the contributors, failure regions and what-ifs of the study already in DIR",
    )
    study.add_argument("--json", action="store_true", help="print one JSON object instead of the summary")
    study.add_argument("--plot", metavar="FILE.png", help="draw the distributions")
    study.add_argument("--no-progress", action="store_true", help="no progress bar")
    study.set_defaults(run=_run_study)

    from peginsert.commands_robot import add_identify_parser, add_robots_parser  # issue 11

    add_identify_parser(commands)
    add_robots_parser(commands)
    return parser


def _run_study(args: argparse.Namespace) -> int:
    from dataclasses import replace
    from importlib import resources
    from pathlib import Path

    from peginsert.planner import plan_insertion
    from peginsert.progress import plan_progress
    from peginsert.study.config import StudyConfig
    from peginsert.study.contributors import DEFAULT_CONTRIBUTOR_SETTINGS, contributors_of
    from peginsert.study.evaluator import STUDY_STATUSES
    from peginsert.study.plan_evaluator import PlanEvaluator
    from peginsert.study.report import contributors_lines, study_dict, study_report, what_if_dict
    from peginsert.study.robust import find_robust_plans
    from peginsert.study.runner import StudyInterrupted, run_study
    from peginsert.study.storage import MANIFEST_NAME, check_study_directory, read_column
    from peginsert.study.what_if import apply_changes, reweighted_success
    from peginsert.study.worst_case import find_worst_case

    if args.write_config:
        text = resources.files("peginsert").joinpath("data/default_study.toml").read_text(encoding="utf-8")
        write_text_atomic(args.write_config, text)
        print(f"wrote the default study to {args.write_config}")
        return 0
    if args.resume and not args.out:
        print("peginsert study: error: --resume needs --out DIR (the study to continue)", file=sys.stderr)
        return 2
    if args.resume and not (Path(args.out) / MANIFEST_NAME).is_file():
        print(
            f"peginsert study: error: --resume: no study in {args.out} (no {MANIFEST_NAME}); start one with "
            f"--out {args.out} and without --resume",
            file=sys.stderr,
        )
        return 2
    if args.analyze:
        p = args.robust if args.robust else None
        table = contributors_of(args.analyze, probability=p).to_dict()
        if args.json:
            print(json.dumps({"contributors": table}, indent=2))
        else:
            print("\n".join([f"peginsert study: the {table['n']} rows in {args.analyze}", *contributors_lines(table)]))
        return 0
    config = StudyConfig.default() if args.config is None else StudyConfig.from_toml(args.config)
    changes = {
        k: v
        for k, v in (
            ("n", args.n),
            ("sampler", args.sampler),
            ("seed", args.seed),
            ("chunk_size", args.chunk_size),
            ("robust_probability", args.robust),
        )
        if v is not None
    }
    try:
        config = config.replace(**changes)
    except ParameterError as e:
        if e.field not in changes:
            raise
        raise type(e)(_STUDY_OPTIONS[e.field], e.value, e.allowed) from None  # named as given: --n
    what_if = None
    if args.what_if:  # checked before anything runs
        change = ",".join(args.what_if)
        if len(args.what_if) == 1 and (args.what_if[0].endswith(".toml") or Path(args.what_if[0]).is_file()):
            change = args.what_if[0]
            check_input_file("--what-if", change)
        changed_spec, changed_names = apply_changes(config.tolerances, change)
        what_if = (change, changed_spec, changed_names)
    if args.out:  # a directory no study could use is refused before the nominal plan
        check_study_directory(args.out, resume=args.resume)
    with plan_progress(config.scenario, enabled=not args.no_progress, name="study: the nominal plan"):
        plan = plan_insertion(config.scenario, baseline=config.plan == "baseline")
    motion = getattr(plan, config.plan)
    if motion is None:
        print(
            f"peginsert study: the nominal scenario has no {config.plan} plan to study: {plan.verdict}", file=sys.stderr
        )
        return 1
    evaluator = PlanEvaluator.from_plan(plan, form=config.plan)
    executor: object = "local"
    if args.scheduler or args.scheduler_file:
        executor = "dask"
    chunk_size: int | None = config.chunk_size
    if args.resume and args.chunk_size is None and (Path(args.out) / MANIFEST_NAME).is_file():
        chunk_size = None  # the chunk size of the study being resumed (the rows do not depend on it)
    with contextlib.ExitStack() as scope:
        out_dir = args.out
        if out_dir is None:
            # The contributors and the figure need the rows: without --out they stay in a scratch directory.
            out_dir = scope.enter_context(tempfile.TemporaryDirectory(prefix="peginsert-study-"))
        try:
            result = run_study(
                config.tolerances,
                evaluator,
                n=config.n,
                sampler=config.sampler,  # type: ignore[arg-type]
                seed=config.seed,
                chunk_size=chunk_size,
                out_dir=out_dir,
                resume=args.resume,
                executor=executor,
                scheduler=args.scheduler,
                scheduler_file=args.scheduler_file,
                scheduler_timeout_s=args.scheduler_timeout,
                progress=not args.no_progress,
            )
        except StudyInterrupted as e:
            done = f"interrupted with {e.chunks_done} of {e.n_chunks} chunks done"
            if args.out is None:
                print(f"peginsert study: {done}; nothing was kept (no --out DIR was given)", file=sys.stderr)
            else:
                print(
                    f"peginsert study: {done}; the rows so far are in {e.out_dir}: run the same command "
                    "with --resume to continue the study",
                    file=sys.stderr,
                )
            return 130
        worst = None if args.no_worst_case else find_worst_case(config.tolerances, evaluator, seed=config.seed)
        robust = find_robust_plans(config) if config.robust_probability > 0 else None
        kept = result if args.out else replace(result, out_dir=None)  # the scratch directory does not stay
        probability = (
            config.robust_probability if config.robust_probability > 0 else DEFAULT_CONTRIBUTOR_SETTINGS.probability
        )
        found = contributors_of(out_dir, probability=probability)
        summary = study_dict(
            kept,
            plan_cycle_time_s=motion.cycle_time_s,
            force_limit_n=config.scenario.force_limit,
            worst=worst,
            robust=robust,
            plan_form=config.plan,
            touch_triggered=motion.touch_triggered,
            simulation=config.scenario.simulation_table(),
            contributors=found.to_dict(),
        )
        if what_if is not None:
            change, changed_spec, changed_names = what_if
            changed_config = config.replace(tolerances=changed_spec)
            with tempfile.TemporaryDirectory(prefix="peginsert-what-if-") as scratch:
                changed = run_study(
                    changed_spec,
                    evaluator,
                    n=config.n,
                    sampler=config.sampler,  # type: ignore[arg-type]
                    seed=config.seed,
                    chunk_size=config.chunk_size,
                    out_dir=scratch,
                    progress=not args.no_progress,
                )
            changed_robust = find_robust_plans(changed_config) if config.robust_probability > 0 else None
            changed_summary = study_dict(
                replace(changed, out_dir=None),
                plan_cycle_time_s=motion.cycle_time_s,
                force_limit_n=config.scenario.force_limit,
                worst=None,
                robust=changed_robust,
            )
            # The studied rows re-weighted to the changed tolerances, beside the simulation.
            columns = {q: read_column(out_dir, q) for q in changed_names}
            success = read_column(out_dir, "status") == STUDY_STATUSES.index("inserted")
            estimate = reweighted_success(
                config.tolerances,
                changed_spec,
                columns,
                success,
                change=change,
                min_ess=DEFAULT_CONTRIBUTOR_SETTINGS.min_ess,
                confidence=DEFAULT_CONTRIBUTOR_SETTINGS.confidence,
            )
            summary["what_if"] = what_if_dict(change, changed_names, summary, changed_summary, estimate.to_dict())
        if args.json:
            print(json.dumps(summary, indent=2))
        else:
            print(study_report(summary))
        if args.plot:
            from peginsert.study.plots import plot_study

            plot_study(result, summary, args.plot, robust=robust, config=config)
    return 0


def _run_plan(args: argparse.Namespace) -> int:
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


def _load_robot(path: str | None) -> Scara:
    return Scara.adept_one() if path is None else Scara.from_toml(path)


def _run_response(args: argparse.Namespace) -> int:
    robot = _load_robot(args.robot)
    q0 = np.radians(args.pose)
    wrench = np.asarray(args.wrench, dtype=float)
    try:
        res = simulate_response(robot, q0, wrench, duration=args.duration, dt=args.dt, wrench_frame=args.frame)
    except ParameterError as e:  # named as given: --pose[1], --dt
        head = re.split(r"[\[ ]", e.field, maxsplit=1)[0]
        if head not in _RESPONSE_OPTIONS:
            raise
        raise type(e)(_RESPONSE_OPTIONS[head] + e.field[len(head) :], e.value, e.allowed) from None
    freq, zeta = robot.natural_modes(q0)
    compliance = robot.compliance_hand(q0)
    static = compliance @ wrench if args.frame == "hand" else None
    summary: dict[str, Any] = {
        "robot": robot.name,
        "pose_deg": list(args.pose),
        "wrench": list(args.wrench),
        "wrench_frame": args.frame,
        "duration_s": res.t[-1],
        "dt_s": args.dt,
        "status": res.status.label,
        "natural_frequencies_hz": freq.tolist(),
        "damping_ratios": zeta.tolist(),
        "compliance_hand": compliance.tolist(),
        "peak_deflection": res.peak_deflection.tolist() if res.ok else None,
        "final_deflection": res.final_deflection.tolist() if res.ok else None,
        "static_deflection": static.tolist() if static is not None else None,
        "time_to_peak_s": _time_to_peak(res.t, res.deflection) if res.ok else None,
    }
    if args.json:
        print(json.dumps(summary, indent=2))
    else:
        print(_response_table(summary))
    if args.plot:
        from peginsert.plots import plot_response

        plot_response(res, args.plot)
    return 0 if res.ok else 1


def _time_to_peak(t: np.ndarray, deflection: np.ndarray) -> list[float]:
    return [float(t[int(np.argmax(np.abs(deflection[:, j])))]) for j in range(3)]


def _response_table(s: dict[str, Any]) -> str:
    pose = ", ".join(f"{v:g}" for v in s["pose_deg"])
    fx, fy, tz = s["wrench"]
    lines = [
        f"peginsert response: {s['robot']}",
        f"  pose (deg)     theta1, theta2, theta4 = {pose}",
        f"  step wrench    Fx = {fx:g} N, Fy = {fy:g} N, tau_z = {tz:g} N m ({s['wrench_frame']} frame)",
        f"  simulated      {s['duration_s']:g} s at dt = {s['dt_s']:g} s (RK4)    status: {s['status']}",
        "",
        "  mode        frequency (Hz)   damping ratio",
    ]
    for i, (f, z) in enumerate(zip(s["natural_frequencies_hz"], s["damping_ratios"]), 1):
        lines.append(f"  {i:<12}{f:>14.2f}   {z:>13.3f}")
    c = np.asarray(s["compliance_hand"])
    with np.errstate(divide="ignore"):  # a stretched arm (theta2 = 0) is rigid along itself: inf
        k_xy = 1e-3 / np.array([c[0, 0], c[1, 1]])
        k_yaw = 1.0 / c[2, 2]
    lines += [
        "",
        "  tool stiffness, hand frame (diagonal of the compliance inverted)",
        f"    x_H  {k_xy[0]:8.1f} N/mm      y_H  {k_xy[1]:8.1f} N/mm      yaw  {k_yaw:8.1f} N m/rad",
    ]
    if s["peak_deflection"] is not None:
        scale = (1e3, 1e3, 1e3)
        names = ("dx_H (mm)", "dy_H (mm)", "dphi (mrad)")
        lines += ["", "  deflection        peak        final       static (C_H F)   time to peak (s)"]
        static = s["static_deflection"] or [math.nan] * 3
        for j in range(3):
            lines.append(
                f"  {names[j]:<14}{s['peak_deflection'][j] * scale[j]:>8.4f}   {s['final_deflection'][j] * scale[j]:>10.4f}"
                f"   {static[j] * scale[j]:>14.4f}   {s['time_to_peak_s'][j]:>16.4f}"
            )
    else:
        lines += ["", f"  no deflection: the run ended with status {s['status']}"]
    return "\n".join(lines)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
