"""``peginsert ARGS`` called in the test's own process, for the CLI tests that need no process of
their own (exit codes, signals and kill -9 do: they spawn one)."""

from __future__ import annotations

import contextlib
import io
from pathlib import Path

from peginsert.cli import main


def run_cli(*args: str | Path) -> tuple[int, str, str]:
    """``peginsert ARGS`` in this process: exit code, stdout, stderr."""
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        rc = main([str(a) for a in args])
    return rc, out.getvalue(), err.getvalue()
