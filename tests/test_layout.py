"""The code's structure holds: the ground side stands alone, no import cycles, small parts.

Imports are read from the source (module level and inside functions alike), so an
import hidden in a function still counts.
"""

from __future__ import annotations

import ast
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


def _modules() -> dict[str, Path]:
    out = {}
    for pkg in PACKAGES:
        for p in sorted((ROOT / pkg).rglob("*.py")):
            rel = p.relative_to(ROOT)
            parts = list(rel.with_suffix("").parts)
            if parts[-1] == "__init__":
                parts.pop()
            out[".".join(parts)] = p
    return out


MODULES = _modules()
WRITTEN = {n: p for n, p in MODULES.items() if p.relative_to(ROOT).as_posix() not in GENERATED}


def _imports(name: str, path: Path) -> set[str]:
    """Project modules that ``name`` imports (the deepest existing module of each import)."""
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    found = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")[: len(package.split(".")) - node.level + 1]
                mod = ".".join(base + ([node.module] if node.module else []))
            else:
                mod = node.module or ""
            # ``from pkg import sub`` depends on the submodule; ``from pkg import name``
            # on the module that defines the name
            targets = [f"{mod}.{a.name}" if f"{mod}.{a.name}" in MODULES else mod
                       for a in node.names]
        elif isinstance(node, ast.Import):
            targets = [a.name for a in node.names]
        else:
            continue
        for t in targets:
            while t and t not in MODULES and "." in t:
                t = t.rpartition(".")[0]
            if t in MODULES and t != name:
                found.add(t)
    return found


GRAPH = {name: _imports(name, path) for name, path in MODULES.items()}


def _cycle_from(start: str) -> list[str] | None:
    stack, on_path, done = [(start, iter(sorted(GRAPH[start])))], [start], set()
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
            stack.append((child, iter(sorted(GRAPH[child]))))
            on_path.append(child)
    return None


def test_the_layout_check_sees_every_package_and_their_imports():
    assert {n.split(".")[0] for n in MODULES} == set(PACKAGES)
    assert "mission_ctrl.search.planner" in GRAPH["mission_ctrl.search.session"]
    assert "mission_ctrl" in {m.split(".")[0] for m in GRAPH["sim_bridge.direct"]}


@pytest.mark.parametrize("package", PACKAGES)
def test_each_package_imports_only_what_its_role_allows(package):
    bad = sorted(f"{a} -> {b}" for a, bs in GRAPH.items() if a.split(".")[0] == package
                 for b in bs if b.split(".")[0] not in ALLOWED[package] | {package})
    assert not bad, "imports across the boundary: " + "; ".join(bad)


def test_no_import_cycle_between_files():
    for name in sorted(GRAPH):
        cycle = _cycle_from(name)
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
