"""Shared fixtures and the hypothesis profiles of the test suite."""

from __future__ import annotations

import os

import pytest
from hypothesis import HealthCheck, settings

import peginsert as pg

# The suite's profile, what the README's test command and CI run: derandomized, so a run draws
# the same examples on every machine and a failure in CI replays locally as it happened, and
# print_blob, so the failure prints the @reproduce_failure line of its falsifying example. No
# example database (the tests leave nothing behind) and no deadline (the numerics run in Rust
# and a first call may include thread-pool start-up). Example counts are set per test, modest,
# to keep the suite within its time budget.
settings.register_profile(
    "peginsert",
    deadline=None,
    database=None,
    derandomize=True,
    print_blob=True,
    suppress_health_check=[HealthCheck.too_slow],
)
# HYPOTHESIS_PROFILE=explore: fresh random examples on every run (hypothesis prints the seed of a
# failure: replay it with pytest --hypothesis-seed=SEED), to look for what the fixed ones miss.
settings.register_profile("explore", parent=settings.get_profile("peginsert"), derandomize=False)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "peginsert"))


@pytest.fixture(scope="session")
def adept() -> pg.Scara:
    """The embedded default robot."""
    return pg.Scara.adept_one()


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    """Under pytest-xdist (``--dist loadgroup``, set in pyproject.toml), the tests that share a
    module- or session-scoped fixture of a test module run on one worker, so that an expensive
    fixture (the default study's robust forms, a study run once for several tests) is computed
    once, not once per worker. The groups with a test marked ``slow``, then the other groups, are
    scheduled first (a stable sort): collected in file order, the heaviest came last and finished
    last, one worker busy for minutes while the other waited."""
    for item in items:
        info = getattr(item, "_fixtureinfo", None)
        if info is None:
            continue
        for name in info.names_closure:
            defs = info.name2fixturedefs.get(name)
            if not defs:
                continue
            d = defs[-1]
            # A test module's own fixture (its baseid the module's path); not this file's, which
            # every worker makes for itself (grouping on those put 201 tests on one worker).
            if d.scope in ("module", "package", "session") and (d.baseid or "").endswith(".py"):
                item.add_marker(pytest.mark.xdist_group(f"{d.baseid}::{name}"))
                break

    # A group moves as a whole, in the order pytest gave it (a module fixture with parameters is
    # made once per parameter only while its tests stay together).
    def group(item: pytest.Item) -> str:
        mark = item.get_closest_marker("xdist_group")
        return str(mark.args[0]) if mark else item.nodeid

    slow = {group(i) for i in items if i.get_closest_marker("slow")}
    items.sort(key=lambda i: 0 if group(i) in slow else 1 if i.get_closest_marker("xdist_group") else 2)


_PLANS: dict[tuple[str, bool], object] = {}
#: The planner itself, before any test replaces it.
_PLAN_INSERTION = pg.plan_insertion


def _planned(scenario: pg.Scenario, *, baseline: bool = True) -> pg.Plan:
    """``plan_insertion(scenario, baseline=baseline)``, made once per worker process and distinct
    scenario (its TOML). A plan is a pure function of its scenario, so the cached one is the
    plan the call would make (test_cli_plan.py's test_write_config_then_config_gives_the_default_plan
    holds that the default plan made twice is the same, to its JSON)."""
    key = (scenario.to_toml(), baseline)
    if key not in _PLANS:
        _PLANS[key] = _PLAN_INSERTION(scenario, baseline=baseline)
    return _PLANS[key]  # type: ignore[return-value]


@pytest.fixture(scope="session")
def planned() -> object:
    """:func:`_planned`: the nominal plan of a scenario, for the tests that take a plan as their
    input (its rows, files, margins, exports), not the tests of planning, which plan for
    themselves."""
    return _planned


@pytest.fixture
def plan_once(monkeypatch: pytest.MonkeyPatch) -> None:
    """``plan_insertion`` as ``peginsert plan`` and the study workflow call it, replaced by
    :func:`_planned`: for the tests of what a command does with the plan (its rows, files,
    summary, exit code), not of planning."""
    import peginsert.planner as planner
    import peginsert.study.workflow as workflow

    def plan_insertion(scenario: object, *, baseline: bool = True, **kw: object) -> object:
        if kw:
            return _PLAN_INSERTION(scenario, baseline=baseline, **kw)  # type: ignore[arg-type]
        return _planned(scenario, baseline=baseline)  # type: ignore[arg-type]

    monkeypatch.setattr(planner, "plan_insertion", plan_insertion)
    monkeypatch.setattr(workflow, "plan_insertion", plan_insertion)
