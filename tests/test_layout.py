"""The code's structure holds, for every package in one place: the ground side stands
alone, each package imports only what its role allows (project packages and libraries
alike), no import cycles, small parts.

Imports are read from the source (module level, inside functions and ``if
TYPE_CHECKING:`` blocks alike, relative ones resolved), so an import hidden in a
function still counts.
"""

from __future__ import annotations

import ast
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("mission_ctrl", "sim_bridge", "fake_autopilot", "coopsearch_dialect")
GENERATED = {"coopsearch_dialect/coopsearch.py"}  # pymavlink's generator writes it
MAX_MODULE_LINES = 400
MAX_FUNCTION_LINES = 60
# which project packages each package may import
ALLOWED = {
    "mission_ctrl": {"coopsearch_dialect"},
    "fake_autopilot": {"coopsearch_dialect"},
    "coopsearch_dialect": set(),
    "sim_bridge": {"mission_ctrl", "fake_autopilot", "coopsearch_dialect"},
}
# the libraries a package may import besides the project and the standard library (a
# package not named here may import any)
LIBRARIES = {"fake_autopilot": {"pymavlink", "numpy"}}
ALSO_ALLOWED = {"fake_autopilot.pytest_plugin": {"pytest"}}  # a pytest plugin imports pytest
# libraries only the modules below a prefix may import (an optional extra's)
ONLY_BELOW = {"pettingzoo": "sim_bridge.env", "gymnasium": "sim_bridge.env"}
# modules the modules below a prefix may not import (what ALLOWED does not already say)
NOT_BELOW = {"mission_ctrl.plans": ("mission_ctrl.cli",)}  # mission files without the CLI


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


MODULES = {_module_name(p): p for pkg in PACKAGES for p in sorted((ROOT / pkg).rglob("*.py"))}
WRITTEN = {n: p for n, p in MODULES.items() if p.relative_to(ROOT).as_posix() not in GENERATED}


def _imported(name: str, path: Path) -> set[str]:
    """Every module ``name`` imports, dotted, relative imports resolved; ``from pkg import
    x`` names ``pkg.x`` when that is a project module, else ``pkg``."""
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    found: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")[: len(package.split(".")) - node.level + 1]
                mod = ".".join(base + ([node.module] if node.module else []))
            else:
                mod = node.module or ""
            found.update(f"{mod}.{a.name}" if f"{mod}.{a.name}" in MODULES else mod for a in node.names)
        elif isinstance(node, ast.Import):
            found.update(a.name for a in node.names)
    found.discard("__future__")
    return found


IMPORTED = {name: _imported(name, path) for name, path in MODULES.items()}


def _project_imports(name: str) -> set[str]:
    """Project modules that ``name`` imports (the deepest existing module of each import)."""
    found = set()
    for t in IMPORTED[name]:
        while t and t not in MODULES and "." in t:
            t = t.rpartition(".")[0]
        if t in MODULES and t != name:
            found.add(t)
    return found


GRAPH = {name: _project_imports(name) for name in MODULES}


def _below(name: str, prefix: str) -> bool:
    return name == prefix or name.startswith(prefix + ".")


def _cycle_from(graph: dict[str, set[str]], start: str) -> list[str] | None:
    """An import cycle reached from ``start`` (as module names, the first repeated last)."""
    stack, on_path, done = [(start, iter(sorted(graph[start])))], [start], set()
    while stack:
        node, children = stack[-1]
        child = next(children, None)
        if child is None:
            stack.pop()
            on_path.pop()
            done.add(node)
        elif child in on_path:
            return on_path[on_path.index(child):] + [child]
        elif child not in done:
            stack.append((child, iter(sorted(graph.get(child, ())))))
            on_path.append(child)
    return None


def test_the_layout_check_sees_every_package_and_their_imports():
    assert {n.split(".")[0] for n in MODULES} == set(PACKAGES)
    assert "mission_ctrl.search.planner" in GRAPH["mission_ctrl.search.session"]
    assert "mission_ctrl" in {m.split(".")[0] for m in GRAPH["sim_bridge.direct_run"]}
    assert {"fake_autopilot.vehicle", "fake_autopilot.services.command", "fake_autopilot.flavours.px4",
            "mission_ctrl.plans.formats"} <= set(MODULES)
    # relative imports resolved, one level and two
    assert "fake_autopilot.flavours" in GRAPH["fake_autopilot.services.command"]
    assert "fake_autopilot.flavours.base" in GRAPH["fake_autopilot.flavours.px4"]
    assert GRAPH["mission_ctrl.plans.formats"]
    assert "pymavlink" in IMPORTED["fake_autopilot.sitl_fleet"]  # libraries too


def test_the_cycle_check_finds_a_cycle():
    graph = {"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}
    assert _cycle_from(graph, "d") == ["a", "b", "c", "a"]
    assert _cycle_from({"a": {"b"}, "b": set()}, "a") is None


@pytest.mark.parametrize("package", PACKAGES)
def test_each_package_imports_only_what_its_role_allows(package):
    bad = sorted(f"{a} -> {b}" for a, bs in GRAPH.items() if a.split(".")[0] == package
                 for b in bs if b.split(".")[0] not in ALLOWED[package] | {package})
    assert not bad, "imports across the boundary: " + "; ".join(bad)


@pytest.mark.parametrize("package", sorted(LIBRARIES))
def test_a_package_imports_only_its_libraries_and_the_standard_library(package):
    allowed = LIBRARIES[package] | set(PACKAGES) | set(sys.stdlib_module_names)
    foreign = sorted(f"{m} -> {i}" for m, imported in IMPORTED.items() if m.split(".")[0] == package
                     for i in imported
                     if i.split(".")[0] not in allowed | ALSO_ALLOWED.get(m, set()))
    assert not foreign, "; ".join(foreign)


@pytest.mark.parametrize("library", sorted(ONLY_BELOW))
def test_an_extras_library_is_imported_only_where_it_belongs(library):
    bad = sorted(f"{m} -> {i}" for m, imported in IMPORTED.items() if not _below(m, ONLY_BELOW[library])
                 for i in imported if i.split(".")[0] == library)
    assert not bad, "; ".join(bad)


@pytest.mark.parametrize("prefix", sorted(NOT_BELOW))
def test_what_a_part_may_not_import(prefix):
    assert any(_below(m, prefix) for m in MODULES), "the rule names modules that exist"
    bad = sorted(f"{m} -> {i}" for m, imported in IMPORTED.items() if _below(m, prefix)
                 for i in imported for no in NOT_BELOW[prefix] if _below(i, no))
    assert not bad, "; ".join(bad)


def test_no_import_cycle_between_files():
    for name in sorted(GRAPH):
        cycle = _cycle_from(GRAPH, name)
        assert cycle is None, "import cycle: " + " -> ".join(cycle)


def test_no_module_is_longer_than_the_limit():
    long = {n: len(p.read_text(encoding="utf-8").splitlines()) for n, p in WRITTEN.items()}
    assert not {n: k for n, k in long.items() if k > MAX_MODULE_LINES}


def test_no_function_is_longer_than_the_limit():
    long = []
    for name, path in WRITTEN.items():
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                n = node.end_lineno - node.lineno + 1
                if n > MAX_FUNCTION_LINES:
                    long.append(f"{name}.{node.name}: {n} lines")
    assert not long, "; ".join(long)
