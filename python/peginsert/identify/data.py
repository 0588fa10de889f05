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

Step response, one sample per row (``STEP_COLUMNS``)::

    test,t_s,q1_rad,q2_rad,q4_rad,fx_n,fy_n,tz_nm,dx_m,dy_m,dpsi_rad

``test`` names the experiment the sample belongs to (any text: one pose, one step), ``t_s`` the
time since the step's onset (s, >= 0, increasing within a test), then the pose held by the servo
(rad, the same on every sample of a test), the applied wrench read at that sample (hand frame:
N, N, N m) and the tool's measured deflection from its rest pose (hand frame: m, m, rad). The
response model takes a step, a constant wrench from t = 0: the fitted step is the mean of the
test's wrench readings, and a reading further from it than
:attr:`~peginsert.identify.IdentifySettings.step_wrench_tolerance` (a tap, a ramp) is refused.
The measured quantity is the deflection (a dial indicator, a laser sensor, a tracker); an
accelerometer's record must be integrated to deflection first.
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
from peginsert.identify.settings import IdentifySettings

__all__ = [
    "MODAL_COLUMNS",
    "STATIC_COLUMNS",
    "STEP_COLUMNS",
    "ModalData",
    "StaticData",
    "StepData",
    "read_modal_csv",
    "read_static_csv",
    "read_step_csv",
]

_F64 = NDArray[np.float64]

#: The static push test's columns and their units.
STATIC_COLUMNS: dict[str, str] = {
    "q1_rad": "rad",
    "q2_rad": "rad",
    "q4_rad": "rad",
    "fx_n": "N",
    "fy_n": "N",
    "tz_nm": "N m",
    "dx_m": "m",
    "dy_m": "m",
    "dpsi_rad": "rad",
}
#: The modal test's columns and their units.
MODAL_COLUMNS: dict[str, str] = {
    "q1_rad": "rad",
    "q2_rad": "rad",
    "q4_rad": "rad",
    "mode": "1, 2 or 3, by ascending frequency",
    "frequency_hz": "Hz",
    "damping_ratio": "dimensionless",
}
#: The step response's columns and their units.
STEP_COLUMNS: dict[str, str] = {
    "test": "a name",
    "t_s": "s",
    "q1_rad": "rad",
    "q2_rad": "rad",
    "q4_rad": "rad",
    "fx_n": "N",
    "fy_n": "N",
    "tz_nm": "N m",
    "dx_m": "m",
    "dy_m": "m",
    "dpsi_rad": "rad",
}
_POSE = ("q1_rad", "q2_rad", "q4_rad")
_WRENCH = ("fx_n", "fy_n", "tz_nm")
_DEFLECTION = ("dx_m", "dy_m", "dpsi_rad")
_UNITLESS = ("mode", "damping_ratio", "test")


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


@dataclass(frozen=True)
class StepData:
    """A step response: ``T`` tests of ``N`` samples in all.

    Attributes
    ----------
    source : str
        The file.
    tests : tuple of str
        The tests' names, in the order they first appear, shape (T,).
    q : ndarray, shape (T, 3)
        Each test's pose (rad).
    wrench_hand : ndarray, shape (T, 3)
        Each test's step (N, N, N m), hand frame: the mean of its samples' readings.
    test_index : ndarray of int, shape (N,)
        Each sample's test (index into ``tests``).
    t_s : ndarray, shape (N,)
        Each sample's time since the step (s).
    deflection_hand : ndarray, shape (N, 3)
        The measured deflection (m, m, rad), hand frame.
    rows : ndarray of int, shape (N,)
        The file's row numbers (header = 1).
    wrench_covariance : ndarray, shape (T, 3, 3), optional
        The covariance of each test's step, the mean of its readings (the readings' covariance
        over their number): the fit adds its effect to the parameters' standard errors. None:
        the step is known exactly.
    """

    source: str
    tests: tuple[str, ...]
    q: _F64
    wrench_hand: _F64
    test_index: NDArray[np.int64]
    t_s: _F64
    deflection_hand: _F64
    rows: NDArray[np.int64]
    wrench_covariance: _F64 | None = None

    def samples(self, k: int) -> NDArray[np.int64]:
        """Indices of test ``k``'s samples, in time order."""
        return np.flatnonzero(self.test_index == k)


#: The largest deflection a servo test can show (m, m, rad): a deflection past it is a motion,
#: or a column in other units (millimetres in ``dx_m``, degrees in ``dpsi_rad``).
MAX_DEFLECTION = {"dx_m": 0.05, "dy_m": 0.05, "dpsi_rad": 0.5}


def _check_deflections(source: str, rows: NDArray[np.int64], table: dict[str, _F64]) -> None:
    for column, most in MAX_DEFLECTION.items():
        over = np.flatnonzero(np.abs(table[column]) > most)
        if over.size:
            i = int(over[0])
            unit = column.rsplit("_", 1)[1]
            raise ConfigError(
                f"row {rows[i]}, column {column}",
                float(table[column][i]),
                f"in [-{most:g}, {most:g}] ({unit}): a servo's deflection under a test load, not a motion "
                f"(a column in other units? {column} is in {unit})",
                source,
            )


def read_static_csv(path: str | PathLike[str], robot: _core.Scara | None = None) -> StaticData:
    """Read a static push test (see the module's docstring for the columns).

    Raises :class:`~peginsert.ConfigError` naming the file, the row and the column for a missing
    column, a column in other units, a value that is not a finite number, no data rows, or a
    pose at the elbow singularity or (when ``robot`` is given) outside its joint limits.
    """
    source, rows, table, _ = _read(path, STATIC_COLUMNS)
    _check_poses(source, rows, table, robot)
    _check_deflections(source, rows, table)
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
    source, rows, table, _ = _read(path, MODAL_COLUMNS)
    _check_poses(source, rows, table, robot)
    for i, (row, m) in enumerate(zip(rows, table["mode"])):
        if m not in (1.0, 2.0, 3.0):
            raise ConfigError(
                f"row {row}, column mode", float(m), "1, 2 or 3 (the mode's rank by ascending frequency)", source
            )
        if not table["frequency_hz"][i] > 0:
            raise ConfigError(f"row {row}, column frequency_hz", float(table["frequency_hz"][i]), "> 0 (Hz)", source)
        if not 0 <= table["damping_ratio"][i] < 1:
            raise ConfigError(
                f"row {row}, column damping_ratio",
                float(table["damping_ratio"][i]),
                "in [0, 1): a mode the test measures rings (a damping ratio of 1 or more has no oscillation "
                "to measure; a percentage must be divided by 100)",
                source,
            )
    return ModalData(
        source,
        np.column_stack([table[c] for c in _POSE]),
        table["mode"].astype(np.int64) - 1,
        table["frequency_hz"],
        table["damping_ratio"],
        rows,
    )


def read_step_csv(
    path: str | PathLike[str], robot: _core.Scara | None = None, settings: IdentifySettings | None = None
) -> StepData:
    """Read a step response (see the module's docstring for the columns).

    Raises :class:`~peginsert.ConfigError` naming the file, the row and the column for the errors
    of :func:`read_static_csv`, an empty ``test``, a time that is negative or not after the
    test's previous sample, a pose that changes within a test, a wrench reading that is not
    the test's step (``settings.step_wrench_tolerance``), or a test with fewer than
    ``settings.min_step_samples`` samples.
    """
    cfg = IdentifySettings() if settings is None else settings
    source, rows, table, text = _read(path, STEP_COLUMNS, text_columns=("test",))
    _check_poses(source, rows, table, robot)
    _check_deflections(source, rows, table)
    names = text["test"]
    tests: list[str] = []
    index = np.empty(rows.size, dtype=np.int64)
    for i, name in enumerate(names):
        if not name:
            raise ConfigError(
                f"row {rows[i]}, column test", name, "the name of the test (experiment) the sample belongs to", source
            )
        if name not in tests:
            tests.append(name)
        index[i] = tests.index(name)
    q = np.column_stack([table[c] for c in _POSE])
    w = np.column_stack([table[c] for c in _WRENCH])
    t = table["t_s"]
    poses = np.empty((len(tests), 3))
    steps = np.empty((len(tests), 3))
    step_cov = np.empty((len(tests), 3, 3))
    for k, name in enumerate(tests):
        idx = np.flatnonzero(index == k)
        first = int(rows[idx[0]])
        if idx.size < cfg.min_step_samples:
            raise ConfigError(
                f"rows {first}-{int(rows[idx[-1]])}, column t_s",
                int(idx.size),
                f"at least {cfg.min_step_samples} samples in test {name!r} (IdentifySettings.min_step_samples)",
                source,
            )
        for a, b in zip(idx[:-1], idx[1:]):
            if not t[b] > t[a]:
                raise ConfigError(
                    f"row {rows[b]}, column t_s",
                    float(t[b]),
                    f"> {t[a]:.9g} s, test {name!r}'s previous sample (row {rows[a]}): time increases within a test",
                    source,
                )
        if t[idx[0]] < 0:
            raise ConfigError(
                f"row {first}, column t_s", float(t[idx[0]]), ">= 0 (s): t = 0 is the step's onset", source
            )
        for j, column in enumerate(_POSE):
            off = np.flatnonzero(np.abs(q[idx, j] - q[idx[0], j]) > cfg.pose_tolerance_rad)
            if off.size:
                i = idx[off[0]]
                raise ConfigError(
                    f"row {rows[i]}, column {column}",
                    float(q[i, j]),
                    f"{float(q[idx[0], j])!r} rad, test {name!r}'s pose from row {first} (to {cfg.pose_tolerance_rad:g} rad): "
                    "one test holds one pose; give another pose another test name",
                    source,
                )
        mean = w[idx].mean(axis=0)
        tol_f = max(cfg.step_wrench_tolerance * float(np.hypot(mean[0], mean[1])), cfg.step_force_floor_n)
        tol_t = max(cfg.step_wrench_tolerance * abs(float(mean[2])), cfg.step_torque_floor_nm)
        for j, (column, tol, unit) in enumerate(zip(_WRENCH, (tol_f, tol_f, tol_t), ("N", "N", "N m"))):
            off = np.flatnonzero(np.abs(w[idx, j] - mean[j]) > tol)
            if off.size:
                i = idx[off[0]]
                raise ConfigError(
                    f"row {rows[i]}, column {column}",
                    float(w[i, j]),
                    f"{mean[j]:.6g} +- {tol:.3g} {unit}, test {name!r}'s step (the mean of its readings; "
                    "IdentifySettings.step_wrench_tolerance): the response model takes a step, a constant wrench "
                    "from t = 0, not a tap or a ramp",
                    source,
                )
        poses[k] = q[idx[0]]
        steps[k] = mean
        step_cov[k] = np.cov(w[idx].T) / idx.size
    order = np.lexsort((t, index))  # each test's samples together, in time order
    return StepData(
        source,
        tuple(tests),
        poses,
        steps,
        index[order],
        t[order],
        np.column_stack([table[c] for c in _DEFLECTION])[order],
        rows[order],
        step_cov,
    )


def _formats() -> dict[str, dict[str, str]]:
    return {"static push test": STATIC_COLUMNS, "modal test": MODAL_COLUMNS, "step response": STEP_COLUMNS}


def _read(
    path: str | PathLike[str], columns: dict[str, str], text_columns: tuple[str, ...] = ()
) -> tuple[str, NDArray[np.int64], dict[str, _F64], dict[str, list[str]]]:
    p = check_input_file(fspath(path), path)
    source = fspath(path)
    try:
        with open(p, encoding="utf-8-sig", newline="") as f:
            lines = list(csv.reader(f))
    except UnicodeDecodeError as e:
        raise ConfigError("file", source, f"UTF-8 text ({e.reason} at byte {e.start})", source) from None
    if not lines:
        raise ConfigError("row 1", "", f"a header: {','.join(columns)}", source)
    header = [h.strip() for h in lines[0]]
    index: dict[str, int] = {}
    for name, unit in columns.items():
        if name in header:
            index[name] = header.index(name)
            continue
        stem = name.rsplit("_", 1)[0] if name not in _UNITLESS else name
        other = next((h for h in header if h.rsplit("_", 1)[0] == stem), None)
        if other is not None:
            raise ConfigError(
                f"row 1, column {other}", other, f"the column {name} ({unit}): this column is in other units", source
            )
        raise ConfigError(
            f"row 1, column {name}", None, f"a column {name} ({unit}); the header needs {','.join(columns)}", source
        )
    extra = [h for h in header if h not in columns]
    if extra:
        # A column of no use here is another file's, or a typo: refused rather than ignored (a
        # step response given as static pushes read as 900 pushes).
        other = next((k for k, c in _formats().items() if c is not columns and set(header) == set(c)), None)
        hint = f": this header is a {other}'s" if other else ""
        raise ConfigError(f"row 1, column {extra[0]}", extra[0], f"only the columns {','.join(columns)}{hint}", source)
    body = lines[1:]
    numbers = [n for n, cells in enumerate(body, start=2) if "".join(cells).strip()]  # blank lines skipped
    if not numbers:
        raise ConfigError("row 2", None, "at least one data row under the header", source)
    fast = _columns_at_once(body, numbers, index, columns, text_columns)
    if fast is not None:
        return source, np.asarray(numbers, dtype=np.int64), fast[0], fast[1]
    # A bad cell somewhere: read cell by cell, to name the first.
    values: dict[str, list[float]] = {name: [] for name in columns if name not in text_columns}
    text: dict[str, list[str]] = {name: [] for name in text_columns}
    for number in numbers:
        cells = body[number - 2]
        for name, unit in columns.items():
            j = index[name]
            cell = cells[j].strip() if j < len(cells) else ""
            if name in text_columns:
                text[name].append(cell)
                continue
            try:
                value = float(cell)
            except ValueError:
                value = math.nan
            if not math.isfinite(value):
                raise ConfigError(f"row {number}, column {name}", cell, f"a finite number ({unit})", source)
            values[name].append(value)
    raise AssertionError(f"{source}: no bad cell found on the second reading")  # pragma: no cover


def _columns_at_once(
    body: list[list[str]],
    numbers: list[int],
    index: dict[str, int],
    columns: dict[str, str],
    text_columns: tuple[str, ...],
) -> tuple[dict[str, _F64], dict[str, list[str]]] | None:
    """Every column converted in one numpy call each, or None when a row is short or a cell is
    not a finite number (the caller then reads cell by cell to name it)."""
    width = max(index.values()) + 1
    rows = [body[n - 2] for n in numbers]
    if any(len(cells) < width for cells in rows):
        return None
    table = list(zip(*rows))  # the columns, as tuples of cells
    values: dict[str, _F64] = {}
    text: dict[str, list[str]] = {}
    for name in columns:
        cells = table[index[name]]
        if name in text_columns:
            text[name] = [c.strip() for c in cells]
            continue
        try:
            v = np.fromiter(map(float, cells), dtype=np.float64, count=len(cells))
        except ValueError:
            return None
        if not bool(np.all(np.isfinite(v))):
            return None
        values[name] = v
    return values, text


def _check_poses(source: str, rows: NDArray[np.int64], table: dict[str, _F64], robot: _core.Scara | None) -> None:
    q_all = np.column_stack([table[c] for c in _POSE])
    singular = np.flatnonzero(np.abs(np.sin(q_all[:, 1])) < _core.MIN_ABS_SIN_ELBOW)
    if singular.size:
        i = int(singular[0])
        raise ConfigError(
            f"row {rows[i]}, column q2_rad",
            float(q_all[i, 1]),
            f"|sin(q2)| >= {_core.MIN_ABS_SIN_ELBOW:g}: at q2 = 0 or pi the arm is at the elbow "
            "singularity (its Jacobian is singular) and the test does not see each joint",
            source,
        )
    if robot is None:
        return
    _, firsts = np.unique(q_all, axis=0, return_index=True)
    for i in np.sort(firsts):  # each pose once, in the file's order
        try:
            robot.check_pose(q_all[i])
        except ParameterError as e:
            j = e.field[e.field.find("[") + 1] if "[" in e.field else "0"
            column = _POSE[int(j)] if j.isdigit() and int(j) < 3 else "q1_rad"
            raise ConfigError(f"row {rows[i]}, column {column}", e.value, e.allowed, source) from None
