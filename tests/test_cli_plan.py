"""``peginsert plan``: the report and the JSON of the default scenario, the config written and
read back, exit code 1 with the reason for scenarios without a safe plan, exit code 2 naming the
field for bad configs, and the files of --csv, --plot and --vplus. Mostly through
``peginsert.cli.main`` (in process); once each through ``python -m peginsert.cli`` and the
``peginsert`` script."""

from __future__ import annotations

import copy
import csv
import json
import re
import shutil
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest
import tomli_w

from peginsert.cli import main
from peginsert.export import CSV_COLUMNS
from peginsert.scenario import Scenario

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


def run_main(capsys: pytest.CaptureFixture[str], *args: str) -> tuple[int, str, str]:
    code = main(["plan", *args])
    out, err = capsys.readouterr()
    return code, out, err


def write_config(path: Path, **changes: Any) -> Path:
    """The default scenario with dotted keys changed (``peg__width`` is ``peg.width``)."""
    data = copy.deepcopy(tomllib.loads(Scenario.default().to_toml()))
    for key, value in changes.items():
        table, name = key.split("__")
        data[table][name] = value
    path.write_bytes(tomli_w.dumps(data).encode())
    return path


@pytest.fixture(scope="module")
def default_json() -> dict[str, Any]:
    """``python -m peginsert.cli plan --json`` on the default scenario, in a subprocess."""
    proc = subprocess.run(
        [sys.executable, "-m", "peginsert.cli", "plan", "--json"],
        capture_output=True,
        text=True,
        timeout=300,
        check=False,
    )
    assert proc.returncode == 0, proc.stderr
    data = json.loads(proc.stdout)  # one object, and nothing else on stdout
    assert isinstance(data, dict)
    return data


def test_the_json_has_the_plan_the_baseline_and_the_speedup(default_json: dict[str, Any]) -> None:
    d = default_json
    assert d["ok"] is True and d["verdict"].startswith("SAFE") and d["reason"] is None
    assert d["capture"]["captured"] is True
    assert d["force_limit_n"] == 100.0 and d["force_limit_kind"] == "resultant"
    plan, base = d["plan"], d["baseline"]
    assert 0 < plan["cycle_time_s"] < base["cycle_time_s"]
    assert 0 < plan["peak_force_n"] <= d["force_limit_n"]
    assert 0 < base["peak_force_n"] <= d["force_limit_n"]
    assert 0 < base["speed_mps"] < d["scenario"]["full_speed_mps"]
    assert d["speedup"] == pytest.approx(base["cycle_time_s"] / plan["cycle_time_s"], rel=1e-12)
    assert d["speedup"] > 1
    assert d["feasibility"]["floor_force_n"] < d["force_limit_n"]
    assert [g["phase"] for g in plan["segments"]] == ["approach", "touch", "chamfer", "bore", "settle"]


def test_the_report_states_capture_floor_phases_baseline_speedup_and_verdict(
    capsys: pytest.CaptureFixture[str], default_json: dict[str, Any]
) -> None:
    code, out, err = run_main(capsys)
    assert code == 0 and err == ""
    assert re.search(r"capture\s+yes: margin \d+\.\d{3} mm", out)
    assert re.search(r"floor force\s+\d+\.\d N resultant", out)
    for phase in ("approach", "touch", "chamfer", "bore"):
        assert re.search(rf"^\s+{phase}\s+-?\d+\.\d{{3}} ->", out, re.MULTILINE), phase
    assert "safe constant speed (baseline)" in out
    speedup = re.search(r"speedup\s+(\d+\.\d)x", out)
    assert speedup and float(speedup.group(1)) == round(default_json["speedup"], 1)
    verdict = [line for line in out.splitlines() if line.strip().startswith("verdict")]
    assert len(verdict) == 1 and verdict[0].split("verdict", 1)[1].strip() == default_json["verdict"]


def test_write_config_then_config_gives_the_default_plan(
    capsys: pytest.CaptureFixture[str], tmp_path: Path, default_json: dict[str, Any]
) -> None:
    path = tmp_path / "scenario.toml"
    code, out, _ = run_main(capsys, "--write-config", str(path))
    assert code == 0 and str(path) in out
    assert Scenario.from_toml(path) == Scenario.default()
    code, out, _ = run_main(capsys, "--config", str(path), "--json")
    assert code == 0
    assert json.loads(out) == default_json


@pytest.mark.parametrize(
    "changes, words",
    [
        ({"limits__force": 10.0}, ["INFEASIBLE", "floor resultant force", "limit 10 N"]),
        ({"misalignment__dx": -0.0012}, ["INFEASIBLE", "not captured", "mm"]),
        ({"contact__friction": 1.2}, ["INFEASIBLE", "tan(45.0 deg) = 1.000 <= friction 1.2"]),
        # The lateral floor estimate (34.7 N) passes a 40 N lateral limit; every verified motion fails it.
        ({"limits__force": 40.0, "limits__force_kind": "lateral"}, ["NO SAFE PLAN"]),
    ],
    ids=["floor", "not_captured", "friction", "no_safe_plan"],
)
def test_scenarios_without_a_safe_plan_exit_1_with_the_reason(
    capsys: pytest.CaptureFixture[str], tmp_path: Path, changes: dict[str, Any], words: list[str]
) -> None:
    path = write_config(tmp_path / "scenario.toml", **changes)
    code, out, _ = run_main(capsys, "--config", str(path))
    assert code == 1
    for w in words:
        assert w in out, w
    code, out, _ = run_main(capsys, "--config", str(path), "--json", "--no-baseline")
    assert code == 1
    d = json.loads(out)
    assert d["ok"] is False and words[-1] in d["reason"]


def test_the_peginsert_script_exits_1_for_an_infeasible_scenario(tmp_path: Path) -> None:
    # Installing the package installs the console script next to the interpreter.
    script = shutil.which("peginsert") or shutil.which("peginsert", path=str(Path(sys.executable).parent))
    assert script is not None, "pip install puts a peginsert console script on PATH"
    path = write_config(tmp_path / "scenario.toml", limits__force=10.0)
    proc = subprocess.run(
        [script, "plan", "--config", str(path)], capture_output=True, text=True, timeout=300, check=False
    )
    assert proc.returncode == 1
    assert "INFEASIBLE" in proc.stdout and "floor resultant force" in proc.stdout


@pytest.mark.parametrize(
    "kind, field",
    [
        ("unknown_key", "peg.colour"),
        ("malformed", "<file>"),
        ("negative_width", "peg.width"),
        ("missing_file", "nowhere.toml"),
    ],
)
def test_bad_configs_exit_2_naming_the_field(
    capsys: pytest.CaptureFixture[str], tmp_path: Path, kind: str, field: str
) -> None:
    path = tmp_path / "scenario.toml"
    if kind == "unknown_key":
        write_config(path, peg__colour="red")
    elif kind == "malformed":
        path.write_text("[peg\nwidth = 0.02\n", encoding="utf-8")
    elif kind == "negative_width":
        write_config(path, peg__width=-0.02)
    else:
        path = tmp_path / "nowhere.toml"
    code, out, err = run_main(capsys, "--config", str(path))
    assert code == 2
    assert out == ""
    assert err.startswith("peginsert plan: error:")
    assert field in err
    if kind != "negative_width":
        assert str(path) in err, "config errors name the file"


def test_csv_plot_and_vplus_write_their_files(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    paths = {k: tmp_path / name for k, name in (("csv", "plan.csv"), ("plot", "plan.png"), ("vplus", "plan.v2"))}
    code, _, err = run_main(capsys, "--no-baseline", *(x for k, p in paths.items() for x in (f"--{k}", str(p))))
    assert code == 0, err
    with open(paths["csv"], newline="", encoding="utf-8") as f:
        head = [line for line in f if line.startswith("#")]
        f.seek(0)
        rows = list(csv.reader(line for line in f if not line.startswith("#")))
    assert tuple(rows[0]) == CSV_COLUMNS and len(rows) > 100
    assert any("Verified in simulation on the nominal part" in line for line in head)
    assert paths["plot"].read_bytes().startswith(PNG_SIGNATURE)
    program = paths["vplus"].read_text(encoding="utf-8")
    assert ".PROGRAM" in program and ".END" in program and "SPEED" in program


def test_no_files_are_written_without_a_plan(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    config = write_config(tmp_path / "scenario.toml", limits__force=10.0)
    csv_path, vplus_path = tmp_path / "plan.csv", tmp_path / "plan.v2"
    code, _, _ = run_main(capsys, "--config", str(config), "--csv", str(csv_path), "--vplus", str(vplus_path))
    assert code == 1
    assert not csv_path.exists() and not vplus_path.exists()


def test_a_closed_output_pipe_ends_quietly() -> None:
    """`peginsert response | head -1`: the reader goes away; no traceback, exit code 141."""
    code = "import sys; from peginsert.cli import main; sys.exit(main(['response', '--json']))"
    proc = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    assert proc.stdout is not None and proc.stderr is not None
    proc.stdout.close()  # before the child writes anything
    stderr = proc.stderr.read().decode()
    assert proc.wait(timeout=120) == 141, stderr
    assert stderr == ""
