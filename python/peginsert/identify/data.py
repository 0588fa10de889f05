"""The measurements :func:`peginsert.identify.identify` fits: CSV files with a documented header.

Rows are numbered as a spreadsheet numbers them (the header is row 1, the first data row row 2),
and every error names the file, the row and the column.

Static push test, one push per row (``STATIC_COLUMNS``)::

    q1_rad,q2_rad,q4_rad,fx_n,fy_n,tz_nm,dx_m,dy_m,dpsi_rad

the pose held by the servo (rad), the wrench applied to the tool in the hand frame (N, N, N m)
and the tool's measured deflection in the hand frame (m, m, rad).

Modal test, one mode per row (``MODAL_COLUMNS``)::

    q1_rad,q2_rad,q4_rad,mode,frequency_hz,damping_ratio

the pose (rad), the mode's rank by ascending frequency (1, 2 or 3), its measured natural
frequency (Hz) and damping ratio (dimensionless).
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass
from os import PathLike, fspath

import numpy as np
from numpy.typing import NDArray

from peginsert import _core
from peginsert.errors import ConfigError, ParameterError
from peginsert.files import check_input_file

__all__ = ["MODAL_COLUMNS", "STATIC_COLUMNS", "ModalData", "StaticData", "read_modal_csv", "read_static_csv"]

_F64 = NDArray[np.float64]

#: The static push test's columns and their units.
STATIC_COLUMNS: dict[str, str] = {
    "q1_rad": "rad", "q2_rad": "rad", "q4_rad": "rad",
    "fx_n": "N", "fy_n": "N", "tz_nm": "N m",
    "dx_m": "m", "dy_m": "m", "dpsi_rad": "rad",
}  # fmt: skip
#: The modal test's columns and their units.
MODAL_COLUMNS: dict[str, str] = {
    "q1_rad": "rad", "q2_rad": "rad", "q4_rad": "rad",
    "mode": "1, 2 or 3, by ascending frequency", "frequency_hz": "Hz", "damping_ratio": "dimensionless",
}  # fmt: skip
_POSE = ("q1_rad", "q2_rad", "q4_rad")


@dataclass(frozen=True)
class StaticData:
    """A static push test: ``q`` (N, 3) rad, ``wrench_hand`` (N, 3) (N, N, N m) and
    ``deflection_hand`` (N, 3) (m, m, rad), both in the hand frame; ``rows`` (N,) the file's row
    numbers (header = 1); ``source`` the file."""

    source: str
    q: _F64
    wrench_hand: _F64
    deflection_hand: _F64
    rows: NDArray[np.int64]


@dataclass(frozen=True)
class ModalData:
    """A modal test: ``q`` (N, 3) rad, ``mode`` (N,) 0-based rank by ascending frequency,
    ``frequency_hz`` (N,), ``damping_ratio`` (N,); ``rows`` (N,) the file's row numbers."""

    source: str
    q: _F64
    mode: NDArray[np.int64]
    frequency_hz: _F64
    damping_ratio: _F64
    rows: NDArray[np.int64]


def read_static_csv(path: str | PathLike[str], robot: _core.Scara | None = None) -> StaticData:
    """Read a static push test (see the module's docstring for the columns).

    Raises :class:`~peginsert.ConfigError` naming the file, the row and the column for a missing
    column, a column in other units, a value that is not a finite number, no data rows, or a
    pose at the elbow singularity or (when ``robot`` is given) outside its joint limits.
    """
    source, rows, table = _read(path, STATIC_COLUMNS)
    _check_poses(source, rows, table, robot)
    return StaticData(
        source,
        np.column_stack([table[c] for c in _POSE]),
        np.column_stack([table[c] for c in ("fx_n", "fy_n", "tz_nm")]),
        np.column_stack([table[c] for c in ("dx_m", "dy_m", "dpsi_rad")]),
        rows,
    )


def read_modal_csv(path: str | PathLike[str], robot: _core.Scara | None = None) -> ModalData:
    """Read a modal test (see the module's docstring for the columns); errors as
    :func:`read_static_csv`, and a mode that is not 1, 2 or 3, a frequency that is not > 0 or a
    damping ratio that is not >= 0."""
    source, rows, table = _read(path, MODAL_COLUMNS)
    _check_poses(source, rows, table, robot)
    for i, (row, m) in enumerate(zip(rows, table["mode"])):
        if m not in (1.0, 2.0, 3.0):
            raise ConfigError(f"row {row}, column mode", m, "1, 2 or 3 (the mode's rank by ascending frequency)", source)
        if not table["frequency_hz"][i] > 0:
            raise ConfigError(f"row {row}, column frequency_hz", table["frequency_hz"][i], "> 0 (Hz)", source)
        if not table["damping_ratio"][i] >= 0:
            raise ConfigError(f"row {row}, column damping_ratio", table["damping_ratio"][i], ">= 0", source)
    return ModalData(
        source,
        np.column_stack([table[c] for c in _POSE]),
        table["mode"].astype(np.int64) - 1,
        table["frequency_hz"],
        table["damping_ratio"],
        rows,
    )


def _read(path: str | PathLike[str], columns: dict[str, str]) -> tuple[str, NDArray[np.int64], dict[str, _F64]]:
    p = check_input_file(fspath(path), path)
    source = fspath(path)
    with open(p, encoding="utf-8-sig", newline="") as f:
        lines = list(csv.reader(f))
    if not lines:
        raise ConfigError("row 1", "", f"a header: {','.join(columns)}", source)
    header = [h.strip() for h in lines[0]]
    index: dict[str, int] = {}
    for name, unit in columns.items():
        if name in header:
            index[name] = header.index(name)
            continue
        stem = name.rsplit("_", 1)[0] if name not in ("mode", "damping_ratio") else name
        other = next((h for h in header if h.rsplit("_", 1)[0] == stem), None)
        if other is not None:
            raise ConfigError(f"row 1, column {other}", other, f"the column {name} ({unit}): this column is in other units", source)
        raise ConfigError(f"row 1, column {name}", None, f"a column {name} ({unit}); the header needs {','.join(columns)}", source)
    rows: list[int] = []
    values: dict[str, list[float]] = {name: [] for name in columns}
    for number, cells in enumerate(lines[1:], start=2):
        if not any(c.strip() for c in cells):
            continue  # a blank line
        rows.append(number)
        for name, unit in columns.items():
            j = index[name]
            cell = cells[j].strip() if j < len(cells) else ""
            try:
                value = float(cell)
            except ValueError:
                value = math.nan
            if not math.isfinite(value):
                raise ConfigError(f"row {number}, column {name}", cell, f"a finite number ({unit})", source)
            values[name].append(value)
    if not rows:
        raise ConfigError("row 2", None, "at least one data row under the header", source)
    return source, np.asarray(rows, dtype=np.int64), {k: np.asarray(v, dtype=float) for k, v in values.items()}


def _check_poses(source: str, rows: NDArray[np.int64], table: dict[str, _F64], robot: _core.Scara | None) -> None:
    for i, row in enumerate(rows):
        q = np.array([table[c][i] for c in _POSE])
        if abs(math.sin(q[1])) < _core.MIN_ABS_SIN_ELBOW:
            raise ConfigError(
                f"row {row}, column q2_rad", float(q[1]),
                f"|sin(q2)| >= {_core.MIN_ABS_SIN_ELBOW:g}: at q2 = 0 or pi the arm is at the elbow "
                "singularity (its Jacobian is singular) and the test does not see each joint", source,
            )  # fmt: skip
        if robot is not None:
            try:
                robot.check_pose(q)
            except ParameterError as e:
                j = e.field[e.field.find("[") + 1] if "[" in e.field else "0"
                column = _POSE[int(j)] if j.isdigit() and int(j) < 3 else "q1_rad"
                raise ConfigError(f"row {row}, column {column}", e.value, e.allowed, source) from None
