"""No import circle, in the Python package (module-level imports) or in the Rust crates
(``use`` and paths between modules): a stage imports what it builds on, never something that
imports it back. Each graph is read from the source, so the checks also run on a planted circle
to show that they find one.
"""

from __future__ import annotations

import ast
import re
from collections.abc import Iterable, Mapping
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

Graph = Mapping[str, set[str]]


def circles(graph: Graph) -> list[list[str]]:
    """The strongly connected components of ``graph`` with more than one module, each sorted
    (Tarjan's algorithm, iterative)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found: list[list[str]] = []
    for start in graph:
        if start in index:
            continue
        work = [(start, iter(sorted(graph[start])))]
        index[start] = low[start] = len(index)
        stack.append(start)
        on_stack.add(start)
        while work:
            v, edges = work[-1]
            w = next(edges, None)
            if w is not None:
                if w not in graph:
                    continue
                if w not in index:
                    index[w] = low[w] = len(index)
                    stack.append(w)
                    on_stack.add(w)
                    work.append((w, iter(sorted(graph[w]))))
                elif w in on_stack:
                    low[v] = min(low[v], index[w])
                continue
            work.pop()
            if work:
                low[work[-1][0]] = min(low[work[-1][0]], low[v])
            if low[v] == index[v]:
                component = []
                while True:
                    u = stack.pop()
                    on_stack.discard(u)
                    component.append(u)
                    if u == v:
                        break
                if len(component) > 1:
                    found.append(sorted(component))
    return found


# -- Python ----------------------------------------------------------------------------------------


def _python_modules(package: Path) -> dict[str, Path | None]:
    """Every module of ``package`` by dotted name (a package by its ``__init__``), and the
    extension modules its stubs declare (``_core``: no imports of its own)."""
    top = package.parent
    out: dict[str, Path | None] = {}
    for p in package.rglob("*.py"):
        parts = list(p.relative_to(top).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts.pop()
        out[".".join(parts)] = p
    for p in package.rglob("*.pyi"):
        out.setdefault(".".join(p.relative_to(top).with_suffix("").parts), None)
    return out


def _module_level_imports(tree: ast.Module) -> Iterable[ast.Import | ast.ImportFrom]:
    """The imports that run when the module is imported: its top level, and the branches of
    its ``if`` and ``try`` statements, but not ``if TYPE_CHECKING:`` nor function bodies."""

    def walk(body: list[ast.stmt]) -> Iterable[ast.Import | ast.ImportFrom]:
        for node in body:
            if isinstance(node, (ast.Import, ast.ImportFrom)):
                yield node
            elif isinstance(node, ast.If):
                if "TYPE_CHECKING" in ast.unparse(node.test):
                    continue
                yield from walk(node.body)
                yield from walk(node.orelse)
            elif isinstance(node, ast.Try):
                for part in (node.body, node.orelse, node.finalbody, *(h.body for h in node.handlers)):
                    yield from walk(part)

    return walk(tree.body)


def python_graph(package: Path) -> dict[str, set[str]]:
    """Module -> the package's modules it imports at module level (``from a.b import c``: the
    module ``a.b.c`` when there is one, else ``a.b``)."""
    modules = _python_modules(package)
    name = package.name
    graph: dict[str, set[str]] = {}
    for module, path in modules.items():
        edges: set[str] = set()
        if path is not None:
            for node in _module_level_imports(ast.parse(path.read_text(encoding="utf-8"))):
                if isinstance(node, ast.Import):
                    edges |= {a.name for a in node.names}
                    continue
                base = node.module or ""
                if node.level:
                    here = module.split(".") if path.name == "__init__.py" else module.split(".")[:-1]
                    here = here[: len(here) - (node.level - 1)]
                    base = ".".join([*here, base] if base else here)
                for a in node.names:
                    edges.add(f"{base}.{a.name}" if f"{base}.{a.name}" in modules else base)
        graph[module] = {e for e in edges if e in modules and e != module and e.split(".")[0] == name}
    return graph


# -- Rust ------------------------------------------------------------------------------------------

_TESTS = re.compile(r"^#\[cfg\(test\)\]\s*\nmod tests\b", re.M)
_PATH = re.compile(r"\b(crate|super(?:::super)*|self)::((?:\{[^;]*?\})|\w+)")


def _rust_modules(src: Path) -> dict[tuple[str, ...], Path]:
    """Every module of the crate at ``src`` by its path (``lib.rs`` the root, ``x/mod.rs``
    and ``x.rs`` the module ``x``)."""
    out = {}
    for p in src.rglob("*.rs"):
        parts = list(p.relative_to(src).with_suffix("").parts)
        if parts[-1] in ("lib", "mod"):
            parts.pop()
        out[tuple(parts)] = p
    return out


def _top_level_items(group: str) -> list[str]:
    """The first path segment of each item of a ``{a::x, b::{y, z}}`` group."""
    items, depth, current = [], 0, ""
    for ch in group[1:-1]:
        depth += (ch == "{") - (ch == "}")
        if ch == "," and depth == 0:
            items.append(current)
            current = ""
        else:
            current += ch
    items.append(current)
    return [re.split(r"::|\s", i.strip())[0] for i in items if i.strip()]


def rust_graph(src: Path) -> dict[str, set[str]]:
    """Module -> the crate's modules it names (``use`` or a path in its code, outside its
    ``mod tests`` and its comments)."""
    modules = _rust_modules(src)
    graph: dict[str, set[str]] = {}
    for module, path in modules.items():
        text = _TESTS.split(path.read_text(encoding="utf-8"))[0]
        code = "\n".join(line.split("//")[0] for line in text.splitlines())
        edges: set[tuple[str, ...]] = set()
        for m in _PATH.finditer(re.sub(r"\s+", " ", code)):
            head, rest = m.group(1), m.group(2)
            base = () if head == "crate" else module if head == "self" else module[: -head.count("super")]
            for seg in _top_level_items(rest) if rest.startswith("{") else [rest]:
                target = (*base, seg) if (*base, seg) in modules else base
                if target != module:
                    edges.add(target)
        graph["::".join(("crate", *module))] = {"::".join(("crate", *e)) for e in edges}
    return graph


# -- the checks ------------------------------------------------------------------------------------


def test_the_python_package_has_no_import_circle() -> None:
    graph = python_graph(ROOT / "python" / "peginsert")
    assert len(graph) > 80 and "peginsert.study.robust" in graph["peginsert.study.workflow"]
    assert circles(graph) == []


@pytest.mark.parametrize("crate", ["core", "python"])
def test_the_rust_crates_have_no_module_circle(crate: str) -> None:
    graph = rust_graph(ROOT / "rust" / crate / "src")
    assert len(graph) > 5
    assert circles(graph) == []


def test_the_core_stages_import_their_parent_and_shared_modules() -> None:
    """The closed loop's stages: the drivers name the right-hand side, not each other."""
    graph = rust_graph(ROOT / "rust" / "core" / "src")
    assert "crate::insertion::rhs" in graph["crate::insertion::kernel"]
    assert "crate::insertion::kernel" not in graph["crate::insertion::adaptive"]
    assert "crate::insertion::adaptive" not in graph["crate::insertion::rhs"]


def test_the_checks_find_a_planted_circle(tmp_path: Path) -> None:
    pkg = tmp_path / "pkg"
    (pkg / "sub").mkdir(parents=True)
    (pkg / "__init__.py").write_text("")
    (pkg / "sub" / "__init__.py").write_text("from pkg.sub.b import B\n")
    (pkg / "a.py").write_text("import typing\nif typing.TYPE_CHECKING:\n    from pkg import c\nfrom pkg.sub import b\n")
    (pkg / "sub" / "b.py").write_text("def f():\n    from pkg import a\n")
    (pkg / "c.py").write_text("from pkg.a import x\n")
    assert circles(python_graph(pkg)) == []  # the function-level and TYPE_CHECKING imports
    (pkg / "sub" / "b.py").write_text("try:\n    from .. import a\nexcept ImportError:\n    pass\n")
    assert circles(python_graph(pkg)) == [["pkg.a", "pkg.sub.b"]]

    src = tmp_path / "src"
    (src / "stage").mkdir(parents=True)
    (src / "lib.rs").write_text("mod stage;\nuse crate::stage::run;\n")
    (src / "stage" / "mod.rs").write_text("mod one;\nmod two;\npub use one::run;\n")
    (src / "stage" / "one.rs").write_text("use super::two::step; // crate::stage::three\n")
    (src / "stage" / "two.rs").write_text(
        "pub fn step() {}\n#[cfg(test)]\nmod tests {\n    use super::super::one;\n}\n"
    )
    assert circles(rust_graph(src)) == []
    (src / "stage" / "two.rs").write_text("pub fn step() { super::one::run() }\n")
    assert circles(rust_graph(src)) == [["crate::stage::one", "crate::stage::two"]]
    (src / "stage" / "two.rs").write_text("use super::{one::{run, Other}, three};\n")
    assert circles(rust_graph(src)) == [["crate::stage::one", "crate::stage::two"]]
