"""The census of bad inputs (issue 13): every kind of malformed input, one case each, through
the command line (in this process: ``peginsert.cli.main``) or the Python API.

Each case asserts the documented exit code (0 ok, 1 no safe plan, 2 bad input, 3 a file could
not be read or written) or the exception class, the field as the user wrote it (the TOML key
``limits.force``, the option ``--n``), the file when there is one, and a single line of error
without a traceback or a panic. Six tables, one parametrised test each: the scenario TOML, the
study TOML, the command-line options, the Python API, the output paths and the study directory
(storage faults); then two hypothesis properties that mutate the default configurations.

Each case also records what the census found before this file's fixes (``found``: GOOD, a clear
answer; POOR, the right code but an unclear message; BAD, a traceback, a wrong code or a hang).
A defect that needs a change in a module being reworked elsewhere is a strict ``xfail`` with the
reason. Inputs that would plan are avoided (a plan takes seconds): the file runs in well under a
minute.
"""

from __future__ import annotations

import functools
import json
import math
import os
import re
import shutil
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import tomli_w
from hypothesis import HealthCheck, assume, event, given, settings
from hypothesis import strategies as st

import peginsert as pg
from peginsert.cli import main

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

GOOD, POOR, BAD = "GOOD", "POOR", "BAD"
#: The exit codes the command line documents for a finished command.
DOCUMENTED_CODES = (0, 1, 2, 3)
#: Options that keep a study small if a case's input turned out valid.
SMALL_STUDY = ("--no-worst-case", "--robust", "0", "--no-progress", "--n", "64")
FAST_PLAN = ("--no-baseline", "--no-progress")


# -- running the command line ------------------------------------------------------------------


@dataclass(frozen=True)
class Run:
    code: int
    out: str
    err: str


def run_cli(capsys: pytest.CaptureFixture[str], argv: Sequence[str | Path]) -> Run:
    """``peginsert ARGV`` in this process; an argparse error's SystemExit is its code."""
    capsys.readouterr()
    try:
        code = main([str(a) for a in argv])
    except SystemExit as e:
        code = e.code if isinstance(e.code, int) else 2
    out, err = capsys.readouterr()
    return Run(code, out, err)


def error_line(run: Run) -> str:
    """The one error line on stderr (argparse's usage lines before it allowed), after checking
    that there is no traceback or panic."""
    assert "Traceback" not in run.err and "PanicException" not in run.err, run.err
    lines = [line for line in run.err.splitlines() if line.strip()]
    errors = [line for line in lines if ": error: " in line]
    assert len(errors) == 1, run.err
    others = [line for line in lines if line not in errors]
    assert not others or (others[0].startswith("usage:") and all(o.startswith(" ") for o in others[1:])), run.err
    return errors[0]


def expect_refusal(run: Run, code: int, *needles: str) -> str:
    """The command ended with ``code`` and one error line holding every needle."""
    line = error_line(run)
    assert run.code == code, (run.code, run.err)
    for needle in needles:
        assert needle in line, (needle, line)
    return line


@pytest.fixture
def planned(monkeypatch: pytest.MonkeyPatch) -> list[Any]:
    """The scenarios planned during the test (by the real planner): the command line checks its
    input before any work, so for a bad input this stays empty."""
    import peginsert.planner as planner

    calls: list[Any] = []
    real = planner.plan_insertion

    def plan_insertion(scenario: Any, *, baseline: bool = True) -> Any:
        calls.append(scenario)
        return real(scenario, baseline=baseline)

    monkeypatch.setattr(planner, "plan_insertion", plan_insertion)
    return calls


# -- the documents ------------------------------------------------------------------------------


@functools.cache
def _scenario_text() -> str:
    """What ``peginsert plan --write-config`` writes."""
    from peginsert.scenario import Scenario

    return Scenario.default().to_toml()


@functools.cache
def _study_text() -> str:
    """What ``peginsert study --write-config`` writes."""
    return (Path(pg.__file__).parent / "data" / "default_study.toml").read_text(encoding="utf-8")


@functools.cache
def _robot_text() -> str:
    return pg.Scara.adept_one().to_toml()


def scenario_doc() -> dict[str, Any]:
    return tomllib.loads(_scenario_text())


def study_doc() -> dict[str, Any]:
    return tomllib.loads(_study_text())


def robot_doc() -> dict[str, Any]:
    return tomllib.loads(_robot_text())


_TOKEN = re.compile(r"\.?([A-Za-z_][\w-]*)|\[(\d+)\]")


def _keys(path: str) -> list[str | int]:
    return [name if name else int(index) for name, index in _TOKEN.findall(path)]


def set_key(doc: dict[str, Any], path: str, value: Any) -> None:
    """``doc[path] = value`` for a dotted path with indices (``robot.joint_limits[0][1]``),
    creating missing tables."""
    keys = _keys(path)
    node: Any = doc
    for k in keys[:-1]:
        node = node.setdefault(k, {}) if isinstance(k, str) else node[k]
    node[keys[-1]] = value


def drop_key(doc: dict[str, Any], path: str) -> None:
    keys = _keys(path)
    node: Any = doc
    for k in keys[:-1]:
        node = node[k]
    del node[keys[-1]]


#: A mutation edits the parsed document in place (returning None: written back as TOML) or
#: returns the file's bytes; it may write other files beside it, in the directory given.
Mutation = Callable[[dict[str, Any], Path], "bytes | None"]


@dataclass(frozen=True)
class ConfigCase:
    """One bad configuration file."""

    id: str
    mutate: Mutation
    #: The key as the user wrote it; the message must hold ``"<file>: <field> = "``.
    field: str
    #: The file the message names (written beside the config when it is another).
    file: str
    detail: str = ""
    found: str = GOOD
    xfail: str | None = None
    #: Only load the file with the Python reader: a defect whose command-line run would plan
    #: for seconds or hang.
    load_only: bool = False


def _params(cases: Sequence[Any]) -> list[Any]:
    ids = [c.id for c in cases]
    assert len(set(ids)) == len(ids), sorted(i for i in ids if ids.count(i) > 1)
    return [
        pytest.param(c, id=c.id, marks=[pytest.mark.xfail(strict=True, reason=c.xfail)] if c.xfail else [])
        for c in cases
    ]


def _setter(path: str, value: Any) -> Mutation:
    def mutate(doc: dict[str, Any], _: Path) -> None:
        set_key(doc, path, value)

    return mutate


def _dropper(path: str) -> Mutation:
    def mutate(doc: dict[str, Any], _: Path) -> None:
        drop_key(doc, path)

    return mutate


def _raw(content: bytes) -> Mutation:
    return lambda doc, _: content


def _text_edit(edit: Callable[[str], str], base: Callable[[], str]) -> Mutation:
    return lambda doc, _: edit(base()).encode()


def _with(*mutations: Mutation) -> Mutation:
    def mutate(doc: dict[str, Any], where: Path) -> None:
        for m in mutations:
            assert m(doc, where) is None

    return mutate


def _robot_file(content: Callable[[], bytes] | None) -> Mutation:
    """``robot = "robot.toml"``, that file holding ``content`` (None: a directory of that name)."""

    def mutate(doc: dict[str, Any], where: Path) -> None:
        if content is None:
            (where / "robot.toml").mkdir()
        else:
            (where / "robot.toml").write_bytes(content())
        doc["robot"] = "robot.toml"

    return mutate


def _robot_with(**changes: Any) -> Callable[[], bytes]:
    def content() -> bytes:
        d = robot_doc()
        for k, v in changes.items():
            if v is None:
                del d[k]
            else:
                d[k] = v
        return tomli_w.dumps(d).encode()

    return content


def _scenario_file(content: Callable[[], bytes]) -> Mutation:
    """``[study] scenario = "scenario.toml"``, that file holding ``content()``."""

    def mutate(doc: dict[str, Any], where: Path) -> None:
        (where / "scenario.toml").write_bytes(content())
        doc["study"]["scenario"] = "scenario.toml"

    return mutate


def _bad_peg_scenario() -> bytes:
    """The default scenario with ``[peg] width = -1.0``."""
    text, n = re.subn(r"(?m)^(\[peg\]\nwidth = )0\.02\b", r"\g<1>-1.0", _scenario_text())
    assert n == 1, "the written scenario's [peg] table starts with width = 0.02"
    return text.encode()


def _short(value: Any) -> str:
    text = repr(value)
    return text if len(text) <= 48 else text[:45] + "..."


def write_config(case: ConfigCase, base: Callable[[], dict[str, Any]], where: Path, name: str) -> Path:
    doc = base()
    content = case.mutate(doc, where)
    path = where / name
    path.write_bytes(tomli_w.dumps(doc).encode() if content is None else content)
    return path


# -- 1. the scenario TOML -----------------------------------------------------------------------


def sc(path: str, value: Any, field: str | None = None, **kw: Any) -> ConfigCase:
    """The default scenario with ``path = value``."""
    return ConfigCase(
        f"{path}={_short(value)}", _setter(path, value), field or path, kw.pop("file", "scenario.toml"), **kw
    )


def sc_missing(path: str, field: str | None = None, **kw: Any) -> ConfigCase:
    return ConfigCase(f"{path}:missing", _dropper(path), field or path, "scenario.toml", **kw)


def sc_case(id: str, mutate: Mutation, field: str, **kw: Any) -> ConfigCase:
    return ConfigCase(id, mutate, field, kw.pop("file", "scenario.toml"), **kw)


SCENARIO_CASES: list[ConfigCase] = [
    # wrong type
    sc("limits.force", "100"),
    sc("limits.force", True),
    sc("limits.force", [100.0]),
    sc("limits.force_kind", 3),
    sc("limits.moment", "x"),
    sc("misalignment.dx", "x"),
    sc("simulation.dt", "1e-4"),
    sc("simulation.integrator", 4),
    sc("peg.width", {"a": 1}),
    sc("peg", 3),
    sc("contact.stiffness", "stiff"),
    sc("motion.start_height", False),
    sc("pose.insertion_pose", "x"),
    sc("pose.insertion_pose", [0.0, 1.5]),
    sc("pose.insertion_pose[1]", "a"),
    sc("robot", 3),
    sc("robot.masses", [1.0, 2.0]),
    sc("robot.masses[0]", "x"),
    sc("robot.name", 3),
    sc("robot.joint_limits", [1.0, 2.0, 3.0], "robot.joint_limits[0]"),
    sc("sensor.kind", 1),
    # out of range
    sc("limits.force", -1.0),
    sc("limits.force", 0.0),
    sc("limits.force_kind", "bogus"),
    sc("limits.moment", -1.0),
    sc("simulation.dt", -1e-4),
    sc("simulation.dt", 0.0),
    sc("simulation.dt", 0.02),
    sc("simulation.integrator", "euler"),
    sc("simulation.rtol", 1e-4, detail='integrator = "rk4"'),
    sc_case(
        "simulation.rtol=-1 (adaptive)",
        _with(_setter("simulation.integrator", "rk4-adaptive"), _setter("simulation.rtol", -1.0)),
        "simulation.rtol",
    ),
    sc("misalignment.dz", 1.0),
    sc("misalignment.dz", -0.06),
    sc("peg.width", -0.02),
    sc("peg.width", 0.0),
    sc("peg.chamfer_width", -1e-3),
    sc("peg.chamfer_width", 0.011),
    sc("peg.chamfer_angle", 2.0),
    sc("peg.chamfer_angle", 0.0),
    sc("hole.width", 0.01),
    sc("hole.chamfer_width", -1.0),
    sc("hole.chamfer_angle", -0.1),
    sc("contact.friction", -0.1),
    sc("contact.stiffness", 0.0),
    sc("contact.damping", -1.0),
    sc("contact.friction_velocity", 0.0),
    sc("contact.sensor_height", -1.0),
    sc("motion.start_height", 0.0),
    sc("motion.start_height", 5.0),
    sc("motion.standoff", 0.1),
    sc("motion.standoff", -0.1),
    sc("motion.insertion_depth", 0.0),
    sc("motion.settle_time", -1.0),
    sc("motion.guard_speed", -1.0),
    sc("motion.guard_speed", 100.0),
    sc("pose.insertion_pose[1]", 10.0, "pose.insertion_pose[1] (theta2)"),
    sc("pose.insertion_pose", [0.0, 0.0, 0.0], "pose.insertion_pose[1]", found=POOR),
    sc("robot.masses[0]", -1.0),
    sc("robot.link_lengths[0]", 0.0),
    sc("robot.quill_full_speed", 0.0),
    sc("robot.joint_limits[0]", [1.0, 0.0], "robot.joint_limits[0][1]"),
    sc("robot.servo_stiffness[0]", 0.0),
    sc("robot.friction_velocity", -1.0),
    sc_case("sensor.kind=bogus", _setter("sensor.kind", "bogus"), "sensor.kind"),
    sc_case(
        "sensor.threshold_n with kind none",
        _with(_setter("sensor.kind", "none"), _setter("sensor.threshold_n", 1.0)),
        "sensor.threshold_n",
        detail='kind = "none"',
    ),
    sc_case(
        "sensor.threshold_n=0.1 (wrist)",
        _with(_setter("sensor.kind", "wrist"), _setter("sensor.threshold_n", 0.1)),
        "sensor.threshold_n",
    ),
    sc_case(
        "sensor.sample_period=1.5e-4 (wrist)",
        _with(_setter("sensor.kind", "wrist"), _setter("sensor.sample_period", 1.5e-4)),
        "sensor.sample_period",
    ),
    sc_case(
        "motion.standoff=start_height", _setter("motion.standoff", 0.025), "motion.standoff", load_only=True, found=POOR
    ),
    # NaN and infinities
    sc("limits.force", math.nan),
    sc("limits.force", math.inf),
    sc("limits.moment", math.nan),
    sc("simulation.dt", math.nan),
    sc("simulation.dt", math.inf),
    sc("misalignment.dx", math.nan),
    sc("misalignment.dyaw", math.inf),
    sc("peg.chamfer_angle", math.nan),
    sc("contact.friction", math.nan),
    sc("contact.sensor_height", math.inf),
    sc("motion.standoff", math.nan),
    sc("pose.insertion_pose[0]", math.nan),
    sc("robot.link_lengths[0]", math.nan),
    sc("robot.masses[2]", math.inf),
    # absurd values
    sc("limits.force", -1e308),
    sc("peg.width", 1e308),
    sc("motion.settle_time", 1e9),
    sc("robot.quill_stiffness", 1e308),
    sc("contact.stiffness", -1e308),
    # Fixed in scenario.py and contact.py after the census (documented bounds: |dx|, |dy| <= 0.05 m,
    # |dyaw| < pi/4, parts up to 1 m, dt >= 1e-7 s, an insertion past the chamfer, eps >= 1e-6 m/s).
    sc("misalignment.dx", 1e308, found=BAD),
    sc("misalignment.dy", -1e308, found=BAD),
    sc("simulation.dt", 1e-308, found=POOR),
    sc("hole.width", 1e308, found=BAD),
    sc("hole.width", 2**63 - 1, found=BAD),
    sc("hole.chamfer_width", 1e308, found=BAD),
    sc("misalignment.dyaw", 1e308, found=POOR),
    sc("motion.insertion_depth", 1e-308, found=POOR),
    sc("simulation.dt", 1e-9, load_only=True, found=BAD),
    sc("contact.friction_velocity", 1e-308, load_only=True, found=BAD),
    # unknown keys
    sc("bogus_section", {"a": 1}, detail="sections"),
    sc("limits.extra", 1.0),
    sc("simulation.bogus", 1),
    sc("misalignment.dq", 1.0),
    sc("contact.x", 1),
    sc("motion.foo", 1),
    sc("pose.other", 1),
    sc("peg.length", 0.1),
    sc("robot.bogus", 1),
    # missing required keys
    sc_missing("limits.force"),
    sc_missing("peg.width"),
    sc_missing("hole.width"),
    sc_missing("robot.masses"),
    sc_missing("robot.link_lengths"),
    sc_missing("limits", "limits.force"),
    sc_missing("peg", "peg.width"),
    # the referenced robot file
    sc("robot", "missing.toml", detail="missing.toml"),
    sc("robot", "", found=BAD),  # fixed: read as the scenario's own directory before
    sc_case(
        "robot file: not TOML", _robot_file(lambda: b"masses = = 1\n"), "<file>", file="robot.toml", detail="valid TOML"
    ),
    sc_case(
        "robot file: not UTF-8",
        _robot_file(lambda: b"\xff\xfe masses"),
        "<file>",
        file="robot.toml",
        detail="UTF-8",
        found=POOR,
    ),
    sc_case("robot file: a directory", _robot_file(None), "<file>", file="robot.toml", detail="directory", found=BAD),
    sc_case("robot file: empty", _robot_file(lambda: b""), "link_lengths", file="robot.toml"),
    sc_case("robot file: unknown key", _robot_file(_robot_with(bogus=1)), "bogus", file="robot.toml"),
    sc_case(
        "robot file: masses[0]=-1", _robot_file(_robot_with(masses=[-1.0, 12.0, 2.0])), "masses[0]", file="robot.toml"
    ),
    sc_case("robot file: masses='x'", _robot_file(_robot_with(masses="x")), "masses", file="robot.toml"),
    sc_case("robot file: inertias missing", _robot_file(_robot_with(inertias=None)), "inertias", file="robot.toml"),
    # the file as a whole
    sc_case("file: not UTF-8", _raw(b"\xff\xfe\x00[peg]\n"), "<file>", detail="UTF-8", found=POOR),
    sc_case("file: not TOML", _raw(b"[peg\nwidth = 1\n"), "<file>", detail="valid TOML"),
    sc_case("file: NUL bytes", _raw(b"\x00\x01\x02"), "<file>", detail="valid TOML"),
    sc_case("file: empty", _raw(b""), "peg.width"),
    sc_case(
        "file: duplicate key",
        _text_edit(lambda t: t.replace("[limits]\n", "[limits]\nforce = 50.0\n"), _scenario_text),
        "<file>",
        detail="valid TOML",
    ),
    sc_case(
        "file: duplicate table",
        _text_edit(lambda t: t + "\n[peg]\nwidth = 0.03\n", _scenario_text),
        "<file>",
        detail="valid TOML",
    ),
]


@pytest.mark.parametrize("case", _params(SCENARIO_CASES))
def test_a_bad_scenario_file_is_refused_naming_the_key_and_the_file(
    case: ConfigCase, tmp_path: Path, capsys: pytest.CaptureFixture[str], planned: list[Any]
) -> None:
    from peginsert.scenario import Scenario

    path = write_config(case, scenario_doc, tmp_path, "scenario.toml")
    if case.load_only:
        with pytest.raises((pg.ParameterError, pg.ConfigError)) as info:
            Scenario.from_toml(path)
        assert info.value.field == case.field and info.value.source is not None and case.file in info.value.source
        return
    run = run_cli(capsys, ["plan", "--config", path, *FAST_PLAN])
    expect_refusal(run, 2, f"{case.file}: {case.field} = ", case.detail)
    assert run.out == "" and planned == []


def test_a_perfectly_aligned_peg_is_planned_not_refused(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """Census (scenario TOML): BAD, a valid input refused with an internal message."""
    doc = scenario_doc()
    del doc["misalignment"]
    path = tmp_path / "scenario.toml"
    path.write_text(tomli_w.dumps(doc), encoding="utf-8")
    run = run_cli(capsys, ["plan", "--config", path, *FAST_PLAN])
    assert "Traceback" not in run.err
    assert run.code in (0, 1), run.err
    assert "error" not in run.err, run.err


# -- 2. the study TOML --------------------------------------------------------------------------


def st_(path: str, value: Any, field: str | None = None, **kw: Any) -> ConfigCase:
    """The default study with ``path = value``."""
    return ConfigCase(
        f"{path}={_short(value)}", _setter(path, value), field or path, kw.pop("file", "study.toml"), **kw
    )


def st_missing(path: str, field: str | None = None, **kw: Any) -> ConfigCase:
    return ConfigCase(f"{path}:missing", _dropper(path), field or path, "study.toml", **kw)


def st_case(id: str, mutate: Mutation, field: str, **kw: Any) -> ConfigCase:
    return ConfigCase(id, mutate, field, kw.pop("file", "study.toml"), **kw)


STUDY_CASES: list[ConfigCase] = [
    # [study]
    st_("study.n", 0),
    st_("study.n", -5),
    st_("study.n", 1.5),
    st_("study.n", "x"),
    st_("study.n", True),
    st_("study.n", 2**31, detail="sobol", found=POOR),  # was refused only after the nominal plan, as "n"
    st_("study.sampler", "bogus"),
    st_("study.sampler", 3),
    st_("study.seed", -1),
    st_("study.seed", "x"),
    st_("study.seed", 1.5),
    st_("study.chunk_size", 0),
    st_("study.chunk_size", -1),
    st_("study.chunk_size", "x"),
    st_("study.chunk_size", 1.5),
    st_("study.plan", "bogus"),
    st_("study.plan", 1),
    st_("study.robust_probability", 1.0),
    st_("study.robust_probability", -0.1),
    st_("study.robust_probability", math.nan),
    st_("study.robust_probability", "x"),
    st_("study.robust_samples", 0),
    st_("study.robust_heldout", -1),
    st_("study.bogus", 1),
    st_("study.scenario", 3),
    st_("study.scenario", "missing.toml", detail="missing.toml", found=POOR),  # named the missing file only
    st_("study.scenario", ".", found=BAD),  # a directory: exit 3
    st_case(
        "study.scenario: a bad scenario file", _scenario_file(_bad_peg_scenario), "peg.width", file="scenario.toml"
    ),
    st_case(
        "study.scenario: not UTF-8",
        _scenario_file(lambda: b"\xff\xfe"),
        "<file>",
        file="scenario.toml",
        detail="UTF-8",
        found=POOR,
    ),
    st_("study", 3),
    # the document
    st_("extra", {}, detail="sections"),
    st_missing("tolerances", detail="required"),
    st_("tolerances", 3),
    st_("tolerances", {}, detail="at least one quantity", found=POOR),  # without the file, after the nominal plan
    st_case("file: not UTF-8", _raw(b"[study]\nn = 1\n\xff"), "<file>", detail="UTF-8", found=POOR),
    st_case("file: not TOML", _raw(b"[study\n"), "<file>", detail="valid TOML"),
    st_case(
        "file: duplicate key",
        _text_edit(lambda t: t.replace("[study]\n", "[study]\nn = 5\n"), _study_text),
        "<file>",
        detail="valid TOML",
    ),
    # [tolerances]: unknown quantity, bad distribution, bad keys
    st_("tolerances.bogus", 1.0, detail="quantity name"),
    st_("tolerances.dx.distribution", "cauchy"),
    st_("tolerances.dx.distribution", 3),
    st_("tolerances.dx.distribution", ["normal"], found=BAD),  # TypeError: unhashable type: 'list'
    st_("tolerances.dx.distribution", {"k": 1.0}, found=BAD),  # TypeError: unhashable type: 'dict'
    st_missing("tolerances.dx.distribution"),
    st_("tolerances.dx.extra", 1),
    st_("tolerances.peg_width.mean", 0.02, detail="uniform"),
    st_("tolerances.friction", {"distribution": "fixed", "value": 0.1, "sigma": 0.1}, "tolerances.friction.sigma"),
    st_("tolerances.friction", "x"),
    st_("tolerances.friction", True),
    st_("tolerances.dx", [1.0, 2.0]),
    st_("tolerances.friction", {"distribution": "fixed"}, "tolerances.friction.value"),
    st_missing("tolerances.dx.sigma"),
    st_missing("tolerances.hole_width.bounds"),
    # reversed or malformed bounds
    st_("tolerances.dx.bounds", [1.0, -1.0]),
    st_("tolerances.hole_width.bounds", [0.02, 0.02]),
    st_("tolerances.dx.bounds", [1.0]),
    st_("tolerances.dx.bounds", "x"),
    st_("tolerances.dx.bounds", [0.0, "a"], "tolerances.dx.bounds[1]"),
    st_("tolerances.dx.bounds", [math.nan, 0.0], "tolerances.dx.bounds[0]"),
    st_("tolerances.dx.mean", 1.0, detail="inside bounds"),
    # negative, zero or non-finite sigma
    st_("tolerances.dx.sigma", -1e-5),
    st_("tolerances.dx.sigma", 0.0),
    st_("tolerances.dx.sigma", math.nan),
    st_("tolerances.dx.sigma", math.inf),
    st_("tolerances.dx.sigma", "x"),
    st_("tolerances.dx.mean", math.inf),
    # bounds out of the quantity's range
    st_("tolerances.dz.bounds", [-1.0, 1.0], "tolerances.dz.bounds[0]"),
    st_("tolerances.dyaw.bounds", [-2.0, 2.0], "tolerances.dyaw.bounds[0]"),
    st_("tolerances.peg_width.bounds", [-0.1, 0.02], "tolerances.peg_width.bounds[0]"),
    st_("tolerances.friction.bounds", [-0.1, 0.2], "tolerances.friction.bounds[0]"),
    st_("tolerances.peg_chamfer_angle.bounds", [0.5, 2.0], "tolerances.peg_chamfer_angle.bounds[1]"),
    st_("tolerances.servo_stiffness_scale.bounds", [0.0, 1.0], "tolerances.servo_stiffness_scale.bounds[0]"),
    st_("tolerances.friction", -1.0, "tolerances.friction.value"),
    st_(
        "tolerances.dz", {"distribution": "normal", "mean": 0.0, "sigma": 0.01}, "tolerances.dz.sigma", detail="bounds"
    ),
    # fixed: parts up to 1 m, and a chamfer narrower than half the peg (the core's row rule) at config time
    st_("tolerances.peg_chamfer_width.bounds[1]", 1e308, load_only=True, found=POOR),
    st_("tolerances.peg_chamfer_width.bounds[1]", 0.015, found=POOR, detail="peg_width/2 = "),
    st_("tolerances.dx.bounds[0]", -1e308, load_only=True, found=POOR),  # fixed: |dx| <= 0.05 m
    # [sensor] and [simulation]
    st_("sensor.kind", "bogus"),
    st_("sensor.noise_n", -1.0),
    st_("sensor.threshold_n", 0.1),
    st_("sensor.sample_period", 1.5e-4, found=POOR),  # was named study.sensor.sample_period
    st_("sensor.measure", "x"),
    st_("sensor.bogus", 1),
    st_("simulation", {"dt": -1.0}, "simulation.dt"),
    st_("simulation", {"dt": 0.02}, "simulation.dt"),
    st_("simulation", {"dt": "x"}, "simulation.dt"),
    st_("simulation", {"integrator": "x"}, "simulation.integrator"),
    st_("simulation", 3),
]


@pytest.mark.parametrize("case", _params(STUDY_CASES))
def test_a_bad_study_file_is_refused_naming_the_key_and_the_file(
    case: ConfigCase, tmp_path: Path, capsys: pytest.CaptureFixture[str], planned: list[Any]
) -> None:
    from peginsert.study import StudyConfig

    path = write_config(case, study_doc, tmp_path, "study.toml")
    if case.load_only:
        with pytest.raises((pg.ParameterError, pg.ConfigError)) as info:
            StudyConfig.from_toml(path)
        assert info.value.field == case.field and info.value.source is not None and case.file in info.value.source
        return
    run = run_cli(capsys, ["study", "--config", path, *SMALL_STUDY])
    expect_refusal(run, 2, f"{case.file}: {case.field} = ", case.detail)
    assert run.out == "" and planned == []


# -- 3. command-line options --------------------------------------------------------------------


@dataclass(frozen=True)
class CliCase:
    """``peginsert ARGV`` with ``{tmp}`` the case's directory, which holds ``scenario.toml`` and
    ``study.toml`` (the defaults), ``empty/`` and ``plain.txt``."""

    id: str
    argv: tuple[str, ...]
    code: int
    needles: tuple[str, ...]
    found: str = GOOD
    xfail: str | None = None


def cli_case(id: str, argv: str | Sequence[str], code: int, *needles: str, **kw: Any) -> CliCase:
    return CliCase(id, tuple(argv.split() if isinstance(argv, str) else argv), code, needles, **kw)


def study_args(*args: str) -> list[str]:
    return ["study", *SMALL_STUDY, *args]


def plan_args(*args: str) -> list[str]:
    return ["plan", *FAST_PLAN, *args]


CLI_CASES: list[CliCase] = [
    # counts
    cli_case("--n 0", study_args("--n", "0"), 2, "--n = 0", found=POOR),  # was named "n"
    cli_case("--n -5", study_args("--n", "-5"), 2, "--n = -5", found=POOR),
    cli_case("--n 1.5", study_args("--n", "1.5"), 2, "argument --n", "'1.5'"),
    cli_case("--n x", study_args("--n", "x"), 2, "argument --n", "'x'"),
    cli_case("--n 1e400", study_args("--n", "1e400"), 2, "argument --n"),
    cli_case("--n nan", study_args("--n", "nan"), 2, "argument --n"),
    cli_case("--n 1e30", study_args("--n", "1e30"), 2, "argument --n"),
    cli_case("--n 2e9 (sobol)", study_args("--n", "2e9"), 2, "--n = 2000000000", "sobol", found=POOR),  # after the plan
    cli_case("--chunk-size 0", study_args("--chunk-size", "0"), 2, "--chunk-size = 0", found=POOR),
    cli_case("--chunk-size -1", study_args("--chunk-size", "-1"), 2, "--chunk-size = -1", found=POOR),
    cli_case("--chunk-size 1.5", study_args("--chunk-size", "1.5"), 2, "argument --chunk-size"),
    cli_case("--chunk-size x", study_args("--chunk-size", "x"), 2, "argument --chunk-size"),
    cli_case("--seed x", study_args("--seed", "x"), 2, "argument --seed"),
    cli_case("--seed 1.5", study_args("--seed", "1.5"), 2, "argument --seed"),
    cli_case("--seed -1", study_args("--seed", "-1"), 2, "--seed = -1", found=POOR),
    cli_case("--sampler bogus", study_args("--sampler", "bogus"), 2, "argument --sampler", "'bogus'"),
    cli_case("--robust 2", study_args("--robust", "2"), 2, "--robust = 2.0", found=POOR),
    cli_case("--robust -0.5", study_args("--robust", "-0.5"), 2, "--robust = -0.5", found=POOR),
    cli_case("--robust 1", study_args("--robust", "1"), 2, "--robust = 1.0", found=POOR),
    cli_case("--robust nan", study_args("--robust", "nan"), 2, "--robust = nan", found=POOR),
    cli_case("--robust inf", study_args("--robust", "inf"), 2, "--robust = inf", found=POOR),
    cli_case("--robust x", study_args("--robust", "x"), 2, "argument --robust"),
    cli_case("--scheduler-timeout 0", study_args("--scheduler-timeout", "0"), 2, "argument --scheduler-timeout"),
    cli_case("--scheduler-timeout -1", study_args("--scheduler-timeout", "-1"), 2, "argument --scheduler-timeout"),
    cli_case("--scheduler-timeout x", study_args("--scheduler-timeout", "x"), 2, "argument --scheduler-timeout"),
    cli_case("--scheduler-timeout nan", study_args("--scheduler-timeout", "nan"), 2, "argument --scheduler-timeout"),
    cli_case("--scheduler-timeout 1e9", study_args("--scheduler-timeout", "1e9"), 2, "argument --scheduler-timeout"),
    cli_case(
        "--scheduler-timeout without a scheduler",
        study_args("--scheduler-timeout", "5"),
        2,
        "--scheduler-timeout 5.0 does not apply without --scheduler",
        found=POOR,
    ),  # was accepted and ignored
    # resuming
    cli_case("--resume without --out", study_args("--resume"), 2, "--resume needs --out"),
    cli_case(
        "--resume on an empty directory", study_args("--resume", "--out", "{tmp}/empty"), 2, "--resume", "{tmp}/empty"
    ),
    cli_case(
        "--resume on a missing directory",
        study_args("--resume", "--out", "{tmp}/nothing"),
        2,
        "--resume",
        "{tmp}/nothing",
    ),
    cli_case("--resume on a file", study_args("--resume", "--out", "{tmp}/plain.txt"), 2, "--resume", "plain.txt"),
    cli_case(
        "--analyze a missing directory",
        ["study", "--analyze", "{tmp}/nothing"],
        2,
        "study directory {tmp}/nothing",
        "no manifest.json",
    ),
    cli_case(
        "--analyze an empty directory",
        ["study", "--analyze", "{tmp}/empty"],
        2,
        "study directory {tmp}/empty",
        "no manifest.json",
    ),
    cli_case(
        "--analyze a file",
        ["study", "--analyze", "{tmp}/plain.txt"],
        2,
        "study directory {tmp}/plain.txt",
        "not a directory",
        found=BAD,
    ),  # was exit 3 "Not a directory"
    # what-if
    cli_case(
        "--what-if garbage", study_args("--what-if", "garbage"), 2, "what_if = 'garbage'", "QUANTITY.FIELD OP VALUE"
    ),
    cli_case("--what-if empty", study_args("--what-if", ""), 2, "what_if = ''"),
    cli_case("--what-if dx.sigma*=abc", study_args("--what-if", "dx.sigma*=abc"), 2, "what_if = 'dx.sigma*=abc'"),
    cli_case("--what-if dx.foo=1", study_args("--what-if", "dx.foo=1"), 2, "what_if.dx = 'foo'", "sigma, mean, bounds"),
    cli_case(
        "--what-if bogus.sigma*=0.5", study_args("--what-if", "bogus.sigma*=0.5"), 2, "what_if = 'bogus'", "varies"
    ),
    cli_case(
        "--what-if fixed quantity",
        study_args("--what-if", "hole_chamfer_width.sigma*=2"),
        2,
        "what_if = 'hole_chamfer_width'",
        "varies",
    ),
    cli_case("--what-if dx.sigma*=-1", study_args("--what-if", "dx.sigma*=-1"), 2, "what_if.dx.sigma = ", "> 0"),
    cli_case(
        "--what-if dx.sigma*=nan", study_args("--what-if", "dx.sigma*=nan"), 2, "what_if.dx.sigma = nan", found=POOR
    ),
    cli_case(
        "--what-if dx.sigma=inf", study_args("--what-if", "dx.sigma=inf"), 2, "what_if.dx.sigma = inf", found=POOR
    ),
    cli_case("--what-if dx.bounds*=2", study_args("--what-if", "dx.bounds*=2"), 2, "what_if.dx.bounds = ", "[LO, HI]"),
    cli_case(
        "--what-if dx.bounds=[1,-1]",
        study_args("--what-if", "dx.bounds=[1,-1]"),
        2,
        "what_if.dx.bounds = ",
        "lower < upper",
    ),
    cli_case("--what-if dz.bounds=[-1,1]", study_args("--what-if", "dz.bounds=[-1, 1]"), 2, "what_if.dz.bounds = "),
    cli_case("--what-if dx.mean=1", study_args("--what-if", "dx.mean=1"), 2, "what_if.dx.mean = 1.0", "inside bounds"),
    cli_case(
        "--what-if a missing TOML",
        study_args("--what-if", "{tmp}/missing.toml"),
        2,
        "--what-if = ",
        "missing.toml",
        found=POOR,
    ),  # named the file, not the option
    cli_case(
        "--what-if a bad TOML", study_args("--what-if", "{tmp}/whatif.toml"), 2, "whatif.toml: tolerances.dx.sigma = "
    ),
    # input files
    cli_case("study --config missing", study_args("--config", "{tmp}/missing.toml"), 2, "--config = ", "missing.toml"),
    cli_case("study --config a directory", study_args("--config", "{tmp}/empty"), 2, "--config = ", "directory"),
    cli_case("plan --config missing", plan_args("--config", "{tmp}/missing.toml"), 2, "--config = ", "missing.toml"),
    cli_case("plan --config a directory", plan_args("--config", "{tmp}"), 2, "--config = ", "directory"),
    cli_case(
        "plan --config /dev/null", plan_args("--config", "/dev/null"), 2, "--config = '/dev/null'", "regular file"
    ),
    cli_case("plan --config a FIFO", plan_args("--config", "{tmp}/fifo"), 2, "--config = ", "FIFO"),
    cli_case(
        "response --robot missing", ["response", "--robot", "{tmp}/missing.toml"], 2, "--robot = ", "missing.toml"
    ),
    cli_case("response --robot a directory", ["response", "--robot", "{tmp}/empty"], 2, "--robot = ", "directory"),
    cli_case("response --robot a scenario", ["response", "--robot", "{tmp}/scenario.toml"], 2, "scenario.toml: "),
    # --write-config writes the default file and exits: another option given with it was ignored
    cli_case(
        "plan --write-config with --json",
        ["plan", "--write-config", "{tmp}/w.toml", "--json"],
        2,
        "--json does not apply with --write-config",
        found=POOR,
    ),
    cli_case(
        "study --write-config with --n",
        ["study", "--write-config", "{tmp}/w.toml", "--n", "5"],
        2,
        "--n 5 does not apply with --write-config",
        found=POOR,
    ),
    # commands and other options
    cli_case("no command", [], 2, "a command is required", found=POOR),  # was exit 2 with the help on stdout only
    cli_case("bogus command", ["bogus"], 2, "invalid choice: 'bogus'"),
    cli_case("plan --bogus", plan_args("--bogus"), 2, "unrecognized arguments: --bogus"),
    cli_case("study --bogus", study_args("--bogus"), 2, "unrecognized arguments: --bogus"),
    # the response's options were named as simulate_response's arguments (dt, q0[0], wrench[0])
    cli_case("response --dt 0", ["response", "--dt", "0"], 2, "--dt = 0.0", found=POOR),
    cli_case("response --dt -1", ["response", "--dt", "-1"], 2, "--dt = -1.0", found=POOR),
    cli_case("response --dt x", ["response", "--dt", "x"], 2, "argument --dt"),
    cli_case("response --duration -1", ["response", "--duration", "-1"], 2, "--duration = -1.0", found=POOR),
    cli_case("response --duration nan", ["response", "--duration", "nan"], 2, "--duration = nan", found=POOR),
    cli_case("response --pose nan 1 1", ["response", "--pose", "nan", "1", "1"], 2, "--pose[0] = nan", found=POOR),
    cli_case(
        "response --pose 0 200 0",
        ["response", "--pose", "0", "200", "0"],
        2,
        "--pose[1] (theta2) = ",
        "(rad)",
        found=POOR,
    ),
    cli_case("response --pose 0 1", ["response", "--pose", "0", "1"], 2, "argument --pose"),
    cli_case(
        "response --wrench inf 0 0", ["response", "--wrench", "inf", "0", "0"], 2, "--wrench[0] = inf", found=POOR
    ),
    cli_case("response --frame x", ["response", "--frame", "x"], 2, "argument --frame"),
]


@pytest.fixture
def cli_dir(tmp_path: Path) -> Path:
    (tmp_path / "scenario.toml").write_text(_scenario_text(), encoding="utf-8")
    (tmp_path / "study.toml").write_text(_study_text(), encoding="utf-8")
    (tmp_path / "empty").mkdir()
    (tmp_path / "plain.txt").write_text("not a study\n", encoding="utf-8")
    (tmp_path / "whatif.toml").write_text('[tolerances]\ndx = { distribution = "normal", mean = 0.0, sigma = -1.0 }\n')
    os.mkfifo(tmp_path / "fifo")
    return tmp_path


@pytest.mark.parametrize("case", _params(CLI_CASES))
def test_a_bad_option_is_refused_naming_the_option(
    case: CliCase, cli_dir: Path, capsys: pytest.CaptureFixture[str], planned: list[Any]
) -> None:
    argv = [a.format(tmp=cli_dir) for a in case.argv]
    run = run_cli(capsys, argv)
    expect_refusal(run, case.code, *(n.format(tmp=cli_dir) for n in case.needles))
    assert planned == []


def test_outputs_beyond_the_machines_memory_are_one_line_not_a_traceback(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    """The core refuses outputs larger than the machine's memory with a MemoryError naming the
    sizes (``response --dt 1e-9`` on a machine under 48 GB); the command line prints it as one
    line, exit 2 (before: the whole traceback). Raised here whatever this machine's memory."""
    import peginsert.cli.response as response

    said = "simulate_response: the outputs need 4.800e10 bytes, more than this machine's memory"

    def refuse(*args: object, **kwargs: object) -> object:
        raise MemoryError(said)

    monkeypatch.setattr(response, "simulate_response", refuse)
    run = run_cli(capsys, ["response", "--dt", "1e-9"])
    expect_refusal(run, 2, said)
    assert "Traceback" not in run.err


def test_the_response_at_the_stretched_pose_prints_no_numeric_warning(capsys: pytest.CaptureFixture[str]) -> None:
    """theta2 = 0: the arm is rigid along itself, its stiffness there infinite, without a
    divide-by-zero warning (census: POOR before, the warning on stderr with exit 0)."""
    run = run_cli(capsys, ["response", "--pose", "0", "0", "0", "--duration", "0.01"])
    assert run.code == 0 and "Traceback" not in run.err
    assert "warning" not in run.err, run.err
    assert "inf N/mm" in run.out


# -- 4. the Python API --------------------------------------------------------------------------


@dataclass(frozen=True)
class ApiCase:
    id: str
    call: Callable[[], Any]
    cls: type[BaseException]
    #: The error's ``field`` (a PeginsertError) or a substring of its message (another class).
    field: str
    found: str = GOOD
    xfail: str | None = None


def api(id: str, call: Callable[[], Any], cls: type[BaseException], field: str, **kw: Any) -> ApiCase:
    return ApiCase(id, call, cls, field, **kw)


@functools.cache
def _scenario() -> Any:
    from peginsert.scenario import Scenario

    return Scenario.default()


def _scenario_mapping(**changes: Any) -> dict[str, Any]:
    doc = scenario_doc()
    for path, value in changes.items():
        set_key(doc, path.replace("__", "."), value)
    return doc


def _scara(**changes: Any) -> Any:
    return pg.Scara(**{**pg.Scara.adept_one().to_dict(), **changes})


@functools.cache
def _study_config() -> Any:
    from peginsert.study import StudyConfig

    return StudyConfig.default()


def _spec() -> Any:
    from peginsert.study import Tolerance, ToleranceSpec

    return ToleranceSpec((Tolerance.normal("dx", 0.0, 1e-4), Tolerance.uniform("friction", 0.1, 0.3)))


def _study(**kw: Any) -> Any:
    from study_double import ClosedFormEvaluator

    from peginsert.study import run_study

    args: dict[str, Any] = {"n": 16, "progress": False}
    return run_study(kw.pop("spec", _spec()), kw.pop("evaluator", ClosedFormEvaluator()), **(args | kw))


def _batch(**kw: Any) -> Any:
    from peginsert.insertion import SCENARIO_COLUMNS, simulate_insertion_batch
    from peginsert.profile import CommandProfile

    s = _scenario()
    rows = kw.pop("scenarios", None)
    if rows is None:
        rows = np.tile(s.row(), (2, 1))
    elif callable(rows):
        rows = rows(len(SCENARIO_COLUMNS))
    cmd = CommandProfile.move(-0.001, 0.0005, 0.01, 1.0)
    args: dict[str, Any] = {"duration": 0.001}
    return simulate_insertion_batch(
        kw.pop("robot", s.robot), kw.pop("q0", s.q0), rows, kw.pop("commands", [cmd]), **(args | kw)
    )


def _tol(kind: str, *args: Any, **kw: Any) -> Any:
    """``Tolerance.KIND(*args, **kw)``; kind ``""``: the constructor itself."""
    from peginsert.study import Tolerance

    return (getattr(Tolerance, kind) if kind else Tolerance)(*args, **kw)


def _study_api() -> Any:
    import peginsert.study

    return peginsert.study


def _mapping_scenario(doc: Any, **kw: Any) -> Any:
    from peginsert.scenario import Scenario

    return Scenario.from_mapping(doc, **kw)


def _plan(scenario: Any) -> Any:
    from peginsert.planner import plan_insertion

    return plan_insertion(scenario)


API_CASES: list[ApiCase] = [
    # Scenario.from_mapping and Scenario
    api("Scenario.from_mapping(3)", lambda: _mapping_scenario(3), pg.ConfigError, "<document>"),
    api("Scenario.from_mapping([])", lambda: _mapping_scenario([]), pg.ConfigError, "<document>"),
    api("Scenario.from_mapping({})", lambda: _mapping_scenario({}), pg.ConfigError, "peg.width"),
    api(
        "Scenario.from_mapping robot=1", lambda: _mapping_scenario(_scenario_mapping(robot=1)), pg.ConfigError, "robot"
    ),
    api(
        "Scenario.from_mapping unknown section",
        lambda: _mapping_scenario(_scenario_mapping(bogus={})),
        pg.ConfigError,
        "bogus",
    ),
    api(
        "Scenario.from_mapping limits.force=-1",
        lambda: _mapping_scenario(_scenario_mapping(limits__force=-1.0)),
        pg.ParameterError,
        "limits.force",
    ),
    api(
        "Scenario.from_mapping misalignment.dx=nan",
        lambda: _mapping_scenario(_scenario_mapping(misalignment__dx=math.nan)),
        pg.ParameterError,
        "misalignment.dx",
    ),
    api(
        "Scenario.from_mapping robot.masses[0]=0",
        lambda: _mapping_scenario(_scenario_mapping(robot__masses=[0.0, 1.0, 1.0])),
        pg.ParameterError,
        "robot.masses[0]",
    ),
    api(
        "Scenario.replace force_limit='100'",
        lambda: _scenario().replace(force_limit="100"),
        pg.ParameterError,
        "force_limit",
    ),
    api("Scenario.replace dt=nan", lambda: _scenario().replace(dt=math.nan), pg.ParameterError, "dt"),
    api("Scenario.replace robot='adept'", lambda: _scenario().replace(robot="adept"), pg.ParameterError, "robot"),
    # objects of the wrong type were an AttributeError from deep inside
    api("Scenario.replace peg=None", lambda: _scenario().replace(peg=None), pg.ParameterError, "peg", found=POOR),
    api("Scenario.replace hole=5", lambda: _scenario().replace(hole=5), pg.ParameterError, "hole", found=POOR),
    api(
        "Scenario.replace misalignment=tuple",
        lambda: _scenario().replace(misalignment=(0.0, 0.0, 0.0)),
        pg.ParameterError,
        "misalignment",
        found=POOR,
    ),
    api("Scenario.replace contact=None", lambda: _scenario().replace(contact=None), pg.ParameterError, "contact"),
    api(
        "plan_insertion baseline='no'",
        lambda: pg.plan_insertion(_scenario(), baseline="no"),
        pg.ParameterError,
        "baseline",
        found=POOR,
    ),  # was taken as True
    api(
        "StudyConfig.replace scenario='default'",
        lambda: _study_config().replace(scenario="default"),
        pg.ParameterError,
        "scenario",
        found=POOR,
    ),
    api(
        "StudyConfig.replace tolerances=None",
        lambda: _study_config().replace(tolerances=None),
        pg.ParameterError,
        "tolerances",
        found=POOR,
    ),
    api(
        "Scenario.replace pose of 2",
        lambda: _scenario().replace(insertion_pose=(0.0, 1.0)),
        pg.ParameterError,
        "insertion_pose",
    ),
    api(
        "Scenario.replace force_limit_kind",
        lambda: _scenario().replace(force_limit_kind="x"),
        pg.ParameterError,
        "force_limit_kind",
    ),
    api("Scenario.replace sensor='x'", lambda: _scenario().replace(sensor="x"), pg.ParameterError, "sensor"),
    # plan_insertion with wrong types
    api("plan_insertion('scenario.toml')", lambda: _plan("scenario.toml"), pg.ParameterError, "scenario", found=BAD),
    api("plan_insertion(None)", lambda: _plan(None), pg.ParameterError, "scenario", found=BAD),
    api("plan_insertion(a mapping)", lambda: _plan(scenario_doc()), pg.ParameterError, "scenario", found=BAD),
    # run_study
    api("run_study n=0", lambda: _study(n=0), pg.ParameterError, "n"),
    api("run_study n=-1", lambda: _study(n=-1), pg.ParameterError, "n"),
    api("run_study n=1.5", lambda: _study(n=1.5), pg.ParameterError, "n"),
    api("run_study n='10'", lambda: _study(n="10"), pg.ParameterError, "n"),
    api("run_study n=True", lambda: _study(n=True), pg.ParameterError, "n"),
    api("run_study n=2**31 sobol", lambda: _study(n=2**31), pg.ParameterError, "n"),
    api("run_study chunk_size=0", lambda: _study(chunk_size=0), pg.ParameterError, "chunk_size"),
    api("run_study chunk_size=1.5", lambda: _study(chunk_size=1.5), pg.ParameterError, "chunk_size"),
    api("run_study sampler='halton'", lambda: _study(sampler="halton"), pg.ParameterError, "sampler"),
    api("run_study sampler=3", lambda: _study(sampler=3), pg.ParameterError, "sampler"),
    api("run_study seed=-1", lambda: _study(seed=-1), pg.ParameterError, "seed"),
    api("run_study seed='x'", lambda: _study(seed="x"), pg.ParameterError, "seed"),
    api("run_study seed=1.5", lambda: _study(seed=1.5), pg.ParameterError, "seed"),
    api("run_study executor='bogus'", lambda: _study(executor="bogus"), pg.ParameterError, "executor"),
    api("run_study executor=3", lambda: _study(executor=3), pg.ParameterError, "executor"),
    api("run_study workers=0", lambda: _study(executor="threads", workers=0), pg.ParameterError, "workers"),
    api("run_study evaluator=object()", lambda: _study(evaluator=object()), pg.ParameterError, "evaluator"),
    api("run_study resume without out_dir", lambda: _study(resume=True), pg.ParameterError, "resume"),
    api("run_study confidence=1.5", lambda: _study(confidence=1.5), pg.ParameterError, "confidence"),
    api(
        "run_study scheduler_timeout_s=0",
        lambda: _study(executor="dask", scheduler="tcp://127.0.0.1:1", scheduler_timeout_s=0),
        pg.ParameterError,
        "scheduler_timeout_s",
    ),
    api("run_study spec=3", lambda: _study(spec=3), pg.ConfigError, "spec"),
    api("run_study empty spec", lambda: _study(spec={}), pg.ConfigError, "tolerances"),
    api("run_study spec a missing file", lambda: _study(spec="/nonexistent/study.toml"), pg.ConfigError, "<file>"),
    # ToleranceSpec and Tolerance constructors
    api(
        "Tolerance.normal unknown quantity",
        lambda: _tol("normal", "bogus", 0.0, 1.0),
        pg.ConfigError,
        "tolerances.bogus",
    ),
    api("Tolerance.normal sigma<0", lambda: _tol("normal", "dx", 0.0, -1.0), pg.ParameterError, "tolerances.dx.sigma"),
    api("Tolerance.normal sigma=0", lambda: _tol("normal", "dx", 0.0, 0.0), pg.ParameterError, "tolerances.dx.sigma"),
    api(
        "Tolerance.normal sigma=nan",
        lambda: _tol("normal", "dx", 0.0, math.nan),
        pg.ParameterError,
        "tolerances.dx.sigma",
    ),
    api("Tolerance.normal sigma='x'", lambda: _tol("normal", "dx", 0.0, "x"), pg.ConfigError, "tolerances.dx.sigma"),
    api(
        "Tolerance.normal mean=inf",
        lambda: _tol("normal", "dx", math.inf, 1.0),
        pg.ParameterError,
        "tolerances.dx.mean",
    ),
    api(
        "Tolerance.normal reversed bounds",
        lambda: _tol("normal", "dx", 0.0, 1.0, (1.0, -1.0)),
        pg.ParameterError,
        "tolerances.dx.bounds",
    ),
    api(
        "Tolerance.normal 3 bounds",
        lambda: _tol("normal", "dx", 0.0, 1.0, (1.0, -1.0, 2.0)),
        pg.ConfigError,
        "tolerances.dx.bounds",
    ),
    api(
        "Tolerance.normal mean outside bounds",
        lambda: _tol("normal", "dx", 0.04, 0.01, (-0.01, 0.01)),
        pg.ParameterError,
        "tolerances.dx.mean",
    ),
    api(
        "Tolerance.normal dz too wide", lambda: _tol("normal", "dz", 0.0, 1.0), pg.ParameterError, "tolerances.dz.sigma"
    ),
    api(
        "Tolerance.uniform reversed",
        lambda: _tol("uniform", "dx", 1.0, -1.0),
        pg.ParameterError,
        "tolerances.dx.bounds",
    ),
    api("Tolerance.uniform empty", lambda: _tol("uniform", "dx", 1.0, 1.0), pg.ParameterError, "tolerances.dx.bounds"),
    api(
        "Tolerance.uniform nan",
        lambda: _tol("uniform", "dx", math.nan, 1.0),
        pg.ParameterError,
        "tolerances.dx.bounds[0]",
    ),
    api(
        "Tolerance.uniform dyaw out of range",
        lambda: _tol("uniform", "dyaw", -1.0, 1.0),
        pg.ParameterError,
        "tolerances.dyaw.bounds[0]",
    ),
    api(
        "Tolerance.uniform peg_width<0",
        lambda: _tol("uniform", "peg_width", -1.0, 1.0),
        pg.ParameterError,
        "tolerances.peg_width.bounds[0]",
    ),
    api(
        "Tolerance.fixed friction<0",
        lambda: _tol("fixed", "friction", -0.1),
        pg.ParameterError,
        "tolerances.friction.value",
    ),
    api(
        "Tolerance.fixed nan",
        lambda: _tol("fixed", "friction", math.nan),
        pg.ParameterError,
        "tolerances.friction.value",
    ),
    api("Tolerance.fixed True", lambda: _tol("fixed", "friction", True), pg.ConfigError, "tolerances.friction.value"),
    api(
        "Tolerance bad distribution",
        lambda: _tol("", "dx", "cauchy", mean=0.0, sigma=1.0),
        pg.ConfigError,
        "tolerances.dx.distribution",
    ),
    api(
        "Tolerance distribution a list",
        lambda: _tol("", "dx", ["normal"], mean=0.0, sigma=1.0),
        pg.ConfigError,
        "tolerances.dx.distribution",
        found=BAD,
    ),  # TypeError: unhashable type
    api(
        "Tolerance fixed with sigma",
        lambda: _tol("", "dx", "fixed", value=0.0, sigma=1.0),
        pg.ConfigError,
        "tolerances.dx.sigma",
    ),
    api(
        "ToleranceSpec duplicate",
        lambda: _study_api().ToleranceSpec([_tol("fixed", "dx", 0.0), _tol("fixed", "dx", 0.001)]),
        pg.ConfigError,
        "tolerances.dx",
    ),
    api("ToleranceSpec of a number", lambda: _study_api().ToleranceSpec([3]), pg.ConfigError, "tolerances"),
    api(
        "ToleranceSpec.from_mapping(3)",
        lambda: _study_api().ToleranceSpec.from_mapping(3),
        pg.ConfigError,
        "tolerances",
    ),
    api("ToleranceSpec.coerce(3)", lambda: _study_api().ToleranceSpec.coerce(3), pg.ConfigError, "spec"),
    api(
        "StudyConfig.from_mapping(3)",
        lambda: _study_api().StudyConfig.from_mapping(3),
        pg.ConfigError,
        "<document>",
        found=BAD,
    ),  # was TypeError: 'int' object is not iterable
    api("StudyConfig replace n=0", lambda: _study_api().StudyConfig.default().replace(n=0), pg.ParameterError, "n"),
    # Scara and its files
    api("Scara masses[0]<0", lambda: _scara(masses=(-1.0, 1.0, 1.0)), pg.ParameterError, "masses[0]"),
    api("Scara 2 masses", lambda: _scara(masses=(1.0, 1.0)), pg.ShapeError, "masses"),
    api("Scara masses='abc'", lambda: _scara(masses="abc"), pg.ShapeError, "masses"),
    api("Scara masses[0]=nan", lambda: _scara(masses=(math.nan, 1.0, 1.0)), pg.ParameterError, "masses[0]"),
    api("Scara masses[0]=object()", lambda: _scara(masses=(object(), 1.0, 1.0)), pg.ParameterError, "masses[0]"),
    api("Scara masses[0]=True", lambda: _scara(masses=(True, 1.0, 1.0)), pg.ParameterError, "masses[0]"),
    api("Scara masses of shape (3, 2)", lambda: _scara(masses=np.ones((3, 2))), pg.ShapeError, "masses", found=POOR),
    api(
        "Scara link_lengths[0]=inf", lambda: _scara(link_lengths=(math.inf, 0.3)), pg.ParameterError, "link_lengths[0]"
    ),
    api("Scara quill_mass='2'", lambda: _scara(quill_mass="2"), pg.ParameterError, "quill_mass"),
    api("Scara quill_mass=None", lambda: _scara(quill_mass=None), pg.ParameterError, "quill_mass"),
    api("Scara quill_full_speed=0", lambda: _scara(quill_full_speed=0.0), pg.ParameterError, "quill_full_speed"),
    api("Scara quill_stiffness=1e308", lambda: _scara(quill_stiffness=1e308), pg.ParameterError, "quill_stiffness"),
    api("Scara inertias[0]=1e-308", lambda: _scara(inertias=(1e-308, 1.0, 1.0)), pg.ParameterError, "inertias[0]"),
    api("Scara name=3", lambda: _scara(name=3), pg.ParameterError, "name"),
    api(
        "Scara reversed joint limits",
        lambda: _scara(joint_limits=((1.0, 0.0),) * 3),
        pg.ParameterError,
        "joint_limits[0][1]",
    ),
    api(
        "Scara joint_limits of numbers", lambda: _scara(joint_limits=(1.0, 2.0, 3.0)), pg.ShapeError, "joint_limits[0]"
    ),
    api("Scara unknown keyword", lambda: _scara(bogus=1), TypeError, "'bogus'"),
    api("Scara missing keywords", lambda: pg.Scara(masses=(1.0, 1.0, 1.0)), TypeError, "link_lengths"),  # type: ignore[call-arg]
    api("Scara.replace unknown", lambda: pg.Scara.adept_one().replace(bogus=1), pg.ConfigError, "bogus"),
    api(
        "Scara.replace masses[0]=0",
        lambda: pg.Scara.adept_one().replace(masses=(0.0, 1.0, 1.0)),
        pg.ParameterError,
        "masses[0]",
    ),
    api("Scara.from_mapping(3)", lambda: pg.Scara.from_mapping(3), pg.ConfigError, "robot"),  # type: ignore[arg-type]
    api("Scara.from_toml missing", lambda: pg.Scara.from_toml("/nonexistent/robot.toml"), pg.ConfigError, "<file>"),
    api(
        "Scara.check_pose nan", lambda: pg.Scara.adept_one().check_pose((math.nan, 1.0, 1.0)), pg.ParameterError, "q[0]"
    ),
    api("Peg width<0", lambda: pg.Peg(width=-1.0), pg.ParameterError, "peg.width"),
    api("Hole width='x'", lambda: pg.Hole(width="x"), pg.ParameterError, "hole.width"),  # type: ignore[arg-type]
    api("Misalignment shapes", lambda: pg.Misalignment(np.zeros(3), np.zeros(2), 0.0), pg.ShapeError, "mis"),
    # simulate_insertion_batch with wrong shapes and values
    api("batch rows of one dimension", lambda: _batch(scenarios=lambda k: np.zeros(k)), pg.ShapeError, "scenarios"),
    api(
        "batch rows one column short",
        lambda: _batch(scenarios=lambda k: np.zeros((2, k - 1))),
        pg.ShapeError,
        "scenarios",
    ),
    api(
        "batch rows of three dimensions",
        lambda: _batch(scenarios=lambda k: np.zeros((2, k, 1))),
        pg.ShapeError,
        "scenarios",
    ),
    api("batch rows a string", lambda: _batch(scenarios="abc"), pg.ShapeError, "scenarios"),
    api(
        "batch rows nan",
        lambda: _batch(scenarios=lambda k: np.full((2, k), np.nan)),
        pg.ParameterError,
        "scenarios[0][0] (dx)",
    ),
    api("batch q0 of 2", lambda: _batch(q0=np.zeros(2)), pg.ShapeError, "q0"),
    api("batch q0 nan", lambda: _batch(q0=[math.nan, 1.0, 0.0]), pg.ParameterError, "q0[0]"),
    api("batch robot a string", lambda: _batch(robot="robot"), pg.ParameterError, "robot"),
    api("batch no commands", lambda: _batch(commands=[]), pg.ParameterError, "commands"),
    api("batch commands of strings", lambda: _batch(commands=["x"]), pg.ParameterError, "commands"),
    api("batch command_ids of 3", lambda: _batch(command_ids=[0, 0, 0]), pg.ParameterError, "command_ids"),
    api("batch command_ids out of range", lambda: _batch(command_ids=[0, 5]), pg.ParameterError, "command_ids[1]"),
    api("batch case_keys of 1", lambda: _batch(case_keys=[0]), pg.ParameterError, "case_keys"),
    api("batch dt=0", lambda: _batch(dt=0.0), pg.ParameterError, "dt"),
    api("batch duration<0", lambda: _batch(duration=-1.0), pg.ParameterError, "duration"),
    api("batch duration=1e308", lambda: _batch(duration=1e308), pg.ParameterError, "duration"),
    api("batch sample_every=0", lambda: _batch(sample_every=0), pg.ParameterError, "sample_every"),
    api("batch threads=0", lambda: _batch(threads=0), pg.ParameterError, "threads"),
    api(
        "batch abort_above bad kind",
        lambda: _batch(abort_above=("x", 1.0)),
        pg.ParameterError,
        "abort_above[0]",
        found=POOR,
    ),
    api("batch sensor a string", lambda: _batch(sensor="x"), pg.ParameterError, "sensor"),
    api("batch case_keys=-1", lambda: _batch(case_keys=[-1, 0]), pg.ParameterError, "case_keys", found=BAD),
    api("batch sample_every=-1", lambda: _batch(sample_every=-1), pg.ParameterError, "sample_every", found=BAD),
    api("batch threads=-1", lambda: _batch(threads=-1), pg.ParameterError, "threads", found=BAD),
    api("batch abort_above=3", lambda: _batch(abort_above=3), pg.ParameterError, "abort_above", found=BAD),
    api(
        "response batch q0s of 2 columns",
        lambda: pg.simulate_response_batch(pg.Scara.adept_one(), np.zeros((2, 2)), np.zeros((2, 3)), duration=0.01),
        pg.ShapeError,
        "q0s",
    ),
    api(
        "response batch wrenches of 3 rows",
        lambda: pg.simulate_response_batch(
            pg.Scara.adept_one(), np.zeros((2, 3)) + [0.0, 1.5, 0.0], np.zeros((3, 3)), duration=0.01
        ),
        pg.ShapeError,
        "wrenches",
    ),
    api(
        "response frame='x'",
        lambda: pg.simulate_response(
            pg.Scara.adept_one(), [0.0, 1.5, 0.0], [20.0, 0.0, 0.0], duration=0.01, wrench_frame="x"
        ),
        pg.ParameterError,
        "wrench_frame",
    ),  # type: ignore[arg-type]
]


@pytest.mark.parametrize("case", _params(API_CASES))
def test_a_bad_argument_raises_the_class_naming_the_field(case: ApiCase) -> None:
    with pytest.raises(BaseException) as info:  # noqa: PT011 - the class is checked below, exactly
        case.call()
    err = info.value
    assert isinstance(err, case.cls), (type(err).__name__, err)
    if isinstance(err, pg.PeginsertError):
        assert isinstance(err, (pg.ParameterError, pg.ConfigError))  # the classes with fields
        assert err.field == case.field, (err.field, str(err))
        assert err.field in str(err) and err.allowed and err.allowed in str(err)
    else:
        assert case.field in str(err), str(err)


# -- 5. output paths ---------------------------------------------------------------------------


OUTPUT_CASES: list[CliCase] = [
    cli_case("--csv into a missing directory", plan_args("--csv", "{tmp}/nothing/plan.csv"), 2, "--csv = ", "nothing"),
    cli_case("--csv a directory", plan_args("--csv", "{tmp}/empty"), 2, "--csv = ", "not a directory"),
    cli_case(
        "--csv the input itself",
        plan_args("--config", "{tmp}/scenario.toml", "--csv", "{tmp}/scenario.toml"),
        2,
        "--csv = ",
        "the input",
    ),
    cli_case("--csv a device", plan_args("--csv", "/dev/null"), 2, "--csv = '/dev/null'"),
    cli_case(
        "--vplus into a missing directory", plan_args("--vplus", "{tmp}/nothing/plan.v2"), 2, "--vplus = ", "nothing"
    ),
    cli_case("--vplus a directory", plan_args("--vplus", "{tmp}/empty"), 2, "--vplus = ", "not a directory"),
    cli_case(
        "--vplus the input itself",
        plan_args("--config", "{tmp}/scenario.toml", "--vplus", "{tmp}/scenario.toml"),
        2,
        "--vplus = ",
        "the input",
    ),
    cli_case("--plot wrong suffix", plan_args("--plot", "{tmp}/plan.txt"), 2, "--plot = ", ".png"),
    cli_case(
        "--plot into a missing directory", plan_args("--plot", "{tmp}/nothing/plan.png"), 2, "--plot = ", "nothing"
    ),
    cli_case("--plot a directory", plan_args("--plot", "{tmp}/empty"), 2, "--plot = ", "not a directory"),
    cli_case(
        "--plot the input itself",
        plan_args("--config", "{tmp}/scenario.toml", "--plot", "{tmp}/scenario.toml"),
        2,
        "--plot = ",
    ),
    cli_case("study --plot wrong suffix", study_args("--plot", "{tmp}/study.pdfx"), 2, "--plot = ", ".png"),
    cli_case("study --plot a directory", study_args("--plot", "{tmp}/empty"), 2, "--plot = ", "not a directory"),
    cli_case("response --plot wrong suffix", ["response", "--plot", "{tmp}/r.txt"], 2, "--plot = ", ".png"),
    cli_case(
        "plan --write-config an existing file",
        ["plan", "--write-config", "{tmp}/scenario.toml"],
        2,
        "--write-config = ",
        "--force",
    ),
    cli_case(
        "plan --write-config into a missing directory",
        ["plan", "--write-config", "{tmp}/nothing/s.toml"],
        2,
        "--write-config = ",
        "nothing",
    ),
    cli_case(
        "plan --write-config a directory",
        ["plan", "--write-config", "{tmp}/empty"],
        2,
        "--write-config = ",
        "not a directory",
    ),
    cli_case(
        "plan --write-config --force the input",
        ["plan", "--config", "{tmp}/scenario.toml", "--write-config", "{tmp}/scenario.toml", "--force"],
        2,
        "--write-config = ",
        "the input",
    ),
    cli_case(
        "study --write-config an existing file",
        ["study", "--write-config", "{tmp}/study.toml"],
        2,
        "--write-config = ",
        "--force",
    ),
    cli_case(
        "study --write-config into a missing directory",
        ["study", "--write-config", "{tmp}/nothing/s.toml"],
        2,
        "--write-config = ",
        "nothing",
    ),
    cli_case(
        "study --write-config a directory",
        ["study", "--write-config", "{tmp}/empty"],
        2,
        "--write-config = ",
        "not a directory",
    ),
    cli_case(
        "study --out a file",
        study_args("--out", "{tmp}/plain.txt"),
        2,
        "study directory {tmp}/plain.txt",
        "not a directory",
        found=POOR,
    ),  # was refused after the nominal plan, "cannot create it (File exists)"
    cli_case(
        "study --out a directory of other files",
        study_args("--out", "{tmp}"),
        2,
        "study directory {tmp}",
        "not empty",
        found=POOR,
    ),  # was refused only after the nominal plan
]

_UNWRITABLE = [
    cli_case(
        "--csv into an unwritable directory", plan_args("--csv", "{tmp}/locked/plan.csv"), 2, "--csv = ", "writable"
    ),
    cli_case(
        "--plot into an unwritable directory", plan_args("--plot", "{tmp}/locked/plan.png"), 2, "--plot = ", "writable"
    ),
    cli_case(
        "--write-config into an unwritable directory",
        ["plan", "--write-config", "{tmp}/locked/s.toml"],
        2,
        "--write-config = ",
        "writable",
    ),
]
_ROOT = hasattr(os, "geteuid") and os.geteuid() == 0


@pytest.mark.parametrize("case", _params(OUTPUT_CASES))
def test_an_output_that_cannot_be_written_is_refused_before_any_work(
    case: CliCase, cli_dir: Path, capsys: pytest.CaptureFixture[str], planned: list[Any]
) -> None:
    before = {p.name: p.read_bytes() for p in cli_dir.iterdir() if p.is_file() and p.name != "fifo"}
    run = run_cli(capsys, [a.format(tmp=cli_dir) for a in case.argv])
    expect_refusal(run, case.code, *(n.format(tmp=cli_dir) for n in case.needles))
    assert run.out == "" and planned == []
    assert {p.name: p.read_bytes() for p in cli_dir.iterdir() if p.is_file() and p.name != "fifo"} == before


@pytest.mark.skipif(_ROOT, reason="root may write into any directory")
@pytest.mark.parametrize("case", _params(_UNWRITABLE))
def test_an_output_in_an_unwritable_directory_is_refused(
    case: CliCase, cli_dir: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    locked = cli_dir / "locked"
    locked.mkdir()
    locked.chmod(0o555)
    try:
        run = run_cli(capsys, [a.format(tmp=cli_dir) for a in case.argv])
        expect_refusal(run, case.code, *case.needles)
        assert list(locked.iterdir()) == []
    finally:
        locked.chmod(0o755)


# -- 6. storage faults --------------------------------------------------------------------------


@pytest.fixture(scope="module")
def study_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A sound study directory (the closed-form test double: no physics), 64 rows in 2 chunks."""
    out = tmp_path_factory.mktemp("study") / "rows"
    _study(n=64, chunk_size=32, out_dir=out)
    return out


def _manifest(d: Path, **changes: Any) -> None:
    m = json.loads((d / "manifest.json").read_text())
    for k, v in changes.items():
        if v is None:
            del m[k]
        else:
            m[k] = v
    (d / "manifest.json").write_text(json.dumps(m))


def _write(name: str, data: bytes) -> Callable[[Path], None]:
    def damage(d: Path) -> None:
        (d / name).write_bytes(data)

    return damage


def _truncate(d: Path) -> None:
    chunk = d / "chunk-000001.parquet"
    chunk.write_bytes(chunk.read_bytes()[:100])


def _manifest_dir(d: Path) -> None:
    (d / "manifest.json").unlink()
    (d / "manifest.json").mkdir()


def _no_manifest(d: Path) -> None:
    (d / "manifest.json").unlink()


@dataclass(frozen=True)
class Fault:
    id: str
    damage: Callable[[Path], None]
    detail: str
    #: Whether ``--resume`` refuses it before the nominal plan (a fault of the manifest): the
    #: others (a damaged chunk) are redone by a resume.
    manifest: bool = True
    #: Whether the message must say how to redo the chunk (``--resume``; ``resume=True`` in Python).
    hint: bool = False
    #: The census before the fixes, per way in: ``--analyze``, ``--resume``, ``load_results``.
    found: tuple[str, str, str] = (GOOD, POOR, GOOD)  # --resume refused them only after the nominal plan


FAULTS = [
    Fault("manifest not UTF-8", _write("manifest.json", b"\xff\xfe{garbage"), "not UTF-8"),
    Fault("manifest not JSON", _write("manifest.json", b"{not json"), "not valid JSON"),
    Fault("manifest empty", _write("manifest.json", b""), "not valid JSON"),
    Fault("manifest a JSON list", _write("manifest.json", b"[]"), "format"),
    Fault("manifest without format", lambda d: _manifest(d, format=None), "format"),
    Fault("manifest of another format", lambda d: _manifest(d, format="peginsert.study/99"), "format"),
    Fault("manifest without chunk_size", lambda d: _manifest(d, chunk_size=None), "chunk_size missing"),
    Fault("manifest chunk_size 0", lambda d: _manifest(d, chunk_size=0), "chunk_size = 0"),
    Fault("manifest chunk_size '32'", lambda d: _manifest(d, chunk_size="32"), "chunk_size = '32'"),
    Fault("manifest n -1", lambda d: _manifest(d, n=-1), "n = -1"),
    Fault("manifest chunks 'x'", lambda d: _manifest(d, chunks="x"), "chunks = 'x'"),
    Fault(
        "manifest without quantities",
        lambda d: _manifest(d, quantities=None),
        "quantities missing",
        found=(BAD, POOR, BAD),
    ),  # --analyze: exit 0 on nothing; load_results: KeyError
    Fault(
        "manifest without statuses", lambda d: _manifest(d, statuses=None), "statuses missing", found=(BAD, POOR, POOR)
    ),  # --analyze: KeyError traceback; load_results: accepted
    Fault(
        "manifest chunk entry without file",
        lambda d: _manifest(d, chunks=[{"chunk": 0}]),
        "chunk entry",
        manifest=False,
        found=(BAD, GOOD, BAD),
    ),  # KeyError: 'file'; a resume redoes the chunk
    Fault(
        "manifest a directory", _manifest_dir, "manifest.json", found=(POOR, GOOD, POOR)
    ),  # exit 3 / IsADirectoryError
    Fault("no manifest", _no_manifest, "manifest.json", found=(GOOD, GOOD, GOOD)),
    Fault(
        "chunk corrupted",
        _write("chunk-000000.parquet", b"garbage"),
        "chunk 0 is corrupt",
        manifest=False,
        hint=True,
        found=(POOR, GOOD, GOOD),
    ),  # told the command line "resume=True"
    Fault("chunk truncated", _truncate, "chunk 1 is corrupt", manifest=False, hint=True, found=(POOR, GOOD, GOOD)),
    Fault(
        "chunk missing",
        lambda d: (d / "chunk-000000.parquet").unlink(),
        "chunk 0 (chunk-000000.parquet) is missing",
        manifest=False,
        hint=True,
        found=(POOR, GOOD, POOR),
    ),  # exit 3 / FileNotFoundError, without the remedy
]


@dataclass(frozen=True)
class StorageCase:
    id: str
    fault: Fault
    way: str
    found: str
    xfail: str | None = None


STORAGE_CASES = [
    StorageCase(f"{way}: {f.id}", f, way, f.found[i])
    for f in FAULTS
    for i, way in enumerate(("--analyze", "--resume", "load_results"))
    if way != "--resume" or f.manifest
]


@pytest.mark.parametrize("case", _params(STORAGE_CASES))
def test_a_damaged_study_directory_is_refused_naming_it(
    case: StorageCase, study_dir: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str], planned: list[Any]
) -> None:
    from peginsert.study.storage import StudyDirectoryError, load_results

    d = tmp_path / "rows"
    shutil.copytree(study_dir, d)
    case.fault.damage(d)
    if case.way == "load_results":
        with pytest.raises(StudyDirectoryError) as info:
            load_results(d)
        assert info.value.field == "out_dir" and info.value.value == str(d)
        assert case.fault.detail in str(info.value), str(info.value)
        assert not case.fault.hint or "resume=True" in str(info.value), str(info.value)
        return
    if case.way == "--analyze":
        run = run_cli(capsys, ["study", "--analyze", d])
    else:
        run = run_cli(capsys, ["study", *SMALL_STUDY, "--resume", "--out", d])
    expect_refusal(run, 2, str(d), case.fault.detail, "--resume" if case.fault.hint else "")
    assert planned == []


def test_a_resumed_study_with_a_corrupt_chunk_is_not_refused_by_the_check(study_dir: Path, tmp_path: Path) -> None:
    """The up-front check of ``--resume`` refuses a damaged manifest only: a damaged chunk is the
    store's to redo (with a warning), not a reason to refuse the directory."""
    from peginsert.study.storage import check_study_directory

    d = tmp_path / "rows"
    shutil.copytree(study_dir, d)
    (d / "chunk-000000.parquet").write_bytes(b"garbage")
    check_study_directory(d, resume=True)
    check_study_directory(tmp_path / "new", resume=False)


# -- the census ---------------------------------------------------------------------------------


@dataclass(frozen=True)
class Extra:
    """A census entry for a test outside the tables."""

    id: str
    found: str
    xfail: str | None = None


CATEGORIES: dict[str, Sequence[Any]] = {
    "scenario TOML": [*SCENARIO_CASES, Extra("a perfectly aligned peg", BAD)],
    "study TOML": STUDY_CASES,
    "CLI options": [*CLI_CASES, Extra("response at theta2 = 0", POOR)],
    "Python API": API_CASES,
    "output paths": [*OUTPUT_CASES, *_UNWRITABLE],
    "storage faults": STORAGE_CASES,
}


def census(categories: dict[str, Any] | None = None) -> dict[str, dict[str, int]]:
    """Per category of ``categories`` (default: this file's): the cases, and how many the census
    found GOOD, POOR and BAD (before the fixes), and how many remain defects (xfail)."""
    table = {}
    for name, cases in (CATEGORIES if categories is None else categories).items():
        row = {"cases": len(cases), GOOD: 0, POOR: 0, BAD: 0, "xfail": 0}
        for c in cases:
            row[c.found] += 1
            row["xfail"] += bool(getattr(c, "xfail", None))
        table[name] = row
    return table


def test_the_census_holds_at_least_150_cases() -> None:
    table = census()
    assert sum(r["cases"] for r in table.values()) >= 150, table
    assert all(r["cases"] == r[GOOD] + r[POOR] + r[BAD] for r in table.values()), table


# -- properties: mutated default configurations -------------------------------------------------

#: Numbers at the extremes.
EXTREMES = (1e308, -1e308, 0.0, 1e-308, -1.0, math.inf, -math.inf, math.nan, 2**63 - 1)
#: Values of another type than any key's.
RETYPES: tuple[Any, ...] = ("x", "", True, [], ["a", 1.0], {}, {"k": 1.0})
_DROP = object()
#: Mutations that hit a defect the tables above hold already (a strict xfail each), left out so
#: that the properties look for new ones: (path in the document, value or _DROP).
KNOWN_DEFECTS: tuple[tuple[tuple[Any, ...], tuple[Any, ...]], ...] = (
    (("tolerances", "peg_chamfer_width", "bounds", 1), (1e308, 2**63 - 1)),
    (("tolerances", "peg_width", "bounds", 0), (1e-308,)),
)
#: Wall-clock bound on one example (a valid mutation plans: seconds).
EXAMPLE_BOUND_S = 60.0


def _has_number(node: Any) -> bool:
    if isinstance(node, dict):
        return any(_has_number(v) for v in node.values())
    if isinstance(node, list):
        return any(_has_number(v) for v in node)
    return isinstance(node, (int, float)) and not isinstance(node, bool)


def _draw_path(draw: Any, doc: dict[str, Any], *, number: bool) -> tuple[Any, ...]:
    """A key or list entry of ``doc``, each table as likely as another whatever its size (the
    robot's arrays would otherwise take most draws): a key of the top level, then, in a table
    or a list, stop there or go on down. ``number``: down to a number."""
    node: Any = doc
    path: tuple[Any, ...] = ()
    while True:
        keys = list(node) if isinstance(node, dict) else list(range(len(node)))
        if number:
            keys = [k for k in keys if _has_number(node[k])]
        k = draw(st.sampled_from(keys))
        path, child = (*path, k), node[k]
        if not (isinstance(child, (dict, list)) and child) or not (number or draw(st.booleans())):
            return path
        node = child


def _replace_at(doc: Any, path: tuple[Any, ...], value: Any) -> None:
    node = doc
    for k in path[:-1]:
        node = node[k]
    if value is _DROP:
        del node[path[-1]]
    else:
        node[path[-1]] = value


def _known_defect(path: tuple[Any, ...], value: Any) -> bool:
    return any(
        path == p and any(value is v or (type(value) is type(v) and value == v) for v in values)
        for p, values in KNOWN_DEFECTS
    )


@st.composite
def mutated(draw: Any, text: str) -> bytes:
    """``text`` (a TOML document) with one mutation: a key dropped or duplicated, a value of
    another type, a number at an extreme, or garbage bytes inserted."""
    op = draw(st.sampled_from(("drop", "duplicate", "retype", "extreme", "garbage")))
    data = text.encode()
    if op == "duplicate":
        lines = text.splitlines(keepends=True)
        keyed = [i for i, line in enumerate(lines) if re.match(r"[A-Za-z_]\w* = ", line)]
        i = draw(st.sampled_from(keyed))
        return "".join(lines[: i + 1] + [lines[i]] + lines[i + 1 :]).encode()
    if op == "garbage":
        at: int = draw(st.integers(0, len(data)))
        junk: bytes = draw(st.binary(min_size=1, max_size=8))
        return data[:at] + junk + data[at:]
    doc = tomllib.loads(text)
    path = _draw_path(draw, doc, number=op == "extreme")
    value: Any = _DROP
    if op == "retype":
        value = draw(st.sampled_from(RETYPES))
    elif op == "extreme":
        value = draw(st.sampled_from(EXTREMES))
    assume(not _known_defect(path, value))
    _replace_at(doc, path, value)
    return tomli_w.dumps(doc).encode("utf-8")


def _check_ending(run: Run, elapsed: float) -> None:
    event(f"exit code {run.code}")  # --hypothesis-show-statistics
    assert elapsed < EXAMPLE_BOUND_S, elapsed
    assert run.code in DOCUMENTED_CODES, (run.code, run.err)
    assert "Traceback" not in run.err and "PanicException" not in run.err, run.err
    if run.code in (2, 3):
        error_line(run)
        assert len([line for line in run.err.splitlines() if line.strip()]) == 1, run.err
    if run.code == 1:  # the reason is printed, not raised
        assert run.out or run.err


@pytest.mark.slow
@settings(
    max_examples=25, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow]
)
@given(data=st.data())
def test_a_mutated_scenario_ends_with_a_documented_code(
    data: st.DataObject, tmp_path: Path, capsys: pytest.CaptureFixture[str], plan_once: None
) -> None:
    content = data.draw(mutated(_scenario_text()), label="scenario.toml")
    path = tmp_path / "scenario.toml"
    path.write_bytes(content)
    t0 = time.monotonic()
    run = run_cli(capsys, ["plan", "--config", path, *FAST_PLAN])
    _check_ending(run, time.monotonic() - t0)
    if run.code == 2:
        assert "scenario.toml" in run.err, run.err


@settings(
    max_examples=25, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow]
)
@given(data=st.data())
def test_a_mutated_study_ends_with_a_documented_code(
    data: st.DataObject, tmp_path: Path, capsys: pytest.CaptureFixture[str], plan_once: None
) -> None:
    content = data.draw(mutated(_study_text()), label="study.toml")
    path = tmp_path / "study.toml"
    path.write_bytes(content)
    t0 = time.monotonic()
    run = run_cli(capsys, ["study", "--config", path, *SMALL_STUDY])
    _check_ending(run, time.monotonic() - t0)
    if run.code == 2:
        assert "study.toml" in run.err, run.err
