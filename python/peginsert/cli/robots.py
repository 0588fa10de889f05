"""``peginsert robots``: the embedded robot library."""

from __future__ import annotations

import argparse
import json
from typing import Any

from peginsert.cli.common import exit_codes_text

__all__ = ["add_parser", "run"]


def add_parser(commands: Any) -> None:
    """Add ``robots`` to the command line's subparsers."""
    p = commands.add_parser(
        "robots",
        help="list the embedded robots, their reach and what their makers publish",
        description="List the robot library: the names a scenario's robot = \"NAME\" selects, each robot's "
        "reach (a1 + a2), the values taken from the maker's datasheet and the datasheet. " + exit_codes_text(),
    )
    p.add_argument("--json", action="store_true", help="print one JSON object instead of the table")
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    """Run ``peginsert robots``; returns the exit code."""
    from peginsert.robots import library

    entries = library()
    if args.json:
        print(json.dumps({"robots": [e.to_dict() for e in entries]}, indent=2))
        return 0
    print('peginsert robots: the library (a scenario selects one with robot = "NAME")')
    print(f"  {'name':<18}{'reach':>9}  published (the rest is illustrative)")
    for e in entries:
        print(f"  {e.name:<18}{e.reach_m * 1e3:6.0f} mm  {', '.join(e.published) or 'nothing'}")
        print(f"  {'':<18}{'':>9}  {e.title}; source: {e.source or 'see the file header'}; controller: {e.controller}")
    return 0
