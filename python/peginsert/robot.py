"""The robot: :class:`Scara`, its embedded default and its TOML form.

The model itself (validation, kinematics, dynamics) is the Rust core's ``_core.Scara``; this
subclass adds what is per study rather than per step: loading and writing configuration.
"""

from __future__ import annotations

import functools
import math
import numbers
from collections.abc import Mapping, Sequence
from importlib import resources
from os import PathLike
from typing import Any

import numpy as np
import tomli_w
from numpy.typing import ArrayLike

from peginsert import _core
from peginsert._toml import read_toml, tomllib
from peginsert.errors import ConfigError, ParameterError, ShapeError
from peginsert.files import write_text_atomic

__all__ = ["ROBOT_FIELDS", "Scara", "shaped_value"]

#: Constructor arguments of :class:`Scara` and their shapes: ``()`` a number, ``(n,)`` a tuple of
#: n numbers, ``(3, 2)`` three (lower, upper) pairs, ``"str"`` a string.
ROBOT_FIELDS: dict[str, tuple[int, ...] | str] = {
    "name": "str",
    "link_lengths": (2,),
    "masses": (3,),
    "com_distances": (2,),
    "inertias": (3,),
    "servo_stiffness": (3,),
    "servo_damping": (3,),
    "servo_integral": (3,),
    "coulomb_friction": (3,),
    "viscous_friction": (3,),
    "friction_velocity": (),
    "joint_limits": (3, 2),
    "quill_mass": (),
    "quill_stiffness": (),
    "quill_damping": (),
    "quill_full_speed": (),
    "quill_acceleration": (),
}
_REQUIRED = ("link_lengths", "masses", "com_distances", "inertias", "servo_stiffness", "servo_damping")


class Scara(_core.Scara):
    """A planar SCARA with joint-servo compliance and a position-servoed quill; immutable.

    Build one with keyword arguments (see ``_core.Scara`` for every parameter, its units and its
    default), load the embedded default with :meth:`adept_one`, or read a TOML file with
    :meth:`from_toml`. Invalid values raise :class:`~peginsert.ParameterError` naming the field,
    the value and the allowed range.
    """

    __slots__ = ()

    def __new__(
        cls,
        *,
        link_lengths: ArrayLike,
        masses: ArrayLike,
        com_distances: ArrayLike,
        inertias: ArrayLike,
        servo_stiffness: ArrayLike,
        servo_damping: ArrayLike,
        servo_integral: ArrayLike = (0.0, 0.0, 0.0),
        coulomb_friction: ArrayLike = (0.0, 0.0, 0.0),
        viscous_friction: ArrayLike = (0.0, 0.0, 0.0),
        friction_velocity: float = 0.01,
        joint_limits: ArrayLike = ((-math.pi, math.pi),) * 3,
        quill_mass: float = 2.0,
        quill_stiffness: float = 2.0e6,
        quill_damping: float = 2800.0,
        quill_full_speed: float = 0.5,
        quill_acceleration: float = 10.0,
        name: str = "custom",
    ) -> Scara:
        # The extension takes tuples of floats only; any sequence or array of real numbers is
        # accepted here, and anything else is refused with an error naming the argument (the
        # extension's own TypeError would not). The defaults are the extension's.
        given: dict[str, Any] = {
            "link_lengths": link_lengths,
            "masses": masses,
            "com_distances": com_distances,
            "inertias": inertias,
            "servo_stiffness": servo_stiffness,
            "servo_damping": servo_damping,
            "servo_integral": servo_integral,
            "coulomb_friction": coulomb_friction,
            "viscous_friction": viscous_friction,
            "friction_velocity": friction_velocity,
            "joint_limits": joint_limits,
            "quill_mass": quill_mass,
            "quill_stiffness": quill_stiffness,
            "quill_damping": quill_damping,
            "quill_full_speed": quill_full_speed,
            "quill_acceleration": quill_acceleration,
            "name": name,
        }
        checked = {key: _argument(key, value, ROBOT_FIELDS[key]) for key, value in given.items()}
        return super().__new__(cls, **checked)

    @classmethod
    def adept_one(cls) -> Scara:
        """The embedded default robot: an Adept One SCARA.

        The link lengths and joint ranges are the manufacturer's figures. No public source gives
        its masses, inertias or servo gains: those values are **illustrative**, chosen to give
        10-100 N/mm at the tool and 5-25 Hz modes (see ``peginsert/data/adept_one.toml``).
        """
        return _adept_one() if cls is Scara else cls.from_mapping(_adept_one().to_dict())

    @classmethod
    def from_toml(cls, path: str | PathLike[str]) -> Scara:
        """Read a robot from a TOML file whose keys are the constructor's arguments.

        Raises :class:`~peginsert.ConfigError` for an unknown or missing key or a value of the
        wrong shape, and :class:`~peginsert.ParameterError` for a value out of range.
        """
        data, source = read_toml(path, "robot")
        return cls.from_mapping(data, source=source)

    @classmethod
    def from_urdf(
        cls, path: str | PathLike[str], servo: str | PathLike[str] | Mapping[str, Any], *, name: str | None = None
    ) -> Scara:
        """Read a robot from a URDF and a servo-gain file: :func:`peginsert.urdf.robot_from_urdf`
        (extra ``peginsert[urdf]``), which documents the SCARA check and the conventions."""
        from peginsert.urdf import robot_from_urdf

        robot = robot_from_urdf(path, servo, name=name)
        return robot if cls is Scara else cls.from_mapping(robot.to_dict())

    @classmethod
    def from_mapping(cls, data: Mapping[str, Any], *, source: str | None = None, prefix: str = "") -> Scara:
        """Build a robot from a mapping such as a parsed TOML table (keys as the constructor's)."""
        kwargs = parse_robot_mapping(data, source=source, prefix=prefix)
        try:
            return cls(**kwargs)
        except ParameterError as e:
            if source is None or e.source is not None:
                raise
            # Out of range, in a file: named as the file spells it, with the file.
            raise type(e)(f"{prefix}{e.field}", e.value, e.allowed, source) from None

    def to_toml(self, path: str | PathLike[str] | None = None) -> str:
        """The robot as TOML text; written to ``path`` too when one is given."""
        text = robot_toml(self)
        if path is not None:
            write_text_atomic(path, text)
        return text

    def replace(self, **changes: Any) -> Scara:
        """A copy with some constructor arguments changed."""
        unknown = sorted(set(changes) - set(ROBOT_FIELDS))
        if unknown:
            raise ConfigError(unknown[0], changes[unknown[0]], f"one of {', '.join(ROBOT_FIELDS)}")
        return type(self)(**{**self.to_dict(), **changes})

    def __reduce__(self) -> tuple[Any, ...]:
        return (functools.partial(type(self), **self.to_dict()), ())


def parse_robot_mapping(data: Mapping[str, Any], *, source: str | None = None, prefix: str = "") -> dict[str, Any]:
    """Check a robot mapping's keys and value shapes; return constructor keyword arguments."""
    if not isinstance(data, Mapping):
        raise ConfigError(prefix.rstrip(".") or "robot", data, "a table of robot parameters", source)
    unknown = sorted(set(data) - set(ROBOT_FIELDS))
    if unknown:
        key = unknown[0]
        raise ConfigError(prefix + key, data[key], f"one of {', '.join(ROBOT_FIELDS)}", source)
    missing = [k for k in _REQUIRED if k not in data]
    if missing:
        raise ConfigError(prefix + missing[0], None, "a value (this key is required)", source)
    kwargs: dict[str, Any] = {}
    for key, value in data.items():
        kwargs[key] = shaped_value(prefix + key, value, ROBOT_FIELDS[key], source)
    return kwargs


def _argument(field: str, value: Any, shape: tuple[int, ...] | str) -> Any:
    """A constructor argument as the extension takes it: a float, a str, or nested tuples of
    floats of the given shape; raises ShapeError or ParameterError naming ``field``."""
    if shape == "str":
        if not isinstance(value, str):
            raise ParameterError(field, value, "a string")
        return value
    assert isinstance(shape, tuple)
    if not shape:
        if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Real):
            raise ParameterError(field, value, "a real number")
        return float(value)
    n, rest = shape[0], shape[1:]
    want = f"a sequence of {n} numbers" if not rest else f"a sequence of {n} (lower, upper) pairs"
    if isinstance(value, np.ndarray):
        if value.shape != shape:
            raise ShapeError(field, str(value.shape), want)
    elif isinstance(value, (str, bytes)) or not isinstance(value, Sequence):
        raise ShapeError(field, type(value).__name__, want)
    if len(value) != n:
        raise ShapeError(field, f"({len(value)},)", want)
    return tuple(_argument(f"{field}[{i}]", v, rest) for i, v in enumerate(value))


def shaped_value(field: str, value: Any, shape: tuple[int, ...] | str, source: str | None) -> Any:
    """``value`` read from a robot table as ``shape`` (``"str"``, ``()`` for a number, or a tuple
    length per level): a ConfigError naming ``field`` (and ``source``) if it is not."""
    if shape == "str":
        if not isinstance(value, str):
            raise ConfigError(field, value, "a string", source)
        return value
    assert isinstance(shape, tuple)
    if not shape:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ConfigError(field, value, "a number", source)
        return float(value)
    n, rest = shape[0], shape[1:]
    if not isinstance(value, (list, tuple)) or len(value) != n:
        want = f"a list of {n} numbers" if not rest else f"a list of {n} [lower, upper] pairs"
        raise ConfigError(field, value, want, source)
    return tuple(shaped_value(f"{field}[{i}]", v, rest, source) for i, v in enumerate(value))


def robot_toml(robot: _core.Scara) -> str:
    """TOML text of a robot (all constructor arguments)."""
    data = {k: _listify(v) for k, v in robot.to_dict().items()}
    header = (
        f"# peginsert robot: {robot.name}\n"
        "# SI units: m, kg, kg m^2, N m/rad, N m s/rad, rad; joint order theta1, theta2, theta4.\n"
    )
    return header + tomli_w.dumps(data)


def _listify(v: Any) -> Any:
    return [_listify(x) for x in v] if isinstance(v, tuple) else v


@functools.lru_cache(maxsize=1)
def _adept_one() -> Scara:
    text = resources.files("peginsert").joinpath("data/adept_one.toml").read_text(encoding="utf-8")
    return Scara.from_mapping(tomllib.loads(text), source="peginsert/data/adept_one.toml")


def degrees(values: tuple[float, ...]) -> tuple[float, ...]:
    """Radians to degrees, elementwise (for reports)."""
    return tuple(math.degrees(v) for v in values)
