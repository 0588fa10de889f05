"""Bad input: every class of it raises a subclass of ``peginsert.PeginsertError`` whose message
names the field, the value and the allowed range, and which carries them as ``.field``,
``.value`` and ``.allowed``."""

from __future__ import annotations

import math
import pickle
import sys
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import tomli_w

import peginsert as pg
from peginsert import _core

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

Q = [0.0, 1.5, -1.5]
Q0S = np.array([Q, Q, Q])
WRENCHES = np.zeros((3, 3))


def raises(cls: type[pg.PeginsertError], call: Callable[[], Any]) -> pg.ParameterError | pg.ConfigError:
    with pytest.raises(cls) as info:
        call()
    err = info.value
    assert isinstance(err, pg.PeginsertError)
    # Every leaf class carries field, value, allowed: a ParameterError or its sibling ConfigError.
    assert isinstance(err, (pg.ParameterError, pg.ConfigError))
    assert isinstance(err, ValueError)
    assert err.field and err.allowed
    assert err.field in str(err) and err.allowed in str(err)
    return err


def same_value(a: object, b: object) -> bool:
    if isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b):
        return True
    return a == b


# --- robot parameters --------------------------------------------------------------------------

BAD_PARAMETERS = [
    ("link_lengths", (0.0, 0.375), "link_lengths[0]", 0.0, "in [0.001, 10] (m)"),
    ("link_lengths", (0.425, -0.1), "link_lengths[1]", -0.1, "in [0.001, 10] (m)"),
    ("link_lengths", (math.inf, 0.375), "link_lengths[0]", math.inf, "in [0.001, 10] (m)"),
    ("masses", (0.0, 12.0, 2.0), "masses[0]", 0.0, "in [0.001, 10000] (kg)"),
    ("masses", (15.0, -1.0, 2.0), "masses[1]", -1.0, "in [0.001, 10000] (kg)"),
    ("masses", (15.0, 12.0, math.nan), "masses[2]", math.nan, "in [0.001, 10000] (kg)"),
    ("com_distances", (-0.01, 0.2), "com_distances[0]", -0.01, "in [0, 10] (m)"),
    ("inertias", (0.0, 0.2, 0.013), "inertias[0]", 0.0, "in [1e-6, 10000] (kg m^2)"),
    ("inertias", (0.35, 0.2, -1e-6), "inertias[2]", -1e-6, "in [1e-6, 10000] (kg m^2)"),
    ("servo_stiffness", (2e4, 0.0, 300.0), "servo_stiffness[1]", 0.0, "in [0.001, 1e9] (N m/rad)"),
    ("servo_stiffness", (-2e4, 8e3, 300.0), "servo_stiffness[0]", -2e4, "in [0.001, 1e9] (N m/rad)"),
    ("servo_damping", (100.0, 35.0, -1.0), "servo_damping[2]", -1.0, "in [0, 1e7] (N m s/rad)"),
    ("servo_damping", (math.inf, 35.0, 1.0), "servo_damping[0]", math.inf, "in [0, 1e7] (N m s/rad)"),
    ("servo_integral", (0.0, -5.0, 0.0), "servo_integral[1]", -5.0, "in [0, 1e11] (N m/(rad s))"),
    ("coulomb_friction", (0.0, 0.0, -0.1), "coulomb_friction[2]", -0.1, "in [0, 1e5] (N m)"),
    ("viscous_friction", (-1.0, 0.0, 0.0), "viscous_friction[0]", -1.0, "in [0, 1e7] (N m s/rad)"),
    ("friction_velocity", 0.0, "friction_velocity", 0.0, "in [1e-6, 10] (rad/s)"),
    ("joint_limits", ((math.nan, 1.0), (-1.0, 1.0), (-1.0, 1.0)), "joint_limits[0][0]", math.nan, "finite"),
    ("joint_limits", ((-1.0, 1.0), (0.5, 0.5), (-1.0, 1.0)), "joint_limits[1][1]", 0.5, "> joint_limits[1][0]"),
    ("joint_limits", ((-1.0, 1.0), (-1.0, 1.0), (2.0, -2.0)), "joint_limits[2][1]", -2.0, "> joint_limits[2][0]"),
    ("quill_mass", 0.0, "quill_mass", 0.0, "in [0.001, 1000] (kg)"),
    ("quill_stiffness", -1.0, "quill_stiffness", -1.0, "in [1, 1e10] (N/m)"),
    ("quill_damping", -1.0, "quill_damping", -1.0, "in [0, 1e8] (N s/m)"),
    ("quill_full_speed", 0.0, "quill_full_speed", 0.0, "in [1e-4, 10] (m/s)"),
    ("quill_acceleration", math.inf, "quill_acceleration", math.inf, "in [0.001, 10000] (m/s^2)"),
]


@pytest.mark.parametrize("key, value, field, bad, allowed", BAD_PARAMETERS, ids=[c[2] for c in BAD_PARAMETERS])
def test_out_of_range_robot_parameter(
    adept: pg.Scara, key: str, value: Any, field: str, bad: float, allowed: str
) -> None:
    for build in (lambda: adept.replace(**{key: value}), lambda: pg.Scara(**{**adept.to_dict(), key: value})):
        err = raises(pg.ParameterError, build)
        assert type(err) is pg.ParameterError
        assert err.field == field
        assert same_value(err.value, bad)
        assert allowed in err.allowed
        assert repr(bad) in str(err) or str(bad) in str(err)


BAD_SHAPES = [
    ("masses", (15.0, 12.0), pg.ShapeError, "masses", "3 numbers"),
    ("masses", "heavy", pg.ShapeError, "masses", "3 numbers"),
    ("masses", None, pg.ShapeError, "masses", "3 numbers"),
    ("masses", np.float64(3.0), pg.ShapeError, "masses", "3 numbers"),
    ("link_lengths", (0.4, 0.3, 0.2), pg.ShapeError, "link_lengths", "2 numbers"),
    ("inertias", ("a", "b", "c"), pg.ParameterError, "inertias[0]", "a real number"),
    ("servo_damping", (1.0, 2.0, 3j), pg.ParameterError, "servo_damping[2]", "a real number"),
    ("joint_limits", ((-1.0, 1.0), (-1.0, 1.0)), pg.ShapeError, "joint_limits", "3 (lower, upper) pairs"),
    ("joint_limits", ((-1.0, 1.0), (-1.0, 1.0), (-1.0,)), pg.ShapeError, "joint_limits[2]", "2 numbers"),
    ("friction_velocity", "fast", pg.ParameterError, "friction_velocity", "a real number"),
    ("friction_velocity", (0.01,), pg.ParameterError, "friction_velocity", "a real number"),
    ("quill_mass", True, pg.ParameterError, "quill_mass", "a real number"),
    ("name", 3, pg.ParameterError, "name", "a string"),
]


@pytest.mark.parametrize("key, value, cls, field, allowed", BAD_SHAPES, ids=[f"{c[0]}={c[1]!r}" for c in BAD_SHAPES])
def test_robot_parameter_of_the_wrong_shape_or_type(
    adept: pg.Scara, key: str, value: Any, cls: type[pg.ParameterError], field: str, allowed: str
) -> None:
    for build in (lambda: adept.replace(**{key: value}), lambda: pg.Scara(**{**adept.to_dict(), key: value})):
        err = raises(cls, build)
        assert type(err) is cls
        assert err.field == field and allowed in err.allowed
        if cls is pg.ParameterError and field == key:
            assert err.value is value


def test_robot_parameters_accept_any_sequence_of_numbers(adept: pg.Scara) -> None:
    d = adept.to_dict()
    as_lists = {k: (list(v) if isinstance(v, tuple) else v) for k, v in d.items()}
    as_lists["joint_limits"] = [list(p) for p in d["joint_limits"]]
    as_arrays = {k: (np.array(v) if isinstance(v, tuple) else v) for k, v in d.items()}
    assert pg.Scara(**as_lists) == adept
    assert pg.Scara(**as_arrays) == adept
    assert pg.Scara(**{**d, "quill_mass": 2, "masses": (15, 12, 2)}) == adept.replace(quill_mass=2.0)


def test_missing_required_robot_parameter(adept: pg.Scara) -> None:
    d = adept.to_dict()
    del d["inertias"]
    with pytest.raises(TypeError, match="inertias"):
        pg.Scara(**d)


def test_unknown_field_in_replace(adept: pg.Scara) -> None:
    err = raises(pg.ConfigError, lambda: adept.replace(masss=(1.0, 2.0, 3.0)))
    assert err.field == "masss" and "masses" in err.allowed


# --- poses and vectors -------------------------------------------------------------------------


@pytest.mark.parametrize(
    "q, field, bad",
    [
        ([0.0, 3.0, 0.0], "q0[1] (theta2)", 3.0),
        ([-2.7, 0.5, 0.0], "q0[0] (theta1)", -2.7),
        ([0.0, 0.5, 5.0], "q0[2] (theta4)", 5.0),
    ],
)
def test_pose_outside_the_joint_limits(adept: pg.Scara, q: list[float], field: str, bad: float) -> None:
    err = raises(pg.ParameterError, lambda: pg.simulate_response(adept, q, [1.0, 0.0, 0.0], duration=0.01))
    assert err.field == field and err.value == bad
    j = int(field[3])
    lo, hi = adept.joint_limits[j]
    assert err.allowed == f"in [{lo}, {hi}] (rad)"
    # The batch names the case too.
    q0s = np.array([Q, Q, q])
    err = raises(pg.ParameterError, lambda: pg.simulate_response_batch(adept, q0s, WRENCHES, duration=0.01))
    assert err.field == field.replace("q0[", "q0s[2][") and err.value == bad
    # And check_pose names the field it is given.
    err = raises(pg.ParameterError, lambda: adept.check_pose(q, "target"))
    assert err.field == field.replace("q0", "target")


def test_pose_exactly_on_a_joint_limit_is_accepted(adept: pg.Scara) -> None:
    lo, hi = adept.joint_limits[1]
    adept.check_pose([0.0, hi, 0.0])
    adept.check_pose([0.0, lo, 0.0])
    res = pg.simulate_response(adept, [0.0, hi, 0.0], [0.0, 0.0, 0.0], duration=0.001)
    assert res.ok


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_non_finite_pose_and_wrench(adept: pg.Scara, bad: float) -> None:
    err = raises(pg.ParameterError, lambda: pg.simulate_response(adept, [0.0, bad, 0.0], [1, 0, 0], duration=0.01))
    assert err.field.startswith("q0[1]") and same_value(err.value, bad)
    err = raises(pg.ParameterError, lambda: pg.simulate_response(adept, Q, [0.0, 0.0, bad], duration=0.01))
    assert err.field == "wrench[2]" and same_value(err.value, bad) and "finite" in err.allowed
    q0s = Q0S.copy()
    q0s[1, 1] = bad
    err = raises(pg.ParameterError, lambda: pg.simulate_response_batch(adept, q0s, WRENCHES, duration=0.01))
    assert err.field == "q0s[1][1] (theta2)" and same_value(err.value, bad)
    w = WRENCHES.copy()
    w[2, 0] = bad
    err = raises(pg.ParameterError, lambda: pg.simulate_response_batch(adept, Q0S, w, duration=0.01))
    assert err.field == "wrenches[2][0]" and same_value(err.value, bad) and err.allowed == "finite (N)"
    w[2, 0], w[0, 2] = 0.0, bad
    err = raises(pg.ParameterError, lambda: pg.simulate_response_batch(adept, Q0S, w, duration=0.01))
    assert err.field == "wrenches[0][2]" and err.allowed == "finite (N m)"


METHODS_OF_Q = [
    "forward_kinematics",
    "jacobian_hand",
    "jacobian_base",
    "mass_matrix",
    "compliance_hand",
    "stiffness_hand",
    "natural_frequencies",
    "natural_modes",
    "fastest_rate",
    "check_pose",
]


@pytest.mark.parametrize("method", METHODS_OF_Q)
def test_methods_check_their_pose_argument(adept: pg.Scara, method: str) -> None:
    f = getattr(adept, method)
    err = raises(pg.ShapeError, lambda: f([0.1, 1.0]))
    assert err.field == "q" and "(3,)" in err.allowed
    err = raises(pg.ShapeError, lambda: f("abc"))
    assert err.field == "q"
    err = raises(pg.ParameterError, lambda: f([0.1, math.nan, 0.0]))
    assert err.field.startswith("q[1]") and "finite" in err.allowed


def test_methods_name_each_vector_argument(adept: pg.Scara) -> None:
    ok = [0.1, 0.2, 0.3]
    assert raises(pg.ShapeError, lambda: adept.bias_torques(ok, [1.0])).field == "qd"
    assert raises(pg.ShapeError, lambda: adept.coriolis_matrix(ok, None)).field == "qd"
    calls = {
        "qd": lambda: adept.joint_acceleration(ok, [0.0, math.inf, 0.0], ok, ok),
        "q0": lambda: adept.joint_acceleration(ok, ok, [0.0, 0.0, math.nan], ok),
        "tau_ext": lambda: adept.joint_acceleration(ok, ok, ok, [math.nan, 0.0, 0.0]),
        "integral": lambda: adept.joint_acceleration(ok, ok, ok, ok, integral=[0.0, math.nan, 0.0]),
    }
    for name, call in calls.items():
        assert raises(pg.ParameterError, call).field.startswith(name + "["), name


# --- simulation arguments ----------------------------------------------------------------------


@pytest.mark.parametrize(
    "kwargs, field, allowed",
    [
        (dict(dt=0.0), "dt", "> 0 (s)"),
        (dict(dt=-1e-4), "dt", "> 0 (s)"),
        (dict(dt=math.nan), "dt", "finite"),
        (dict(dt=math.inf), "dt", "finite"),
        (dict(dt="small"), "dt", "a number"),
        (dict(duration=0.0), "duration", "> 0 (s)"),
        (dict(duration=-0.1), "duration", "> 0 (s)"),
        (dict(duration=math.inf), "duration", "finite"),
        (dict(duration=None), "duration", "a number"),
        (dict(duration=1e6, dt=1e-4), "duration", "steps"),
        (dict(sample_every=0), "sample_every", ">= 1"),
        (dict(sample_every=-3), "sample_every", ">= 1"),
        (dict(sample_every=2.0), "sample_every", "integer"),
        (dict(sample_every=True), "sample_every", "integer"),
        (dict(sample_every="2"), "sample_every", "integer"),
        (dict(wrench_frame="base frame"), "wrench_frame", "'hand' or 'base'"),
        (dict(wrench_frame="Hand"), "wrench_frame", "'hand' or 'base'"),
        (dict(wrench_frame=""), "wrench_frame", "'hand' or 'base'"),
    ],
)
def test_bad_simulation_argument(adept: pg.Scara, kwargs: dict[str, Any], field: str, allowed: str) -> None:
    args = {"duration": 0.01, **kwargs}
    err = raises(pg.ParameterError, lambda: pg.simulate_response(adept, Q, [1.0, 0.0, 0.0], **args))
    assert err.field == field and allowed in err.allowed
    value = kwargs[field]
    assert same_value(err.value, value) or err.value == float(value)
    err = raises(pg.ParameterError, lambda: pg.simulate_response_batch(adept, Q0S, WRENCHES, **args))
    assert err.field == field


@pytest.mark.parametrize("threads", [0, -1, 1.5, True, "2"])
def test_bad_thread_count(adept: pg.Scara, threads: Any) -> None:
    err = raises(
        pg.ParameterError, lambda: pg.simulate_response_batch(adept, Q0S, WRENCHES, duration=0.01, threads=threads)
    )
    assert err.field == "threads" and err.value == threads and ">= 1" in err.allowed


def test_robot_must_be_a_scara(adept: pg.Scara) -> None:
    for call in (
        lambda: pg.simulate_response_batch(adept.to_dict(), Q0S, WRENCHES, duration=0.01),  # type: ignore[arg-type]
        lambda: pg.simulate_response("adept", Q, [0, 0, 0], duration=0.01),  # type: ignore[arg-type]
    ):
        err = raises(pg.ParameterError, call)
        assert err.field == "robot" and "Scara" in err.allowed


# --- array shapes and dtypes -------------------------------------------------------------------

BAD_ARRAYS = {
    "(N, 2)": np.zeros((3, 2)),
    "(N, 4)": np.zeros((3, 4)),
    "1-D": np.zeros(3),
    "3-D": np.zeros((1, 3, 3)),
    "scalar": 1.0,
    "string": "q0s",
    "string array": np.array([["a", "b", "c"]] * 3),
    "numeric strings": [["0", "1.5", "-1.5"]] * 3,
    "complex": np.zeros((3, 3), dtype=complex),
    "None entries": [[0.0, None, 0.0]] * 3,
    "ragged": [[0.0, 1.5, -1.5], [0.0, 1.5]],
    "dict": {"a": 1},
}


@pytest.mark.parametrize("which", ["q0s", "wrenches"])
@pytest.mark.parametrize("name", list(BAD_ARRAYS))
def test_bad_batch_array(adept: pg.Scara, which: str, name: str) -> None:
    arrays = {"q0s": Q0S, "wrenches": WRENCHES, which: BAD_ARRAYS[name]}
    err = raises(
        pg.ShapeError, lambda: pg.simulate_response_batch(adept, arrays["q0s"], arrays["wrenches"], duration=0.01)
    )
    assert err.field == which
    assert "(N, 3)" in err.allowed
    assert str(err).startswith(f"{which} has shape ")


@pytest.mark.parametrize("name", ["1-D of 2", "2-D", "string", "complex", "None entry"])
def test_bad_single_case_vector(adept: pg.Scara, name: str) -> None:
    bad = {
        "1-D of 2": [0.0, 1.0],
        "2-D": [Q],
        "string": "abc",
        "complex": np.array([0.0, 1.5j, 0.0]),
        "None entry": [0.0, None, 1.0],
    }[name]
    for field, call in (
        ("q0", lambda: pg.simulate_response(adept, bad, [1.0, 0.0, 0.0], duration=0.01)),
        ("wrench", lambda: pg.simulate_response(adept, Q, bad, duration=0.01)),
    ):
        err = raises(pg.ShapeError, call)
        assert err.field == field and "3" in err.allowed


def test_mismatched_batch_sizes(adept: pg.Scara) -> None:
    err = raises(pg.ShapeError, lambda: pg.simulate_response_batch(adept, Q0S, WRENCHES[:2], duration=0.01))
    assert err.field == "wrenches" and "(3, 3)" in err.allowed and "(2, 3)" in str(err.value)


def test_integer_and_strided_arrays_are_converted_not_refused(adept: pg.Scara) -> None:
    q0s = np.array([[0, 1, -1], [1, 2, 0]])
    want = pg.simulate_response_batch(adept, q0s.astype(float), np.ones((2, 3)), duration=0.01)
    got = pg.simulate_response_batch(adept, q0s, np.ones((2, 3), dtype=np.int32), duration=0.01)
    assert np.array_equal(want.q, got.q)
    strided = np.repeat(q0s.astype(float), 2, axis=1)[:, ::2]
    assert not strided.flags.c_contiguous
    got = pg.simulate_response_batch(adept, strided, np.ones((2, 3)), duration=0.01)
    assert np.array_equal(want.q, got.q)


def test_unknown_simd_isa() -> None:
    err = raises(pg.ParameterError, lambda: _core.select_simd_isa("sse2"))
    assert err.field == "name" and err.value == "sse2" and "portable" in err.allowed


# --- robot TOML --------------------------------------------------------------------------------


def write(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "robot.toml"
    path.write_text(text, encoding="utf-8")
    return path


def edited_toml(adept: pg.Scara, key: str, value: Any) -> str:
    """The robot's TOML with `key` set to `value` (MISSING: removed; RENAME: renamed)."""
    data: dict[str, Any] = tomllib.loads(adept.to_toml())
    if value is MISSING:
        del data[key]
    elif isinstance(value, Rename):
        data[value.to] = data.pop(key)
    else:
        data[key] = value
    return tomli_w.dumps(data)


MISSING = object()


@dataclass(frozen=True)
class Rename:
    to: str


@pytest.mark.parametrize(
    "key, value, field, allowed",
    [
        ("masses", Rename("massses"), "massses", "one of name, link_lengths, masses"),
        ("quill_mass", Rename("quil_mass"), "quil_mass", "one of name"),
        ("masses", MISSING, "masses", "required"),
        ("servo_stiffness", MISSING, "servo_stiffness", "required"),
        ("masses", "heavy", "masses", "a list of 3 numbers"),
        ("masses", [15.0, 12.0], "masses", "a list of 3 numbers"),
        ("masses", [15.0, "12", 2.0], "masses[1]", "a number"),
        ("masses", {"m1": 15.0}, "masses", "a list of 3 numbers"),
        ("quill_mass", True, "quill_mass", "a number"),
        ("quill_mass", [2.0], "quill_mass", "a number"),
        ("name", 7, "name", "a string"),
        ("joint_limits", [[-1.0, 1.0], [-1.0, 1.0]], "joint_limits", "3 [lower, upper] pairs"),
        ("joint_limits", [[-1.0, 1.0], [-1.0, 1.0], [1.0]], "joint_limits[2]", "a list of 2"),
    ],
)
def test_bad_robot_toml(adept: pg.Scara, tmp_path: Path, key: str, value: Any, field: str, allowed: str) -> None:
    path = write(tmp_path, edited_toml(adept, key, value))
    err = raises(pg.ConfigError, lambda: pg.Scara.from_toml(path))
    assert err.field == field
    assert allowed in err.allowed
    assert err.source == str(path) and str(path) in str(err)


def test_robot_toml_with_a_value_out_of_range(adept: pg.Scara, tmp_path: Path) -> None:
    path = write(tmp_path, edited_toml(adept, "masses", [15.0, -12.0, 2.0]))
    err = raises(pg.ParameterError, lambda: pg.Scara.from_toml(path))
    assert not isinstance(err, pg.ConfigError)
    assert err.field == "masses[1]" and err.value == -12.0


def test_robot_toml_that_is_not_toml(tmp_path: Path) -> None:
    path = write(tmp_path, "masses = [1, 2\n")
    err = raises(pg.ConfigError, lambda: pg.Scara.from_toml(path))
    assert "valid TOML" in err.allowed and err.source == str(path)


def test_robot_mapping_with_a_prefix(adept: pg.Scara) -> None:
    data = {**adept.to_dict(), "colour": "red"}
    err = raises(pg.ConfigError, lambda: pg.Scara.from_mapping(data, prefix="robot."))
    assert err.field == "robot.colour" and err.value == "red"
    err = raises(pg.ConfigError, lambda: pg.Scara.from_mapping([1, 2]))  # type: ignore[arg-type]
    assert err.field == "robot"


# --- the exceptions themselves -----------------------------------------------------------------


def test_exceptions_pickle_with_their_fields(adept: pg.Scara, tmp_path: Path) -> None:
    errors: list[pg.ParameterError | pg.ConfigError] = []
    for call in (
        lambda: adept.replace(masses=(0.0, 1.0, 1.0)),
        lambda: pg.simulate_response_batch(adept, np.zeros((3, 2)), WRENCHES, duration=0.01),
        lambda: adept.stiffness_hand([0.0, 0.0, 0.0]),
        lambda: pg.Scara.from_toml(write(tmp_path, "colour = 1\n")),
    ):
        with pytest.raises(pg.PeginsertError) as info:
            call()
        assert isinstance(info.value, (pg.ParameterError, pg.ConfigError))
        errors.append(info.value)
    assert [type(e) for e in errors] == [pg.ParameterError, pg.ShapeError, pg.SingularPoseError, pg.ConfigError]
    for e in errors:
        back = pickle.loads(pickle.dumps(e))
        assert type(back) is type(e) and str(back) == str(e)
        assert (back.field, back.value, back.allowed) == (e.field, e.value, e.allowed)


def test_config_error_is_a_sibling_of_parameter_error() -> None:
    """A malformed file (ConfigError) and a value out of range (ParameterError) are told apart by
    class; both are PeginsertErrors and ValueErrors, and both carry field, value, allowed, source."""
    assert not issubclass(pg.ConfigError, pg.ParameterError)
    assert not issubclass(pg.ParameterError, pg.ConfigError)
    for cls in (pg.ConfigError, pg.ParameterError):
        assert issubclass(cls, pg.PeginsertError) and issubclass(cls, ValueError)
        err = cls("peg.width", "x", "a number", "s.toml")
        assert (err.field, err.value, err.allowed, err.source) == ("peg.width", "x", "a number", "s.toml")
    assert (
        str(pg.ConfigError("peg.width", "x", "a number", "s.toml"))
        == "s.toml: peg.width = 'x' is invalid: expected a number"
    )
    assert str(pg.ParameterError("peg.width", -1.0, "> 0 (m)")) == "peg.width = -1.0 is out of range: allowed > 0 (m)"
    with pytest.raises(pg.ConfigError):
        try:
            raise pg.ConfigError("k", 1, "a string")
        except pg.ParameterError:  # pragma: no cover - the point: it does not catch a ConfigError
            pytest.fail("a ParameterError handler caught a ConfigError")
