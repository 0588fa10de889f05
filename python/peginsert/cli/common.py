"""What the commands share: the exit codes, option types, and the checks of file arguments made
before any work."""

from __future__ import annotations

import argparse
import math
from collections.abc import Sequence
from decimal import Decimal
from typing import Any

from peginsert.errors import ParameterError
from peginsert.files import check_input_file, check_output_file, same_file

__all__ = [
    "EXIT_CODES",
    "NotTogether",
    "add_force_option",
    "check_paths",
    "count",
    "exit_codes_text",
    "refuse_with_write_config",
    "probability",
    "timeout",
]


class NotTogether(ParameterError):
    """An option that does not apply together with the others given: ``field`` is the option,
    ``value`` what it was given (True for a flag), ``allowed`` why it does not apply and what
    does (exit code 2)."""

    def _message(self) -> str:
        given = self.field if self.value is True else f"{self.field} {self.value!r}"
        return f"{given} does not apply {self.allowed}"


def refuse_with_write_config(args: argparse.Namespace) -> None:
    """``--write-config FILE`` writes the default file and does nothing else: any other option
    given with it (one whose value is not its parser's default, ``args.defaults``) but ``--force``
    (which lets it replace the file) and ``--no-progress`` is refused, naming it, rather than
    silently ignored."""
    for dest, default in getattr(args, "defaults", {}).items():
        if dest in _WITH_WRITE_CONFIG or getattr(args, dest, default) == default:
            continue
        flag = "--" + dest.replace("_", "-")
        value = getattr(args, dest)
        raise NotTogether(
            flag,
            True if value is True else value,
            f"with --write-config {args.write_config}, which writes the default file and exits: give it alone "
            "(or with --force)",
        )


#: What may come with ``--write-config`` (argparse's own destinations, and the two options that
#: concern writing it).
_WITH_WRITE_CONFIG = frozenset({"write_config", "help", "run", "defaults", "force", "no_progress"})


#: Every exit code of the ``peginsert`` commands and what it means (each command's --help, the
#: module docstring of :mod:`peginsert.cli` and the README list these).
EXIT_CODES: tuple[tuple[int, str], ...] = (
    (0, "success"),
    (
        1,
        "no safe outcome: infeasible, no verified plan safe, or a plan short of its study's request (the reason is printed)",
    ),
    (
        2,
        "bad input: a config value (named by its TOML key and file) or an argument (named), an input that is not a "
        "regular file, an output that cannot be written, options that do not apply together; all checked before any "
        "work",
    ),
    (3, "a file could not be read or written (the system's reason, in one line)"),
    (130, "interrupted (Ctrl-C); a study's rows so far are kept in --out DIR"),
    (141, "the reader of the output went away (peginsert study | head)"),
)


def exit_codes_text() -> str:
    """The exit codes as one sentence, for a command's ``--help``."""
    return "Exit codes: " + "; ".join(f"{code} {meaning}" for code, meaning in EXIT_CODES) + "."


def timeout(text: str) -> float:
    """Seconds in (0, 3600]."""
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not 0 < value <= 3600:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number of seconds in (0, 3600]")
    return value


def probability(text: str) -> float:
    """A probability, as a fraction (``0.999``) or a percentage (``99.9%``)."""
    t = text.strip()
    percent = t.endswith("%")
    try:
        # Decimal, so that 99.9% is 0.999 exactly as written, not 0.9990000000000001.
        return float(Decimal(t[:-1].strip()) / 100) if percent else float(t)
    except (ValueError, ArithmeticError):
        raise argparse.ArgumentTypeError(f"{text!r} is not a probability (e.g. 0.999 or 99.9%)") from None


def count(text: str) -> int:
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


#: The file arguments the commands read, and those they write (with their flags).
INPUTS: tuple[tuple[str, str], ...] = (("config", "--config"), ("robot", "--robot"))
OUTPUTS: tuple[tuple[str, str], ...] = (
    ("csv", "--csv"),
    ("vplus", "--vplus"),
    ("plan_out", "--plan-out"),
    ("plot", "--plot"),
    ("write_config", "--write-config"),
)


def add_force_option(p: Any, *flags: str) -> None:
    """``--force`` on a command's parser: without it, no output file (``flags``) replaces an
    existing one."""
    p.add_argument("--force", action="store_true", help=f"let {', '.join(flags)} replace existing files")


def check_paths(args: argparse.Namespace, inputs: Sequence[tuple[str, str]] = INPUTS) -> None:
    """Inputs are regular files; outputs can be written, are not an input nor another output
    of the same command, and (without ``--force``) do not exist yet: refused before any work."""
    given = [getattr(args, name, None) for name, _ in inputs]
    for (_, flag), value in zip(inputs, given):
        if value is not None:
            check_input_file(flag, value)
    written: list[tuple[str, str]] = []
    for name, flag in OUTPUTS:
        value = getattr(args, name, None)
        if value is not None:
            check_output_file(flag, value, overwrite=bool(getattr(args, "force", False)), inputs=given)
            for other_flag, other in written:
                if same_file(value, other):
                    raise ParameterError(flag, value, f"another file than {other_flag} {other} (both would be written)")
            written.append((flag, value))
