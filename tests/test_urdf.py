"""URDF import (peginsert.urdf, extra ``peginsert[urdf]``): the SCARA check, the parameters read
from a URDF written here, the Adept One round trip, the named errors and the scenario form."""

from __future__ import annotations

import math
import os
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest

pytest.importorskip("yourdfpy")

import peginsert as pg  # noqa: E402
from peginsert import ConfigError, Scara  # noqa: E402
from peginsert.planner import plan_insertion  # noqa: E402
from peginsert.scenario import Scenario  # noqa: E402
from peginsert.urdf import robot_from_urdf  # noqa: E402

SERVO = {"servo_stiffness": [2.0e4, 8.0e3, 300.0], "servo_damping": [100.0, 35.0, 1.0]}
POSES = [(0.0, 1.0, -0.5), (0.7, -2.0, 3.0), (-1.2, 0.3, 0.0), (2.0, 2.4, -3.5)]


def _inertial(
    mass: float, com: tuple[float, float, float], izz: float, rpy: str = "0 0 0", iyy: float | None = None
) -> str:
    x, y, z = com
    if iyy is None:
        iyy = 0.5 * izz
    return (
        f'<inertial><origin xyz="{x!r} {y!r} {z!r}" rpy="{rpy}"/><mass value="{mass!r}"/>'
        f'<inertia ixx="{0.7 * izz!r}" ixy="0" ixz="0" iyy="{iyy!r}" iyz="0" izz="{izz!r}"/></inertial>'
    )


def _joint(
    name: str,
    kind: str,
    parent: str,
    child: str,
    xyz: str,
    axis: str = "0 0 1",
    limits: tuple[float, float] | None = None,
    rpy: str = "0 0 0",
) -> str:
    limit = "" if limits is None else f'<limit lower="{limits[0]!r}" upper="{limits[1]!r}" effort="100" velocity="1"/>'
    return (
        f'<joint name="{name}" type="{kind}"><parent link="{parent}"/><child link="{child}"/>'
        f'<origin xyz="{xyz}" rpy="{rpy}"/><axis xyz="{axis}"/>{limit}</joint>'
    )


#: The test arm's numbers (SI): what the import must find.
A1, A2 = 0.5, 0.3
M1, R1, I1 = 10.0, 0.22, 0.4
M2, R2, I2 = 6.0, 0.14, 0.15
MW, IW = 0.5, 0.002  # the wrist link (turned by the wrist joint)
MQ, IQ, DQ = 1.5, 0.01, 0.001  # the quill link, its COM 1 mm off the wrist axis
LIMITS = ((-2.0, 2.1), (-2.5, 2.4), (-4.0, 4.0))


def scara_urdf(
    path: Path,
    *,
    order: str = "RRRP",
    elbow_axis: str = "0 0 1",
    quill_kind: str = "prismatic",
    link2_com_y: float = 0.0,
    link1_inertial: bool = True,
    bend: float = 0.0,
) -> Path:
    """A SCARA URDF: base (its shoulder offset by (0.1, 0.2, 0.3)), upper_arm, forearm, then the
    wrist and quill links in the given order of their joints."""
    link1 = _inertial(M1, (R1, 0.0, 0.05), I1) if link1_inertial else ""
    # link 2's inertia frame rolled 90 deg about x: its iyy is the vertical inertia.
    link2 = _inertial(M2, (R2, link2_com_y, -0.02), 0.9, rpy=f"{math.pi / 2!r} 0 0", iyy=I2)
    wrist_xyz = f"{A2!r} 0 0"  # along the forearm's x axis: turned by `bend` at the elbow
    parts = [
        '<link name="base"><inertial><mass value="50"/><inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial></link>',
        f'<link name="upper_arm">{link1}</link>',
        f'<link name="forearm">{link2}</link>',
        _joint("shoulder", "revolute", "base", "upper_arm", "0.1 0.2 0.3", limits=LIMITS[0]),
        _joint(
            "elbow", "revolute", "upper_arm", "forearm", f"{A1!r} 0 0.1", elbow_axis, LIMITS[1], rpy=f"0 0 {bend!r}"
        ),
    ]
    if order == "RRRP":
        parts += [
            f'<link name="wrist">{_inertial(MW, (0.0, 0.0, -0.02), IW)}</link>',
            f'<link name="quill">{_inertial(MQ, (DQ, 0.0, -0.1), IQ)}</link>',
            _joint("wrist_roll", "revolute", "forearm", "wrist", wrist_xyz, limits=LIMITS[2]),
            _joint("quill_z", quill_kind, "wrist", "quill", "0 0 -0.05", "0 0 -1", (-0.15, 0.0)),
        ]
    else:  # RRPR: the quill carriage slides, the wrist turns below it
        parts += [
            f'<link name="quill">{_inertial(MQ, (0.0, 0.0, -0.1), IQ)}</link>',
            f'<link name="wrist">{_inertial(MW, (DQ, 0.0, -0.02), IW)}</link>',
            _joint("quill_z", "prismatic", "forearm", "quill", wrist_xyz, "0 0 -1", (-0.15, 0.0)),
            _joint("wrist_roll", "revolute", "quill", "wrist", "0 0 -0.2", limits=LIMITS[2]),
        ]
    # A flange on a fixed joint: massless, merged into the last body.
    last = "quill" if order == "RRRP" else "wrist"
    parts += ['<link name="tool0"/>', _joint("flange", "fixed", last, "tool0", "0 0 -0.1")]
    path.write_text('<?xml version="1.0"?>\n<robot name="test_scara">\n' + "\n".join(parts) + "\n</robot>\n")
    return path


def _close(a: Any, b: Any) -> None:
    np.testing.assert_allclose(np.asarray(a, dtype=float), np.asarray(b, dtype=float), rtol=0.0, atol=1e-12)


def test_the_urdfs_numbers_are_read(tmp_path: Path) -> None:
    robot = robot_from_urdf(scara_urdf(tmp_path / "arm.urdf"), SERVO)
    assert isinstance(robot, Scara) and robot.name == "test_scara"
    _close(robot.link_lengths, (A1, A2))
    _close(robot.masses, (M1, M2, MW + MQ))
    _close(robot.com_distances, (R1, R2))
    # I4 about the wrist axis: the quill's COM 1 mm off it (parallel-axis theorem).
    _close(robot.inertias, (I1, I2, IW + IQ + MQ * DQ**2))
    _close(robot.joint_limits, LIMITS)
    assert robot.quill_mass == pytest.approx(MQ, abs=1e-12)
    _close(robot.servo_stiffness, SERVO["servo_stiffness"])
    direct = Scara(
        link_lengths=(A1, A2),
        masses=(M1, M2, MW + MQ),
        com_distances=(R1, R2),
        inertias=(I1, I2, IW + IQ + MQ * DQ**2),
        joint_limits=LIMITS,
        quill_mass=MQ,
        **SERVO,
    )
    for q in POSES:
        _close(robot.mass_matrix(q), direct.mass_matrix(q))
    assert Scara.from_urdf(tmp_path / "arm.urdf", SERVO, name="mine").name == "mine"


def test_prismatic_before_the_wrist(tmp_path: Path) -> None:
    """R R P R: the quill body turns with link 2 (its spin inertia joins I2), both bodies ride the
    quill, and only the wrist link turns with theta4."""
    robot = robot_from_urdf(scara_urdf(tmp_path / "arm.urdf", order="RRPR"), SERVO)
    _close(robot.masses, (M1, M2, MW + MQ))
    _close(robot.inertias, (I1, I2 + IQ, IW + MW * DQ**2))
    assert robot.quill_mass == pytest.approx(MW + MQ, abs=1e-12)
    _close(robot.joint_limits, LIMITS)


def test_an_arm_bent_at_the_urdfs_zero_and_a_downward_axis(tmp_path: Path) -> None:
    """theta2 = 0 is the straight elbow: an elbow bent by 0.3 rad at the URDF's zero shifts its
    limits; an elbow axis pointing down negates them."""
    robot = robot_from_urdf(scara_urdf(tmp_path / "bent.urdf", bend=0.3), SERVO)
    _close(robot.link_lengths, (A1, A2))
    _close(robot.joint_limits[1], (LIMITS[1][0] + 0.3, LIMITS[1][1] + 0.3))
    flipped = robot_from_urdf(scara_urdf(tmp_path / "down.urdf", elbow_axis="0 0 -1"), SERVO)
    _close(flipped.joint_limits[1], (-LIMITS[1][1], -LIMITS[1][0]))


def adept_urdf(path: Path, robot: Scara) -> Path:
    """The Adept One (its default values) as a URDF: the wrist link massless, the quill link
    carrying m4 and I4."""
    (a1, a2), (m1, m2, m4), (r1, r2), (i1, i2, i4) = (
        robot.link_lengths,
        robot.masses,
        robot.com_distances,
        robot.inertias,
    )
    lim = robot.joint_limits
    parts = [
        '<link name="base_link"/>',
        f'<link name="link1">{_inertial(m1, (r1, 0.0, 0.0), i1)}</link>',
        f'<link name="link2">{_inertial(m2, (r2, 0.0, 0.0), i2)}</link>',
        '<link name="link3"/>',
        f'<link name="link4">{_inertial(m4, (0.0, 0.0, -0.1), i4)}</link>',
        _joint("joint1", "revolute", "base_link", "link1", "0 0 0.877", limits=lim[0]),
        _joint("joint2", "revolute", "link1", "link2", f"{a1!r} 0 0", limits=lim[1]),
        _joint("joint3", "revolute", "link2", "link3", f"{a2!r} 0 0", limits=lim[2]),
        _joint("joint4", "prismatic", "link3", "link4", "0 0 0", "0 0 -1", (0.0, 0.195)),
    ]
    path.write_text('<?xml version="1.0"?>\n<robot name="adept_one">\n' + "\n".join(parts) + "\n</robot>\n")
    return path


def test_the_adept_one_round_trips(tmp_path: Path) -> None:
    adept = Scara.adept_one()
    assert adept.quill_mass == adept.masses[2]  # the URDF above relies on it
    gains = {k: v for k, v in adept.to_dict().items() if k in pg.urdf.SERVO_FIELDS}
    servo = tmp_path / "gains.toml"
    servo.write_text("".join(f"{k} = {list(v) if isinstance(v, tuple) else v!r}\n" for k, v in gains.items()))
    robot = robot_from_urdf(adept_urdf(tmp_path / "adept.urdf", adept), servo, name=adept.name)
    got, want = robot.to_dict(), adept.to_dict()
    assert set(got) == set(want)
    for key, value in want.items():
        if isinstance(value, str):
            assert got[key] == value
        else:
            _close(got[key], value)
    for q in POSES:
        _close(robot.mass_matrix(q), adept.mass_matrix(q))


@pytest.mark.parametrize(
    ("kwargs", "words"),
    [
        ({"elbow_axis": "0 0.2 1"}, ["'elbow' axis", "not vertical", "(0, 0.196116, 0.980581)"]),
        ({"quill_kind": "fixed"}, ["3 revolute and 0 prismatic", "'wrist_roll'"]),
        ({"quill_kind": "revolute"}, ["4 revolute and 0 prismatic", "'quill_z' (revolute)"]),
        ({"link2_com_y": 0.02}, ["link 'forearm' centre of mass", "20 mm off the link line", "'elbow'"]),
        ({"link1_inertial": False}, ["link 'upper_arm'", "joint 'shoulder'", "<inertial>"]),
    ],
    ids=["tilted_axis", "no_prismatic", "fourth_revolute", "com_off_line", "no_inertial"],
)
def test_not_a_scara_or_not_planar_is_a_named_error(tmp_path: Path, kwargs: dict[str, Any], words: list[str]) -> None:
    path = scara_urdf(tmp_path / "bad_arm.urdf", **kwargs)
    with pytest.raises(ConfigError) as e:
        robot_from_urdf(path, SERVO)
    message = str(e.value)
    assert e.value.source == str(path) and message.startswith(str(path))
    for word in words:
        assert word in message, (word, message)


def test_missing_mass_in_an_inertial_and_bad_servo_files(tmp_path: Path) -> None:
    path = scara_urdf(tmp_path / "arm.urdf")
    text = path.read_text().replace('<mass value="6.0"/>', "")
    (tmp_path / "nomass.urdf").write_text(text)
    with pytest.raises(ConfigError, match=r"nomass\.urdf: link 'forearm' inertial = 'no <mass>'"):
        robot_from_urdf(tmp_path / "nomass.urdf", SERVO)
    servo = tmp_path / "gains.toml"
    servo.write_text("servo_stiffness = [1.0, 2.0, 3.0]\nmasses = [1.0, 2.0, 3.0]\n")
    with pytest.raises(ConfigError, match=r"gains\.toml: masses .*the URDF gives it"):
        robot_from_urdf(path, servo)
    servo.write_text("servo_stiffness = [1.0, 2.0, 3.0]\n")
    with pytest.raises(ConfigError, match=r"gains\.toml: servo_damping = None"):
        robot_from_urdf(path, servo)
    with pytest.raises(pg.ParameterError, match=r"servo_stiffness\[0\]"):
        robot_from_urdf(path, {**SERVO, "servo_stiffness": [-1.0, 1.0, 1.0]})


def test_without_yourdfpy_the_error_says_what_to_install(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setitem(sys.modules, "yourdfpy", None)  # import yourdfpy raises ImportError
    with pytest.raises(ConfigError, match=r'pip install "peginsert\[urdf\]"'):
        robot_from_urdf(scara_urdf(tmp_path / "arm.urdf"), SERVO)


def test_a_scenario_names_a_urdf_and_a_servo_file(tmp_path: Path) -> None:
    cell = tmp_path / "cell"
    cell.mkdir()
    adept_urdf(cell / "arm.urdf", Scara.adept_one())
    (cell / "gains.toml").write_text("servo_stiffness = [2.0e4, 8.0e3, 300.0]\nservo_damping = [100.0, 35.0, 1.0]\n")
    default = (Path(pg.__file__).parent / "data" / "default_scenario.toml").read_text()
    assert 'robot = "adept_one"' in default
    text = default.replace(
        'robot = "adept_one"', 'robot = { urdf = "arm.urdf", servo = "gains.toml", name = "cell arm" }'
    )
    (cell / "scenario.toml").write_text(text)
    scenario = Scenario.from_toml(cell / "scenario.toml")  # relative to the scenario file, not the cwd
    assert scenario.robot.name == "cell arm"
    _close(scenario.robot.link_lengths, Scara.adept_one().link_lengths)
    # The URDF is the Adept One's with its own gains: the same robot, so the default's plan.
    plan, adept = plan_insertion(scenario, baseline=False), plan_insertion(Scenario.default(), baseline=False)
    assert plan.recommended is not None and adept.recommended is not None and plan.recommended.safe
    assert plan.recommended_form == adept.recommended_form
    assert plan.recommended.cycle_time_s == pytest.approx(adept.recommended.cycle_time_s, rel=1e-6)
    assert plan.recommended.peak_force_n == pytest.approx(adept.recommended.peak_force_n, rel=1e-3)
    inline = text.replace(
        'servo = "gains.toml"',
        "servo = { servo_stiffness = [2.0e4, 8.0e3, 300.0], servo_damping = [100.0, 35.0, 1.0] }",
    )
    (cell / "inline.toml").write_text(inline)
    _close(Scenario.from_toml(cell / "inline.toml").robot.servo_damping, (100.0, 35.0, 1.0))
    (cell / "missing.toml").write_text(text.replace('"arm.urdf"', '"nowhere.urdf"'))
    with pytest.raises(ConfigError, match=r"missing\.toml: robot\.urdf = 'nowhere\.urdf'"):
        Scenario.from_toml(cell / "missing.toml")


def six_axis_urdf(path: Path) -> Path:
    """A 6-axis arm (a UR5's layout: pan about z, lift, elbow and wrist 1 about y, wrist 2 about
    z, wrist 3 about y), every link with an inertial: a well-formed URDF that is not a SCARA."""
    links = [
        "base_link",
        "shoulder_link",
        "upper_arm_link",
        "forearm_link",
        "wrist_1_link",
        "wrist_2_link",
        "wrist_3_link",
    ]
    joints = [
        ("shoulder_pan", "0 0 0.089", "0 0 1"),
        ("shoulder_lift", "0 0.136 0", "0 1 0"),
        ("elbow", "0 -0.12 0.425", "0 1 0"),
        ("wrist_1", "0 0 0.392", "0 1 0"),
        ("wrist_2", "0 0.093 0", "0 0 1"),
        ("wrist_3", "0 0 0.095", "0 1 0"),
    ]
    parts = [f'<link name="{name}">{_inertial(2.0, (0.0, 0.0, 0.05), 0.01)}</link>' for name in links]
    for (name, xyz, axis), parent, child in zip(joints, links[:-1], links[1:]):
        parts.append(_joint(name, "revolute", parent, child, xyz, axis, (-3.0, 3.0)))
    path.write_text('<?xml version="1.0"?>\n<robot name="six_axis">\n' + "\n".join(parts) + "\n</robot>\n")
    return path


def test_a_six_axis_arm_is_refused_with_the_reason(tmp_path: Path) -> None:
    path = six_axis_urdf(tmp_path / "ur_like.urdf")
    with pytest.raises(ConfigError) as e:
        robot_from_urdf(path, SERVO)
    message = str(e.value)
    assert e.value.source == str(path) and e.value.field == "joints"
    assert "6 revolute and 0 prismatic" in message and "'shoulder_lift' (revolute)" in message
    assert "a SCARA chain from the base: 3 revolute joints and 1 prismatic" in message
    with pytest.raises(ConfigError, match="6 revolute and 0 prismatic"):
        Scara.from_urdf(path, servo=SERVO)


def test_the_prismatic_joints_velocity_limit_is_the_quills_full_speed(tmp_path: Path) -> None:
    path = scara_urdf(tmp_path / "arm.urdf")  # every <limit> says velocity="1"
    default = Scara(
        link_lengths=(A1, A2), masses=(M1, M2, MW), com_distances=(R1, R2), inertias=(I1, I2, IW), **SERVO
    ).quill_full_speed
    assert default != 1.0
    assert robot_from_urdf(path, SERVO).quill_full_speed == 1.0
    # The servo file's value wins over the URDF's.
    assert robot_from_urdf(path, {**SERVO, "quill_full_speed": 0.3}).quill_full_speed == 0.3
    # Without a velocity limit on the prismatic joint, the model's default stays.
    text = path.read_text().replace('upper="0.0" effort="100" velocity="1"', 'upper="0.0" effort="100" velocity="0"')
    assert text != path.read_text()
    (tmp_path / "slow.urdf").write_text(text)
    assert robot_from_urdf(tmp_path / "slow.urdf", SERVO).quill_full_speed == default
    # A negative one is not a limit at all: refused, naming the joint (before, the default stayed).
    (tmp_path / "negative.urdf").write_text(text.replace('velocity="0"', 'velocity="-1"'))
    with pytest.raises(ConfigError, match=r"limit velocity = -1\.0"):
        robot_from_urdf(tmp_path / "negative.urdf", SERVO)


def test_a_servo_file_that_is_a_device_is_refused_not_read(tmp_path: Path) -> None:
    """Issue 24: ``servo=`` naming a device (or a FIFO) was read forever; it is refused, named."""
    with pytest.raises(ConfigError, match=r"/dev/zero.*this is a device"):
        robot_from_urdf(scara_urdf(tmp_path / "arm.urdf"), "/dev/zero")


def _broken(good: str) -> dict[str, tuple[str, str]]:
    """Broken copies of a good URDF, each with the words its error must contain (the line and
    what is wrong): yourdfpy's recovering parser read several of them as a partial robot."""
    return {
        "empty": ("", "line 1, column 1 = 'Document is empty'"),
        "truncated": (good[: len(good) // 2], "expected well-formed XML"),
        "unclosed": (good.replace("</robot>", ""), "line 15, column 1 = 'Premature end of data"),
        "not_robot": (good.replace("<robot ", "<robut ").replace("</robot>", "</robut>"), "line 2 = '<robut>'"),
        "garbage_after": (good + "<junk/>", "Extra content at the end"),
        "bare_ampersand": (good.replace('<link name="tool0"/>', '<link name="tool0">a & b</link>'), "line 12"),
        "entity": (
            good.replace('<?xml version="1.0"?>', '<?xml version="1.0"?>\n<!DOCTYPE robot [<!ENTITY a "0.1">]>'),
            "without a DOCTYPE",
        ),
        "no_joint_type": (good.replace(' type="revolute"', "", 1), "line 6 = '<joint> without type'"),
        "no_joint_name": (good.replace('<joint name="shoulder"', "<joint", 1), "line 6 = '<joint> without name'"),
        "no_parent": (good.replace('<parent link="base"/>', "", 1), "joint 'shoulder' without <parent>"),
        "bad_number": (good.replace('xyz="0.1 0.2 0.3"', 'xyz="0.1 abc 0.3"'), "xyz as 3 finite numbers"),
        "two_numbers": (good.replace('xyz="0.1 0.2 0.3"', 'xyz="0.1 0.2"'), "line 6 = '<origin xyz=\"0.1 0.2\">'"),
        "bad_mass": (good.replace('<mass value="6.0"/>', '<mass value="six"/>'), "value as a finite number"),
    }


@pytest.mark.parametrize("case", list(_broken("")))
def test_a_broken_urdf_is_refused_naming_its_line(tmp_path: Path, case: str) -> None:
    """The URDF is parsed strictly (no recovery, no DTD): a broken file is one named error with
    its line, never a robot read from part of it or a traceback from deep in yourdfpy."""
    good = scara_urdf(tmp_path / "good.urdf").read_text()
    text, words = _broken(good)[case]
    path = tmp_path / f"{case}.urdf"
    path.write_text(text)
    with pytest.raises(ConfigError) as e:
        robot_from_urdf(path, SERVO)
    message = str(e.value)
    assert message.startswith(str(path)) and words in message, message
    assert "Error:" not in message  # no Python exception's repr


def test_a_urdf_that_is_not_a_regular_file_is_refused(tmp_path: Path) -> None:
    """A FIFO named as the URDF is refused at once, not opened (it would hang)."""
    fifo = tmp_path / "arm.urdf"
    os.mkfifo(fifo)
    with pytest.raises(pg.ParameterError, match="a FIFO"):
        robot_from_urdf(fifo, SERVO)
