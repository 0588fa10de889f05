"""The README's examples are tests: every ``python`` block runs, and the quick start's commands
are the ones CI runs."""

from __future__ import annotations

import re
from pathlib import Path

README = Path(__file__).resolve().parents[1] / "README.md"


def _blocks(lang: str) -> list[str]:
    return re.findall(rf"```{lang}\n(.*?)```", README.read_text(encoding="utf-8"), flags=re.S)


def test_python_examples_run() -> None:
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
