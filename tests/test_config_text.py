"""``peginsert plan --write-config``'s text (:mod:`peginsert.config_text`): it reads back to the
same scenario, every key line carries its unit, and short arrays are on one line, as in the
embedded files."""

from __future__ import annotations

import math
import re
from typing import Any

import pytest
from _strategies import robots
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from peginsert._toml import tomllib
from peginsert.config_text import SCENARIO_KEYS, Key, toml_text
from peginsert.contact import ContactModel
from peginsert.errors import PeginsertError
from peginsert.geometry import Hole, Misalignment, Peg
from peginsert.integrator import ErrorControl
from peginsert.scenario import FORCE_LIMIT_KINDS, Scenario
from peginsert.sensor import WristSensor

DEFAULT = Scenario.default()
KEY_LINE = re.compile(r"^(?P<key>[a-z_0-9]+) = (?P<value>.*?)(?:\s+# (?P<comment>.*))?$")


def key_lines(text: str) -> list[tuple[str, str, str, str | None]]:
    """``(table, key, value text, comment)`` of each ``key = value`` line."""
    table, out = "", []
    for line in text.splitlines():
        if line.startswith("["):
            table = line.strip("[]")
        elif (m := KEY_LINE.match(line)) is not None:
            out.append((table, m["key"], m["value"], m["comment"]))
    return out


def check_layout(text: str) -> None:
    """Every key carries its table's comment, starting with its unit; short arrays on one line."""
    data = tomllib.loads(text)
    lines = key_lines(text)
    assert {(t, k) for t, k, _, _ in lines} == {(t, k) for t, keys in data.items() for k in keys}
    for table, key, value, comment in lines:
        doc = SCENARIO_KEYS[table][key]
        assert comment is not None, (table, key)
        unit = {"1": "dimensionless"}.get(doc.unit, doc.unit)
        assert comment.startswith(unit), (table, key, comment)
        v = data[table][key]
        if isinstance(v, list) and len(v) <= 4 and not any(isinstance(x, list) for x in v):
            assert value.startswith("[") and value.endswith("]"), (table, key, value)


def test_write_config_shows_every_key_and_each_optional_one_reads_back_uncommented(tmp_path: Any) -> None:
    """``peginsert plan --write-config`` writes every key SCENARIO_KEYS documents: the ones the
    default sets, and the optional ones (a moment limit, the guard speed, the adaptive
    integrator's tolerances, a [sensor] table) commented out with the values they would take.
    As written it reads back to the default; uncommented, to the default with those values."""
    from cli_call import run_cli

    from peginsert.cli.plan import optional_keys

    path = tmp_path / "scenario.toml"
    assert run_cli("plan", "--write-config", path)[0] == 0
    text = path.read_text(encoding="utf-8")
    assert Scenario.from_toml(path) == DEFAULT
    uncommented = re.sub(r"^# (\[[a-z]+\]$|[a-z_0-9]+ = )", r"\1", text, flags=re.M)
    uncommented = uncommented.replace('integrator = "rk4"', 'integrator = "rk4-adaptive"')
    check_layout(uncommented)
    written = {(t, k) for t, k, _, _ in key_lines(uncommented)}
    assert written == {(t, k) for t, keys in SCENARIO_KEYS.items() for k in keys}
    every = tmp_path / "every.toml"
    every.write_text(uncommented, encoding="utf-8")
    extra = optional_keys(DEFAULT)
    assert Scenario.from_toml(every) == DEFAULT.replace(
        moment_limit=extra["limits"][1]["moment"],
        guard_speed=extra["motion"][1]["guard_speed"],
        error_control=ErrorControl(),
        sensor=WristSensor(),
    )
    # The commented guard speed is the one the planner takes for the default sensor.
    assert extra["motion"][1]["guard_speed"] == pytest.approx(0.0017876, rel=1e-4)


def test_the_default_reads_back_equal_and_documents_every_key(tmp_path: Any) -> None:
    path = tmp_path / "scenario.toml"
    text = DEFAULT.to_toml(path)
    assert path.read_text(encoding="utf-8") == text
    assert Scenario.from_toml(path) == DEFAULT
    check_layout(text)
    assert "link_lengths = [0.425, 0.375]" in text
    assert "insertion_pose = [0.0, 1.5707963267948966, -1.5707963267948966]" in text
    # A nested array: one pair a line, each pair on one line.
    assert "joint_limits = [" in text and "\n    [-2.6179938779914944, 2.6179938779914944],\n" in text
    # The value in mm or deg beside the SI one.
    assert re.search(r"^width = 0\.02 +# m \(20 mm\): ", text, re.M)
    assert re.search(r"^chamfer_angle = 0\.7853981633974483 +# rad \(45 deg\): ", text, re.M)


def test_every_optional_table_and_key_is_documented() -> None:
    full = DEFAULT.replace(
        sensor=WristSensor(), moment_limit=2.0, guard_speed=0.01, error_control=ErrorControl(), dt=1e-4
    )
    text = full.to_toml()
    check_layout(text)
    data = tomllib.loads(text)
    assert Scenario.from_mapping(data) == full
    assert {"sensor", "simulation"} <= set(data) and "rtol" in data["simulation"]


def test_an_undocumented_key_is_refused() -> None:
    with pytest.raises(KeyError):
        toml_text({"peg": {"colour": 1.0}}, SCENARIO_KEYS)
    with pytest.raises(TypeError):
        toml_text({"t": {"x": object()}}, {"t": {"x": Key("m")}})


def test_values_read_back_exactly() -> None:
    values = [0.1, 1e-7, -0.0, 1.2345678901234567e-300, 1e300, 7, True, 'a "quoted" name\n', math.inf]
    keys = {"t": {f"k{i}": Key("m") for i in range(len(values))}}
    text = toml_text({"t": {f"k{i}": v for i, v in enumerate(values)}}, keys)
    back = tomllib.loads(text)["t"]
    for i, v in enumerate(values):
        assert back[f"k{i}"] == v and type(back[f"k{i}"]) is type(v)
    assert math.copysign(1.0, back["k2"]) == -1.0


MM = 1e-3


@st.composite
def scenarios(draw: Any) -> Scenario:
    """Valid scenarios: every field drawn within its range (cases the constructor refuses,
    e.g. an insertion depth short of the chamfer, are skipped)."""
    f = lambda lo, hi: draw(st.floats(lo, hi, allow_nan=False))  # noqa: E731
    peg_w = f(2 * MM, 50 * MM)
    peg = Peg(peg_w, f(0.0, 0.4 * peg_w), f(0.2, 1.3))
    hole = Hole(peg_w + f(1e-6, 1 * MM), f(0.0, 2 * MM), f(0.2, 1.3))
    mis = Misalignment(f(-1 * MM, 1 * MM), f(-1 * MM, 1 * MM), f(-0.5, 0.5), f(-1 * MM, 1 * MM))
    changes: dict[str, Any] = dict(
        robot=draw(robots(friction=True, integral=True)),
        peg=peg,
        hole=hole,
        misalignment=mis,
        force_limit=f(1.0, 1e3),
        friction=f(0.0, 1.0),
        contact=ContactModel(f(1e5, 1e9), f(0.0, 1e4), f(1e-4, 1e-2), f(0.0, 0.3)),
        force_limit_kind=draw(st.sampled_from(FORCE_LIMIT_KINDS)),
        moment_limit=draw(st.none() | st.floats(0.1, 100.0)),
        start_height=f(10 * MM, 50 * MM),
        standoff=f(0.1 * MM, 2 * MM),
        insertion_depth=f(5 * MM, 40 * MM),
        settle_time=f(0.0, 0.2),
        sensor=draw(st.none() | st.builds(WristSensor)),
    )
    try:
        return DEFAULT.replace(**changes)
    except PeginsertError:
        assume(False)
        raise AssertionError("unreachable") from None


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])
@given(scenarios())
def test_random_scenarios_read_back_equal(s: Scenario) -> None:
    text = s.to_toml()
    check_layout(text)
    back = Scenario.from_mapping(tomllib.loads(text))
    assert back == s
    assert back.robot.to_dict() == s.robot.to_dict()
    assert back.to_toml() == text
