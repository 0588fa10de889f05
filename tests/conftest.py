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
    once, not once per worker."""
    for item in items:
        info = getattr(item, "_fixtureinfo", None)
        if info is None:
            continue
        for name in info.names_closure:
            defs = info.name2fixturedefs.get(name)
            if not defs:
                continue
            d = defs[-1]
            if d.scope in ("module", "package", "session") and d.baseid and "conftest" not in (d.baseid or ""):
                item.add_marker(pytest.mark.xdist_group(f"{d.baseid}::{name}"))
                break


_PLANS: dict[tuple[str, bool], object] = {}


@pytest.fixture
def plan_once(monkeypatch: pytest.MonkeyPatch) -> None:
    """The nominal plan of each distinct scenario (``plan_insertion``, as ``peginsert plan`` and
    the study workflow call it) made once per worker process, for the tests of what a command
    does with it (its rows, files, summary, exit code), not of planning. A plan is a pure
    function of its scenario, so the cached one is the plan the call would make
    (test_cli_plan.py's test_write_config_then_config_gives_the_default_plan holds that the
    default plan made twice is the same, to its JSON)."""
    import peginsert.planner as planner
    import peginsert.study.workflow as workflow

    real = planner.plan_insertion

    def plan_insertion(scenario: object, *, baseline: bool = True, **kw: object) -> object:
        if kw:
            return real(scenario, baseline=baseline, **kw)  # type: ignore[arg-type]
        key = (scenario.to_toml(), baseline)  # type: ignore[attr-defined]
        if key not in _PLANS:
            _PLANS[key] = real(scenario, baseline=baseline)  # type: ignore[arg-type]
        return _PLANS[key]

    monkeypatch.setattr(planner, "plan_insertion", plan_insertion)
    monkeypatch.setattr(workflow, "plan_insertion", plan_insertion)
