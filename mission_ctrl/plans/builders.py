"""Plans and map features of a search on the grid: what ``coopsearch`` writes for users.

:func:`grid_search_plan` makes one vehicle's mission from its path of cells (takeoff, the
cell centres at the grid's altitude, RTL) with the search area as inclusion fence and every
threat's attack region as exclusion fence. :func:`search_features` makes the GeoJSON layers
of a whole search: area, threat regions, confirmed target cells and every vehicle's path.
"""

from __future__ import annotations

from typing import Any, Iterable, Mapping, Sequence

import numpy as np
from pymavlink import mavutil

from mission_ctrl.geo import GeoGrid

from .geojson import Feature
from .geometry import (cell_centres, cell_polygon, cell_xy, region_cells, region_outline,
                       search_area_fence, threat_fences, vertices_latlon)
from .items import GLOBAL_FRAMES
from .model import GeoPoint, Plan, search_mission

mavlink = mavutil.mavlink

# Colours for vehicle paths (simplestyle "stroke"), cycled.
PATH_COLOURS = ("#1f77b4", "#ff7f0e", "#9467bd", "#8c564b", "#e377c2", "#17becf", "#bcbd22", "#7f7f7f")
THREAT_COLOUR = "#d62728"
TARGET_COLOUR = "#2ca02c"
AREA_COLOUR = "#555555"


def grid_search_plan(grid: GeoGrid, path: Sequence, *, threats: Iterable = (), phi: float = 2.0,
                     metric: str = "chebyshev", home: GeoPoint | None = None, hull: bool = False,
                     fence: bool = True, **plan_kwargs) -> Plan:
    """One vehicle's search mission over ``path`` (cells as (x, y) or flat indices).

    Waypoints are the cell centres at ``grid.altitude`` above home; ``home`` defaults to the
    centre of the first cell at the grid origin's height ``grid.alt0``. With ``fence`` the
    plan's geofence is the search area (inclusion) and each threat region (exclusion).
    Other keyword arguments go to :class:`Plan`.
    """
    centres = cell_centres(grid, path)
    if not centres:
        raise ValueError("an empty path makes no search mission")
    if home is None:
        home = GeoPoint(centres[0][0], centres[0][1], grid.alt0)
    if fence:
        plan_kwargs.setdefault("polygons", [search_area_fence(grid),
                                            *threat_fences(grid, threats, phi, metric, hull=hull)])
    return search_mission(centres, grid.altitude, home, **plan_kwargs)


def _per_threat(value, n: int) -> list:
    if value is None:
        return [None] * n
    arr = np.broadcast_to(np.asarray(value, dtype=float), (n,))
    return [float(v) for v in arr]


def search_features(grid: GeoGrid, paths: Mapping[int, Sequence] | Sequence[Sequence],
                    confirmed: Iterable = (), threats: Iterable = (), *, phi: float = 2.0,
                    metric: str = "chebyshev", pkill: float | Sequence[float] | None = None,
                    hull: bool = False, targets_as_points: bool = False) -> list[Feature]:
    """GeoJSON features of a search, bottom layer first.

    - ``search_area``: the grid outline (Polygon);
    - ``threat_region``: one Polygon per threat (outline as in :mod:`.geometry`), with its
      index ``threat``, cell, ``phi``, ``metric`` and ``pkill``;
    - ``confirmed_target``: one Polygon per confirmed cell (a Point at its centre with
      ``targets_as_points``), with the cell;
    - ``vehicle_path``: one LineString per vehicle through its cell centres (a Point for a
      one-cell path; empty paths are left out), with the ``vehicle`` id and its cell count.

    ``paths`` maps vehicle ids to cell sequences (or is a list, ids 0..N-1); cells are
    (x, y) or flat indices ``y * Lx + x``.
    """
    feats: list[Feature] = [Feature("Polygon", tuple(grid.corners()), {
        "kind": "search_area", "Lx": grid.Lx, "Ly": grid.Ly, "cell_size_m": grid.cell_size,
        "heading_deg": grid.heading, "altitude_m": grid.altitude,
        "stroke": AREA_COLOUR, "stroke-width": 2, "fill-opacity": 0.0})]
    threats = [cell_xy(t, grid.Lx) for t in threats]
    for j, (t, pk) in enumerate(zip(threats, _per_threat(pkill, len(threats)))):
        ring = vertices_latlon(grid, region_outline(grid, t, phi, metric, hull=hull))
        props: dict[str, Any] = {"kind": "threat_region", "threat": j, "cell_x": t[0], "cell_y": t[1],
                                 "phi": float(phi), "metric": metric,
                                 "cells": len(region_cells(grid, t, phi, metric)),
                                 "outline": "convex_hull" if hull else "cells"}
        if pk is not None:
            props["pkill"] = pk
        props.update({"stroke": THREAT_COLOUR, "fill": THREAT_COLOUR, "fill-opacity": 0.25})
        feats.append(Feature("Polygon", ring, props))
    for c in confirmed:
        x, y = cell_xy(c, grid.Lx)
        props = {"kind": "confirmed_target", "cell_x": x, "cell_y": y}
        if targets_as_points:
            feats.append(Feature("Point", tuple(cell_centres(grid, [(x, y)])),
                                 {**props, "marker-color": TARGET_COLOUR}))
        else:
            feats.append(Feature("Polygon", cell_polygon(grid, (x, y)),
                                 {**props, "stroke": TARGET_COLOUR, "fill": TARGET_COLOUR,
                                  "fill-opacity": 0.5}))
    items = paths.items() if isinstance(paths, Mapping) else enumerate(paths)
    for k, (vid, path) in enumerate(items):
        pts = cell_centres(grid, path)
        if not pts:
            continue
        colour = PATH_COLOURS[k % len(PATH_COLOURS)]
        props = {"kind": "vehicle_path", "vehicle": int(vid), "cells": len(pts)}
        if len(pts) == 1:
            feats.append(Feature("Point", tuple(pts), {**props, "marker-color": colour}))
        else:
            feats.append(Feature("LineString", tuple(pts), {**props, "stroke": colour, "stroke-width": 3}))
    return feats


def plan_features(plan: Plan, vehicle: int | None = None) -> list[Feature]:
    """GeoJSON features of a plan: fence polygons, rally points, home and the mission's path.

    The path joins the positions of the mission items with a global frame, in order.
    """
    base: dict[str, Any] = {} if vehicle is None else {"vehicle": vehicle}
    feats = [Feature("Polygon", p.vertices,
                     {**base, "kind": "fence_inclusion" if p.inclusion else "fence_exclusion",
                      "stroke": AREA_COLOUR if p.inclusion else THREAT_COLOUR,
                      "fill-opacity": 0.0 if p.inclusion else 0.25})
             for p in plan.polygons]
    feats += [Feature("Point", ((r.latitude, r.longitude),), {**base, "kind": "rally_point",
                                                               "altitude_m": r.altitude})
              for r in plan.rally_points]
    h = plan.home
    feats.append(Feature("Point", ((h.latitude, h.longitude),),
                         {**base, "kind": "home", "altitude_amsl_m": h.altitude}))
    pts = [(it.latitude, it.longitude) for it in plan.items if it.frame in GLOBAL_FRAMES]
    if len(pts) >= 2:
        feats.append(Feature("LineString", tuple(pts), {**base, "kind": "mission_path",
                                                        "items": len(plan.items)}))
    return feats
