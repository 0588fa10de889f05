"""The answer you can run: every file a command writes holds one plan, the V+ program and the
plan file read back to the command that was verified, ``peginsert verify`` gives the same peak
bit for bit, an edited program is verified as edited, and every line outside the V+ subset is
refused naming its line."""

from __future__ import annotations

import csv
import json
import re
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from cli_call import run_cli as _main

from peginsert.errors import ConfigError
from peginsert.export import chosen_of_plan, vplus_text
from peginsert.plan_file import PlanFile
from peginsert.planner import Plan
from peginsert.profile import CommandProfile
from peginsert.scenario import Scenario
from peginsert.study import StudyConfig
from peginsert.trigger import TouchTriggered
from peginsert.verify import load_plan, verify_plan
from peginsert.vplus import read_vplus

# The commands plan each scenario once (the tests are of what they do with the plan).
pytestmark = pytest.mark.usefixtures("plan_once")
DEFAULT = Scenario.default()
STUDY = StudyConfig.default()
TOUCH = STUDY.scenario.replace(sensor=STUDY.sensor)


@pytest.fixture(scope="module")
def plans(planned: Callable[..., Plan]) -> dict[str, Plan]:
    return {"default": planned(DEFAULT), "touch": planned(TOUCH, baseline=False)}


FORMS = [
    ("default", "varying"),
    ("default", "segments"),
    ("default", "baseline"),
    ("touch", "varying"),
    ("touch", "segments"),
]


def _same_command(a: Any, b: Any) -> None:
    assert type(a) is type(b)
    if isinstance(a, CommandProfile):
        np.testing.assert_array_equal(a.knots, b.knots)
        return
    assert isinstance(a, TouchTriggered)
    np.testing.assert_array_equal(a.profile.knots, b.profile.knots)
    np.testing.assert_array_equal(a.crossing.knots, b.crossing.knots)
    assert (a.arm_from, a.arm_until, a.finish_speed, a.acceleration, a.target) == (
        b.arm_from, b.arm_until, b.finish_speed, b.acceleration, b.target
    )  # fmt: skip


@pytest.mark.parametrize(("which", "form"), FORMS, ids=[f"{w}-{f}" for w, f in FORMS])
def test_the_program_and_the_plan_file_read_back_to_the_verified_command(
    plans: dict[str, Plan], which: str, form: str, tmp_path: Path
) -> None:
    plan = plans[which]
    chosen = chosen_of_plan(plan, form)
    motion = chosen.motion
    s = plan.scenario
    # The command verified is the program's, bit for bit.
    verified = motion.command if motion.command is not None else motion.profile
    _same_command(verified, chosen.plan_file.program.command(s.timing))
    # The V+ program reads back to the same program and command.
    text = vplus_text(chosen.plan_file, chosen.margins)
    program = read_vplus(text, full_speed=s.robot.quill_full_speed, robot_acceleration=s.robot.quill_acceleration)
    assert program == chosen.plan_file.program
    _same_command(verified, program.command(s.timing))
    # So does the plan file, and verify gives the same peak, bit for bit, from either.
    path = tmp_path / "plan.json"
    chosen.plan_file.write(path)
    back = PlanFile.read(path)
    assert back.program == chosen.plan_file.program and back.window_start_s == motion.window_start
    vp = tmp_path / "plan.v2"
    vp.write_text(text)
    for f, config in ((path, None), (vp, None if s is DEFAULT else _scenario_file(tmp_path, s))):
        v = verify_plan(load_plan(f, config=config))
        assert v.motion.peak_force_n == motion.peak_force_n and v.motion.safe == motion.safe
        assert v.motion.cycle_time_s == motion.cycle_time_s


def _scenario_file(tmp_path: Path, s: Scenario) -> Path:
    p = tmp_path / "cell.toml"
    s.to_toml(p)
    return p


def test_one_plan_in_every_file_the_plan_command_writes(tmp_path: Path) -> None:
    paths = {k: tmp_path / f"plan.{k}" for k in ("v2", "csv", "json")}
    rc, out, err = _main("plan", "--vplus", paths["v2"], "--csv", paths["csv"], "--plan-out", paths["json"], "--json")
    assert rc == 0, err
    d = json.loads(out)
    form = d["plan_form"]
    pf = PlanFile.read(paths["json"])
    assert pf.form == form and pf.cycle_time_s == pytest.approx(d["plan"]["cycle_time_s"])
    assert pf.nominal is not None and pf.nominal["peak_force_n"] == d["plan"]["peak_force_n"]
    # The V+ header states that form and its own verdict, and what it covers.
    v2 = paths["v2"].read_text()
    assert f"(form {form})" in v2 and "on the nominal part" in v2 and "Not verified on a population" in v2
    assert f"peak resultant force {d['plan']['peak_force_n']:.4g} N" in v2
    # The CSV holds the same command: its depths are the plan file's command at its times.
    with open(paths["csv"], newline="") as f:
        rows = list(csv.DictReader(line for line in f if not line.startswith("#")))
    t = np.array([float(r["t_s"]) for r in rows])
    z = np.array([float(r["depth_cmd_m"]) for r in rows])
    command = pf.command()
    profile = command if isinstance(command, CommandProfile) else command.reacted(np.nan)
    np.testing.assert_allclose(z, profile.sample(t)[0], atol=1e-9)
    assert len(d["files"]) == 3


def test_another_form_is_written_everywhere_and_the_report_says_so(tmp_path: Path) -> None:
    rc, out, err = _main("plan", "--form", "segments", "--vplus", tmp_path / "s.v2", "--plan-out", tmp_path / "s.json")
    assert rc == 0, err
    assert "files hold    the segments plan (--form)" in out and "s.v2: the Adept V+ program" in out
    assert PlanFile.read(tmp_path / "s.json").form == "segments"
    assert "(form segments)" in (tmp_path / "s.v2").read_text()


def test_an_edited_speed_is_verified_as_edited(plans: dict[str, Plan], tmp_path: Path) -> None:
    """Three times the crossing's speed: verify reports the higher peak and the failure; a third
    of it: the cycle grows (the peak is not monotone in the crossing speed: the bore was designed
    for the arm as the verified crossing leaves it, so the exit code is whatever verify finds)."""
    chosen = chosen_of_plan(plans["default"], "segments")
    text = vplus_text(chosen.plan_file)
    crossing = chosen.plan_file.program.moves[1].speed
    written = f"SPEED {1e3 * crossing:.4g} MMPS"
    assert text.count(written) == 2  # the touch and the chamfer moves, one path

    def verify(factor: float) -> tuple[int, dict[str, Any]]:
        edited = text.replace(written, f"SPEED {1e3 * crossing * factor:.6g} MMPS")
        p = tmp_path / f"edited-{factor}.v2"
        p.write_text(edited)
        rc, out, err = _main("verify", p, "--json")
        return rc, json.loads(out)

    rc, faster = verify(3.0)
    assert rc == 1 and faster["safe"] is False and faster["nominal"]["safe"] is False
    assert faster["nominal"]["peak_force_n"] > chosen.plan_file.nominal["peak_force_n"]  # type: ignore[index]
    rc, slower = verify(1 / 3)
    assert rc == (0 if slower["nominal"]["safe"] else 1)
    assert slower["nominal"]["cycle_time_s"] > chosen.plan_file.nominal["cycle_time_s"]  # type: ignore[index]


def test_a_program_that_diverges_is_reported_not_a_traceback(plans: dict[str, Plan], tmp_path: Path) -> None:
    """Its bore move edited a hundredfold deeper, the run leaves the arm's bounds: the text report
    says NOT SAFE (diverged) with no peak (before: a TypeError formatting it), exit 1; and
    ``--n`` below one row is refused naming it."""
    text = vplus_text(chosen_of_plan(plans["default"], "segments").plan_file)
    bore = re.findall(r"BY 0, 0, (-[0-9.]+)\)   ; \[bore\]", text)
    assert len(bore) == 1
    p = tmp_path / "deep.v2"
    p.write_text(text.replace(f"BY 0, 0, {bore[0]})", f"BY 0, 0, {100 * float(bore[0]):.6f})"))
    rc, out, err = _main("verify", p)
    assert rc == 1 and "nominal part  NOT SAFE (diverged)" in out, err
    assert "NOT SAFE on the nominal part: diverged, peak n/a N" in out
    for n in ("0", "-1"):
        rc, out, err = _main("verify", p, "--study", "default", "--n", n, "--no-progress")
        assert rc == 2 and out == "" and f"--n = {n} is out of range" in err, err


def _program(plans: dict[str, Plan], which: str = "touch") -> str:
    return vplus_text(chosen_of_plan(plans[which]).plan_file)


_BAD = {
    "an unknown instruction": (
        "    BREAK\n",
        "    BREAK\n    DELAY 0.5\n",
        "DELAY 0.5",
        "an instruction of the subset",
    ),
    "a location never defined": (
        "SHIFT(hole.approach BY 0, 0, -24.5",
        "SHIFT(hole.top BY 0, 0, -24.5",
        "hole.top",
        "never defined",
    ),
    "a SHIFT without BY": ("SHIFT(hole.approach BY 0, 0, -24.5", "SHIFT(hole.approach, 0, 0, -24.5", "SHIFT", "BY"),
    "a signal never driven": ("REACTI 1001, touched", "REACTI 1002, touched", "REACTI 1002", "never driven"),
    "a lateral move": (
        "SHIFT(hole.approach BY 0, 0, -24.5",
        "SHIFT(hole.approach BY 1, 0, -24.5",
        "BY 1",
        "dx = dy = 0",
    ),
    "two accelerations": ("ACCEL 100, 100", "ACCEL 100, 50", "ACCEL 100, 50", "the same acceleration"),
    "a speed in a rotation": ("SPEED 100\n", "SPEED 100, 50\n", "SPEED 100, 50", "an instruction of the subset"),
}


@pytest.mark.parametrize("case", list(_BAD))
def test_a_line_outside_the_subset_is_refused_naming_it(plans: dict[str, Plan], case: str, tmp_path: Path) -> None:
    old, new, instruction, why = _BAD[case]
    text = _program(plans)
    assert old in text, case
    edited = text.replace(old, new, 1)
    number = next(i + 1 for i, (a, b) in enumerate(zip(text.splitlines(), edited.splitlines(), strict=False)) if a != b)
    with pytest.raises(ConfigError) as e:
        read_vplus(edited, full_speed=0.5, robot_acceleration=10.0, source="p.v2")
    assert e.value.field == f"line {number}" and instruction in str(e.value.value) and why in e.value.allowed
    # The command line says the same, exit code 2.
    p = tmp_path / "p.v2"
    p.write_text(edited)
    rc, out, err = _main("verify", p, "--config", _scenario_file(tmp_path, TOUCH))
    assert rc == 2 and out == "" and f"line {number}" in err, err


def test_a_guarded_program_needs_a_sensor_in_its_cell(plans: dict[str, Plan], tmp_path: Path) -> None:
    p = tmp_path / "touch.v2"
    p.write_text(_program(plans))
    rc, _, err = _main("verify", p)  # the embedded default scenario has no sensor
    assert rc == 2 and "[sensor]" in err and "signal 1001" in err


@pytest.mark.slow
def test_a_study_exports_its_answer_and_verify_reproduces_its_judgement(tmp_path: Path) -> None:
    """A small default study: the recommended robust plan in every file; ``verify --study`` on
    the same rows gives the held-out success exactly, and on another seed one within its
    interval."""
    cfg = tmp_path / "study.toml"
    assert _main("study", "--write-config", cfg)[0] == 0
    text = cfg.read_text()
    for key, value in (
        ("n", "512"),
        ("robust_samples", "512"),
        ("robust_heldout", "512"),
        ("robust_probability", "0.9"),  # certified on 512 held-out rows (0.95 is not)
        ("robust_forms", '["touch_varying", "touch_segments"]'),
    ):
        text, k = re.subn(rf"^{key} = .*$", f"{key} = {value}", text, count=1, flags=re.M)
        assert k == 1, key
    cfg.write_text(text)
    out = {k: tmp_path / f"robust.{k}" for k in ("v2", "csv", "json")}
    rc, stdout, err = _main("study", "--config", cfg, "--no-worst-case", "--no-progress", "--json",
                            "--vplus", out["v2"], "--csv", out["csv"], "--plan-out", out["json"])  # fmt: skip
    assert rc == 0, err
    d = json.loads(stdout)
    best = d["robust_plan"]["recommended"]
    f = d["robust"][best]
    pf = PlanFile.read(out["json"])
    assert pf.form == best and pf.population is not None
    assert pf.population["success_probability"] == f["success_probability"]
    assert pf.study is not None and pf.study["config_hash"] == d["config_hash"]
    head = out["v2"].read_text()
    assert f"(form {best})" in head and "held-out parts" in head and d["config_hash"][:16] in head
    # The same rows: exactly the study's figure, from the plan file and from the V+ program.
    for f_in in (out["json"], out["v2"]):
        rc, v, err = _main("verify", f_in, "--study", cfg, "--json", "--no-progress")
        got = json.loads(v)
        assert got["population"]["success_probability"] == f["success_probability"], f_in
        assert got["population"]["n"] == f["heldout_samples"]
    # Another seed: within the study's interval (95 %: may fail 1 in 20 studies; this one is fixed).
    rc, v, _ = _main("verify", out["json"], "--study", cfg, "--seed", "7", "--json", "--no-progress")
    other = json.loads(v)["population"]["success_probability"]
    lo, hi = f["success_ci"]
    assert lo <= other <= hi


def test_an_unachieved_form_is_refused_with_its_reason(tmp_path: Path) -> None:
    cfg = tmp_path / "study.toml"
    assert _main("study", "--write-config", cfg)[0] == 0
    text = re.sub(r"^n = .*$", "n = 64", cfg.read_text(), count=1, flags=re.M)
    text = re.sub(r"^robust_samples = .*$", "robust_samples = 64", text, count=1, flags=re.M)
    text = re.sub(r"^robust_forms = .*$", 'robust_forms = ["touch_varying"]', text, count=1, flags=re.M)
    text = text[: text.index("\n[sensor]")]  # the last table: without it, no touch forms
    cfg.write_text(text)
    rc, stdout, err = _main("study", "--config", cfg, "--no-worst-case", "--no-progress", "--robust", "0.5",
                            "--form", "touch_varying", "--vplus", tmp_path / "x.v2")  # fmt: skip
    assert rc == 1 and "nothing written" in err and "touch_varying" in err and "sensor" in err, err
    assert not (tmp_path / "x.v2").exists()
    rc, _, err = _main("study", "--robust", "0", "--vplus", tmp_path / "y.v2", "--no-progress")
    assert rc == 2 and "--robust" in err


def test_a_move_below_another_header_location_is_the_same_move(plans: dict[str, Plan]) -> None:
    """A hand-edited program may move relative to another location its header defines: a move
    D mm below ``hole.top`` (the tip on the top face) is one 25 mm + D below ``hole.approach``."""
    pf = chosen_of_plan(plans["default"], "segments").plan_file
    text = vplus_text(pf)
    last = pf.program.moves[-1]
    old = f"SHIFT(hole.approach BY 0, 0, -{1e3 * last.to:.6f})"
    assert old in text
    below_top = 1e3 * last.to - 1e3 * pf.program.start_height
    edited = text.replace(old, f"SHIFT(hole.top BY 0, 0, -{below_top:.6f})").replace(
        "; SPEED 100 = ", "; LOCATION hole.top: the peg tip 0.000000 mm above the hole's top face\n; SPEED 100 = ", 1
    )
    program = read_vplus(edited, full_speed=0.5, robot_acceleration=10.0)
    assert program.moves[-1].to == pytest.approx(last.to, abs=1e-12)
    assert program.moves[:-1] == pf.program.moves[:-1]


PLAN_FILE_EDITS = {
    "negative speed": (("moves", 1, "speed_mps"), -1.0, "program.moves[1].speed_mps = -1.0", "> 0 (m/s)"),
    "a move up": (("moves", 1, "to_m"), 1e9, "program.moves[2].to_m", "deeper than the previous move's target"),
    "infinite target": (("moves", 0, "to_m"), float("inf"), "program.moves[0].to_m = inf", "finite"),
    "no acceleration": (("acceleration_mps2",), 0.0, "program.acceleration_mps2 = 0.0", "> 0 (m/s^2)"),
    "crossing speed": (("reaction", "crossing", 0, "speed_mps"), 0.0, "program.reaction.crossing[0].speed_mps", "> 0"),
    "no finish": (("reaction", "finish"), None, "program.reaction.finish = None", "a dict"),
}


@pytest.mark.parametrize("case", list(PLAN_FILE_EDITS))
def test_an_edited_plan_file_is_refused_naming_its_key(plans: dict[str, Plan], case: str) -> None:
    """A plan file edited out of range names the file's own key (``program.moves[1].speed_mps``)
    and the value written there, not the profile's internal arrays (``speeds = [...]``)."""
    path, value, named, allowed = PLAN_FILE_EDITS[case]
    which = "touch" if path[0] == "reaction" else "default"
    data = chosen_of_plan(plans[which], "segments" if which == "touch" else None).plan_file.to_dict()
    d = data["program"]
    for key in path[:-1]:
        d = d[key]
    d[path[-1]] = value
    with pytest.raises(ConfigError) as e:
        PlanFile.from_dict(json.loads(json.dumps(data)), source="edited.json")
    message = str(e.value)
    assert message.startswith(f"edited.json: {named}") and allowed in message, message


def test_a_plan_file_with_a_key_this_version_does_not_write_is_refused(plans: dict[str, Plan]) -> None:
    """A top-level key the schema does not have (a typo, another tool's) is refused naming it
    (before, ignored); every key the file writes reads back."""
    data = chosen_of_plan(plans["default"]).plan_file.to_dict()
    assert PlanFile.from_dict(json.loads(json.dumps(data)), source="p.json").form == data["form"]
    with pytest.raises(ConfigError) as e:
        PlanFile.from_dict({**data, "windows_start_s": 0.1}, source="p.json")
    assert e.value.field == "windows_start_s" and "window_start_s" in e.value.allowed
