"""The tolerance specification: TOML round trip, validation naming the key, the hash."""

from __future__ import annotations

import hashlib
import math
import pickle
from pathlib import Path

import numpy as np
import pytest
from study_double import example_spec

from peginsert import ConfigError, ParameterError
from peginsert.study import QUANTITIES, Tolerance, ToleranceSpec
from peginsert.study.tolerances import Z_MAX


def test_toml_round_trip(tmp_path: Path) -> None:
    spec = example_spec()
    path = tmp_path / "tol.toml"
    text = spec.to_toml(path)
    assert path.read_text() == text
    back = ToleranceSpec.from_toml(path)
    assert back == spec
    assert back.config_hash() == spec.config_hash()
    assert back.to_toml() == text


def test_from_mapping_forms_and_canonical_order() -> None:
    a = ToleranceSpec.from_mapping(
        {
            "friction": 0.3,
            "dx": {"distribution": "normal", "mean": 0, "sigma": 1e-4},
            "dyaw": {"distribution": "uniform", "bounds": [-0.01, 0.01]},
        }
    )
    assert a.names == ("dx", "dyaw", "friction")
    assert a.varied == ("dx", "dyaw")
    assert a["friction"] == Tolerance.fixed("friction", 0.3)
    b = ToleranceSpec(
        (Tolerance.uniform("dyaw", -0.01, 0.01), Tolerance.fixed("friction", 0.3), Tolerance.normal("dx", 0.0, 1e-4))
    )
    assert a == b and hash(a) == hash(b) and a.config_hash() == b.config_hash()
    assert ToleranceSpec.coerce({"tolerances": a.to_mapping()}) == a
    assert pickle.loads(pickle.dumps(a)) == a


def test_nominal_and_limits() -> None:
    spec = ToleranceSpec.from_mapping(
        {
            "dx": {"distribution": "normal", "mean": 1e-5, "sigma": 1e-4},
            "dy": {"distribution": "normal", "mean": 0.0, "sigma": 1e-4, "bounds": [-1e-4, 3e-4]},
            "dyaw": {"distribution": "uniform", "bounds": [-0.02, 0.01]},
            "friction": {"distribution": "fixed", "value": 0.2},
        }
    )
    assert spec.nominal() == {"dx": 1e-5, "dy": 0.0, "dyaw": -0.005, "friction": 0.2}
    lim = spec.limits()
    assert lim["dx"] == pytest.approx((1e-5 - 4e-4, 1e-5 + 4e-4))
    assert lim["dy"] == (-1e-4, 3e-4)
    assert lim["dyaw"] == (-0.02, 0.01)
    assert lim["friction"] == (0.2, 0.2)


@pytest.mark.parametrize(
    ("table", "field", "kind"),
    [
        ({"dxx": 0.0}, "tolerances.dxx", ConfigError),
        ({"dx": {"distribution": "normal", "mean": 0.0, "sgima": 1.0}}, "tolerances.dx.sgima", ConfigError),
        ({"dx": {"distribution": "normal", "mean": 0.0}}, "tolerances.dx.sigma", ConfigError),
        ({"dx": {"mean": 0.0, "sigma": 1e-4}}, "tolerances.dx.distribution", ConfigError),
        ({"dx": {"distribution": "gauss", "mean": 0.0, "sigma": 1e-4}}, "tolerances.dx.distribution", ConfigError),
        ({"dx": {"distribution": "normal", "mean": 0.0, "sigma": -1e-4}}, "tolerances.dx.sigma", ParameterError),
        ({"dx": {"distribution": "normal", "mean": "0", "sigma": 1e-4}}, "tolerances.dx.mean", ConfigError),
        ({"dx": {"distribution": "normal", "mean": 0.0, "sigma": True}}, "tolerances.dx.sigma", ConfigError),
        ({"dx": {"distribution": "uniform", "bounds": [1e-4, -1e-4]}}, "tolerances.dx.bounds", ParameterError),
        ({"dx": {"distribution": "uniform", "bounds": [1e-4]}}, "tolerances.dx.bounds", ConfigError),
        ({"dx": {"distribution": "uniform", "bounds": [0, 1], "value": 3}}, "tolerances.dx.value", ConfigError),
        (
            {"dx": {"distribution": "normal", "mean": 0.02, "sigma": 0.01, "bounds": [-0.01, 0]}},
            "tolerances.dx.mean",
            ParameterError,
        ),
        ({"friction": -0.1}, "tolerances.friction.value", ParameterError),
        (
            {"friction": {"distribution": "uniform", "bounds": [-0.1, 0.3]}},
            "tolerances.friction.bounds[0]",
            ParameterError,
        ),
        (
            {"peg_width": {"distribution": "normal", "mean": 0.01, "sigma": 0.002}},
            "tolerances.peg_width.sigma",
            ParameterError,
        ),
        (
            {"peg_chamfer_angle": {"distribution": "fixed", "value": 2.0}},
            "tolerances.peg_chamfer_angle.value",
            ParameterError,
        ),
        ({"dyaw": {"distribution": "fixed", "value": math.inf}}, "tolerances.dyaw.value", ParameterError),
        ({"servo_stiffness_scale": 0.0}, "tolerances.servo_stiffness_scale.value", ParameterError),
        ({"dx": "normal"}, "tolerances.dx", ConfigError),
    ],
)
def test_bad_tables_name_the_key(table: dict[str, object], field: str, kind: type[Exception], tmp_path: Path) -> None:
    with pytest.raises(kind) as info:
        ToleranceSpec.from_mapping(table)
    assert isinstance(info.value, (ParameterError, ConfigError)) and info.value.field == field
    assert field in str(info.value)
    # From a file, every error is a ConfigError that names the file too.
    path = tmp_path / "bad.toml"
    ToleranceSpec().to_toml(path)
    text = "[tolerances]\n" + "\n".join(f"{k} = {_toml(v)}" for k, v in table.items()) + "\n"
    path.write_text(text)
    with pytest.raises(ConfigError) as info2:
        ToleranceSpec.from_toml(path)
    assert info2.value.field == field and info2.value.source == str(path)
    assert str(path) in str(info2.value)


def _toml(v: object) -> str:
    if isinstance(v, dict):
        return "{ " + ", ".join(f"{k} = {_toml(x)}" for k, x in v.items()) + " }"
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, str):
        return f'"{v}"'
    if isinstance(v, list):
        return "[" + ", ".join(_toml(x) for x in v) + "]"
    if isinstance(v, float) and math.isinf(v):
        return "inf" if v > 0 else "-inf"
    return repr(v)


def test_file_errors(tmp_path: Path) -> None:
    path = tmp_path / "t.toml"
    path.write_text("[tolerances\n")
    with pytest.raises(ConfigError, match="valid TOML"):
        ToleranceSpec.from_toml(path)
    path.write_text("[tolerance]\ndx = 0.0\n")
    with pytest.raises(ConfigError) as info:
        ToleranceSpec.from_toml(path)
    assert info.value.field == "tolerances"
    # Other tables are allowed beside [tolerances].
    path.write_text("[study]\nn = 10\n[tolerances]\nfriction = 0.3\n")
    assert ToleranceSpec.from_toml(path).names == ("friction",)


def test_python_api_validates() -> None:
    with pytest.raises(ConfigError) as info:
        Tolerance.normal("wobble", 0.0, 1.0)
    assert info.value.field == "tolerances.wobble"
    with pytest.raises(ParameterError) as info2:
        Tolerance.normal("dx", 0.0, 0.0)
    assert info2.value.field == "tolerances.dx.sigma"
    with pytest.raises(ConfigError, match="given twice"):
        ToleranceSpec((Tolerance.fixed("dx", 0.0), Tolerance.fixed("dx", 1e-4)))


def test_unbounded_normal_support_is_checked_at_z_max() -> None:
    # mean - Z_MAX sigma must stay > 0 for a width: just inside passes, just outside fails.
    Tolerance.normal("peg_width", 0.01, 0.01 / Z_MAX * 0.999)
    with pytest.raises(ParameterError):
        Tolerance.normal("peg_width", 0.01, 0.01 / Z_MAX * 1.001)


def test_config_hash_is_stable_and_sensitive() -> None:
    spec = example_spec()
    h = spec.config_hash({"seed": 1, "n": 10})
    assert h == example_spec().config_hash({"n": 10, "seed": 1})
    assert len(h) == 64 and int(h, 16) >= 0
    assert h != spec.config_hash({"seed": 2, "n": 10})
    other = ToleranceSpec(tuple(t for t in spec if t.name != "friction") + (Tolerance.uniform("friction", 0.1, 0.41),))
    assert other.config_hash({"seed": 1, "n": 10}) != h
    # The canonical form is pinned: sorted keys, no whitespace, floats as their repr.
    tiny = ToleranceSpec((Tolerance.fixed("friction", 0.25),))
    canonical = '{"extra":{"n":3},"tolerances":{"friction":{"distribution":"fixed","value":0.25}}}'
    assert tiny.config_hash({"n": 3}) == hashlib.sha256(canonical.encode()).hexdigest()


def test_ppf_respects_bounds() -> None:
    u = np.array([0.0, 1e-300, 1e-12, 0.5, 1 - 1e-12, 1.0])
    for t in example_spec():
        x = t.ppf(u)
        lo, hi = t.limits if t.bounds is not None or not t.varied else (-np.inf, np.inf)
        assert np.all(np.isfinite(x))
        assert np.all((x >= lo) & (x <= hi))
        assert np.all(np.diff(x) >= 0)
        q = QUANTITIES[t.name]
        assert all(q.contains(float(v)) for v in x)


def test_quantities_match_the_core_scenario_columns() -> None:
    from peginsert import _core

    assert list(QUANTITIES) == list(_core.SCENARIO_COLUMNS)
    assert [q.unit for q in QUANTITIES.values()] == list(_core.SCENARIO_UNITS)


def test_the_yaw_bound_is_the_cores() -> None:
    """A tolerance reaching +-pi/4 is refused in Python, as the core refuses such a row, rather
    than passing here and failing there."""
    import math

    import numpy as np

    from peginsert import _core
    from peginsert.errors import ParameterError as PE
    from peginsert.scenario import Scenario
    from peginsert.study import Tolerance as T

    with pytest.raises(PE) as e:
        T.uniform("dyaw", -0.1, math.pi / 4)
    assert e.value.field == "tolerances.dyaw.bounds[1]" and "in (-pi/4, pi/4) (rad)" in str(e.value)
    s = Scenario.default()
    row = s.row()
    row[2] = math.pi / 4
    with pytest.raises(PE):
        _core.resolved_force_scales(s.robot, s.q0, row[None, :], friction_velocity=2e-3, dt=1e-4)
    inside = np.nextafter(math.pi / 4, 0.0)
    assert T.uniform("dyaw", -inside, inside).bounds == (-inside, inside)
