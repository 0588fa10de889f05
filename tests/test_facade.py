"""The package facade: every exported name resolves, the study's and identification's names are
imported only on first use (so ``import peginsert`` and the command line start quickly), the
lazy table agrees with what type checkers see, and no module reaches back up into the facade or
into another module's private names."""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import peginsert
from peginsert import _core

PACKAGE = Path(peginsert.__file__).parent

#: Private names that still cross modules, each to be made public by its module's owner. No
#: other may appear.
KNOWN_PRIVATE_CROSSINGS: set[tuple[str, str, str]] = set()


def _modules() -> list[tuple[str, ast.Module]]:
    out = []
    for path in sorted(PACKAGE.rglob("*.py")):
        parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
        name = ".".join(parts[:-1] if parts[-1] == "__init__" else parts)
        out.append((name, ast.parse(path.read_text(encoding="utf-8"))))
    return out


def test_all_is_sorted_unique_and_every_name_resolves() -> None:
    names = peginsert.__all__
    assert names == sorted(names)
    assert len(set(names)) == len(names)
    for name in names:
        assert getattr(peginsert, name) is not None, name


def test_the_workflow_a_user_starts_from_is_exported() -> None:
    from peginsert.planner import Plan, plan_insertion
    from peginsert.scenario import Scenario
    from peginsert.study import PlanEvaluator, StudyConfig, ToleranceSpec, run_study

    assert peginsert.Scenario is Scenario
    assert peginsert.plan_insertion is plan_insertion
    assert peginsert.Plan is Plan
    assert peginsert.StudyConfig is StudyConfig
    assert peginsert.run_study is run_study
    assert peginsert.ToleranceSpec is ToleranceSpec
    assert peginsert.PlanEvaluator is PlanEvaluator


def test_public_names_of_the_facade_are_all_in_all() -> None:
    public = {n for n in vars(peginsert) if not n.startswith("_")}
    modules = {n for n, v in vars(peginsert).items() if type(v) is type(sys)}
    assert public - modules - {"annotations", "importlib", "TYPE_CHECKING", "Any"} <= set(peginsert.__all__)


def test_lazy_table_matches_the_type_checking_imports() -> None:
    tree = ast.parse((PACKAGE / "__init__.py").read_text(encoding="utf-8"))
    typed: dict[str, str] = {}
    for node in tree.body:
        if isinstance(node, ast.If) and isinstance(node.test, ast.Name) and node.test.id == "TYPE_CHECKING":
            for imp in node.body:
                assert isinstance(imp, ast.ImportFrom) and imp.module is not None
                typed.update({alias.name: imp.module for alias in imp.names})
    assert typed == peginsert._LAZY
    assert set(typed) <= set(peginsert.__all__)
    for name, module in typed.items():
        assert getattr(peginsert, name).__module__ == module, name


def test_unknown_attribute_is_an_attribute_error() -> None:
    try:
        peginsert.no_such_name  # noqa: B018
    except AttributeError as e:
        assert "no_such_name" in str(e)
    else:
        raise AssertionError("peginsert.no_such_name resolved")


def test_import_does_not_pull_in_the_heavy_optional_dependencies() -> None:
    code = (
        "import sys, peginsert; "
        "print(' '.join(m for m in ('matplotlib', 'dask', 'distributed', 'pyarrow', 'peginsert.study') if m in sys.modules))"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert done.stdout.split() == []
    # ... and a lazy name brings in its module when it is used.
    code = "import sys, peginsert; peginsert.StudyConfig; print('peginsert.study' in sys.modules)"
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert done.stdout.strip() == "True"


def test_version_comes_from_the_core() -> None:
    assert peginsert.__version__ == _core.__version__
    assert isinstance(peginsert.__version__, str) and peginsert.__version__


def test_no_module_imports_names_from_the_facade() -> None:
    submodules = {p.stem for p in PACKAGE.iterdir() if p.suffix in (".py", ".so") or p.is_dir()}
    submodules |= {p.name.split(".")[0] for p in PACKAGE.iterdir()}
    upward = []
    for name, tree in _modules():
        for node in ast.walk(tree):
            if isinstance(node, ast.ImportFrom) and node.module == "peginsert" and node.level == 0:
                upward += [(name, a.name) for a in node.names if a.name not in submodules]
    assert upward == []


def test_no_private_name_crosses_modules() -> None:
    crossings = set()
    for name, tree in _modules():
        for node in ast.walk(tree):
            if isinstance(node, ast.ImportFrom) and node.module and node.module.startswith("peginsert"):
                for a in node.names:
                    if a.name.startswith("_") and not a.name.startswith("__") and a.name != "_core":
                        crossings.add((name, node.module, a.name))
    assert crossings - KNOWN_PRIVATE_CROSSINGS == set()
