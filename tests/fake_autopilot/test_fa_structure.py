"""Structure of the fake_autopilot package: small modules and functions, no import cycles,
and no imports beyond the dialect, pymavlink, numpy and the standard library."""

from __future__ import annotations

import ast
import sys
from pathlib import Path

import pytest

import fake_autopilot

PACKAGE = Path(fake_autopilot.__file__).resolve().parent
FILES = sorted(PACKAGE.rglob("*.py"))
MAX_MODULE_LINES = 400
MAX_FUNCTION_LINES = 60
ALLOWED_TOP_LEVEL = {"fake_autopilot", "coopsearch_dialect", "pymavlink", "numpy"}
ALSO_ALLOWED = {"fake_autopilot.pytest_plugin": {"pytest"}}  # a pytest plugin imports pytest


def _module_name(path: Path) -> str:
    parts = ["fake_autopilot", *path.relative_to(PACKAGE).with_suffix("").parts]
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


MODULES = {_module_name(p): p for p in FILES}


def _imports(path: Path) -> set[str]:
    """Every module named by an import anywhere in the file (functions and
    ``if TYPE_CHECKING:`` blocks included), relative imports resolved."""
    name = _module_name(path)
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    out: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            out.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.rsplit(".", node.level - 1)[0] if node.level > 1 else package
                base = f"{base}.{node.module}" if node.module else base
            else:
                base = node.module or ""
            for a in node.names:  # ``from pkg import mod`` names the submodule
                sub = f"{base}.{a.name}"
                out.add(sub if sub in MODULES else base)
    out.discard("__future__")
    return out


def test_the_checks_see_every_module_and_resolve_relative_imports():
    assert {"fake_autopilot.vehicle", "fake_autopilot.models", "fake_autopilot.services.command",
            "fake_autopilot.flavours", "fake_autopilot.flavours.px4"} <= set(MODULES)
    assert "fake_autopilot.flavours" in _imports(MODULES["fake_autopilot.services.command"])
    assert "fake_autopilot.flavours.base" in _imports(MODULES["fake_autopilot.flavours.px4"])


@pytest.mark.parametrize("path", FILES, ids=lambda p: str(p.relative_to(PACKAGE)))
def test_module_is_at_most_400_lines(path):
    assert len(path.read_text().splitlines()) <= MAX_MODULE_LINES


@pytest.mark.parametrize("path", FILES, ids=lambda p: str(p.relative_to(PACKAGE)))
def test_functions_are_at_most_60_lines(path):
    long = [(n.name, n.end_lineno - n.lineno + 1) for n in ast.walk(ast.parse(path.read_text()))
            if isinstance(n, (ast.FunctionDef, ast.AsyncFunctionDef))
            and n.end_lineno - n.lineno + 1 > MAX_FUNCTION_LINES]
    assert long == []


def _cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Import cycles of ``graph`` (module -> modules it imports), found depth first."""
    cycles: list[list[str]] = []
    done: set[str] = set()

    def visit(m: str, path: list[str]) -> None:
        for nxt in sorted(graph.get(m, ())):
            if nxt in path:
                cycles.append(path[path.index(nxt):] + [nxt])
            elif nxt not in done:
                visit(nxt, path + [nxt])
        done.add(m)

    for m in sorted(graph):
        if m not in done:
            visit(m, [m])
    return cycles


def test_no_module_imports_one_that_imports_it_back():
    assert _cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c", "a"]]  # the check works
    graph = {m: {i for i in _imports(p) if i in MODULES and i != m} for m, p in MODULES.items()}
    assert _cycles(graph) == []


def test_imports_only_the_dialect_pymavlink_numpy_and_the_standard_library():
    foreign = {}
    for m, p in MODULES.items():
        for i in _imports(p):
            top = i.split(".")[0]
            if top not in ALLOWED_TOP_LEVEL and top not in sys.stdlib_module_names \
                    and top not in ALSO_ALLOWED.get(m, ()):
                foreign.setdefault(m, set()).add(i)
    assert foreign == {}
