"""The robot library (:mod:`peginsert.robots`): every embedded robot loads, its reach is its
links', ``peginsert robots`` lists them, and a scenario selects one by name."""

from __future__ import annotations

import json
from importlib import resources
from pathlib import Path

import pytest
import tomli_w

import peginsert as pg
from peginsert._toml import tomllib
from peginsert.cli import main
from peginsert.planner import plan_insertion
from peginsert.robots import library, load_robot, robot_names
from peginsert.scenario import Scenario


@pytest.mark.parametrize("entry", library(), ids=lambda e: e.name)
def test_every_library_robot_loads_and_its_reach_is_its_links(entry: object, tmp_path: Path) -> None:
    from peginsert.robots import RobotEntry

    assert isinstance(entry, RobotEntry)
    path = tmp_path / "robot.toml"
    path.write_text(resources.files("peginsert").joinpath(entry.file).read_text(encoding="utf-8"))
    robot = pg.Scara.from_toml(path)
    assert entry.reach_m == pytest.approx(sum(robot.link_lengths), abs=1e-12)
    assert "link_lengths" in entry.published and "joint_limits" in entry.published
    assert load_robot(entry.name) == robot


def test_the_library_has_three_robots_of_different_sizes() -> None:
    names = robot_names()
    assert names[0] == "adept_one" and {"adept_cobra_s600", "adept_cobra_s800"} <= set(names)
    reach = {e.name: e.reach_m for e in library()}
    assert reach["adept_cobra_s600"] == pytest.approx(0.600) and reach["adept_cobra_s800"] == pytest.approx(0.800)
    assert load_robot("adept_one") == pg.Scara.adept_one()
    for e in library():
        if e.name != "adept_one":
            assert e.source is not None and "datasheet" in e.source


def test_peginsert_robots_lists_them(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["robots", "--json"]) == 0
    robots = json.loads(capsys.readouterr().out)["robots"]
    assert len(robots) >= 3
    assert {r["name"] for r in robots} >= {"adept_one", "adept_cobra_s600", "adept_cobra_s800"}
    assert all(r["reach_m"] > 0 and r["published"] for r in robots)
    assert main(["robots"]) == 0
    assert "adept_cobra_s600     600 mm" in capsys.readouterr().out


def _scenario_file(tmp_path: Path, robot: object) -> Path:
    data = tomllib.loads(Scenario.default().to_toml())
    data["robot"] = robot
    path = tmp_path / "scenario.toml"
    path.write_bytes(tomli_w.dumps(data).encode())
    return path


def test_a_scenario_selects_a_library_robot_by_name_and_plans(tmp_path: Path) -> None:
    scenario = Scenario.from_toml(_scenario_file(tmp_path, "adept_cobra_s600"))
    assert scenario.robot == load_robot("adept_cobra_s600")
    assert scenario.robot.link_lengths == (0.325, 0.275)
    plan = plan_insertion(scenario, baseline=False)  # SAFE or not, it must not raise
    assert plan.verdict


def test_an_unknown_robot_name_lists_the_known_ones(tmp_path: Path) -> None:
    with pytest.raises(pg.ConfigError) as e:
        Scenario.from_toml(_scenario_file(tmp_path, "adept_cobra_s650"))
    assert e.value.field == "robot" and e.value.value == "adept_cobra_s650"
    for name in robot_names():
        assert f'"{name}"' in e.value.allowed
    assert e.value.source is not None and "scenario.toml" in e.value.source
