"""The census of issue 24's surfaces: the wrist sensor (``[sensor]``), the guard speed, the
adaptive step, robot paths (TOML, URDF, FIFOs, devices, directories, size caps), URDF import and
its security, identification (``peginsert identify``), the study's log-uniform tolerances,
``--what-if``, ``--analyze`` and ``--resume``, the margins, and the output files (``--force``,
the umask, an output that is an input).

The style of :mod:`test_bad_inputs` (whose helpers this file imports): tables of cases, one
parametrised test each. A case asserts the documented exit code (0 ok, 1 no safe plan, 2 bad
input, 3 a file could not be read or written), the field, option or file as the user wrote it
(``sensor.threshold_n``, ``--write``, ``row 2, column mode``), one error line without a
traceback, plain numbers (no ``np.float64(...)``), and that nothing was written or overwritten.

``found`` records what the code the issue was filed on (commit a144bb0) did with the input, in
the issue's classes: GOOD, a clear answer (the case passes there too: the security cases and
regression guards); POOR, the right refusal with an unclear message (an internal name, a numpy
repr, a raw traceback, a broken URDF read leniently) or a value accepted silently; BAD, a file
overwritten or lost, an input read forever, unbounded work, one-sided margins, log-uniform
samples all at one bound, or identification's false precision. On a144bb0 the 139 POOR and BAD
cases fail and the 109 GOOD ones pass (248 in all). When the census was written, 30 of them
were still answered badly (strict xfails); each was then fixed, by its mechanism, and passes. Nothing here plans a motion
except the margins' one nominal plan (conftest's cache, once per worker); inputs that would hang
are FIFOs fed by a thread (the old code reads them and ends), and ``/dev/zero`` is read only in
a child process with a deadline.
"""

from __future__ import annotations

import json
import math
import os
import shutil
import stat
import subprocess
import sys
import threading
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import tomli_w
from test_bad_inputs import (
    BAD,
    FAST_PLAN,
    GOOD,
    POOR,
    SMALL_STUDY,
    Extra,
    Run,
    _params,
    _study,
    _study_text,
    census,
    error_line,
    expect_refusal,
    planned,
    run_cli,
    scenario_doc,
    set_key,
    study_doc,
)

import peginsert as pg

__all__ = ["planned"]  # the fixture, imported for this module's tests

#: The scenario's robot, the prior of identification.
PRIOR = pg.Scara.adept_one()
#: Poses (rad) away from the elbow singularity, and pushes (N, N, N m) at each.
POSES = np.radians([[0.0, 90.0, -90.0], [30.0, 60.0, 0.0], [-20.0, 120.0, 45.0], [10.0, -75.0, 20.0]])
PUSHES = np.array([[50.0, 0.0, 0.0], [0.0, 50.0, 0.0], [0.0, 0.0, 2.0], [30.0, -30.0, 1.0]])
STATIC_HEADER = "q1_rad,q2_rad,q4_rad,fx_n,fy_n,tz_nm,dx_m,dy_m,dpsi_rad"
MODAL_HEADER = "q1_rad,q2_rad,q4_rad,mode,frequency_hz,damping_ratio"
STEP_HEADER = "test,t_s,q1_rad,q2_rad,q4_rad,fx_n,fy_n,tz_nm,dx_m,dy_m,dpsi_rad"
#: The servo gains a URDF needs beside it (inline in the scenario's robot table).
SERVO = {"servo_stiffness": [2.0e4, 8.0e3, 300.0], "servo_damping": [100.0, 35.0, 1.0]}
#: What a file outside the inputs holds: no answer may contain it.
SECRET = "SECRET-1f6e2b"


# -- files that would hang: a FIFO fed by a thread ----------------------------------------------

_FEEDERS: list[tuple[Path, threading.Thread]] = []


def fifo(path: Path, content: bytes = b"not = = TOML\n") -> Path:
    """A FIFO at ``path`` whose writer (a thread) gives ``content`` to the first reader: code
    that reads it ends (the old code read FIFOs) instead of waiting forever."""
    os.mkfifo(path)

    def feed() -> None:
        try:
            with open(path, "wb") as f:
                f.write(content)
        except OSError:
            pass

    t = threading.Thread(target=feed, daemon=True)
    t.start()
    _FEEDERS.append((path, t))
    return path


@pytest.fixture(autouse=True)
def _release_fifos() -> Iterator[None]:
    """After each test, a FIFO nobody read is opened without blocking, so its writer ends."""
    yield
    while _FEEDERS:
        path, t = _FEEDERS.pop()
        try:
            fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK)
        except OSError:
            continue
        t.join(5)
        os.close(fd)


def sparse(path: Path, size: int) -> Path:
    """A file of ``size`` NUL bytes that takes no disk."""
    with open(path, "wb") as f:
        f.truncate(size)
    return path


def snapshot(d: Path) -> dict[str, tuple[int, int, int]]:
    """Every regular file under ``d``: its size, modification time and mode."""
    out = {}
    for p in sorted(d.rglob("*")):
        if p.is_file() and not p.is_symlink():
            s = p.stat()
            out[str(p.relative_to(d))] = (s.st_size, s.st_mtime_ns, s.st_mode)
    return out


def plain(text: str) -> None:
    """No numpy repr, no Python exception's repr and no traceback in ``text``."""
    assert "np.float64" not in text and "np.int64" not in text and "array(" not in text, text
    assert "Traceback" not in text and "Error:" not in text.replace(": error: ", ": "), text


# -- the cases -----------------------------------------------------------------------------------


@dataclass(frozen=True)
class Case:
    """``peginsert ARGV``, the argv made by ``setup(tmp)`` (which writes the case's files).

    ``code`` 2 or 3: one error line holding every needle (``{tmp}`` the case's directory),
    nothing on stdout, no file under ``{tmp}`` created, changed or removed, nothing planned.
    ``code`` 0 or 1: that code, no traceback, every needle in stdout + stderr, then ``check``."""

    id: str
    setup: Callable[[Path], Sequence[str | Path]]
    code: int
    needles: tuple[str, ...]
    found: str = GOOD
    xfail: str | None = None
    check: Callable[[Path, Run], None] | None = None


def case(id: str, setup: Callable[[Path], Sequence[str | Path]], code: int, *needles: str, **kw: Any) -> Case:
    return Case(id, setup, code, needles, **kw)


def _run_case(c: Case, tmp: Path, capsys: pytest.CaptureFixture[str], planned: list[Any]) -> Run:
    argv = c.setup(tmp)
    before = snapshot(tmp)
    run = run_cli(capsys, argv)
    needles = [n.replace("{tmp}", str(tmp)) for n in c.needles]
    if c.code in (2, 3):
        line = expect_refusal(run, c.code, *needles)
        plain(line)
        assert run.out == "", run.out
        assert snapshot(tmp) == before, "a file was written, changed or removed"
        assert planned == []
    else:
        assert "Traceback" not in run.err and "PanicException" not in run.err, run.err
        assert run.code == c.code, (run.code, run.err)
        for n in needles:
            assert n in run.out + run.err, (n, run.out, run.err)
    if c.check is not None:
        c.check(tmp, run)
    return run


# -- 1. the scenario's sensor, guard speed and adaptive step -------------------------------------


def scenario_file(where: Path, name: str = "scenario.toml", **sets: Any) -> Path:
    """The default scenario with ``sets`` (dotted keys, ``__`` for the dot)."""
    doc = scenario_doc()
    for key, value in sets.items():
        set_key(doc, key.replace("__", "."), value)
    path = where / name
    path.write_text(tomli_w.dumps(doc), encoding="utf-8")
    return path


WRIST: dict[str, Any] = {"kind": "wrist"}


def sc(id: str, field: str, detail: str = "", **kw: Any) -> Case:
    """``plan --config scenario.toml`` with the keys ``sets`` set: refused naming ``field``."""
    sets = kw.pop("sets")

    def setup(tmp: Path) -> list[str | Path]:
        return ["plan", "--config", scenario_file(tmp, **sets), *FAST_PLAN]

    return case(id, setup, 2, f"scenario.toml: {field} = ", detail, **kw)


@dataclass(frozen=True)
class LoadCase:
    """``Scenario.from_toml`` of the default scenario with ``sets``: a ConfigError or
    ParameterError naming ``field`` and the file (inputs whose command-line run would plan for
    seconds or hang, so only read here)."""

    id: str
    sets: dict[str, Any]
    field: str
    detail: str = ""
    found: str = GOOD
    xfail: str | None = None


SCENARIO_CASES: list[Case] = [
    # [sensor]
    sc("sensor.kind='Wrist'", "sensor.kind", "wrist", sets={"sensor": {"kind": "Wrist"}}),
    sc("sensor.kind=''", "sensor.kind", sets={"sensor": {"kind": ""}}),
    sc("sensor.kind=['wrist']", "sensor.kind", sets={"sensor": {"kind": ["wrist"]}}),
    sc("sensor='wrist'", "sensor", sets={"sensor": "wrist"}),
    sc("sensor.noise_n=nan", "sensor.noise_n", sets={"sensor": {**WRIST, "noise_n": math.nan}}),
    sc("sensor.noise_n='0.1'", "sensor.noise_n", sets={"sensor": {**WRIST, "noise_n": "0.1"}}),
    sc("sensor.noise_n=-0.1", "sensor.noise_n", sets={"sensor": {**WRIST, "noise_n": -0.1}}),
    sc("sensor.threshold_n=-5", "sensor.threshold_n", sets={"sensor": {**WRIST, "threshold_n": -5.0}}),
    sc("sensor.threshold_n=inf", "sensor.threshold_n", sets={"sensor": {**WRIST, "threshold_n": math.inf}}),
    sc("sensor.threshold_n=0", "sensor.threshold_n", sets={"sensor": {**WRIST, "threshold_n": 0.0}}),
    sc("sensor.sample_period=0", "sensor.sample_period", sets={"sensor": {**WRIST, "sample_period": 0.0}}),
    sc("sensor.sample_period=-1e-3", "sensor.sample_period", sets={"sensor": {**WRIST, "sample_period": -1e-3}}),
    sc("sensor.sample_period=nan", "sensor.sample_period", sets={"sensor": {**WRIST, "sample_period": math.nan}}),
    sc("sensor.measure='torque'", "sensor.measure", sets={"sensor": {**WRIST, "measure": "torque"}}),
    sc("sensor.gain (unknown key)", "sensor.gain", sets={"sensor": {**WRIST, "gain": 1.0}}),
    sc(
        "sensor.noise_n without kind",
        "sensor.noise_n",
        'kind = "none"',
        sets={"sensor": {"noise_n": 0.1}},
    ),
    # [motion] guard_speed, with a sensor
    sc("guard_speed=0", "motion.guard_speed", sets={"sensor": WRIST, "motion.guard_speed": 0.0}),
    sc("guard_speed=nan", "motion.guard_speed", sets={"sensor": WRIST, "motion.guard_speed": math.nan}),
    sc("guard_speed=inf", "motion.guard_speed", sets={"sensor": WRIST, "motion.guard_speed": math.inf}),
    sc("guard_speed='fast'", "motion.guard_speed", sets={"sensor": WRIST, "motion.guard_speed": "fast"}),
    sc("guard_speed=true", "motion.guard_speed", sets={"sensor": WRIST, "motion.guard_speed": True}),
    sc("guard_speed=10 (above full speed)", "motion.guard_speed", sets={"sensor": WRIST, "motion.guard_speed": 10.0}),
    sc("guard_speed=-1e-3", "motion.guard_speed", sets={"sensor": WRIST, "motion.guard_speed": -1e-3}),
    # A threshold far above the force limit can never see a touch in time: an outcome, not a
    # malformed file (the feasibility check says why, exit 1, before any simulation).
    case(
        "sensor.threshold_n=1e308",
        lambda tmp: ["plan", "--config", scenario_file(tmp, sensor={**WRIST, "threshold_n": 1e308}), *FAST_PLAN],
        1,
        "is not under the force limit 100 N",
    ),
    # Accepted silently: without a [sensor] no motion is guarded, the key had no effect. A
    # scenario may hold one (a study's [sensor] uses it): plan refuses it before any work.
    sc(
        "guard_speed=0.01 without a sensor",
        "motion.guard_speed",
        "sensor",
        sets={"motion.guard_speed": 0.01},
        found=POOR,
    ),
    sc(
        "guard_speed=1e-6 without a sensor",
        "motion.guard_speed",
        "sensor",
        sets={"motion.guard_speed": 1e-6},
        found=POOR,
    ),
    # [simulation]: the adaptive step's tolerances
    sc(
        "integrator='RK4-adaptive'",
        "simulation.integrator",
        "rk4-adaptive",
        sets={"simulation.integrator": "RK4-adaptive"},
    ),
    sc(
        "rtol=0 (adaptive)",
        "simulation.rtol",
        sets={"simulation.integrator": "rk4-adaptive", "simulation.rtol": 0.0},
    ),
    sc(
        "rtol=nan (adaptive)",
        "simulation.rtol",
        sets={"simulation.integrator": "rk4-adaptive", "simulation.rtol": math.nan},
    ),
    sc(
        "atol=-1 (adaptive)",
        "simulation.atol",
        sets={"simulation.integrator": "rk4-adaptive", "simulation.atol": -1.0},
    ),
    sc(
        "force_tol=0 (adaptive)",
        "simulation.force_tol",
        sets={"simulation.integrator": "rk4-adaptive", "simulation.force_tol": 0.0},
    ),
    sc("atol with rk4", "simulation.atol", 'integrator = "rk4"', sets={"simulation.atol": 1e-8}),
    sc(
        "rtol='1e-4' (adaptive)",
        "simulation.rtol",
        sets={"simulation.integrator": "rk4-adaptive", "simulation.rtol": "1e-4"},
    ),
    # the contact the margins scan
    sc("contact.damping=nan", "contact.damping", sets={"contact.damping": math.nan}),
    sc("contact.stiffness=-1e7", "contact.stiffness", sets={"contact.stiffness": -1e7}),
]

LOAD_CASES: list[LoadCase] = [
    # Unbounded work: at 1 um/s the guarded descent of the 5 mm standoff takes 5000 s of
    # simulated time; the plan ran for minutes (census: BAD).
    LoadCase(
        "guard_speed=1e-6 (with a sensor)",
        {"sensor": WRIST, "motion.guard_speed": 1e-6},
        "motion.guard_speed",
        found=BAD,
    ),
    LoadCase(
        "guard_speed=1e-300 (with a sensor)",
        {"sensor": WRIST, "motion.guard_speed": 1e-300},
        "motion.guard_speed",
        found=BAD,
    ),
    # A contact 1e-300 N/m is no contact at all: the peg passes through the hole's walls; it
    # was planned SAFE (census: POOR).
    LoadCase(
        "contact.stiffness=1e-300",
        {"contact.stiffness": 1e-300},
        "contact.stiffness",
        found=POOR,
    ),
    LoadCase(
        "contact.stiffness=1e-6",
        {"contact.stiffness": 1e-6},
        "contact.stiffness",
        found=POOR,
    ),
    LoadCase("sensor.sample_period=1.0", {"sensor": {**WRIST, "sample_period": 1.0}}, "sensor.sample_period"),
]


@pytest.mark.parametrize("c", _params(SCENARIO_CASES))
def test_a_bad_sensor_guard_or_step_key_is_refused_naming_it(
    c: Case, tmp_path: Path, capsys: pytest.CaptureFixture[str], planned: list[Any]
) -> None:
    _run_case(c, tmp_path, capsys, planned)


@pytest.mark.parametrize("c", _params(LOAD_CASES))
def test_a_scenario_that_would_plan_for_nothing_is_refused_on_reading(c: LoadCase, tmp_path: Path) -> None:
    from peginsert.scenario import Scenario

    path = scenario_file(tmp_path, **c.sets)
    with pytest.raises((pg.ParameterError, pg.ConfigError)) as info:
        Scenario.from_toml(path)
    e = info.value
    assert e.field == c.field and e.source is not None and "scenario.toml" in e.source, str(e)
    assert c.detail in str(e), str(e)
    plain(str(e))


# -- 2. robot paths and the files a command reads -----------------------------------------------

#: The largest TOML input (bytes) and URDF.
MAX_TOML = 64 * 2**20
MAX_URDF = 16 * 2**20


def _robot_toml(tmp: Path) -> Path:
    path = tmp / "robot.toml"
    path.write_text(PRIOR.to_toml(), encoding="utf-8")
    return path


def with_robot(make: Callable[[Path], str | Path | dict[str, Any]]) -> Callable[[Path], list[str | Path]]:
    """``plan --config scenario.toml`` whose ``robot`` is ``make(tmp)`` (a path or a table)."""

    def setup(tmp: Path) -> list[str | Path]:
        robot = make(tmp)
        return [
            "plan",
            "--config",
            scenario_file(tmp, robot=robot if isinstance(robot, dict) else str(robot)),
            *FAST_PLAN,
        ]

    return setup


def with_study_scenario(make: Callable[[Path], str | Path]) -> Callable[[Path], list[str | Path]]:
    """``study --config study.toml`` whose ``[study] scenario`` is ``make(tmp)``."""

    def setup(tmp: Path) -> list[str | Path]:
        doc = study_doc()
        doc["study"]["scenario"] = str(make(tmp))
        path = tmp / "study.toml"
        path.write_text(tomli_w.dumps(doc), encoding="utf-8")
        return ["study", "--config", path, *SMALL_STUDY]

    return setup


def _symlink(target: str | Callable[[Path], Path], name: str = "link.toml") -> Callable[[Path], Path]:
    def make(tmp: Path) -> Path:
        link = tmp / name
        link.symlink_to(target(tmp) if callable(target) else target)
        return link

    return make


def _urdf_table(urdf: Callable[[Path], str | Path], servo: Callable[[Path], str | Path] | None = None) -> Any:
    def make(tmp: Path) -> dict[str, Any]:
        return {"urdf": str(urdf(tmp)), "servo": SERVO if servo is None else str(servo(tmp))}

    return make


def _good_urdf(tmp: Path, name: str = "arm.urdf") -> Path:
    from test_urdf import scara_urdf

    return scara_urdf(tmp / name)


def _static_csv(tmp: Path, name: str = "push.csv") -> Path:
    return write_csv(tmp / name, STATIC_HEADER, static_rows())


def identify_with(**files: Callable[[Path], str | Path]) -> Callable[[Path], list[str | Path]]:
    """``peginsert identify`` with ``--static push.csv`` and the options ``files`` (an option
    with ``_`` for ``-``, its value made in the case's directory)."""

    def setup(tmp: Path) -> list[str | Path]:
        argv: list[str | Path] = ["identify"]
        if "static" not in files:
            argv += ["--static", _static_csv(tmp)]
        for flag, make in files.items():
            argv += [f"--{flag.replace('_', '-')}", make(tmp)]
        return argv

    return setup


_FIFO = lambda name: lambda tmp: fifo(tmp / name)  # noqa: E731
_BIG = lambda name, size=MAX_TOML + 1: lambda tmp: sparse(tmp / name, size)  # noqa: E731
_DIR = lambda name: lambda tmp: (tmp / name).mkdir() or tmp / name  # noqa: E731
_NULL: Callable[[Path], str] = lambda tmp: "/dev/null"  # noqa: E731

#: The scenario's robot table checks its paths as existing files first: a FIFO, a device or a
#: directory there is refused, unread, but as if it were missing.
_AS_MISSING = "refused as 'expected an existing file (looked for PATH)': the file exists, it is not a regular one"

PATH_CASES: list[Case] = [
    # robot = "FILE.toml" in a scenario
    case(
        "robot = /dev/null", with_robot(_NULL), 2, "<file> = '/dev/null'", "a robot file (this is a device)", found=POOR
    ),
    case("robot = a FIFO", with_robot(_FIFO("robot.toml")), 2, "{tmp}/robot.toml", "this is a FIFO", found=BAD),
    case("robot = a directory", with_robot(_DIR("robot.d")), 2, "{tmp}/robot.d", "this is a directory"),
    case(
        "robot = a file over the size cap",
        with_robot(_BIG("robot.toml")),
        2,
        "{tmp}/robot.toml",
        f"at most {MAX_TOML} bytes",
        found=POOR,
    ),
    case(
        "robot = a link to /dev/null",
        with_robot(_symlink("/dev/null")),
        2,
        "{tmp}/link.toml",
        "this is a device",
        found=POOR,
    ),
    case(
        "robot = a link to a FIFO",
        with_robot(_symlink(lambda tmp: fifo(tmp / "pipe"))),
        2,
        "{tmp}/link.toml",
        "this is a FIFO",
        found=BAD,
    ),
    # robot = { urdf = ..., servo = ... }
    case(
        "robot.urdf = /dev/null",
        with_robot(_urdf_table(_NULL)),
        2,
        "/dev/null",
        "a device",
        found=POOR,
    ),  # fmt: skip
    case(
        "robot.urdf = a FIFO",
        with_robot(_urdf_table(_FIFO("arm.urdf"))),
        2,
        "{tmp}/arm.urdf",
        "a FIFO",
        found=BAD,
    ),  # fmt: skip
    case(
        "robot.urdf = a directory",
        with_robot(_urdf_table(_DIR("arm.urdf"))),
        2,
        "{tmp}/arm.urdf",
        "a directory",
        found=POOR,
    ),  # fmt: skip
    case(
        "robot.urdf over the size cap",
        with_robot(_urdf_table(_BIG("arm.urdf", MAX_URDF + 1))),
        2,
        "{tmp}/arm.urdf",
        "at most 16 MiB",
        found=POOR,
    ),
    case(
        "robot.servo = /dev/null",
        with_robot(_urdf_table(_good_urdf, _NULL)),
        2,
        "/dev/null",
        "a device",
        found=POOR,
    ),  # fmt: skip
    case(
        "robot.servo = a FIFO",
        with_robot(_urdf_table(_good_urdf, _FIFO("gains.toml"))),
        2,
        "{tmp}/gains.toml",
        "a FIFO",
        found=BAD,
    ),
    case(
        "robot.servo over the size cap",
        with_robot(_urdf_table(_good_urdf, _BIG("gains.toml"))),
        2,
        "{tmp}/gains.toml",
        f"at most {MAX_TOML} bytes",
        found=POOR,
    ),
    # [study] scenario = ...
    case(
        "study.scenario = a FIFO",
        with_study_scenario(_FIFO("scenario.toml")),
        2,
        "study.scenario = ",
        "FIFO",
        found=BAD,
    ),
    case(
        "study.scenario over the size cap",
        with_study_scenario(_BIG("scenario.toml")),
        2,
        "{tmp}/scenario.toml",
        f"at most {MAX_TOML} bytes",
        found=POOR,
    ),
    case("study.scenario = a directory", with_study_scenario(_DIR("sc.d")), 2, "study.scenario = ", "sc.d"),
    # the command line's input files
    case(
        "plan --config over the size cap",
        lambda t: ["plan", "--config", sparse(t / "s.toml", MAX_TOML + 1), *FAST_PLAN],
        2,
        "{tmp}/s.toml",
        f"at most {MAX_TOML} bytes",
        found=POOR,
    ),  # fmt: skip
    case(
        "study --config over the size cap",
        lambda t: ["study", "--config", sparse(t / "s.toml", MAX_TOML + 1), *SMALL_STUDY],
        2,
        "{tmp}/s.toml",
        f"at most {MAX_TOML} bytes",
        found=POOR,
    ),  # fmt: skip
    case(
        "study --config /dev/null",
        lambda t: ["study", "--config", "/dev/null", *SMALL_STUDY],
        2,
        "--config = '/dev/null'",
        "a device",
        found=POOR,
    ),  # fmt: skip
    case(
        "study --config a FIFO",
        lambda t: ["study", "--config", fifo(t / "s.toml"), *SMALL_STUDY],
        2,
        "--config = ",
        "a FIFO",
    ),  # fmt: skip
    case(
        "plan --config a link to /dev/null",
        lambda t: ["plan", "--config", _symlink("/dev/null")(t), *FAST_PLAN],
        2,
        "--config = ",
        "a device",
        found=POOR,
    ),  # fmt: skip
    case(
        "response --robot /dev/null",
        lambda t: ["response", "--robot", "/dev/null"],
        2,
        "--robot = '/dev/null'",
        "a device",
        found=POOR,
    ),  # fmt: skip
    case("response --robot a FIFO", lambda t: ["response", "--robot", fifo(t / "r.toml")], 2, "--robot = ", "a FIFO"),
    case(
        "response --robot over the size cap",
        lambda t: ["response", "--robot", sparse(t / "r.toml", MAX_TOML + 1)],
        2,
        "{tmp}/r.toml",
        f"at most {MAX_TOML} bytes",
        found=POOR,
    ),  # fmt: skip
    case("identify --robot /dev/null", identify_with(robot=_NULL), 2, "--robot = '/dev/null'", "a device", found=POOR),
    case("identify --robot a FIFO", identify_with(robot=_FIFO("r.toml")), 2, "--robot = ", "a FIFO"),
    case(
        "identify --robot over the size cap",
        identify_with(robot=_BIG("r.toml")),
        2,
        "{tmp}/r.toml",
        f"at most {MAX_TOML} bytes",
        found=POOR,
    ),  # fmt: skip
    case(
        "identify --static /dev/null", identify_with(static=_NULL), 2, "--static = '/dev/null'", "a device", found=POOR
    ),
    case("identify --modal a FIFO", identify_with(modal=_FIFO("m.csv")), 2, "--modal = ", "a FIFO"),
    case("identify --step a directory", identify_with(step=_DIR("steps")), 2, "--step = ", "a directory"),
    case(
        "identify --static a link to /dev/null",
        identify_with(static=_symlink("/dev/null", "p.csv")),
        2,
        "--static = ",
        "a device",
        found=POOR,
    ),  # fmt: skip
]


@pytest.mark.parametrize("c", _params(PATH_CASES))
def test_an_input_that_is_not_a_regular_file_is_refused_not_read(
    c: Case, tmp_path: Path, capsys: pytest.CaptureFixture[str], planned: list[Any]
) -> None:
    _run_case(c, tmp_path, capsys, planned)


def test_robot_dev_zero_is_refused_at_once_in_a_process_with_a_deadline(tmp_path: Path) -> None:
    """``robot = "/dev/zero"``: read forever (and into all memory) before (census: BAD). In a
    child process with a deadline and a memory cap, so that the old code ends too."""
    path = scenario_file(tmp_path, robot="/dev/zero")
    code = (
        "import resource, sys\n"
        "resource.setrlimit(resource.RLIMIT_AS, (2 << 30, 2 << 30))\n"
        "from peginsert.cli import main\n"
        f"sys.exit(main(['plan', '--config', {str(path)!r}, '--no-baseline', '--no-progress']))\n"
    )
    try:
        out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=30)
    except subprocess.TimeoutExpired:  # pragma: no cover - the defect
        pytest.fail("robot = /dev/zero was read for 30 s")
    assert out.returncode == 2, out.stderr
    line = error_line(Run(out.returncode, out.stdout, out.stderr))
    assert "/dev/zero" in line and "this is a device" in line, line


# -- 3. URDF import ----------------------------------------------------------------------------


def urdf_edit(edit: Callable[[str], str], found: str = BAD) -> Callable[[Path], list[str | Path]]:
    """``plan`` of a scenario whose robot is the test arm's URDF edited by ``edit``."""

    def setup(tmp: Path) -> list[str | Path]:
        good = _good_urdf(tmp).read_text()
        (tmp / "arm.urdf").write_text(edit(good))
        return with_robot(lambda t: {"urdf": "arm.urdf", "servo": SERVO})(tmp)

    return setup


def _once(old: str, new: str) -> Callable[[str], str]:
    def edit(text: str) -> str:
        assert old in text, old
        return text.replace(old, new, 1)

    return edit


def urdf(id: str, edit: Callable[[str], str], *needles: str, **kw: Any) -> Case:
    return case(f"urdf: {id}", urdf_edit(edit), 2, "{tmp}/arm.urdf: ", *needles, **kw)


URDF_CASES: list[Case] = [
    urdf("NaN origin", _once('xyz="0.1 0.2 0.3"', 'xyz="nan 0.2 0.3"'), "xyz as 3 finite numbers", found=POOR),
    urdf("inf rpy", _once('rpy="0 0 0"/><axis', 'rpy="0 0 inf"/><axis'), "rpy as 3 finite numbers", found=POOR),
    urdf("an inertia that is not a number", _once('izz="0.4"', 'izz="abc"'), "izz", "a finite number", found=POOR),
    urdf("a NaN mass", _once('<mass value="6.0"/>', '<mass value="nan"/>'), "value as a finite number", found=POOR),
    urdf("an empty mass", _once('<mass value="6.0"/>', '<mass value=""/>'), "<mass> without value", found=POOR),
    urdf("a limit that is not a number", _once('lower="-2.0"', 'lower="low"'), "lower as a finite number", found=POOR),
    urdf(
        "an axis of two numbers",
        _once('<axis xyz="0 0 1"/>', '<axis xyz="0 0"/>'),
        "xyz as 3 finite numbers",
        found=POOR,
    ),  # fmt: skip
    urdf("a link without a name", _once('<link name="upper_arm">', "<link>"), "<link> without name", found=POOR),
    urdf("a joint without its child", _once('<child link="upper_arm"/>', ""), "without <child>", found=POOR),
    urdf("two root elements", lambda t: t + '<robot name="other"/>\n', "Extra content", found=POOR),
    urdf(
        "a DOCTYPE without entities",
        _once('<?xml version="1.0"?>', '<?xml version="1.0"?>\n<!DOCTYPE robot>'),
        "without a DOCTYPE",
        found=POOR,
    ),  # fmt: skip
    urdf("TOML in a .urdf", lambda t: PRIOR.to_toml(), "well-formed XML", found=POOR),
    urdf("only a comment", lambda t: "<!-- nothing here -->\n", "well-formed XML", found=POOR),
    urdf(
        "an <sdf> root",
        lambda t: t.replace("<robot ", "<sdf ").replace("</robot>", "</sdf>"),
        "a <robot> root element",
        found=POOR,
    ),
    urdf("cut mid-tag", lambda t: t[: t.index("<joint") + 12], "well-formed XML", found=POOR),
    urdf("a stray '<<'", _once('<link name="forearm">', '<<link name="forearm">'), "well-formed XML", found=POOR),
    urdf("an '&' in a name", _once('<robot name="test_scara">', '<robot name="a & b">'), "well-formed XML", found=POOR),
    urdf("a mismatched closing tag", _once("</robot>", "</robt>"), "well-formed XML", found=POOR),
    urdf(
        "an attribute without quotes", _once('<mass value="6.0"/>', "<mass value=6.0/>"), "well-formed XML", found=POOR
    ),  # fmt: skip
    urdf(
        "a duplicate attribute",
        _once('<mass value="6.0"/>', '<mass value="6.0" value="7.0"/>'),
        "well-formed XML",
        found=POOR,
    ),  # fmt: skip
    urdf(
        "an unclosed comment", _once('<link name="tool0"/>', '<link name="tool0"/><!-- '), "well-formed XML", found=POOR
    ),  # fmt: skip
    urdf(
        "a control character",
        _once('<robot name="test_scara">', '<robot name="test\x01scara">'),
        "well-formed XML",
        found=POOR,
    ),  # fmt: skip
    urdf(
        "an inertial origin of NaN",
        _once('<inertial><origin xyz="0.22', '<inertial><origin xyz="nan'),
        "xyz as 3 finite numbers",
        found=POOR,
    ),  # fmt: skip
    urdf(
        "an origin of 1e400", _once('xyz="0.1 0.2 0.3"', 'xyz="1e400 0.2 0.3"'), "xyz as 3 finite numbers", found=POOR
    ),  # fmt: skip
    urdf("an inertia of inf", _once('izz="0.4"', 'izz="inf"'), "izz as a finite number", found=POOR),
]


@pytest.mark.parametrize("c", _params(URDF_CASES))
def test_a_broken_urdf_in_a_scenario_is_refused_naming_its_line(
    c: Case, tmp_path: Path, capsys: pytest.CaptureFixture[str], planned: list[Any]
) -> None:
    _run_case(c, tmp_path, capsys, planned)


# -- 3b. URDF security: nothing outside the file is read, fetched or expanded --------------------

_OPENED: list[str] | None = None


def _audit(event: str, args: tuple[Any, ...]) -> None:
    if _OPENED is not None and event == "open" and args and isinstance(args[0], (str, bytes, os.PathLike)):
        _OPENED.append(os.fsdecode(args[0]))


_HOOKED = False


def _opened_during(call: Callable[[], Any]) -> tuple[list[str], Any]:
    """The files Python opened during ``call()`` (an audit hook), and what it returned or raised."""
    global _OPENED, _HOOKED
    if not _HOOKED:
        sys.addaudithook(_audit)
        _HOOKED = True
    _OPENED = []
    try:
        result: Any = call()
    except Exception as e:  # noqa: BLE001 - the answer is checked by the caller
        result = e
    finally:
        opened, _OPENED = _OPENED, None
    return opened, result


def _doctype(decl: str, name: str = "test_scara") -> Callable[[str, Path], str]:
    def edit(text: str, tmp: Path) -> str:
        text = text.replace('<?xml version="1.0"?>', '<?xml version="1.0"?>\n' + decl.replace("{tmp}", str(tmp)), 1)
        return text.replace('<robot name="test_scara">', f'<robot name="{name}">', 1)

    return edit


def _in_tool(element: str) -> Callable[[str, Path], str]:
    def edit(text: str, tmp: Path) -> str:
        return text.replace(
            '<link name="tool0"/>', f'<link name="tool0">{element.replace("{tmp}", str(tmp))}</link>', 1
        )

    return edit


def _mesh(filename: str) -> Callable[[str, Path], str]:
    return _in_tool(f'<visual><geometry><mesh filename="{filename}"/></geometry></visual>')


_LAUGHS = (
    '<!DOCTYPE robot [<!ENTITY l0 "lol">'
    + "".join(f'<!ENTITY l{i} "{f"&l{i - 1};" * 10}">' for i in range(1, 10))
    + "]>"
)


@dataclass(frozen=True)
class SecurityCase:
    id: str
    edit: Callable[[str, Path], str]
    found: str = GOOD
    xfail: str | None = None


SECURITY_CASES: list[SecurityCase] = [
    SecurityCase(
        "XXE: a file entity", _doctype('<!DOCTYPE robot [<!ENTITY x SYSTEM "file://{tmp}/secret.txt">]>', "&x;")
    ),
    SecurityCase("XXE: a relative file entity", _doctype('<!DOCTYPE robot [<!ENTITY x SYSTEM "secret.txt">]>', "&x;")),
    SecurityCase(
        "XXE: a parameter entity",
        _doctype('<!DOCTYPE robot [<!ENTITY % p SYSTEM "file://{tmp}/evil.dtd"> %p;]>', "&x;"),
    ),
    SecurityCase(
        "XXE: an http entity", _doctype('<!DOCTYPE robot [<!ENTITY x SYSTEM "http://127.0.0.1:9/x">]>', "&x;")
    ),
    SecurityCase("billion laughs", _doctype(_LAUGHS, "&l9;")),
    SecurityCase("an external DTD file", _doctype('<!DOCTYPE robot SYSTEM "file://{tmp}/evil.dtd">', "&x;")),
    SecurityCase("an external DTD over http", _doctype('<!DOCTYPE robot SYSTEM "http://127.0.0.1:9/evil.dtd">')),
    SecurityCase(
        "XInclude of a text file",
        _in_tool('<xi:include xmlns:xi="http://www.w3.org/2001/XInclude" href="{tmp}/secret.txt" parse="text"/>'),
    ),
    SecurityCase(
        "XInclude of an XML file",
        _in_tool('<xi:include xmlns:xi="http://www.w3.org/2001/XInclude" href="{tmp}/evil.dtd"/>'),
    ),
    SecurityCase("a mesh outside the directory", _mesh("../../secret.stl")),
    SecurityCase("a mesh by absolute path", _mesh("{tmp}/secret.stl")),
    SecurityCase("a mesh by file:// URL", _mesh("file://{tmp}/secret.stl")),
    SecurityCase("a mesh by package:// URL", _mesh("package://secret/secret.stl")),
    SecurityCase("a mesh over http", _mesh("http://127.0.0.1:9/secret.stl")),
    SecurityCase(
        "a collision mesh outside",
        _in_tool('<collision><geometry><mesh filename="{tmp}/secret.stl"/></geometry></collision>'),
    ),
]


@pytest.mark.parametrize("c", _params(SECURITY_CASES))
def test_a_urdf_reads_fetches_and_expands_nothing_outside_itself(c: SecurityCase, tmp_path: Path) -> None:
    """The robot comes from the URDF's own elements: an entity, a DTD, an XInclude or a mesh is
    refused or ignored, never read (the secret appears in no answer and Python opened none of
    the files it names), in bounded time and memory."""
    from peginsert.urdf import robot_from_urdf

    (tmp_path / "secret.txt").write_text(SECRET)
    (tmp_path / "secret.stl").write_text(f"solid {SECRET}\nendsolid\n")
    (tmp_path / "evil.dtd").write_text(f'<!ENTITY x "{SECRET}">\n')
    d = tmp_path / "robots" / "arm"
    d.mkdir(parents=True)
    path = _good_urdf(d)
    path.write_text(c.edit(path.read_text(), tmp_path))
    opened, result = _opened_during(lambda: robot_from_urdf(path, SERVO))
    assert not any(name.endswith(("secret.txt", "secret.stl", "evil.dtd")) for name in opened), opened
    if isinstance(result, pg.Scara):
        assert SECRET not in result.to_toml() and "lol" not in result.name, result.name
    else:
        assert isinstance(result, pg.ConfigError), repr(result)
        assert SECRET not in str(result) and "lollol" not in str(result), str(result)
        assert str(result).startswith(str(path)), str(result)


# -- 4. identification -------------------------------------------------------------------------


def static_rows(scale: float = 1.0) -> list[list[float]]:
    """Pushes at POSES by a robot 10 % softer than the prior, with noise; ``scale`` multiplies
    the measured deflections (1000: given in mm)."""
    rng = np.random.default_rng(0)
    rows = []
    for q in POSES:
        for w in PUSHES:
            d = PRIOR.compliance_hand(q) @ w * 1.1 + rng.normal(0.0, [1e-6, 1e-6, 1e-5])
            rows.append([*q, *w, *(d * scale)])
    return rows


def modal_rows(zeta: float | None = None) -> list[list[float]]:
    rows = []
    for q in POSES[:2]:
        f, z = PRIOR.natural_modes(q)
        rows += [[*q, k + 1, f[k] * 1.05, z[k] if zeta is None else zeta] for k in range(3)]
    return rows


def step_rows(n: int = 12, moved: int | None = None) -> list[list[Any]]:
    """One step test of ``n`` samples (the pose moved at sample ``moved``)."""
    rows: list[list[Any]] = []
    for k in range(n):
        q = POSES[0].copy()
        if k == moved:
            q[0] += 0.5
        rows.append(["a", k * 1e-3, *q, 20.0, 0.0, 0.0, 1e-5, 0.0, 0.0])
    return rows


def write_csv(path: Path, header: str, rows: Sequence[Sequence[Any]]) -> Path:
    cells = (",".join(v if isinstance(v, str) else repr(float(v)) for v in r) for r in rows)
    path.write_text(header + "\n" + "".join(line + "\n" for line in cells), encoding="utf-8")
    return path


def _csv(name: str, header: str, rows: Callable[[], Sequence[Sequence[Any]]]) -> Callable[[Path], Path]:
    return lambda tmp: write_csv(tmp / name, header, rows())


def _bytes(name: str, data: bytes) -> Callable[[Path], Path]:
    def make(tmp: Path) -> Path:
        (tmp / name).write_bytes(data)
        return tmp / name

    return make


def _file(name: str, text: str = "# mine\n") -> Callable[[Path], Path]:
    def make(tmp: Path) -> Path:
        (tmp / name).write_text(text, encoding="utf-8")
        return tmp / name

    return make


def _prior(tmp: Path) -> Path:
    return _robot_toml(tmp)


def _json(check: Callable[[dict[str, Any]], None]) -> Callable[[Path, Run], None]:
    def run_check(tmp: Path, run: Run) -> None:
        check(json.loads(run.out))

    return run_check


def _one_push(copies: int) -> Callable[[], list[list[float]]]:
    return lambda: [static_rows()[0]] * copies


def _mode_in(value: float) -> Callable[[], list[list[float]]]:
    def rows() -> list[list[float]]:
        r = modal_rows()
        r[0][3] = value
        return r

    return rows


def _repeated(which: Sequence[int], times: int) -> list[list[float]]:
    """The pushes ``which`` of :func:`static_rows`, each measured ``times`` times (the same pose
    and load, the deflection with its noise)."""
    rng = np.random.default_rng(2)
    rows = static_rows()
    return [
        [*rows[i][:6], *(np.array(rows[i][6:]) + rng.normal(0.0, [1e-6, 1e-6, 1e-5]))]
        for i in which
        for _ in range(times)
    ]


def _statuses(doc: dict[str, Any]) -> dict[str, str]:
    return {p["label"]: p["status"] for p in doc["parameters"]}


def _replaced_robot(tmp: Path, run: Run) -> None:
    assert pg.Scara.from_toml(tmp / "mine.toml").name != ""  # the identified robot, readable


def _ident(*options: str | Callable[[Path], str | Path], static: bool = True) -> Callable[[Path], list[str | Path]]:
    """``peginsert identify`` with ``options`` (a callable makes its file in the case's
    directory), ``--static push.csv`` first unless ``static`` is False."""

    def setup(tmp: Path) -> list[str | Path]:
        argv: list[str | Path] = ["identify", *(["--static", _static_csv(tmp)] if static else [])]
        return argv + [o(tmp) if callable(o) else o for o in options]

    return setup


IDENTIFY_CASES: list[Case] = [
    # false precision: one push repeated is one measurement
    case(
        "one push written 20 times",
        _ident("--static", _csv("p.csv", STATIC_HEADER, _one_push(20)), static=False),
        2,
        "{tmp}/p.csv: rows = 1",
        "19 rows that repeat an earlier row",
        found=BAD,
    ),  # fmt: skip
    case(
        "one push written 3 times",
        _ident("--static", _csv("p.csv", STATIC_HEADER, _one_push(3)), static=False),
        2,
        "{tmp}/p.csv: rows = 1",
        "distinct data rows",
        found=BAD,
    ),  # fmt: skip
    case(
        "two pushes written 10 times each",
        _ident("--static", _csv("p.csv", STATIC_HEADER, lambda: static_rows()[:2] * 10), static=False),
        2,
        "{tmp}/p.csv: rows = 2",
        "distinct data rows",
        found=BAD,
    ),  # fmt: skip
    case(
        "one mode written 6 times",
        _ident("--modal", _csv("m.csv", MODAL_HEADER, lambda: modal_rows()[:1] * 6), static=False),
        2,
        "{tmp}/m.csv: rows = 1",
        "distinct data rows",
        found=BAD,
    ),  # fmt: skip
    case(
        "one pose's modes written twice",
        _ident("--modal", _csv("m.csv", MODAL_HEADER, lambda: modal_rows()[:3] * 2), static=False),
        2,
        "{tmp}/m.csv: rows = 3",
        "distinct data rows",
        found=BAD,
    ),  # fmt: skip
    case(
        "every push copied 5 times: the copies named",
        _ident("--static", _csv("p.csv", STATIC_HEADER, lambda: static_rows() * 5), "--json", static=False),
        0,
        check=_json(
            lambda d: (
                (len(d["duplicate_rows"]["static"]) == 64 and d["duplicate_rows"]["static"][0] == 18)
                or pytest.fail(str(d.get("duplicate_rows")))
            )
        ),
        found=BAD,
    ),  # fmt: skip
    case(
        "one push copied at the end: its row named",
        _ident(
            "--static", _csv("p.csv", STATIC_HEADER, lambda: [*static_rows(), static_rows()[0]]), "--json", static=False
        ),
        0,
        check=_json(lambda d: d["duplicate_rows"] == {"static": [18]} or pytest.fail(str(d["duplicate_rows"]))),
        found=BAD,
    ),  # fmt: skip
    case(
        "modes copied: the copies named, the fit of the rows once",
        _ident("--modal", _csv("m.csv", MODAL_HEADER, lambda: modal_rows() * 2), "--json", static=False),
        0,
        check=_json(
            lambda d: d["duplicate_rows"] == {"modal": [8, 9, 10, 11, 12, 13]} or pytest.fail(str(d["duplicate_rows"]))
        ),
        found=BAD,
    ),  # fmt: skip
    case(
        "two pushes repeated 20 times: the experiments counted",
        _ident("--static", _csv("p.csv", STATIC_HEADER, lambda: _repeated([0, 5], 20)), "--json", static=False),
        0,
        check=_json(
            lambda d: (
                d["distinct_experiments"] == {"static": {"rows": 40, "distinct": 2}}
                or pytest.fail(str(d["distinct_experiments"]))
            )
        ),
        found=BAD,
    ),  # fmt: skip
    # drove a stiffness to its search bound, then raised it as an internal field ("servo_stiffness[2]
    # = 0.000999999000000501 is out of range"); past any servo's deflection, it is refused on reading
    # (a parameter at its bound is reported: tests/test_identify_experiments.py)
    case(
        "deflections a million times too large",
        _ident("--static", _csv("p.csv", STATIC_HEADER, lambda: static_rows(1e6)), "--json", static=False),
        2,
        "{tmp}/p.csv",
        "dx_m",
        found=POOR,
    ),  # fmt: skip
    # values accepted silently
    case(
        "deflections given in mm",
        _ident("--static", _csv("p.csv", STATIC_HEADER, lambda: static_rows(1e3)), static=False),
        2,
        "{tmp}/p.csv",
        "dx_m",
        found=POOR,
    ),  # fmt: skip
    case(
        "a damping ratio of 50",
        _ident("--modal", _csv("m.csv", MODAL_HEADER, lambda: modal_rows(50.0)), static=False),
        2,
        "{tmp}/m.csv: row 2, column damping_ratio = 50",
        found=POOR,
    ),  # fmt: skip
    case(
        "a damping ratio of 5",
        _ident("--modal", _csv("m.csv", MODAL_HEADER, lambda: modal_rows(5.0)), static=False),
        2,
        "{tmp}/m.csv: row 2, column damping_ratio = 5",
        found=POOR,
    ),  # fmt: skip
    # messages: the file, the row and the column, plain numbers
    case(
        "mode 4",
        _ident("--modal", _csv("m.csv", MODAL_HEADER, _mode_in(4.0)), static=False),
        2,
        "{tmp}/m.csv: row 2, column mode = 4",
        found=POOR,
    ),  # fmt: skip
    case(
        "mode 0",
        _ident("--modal", _csv("m.csv", MODAL_HEADER, _mode_in(0.0)), static=False),
        2,
        "{tmp}/m.csv: row 2, column mode = 0",
        found=POOR,
    ),  # fmt: skip
    case(
        "mode 1.5",
        _ident("--modal", _csv("m.csv", MODAL_HEADER, _mode_in(1.5)), static=False),
        2,
        "{tmp}/m.csv: row 2, column mode = 1.5",
        found=POOR,
    ),  # fmt: skip
    case(
        "a step test whose pose moves",
        _ident("--step", _csv("s.csv", STEP_HEADER, lambda: step_rows(12, 5)), static=False),
        2,
        "{tmp}/s.csv: row 7, column q1_rad = 0.5",
        "0.0 rad",
        found=POOR,
    ),  # fmt: skip
    case(
        "a push file not UTF-8",
        _ident("--static", _bytes("p.csv", STATIC_HEADER.encode() + b"\n\xff\xfe,1\n"), static=False),
        2,
        "{tmp}/p.csv",
        "UTF-8",
        found=POOR,
    ),  # fmt: skip
    case(
        "a modal file not UTF-8",
        _ident("--modal", _bytes("m.csv", b"\xff" + MODAL_HEADER.encode() + b"\n"), static=False),
        2,
        "{tmp}/m.csv",
        "UTF-8",
        found=POOR,
    ),  # fmt: skip
    case(
        "a NUL in a cell",
        _ident("--static", _bytes("p.csv", STATIC_HEADER.encode() + b"\n0,1\x00,2\n"), static=False),
        2,
        "{tmp}/p.csv: row 2, column q2_rad",
    ),  # fmt: skip
    case("an empty push file", _ident("--static", _bytes("p.csv", b""), static=False), 2, "{tmp}/p.csv: row 1"),
    case(
        "a NaN pose",
        _ident(
            "--static", _csv("p.csv", STATIC_HEADER, lambda: [[math.nan, *r[1:]] for r in static_rows()]), static=False
        ),
        2,
        "{tmp}/p.csv: row 2, column q1_rad = 'nan'",
    ),  # fmt: skip
    case(
        "deflections in a dx_mm column",
        _ident(
            "--static",
            _bytes("p.csv", STATIC_HEADER.replace("dx_m", "dx_mm").encode() + b"\n0,1,0,1,0,0,1,0,0\n"),
            static=False,
        ),
        2,
        "{tmp}/p.csv: row 1, column dx_mm",
        "dx_m (m)",
    ),  # fmt: skip
    # the files identify writes: never over an input, nor one output over another
    case(
        "--write onto its --robot",
        _ident("--robot", _prior, "--write", lambda t: t / "robot.toml"),
        2,
        "--write = '{tmp}/robot.toml'",
        "another file than the input",
        found=BAD,
    ),  # fmt: skip
    case(
        "--write onto its --robot by a link",
        _ident("--robot", _prior, "--write", _symlink(_prior, "link.toml")),
        2,
        "--write = '{tmp}/link.toml'",
        "another file than the input",
        found=BAD,
    ),  # fmt: skip
    case(
        "--write onto its --robot as ./",
        _ident("--robot", _prior, "--write", lambda t: f"{t}/./robot.toml"),
        2,
        "--write = ",
        "another file than the input",
        found=BAD,
    ),  # fmt: skip
    case(
        "--write and --plot onto one new file",
        _ident("--write", lambda t: t / "out.png", "--plot", lambda t: t / "out.png"),
        2,
        "--plot = '{tmp}/out.png'",
        "both would be written",
        found=BAD,
    ),  # fmt: skip
    case(
        "--write and --plot onto one file, two spellings",
        _ident("--write", lambda t: t / "out.png", "--plot", lambda t: f"{t}/./out.png"),
        2,
        "--plot = ",
        "both would be written",
        found=BAD,
    ),  # fmt: skip
    case(
        "--write onto an existing file",
        _ident("--write", _file("mine.toml")),
        2,
        "--write = '{tmp}/mine.toml'",
        "add --force",
        found=BAD,
    ),  # fmt: skip
    case(
        "--plot onto an existing file",
        _ident("--plot", _file("fig.png", "png")),
        2,
        "--plot = '{tmp}/fig.png'",
        "add --force",
        found=BAD,
    ),  # fmt: skip
    case(
        "--write onto an existing file with --force",
        _ident("--write", _file("mine.toml"), "--force"),
        0,
        "wrote",
        check=_replaced_robot,
        found=BAD,
    ),  # fmt: skip
    case(
        "--write onto its --static",
        _ident("--write", lambda t: t / "push.csv"),
        2,
        "--write = '{tmp}/push.csv'",
        "another file than the input",
    ),  # fmt: skip
    case(
        "--write onto its --modal",
        _ident("--modal", _csv("m.csv", MODAL_HEADER, modal_rows), "--write", lambda t: t / "m.csv"),
        2,
        "--write = '{tmp}/m.csv'",
        "another file than the input",
    ),  # fmt: skip
    case("--write onto /dev/null", _ident("--write", "/dev/null"), 2, "--write = '/dev/null'", "regular file"),
    case("--write into a missing directory", _ident("--write", lambda t: t / "no" / "r.toml"), 2, "--write = "),
    case(
        "--robot a bad TOML",
        _ident("--robot", _file("bad.toml", "masses = = 1\n")),
        2,
        "{tmp}/bad.toml: <file>",
        "valid TOML",
    ),  # fmt: skip
    case("--robot a missing file", _ident("--robot", lambda t: t / "nope.toml"), 2, "--robot = '{tmp}/nope.toml'"),
    case("--fit payload with a push file only", _ident("--fit", "payload"), 2, "fit = 'payload'", "a static push"),
    case("--fit bogus", _ident("--fit", "bogus"), 2, "argument --fit"),
    case("no data file", lambda t: ["identify"], 2, "--static/--step/--modal"),
]


@pytest.mark.parametrize("c", _params(IDENTIFY_CASES))
def test_identify_refuses_bad_data_and_never_loses_a_file(
    c: Case, tmp_path: Path, capsys: pytest.CaptureFixture[str], planned: list[Any]
) -> None:
    _run_case(c, tmp_path, capsys, planned)


# -- 5. output files: --force, one file for two outputs, /proc ------------------------------------


def _plan(*options: str | Callable[[Path], str | Path]) -> Callable[[Path], list[str | Path]]:
    def setup(tmp: Path) -> list[str | Path]:
        return ["plan", *FAST_PLAN, *(o(tmp) if callable(o) else o for o in options)]

    return setup


def _studyc(*options: str | Callable[[Path], str | Path]) -> Callable[[Path], list[str | Path]]:
    def setup(tmp: Path) -> list[str | Path]:
        return ["study", *SMALL_STUDY, *(o(tmp) if callable(o) else o for o in options)]

    return setup


def _scenario_as(name: str) -> Callable[[Path], Path]:
    return lambda tmp: scenario_file(tmp, name)


def _study_as(name: str) -> Callable[[Path], Path]:
    return _file(name, _study_text())


_new = lambda name: lambda tmp: tmp / name  # noqa: E731

OUTPUT_CASES: list[Case] = [
    # an existing file is not replaced without --force (it was, after the work)
    case("plan --plot over a file", _plan("--plot", _file("f.png", "png")), 2, "--plot = ", "add --force", found=BAD),
    case("plan --csv over a file", _plan("--csv", _file("f.csv")), 2, "--csv = ", "add --force", found=BAD),
    case("plan --vplus over a file", _plan("--vplus", _file("f.pg")), 2, "--vplus = ", "add --force", found=BAD),
    case(
        "plan --plan-out over a file",
        _plan("--plan-out", _file("f.json")),
        2,
        "--plan-out = ",
        "add --force",
        found=BAD,
    ),  # fmt: skip
    case(
        "plan --csv over a file, with --config",
        _plan("--config", _scenario_as("s.toml"), "--csv", _file("f.csv")),
        2,
        "--csv = '{tmp}/f.csv'",
        "add --force",
        found=BAD,
    ),  # fmt: skip
    case(
        "study --plot over a file", _studyc("--plot", _file("f.png", "png")), 2, "--plot = ", "add --force", found=BAD
    ),
    case("study --csv over a file", _studyc("--csv", _file("f.csv")), 2, "--csv = ", "add --force", found=BAD),
    case("study --vplus over a file", _studyc("--vplus", _file("f.pg")), 2, "--vplus = ", "add --force", found=BAD),
    case(
        "study --plan-out over a file",
        _studyc("--plan-out", _file("f.json")),
        2,
        "--plan-out = ",
        "add --force",
        found=BAD,
    ),  # fmt: skip
    case(
        "response --plot over a file",
        lambda t: ["response", "--plot", _file("f.png", "png")(t)],
        2,
        "--plot = ",
        "add --force",
        found=BAD,
    ),  # fmt: skip
    case(
        "plan --write-config over a file",
        lambda t: ["plan", "--write-config", _file("s.toml")(t)],
        2,
        "--write-config = ",
        "--force",
    ),  # fmt: skip
    case(
        "study --write-config over a file",
        lambda t: ["study", "--write-config", _file("s.toml")(t)],
        2,
        "--write-config = ",
        "--force",
    ),  # fmt: skip
    # one file for two outputs, or an output that is an input
    case(
        "plan --csv and --vplus onto one new file",
        _plan("--csv", _new("o.txt"), "--vplus", _new("o.txt")),
        2,
        "--vplus = '{tmp}/o.txt'",
        "both would be written",
        found=GOOD,
    ),  # fmt: skip
    case(
        "plan --csv and --plot onto one new file",
        _plan("--csv", _new("o.png"), "--plot", _new("o.png")),
        2,
        "both would be written",
        found=GOOD,
    ),  # fmt: skip
    case(
        "study --csv and --plan-out onto one new file",
        _studyc("--csv", _new("o.txt"), "--plan-out", _new("o.txt")),
        2,
        "--plan-out = '{tmp}/o.txt'",
        "both would be written",
        found=GOOD,
    ),  # fmt: skip
    case(
        "plan --csv and --vplus, two spellings",
        _plan("--csv", _new("o.txt"), "--vplus", lambda t: f"{t}/./o.txt"),
        2,
        "both would be written",
        found=GOOD,
    ),  # fmt: skip
    case(
        "plan --csv onto its --config",
        _plan("--config", _scenario_as("s.toml"), "--csv", _new("s.toml")),
        2,
        "--csv = '{tmp}/s.toml'",
        "another file than the input",
    ),  # fmt: skip
    case(
        "plan --csv onto its --config by a link",
        _plan("--config", _scenario_as("s.toml"), "--csv", _symlink(lambda t: t / "s.toml", "l.csv")),
        2,
        "--csv = '{tmp}/l.csv'",
        "another file than the input",
    ),  # fmt: skip
    case(
        "plan --plot onto its --config",
        _plan("--config", _scenario_as("s.png"), "--plot", _new("s.png")),
        2,
        "--plot = '{tmp}/s.png'",
        "another file than the input",
    ),  # fmt: skip
    case(
        "plan --csv onto its --config with --force",
        _plan("--config", _scenario_as("s.toml"), "--csv", _new("s.toml"), "--force"),
        2,
        "--csv = '{tmp}/s.toml'",
        "another file than the input",
    ),  # fmt: skip
    case(
        "study --csv onto its --config",
        _studyc("--config", _study_as("st.toml"), "--csv", _new("st.toml")),
        2,
        "--csv = '{tmp}/st.toml'",
        "another file than the input",
    ),  # fmt: skip
    case(
        "response --plot onto its --robot",
        lambda t: ["response", "--robot", _file("r.png", PRIOR.to_toml())(t), "--plot", t / "r.png"],
        2,
        "--plot = '{tmp}/r.png'",
        "another file than the input",
    ),  # fmt: skip
    case(
        "plan --write-config onto /dev/null",
        lambda t: ["plan", "--write-config", "/dev/null", "--force"],
        2,
        "--write-config = '/dev/null'",
        "regular file",
    ),  # fmt: skip
    case("plan --csv into a directory", _plan("--csv", _DIR("d")), 2, "--csv = '{tmp}/d'"),
    # /proc: not a place to write (root may write the directory; the file system refuses)
    case(
        "plan --write-config /proc/self/status",
        lambda t: ["plan", "--write-config", "/proc/self/status"],
        2,
        "--write-config = '/proc/self/status'",
    ),  # fmt: skip
    case(
        "plan --write-config /proc/version --force",
        lambda t: ["plan", "--write-config", "/proc/version", "--force"],
        2,
        "--write-config = '/proc/version'",
        found=POOR,
    ),  # fmt: skip
    case(
        "identify --write /proc/version --force",
        _ident("--write", "/proc/version", "--force"),
        2,
        "--write = '/proc/version'",
        found=POOR,
    ),  # fmt: skip
]


@pytest.mark.parametrize("c", _params(OUTPUT_CASES))
def test_an_output_never_replaces_a_file_it_should_not(
    c: Case, tmp_path: Path, capsys: pytest.CaptureFixture[str], planned: list[Any]
) -> None:
    _run_case(c, tmp_path, capsys, planned)


@dataclass(frozen=True)
class ModeCase:
    """``argv(tmp)`` under ``umask``: the file ``written`` gets ``mode`` (``before``: the mode of
    the file there already, replaced with --force)."""

    id: str
    argv: Callable[[Path], Sequence[str | Path]]
    written: str
    umask: int
    mode: int
    before: int | None = None
    found: str = POOR  # outputs were 0o600 whatever the umask
    xfail: str | None = None


def _write_config(command: str) -> Callable[[Path], list[str | Path]]:
    return lambda t: [command, "--write-config", t / "out.toml", "--force"]


MODE_CASES: list[ModeCase] = [
    ModeCase("plan --write-config, umask 022", _write_config("plan"), "out.toml", 0o022, 0o644),
    ModeCase("plan --write-config, umask 002", _write_config("plan"), "out.toml", 0o002, 0o664),
    ModeCase("plan --write-config, umask 027", _write_config("plan"), "out.toml", 0o027, 0o640),
    ModeCase("plan --write-config, umask 077", _write_config("plan"), "out.toml", 0o077, 0o600, found=GOOD),
    ModeCase("study --write-config, umask 022", _write_config("study"), "out.toml", 0o022, 0o644),
    ModeCase("study --write-config, umask 007", _write_config("study"), "out.toml", 0o007, 0o660),
    ModeCase("identify --write, umask 022", lambda t: _ident("--write", t / "out.toml")(t), "out.toml", 0o022, 0o644),
    ModeCase("identify --write, umask 002", lambda t: _ident("--write", t / "out.toml")(t), "out.toml", 0o002, 0o664),
    ModeCase("a replaced shared file stays 0664", _write_config("plan"), "out.toml", 0o077, 0o664, before=0o664),
    ModeCase("a replaced file stays 0644", _write_config("study"), "out.toml", 0o002, 0o644, before=0o644),
    ModeCase(
        "a replaced private file stays 0600", _write_config("plan"), "out.toml", 0o000, 0o600, before=0o600, found=GOOD
    ),  # fmt: skip
]


@pytest.mark.parametrize("c", _params(MODE_CASES))
def test_an_output_takes_the_umask_or_keeps_the_mode_it_replaces(
    c: ModeCase, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    target = tmp_path / c.written
    if c.before is not None:
        target.write_text("# old\n")
        target.chmod(c.before)
    argv = c.argv(tmp_path)
    old = os.umask(c.umask)
    try:
        run = run_cli(capsys, argv)
    finally:
        os.umask(old)
    assert run.code == 0 and "Traceback" not in run.err, run.err
    assert target.read_text() != "# old\n"
    assert stat.S_IMODE(target.stat().st_mode) == c.mode, oct(target.stat().st_mode)
    assert [p.name for p in tmp_path.iterdir() if ".tmp" in p.name] == []  # no temporary file left


# -- 6. the study: log-uniform tolerances, --what-if, --analyze, --resume ------------------------


@dataclass(frozen=True)
class LogCase:
    """A study TOML whose ``quantity`` is log-uniform on ``bounds``: its samples cover the
    decades evenly (the median at the bounds' geometric mean), finite and inside the bounds."""

    id: str
    quantity: str
    bounds: tuple[float, float]
    found: str = BAD  # every row at the upper bound where hi / lo overflowed
    xfail: str | None = None


LOG_CASES: list[LogCase] = [
    LogCase("contact_damping in [1e-250, 1e250]", "contact_damping", (1e-250, 1e250)),
    LogCase("contact_damping in [1e-308, 1e308]", "contact_damping", (1e-308, 1e308)),
    LogCase("contact_damping in [5e-324, 1e308] (subnormal)", "contact_damping", (5e-324, 1e308)),
    LogCase("contact_damping in [1e-200, 1e200]", "contact_damping", (1e-200, 1e200)),
    LogCase("contact_damping in [1e-300, 1e300]", "contact_damping", (1e-300, 1e300)),
    LogCase("servo_stiffness_scale in [1e-300, 1e300]", "servo_stiffness_scale", (1e-300, 1e300)),
    LogCase("friction in [1e-300, 1] (no overflow)", "friction", (1e-300, 1.0), found=GOOD),
    LogCase("contact_damping in [1, 1e308] (no overflow)", "contact_damping", (1.0, 1e308), found=GOOD),
    LogCase("contact_stiffness in [5e6, 2e7] (the default's)", "contact_stiffness", (5e6, 2e7), found=GOOD),
]


def _study_with(tmp: Path, **tolerances: Any) -> Path:
    doc = study_doc()
    doc["tolerances"].update(tolerances)
    path = tmp / "study.toml"
    path.write_text(tomli_w.dumps(doc), encoding="utf-8")
    return path


@pytest.mark.parametrize("c", _params(LOG_CASES))
def test_a_loguniform_tolerance_samples_its_whole_range(c: LogCase, tmp_path: Path) -> None:
    from peginsert.study import StudyConfig

    lo, hi = c.bounds
    config = StudyConfig.from_toml(
        _study_with(tmp_path, **{c.quantity: {"distribution": "loguniform", "bounds": [lo, hi]}})
    )
    (t,) = [t for t in config.tolerances.tolerances if t.name == c.quantity]
    x = t.ppf(np.linspace(0.005, 0.995, 199))
    assert np.all(np.isfinite(x)) and x.min() >= lo and x.max() <= hi, (x.min(), x.max())
    decades = np.log10(x)
    mid = (math.log10(lo) + math.log10(hi)) / 2
    assert abs(decades[99] - mid) < 0.02 * (math.log10(hi) - math.log10(lo)), decades[99]
    assert np.all(np.diff(decades) > 0)  # every row its own value, not all at one bound


_PLAIN_XFAIL = "peg_width/2 is printed with 300 decimals (0.000...0005)"


def test_a_loguniform_peg_width_that_breaks_the_chamfer_is_named_in_plain_numbers(tmp_path: Path) -> None:
    """Census (log-uniform tolerances): the chamfer's bound against half the smallest peg width
    was printed with 300 decimals ("peg_width/2 = 0.00000...")."""
    from peginsert.study import StudyConfig

    path = _study_with(tmp_path, peg_width={"distribution": "loguniform", "bounds": [1e-300, 0.5]})
    with pytest.raises(pg.ConfigError) as info:
        StudyConfig.from_toml(path)
    text = str(info.value)
    assert "study.toml: tolerances.peg_chamfer_width.bounds[1]" in text and "peg_width/2" in text, text
    assert "0.00000000" not in text and len(text) < 400, text


_SPREAD_XFAIL = "ValueError: math domain error in what_if._logpdf, after both studies ran"


def test_what_if_a_spread_beyond_every_bound_is_refused_or_reweighted_not_raised() -> None:
    """``--what-if dx.sigma*=1e308``: the what-if ran after both studies, then a traceback
    (ValueError: math domain error) in its density ratio (census: BAD)."""
    from peginsert.study import StudyConfig
    from peginsert.study.what_if import _logpdf as what_if_logpdf
    from peginsert.study.what_if import apply_changes, density_ratio

    spec = StudyConfig.default().tolerances
    try:
        new, _ = apply_changes(spec, "dx.sigma*=1e308")
    except pg.ParameterError as e:
        assert e.field.startswith("what_if.dx"), str(e)
        return
    old_dx = [t for t in spec.tolerances if t.name == "dx"][0]
    new_dx = [t for t in new.tolerances if t.name == "dx"][0]
    lo, hi = old_dx.bounds
    ratio = density_ratio(old_dx, new_dx, np.linspace(lo, hi, 5))  # the studied rows lie within its bounds
    assert np.all(np.isfinite(ratio)) and np.all(ratio > 0), ratio
    # So wide a normal is uniform over the bounds: the ratio is the uniform's over the studied normal's.
    uniform = 1.0 / (hi - lo)
    assert np.allclose(ratio, uniform / np.exp(what_if_logpdf(old_dx, np.linspace(lo, hi, 5))), rtol=1e-9)


WHAT_IF_CODE = [
    "__import__('os').system('touch {tmp}/PWNED')",
    "dx.sigma=__import__('os').system('touch {tmp}/PWNED')",
    "dx.sigma*=eval('0.5')",
    "dx.bounds=[__import__('os').getpid(), 1]",
    "dx.sigma*=0.5;__import__('os').system('touch {tmp}/PWNED')",
    "dx.sigma*=0.5,open('{tmp}/PWNED','w')",
    "dx.sigma*=(lambda: 0.5)()",
    "dx.mean={{}}.__class__",
]

WHAT_IF_CASES: list[Case] = [
    *(
        case(
            f"--what-if runs no code: {text}",
            (lambda w: _studyc("--what-if", lambda t: w.replace("{tmp}", str(t))))(text),
            2,
            "what_if",
        )  # fmt: skip
        for text in WHAT_IF_CODE
    ),
    case("--what-if a FIFO", _studyc("--what-if", _FIFO("w.toml")), 2, "--what-if = '{tmp}/w.toml'", "a FIFO"),
    case("--what-if /dev/null", _studyc("--what-if", "/dev/null"), 2, "what_if = '/dev/null'"),
    case(
        "--what-if a TOML with a bad quantity",
        _studyc("--what-if", _file("w.toml", "[tolerances]\nbogus = 1.0\n")),
        2,
        "w.toml: tolerances.bogus",
    ),  # fmt: skip
    case(
        "--what-if a TOML of code",
        _studyc("--what-if", _file("w.toml", "[tolerances]\ndx = \"__import__('os')\"\n")),
        2,
        "w.toml: tolerances.dx",
    ),  # fmt: skip
    case("--what-if dx.sigma*=0", _studyc("--what-if", "dx.sigma*=0"), 2, "what_if.dx.sigma = "),
    case("--what-if dx.sigma*=inf", _studyc("--what-if", "dx.sigma*=inf"), 2, "what_if.dx.sigma = inf"),
    case(
        "--what-if contact_stiffness.bounds=[0, 1e7]",
        _studyc("--what-if", "contact_stiffness.bounds=[0, 1e7]"),
        2,
        "what_if.contact_stiffness.bounds",
    ),  # fmt: skip
    case(
        "--what-if contact_stiffness.bounds=[-1, 1e7]",
        _studyc("--what-if", "contact_stiffness.bounds=[-1, 1e7]"),
        2,
        "what_if.contact_stiffness.bounds",
    ),  # fmt: skip
]


@pytest.mark.parametrize("c", _params(WHAT_IF_CASES))
def test_a_what_if_is_data_never_code(
    c: Case, tmp_path: Path, capsys: pytest.CaptureFixture[str], planned: list[Any]
) -> None:
    _run_case(c, tmp_path, capsys, planned)
    assert not (tmp_path / "PWNED").exists()


@pytest.fixture(scope="module")
def study_rows(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A study directory of 64 rows (the closed-form test double: no physics)."""
    out = tmp_path_factory.mktemp("census-study") / "rows"
    _study(n=64, chunk_size=32, out_dir=out)
    return out


@dataclass(frozen=True)
class DirCase:
    """``peginsert study`` on a copy of the module's study directory (``{dir}``), damaged by
    ``damage`` first; the other paths under ``{tmp}``."""

    id: str
    argv: tuple[str, ...]
    code: int
    needles: tuple[str, ...]
    damage: Callable[[Path], None] | None = None
    found: str = GOOD
    xfail: str | None = None


def analyze_with(*extra: str, found: str = POOR, needle: str | None = None) -> DirCase:
    """``--analyze DIR`` with an option it cannot honour: it was ignored (exit 0 on the rows)."""
    flag = needle or extra[0]
    return DirCase(f"--analyze with {' '.join(extra)}", ("study", "--analyze", "{dir}", *extra), 2,
                   (flag, "does not apply with --analyze {dir}"), found=found)  # fmt: skip


def _drop_from_manifest(key: str) -> Callable[[Path], None]:
    def damage(d: Path) -> None:
        m = json.loads((d / "manifest.json").read_text())
        del m[key]
        (d / "manifest.json").write_text(json.dumps(m))

    return damage


def _manifest_fifo(d: Path) -> None:
    (d / "manifest.json").unlink()
    fifo(d / "manifest.json", b"{not json")


def _manifest_null(d: Path) -> None:
    (d / "manifest.json").unlink()
    (d / "manifest.json").symlink_to("/dev/null")


DIR_CASES: list[DirCase] = [
    analyze_with("--what-if", "dx.sigma*=0.5"),
    analyze_with("--what-if", "{tmp}/w.toml"),
    analyze_with("--n", "64"),
    analyze_with("--seed", "0"),
    analyze_with("--seed", "7"),
    analyze_with("--sampler", "lhs"),
    analyze_with("--chunk-size", "8"),
    analyze_with("--config", "{tmp}/study.toml"),
    analyze_with("--out", "{tmp}/other"),
    analyze_with("--resume"),
    analyze_with("--no-worst-case"),
    analyze_with("--scheduler", "tcp://127.0.0.1:1"),
    analyze_with("--csv", "{tmp}/robust.csv"),
    analyze_with("--vplus", "{tmp}/robust.pg"),
    analyze_with("--plan-out", "{tmp}/robust.json"),
    analyze_with("--form", "varying"),
    DirCase(
        "--analyze a manifest without config",
        ("study", "--analyze", "{dir}"),
        2,
        ("{dir}", "config"),
        damage=_drop_from_manifest("config"),
        found=POOR,
    ),
    DirCase(
        "--analyze a manifest without tolerances' quantities",
        ("study", "--analyze", "{dir}"),
        2,
        ("{dir}", "quantities"),
        damage=_drop_from_manifest("quantities"),
    ),
    DirCase(
        "--analyze --plot over a file",
        ("study", "--analyze", "{dir}", "--plot", "{tmp}/exists.png"),
        2,
        ("--plot = '{tmp}/exists.png'", "add --force"),
        found=POOR,  # --plot was ignored with --analyze
    ),
    DirCase(
        "--analyze --robust 2",
        ("study", "--analyze", "{dir}", "--robust", "2"),
        2,
        ("--robust = 2.0",),
        found=POOR,
    ),
    DirCase(
        "--resume a manifest that is a FIFO",
        ("study", *SMALL_STUDY, "--resume", "--out", "{dir}"),
        2,
        ("{dir}", "manifest.json", "FIFO"),
        damage=_manifest_fifo,
        found=BAD,
    ),
    DirCase(
        "--analyze a manifest that is a FIFO",
        ("study", "--analyze", "{dir}"),
        2,
        ("{dir}", "manifest.json", "FIFO"),
        damage=_manifest_fifo,
        found=BAD,
    ),
    DirCase(
        "--analyze a manifest linked to /dev/null",
        ("study", "--analyze", "{dir}"),
        2,
        ("{dir}", "manifest.json"),
        damage=_manifest_null,
    ),
    DirCase(
        "--resume --out /dev/null",
        ("study", *SMALL_STUDY, "--resume", "--out", "/dev/null"),
        2,
        ("--resume", "/dev/null"),
    ),
    DirCase(
        "--out the study's own --config",
        ("study", *SMALL_STUDY, "--config", "{tmp}/study.toml", "--out", "{tmp}/study.toml"),
        2,
        ("study directory {tmp}/study.toml", "not a directory"),
    ),
]


@pytest.mark.parametrize("c", _params(DIR_CASES))
def test_a_study_directory_command_refuses_what_it_cannot_honour(
    c: DirCase, study_rows: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str], planned: list[Any]
) -> None:
    d = tmp_path / "rows"
    shutil.copytree(study_rows, d)
    if c.damage is not None:
        c.damage(d)
    (tmp_path / "study.toml").write_text(_study_text(), encoding="utf-8")
    (tmp_path / "w.toml").write_text('[tolerances]\ndx = { distribution = "normal", mean = 0.0, sigma = 1e-5 }\n')
    (tmp_path / "exists.png").write_bytes(b"png")

    def fill(s: str) -> str:
        return s.replace("{dir}", str(d)).replace("{tmp}", str(tmp_path))

    before = snapshot(tmp_path)
    run = run_cli(capsys, [fill(a) for a in c.argv])
    line = expect_refusal(run, c.code, *(fill(n) for n in c.needles))
    plain(line)
    assert run.out == "" and planned == []
    assert snapshot(tmp_path) == before


# -- 7. margins (one nominal plan, made once per worker) -----------------------------------------


@pytest.fixture(scope="module")
def nominal_plan() -> Any:
    """The default scenario's plan without its baseline (the margins of its recommended
    motion), made once per worker for every test that takes it (conftest's cache)."""
    from conftest import _planned

    from peginsert.scenario import Scenario

    return _planned(Scenario.default(), baseline=False)


def _two_sided(quantity: str) -> Callable[[Any], None]:
    def check(plan: Any) -> None:
        from peginsert.planner.margins import NONE_FOUND

        m = plan.margins[quantity]
        assert m.lower <= m.assumed <= m.upper, (m.lower, m.assumed, m.upper)
        # Scanned both ways: values tried below and above the assumed one.
        assert m.verified_from < m.assumed < m.verified_up_to, (m.verified_from, m.assumed, m.verified_up_to)
        # Each end is where the scan found a failure, or, safe all the way, the scan's own end.
        assert (m.status_below == NONE_FOUND) == (m.lower == m.verified_from), (m.status_below, m.lower)
        assert (m.status_above == NONE_FOUND) == (m.upper == math.inf), (m.status_above, m.upper)
        assert not math.isnan(m.lower_factor) and not math.isnan(m.upper_factor)

    return check


def _report_text(plan: Any) -> str:
    from peginsert.report import plan_report

    return plan_report(plan)


def _margin_text(plan: Any) -> str:
    from peginsert.report import margin_lines

    return "\n".join(margin_lines(plan.margins, "", ""))


def _json_ends(plan: Any) -> None:
    assert set(plan.margins) == {"contact_stiffness", "friction", "contact_damping"}, set(plan.margins)
    for name, m in plan.margins.items():
        d = m.to_dict()
        for end in ("lower", "upper"):
            assert {"value", "factor", "status"} <= set(d[end]), (name, d)
        json.dumps(d)


def _no_inf_factor(plan: Any) -> None:
    text = _report_text(plan)
    assert "infx" not in text and "nanx" not in text, text
    plain(text)


def _names_both_ends(plan: Any) -> None:
    text = _margin_text(plan)
    for name in ("contact stiffness", "friction", "contact damping"):
        line = next((x for x in text.splitlines() if x.startswith(name)), None)
        assert line is not None and "safe from" in line, text


@dataclass(frozen=True)
class PlanCase:
    id: str
    check: Callable[[Any], None]
    found: str = BAD  # one-sided: the scan went up from the assumption only
    xfail: str | None = None


MARGIN_CASES: list[PlanCase] = [
    PlanCase("the contact stiffness margin has both ends", _two_sided("contact_stiffness")),
    PlanCase("the friction margin has both ends", _two_sided("friction")),
    PlanCase("the contact damping has a margin, both ends", _two_sided("contact_damping")),
    PlanCase("the JSON gives each end's value, factor and status", _json_ends),
    PlanCase("the report names both ends of every margin", _names_both_ends),
    PlanCase("the report has no 'infx the assumed 0' nor numpy reprs", _no_inf_factor, found=GOOD),
]


@pytest.mark.parametrize("c", _params(MARGIN_CASES))
def test_a_margin_is_an_interval_around_the_assumption(c: PlanCase, nominal_plan: Any) -> None:
    c.check(nominal_plan)


# -- the census ------------------------------------------------------------------------------------


CATEGORIES: dict[str, Sequence[Any]] = {
    "sensor, guard speed, adaptive step": [*SCENARIO_CASES, *LOAD_CASES],
    "robot paths and input files": [*PATH_CASES, Extra("robot = /dev/zero (a process)", BAD)],
    "URDF import": URDF_CASES,
    "URDF security": SECURITY_CASES,
    "identification": IDENTIFY_CASES,
    "output files": [*OUTPUT_CASES, *MODE_CASES],
    "log-uniform tolerances": [*LOG_CASES, Extra("peg_width log-uniform: plain numbers", POOR, _PLAIN_XFAIL)],
    "what-if": [*WHAT_IF_CASES, Extra("what-if spread beyond the bounds", POOR, _SPREAD_XFAIL)],
    "analyze and resume": DIR_CASES,
    "margins": MARGIN_CASES,
}


def test_the_census_of_the_surfaces_holds_at_least_150_cases() -> None:
    table = census(CATEGORIES)
    assert sum(r["cases"] for r in table.values()) >= 150, table
    assert all(r["cases"] == r[GOOD] + r[POOR] + r[BAD] for r in table.values()), table
