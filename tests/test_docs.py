"""The documentation builds: Sphinx reads docs/ (the design document and the API reference from
the numpydoc docstrings) with every warning an error, as CI checks it."""

from __future__ import annotations

import importlib.util
import subprocess
import sys
from pathlib import Path

import pytest

DOCS = Path(__file__).resolve().parent.parent / "docs"

needs_sphinx = pytest.mark.skipif(
    importlib.util.find_spec("sphinx") is None or importlib.util.find_spec("myst_parser") is None,
    reason="sphinx and myst-parser not installed (pip install -e '.[docs]')",
)


@pytest.mark.slow
@needs_sphinx
def test_the_docs_build_without_a_warning(tmp_path: Path) -> None:
    out = tmp_path / "html"
    done = subprocess.run(
        [
            sys.executable,
            "-m",
            "sphinx",
            "-W",
            "--keep-going",
            "-q",
            "-b",
            "html",
            "-d",
            str(tmp_path / "doctrees"),
            str(DOCS),
            str(out),
        ],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert done.returncode == 0, done.stdout + done.stderr
    api = (out / "api.html").read_text(encoding="utf-8")
    # The reference holds what the docstrings document, under the defining modules' names.
    for target in (
        "peginsert.scenario.Scenario",
        "peginsert.planner.plan.plan_insertion",
        "peginsert.geometry.chamfer.chamfer_depth",
        "peginsert.study.runner.run_study",
    ):
        assert f'id="{target}"' in api, target
    assert "The method, as peginsert implements it" in (out / "method.html").read_text(encoding="utf-8")


def test_every_documented_module_exists() -> None:
    """api.rst names modules that import (a renamed module would otherwise only warn at build)."""
    modules = [
        line.split("::", 1)[1].strip()
        for line in (DOCS / "api.rst").read_text().splitlines()
        if line.startswith(".. automodule::")
    ]
    assert "peginsert.geometry.paper" in modules
    for name in modules:
        assert importlib.util.find_spec(name) is not None, name
