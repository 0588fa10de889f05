"""``peginsert study``: the Monte Carlo study, worst case, robust plans, contributors and what-if
of the nominal plan (:func:`peginsert.study.run`), or the contributors of a study already run."""

from __future__ import annotations

import argparse
import json
import sys
from importlib import resources
from pathlib import Path
from typing import Any

from peginsert.cli.common import (
    NotTogether,
    add_force_option,
    count,
    exit_codes_text,
    probability,
    refuse_with_write_config,
    timeout,
)
from peginsert.cli.exports import add_export_options, wants_exports, write_exports
from peginsert.errors import ParameterError
from peginsert.files import check_input_file, write_text_atomic
from peginsert.plan_file import ROBUST_FORMS

__all__ = ["add_parser", "run"]

#: The study's fields that ``peginsert study`` options override, and their options.
_STUDY_OPTIONS = {
    "n": "--n",
    "sampler": "--sampler",
    "seed": "--seed",
    "chunk_size": "--chunk-size",
    "robust_probability": "--robust",
}


def add_parser(commands: Any) -> None:
    """Add ``study`` to the command line's subparsers."""
    p = commands.add_parser(
        "study",
        help="worst case and Monte Carlo tolerance study of the plan",
        description="Plan the nominal scenario, then verify that plan over the tolerance population: "
        "a Monte Carlo study (all cores, or a Dask cluster; resumable), the worst case over the "
        "tolerance box (misalignment types, all corners, differential evolution), and the fastest "
        "plan that inserts with a requested probability. With no options: the embedded default study. "
        + exit_codes_text(),
    )
    p.add_argument("--config", metavar="FILE", help="study TOML: [study] and [tolerances] (default: embedded)")
    p.add_argument("--write-config", metavar="FILE", help="write the default study as a starting point, and exit")
    add_force_option(p, "--write-config", "--plot", "--vplus", "--csv", "--plan-out")
    p.add_argument("--n", type=count, help="samples, e.g. 100000 or 1e5 (default: the config's)")
    p.add_argument("--sampler", choices=("sobol", "lhs", "random"), help="sampler (default: the config's)")
    p.add_argument("--seed", type=int, help="root seed (default: the config's)")
    p.add_argument(
        "--chunk-size", type=count, help="samples per chunk (default: the config's; with --resume, the study's)"
    )
    p.add_argument("--out", metavar="DIR", help="keep the rows as Parquet chunks with a manifest in DIR")
    p.add_argument("--resume", action="store_true", help="continue the study held in --out DIR")
    p.add_argument("--scheduler", metavar="ADDR", help="run the chunks on a Dask cluster at tcp://HOST:PORT")
    p.add_argument("--scheduler-file", metavar="FILE", help="run the chunks on the Dask cluster of this scheduler file")
    p.add_argument(
        "--scheduler-timeout",
        metavar="S",
        type=timeout,
        help="seconds to wait for the Dask scheduler to answer before giving up (default: 10)",
    )
    p.add_argument(
        "--robust",
        type=probability,
        metavar="P",
        help="design, per form, the fastest plan inserting with probability P (0.999 or 99.9%%), judged on held-out "
        "rows; the recommended one is certified: the lower end of its 95 %% interval is at least P (0 to skip)",
    )
    p.add_argument("--no-worst-case", action="store_true", help="skip the worst-case search")
    p.add_argument(
        "--what-if",
        action="append",
        metavar="CHANGE",
        help="also run the same study (seed, sampler, n) with changed tolerances and print both side by side: "
        '"QUANTITY.FIELD OP VALUE" such as "peg_chamfer_width.sigma*=0.5" (FIELD sigma, mean or bounds; OP =, *=, +=, -=; '
        "repeat or separate with commas), or a TOML file whose [tolerances] replace those it lists",
    )
    p.add_argument(
        "--analyze",
        metavar="DIR",
        help="no simulation: the contributors, failure regions and what-ifs of the study already in DIR",
    )
    p.add_argument("--json", action="store_true", help="print one JSON object instead of the summary")
    p.add_argument(
        "--plot",
        metavar="FILE.png",
        help="draw the study, one question a figure: FILE.png the distributions, FILE-contributors.png what to "
        "tighten, FILE-robust.png the robust plans (each when there is one); with --analyze, what to tighten",
    )
    add_export_options(p, ROBUST_FORMS, "the recommended robust plan")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(run=run, defaults={a.dest: a.default for a in p._actions})


#: The options that change how a study runs, which ``--analyze DIR`` (no simulation, the rows
#: already in DIR) cannot honour: refused rather than ignored.
_NOT_WITH_ANALYZE = (
    ("config", "--config"),
    ("n", "--n"),
    ("sampler", "--sampler"),
    ("seed", "--seed"),
    ("chunk_size", "--chunk-size"),
    ("out", "--out"),
    ("resume", "--resume"),
    ("scheduler", "--scheduler"),
    ("scheduler_file", "--scheduler-file"),
    ("no_worst_case", "--no-worst-case"),
    ("what_if", "--what-if"),
    ("form", "--form"),
    ("vplus", "--vplus"),
    ("csv", "--csv"),
    ("plan_out", "--plan-out"),
)


def _refuse_with_analyze(args: argparse.Namespace) -> None:
    """``--analyze DIR`` reads the rows of a study already run; an option that would change the
    study (its config, sampling, where it runs, its what-if, its exports) is refused, naming it."""
    for name, flag in _NOT_WITH_ANALYZE:
        value = getattr(args, name, None)
        if value is not None and value is not False:  # given (--seed 0 too)
            shown = ",".join(value) if isinstance(value, list) else value
            raise NotTogether(
                flag,
                True if value is True else shown,
                f"with --analyze {args.analyze}, which reads the rows already in that directory without "
                "simulating (its what-ifs re-weight those rows): run the study again to change them; "
                "--analyze takes --robust P (the request of its failure regions), --json and --plot",
            )


def run(args: argparse.Namespace) -> int:
    """Run ``peginsert study``; returns the exit code."""
    from peginsert.study.config import StudyConfig
    from peginsert.study.contributors import contributors_of
    from peginsert.study.report import contributors_lines
    from peginsert.study.runner import DEFAULT_SCHEDULER_TIMEOUT_S, StudyInterrupted
    from peginsert.study.storage import MANIFEST_NAME
    from peginsert.study.workflow import run as run_workflow

    if args.write_config:
        refuse_with_write_config(args)
        text = resources.files("peginsert").joinpath("data/default_study.toml").read_text(encoding="utf-8")
        write_text_atomic(args.write_config, text)
        print(f"wrote the default study to {args.write_config}")
        return 0
    if args.analyze:
        _refuse_with_analyze(args)
    if args.resume and not args.out:
        print("peginsert study: error: --resume needs --out DIR (the study to continue)", file=sys.stderr)
        return 2
    if args.resume and not (Path(args.out) / MANIFEST_NAME).exists():
        print(
            f"peginsert study: error: --resume: no study in {args.out} (no {MANIFEST_NAME}); start one with "
            f"--out {args.out} and without --resume",
            file=sys.stderr,
        )
        return 2
    if args.analyze:
        p = args.robust if args.robust else None
        if p is not None and not 0.0 < p < 1.0:
            raise ParameterError(
                "--robust", p, "a probability in (0, 1) (0.99 or 99%): the success the range must meet"
            )
        table = contributors_of(args.analyze, probability=p).to_dict()
        if args.plot:
            from peginsert.study.plots import plot_contributors

            plot_contributors(table, args.plot, source=f"the {table['n']} rows in {args.analyze}")
        if args.json:
            print(json.dumps({"contributors": table}, indent=2))
        else:
            lines = [f"peginsert study: the {table['n']} rows in {args.analyze}", *contributors_lines(table)]
            if args.plot:
                lines.append(f"wrote the contributors' figure to {args.plot}")
            print("\n".join(lines))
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
    if (wants_exports(args) or args.form) and config.robust_probability <= 0:
        raise ParameterError(
            "--robust",
            config.robust_probability,
            "> 0 with --vplus, --csv, --plan-out or --form: they hold a robust plan",
        )
    if args.form and not wants_exports(args):
        raise NotTogether("--form", args.form, "without --vplus, --csv or --plan-out: it names the plan they hold")
    if args.scheduler_timeout is not None and not (args.scheduler or args.scheduler_file):
        raise NotTogether(
            "--scheduler-timeout",
            args.scheduler_timeout,
            "without --scheduler or --scheduler-file: it is how long to wait for that scheduler",
        )
    what_if = None
    if args.what_if:
        what_if = ",".join(args.what_if)
        if len(args.what_if) == 1 and (args.what_if[0].endswith(".toml") or Path(args.what_if[0]).is_file()):
            what_if = args.what_if[0]
            check_input_file("--what-if", what_if)
    try:
        report = run_workflow(
            config,
            worst_case=not args.no_worst_case,
            what_if=what_if,
            out_dir=args.out,
            resume=args.resume,
            chunk_size=args.chunk_size,
            executor="dask" if (args.scheduler or args.scheduler_file) else "local",
            scheduler=args.scheduler,
            scheduler_file=args.scheduler_file,
            scheduler_timeout_s=DEFAULT_SCHEDULER_TIMEOUT_S
            if args.scheduler_timeout is None
            else args.scheduler_timeout,
            progress=not args.no_progress,
            plot=args.plot,
            overwrite=args.force,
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
    if not report.studied:
        print(f"peginsert study: {report.reason}", file=sys.stderr)
        return 1
    written: list[str] = []
    refused = None
    if wants_exports(args):
        from peginsert.errors import ParameterError as Refused
        from peginsert.export import chosen_of_study

        try:
            written = write_exports(args, chosen_of_study(report, args.form))
        except Refused as e:
            refused = str(e)
    if args.json:
        d = report.to_dict()
        if wants_exports(args):
            d["files"] = written
        print(json.dumps(d, indent=2))
    else:
        print(report.summary())
        for line in written:
            print(f"  wrote            {line}")
    if refused is not None:
        print(f"peginsert study: nothing written: {refused}", file=sys.stderr)
        return 1
    robust = report.robust
    if robust is not None and robust.recommended is None:
        # The study asked for a robust plan and none is certified at its request: short of it.
        print(
            f"peginsert study: no robust plan is certified to insert {100 * robust.probability:g} % "
            "(the summary says why, form by form)",
            file=sys.stderr,
        )
        return 1
    return 0
