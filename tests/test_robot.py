"""The robot model object: the embedded Adept One (docs/method.md, "The default robot"), TOML round trips,
``replace``, pickling, equality and hashing, and the constructor's defaults."""

from __future__ import annotations

import copy
import inspect
import math
import pickle
from importlib import resources
from pathlib import Path

import numpy as np
import pytest
from _strategies import robots
from hypothesis import given, settings

import peginsert as pg
from peginsert import _core
from peginsert.robot import ROBOT_FIELDS

DEG = math.pi / 180
#: The default pose of the CLI and the README: elbow bent 90 deg, tool yaw 0.
DEFAULT_POSE = np.array([0.0, 90.0, -90.0]) * DEG


def test_adept_one_published_values(adept: pg.Scara) -> None:
    assert adept.link_lengths == (0.425, 0.375)
    for (lo, hi), deg in zip(adept.joint_limits, (150.0, 147.0, 277.0)):
        assert lo == pytest.approx(-deg * DEG, abs=1e-12) and hi == pytest.approx(deg * DEG, abs=1e-12)


def test_adept_one_illustrative_values_are_those_of_the_design(adept: pg.Scara) -> None:
    assert adept.masses == (15.0, 12.0, 2.0)
    assert adept.com_distances == (0.2, 0.2)
    assert adept.inertias == (0.35, 0.20, 0.013)
    assert adept.servo_stiffness == (2e4, 8e3, 300.0)
    assert adept.servo_integral == adept.coulomb_friction == adept.viscous_friction == (0.0, 0.0, 0.0)
    assert "illustrative" in adept.name.lower()


def test_embedded_toml_labels_the_unpublished_values_as_illustrative() -> None:
    text = resources.files("peginsert").joinpath("data/adept_one.toml").read_text(encoding="utf-8")
    assert "ILLUSTRATIVE, NOT MEASURED" in text
    rows = {line.split("=")[0].strip(): line for line in text.splitlines() if "=" in line and not line.startswith("#")}
    for key in ("masses", "com_distances", "inertias", "servo_stiffness", "servo_damping"):
        assert "illustrative" in rows[key], key
    for key in ("link_lengths", "joint_limits"):
        assert "published" in rows[key], key
    assert (
        pg.Scara.adept_one().to_dict()
        == pg.Scara.from_toml(Path(str(resources.files("peginsert").joinpath("data/adept_one.toml")))).to_dict()
    )


def test_adept_one_is_cached_and_subclasses_get_their_own_class() -> None:
    assert pg.Scara.adept_one() is pg.Scara.adept_one()

    class Mine(pg.Scara):
        __slots__ = ()

    mine = Mine.adept_one()
    assert type(mine) is Mine and mine.to_dict() == pg.Scara.adept_one().to_dict()


def test_modes_and_tool_stiffness_at_the_default_pose(adept: pg.Scara) -> None:
    freq = adept.natural_frequencies(DEFAULT_POSE)
    assert np.all((5.0 <= freq) & (freq <= 25.0)), freq
    c = adept.compliance_hand(DEFAULT_POSE)
    k_xy_n_per_mm = 1e-3 / np.diag(c)[:2]
    assert np.all((10.0 <= k_xy_n_per_mm) & (k_xy_n_per_mm <= 200.0)), k_xy_n_per_mm
    k = np.diag(adept.stiffness_hand(DEFAULT_POSE))[:2] * 1e-3
    assert np.all((10.0 <= k) & (k <= 200.0)), k
    _, zeta = adept.natural_modes(DEFAULT_POSE)
    assert np.all((0 < zeta) & (zeta < 1)), zeta  # under-damped, as a stiff servo is


def test_toml_round_trip(adept: pg.Scara, tmp_path: Path) -> None:
    robot = adept.replace(
        name="round trip", servo_integral=(10.0, 5.0, 0.1), coulomb_friction=(0.3, 0.2, 0.01), quill_mass=1.234567890123
    )
    path = tmp_path / "robot.toml"
    text = robot.to_toml(path)
    assert path.read_text(encoding="utf-8") == text
    assert text.startswith("# peginsert robot: round trip")
    back = pg.Scara.from_toml(path)
    assert type(back) is pg.Scara
    assert back == robot and back.to_dict() == robot.to_dict()
    assert pg.Scara.from_toml(str(path)) == robot
    assert robot.to_toml() == text  # no path: text only


@settings(max_examples=20)
@given(robots(friction=True, integral=True))
def test_toml_round_trip_is_exact_for_random_robots(robot: pg.Scara) -> None:
    import tempfile

    with tempfile.TemporaryDirectory() as d:
        path = Path(d) / "r.toml"
        robot.to_toml(path)
        assert pg.Scara.from_toml(path) == robot


def test_from_mapping_with_only_the_required_keys_uses_the_defaults(adept: pg.Scara) -> None:
    d = adept.to_dict()
    required = {
        k: d[k] for k in ("link_lengths", "masses", "com_distances", "inertias", "servo_stiffness", "servo_damping")
    }
    robot = pg.Scara.from_mapping(required)
    assert robot.name == "custom"
    assert robot.joint_limits == ((-math.pi, math.pi),) * 3
    assert robot.friction_velocity == 0.01


def test_python_defaults_are_the_extensions(adept: pg.Scara) -> None:
    # peginsert.Scara restates the extension's defaults in its signature; they must agree.
    d = adept.to_dict()
    required = {
        k: d[k] for k in ("link_lengths", "masses", "com_distances", "inertias", "servo_stiffness", "servo_damping")
    }
    ours, theirs = pg.Scara(**required), _core.Scara(**required)
    assert ours.to_dict() == theirs.to_dict()
    params = inspect.signature(pg.Scara.__new__).parameters
    assert set(params) - {"cls"} == set(ROBOT_FIELDS)


def test_replace(adept: pg.Scara) -> None:
    heavier = adept.replace(masses=(16.0, 12.0, 2.5), name="heavier")
    assert heavier.masses == (16.0, 12.0, 2.5) and heavier.name == "heavier"
    changed = {k for k in ROBOT_FIELDS if heavier.to_dict()[k] != adept.to_dict()[k]}
    assert changed == {"masses", "name"}
    assert adept.masses == (15.0, 12.0, 2.0)  # the original is untouched
    assert type(heavier) is pg.Scara
    assert adept.replace() == adept
    # The dynamics follow the new parameters.
    assert heavier.mass_matrix(DEFAULT_POSE)[0, 0] > adept.mass_matrix(DEFAULT_POSE)[0, 0]


def test_robot_is_immutable(adept: pg.Scara) -> None:
    with pytest.raises(AttributeError):
        adept.masses = (1.0, 1.0, 1.0)  # type: ignore[misc]
    with pytest.raises(AttributeError):
        adept.colour = "red"  # type: ignore[attr-defined]


def test_pickle_and_copy_round_trip(adept: pg.Scara) -> None:
    robot = adept.replace(name="pickled", viscous_friction=(1.0, 2.0, 3.0))
    for back in (pickle.loads(pickle.dumps(robot)), copy.deepcopy(robot), copy.copy(robot)):
        assert type(back) is pg.Scara and back == robot and hash(back) == hash(robot)
        np.testing.assert_array_equal(back.mass_matrix(DEFAULT_POSE), robot.mass_matrix(DEFAULT_POSE))


def test_equality_and_hash(adept: pg.Scara) -> None:
    same = pg.Scara(**adept.to_dict())
    assert same == adept and hash(same) == hash(adept)
    assert same is not adept
    different = [
        adept.replace(name="other"),
        adept.replace(masses=(15.0, 12.0, 2.000001)),
        adept.replace(joint_limits=((-1.0, 1.0),) * 3),
        adept.replace(quill_full_speed=0.6),
    ]
    for other in different:
        assert other != adept
    assert len({adept, same, *different}) == 1 + len(different)
    assert adept != "adept" and adept != adept.to_dict()


def test_robot_fields_are_the_dict_keys_and_the_constructor_arguments(adept: pg.Scara) -> None:
    assert list(ROBOT_FIELDS) == list(adept.to_dict())
    for key, shape in ROBOT_FIELDS.items():
        value = adept.to_dict()[key]
        assert value == getattr(adept, key)
        if shape == "str":
            assert isinstance(value, str)
        elif shape == ():
            assert isinstance(value, float)
        else:
            assert np.shape(value) == shape, key


def test_repr_names_the_class_and_the_robot(adept: pg.Scara) -> None:
    text = repr(adept)
    assert text.startswith("Scara(name=") and adept.name in text and "0.425" in text


def test_degrees_helper() -> None:
    from peginsert.robot import degrees

    assert degrees((math.pi, -math.pi / 2)) == pytest.approx((180.0, -90.0))
