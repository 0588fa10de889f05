"""The typed surface: the hand-written stub of the Rust extension against the extension itself
(mypy's stubtest), the package under ``mypy --strict`` (configured in pyproject.toml), and the
constants the Python side mirrors from the core."""

from __future__ import annotations

import importlib.util
import subprocess
import sys
from pathlib import Path

import pytest

import peginsert as pg
from peginsert import _core

ROOT = Path(__file__).resolve().parents[1]
ALLOWLIST = Path(__file__).with_name("stubtest_allowlist.txt")

needs_mypy = pytest.mark.skipif(importlib.util.find_spec("mypy") is None, reason="mypy is not installed")


def run(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", *args], cwd=ROOT, capture_output=True, text=True, timeout=600, check=False
    )


@pytest.mark.slow
@needs_mypy
def test_stub_matches_the_extension() -> None:
    args = ["mypy.stubtest", "peginsert._core"]
    if ALLOWLIST.exists():
        args += ["--allowlist", str(ALLOWLIST)]
    done = run(*args)
    assert done.returncode == 0, done.stdout + done.stderr


@pytest.mark.slow
@needs_mypy
def test_package_passes_mypy_strict() -> None:
    done = run("mypy", "python/peginsert")
    assert done.returncode == 0, done.stdout + done.stderr


def test_status_codes_match_the_core() -> None:
    assert [s.label for s in sorted(pg.Status)] == list(_core.STATUS_NAMES)
    assert [int(s) for s in sorted(pg.Status)] == list(range(len(_core.STATUS_NAMES)))
    assert pg.Status(0) is pg.Status.OK and pg.Status.OK.label == "ok"


def test_core_constants() -> None:
    assert _core.LANES == 8
    assert _core.MAX_RATE_DT == 0.5
    assert _core.MIN_ABS_SIN_ELBOW == 1e-2
    assert pg.__version__ == _core.__version__ and pg.__version__.count(".") == 2
    assert _core.simd_isa() in ("portable", "avx2", "avx512")


def test_public_names_exist_and_are_documented() -> None:
    for name in pg.__all__:
        obj = getattr(pg, name)
        if name != "__version__":
            assert obj.__doc__, name
    assert issubclass(pg.Scara, _core.Scara)
    for cls in (pg.ParameterError, pg.ShapeError, pg.SingularPoseError, pg.ConfigError):
        assert issubclass(cls, pg.PeginsertError) and issubclass(cls, ValueError)
