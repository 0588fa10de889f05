"""The ``peginsert`` command line: one module per command (:mod:`~peginsert.cli.plan`,
:mod:`~peginsert.cli.study`, :mod:`~peginsert.cli.verify`, :mod:`~peginsert.cli.response`,
:mod:`~peginsert.cli.identify`, :mod:`~peginsert.cli.robots`), each of which parses its options,
calls the library and prints what it returns.

Exit codes: one table, :data:`~peginsert.cli.common.EXIT_CODES`, which every command's
``--help`` and the README list word for word (0 success, 1 no safe outcome, 2 bad input, 3 a
file could not be read or written, 130 interrupted, 141 the reader of the output went away,
without a traceback). Every file the commands write is written atomically: a failure leaves the
old file as it was.
"""

from __future__ import annotations

import argparse
import contextlib
import functools
import os
import sys
import warnings
from collections.abc import Callable, Sequence

from peginsert._core import __version__
from peginsert.cli import identify, plan, response, robots, study, verify
from peginsert.cli.common import check_paths, exit_codes_text
from peginsert.errors import PeginsertError

__all__ = ["main"]

#: The commands, in the order ``peginsert --help`` lists them.
COMMANDS = (plan, study, verify, response, identify, robots)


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
        check_paths(args)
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
    except MemoryError as e:
        # The core refuses, before allocating, outputs larger than the machine's memory: the
        # input asked for too much (a step too fine, too many samples), named in the message.
        print(f"peginsert {args.command}: error: {e or 'out of memory'}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"peginsert {args.command}: interrupted", file=sys.stderr)
        return 130


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="peginsert",
        description="How fast can this robot insert this part without damaging it? " + exit_codes_text(),
    )
    parser.add_argument("--version", action="version", version=f"peginsert {__version__}")
    commands = parser.add_subparsers(dest="command", metavar="COMMAND")
    for command in COMMANDS:
        command.add_parser(commands)
    return parser
