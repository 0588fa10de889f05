"""The copies that must remain between the Python package and the Rust core agree.

- the scenario column table: Python's (``peginsert.scenario_columns``, the study's quantities)
  is the core's, and both refuse the same values with the same field and the same words;
- every study quantity just inside its range limits is accepted by the core, just outside
  refused by both;
- the Python command profile is the core's ``depth_cmd`` over a spliced plan;
- the embedded Adept One TOML is what the core's robot holds.
"""

from __future__ import annotations

import math
import re
import sys
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

import peginsert as pg
from peginsert import _core
from peginsert.contact import ContactModel
from peginsert.insertion import SCENARIO_COLUMNS
from peginsert.scenario import Scenario
from peginsert.scenario_columns import COLUMNS, RULES, check_column, check_rules, column
from peginsert.study import StudyConfig, Tolerance, ToleranceSpec
from peginsert.study.quantities import QUANTITIES

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib


@pytest.fixture(scope="module")
def nominal() -> np.ndarray:
    """The default scenario's row, which the core accepts."""
    row = Scenario.default().row()
    _core.validate_scenarios(row[None, :])
    return row


def core_refusal(row: np.ndarray) -> pg.ParameterError | None:
    """What the core says about one row: None when it accepts it."""
    try:
        _core.validate_scenarios(np.ascontiguousarray(row[None, :], dtype=np.float64))
    except pg.ParameterError as e:
        return e
    return None


def core_field(name: str) -> str:
    return f"scenarios[0][{SCENARIO_COLUMNS.index(name)}] ({name})"


def with_value(row: np.ndarray, name: str, value: float) -> np.ndarray:
    out = row.copy()
    out[SCENARIO_COLUMNS.index(name)] = value
    if name == "peg_width":  # the chamfer rule is the other column's; keep it out of the way
        out[SCENARIO_COLUMNS.index("peg_chamfer_width")] = 0.0
    return out


# -- the table ----------------------------------------------------------------------------------


def test_python_keeps_no_copy_of_the_cores_table() -> None:
    """A structural guard: every Python view of the scenario table (``COLUMNS``, ``RULES``,
    ``SCENARIO_COLUMNS``, the study's ``QUANTITIES``) is the core's, field for field, so that a
    copy re-added on either side shows here. What the columns mean is checked against the
    scenario's own fields below."""
    assert tuple(c.name for c in COLUMNS) == SCENARIO_COLUMNS == tuple(_core.SCENARIO_COLUMNS)
    assert [c.unit for c in COLUMNS] == list(_core.SCENARIO_UNITS)
    assert [tuple(vars(c).values()) for c in COLUMNS] == [tuple(c) for c in _core.scenario_columns()]
    assert [tuple(vars(r).values()) for r in RULES] == [tuple(r) for r in _core.scenario_rules()]
    assert len(COLUMNS) == 15 and RULES, "a table and at least the chamfer rule"
    # The study's quantities are the columns, with the same ranges.
    assert list(QUANTITIES) == list(SCENARIO_COLUMNS)
    for c in COLUMNS:
        q = QUANTITIES[c.name]
        assert (q.unit, q.lower, q.upper, q.lower_inclusive, q.upper_inclusive, q.description) == (
            c.unit,
            c.lower,
            c.upper,
            c.lower_closed,
            c.upper_closed,
            c.doc,
        )
    assert column("dz").upper == _core.MAX_ABS_DZ


def test_each_column_of_a_row_is_the_scenario_field_it_names() -> None:
    """The core reads a row by its column order; a scenario writes its named fields into it. Every
    field given a distinct value lands in the column of its name."""
    import math

    from peginsert.contact import ContactModel
    from peginsert.geometry import Hole, Misalignment, Peg
    from peginsert.scenario import Scenario

    s = Scenario.default().replace(
        peg=Peg(0.0201, 0.0011, math.radians(44.0)),
        hole=Hole(0.0203, 0.0004, math.radians(41.0)),
        misalignment=Misalignment(-3.1e-4, 1.7e-4, 0.0021, 2.3e-5),
        friction=0.17,
        contact=ContactModel(stiffness=1.3e7, damping=1700.0),
    )
    named = {
        "dx": s.misalignment.dx,
        "dy": s.misalignment.dy,
        "dyaw": s.misalignment.dyaw,
        "dz": s.misalignment.dz,
        "peg_width": s.peg.width,
        "peg_chamfer_width": s.peg.chamfer_width,
        "peg_chamfer_angle": s.peg.chamfer_angle,
        "hole_width": s.hole.width,
        "hole_chamfer_width": s.hole.chamfer_width,
        "hole_chamfer_angle": s.hole.chamfer_angle,
        "friction": s.friction,
        "servo_stiffness_scale": 1.0,
        "servo_damping_scale": 1.0,
        "contact_stiffness": s.contact.stiffness,
        "contact_damping": s.contact.damping,
    }
    assert set(named) == set(SCENARIO_COLUMNS)
    row = s.row()
    for name, value in named.items():
        assert row[SCENARIO_COLUMNS.index(name)] == value, name


#: The peg chamfer's own upper limit (1 m) lies behind the rule (< peg_width/2 <= 0.5 m): no
#: row reaches it (``test_the_peg_chamfers_own_upper_limit_is_behind_the_rule``).
_BEHIND_THE_RULE = {("peg_chamfer_width", "upper")}


def _limits() -> list[tuple[str, float, bool, float]]:
    """(column, limit, closed, direction into the range) for every finite limit a row reaches."""
    out = []
    for c in COLUMNS:
        if math.isfinite(c.lower) and (c.name, "lower") not in _BEHIND_THE_RULE:
            out.append((c.name, c.lower, c.lower_closed, math.inf))
        if math.isfinite(c.upper) and (c.name, "upper") not in _BEHIND_THE_RULE:
            out.append((c.name, c.upper, c.upper_closed, -math.inf))
    return out


def test_the_peg_chamfers_own_upper_limit_is_behind_the_rule(nominal: np.ndarray) -> None:
    (rule,) = [r for r in RULES if r.column == "peg_chamfer_width"]
    widest = column(rule.of).upper
    assert rule.factor * widest < column("peg_chamfer_width").upper
    # On the widest peg, the chamfer just inside its own limit is refused, by the rule's words.
    row = with_value(
        with_value(nominal, rule.of, widest),
        "peg_chamfer_width",
        math.nextafter(column("peg_chamfer_width").upper, 0.0),
    )
    refused = core_refusal(row)
    assert refused is not None and refused.field == core_field("peg_chamfer_width")
    assert refused.allowed == rule.allowed(widest)


@pytest.mark.parametrize("name, limit, closed, inward", _limits(), ids=[f"{n}@{v:g}" for n, v, _, _ in _limits()])
def test_each_quantity_at_its_limits(nominal: np.ndarray, name: str, limit: float, closed: bool, inward: float) -> None:
    """Just inside: the core accepts the row and a study may fix the quantity there. On the
    limit: both accept exactly when the side is closed. Just outside: the core refuses it naming
    the column, and Python refuses it (the study's tolerance, the column check) with the core's
    words."""
    inside = math.nextafter(limit, inward)
    if limit == 0.0:
        inside = math.copysign(2.2250738585072014e-308, inward)  # a normal float: half of it is not 0
    assert core_refusal(with_value(nominal, name, inside)) is None
    Tolerance.fixed(name, inside)
    assert check_column(name, inside) == inside

    on = core_refusal(with_value(nominal, name, limit))
    assert (on is None) == closed == QUANTITIES[name].contains(limit) == column(name).contains(limit)

    outside = math.nextafter(limit, -inward)
    refused = core_refusal(with_value(nominal, name, outside))
    assert refused is not None and refused.field == core_field(name)
    with pytest.raises(pg.ParameterError) as py:
        check_column(name, outside, field=core_field(name))
    assert (py.value.field, py.value.value, py.value.allowed) == (refused.field, refused.value, refused.allowed)
    assert str(py.value) == str(refused)
    with pytest.raises(pg.ParameterError) as tol:
        Tolerance.fixed(name, outside)
    assert tol.value.field == f"tolerances.{name}.value"


_values = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.floats(-1.0, 1.0),
    st.sampled_from([0.0, -0.0, math.pi / 4, -math.pi / 4, math.pi / 2, 0.05, -0.05, 1.0]),
)


@settings(max_examples=300, deadline=None)
@given(j=st.integers(0, len(COLUMNS) - 1), value=_values)
def test_python_and_the_core_agree_on_any_value(j: int, value: float) -> None:
    """Any value of any column: Python accepts it exactly when the core does, and refuses it
    with the core's field, value and words."""
    name = COLUMNS[j].name
    row = with_value(Scenario.default().row(), name, value)
    assume(name != "peg_chamfer_width" or not value >= 0.005)  # the rule's, tested below
    refused = core_refusal(row)
    try:
        check_column(name, value, field=core_field(name))
    except pg.ParameterError as e:
        assert refused is not None, (name, value)
        assert (e.field, e.allowed) == (refused.field, refused.allowed)
        assert e.value == refused.value or (math.isnan(e.value) and math.isnan(refused.value))
    else:
        assert refused is None, (name, value, refused)


@settings(max_examples=300, deadline=None)
@given(width=st.floats(1e-6, 1.0), fraction=st.floats(0.0, 1.0))
def test_the_chamfer_rule_is_the_core_rule(width: float, fraction: float) -> None:
    chamfer = fraction * width
    row = Scenario.default().row()
    row[SCENARIO_COLUMNS.index("peg_width")] = width
    row[SCENARIO_COLUMNS.index("peg_chamfer_width")] = chamfer
    refused = core_refusal(row)
    try:
        check_rules(
            {"peg_width": width, "peg_chamfer_width": chamfer}, {"peg_chamfer_width": core_field("peg_chamfer_width")}
        )
    except pg.ParameterError as e:
        assert refused is not None
        assert (e.field, e.value, e.allowed) == (refused.field, refused.value, refused.allowed)
    else:
        assert refused is None, refused


def test_a_study_whose_rows_break_the_rule_is_refused_at_config_time() -> None:
    """A chamfer tolerance reaching half the (fixed) peg width: refused by StudyConfig, naming
    the tolerance's key, before any plan; the same spec within the rule is accepted."""
    s = Scenario.default()
    p = s.peg.width
    bad = ToleranceSpec([Tolerance.uniform("peg_chamfer_width", 0.0, 0.75 * p)])
    with pytest.raises(pg.ParameterError) as e:
        StudyConfig(s, bad)
    assert e.value.field == "tolerances.peg_chamfer_width.bounds[1]"
    assert f"peg_width/2 = {0.5 * p:g}" in e.value.allowed
    # The limit comes from the peg tolerance's smallest width when the peg varies too.
    both = ToleranceSpec(
        [Tolerance.uniform("peg_width", 0.8 * p, p), Tolerance.uniform("peg_chamfer_width", 0.0, 0.45 * p)]
    )
    with pytest.raises(pg.ParameterError) as e2:
        StudyConfig(s, both)
    assert e2.value.field == "tolerances.peg_chamfer_width.bounds[1]"
    # Only the peg varies, narrower than twice the scenario's chamfer: the peg's key is named.
    narrow = ToleranceSpec([Tolerance.uniform("peg_width", 1.5 * s.peg.chamfer_width, p)])
    with pytest.raises(pg.ParameterError) as e3:
        StudyConfig(s, narrow)
    assert e3.value.field == "tolerances.peg_width.bounds[0]"
    StudyConfig(s, ToleranceSpec([Tolerance.uniform("peg_chamfer_width", 0.0, 0.45 * p)]))


# -- the command profile ------------------------------------------------------------------------


@pytest.fixture(scope="module")
def plan(planned: Any) -> Any:
    return planned(Scenario.default(), baseline=False)


def test_the_python_profile_is_the_core_depth_cmd(plan: Any) -> None:
    """Over the spliced varying-speed plan (approach, touch, the sampled crossing, the bore,
    the settle) and its constant-speed segments, the command the core followed, sample by
    sample, is the profile the planner built."""
    for motion in (plan.varying, plan.segments):
        assert motion is not None
        v = motion.verification
        profile = motion.profile.window(motion.window_start) if motion.window_start > 0 else motion.profile
        z, _ = profile.sample(v.t)
        assert v.depth_cmd.shape == v.t.shape and v.t.size > 100
        assert len(profile.knots) >= 4 and np.ptp(z) > 0.005, "a real multi-segment command"
        np.testing.assert_allclose(v.depth_cmd, z, rtol=0.0, atol=1e-12)


# -- the Adept One --------------------------------------------------------------------------------


def test_the_adept_one_toml_is_what_the_core_holds(tmp_path: Any) -> None:
    text = resources.files("peginsert").joinpath("data/adept_one.toml").read_text(encoding="utf-8")
    data = tomllib.loads(text)
    table = data.get("robot", data)
    for robot in (pg.Scara.adept_one(), pg.Scara.from_toml(Path(pg.__file__).parent / "data" / "adept_one.toml")):
        held = robot.to_dict()
        for key, value in table.items():
            got = getattr(robot, key)
            if isinstance(value, str):
                assert got == value, key
            else:
                assert np.array_equal(np.asarray(got, dtype=float), np.asarray(value, dtype=float)), key
        assert set(table) <= set(held)
    # The Rust tests and bench read the same file with a flat reader (tests/common/adept_one.rs):
    # every key it reads is a number or a list of numbers that it parses to the same values.
    flat: dict[str, list[float]] = {}
    entry = ""
    for line in text.splitlines():
        entry += line.split("#")[0] + " "
        if entry.count("[") > entry.count("]"):
            continue
        if "=" in entry and '"' not in entry.split("=", 1)[1]:
            key, value = entry.split("=", 1)
            flat[key.strip()] = [float(t) for t in re.split(r"[\s,\[\]]+", value) if t]
        entry = ""
    assert flat, "the reader found the numbers"
    for key, numbers in flat.items():
        assert numbers == list(np.ravel(np.asarray(table[key], dtype=float))), key


# -- the per-case output table --------------------------------------------------------------------


def test_the_outputs_have_the_shapes_and_dtypes_of_the_core_table() -> None:
    """The batch's arrays, and the one-case view of it, are shaped as the core's output table
    says (not by their names), with its dtypes; the result classes hold exactly those fields."""
    import dataclasses

    from peginsert.insertion import OUTPUT_FIELDS, Insertion, InsertionBatch, simulate_insertion_batch
    from peginsert.profile import CommandProfile

    s = Scenario.default()
    names = tuple(name for name, _, _ in OUTPUT_FIELDS)
    assert OUTPUT_FIELDS == tuple(_core.OUTPUT_FIELDS) and len(set(names)) == len(names) == 14
    for cls in (InsertionBatch, Insertion):
        assert tuple(f.name for f in dataclasses.fields(cls)) == ("t", *names, "phase_names")
    cmd = CommandProfile.move(-0.001, 0.002, 0.02, 1.0).then(CommandProfile.hold(0.002, name="hold"))
    rows = np.tile(s.row(), (3, 1))
    for every in (2, None):
        batch = simulate_insertion_batch(s.robot, s.q0, rows, [cmd], duration=0.02, sample_every=every)
        n, ns, p = 3, batch.t.size, len(cmd.phase_names)
        assert (ns > 0) == (every is not None)
        per_case = {"sample_vector": (ns, 3), "sample": (ns,), "phase_kinds": (p, len(_core.PEAK_KINDS)), "scalar": ()}
        for name, shape, dtype in OUTPUT_FIELDS:
            a = getattr(batch, name)
            assert a.shape == (n, *per_case[shape]) and a.dtype == np.dtype(dtype), name
            one = getattr(batch[1], name)
            if shape == "scalar":
                assert np.ndim(one) == 0 and (one == a[1] or (math.isnan(one) and math.isnan(a[1]))), name
            else:
                assert np.shape(one) == per_case[shape] and np.array_equal(one, a[1], equal_nan=True), name


def test_an_absurd_output_request_is_a_memory_error_before_anything_is_allocated() -> None:
    """10^4 cases sampled every step for 10^9 steps need about 10^15 bytes: a MemoryError
    naming the request, at once, rather than an abort of the interpreter."""
    import time

    from peginsert.insertion import simulate_insertion_batch
    from peginsert.profile import CommandProfile

    s = Scenario.default()
    rows = np.tile(s.row(), (10_000, 1))
    cmd = CommandProfile.move(-0.001, 0.002, 0.02, 1.0)
    start = time.perf_counter()
    with pytest.raises(MemoryError, match="simulate_insertion"):
        simulate_insertion_batch(s.robot, s.q0, rows, [cmd], duration=1e5, dt=1e-4, sample_every=1)
    q0s = np.tile(s.q0, (10_000, 1))
    with pytest.raises(MemoryError, match="bytes"):
        pg.simulate_response_batch(s.robot, q0s, np.zeros((10_000, 3)), duration=1e5, dt=1e-4, sample_every=1)
    assert time.perf_counter() - start < 10.0, "refused before any work"


# -- one source of range words ------------------------------------------------------------------


def _refusal(make: Any) -> pg.PeginsertError:
    with pytest.raises(pg.PeginsertError) as e:
        make()
    return e.value


#: Every way Python refuses a column quantity's value: a scenario key, the contact, a study
#: tolerance's bounds, fixed value, normal mean and sigma, and both sides of the chamfer rule.
_COLUMN_REFUSALS: dict[str, Any] = {
    "scenario friction": lambda: Scenario.default().replace(friction=-1.0),
    "scenario misalignment": lambda: Scenario.default().replace(
        misalignment=pg.Misalignment(dx=0.06, dy=0.0, dyaw=0.0)
    ),
    "contact stiffness": lambda: ContactModel(stiffness=-1.0),
    "uniform bounds": lambda: Tolerance.uniform("dx", -0.06, 0.01),
    "fixed value": lambda: Tolerance.fixed("dyaw", 1.0),
    "normal mean": lambda: Tolerance.normal("dz", 0.5, 1e-4),
    "normal sigma": lambda: Tolerance.normal("dx", 0.0, 0.04),
    "rule, the limited column": lambda: StudyConfig.from_mapping(
        {"tolerances": {"peg_chamfer_width": {"distribution": "uniform", "bounds": [0.0, 0.015]}}}
    ),
    "rule, the limiting column": lambda: StudyConfig.from_mapping(
        {"tolerances": {"peg_width": {"distribution": "uniform", "bounds": [0.001, 0.02]}}}
    ),
}


@pytest.mark.parametrize("case", list(_COLUMN_REFUSALS))
def test_every_range_message_of_a_quantity_is_the_cores_words(monkeypatch: pytest.MonkeyPatch, case: str) -> None:
    """Python writes no range of a column quantity itself: with the core's two word functions
    replaced by markers, every refusal carries a marker (it used to render its own, already
    different: "finite and >= -0.05 and <= 0.05 (m)" beside the core's "in [-0.05, 0.05] (m)")."""
    real = _refusal(_COLUMN_REFUSALS[case])
    words = {c.name: _core.column_allowed(c.name, float(real.value)) for c in COLUMNS if _is_number(real.value)}
    rule = [_core.rule_allowed(r.column, 0.0, side).split(" = ")[0] for r in RULES for side in ("column", "of")]
    monkeypatch.setattr(_core, "column_allowed", lambda name, value=None: f"<core words for {name}>")
    monkeypatch.setattr(_core, "rule_allowed", lambda column, value, side="column": f"<core rule words, {side}>")
    marked = _refusal(_COLUMN_REFUSALS[case])
    assert type(marked) is type(real) and marked.field == real.field
    assert "<core words for" in marked.allowed or "<core rule words" in marked.allowed, marked.allowed
    # The real message holds the core's own words for that column (or rule) where the marker was.
    named = [n for n in words if f"<core words for {n}>" in marked.allowed]
    if named:
        assert words[named[0]] in real.allowed
    else:
        assert any(r in real.allowed for r in rule)


def _is_number(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def test_the_sensor_is_checked_by_the_core_alone(monkeypatch: pytest.MonkeyPatch) -> None:
    """The sensor's rules live in the core (they were written three times in two wordings):
    Python's refusals are the core's, and with the core's check switched off Python accepts
    what the core would refuse."""
    from peginsert.sensor import WristSensor

    bad = [{"sample_period": 0.5}, {"noise_n": -1.0}, {"threshold_n": 0.0}, {"latency": 0.2}, {"noise_n": 2.0}]
    for kw in bad:
        e = _refusal(lambda kw=kw: WristSensor(**kw))
        spec = list(WristSensor().as_core())
        for k, v in kw.items():
            spec[("sample_period", "noise_n", "threshold_n", "measure", "latency").index(k)] = v
        core = _refusal(lambda spec=spec: _core.check_sensor(tuple(spec)))
        assert (e.field, e.value, e.allowed) == (core.field, core.value, core.allowed)
    e = _refusal(lambda: WristSensor().check_step(3e-4))
    assert e.field == "sensor.sample_period" and "whole number of steps" in e.allowed
    monkeypatch.setattr(_core, "check_sensor", lambda spec, dt=None: None)
    for kw in bad:
        WristSensor(**kw)  # accepted: Python has no rule of its own
