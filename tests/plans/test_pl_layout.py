"""The layout of mission_ctrl/plans: module and function sizes, imports, where names live."""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import pytest

import mission_ctrl
import mission_ctrl.plans as plans
import mission_ctrl.plans.model as model
import mission_ctrl.plans.qgc_plan as qgc_plan

PACKAGE_ROOT = Path(mission_ctrl.__file__).parent          # .../mission_ctrl
REPO_ROOT = PACKAGE_ROOT.parent
PLANS_FILES = sorted((PACKAGE_ROOT / "plans").glob("*.py"))
MAX_MODULE_LINES = 400
MAX_FUNCTION_LINES = 60
FORBIDDEN = ("sim_bridge", "fake_autopilot", "mission_ctrl.cli")


def module_name(path: Path) -> str:
    parts = path.relative_to(REPO_ROOT).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def imported_names(path: Path) -> set[str]:
    """Every module a file imports, at top level or inside functions, relative imports resolved.

    ``from package import name`` counts as importing ``package.name`` when that is a module
    of the project, else ``package``.
    """
    name = module_name(path)
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    out: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            out.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")[:len(package.split(".")) - (node.level - 1)]
                mod = ".".join(base + ([node.module] if node.module else []))
            else:
                mod = node.module
            out.update(f"{mod}.{a.name}" if _is_module(f"{mod}.{a.name}") else mod for a in node.names)
    return out


def _is_module(dotted: str) -> bool:
    p = REPO_ROOT.joinpath(*dotted.split("."))
    return p.with_suffix(".py").is_file() or (p / "__init__.py").is_file()


def import_graph() -> dict[str, set[str]]:
    """Imports between the modules of the mission_ctrl package."""
    files = {module_name(p): p for p in PACKAGE_ROOT.rglob("*.py")}
    return {m: {i for i in imported_names(p) if i in files and i != m} for m, p in files.items()}


def cycles_through(graph: dict[str, set[str]], prefix: str) -> list[list[str]]:
    """Import cycles (as module paths) that pass through a module whose name starts with ``prefix``."""
    found: list[list[str]] = []
    state: dict[str, int] = {}  # 1: on the current path, 2: done

    def visit(m: str, path: list[str]) -> None:
        state[m] = 1
        for n in sorted(graph.get(m, ())):
            if state.get(n) == 1:
                cycle = path[path.index(n):] + [n]
                if any(c.startswith(prefix) for c in cycle):
                    found.append(cycle)
            elif n not in state:
                visit(n, path + [n])
        state[m] = 2

    for m in sorted(graph):
        if m not in state:
            visit(m, [m])
    return found


@pytest.mark.parametrize("path", PLANS_FILES, ids=lambda p: p.name)
def test_no_plans_module_is_over_400_lines(path):
    n = len(path.read_text().splitlines())
    assert n <= MAX_MODULE_LINES, f"{path.name}: {n} lines"


@pytest.mark.parametrize("path", PLANS_FILES, ids=lambda p: p.name)
def test_no_plans_function_is_over_60_lines(path):
    long = [(n.name, n.end_lineno - n.lineno + 1) for n in ast.walk(ast.parse(path.read_text()))
            if isinstance(n, (ast.FunctionDef, ast.AsyncFunctionDef))
            and n.end_lineno - n.lineno + 1 > MAX_FUNCTION_LINES]
    assert not long, f"{path.name}: {long}"


def test_plans_modules_import_no_cycle():
    graph = import_graph()
    assert "mission_ctrl.plans.formats" in graph and graph["mission_ctrl.plans.formats"], "the graph was read"
    assert cycles_through(graph, "mission_ctrl.plans") == []


def test_the_cycle_check_finds_a_cycle():
    graph = {"mission_ctrl.plans.a": {"mission_ctrl.plans.b"}, "mission_ctrl.plans.b": {"mission_ctrl.plans.a"},
             "mission_ctrl.x": set()}
    assert cycles_through(graph, "mission_ctrl.plans") == [["mission_ctrl.plans.a", "mission_ctrl.plans.b",
                                                            "mission_ctrl.plans.a"]]


@pytest.mark.parametrize("path", PLANS_FILES, ids=lambda p: p.name)
def test_plans_modules_do_not_import_the_simulator_the_fake_autopilot_or_the_cli(path):
    bad = sorted(i for i in imported_names(path) if i.startswith(FORBIDDEN))
    assert not bad, f"{path.name} imports {bad}"


def test_importing_every_plans_module_loads_no_simulator_fake_autopilot_or_cli():
    names = [module_name(p) for p in PLANS_FILES]
    code = (f"import importlib, sys\nfor m in {names!r}: importlib.import_module(m)\n"
            f"print(sorted(m for m in sys.modules if m.startswith({FORBIDDEN!r})))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, timeout=120)
    assert out.stdout.strip() == "[]"


# the names model.py defined before it was split by responsibility
MODEL_NAMES = ("PlanFormatError", "GLOBAL_FRAMES", "POSITION_COMMANDS", "LatLon", "to_int_frame",
               "from_int_frame", "frame_name", "command_name", "MissionItem", "position_problem",
               "GeoPoint", "FencePolygon", "FenceCircle", "Plan", "fence_from_items", "takeoff_item",
               "waypoint_item", "rtl_item", "search_mission")


def test_names_stay_importable_where_they_were():
    assert all(hasattr(plans, n) for n in plans.__all__)
    assert all(hasattr(model, n) for n in model.__all__)
    assert set(MODEL_NAMES) <= set(model.__all__)
    for n in set(MODEL_NAMES) & set(plans.__all__):
        assert getattr(model, n) is getattr(plans, n), n
    for n in ("read_text", "write_text_atomic", "loads_json", "read_plan", "write_plan"):
        assert callable(getattr(qgc_plan, n)), n


def test_firmwares_are_told_apart_by_the_flavour_registry_not_in_plans():
    """No function of plans compares a firmware type with a MAV_AUTOPILOT: it asks the
    ground side's flavour registry (keeps_home_as_item0), which answers per flavour."""
    from mission_ctrl.link.flavours import flavours
    from mission_ctrl.plans.model import keeps_home_as_item0
    from pymavlink import mavutil

    mav = mavutil.mavlink
    assert keeps_home_as_item0(mav.MAV_AUTOPILOT_ARDUPILOTMEGA)
    assert not keeps_home_as_item0(mav.MAV_AUTOPILOT_PX4)
    assert not keeps_home_as_item0(mav.MAV_AUTOPILOT_GENERIC)  # no flavour: QGC's generic rule
    assert {f.firmware for f in flavours() if f.item0_is_home} == {mav.MAV_AUTOPILOT_ARDUPILOTMEGA}
    places = []
    for path in PLANS_FILES:
        tree = ast.parse(path.read_text())
        for fn in [n for n in ast.walk(tree) if isinstance(n, (ast.FunctionDef, ast.AsyncFunctionDef))]:
            for cmp in [n for n in ast.walk(fn) if isinstance(n, ast.Compare)]:
                if any(isinstance(x, ast.Attribute) and x.attr.startswith("MAV_AUTOPILOT_")
                       for side in [cmp.left, *cmp.comparators] for x in ast.walk(side)):
                    places.append(f"{path.name}:{fn.name}")
    assert places == []
