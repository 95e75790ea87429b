"""What mission_ctrl/plans is made of, beyond the layout every package keeps
(tests/test_layout.py: sizes, cycles, no simulator, fake autopilot or CLI imported):
importing it loads none of those either, its names stay where they were, and firmwares
are told apart by the flavour registry."""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import mission_ctrl
import mission_ctrl.plans as plans
import mission_ctrl.plans.model as model
import mission_ctrl.plans.qgc_plan as qgc_plan

PACKAGE_ROOT = Path(mission_ctrl.__file__).parent          # .../mission_ctrl
REPO_ROOT = PACKAGE_ROOT.parent
PLANS_FILES = sorted((PACKAGE_ROOT / "plans").glob("*.py"))
FORBIDDEN = ("sim_bridge", "fake_autopilot", "mission_ctrl.cli")


def module_name(path: Path) -> str:
    parts = path.relative_to(REPO_ROOT).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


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
