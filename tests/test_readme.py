"""The README's examples are tests: every ``python`` block runs, and the quick start's commands
are the ones CI runs."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

README = Path(__file__).resolve().parents[1] / "README.md"


def _blocks(lang: str) -> list[str]:
    return re.findall(rf"```{lang}\n(.*?)```", README.read_text(encoding="utf-8"), flags=re.S)


@pytest.mark.slow
def test_python_examples_run(plan_once: None) -> None:
    """Every Python block of the README, in order (the plans they make, each planned once: the
    blocks plan the default scenario twice)."""
    blocks = _blocks("python")
    assert blocks, "the README has Python examples"
    for code in blocks:
        exec(compile(code, str(README), "exec"), {"__name__": "readme"})


def test_quick_start_is_two_one_line_commands_and_ci_runs_the_second() -> None:
    commands = [b.strip() for b in _blocks("sh")[:2]]
    assert len(commands) == 2 and all("\n" not in c for c in commands)
    assert "peginsert plan" in commands[0]
    assert "cargo test" in commands[1] and "pytest" in commands[1]
    ci = (README.parent / ".ci" / "run").read_text(encoding="utf-8")
    assert commands[1] in ci


def test_every_file_the_readme_names_exists() -> None:
    text = README.read_text(encoding="utf-8")
    named = set(re.findall(r"`((?:rust|python|tests|benches|docs|examples|\.github)/[\w./-]+)`", text))
    assert len(named) >= 10
    missing = sorted(p for p in named if not (README.parent / p).exists())
    assert not missing, f"README.md names files that do not exist: {missing}"


def test_every_help_and_the_readme_list_the_same_exit_codes() -> None:
    """One table (``peginsert.cli.common.EXIT_CODES``), word for word in every command's
    ``--help`` and in the README (issue 27: plan --help listed 0/1/2, the README 0/1/2/3, study
    --help none)."""
    import contextlib
    import io

    import pytest

    from peginsert.cli import main
    from peginsert.cli.common import EXIT_CODES, exit_codes_text

    def words(text: str) -> str:
        return " ".join(text.replace("`", "").split())

    expected = words(exit_codes_text())
    assert [code for code, _ in EXIT_CODES] == [0, 1, 2, 3, 130, 141]
    assert expected in words(README.read_text(encoding="utf-8"))
    for command in ("plan", "study", "verify", "response", "identify", "robots"):
        out = io.StringIO()
        with contextlib.redirect_stdout(out), pytest.raises(SystemExit) as e:
            main([command, "--help"])
        assert e.value.code == 0 and expected in words(out.getvalue()), command
