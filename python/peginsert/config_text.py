"""Configuration files as people read them: TOML text with a comment giving the unit (and a
word on the meaning) of every key, and short arrays on one line, in the layout of the embedded
files under ``peginsert/data``.

:data:`SCENARIO_KEYS` is the table of a scenario file's keys: for each ``[table]`` and key, its
unit and what it is. The keys that are columns of a scenario row (the misalignment, the parts,
friction and the contact's stiffness and damping) take both from the core's column table,
:mod:`peginsert.scenario_columns`. :func:`toml_text` writes any mapping of tables with such a
table; ``Scenario.to_toml`` (``peginsert plan --write-config``) uses both.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import tomli_w

from peginsert.scenario_columns import column

__all__ = ["SCENARIO_KEYS", "Key", "toml_text"]

#: Column (from 0) of a key's ``#`` when the ``key = value`` part is shorter, as in the embedded files.
COMMENT_COLUMN = 39
#: Arrays of at most this many numbers are written on one line.
ONE_LINE_ARRAY = 4


@dataclass(frozen=True)
class Key:
    """What one key of a configuration file holds.

    Attributes
    ----------
    unit : str
        The unit of the value (``"m"``, ``"N s/m"``, ...); ``"1"`` for a dimensionless number,
        ``""`` for text.
    note : str, default ""
        What the value is, in a few words.
    """

    unit: str
    note: str = ""

    def comment(self, value: Any) -> str:
        """The key's comment for ``value``: its unit (with the value in mm or deg for a scalar
        length or angle), then the note; for text, the note alone."""
        unit = {"1": "dimensionless", "": ""}.get(self.unit, self.unit)
        shown = _readable(value, self.unit)
        head = f"{unit} ({shown})" if shown else unit
        return ": ".join(p for p in (head, self.note) if p)


_JOINTS = "theta1, theta2, theta4"


def _column(name: str) -> Key:
    """The key of a scenario-row column: its unit and meaning from the core's table."""
    c = column(name)
    return Key(c.unit, c.doc)


def _part(part: str) -> dict[str, Key]:
    """The ``[peg]`` or ``[hole]`` table's keys, from the columns ``peg_width``, ... ."""
    return {k: _column(f"{part}_{k}") for k in ("width", "chamfer_width", "chamfer_angle")}


#: The keys of a scenario file, by ``[table]``: the unit and meaning of each (SI units; the
#: ranges are checked on reading, and stated in the file's header).
SCENARIO_KEYS: dict[str, dict[str, Key]] = {
    "robot": {
        "name": Key("", "the robot's name, for reports"),
        "link_lengths": Key("m", "a1, a2"),
        "masses": Key("kg", "m1, m2, m4"),
        "com_distances": Key("m", "r1, r2: each link's centre of mass from its joint"),
        "inertias": Key("kg m^2", "I1, I2, I4 about each centre of mass"),
        "servo_stiffness": Key("N m/rad", f"Kp of {_JOINTS}"),
        "servo_damping": Key("N m s/rad", f"Kd of {_JOINTS}"),
        "servo_integral": Key("N m/(rad s)", f"Ki of {_JOINTS}"),
        "coulomb_friction": Key("N m", "joint Coulomb friction"),
        "viscous_friction": Key("N m s/rad", "joint viscous friction"),
        "friction_velocity": Key("rad/s", "joint Coulomb friction's regularisation"),
        "joint_limits": Key("rad", f"(lower, upper) of {_JOINTS}"),
        "quill_mass": Key("kg", "moving mass of the vertical axis"),
        "quill_stiffness": Key("N/m", "the quill servo's stiffness"),
        "quill_damping": Key("N s/m", "the quill servo's damping"),
        "quill_full_speed": Key("m/s", 'what "100 %" speed means'),
        "quill_acceleration": Key("m/s^2", "for trapezoidal moves"),
    },
    "pose": {"insertion_pose": Key("rad", f"{_JOINTS}, the tool believed over the hole")},
    "peg": _part("peg"),
    "hole": _part("hole"),
    "misalignment": {k: _column(k) for k in ("dx", "dy", "dyaw", "dz")},
    "contact": {
        "friction": _column("friction"),
        "stiffness": _column("contact_stiffness"),
        "damping": _column("contact_damping"),
        "friction_velocity": Key("m/s", "slip speed below which friction is regularised"),
        "sensor_height": Key("m", "wrist force sensor above the peg's tip"),
    },
    "limits": {
        "force": Key("N", "the contact force must stay under this"),
        "force_kind": Key("", "which force the limit bounds"),
        "moment": Key("N m", "the moment must stay under this"),
    },
    "motion": {
        "start_height": Key("m", "the tip starts this far above the hole"),
        "standoff": Key("m", "the fast approach stops this far above the top face"),
        "insertion_depth": Key("m", "the tip's final depth below the top face"),
        "settle_time": Key("s", "held at the end before the insertion counts as done"),
        "guard_speed": Key("m/s", "the touch-triggered descent's speed"),
    },
    "simulation": {
        "dt": Key("s", "the step (rk4), or the largest step (rk4-adaptive)"),
        "integrator": Key("", "rk4 or rk4-adaptive"),
        "rtol": Key("1", "relative tolerance (rk4-adaptive)"),
        "atol": Key("m", "absolute tolerance on positions (rk4-adaptive)"),
        "force_tol": Key("N", "tolerance on the force between steps (rk4-adaptive)"),
    },
    "sensor": {
        "kind": Key("", "wrist: a wrist force sensor triggers the descent"),
        "sample_period": Key("s", "between samples, a whole number of steps"),
        "noise_n": Key("N", "rms noise on each force component"),
        "threshold_n": Key("N", "a touch is the first sample above this"),
        "measure": Key("", "resultant or axial: the force compared with the threshold"),
        "latency": Key("s", "from the detecting sample until the signal reaches the controller"),
    },
    "controller": {
        "kind": Key("", "vplus (seen at the next major cycle; REACTI stops the robot) or realtime"),
        "signal_cycle": Key("s", "vplus: the major cycle at which a digital input is seen"),
    },
}


def toml_text(
    tables: Mapping[str, Mapping[str, Any]],
    keys: Mapping[str, Mapping[str, Key]],
    *,
    header: str = "",
    commented: Mapping[str, tuple[str, Mapping[str, Any]]] | None = None,
) -> str:
    """TOML text of ``tables``, one ``[table]`` each in their order, every key with its comment.

    Parameters
    ----------
    tables : mapping of str to mapping
        ``{table: {key: value}}``; a value is a number, a string, a bool or a (nested) sequence
        of them. Numbers are written so that they read back exactly (``repr`` of a float).
    keys : mapping of str to mapping of str to Key
        The comment of each key, e.g. :data:`SCENARIO_KEYS`.
    header : str, default ""
        Comment lines (each starting ``#``, ending in a newline) written first.
    commented : mapping of str to (str, mapping), optional
        ``{table: (note, {key: value})}``: keys written commented out (``# key = value  # ...``)
        under the line ``# note``, for the optional keys a file may add: after the table's own
        keys, or as a whole ``# [table]`` where ``tables`` has no such table. Tables are then
        written in the order of ``keys``.

    Returns
    -------
    str
        The text; arrays of at most four numbers on one line, longer ones one entry a line.

    Raises
    ------
    KeyError
        For a table or key that ``keys`` does not describe: every written key has its comment.
    TypeError
        For a value that is not a number, string, bool or sequence of them.
    """
    out = [header] if header else []
    extra = {} if commented is None else dict(commented)
    for table in extra:
        keys[table]  # a KeyError for a table no comment describes
    order = list(tables) if not extra else [t for t in keys if t in tables or t in extra]
    for i, table in enumerate(order):
        docs = keys[table]
        gap = "\n" if i or header else ""
        if table in tables:
            out.append(f"{gap}[{table}]\n")
            out.extend(_key_line(key, value, docs[key]) for key, value in tables[table].items())
        if table in extra:
            note, values = extra[table]
            out.append(f"# {note}\n" if table in tables else f"{gap}# {note}\n# [{table}]\n")
            out.extend("# " + _key_line(key, value, docs[key]) for key, value in values.items())
    return "".join(out)


def _key_line(key: str, value: Any, doc: Key) -> str:
    """``key = value  # comment`` (and the further lines of a long array)."""
    first, *rest = _value_lines(value)
    start = f"{key} = {first}"
    line = f"{start}{' ' * max(2, COMMENT_COLUMN - len(start))}# {doc.comment(value)}".rstrip()
    return "\n".join([line, *rest]) + "\n"


def _value_lines(value: Any) -> list[str]:
    """A value's text: one line, or for a long or nested array its opening bracket, one entry a
    line (each indented, short inner arrays on one line) and the closing bracket."""
    if _is_array(value):
        items = list(value)
        if len(items) <= ONE_LINE_ARRAY and not any(_is_array(v) for v in items):
            return ["[" + ", ".join(_scalar(v) for v in items) + "]"]
        inner = [_value_lines(v) for v in items]
        if any(len(lines) > 1 for lines in inner):
            raise TypeError("arrays nested deeper than an array of short arrays are not written")
        return ["[", *(f"    {lines[0]}," for lines in inner), "]"]
    return [_scalar(value)]


def _is_array(value: Any) -> bool:
    return isinstance(value, Sequence) and not isinstance(value, str)


def _scalar(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        return (
            repr(value) if math.isfinite(value) else ("nan" if math.isnan(value) else ("inf" if value > 0 else "-inf"))
        )
    if isinstance(value, str):
        return tomli_w.dumps({"v": value})[len("v = ") : -1]
    raise TypeError(f"a TOML number, string or bool, not {type(value).__name__}")


def _readable(value: Any, unit: str) -> str:
    """A scalar length in mm or a scalar angle in deg, when that reads better than SI."""
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) or value == 0:
        return ""
    if unit == "m" and abs(value) < 1.0:
        return f"{value * 1e3:.6g} mm"
    if unit == "rad":
        return f"{math.degrees(value):.6g} deg"
    return ""
