"""Shared plans, feature sets and checks for the mission-plan format tests."""

from __future__ import annotations

import math
from dataclasses import replace

import pytest
from pymavlink import mavutil

from mission_ctrl.geo import GeoGrid
from mission_ctrl.plans import (FenceCircle, GeoPoint, MissionItem, Plan, grid_search_plan,
                                search_features, search_mission)

ml = mavutil.mavlink

GRIDS = {
    "zurich": GeoGrid(47.397742, 8.545594, 30.0, 20, 20, heading=0.0, altitude=50.0, alt0=488.0),
    "canberra_rotated": GeoGrid(-35.363262, 149.165237, 50.0, 12, 8, heading=37.5, altitude=80.0, alt0=584.0),
    "reykjavik_east": GeoGrid(64.1, -21.9, 10.0, 6, 9, heading=90.0, altitude=30.0),
}

PATHS = [[(2, 0), (2, 1), (3, 2), (3, 3), (4, 4)], [(5, 0), (5, 1), (5, 2)]]


def _plans() -> dict[str, Plan]:
    g = GRIDS["zurich"]
    out = {
        "paper_chebyshev": grid_search_plan(g, PATHS[0], threats=[(5, 5), (0, 0), (19, 12)], phi=2),
        "euclidean_exact": grid_search_plan(GRIDS["canberra_rotated"], [(1, 0), (1, 1), (2, 2)],
                                            threats=[(6, 4), (11, 7)], phi=2, metric="euclidean",
                                            firmware_type=ml.MAV_AUTOPILOT_PX4),
        "euclidean_hull": grid_search_plan(GRIDS["reykjavik_east"], [(0, 0), (1, 1)], threats=[(3, 4)],
                                           phi=2.5, metric="euclidean", hull=True,
                                           vehicle_type=ml.MAV_TYPE_HEXAROTOR, cruise_speed=12.5,
                                           hover_speed=4.0),
        "no_threats_flat_cells": grid_search_plan(g, [20 * 0 + 3, 20 * 1 + 3, 20 * 2 + 4]),
    }
    # a hand-made plan with every part of the format filled in
    rich = search_mission([(47.3980, 8.5460), (47.3985, 8.5466)], 40.0, GeoPoint(47.3977, 8.5456, 488.25),
                          hold=2.0, acceptance_radius=3.0,
                          circles=[FenceCircle((47.3979, 8.5458), 120.0, True),
                                   FenceCircle((47.3990, 8.5470), 15.5, False)],
                          rally_points=[GeoPoint(47.3978, 8.5457, 30.0)],
                          breach_return=GeoPoint(47.3978, 8.5458, 25.0))
    rich.items.insert(2, MissionItem(3, ml.MAV_FRAME_MISSION, ml.MAV_CMD_DO_CHANGE_SPEED,
                                     param1=1.0, param2=7.5, param3=-1.0, param4=math.nan))
    rich.items[:] = [replace(it, seq=i + 1) for i, it in enumerate(rich.items)]
    out["rich_hand_made"] = rich
    return out


PLANS = _plans()


def feature_sets():
    g = GRIDS["zurich"]
    return {
        "paper": search_features(g, PATHS, confirmed=[(4, 4), (10, 3)], threats=[(5, 5), (0, 0), 20 * 12 + 19],
                                 pkill=0.2),
        "euclidean_points": search_features(GRIDS["canberra_rotated"], {7: [(1, 0), (1, 1)], 9: [(3, 3)]},
                                            confirmed=[(2, 2)], threats=[(6, 4)], phi=2, metric="euclidean",
                                            pkill=[0.35], targets_as_points=True),
        "hull_no_targets": search_features(GRIDS["reykjavik_east"], [[(0, 0), (1, 1), (2, 2)], []],
                                           threats=[(3, 4), (5, 8)], phi=1.5, metric="euclidean", hull=True),
    }


def assert_same_items(a: list[MissionItem], b: list[MissionItem], **kw) -> None:
    assert len(a) == len(b)
    for x, y in zip(a, b):
        assert x.matches(y, **kw), f"{x} != {y}"


def assert_same_plan(a: Plan, b: Plan, *, mission_only: bool = False) -> None:
    assert_same_items(a.items, b.items)
    for p, q in ((a.home.latitude, b.home.latitude), (a.home.longitude, b.home.longitude)):
        assert abs(p - q) <= 1e-7
    assert a.home.altitude == pytest.approx(b.home.altitude, abs=1e-6)
    if mission_only:
        return
    assert (a.vehicle_type, a.firmware_type) == (b.vehicle_type, b.firmware_type)
    assert (a.cruise_speed, a.hover_speed) == (b.cruise_speed, b.hover_speed)
    assert [p.inclusion for p in a.polygons] == [p.inclusion for p in b.polygons]
    for p, q in zip(a.polygons, b.polygons):
        assert len(p.vertices) == len(q.vertices)
        assert all(abs(u - v) <= 1e-7 for pv, qv in zip(p.vertices, q.vertices) for u, v in zip(pv, qv))
    assert len(a.polygons) == len(b.polygons)
    assert a.circles == b.circles
    assert a.rally_points == b.rally_points
    assert a.breach_return == b.breach_return


def rfc7946_problems(obj) -> list[str]:
    """Violations of RFC 7946 in a FeatureCollection written by the project (empty if none)."""
    bad: list[str] = []

    def position(p, where):
        if not (isinstance(p, list) and len(p) in (2, 3) and all(isinstance(c, (int, float)) for c in p)):
            bad.append(f"{where}: position {p!r} is not [lon, lat]")
            return
        lon, lat = p[0], p[1]
        if not -180 <= lon <= 180:
            bad.append(f"{where}: longitude {lon} out of [-180, 180]")
        if not -90 <= lat <= 90:
            bad.append(f"{where}: latitude {lat} out of [-90, 90]")

    def ring_area(ring):  # shoelace in (lon, lat): > 0 counter-clockwise
        return sum(ring[i][0] * ring[i + 1][1] - ring[i + 1][0] * ring[i][1] for i in range(len(ring) - 1))

    if obj.get("type") != "FeatureCollection" or not isinstance(obj.get("features"), list):
        return ["not a FeatureCollection"]
    if "crs" in obj:
        bad.append("crs member present (RFC 7946 section 4 removed it)")
    for i, f in enumerate(obj["features"]):
        where = f"feature {i}"
        if f.get("type") != "Feature" or "properties" not in f or "geometry" not in f:
            bad.append(f"{where}: not a Feature with geometry and properties")
            continue
        g = f["geometry"]
        t, c = g.get("type"), g.get("coordinates")
        if t == "Point":
            position(c, where)
        elif t == "LineString":
            if len(c) < 2:
                bad.append(f"{where}: LineString of {len(c)} positions")
            for p in c:
                position(p, where)
        elif t == "Polygon":
            for k, ring in enumerate(c):
                for p in ring:
                    position(p, where)
                if len(ring) < 4:
                    bad.append(f"{where}: ring {k} has {len(ring)} positions")
                if ring[0] != ring[-1]:
                    bad.append(f"{where}: ring {k} is not closed")
                area = ring_area(ring)
                if (k == 0 and area <= 0) or (k > 0 and area >= 0):
                    bad.append(f"{where}: ring {k} winds the wrong way")
        else:
            bad.append(f"{where}: unexpected geometry {t!r}")
    return bad
