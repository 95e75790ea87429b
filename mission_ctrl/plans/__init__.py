"""Mission plans in the formats ground stations use: QGroundControl ``.plan``, ``QGC WPL 110``
``.waypoints`` and GeoJSON, written and read; built from the search grid and its paths.

A file that does not read cleanly raises :class:`PlanFormatError` (a ``ValueError``) whose
one-line message names the file, the item or line, and the problem; nothing partial is
returned. ``plan.schema.json`` (:func:`plan_schema`) is the JSON Schema of the ``.plan``
files written here.
"""

from __future__ import annotations

import json
import os
from importlib import resources
from pathlib import Path
from typing import Any

from .builders import grid_search_plan, plan_features, search_features
from .geojson import (Feature, dumps_geojson, feature_collection, features_from_json,
                      loads_geojson, read_geojson, same_features, write_geojson)
from .geometry import (cell_polygon, cell_centres, cells_outline, convex_hull, region_cells,
                       region_outline, search_area_fence, threat_fences)
from .files import PlanFormatError
from .items import GLOBAL_FRAMES, MissionItem, from_int_frame, rtl_item, takeoff_item, to_int_frame, waypoint_item
from .model import FenceCircle, FencePolygon, GeoPoint, Plan, fence_from_items, keeps_home_as_item0, search_mission
from .qgc_plan import dumps_plan, loads_plan, plan_from_json, plan_to_json, read_plan, write_plan
from .wpl import dumps_waypoints, loads_waypoints, read_waypoints, write_waypoints

WAYPOINTS_SUFFIXES = (".waypoints", ".txt", ".mission")


def read_mission_file(path: str | os.PathLike, **plan_kwargs) -> Plan:
    """Read a ``.plan`` or a ``QGC WPL 110`` file, told apart by the suffix.

    ``.plan`` is QGroundControl JSON; ``.waypoints``, ``.txt`` and ``.mission`` are
    ``QGC WPL 110`` text, for which ``plan_kwargs`` give what the format does not carry.
    """
    suffix = Path(path).suffix.lower()
    if suffix == ".plan":
        return read_plan(path)
    if suffix in WAYPOINTS_SUFFIXES:
        return read_waypoints(path, **plan_kwargs)
    raise PlanFormatError(str(path), "",
                          f"unknown suffix {suffix!r}: expected .plan or {', '.join(WAYPOINTS_SUFFIXES)}")


def plan_schema() -> dict[str, Any]:
    """The JSON Schema (draft 2020-12) of the ``.plan`` files this package writes."""
    return json.loads(resources.files(__package__).joinpath("plan.schema.json").read_text("utf-8"))


__all__ = [
    "Feature", "FenceCircle", "FencePolygon", "GLOBAL_FRAMES", "GeoPoint", "MissionItem", "Plan",
    "PlanFormatError", "cell_centres", "cell_polygon", "cells_outline", "convex_hull",
    "dumps_geojson", "dumps_plan", "dumps_waypoints", "feature_collection", "features_from_json",
    "fence_from_items", "from_int_frame", "grid_search_plan", "loads_geojson", "loads_plan",
    "loads_waypoints", "plan_features", "plan_from_json", "plan_schema", "plan_to_json",
    "read_geojson", "read_mission_file", "read_plan", "read_waypoints", "region_cells",
    "region_outline", "rtl_item",
    "same_features", "search_area_fence", "search_features", "search_mission", "takeoff_item",
    "threat_fences", "to_int_frame", "waypoint_item", "write_geojson", "write_plan",
    "write_waypoints",
]
