"""Scenario files (:class:`peginsert.scenario.Scenario`): the TOML round trip, the embedded
default, and errors naming the dotted key and the file (``ConfigError``: unknown, missing or
mistyped keys, malformed TOML, a missing file) or the field (``ParameterError``: values out of
range)."""

from __future__ import annotations

import copy
import math
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest
import tomli_w

from peginsert.contact import ContactModel
from peginsert.errors import ConfigError, ParameterError
from peginsert.geometry import Hole, Misalignment, Peg
from peginsert.insertion import SCENARIO_COLUMNS
from peginsert.scenario import FORCE_LIMIT_KINDS, Scenario

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

DEFAULT = Scenario.default()


def modified() -> Scenario:
    """Every field away from its default."""
    return DEFAULT.replace(
        robot=DEFAULT.robot.replace(masses=(14.0, 11.0, 2.5), servo_integral=(10.0, 5.0, 0.1), name="identified"),
        insertion_pose=(0.1, 1.4, -1.2),
        peg=Peg(0.0199, 0.0008, math.radians(40)),
        hole=Hole(0.02003, 0.0005, math.radians(35)),
        misalignment=Misalignment(0.00021, -0.00033, -0.004),
        force_limit=80.0,
        friction=0.15,
        contact=ContactModel(2e7, 300.0, 1e-3, 0.12),
        force_limit_kind="axial",
        moment_limit=3.5,
        start_height=0.03,
        standoff=0.001,
        insertion_depth=0.012,
        settle_time=0.08,
        dt=5e-5,
    )


@pytest.mark.parametrize("make", [lambda: DEFAULT, modified], ids=["default", "modified"])
def test_toml_round_trip_gives_an_equal_scenario(make: Callable[[], Scenario], tmp_path: Path) -> None:
    s = make()
    path = tmp_path / "scenario.toml"
    text = s.to_toml(path)
    assert path.read_text(encoding="utf-8") == text
    back = Scenario.from_toml(path)
    assert back == s
    assert back.robot.to_dict() == s.robot.to_dict()
    # And again: the text is a fixed point.
    assert back.to_toml() == text


def test_equality_sees_every_field() -> None:
    """The round trip's equality is not vacuous: changing any one field breaks it."""
    m = modified()
    for name in (
        "robot",
        "insertion_pose",
        "peg",
        "hole",
        "misalignment",
        "force_limit",
        "friction",
        "contact",
        "force_limit_kind",
        "moment_limit",
        "start_height",
        "standoff",
        "insertion_depth",
        "settle_time",
        "dt",
    ):
        assert DEFAULT.replace(**{name: getattr(m, name)}) != DEFAULT, name


def test_the_embedded_default() -> None:
    s = DEFAULT
    assert s.peg == Peg(0.020, 0.001, math.radians(45))
    assert s.hole == Hole(0.02005)
    assert s.misalignment == Misalignment(-0.0003, -0.0001, math.radians(0.1))
    assert (s.force_limit, s.force_limit_kind, s.moment_limit, s.friction) == (100.0, "resultant", None, 0.1)
    assert s.insertion_pose == pytest.approx((0.0, math.pi / 2, -math.pi / 2), abs=1e-15)
    assert "Adept One" in s.robot.name
    assert s.row().shape == (len(SCENARIO_COLUMNS),) == (15,)
    assert SCENARIO_COLUMNS[-2:] == ("contact_stiffness", "contact_damping")
    assert s.force_limit_kind in FORCE_LIMIT_KINDS


def test_a_minimal_file_takes_the_defaults(tmp_path: Path) -> None:
    path = tmp_path / "minimal.toml"
    path.write_text("[peg]\nwidth = 0.02\n[hole]\nwidth = 0.0201\n[limits]\nforce = 50\n", encoding="utf-8")
    s = Scenario.from_toml(path)
    assert s == Scenario(Peg(0.02), Hole(0.0201), Misalignment(0.0, 0.0, 0.0), 50.0)
    assert s.robot == DEFAULT.robot and s.contact == ContactModel()


def test_the_robot_may_be_a_file_next_to_the_scenario(tmp_path: Path) -> None:
    robot = DEFAULT.robot.replace(masses=(16.0, 12.0, 2.0), name="from a file")
    (tmp_path / "robots").mkdir()
    robot.to_toml(tmp_path / "robots" / "mine.toml")
    data = tomllib.loads(DEFAULT.to_toml())
    data["robot"] = "robots/mine.toml"
    path = tmp_path / "scenario.toml"
    path.write_bytes(tomli_w.dumps(data).encode())
    assert Scenario.from_toml(path).robot == robot
    data["robot"] = "adept_one"
    path.write_bytes(tomli_w.dumps(data).encode())
    assert Scenario.from_toml(path).robot == DEFAULT.robot


# -- errors ------------------------------------------------------------------------------------


def setting(path: str, value: Any) -> Callable[[dict[str, Any]], None]:
    def change(data: dict[str, Any]) -> None:
        *tables, key = path.split(".")
        t = data
        for k in tables:
            t = t[k]
        t[key] = value

    return change


def removing(path: str) -> Callable[[dict[str, Any]], None]:
    def change(data: dict[str, Any]) -> None:
        *tables, key = path.split(".")
        t = data
        for k in tables:
            t = t[k]
        del t[key]

    return change


def write_changed(tmp_path: Path, change: Callable[[dict[str, Any]], None]) -> Path:
    data = copy.deepcopy(tomllib.loads(DEFAULT.to_toml()))
    change(data)
    path = tmp_path / "bad.toml"
    path.write_bytes(tomli_w.dumps(data).encode())
    return path


CONFIG_ERRORS = [
    # unknown keys
    (setting("extras", {"x": 1}), "extras"),
    (setting("peg.colour", "red"), "peg.colour"),
    (setting("limits.torque", 5.0), "limits.torque"),
    (setting("robot.colour", 1), "robot.colour"),
    # wrong types
    (setting("peg.width", "20 mm"), "peg.width"),
    (setting("peg.width", True), "peg.width"),
    (setting("peg", 3), "peg"),
    (setting("contact.friction", "low"), "contact.friction"),
    (setting("limits.force_kind", 3), "limits.force_kind"),
    (setting("pose.insertion_pose", [0.0, 1.5]), "pose.insertion_pose"),
    (setting("pose.insertion_pose", [0.0, "a", 1.0]), "pose.insertion_pose[1]"),
    (setting("robot.masses", "heavy"), "robot.masses"),
    (setting("robot", 5), "robot"),
    (setting("robot", "no-such-robot.toml"), "robot"),
    # missing required keys
    (removing("peg.width"), "peg.width"),
    (removing("hole"), "hole.width"),
    (removing("limits.force"), "limits.force"),
    (removing("robot.masses"), "robot.masses"),
]


@pytest.mark.parametrize("change, field", CONFIG_ERRORS, ids=[f for _, f in CONFIG_ERRORS])
def test_config_errors_name_the_dotted_key_and_the_file(change: Any, field: str, tmp_path: Path) -> None:
    path = write_changed(tmp_path, change)
    with pytest.raises(ConfigError) as e:
        Scenario.from_toml(path)
    assert e.value.field == field
    assert e.value.source == str(path)
    message = str(e.value)
    assert field in message and str(path) in message


def test_malformed_toml_and_a_missing_file_are_config_errors(tmp_path: Path) -> None:
    path = tmp_path / "broken.toml"
    path.write_text("[peg]\nwidth = = 0.02\n", encoding="utf-8")
    with pytest.raises(ConfigError) as e:
        Scenario.from_toml(path)
    assert e.value.field == "<file>" and e.value.source == str(path)
    assert "TOML" in str(e.value) and str(path) in str(e.value)
    missing = tmp_path / "nowhere.toml"
    with pytest.raises(ConfigError) as e:
        Scenario.from_toml(missing)
    assert e.value.source == str(missing) and str(missing) in str(e.value)


PARAMETER_ERRORS = [
    (setting("peg.width", -0.02), "peg.width"),
    (setting("peg.chamfer_width", 0.011), "peg.chamfer_width"),
    (setting("hole.width", 0.019), "hole.width"),
    (setting("hole.chamfer_angle", 2.0), "hole.chamfer_angle"),
    (setting("misalignment.dx", math.inf), "misalignment.dx"),
    (setting("contact.friction", -0.1), "contact.friction"),
    (setting("contact.stiffness", -1.0), "contact.stiffness"),
    (setting("contact.sensor_height", -0.1), "contact.sensor_height"),
    (setting("limits.force", 0.0), "limits.force"),
    (setting("limits.force_kind", "torque"), "limits.force_kind"),
    (setting("limits.moment", -1.0), "limits.moment"),
    (setting("motion.standoff", 0.1), "motion.standoff"),
    (setting("motion.insertion_depth", 0.0), "motion.insertion_depth"),
    # A hole so much lower than believed that the command's final depth is short of its bore.
    (setting("misalignment.dz", -0.0095), "motion.insertion_depth"),
    # So much higher that the approach would stop above the start.
    (setting("misalignment.dz", 0.0246), "misalignment.dz"),
    (setting("simulation.dt", 0.5), "simulation.dt"),
    (setting("pose.insertion_pose", [0.0, 3.0, 0.0]), "pose.insertion_pose[1] (theta2)"),
    (setting("robot.masses", [-1.0, 12.0, 2.0]), "robot.masses[0]"),
]


@pytest.mark.parametrize("change, field", PARAMETER_ERRORS, ids=[f for _, f in PARAMETER_ERRORS])
def test_out_of_range_values_raise_parameter_error_naming_the_field(change: Any, field: str, tmp_path: Path) -> None:
    path = write_changed(tmp_path, change)
    with pytest.raises(ParameterError) as e:
        Scenario.from_toml(path)
    assert not isinstance(e.value, ConfigError), "a value of the right type but out of range"
    assert e.value.field == field  # the key as the file spells it
    assert field in str(e.value) and str(path) in str(e.value)  # and the file
