"""The Rust core's modules import their parent and the crate's other modules, never in a circle
(issue 26): siblings under one directory form an acyclic graph, and so do the crate's top-level
modules."""

from __future__ import annotations

import re
from graphlib import CycleError, TopologicalSorter
from pathlib import Path

import pytest

CORE = Path(__file__).resolve().parents[1] / "rust" / "core" / "src"
_USE = re.compile(r"^\s*(?:pub(?:\([a-z]+\))?\s+)?use\s+(crate|super)::([a-z_0-9]+)", re.M)


def _module(path: Path) -> tuple[str, ...]:
    """``insertion/kernel.rs`` -> ("insertion", "kernel"); ``insertion/mod.rs`` -> ("insertion",)."""
    parts = path.relative_to(CORE).with_suffix("").parts
    return parts[:-1] if parts[-1] in ("mod", "lib") else parts


def _edges() -> dict[tuple[str, ...], set[tuple[str, ...]]]:
    """Each module's imports of other modules (the module an item comes from, not the item)."""
    modules = {_module(p) for p in CORE.rglob("*.rs")}
    edges: dict[tuple[str, ...], set[tuple[str, ...]]] = {m: set() for m in modules}
    for path in CORE.rglob("*.rs"):
        me = _module(path)
        parent = me[:-1]  # what `super` names, for a file module and a directory one alike
        for root, name in _USE.findall(path.read_text(encoding="utf-8")):
            target = (name,) if root == "crate" else (*parent, name)
            if target in modules and target != me:
                edges[me].add(target)
    return edges


def _cycle(graph: dict[tuple[str, ...], set[tuple[str, ...]]]) -> list[str] | None:
    try:
        tuple(TopologicalSorter(graph).static_order())
    except CycleError as e:
        return ["/".join(m) for m in e.args[1]]
    return None


def test_sibling_modules_import_no_circle() -> None:
    edges = _edges()
    for directory in {m[:-1] for m in edges}:
        siblings = {m: {t for t in ts if t[:-1] == directory} for m, ts in edges.items() if m[:-1] == directory}
        assert _cycle(siblings) is None, (directory, _cycle(siblings))


def test_the_crates_top_level_modules_import_no_circle() -> None:
    top: dict[tuple[str, ...], set[tuple[str, ...]]] = {}
    for m, ts in _edges().items():
        if m:
            top.setdefault(m[:1], set()).update(t[:1] for t in ts if t[:1] != m[:1])
    assert _cycle(top) is None, _cycle(top)


def test_the_check_sees_a_circle() -> None:
    """The check itself: a circle of two is found."""
    with pytest.raises(AssertionError):
        assert _cycle({("a",): {("b",)}, ("b",): {("a",)}}) is None
