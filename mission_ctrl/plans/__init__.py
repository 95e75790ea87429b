"""Mission plans in the formats ground stations use: QGroundControl ``.plan``, ``QGC WPL 110``
``.waypoints`` and GeoJSON, written and read; built from the search grid and its paths.

The formats are one registry (:mod:`.formats`): :func:`format_named`, :func:`format_for_path`,
:func:`format_names`, :func:`all_formats`, :func:`mission_formats`; :func:`read_mission_file` and
:func:`write_mission_file` choose the format from a file's suffix.

A file that does not read cleanly raises :class:`PlanFormatError` (a ``ValueError``) whose
one-line message names the file, the item or line, and the problem; nothing partial is
returned. ``plan.schema.json`` (:func:`plan_schema`) is the JSON Schema of the ``.plan``
files written here.
"""

from __future__ import annotations

import json
from importlib import resources
from typing import Any

from .builders import grid_search_plan, plan_features, search_features
from .files import PlanFormatError
from .formats import (GeoJsonFormat, PlanFormat, QgcPlanFormat, WaypointsFormat, all_formats,
                      format_for_path, format_named, format_names, mission_formats, read_mission_file,
                      register_format, write_mission_file)
from .geojson import (Feature, dumps_geojson, feature_collection, features_from_json,
                      loads_geojson, read_geojson, same_features, write_geojson)
from .geometry import (cell_polygon, cell_centres, cells_outline, convex_hull, region_cells,
                       region_outline, search_area_fence, threat_fences)
from .items import (GLOBAL_FRAMES, MissionItem, from_int_frame, rtl_item, takeoff_item, to_int_frame,
                    waypoint_item)
from .model import (FenceCircle, FencePolygon, GeoPoint, Plan, fence_from_items, keeps_home_as_item0,
                    search_mission)
from .qgc_plan import dumps_plan, loads_plan, plan_from_json, plan_to_json, read_plan, write_plan
from .wpl import dumps_waypoints, loads_waypoints, read_waypoints, write_waypoints

WAYPOINTS_SUFFIXES = format_named("waypoints").suffixes


def plan_schema() -> dict[str, Any]:
    """The JSON Schema (draft 2020-12) of the ``.plan`` files this package writes."""
    return json.loads(resources.files(__package__).joinpath("plan.schema.json").read_text("utf-8"))


__all__ = [
    "Feature", "FenceCircle", "FencePolygon", "GLOBAL_FRAMES", "GeoJsonFormat", "GeoPoint",
    "MissionItem", "Plan", "PlanFormat", "PlanFormatError", "QgcPlanFormat", "WaypointsFormat",
    "all_formats", "cell_centres", "cell_polygon", "cells_outline", "convex_hull",
    "dumps_geojson", "dumps_plan", "dumps_waypoints", "feature_collection",
    "features_from_json", "fence_from_items", "format_for_path", "format_named", "format_names",
    "from_int_frame", "grid_search_plan", "keeps_home_as_item0", "loads_geojson", "loads_plan",
    "loads_waypoints", "mission_formats", "plan_features", "plan_from_json", "plan_schema",
    "plan_to_json", "read_geojson", "read_mission_file", "read_plan", "read_waypoints",
    "region_cells", "region_outline", "register_format", "rtl_item", "same_features",
    "search_area_fence", "search_features", "search_mission", "takeoff_item", "threat_fences",
    "to_int_frame", "waypoint_item", "write_geojson", "write_mission_file", "write_plan",
    "write_waypoints",
]
