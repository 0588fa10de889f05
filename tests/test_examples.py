"""The shipped examples are tests: ``examples/identify`` holds exactly what its generator writes,
and the README's "Your robot" commands, run there, recover the gains it was generated with and
plan with the identified robot."""

from __future__ import annotations

import importlib.util
import re
import shlex
import shutil
from pathlib import Path
from types import ModuleType

import numpy as np
import pytest

from peginsert._toml import tomllib
from peginsert.cli import main

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "examples" / "identify"


def _generator() -> ModuleType:
    spec = importlib.util.spec_from_file_location("make_data", EXAMPLE / "make_data.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _readme_commands() -> list[str]:
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    blocks = [b for b in re.findall(r"```sh\n(.*?)```", readme, flags=re.S) if "peginsert identify" in b]
    assert len(blocks) == 1, "one README block runs peginsert identify"
    return [line.split("#")[0].strip() for line in blocks[0].splitlines() if line.split("#")[0].strip()]


def test_the_example_files_are_what_the_generator_writes(tmp_path: Path) -> None:
    for written in _generator().write_examples(tmp_path):
        assert written.read_bytes() == (EXAMPLE / written.name).read_bytes(), written.name


def test_the_readme_commands_recover_the_example_robot_and_plan_with_it(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    work = tmp_path / "identify"
    shutil.copytree(EXAMPLE, work, ignore=shutil.ignore_patterns("*.png", "mine.toml", "__pycache__"))
    commands = _readme_commands()
    assert commands[0] == "cd examples/identify"
    with pytest.MonkeyPatch.context() as mp:
        mp.chdir(work)
        for command in commands[1:]:
            argv = shlex.split(command)
            assert argv[0] == "peginsert"
            if argv[1] == "plan":
                argv.append("--no-progress")
            assert main(argv[1:]) == 0, command
    out = capsys.readouterr().out
    assert "verdict       SAFE" in out
    truth = _generator().measured_robot()
    identified = tomllib.loads((work / "mine.toml").read_text(encoding="utf-8"))
    for key in ("servo_stiffness", "servo_damping"):
        got, want = np.array(identified[key]), np.array(getattr(truth, key))
        # The gains are recovered to 0.5 % (their standard errors are 0.1-0.4 %); the library's
        # values the fit started from are 10-25 % off.
        np.testing.assert_allclose(got, want, rtol=5e-3, err_msg=key)
    assert (work / "fit.png").stat().st_size > 0
