"""The packaging facts that must agree: the abi3 floor, the Python floor, the release matrix."""

from __future__ import annotations

import importlib.machinery
import re
import sys
from pathlib import Path

import pytest
import tomllib

import peginsert._core

ROOT = Path(__file__).resolve().parents[1]


def _abi3_floor() -> tuple[int, int]:
    text = (ROOT / "rust/python/Cargo.toml").read_text(encoding="utf-8")
    m = re.search(r'"abi3-py3(\d+)"', text)
    assert m is not None, "rust/python/Cargo.toml: pyo3 has no abi3-py3XX feature"
    return (3, int(m.group(1)))


def test_abi3_floor_is_the_python_floor() -> None:
    project = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))["project"]
    m = re.fullmatch(r">=\s*3\.(\d+)", project["requires-python"])
    assert m is not None, project["requires-python"]
    assert _abi3_floor() == (3, int(m.group(1)))


def test_the_extension_is_built_for_the_stable_abi() -> None:
    path = Path(peginsert._core.__file__ or "")
    if sys.platform == "win32":
        assert path.name.endswith(".pyd")
    else:
        assert path.name.endswith(".abi3.so"), path.name
        assert ".abi3.so" in importlib.machinery.EXTENSION_SUFFIXES


def test_release_workflow_covers_the_platforms() -> None:
    yaml = pytest.importorskip("yaml")
    flow = yaml.safe_load((ROOT / ".github/workflows/release.yml").read_text(encoding="utf-8"))
    jobs = flow["jobs"]
    assert set(jobs) >= {"linux", "macos", "windows", "sdist", "publish"}
    assert set(jobs["linux"]["strategy"]["matrix"]["target"]) == {"x86_64", "aarch64"}
    assert {m["target"] for m in jobs["macos"]["strategy"]["matrix"]["include"]} == {"x86_64", "aarch64"}
    built = [
        s
        for job in ("linux", "macos", "windows")
        for s in jobs[job]["steps"]
        if str(s.get("uses", "")).startswith("PyO3/maturin-action")
    ]
    assert len(built) == 3 and all("--release" in s["with"]["args"] for s in built)
    # Each platform's wheel is installed and runs the main job before it is published.
    for job in ("linux", "macos", "windows"):
        runs = " ".join(str(s.get("run", "")) + str(s.get("with", {}).get("run", "")) for s in jobs[job]["steps"])
        assert "peginsert plan" in runs, job
    assert set(jobs["publish"]["needs"]) == {"linux", "macos", "windows", "sdist"}


#: The tools whose verdict gates a test or ``.ci/run``: a new release of any of them must not be
#: able to fail a fresh clone by itself.
GATING_CHECKERS = ("mypy", "ruff", "sphinx", "myst-parser")


def _test_extras() -> dict[str, str]:
    """The ``[test]`` extra's requirements: name -> version specifier."""
    from packaging.requirements import Requirement

    project = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))["project"]
    return {
        Requirement(r).name.lower(): str(Requirement(r).specifier) for r in project["optional-dependencies"]["test"]
    }


def test_every_gating_checker_is_pinned_to_a_range() -> None:
    """Each checker is in ``[test]`` with an upper bound (``<``, ``==`` or ``~=``), not only a floor."""
    extras = _test_extras()
    for name in GATING_CHECKERS:
        assert name in extras, f"{name} is not in [test]"
        spec = extras[name]
        assert re.search(r"(<|==|~=)", spec), f"{name}{spec}: pinned from below only, so a new release can fail CI"


def test_the_ci_script_enforces_the_style() -> None:
    """.ci/run checks the layout and lints of both languages (tests/test_readme.py checks that it
    runs the README's test command)."""
    ci = (ROOT / ".ci/run").read_text(encoding="utf-8")
    for check in ("ruff format --check", "ruff check", "cargo fmt --all --check", "cargo clippy"):
        assert check in ci, check
    assert "-D warnings" in ci


@pytest.mark.parametrize("failing", ["pip", "cargo", "pytest"])
def test_a_failure_anywhere_in_the_test_line_fails_ci(tmp_path: Path, failing: str) -> None:
    """.ci/run with every tool replaced by a stub that logs its call and succeeds, but for one
    that fails at the README's test line: CI exits non-zero, and nothing after that line runs.
    (Before, a failed pip install or cargo test skipped the rest of the && list, the script went
    on to the style checks, and exited 0.)"""
    import os
    import stat
    import subprocess

    log = tmp_path / "calls.log"
    bin_dir = tmp_path / "bin"
    bin_dir.mkdir()
    fails_on = {"pip": "install", "cargo": "test", "pytest": "-n"}[failing]
    for tool in ("python", "pip", "cargo", "pytest", "ruff"):
        stub = bin_dir / tool
        fail = f'case " $* " in *" {fails_on} "*) exit 3;; esac' if tool == failing else ""
        stub.write_text(f'#!/bin/sh\necho "{tool} $*" >> "{log}"\n{fail}\nexit 0\n', encoding="utf-8")
        stub.chmod(stub.stat().st_mode | stat.S_IEXEC)
    env = {**os.environ, "PATH": f"{bin_dir}{os.pathsep}/usr/bin{os.pathsep}/bin"}
    run = subprocess.run(["bash", str(ROOT / ".ci/run")], env=env, capture_output=True, text=True, timeout=60)
    calls = log.read_text(encoding="utf-8").splitlines()
    assert run.returncode != 0, calls
    assert not any(c.startswith(("ruff", "cargo clippy")) for c in calls), calls
