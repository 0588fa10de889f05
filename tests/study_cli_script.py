"""Runs ``peginsert`` (its real ``main``) in its own process, for the crash and Ctrl-C tests of
the CLI.

    python tests/study_cli_script.py [--plan PICKLE] study --n N --out DIR ...

Exactly ``peginsert ARGS`` except that

- SIGINT raises KeyboardInterrupt even when the parent runs with SIGINT ignored (a background
  shell job): Python would otherwise inherit the ignored disposition and the test's Ctrl-C would
  never arrive;
- with ``--plan PICKLE`` (a pickled ``(scenario TOML, baseline, Plan)`` the parent made), the
  study takes that plan for that scenario instead of planning it again: a plan is a pure function
  of its scenario (conftest.py's ``plan_once`` rests on the same fact), and these tests are of
  what the study does after the plan.
"""

from __future__ import annotations

import pickle
import signal
import sys
from pathlib import Path
from typing import Any

import peginsert.study.workflow as workflow
from peginsert.cli import main
from peginsert.planner import Plan
from peginsert.scenario import Scenario


def _use_plan(path: str) -> None:
    """The study's planner answers the pickled scenario with the pickled plan."""
    toml, with_baseline, plan = pickle.loads(Path(path).read_bytes())
    real = workflow.plan_insertion

    def planned(scenario: Scenario, *, baseline: bool = True, **kw: Any) -> Plan:
        if not kw and (scenario.to_toml(), baseline) == (toml, with_baseline):
            return plan
        return real(scenario, baseline=baseline, **kw)

    workflow.plan_insertion = planned  # type: ignore[assignment]


if __name__ == "__main__":
    signal.signal(signal.SIGINT, signal.default_int_handler)
    args = sys.argv[1:]
    if args[:1] == ["--plan"]:
        _use_plan(args[1])
        args = args[2:]
    sys.exit(main(args))
