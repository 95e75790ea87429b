"""The plan model and its builders: mission items, vehicle numbering, fences from the grid."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from pl_samples import GRIDS, PLANS
from pymavlink import mavutil

from mission_ctrl.plans import (FencePolygon, GeoPoint, MissionItem, Plan, cells_outline, convex_hull,
                                fence_from_items, from_int_frame, grid_search_plan, keeps_home_as_item0,
                                region_cells, region_outline, search_mission, threat_fences, to_int_frame)
from mission_ctrl.search.maps import attack_region

ml = mavutil.mavlink


def test_search_mission_is_takeoff_waypoints_at_altitude_then_rtl():
    home = GeoPoint(47.0, 8.0, 400.0)
    plan = search_mission([(47.001, 8.001), (47.002, 8.002)], 60.0, home)
    cmds = [it.command for it in plan.items]
    assert cmds == [ml.MAV_CMD_NAV_TAKEOFF, ml.MAV_CMD_NAV_WAYPOINT, ml.MAV_CMD_NAV_WAYPOINT,
                    ml.MAV_CMD_NAV_RETURN_TO_LAUNCH]
    assert [it.seq for it in plan.items] == [1, 2, 3, 4]
    takeoff, wp1, wp2, rtl = plan.items
    assert takeoff.frame == wp1.frame == ml.MAV_FRAME_GLOBAL_RELATIVE_ALT
    assert (takeoff.latitude, takeoff.longitude, takeoff.altitude) == (47.0, 8.0, 60.0)
    assert math.isnan(takeoff.param4) and takeoff.param1 == 0.0  # pitch 0, yaw unchanged
    assert (wp2.latitude, wp2.longitude, wp2.altitude) == (47.002, 8.002, 60.0)
    assert (wp1.param1, wp1.param2, wp1.param3) == (0.0, 0.0, 0.0) and math.isnan(wp1.param4)
    assert rtl.frame == ml.MAV_FRAME_MISSION and rtl.params == (0.0,) * 7
    assert all(it.autocontinue == 1 and it.current == 0 for it in plan.items)


def test_search_mission_refuses_a_non_positive_altitude():
    with pytest.raises(ValueError, match="altitude"):
        search_mission([(47.0, 8.0)], 0.0, GeoPoint(47.0, 8.0))


def test_grid_plan_flies_the_cell_centres_at_the_grid_altitude_from_the_first_cell():
    g = GRIDS["canberra_rotated"]
    path = [(1, 0), (1, 1), (2, 2)]
    plan = grid_search_plan(g, path)
    wps = [it for it in plan.items if it.command == ml.MAV_CMD_NAV_WAYPOINT]
    lat, lon = g.cell_center(*np.array(path).T)
    assert np.allclose([w.latitude for w in wps], lat, atol=1e-12)
    assert np.allclose([w.longitude for w in wps], lon, atol=1e-12)
    assert all(w.altitude == g.altitude for w in wps)
    assert (plan.home.latitude, plan.home.longitude, plan.home.altitude) == (wps[0].latitude, wps[0].longitude,
                                                                             g.alt0)
    assert [p.inclusion for p in plan.polygons] == [True]
    assert plan.polygons[0].vertices == tuple(g.corners())


def test_vehicle_items_put_home_at_zero_for_ardupilot_and_leave_it_out_for_px4():
    plan = PLANS["paper_chebyshev"]
    ardu = plan.vehicle_items()
    assert [it.seq for it in ardu] == list(range(len(plan.items) + 1))
    assert (ardu[0].frame, ardu[0].command) == (ml.MAV_FRAME_GLOBAL, ml.MAV_CMD_NAV_WAYPOINT)
    assert (ardu[0].latitude, ardu[0].longitude, ardu[0].altitude) == (plan.home.latitude, plan.home.longitude,
                                                                       plan.home.altitude)
    px4 = replace(plan, firmware_type=ml.MAV_AUTOPILOT_PX4).vehicle_items()
    assert [it.seq for it in px4] == list(range(len(plan.items)))
    assert all(a.matches(b, ignore_seq=True) for a, b in zip(px4, plan.items))


@pytest.mark.parametrize("firmware, with_home", [(ml.MAV_AUTOPILOT_ARDUPILOTMEGA, True),
                                                  (ml.MAV_AUTOPILOT_PX4, False),
                                                  (ml.MAV_AUTOPILOT_GENERIC, False)])
def test_only_ardupilot_keeps_home_as_item0_and_vehicle_items_number_by_it(firmware, with_home):
    assert keeps_home_as_item0(firmware) is with_home
    plan = replace(PLANS["rich_hand_made"], firmware_type=firmware)
    items = plan.vehicle_items()
    assert len(items) == len(plan.items) + with_home
    assert items[0].matches(plan.home_item(0)) is with_home
    assert [it.seq for it in items] == list(range(len(items)))


@pytest.mark.parametrize("with_home", [True, False])
def test_plan_from_downloaded_items_is_the_plan_uploaded(with_home):
    plan = PLANS["rich_hand_made"]
    plan = replace(plan, polygons=PLANS["paper_chebyshev"].polygons)
    back = Plan.from_vehicle_items(plan.vehicle_items(with_home), with_home=with_home,
                                   home=None if with_home else plan.home, fence=plan.fence_items(),
                                   rally=plan.rally_items())
    assert all(a.matches(b) for a, b in zip(plan.items, back.items)) and len(plan.items) == len(back.items)
    assert back.home == plan.home
    assert back.polygons == plan.polygons and back.circles == plan.circles
    assert back.breach_return == plan.breach_return and back.rally_points == plan.rally_points


def test_fence_items_number_vertices_and_carry_the_polygon_size():
    plan = PLANS["paper_chebyshev"]
    items = plan.fence_items()
    assert [it.seq for it in items] == list(range(16))
    assert all(it.mission_type == ml.MAV_MISSION_TYPE_FENCE and it.param1 == 4.0 for it in items)
    assert [it.command for it in items[:4]] == [ml.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION] * 4
    assert [it.command for it in items[4:]] == [ml.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION] * 12
    with pytest.raises(ValueError, match="incomplete"):
        fence_from_items(items[:6])


def test_x_int_scales_global_positions_and_leaves_mission_frame_params():
    wp = MissionItem(1, ml.MAV_FRAME_GLOBAL_RELATIVE_ALT, ml.MAV_CMD_NAV_WAYPOINT, latitude=47.39774206,
                     longitude=-8.54559449)
    assert (wp.x_int(), wp.y_int()) == (473977421, -85455945)
    other = MissionItem(1, ml.MAV_FRAME_MISSION, ml.MAV_CMD_DO_JUMP, latitude=3.0, longitude=0.0)
    assert other.x_int() == 3
    assert to_int_frame(ml.MAV_FRAME_GLOBAL_RELATIVE_ALT) == ml.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT
    assert from_int_frame(ml.MAV_FRAME_GLOBAL_INT) == ml.MAV_FRAME_GLOBAL
    assert to_int_frame(ml.MAV_FRAME_MISSION) == ml.MAV_FRAME_MISSION


def test_matches_treats_nan_as_equal_and_tells_positions_apart_beyond_tolerance():
    a = MissionItem(1, ml.MAV_FRAME_GLOBAL_RELATIVE_ALT, ml.MAV_CMD_NAV_WAYPOINT, param4=math.nan,
                    latitude=47.0, longitude=8.0, altitude=50.0)
    assert a.matches(replace(a, latitude=47.0 + 5e-8))
    assert not a.matches(replace(a, latitude=47.0 + 2e-7))
    assert not a.matches(replace(a, param4=0.0))
    assert not a.matches(replace(a, frame=ml.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT))


# --- fence polygons from the grid --------------------------------------------------------

def _cells_of(mask_flat, Lx, Ly):
    ys, xs = np.nonzero(mask_flat.reshape(Ly, Lx))
    return set(zip(xs.tolist(), ys.tolist()))


def _inside(ring, px, py) -> bool:
    """Point in polygon (even-odd), for points not on the boundary."""
    inside = False
    for (x1, y1), (x2, y2) in zip(ring, ring[1:] + ring[:1]):
        if (y1 > py) != (y2 > py) and px < x1 + (py - y1) * (x2 - x1) / (y2 - y1):
            inside = not inside
    return inside


def _area(ring) -> float:
    return 0.5 * sum(x1 * y2 - x2 * y1 for (x1, y1), (x2, y2) in zip(ring, ring[1:] + ring[:1]))


@pytest.mark.parametrize("threat, phi, metric", [
    ((5, 5), 2, "chebyshev"), ((0, 0), 2, "chebyshev"), ((19, 7), 3, "chebyshev"), ((4, 4), 0, "chebyshev"),
    ((5, 5), 2, "euclidean"), ((1, 18), 2, "euclidean"), ((10, 10), 3.5, "euclidean"), ((0, 9), 1, "euclidean"),
])
def test_region_outline_encloses_exactly_the_attack_region_cells(threat, phi, metric):
    g = GRIDS["zurich"]
    cells = _cells_of(attack_region(g.Lx, g.Ly, *threat, phi, metric), g.Lx, g.Ly)
    assert set(region_cells(g, threat, phi, metric)) == cells
    ring = region_outline(g, threat, phi, metric)
    assert _area(ring) == len(cells)  # counter-clockwise, and no more and no less than the cells
    for x in range(g.Lx):
        for y in range(g.Ly):
            assert _inside(ring, x + 0.5, y + 0.5) == ((x, y) in cells)
    if metric == "chebyshev":
        assert len(ring) == 4
    assert ring[0] == min(ring, key=lambda v: (v[1], v[0]))  # starts south-west


def test_euclidean_phi2_region_is_the_13_cell_staircase_and_its_hull_is_convex():
    g = GRIDS["zurich"]
    ring = region_outline(g, (5, 5), 2, "euclidean")
    assert _area(ring) == 13 and len(ring) == 20
    hull = region_outline(g, (5, 5), 2, "euclidean", hull=True)
    assert hull == [(5, 3), (6, 3), (8, 5), (8, 6), (6, 8), (5, 8), (3, 6), (3, 5)]
    assert _area(hull) > 13
    assert all(_inside(hull, x + 0.5, y + 0.5) for x, y in region_cells(g, (5, 5), 2, "euclidean"))


def test_outline_refuses_cells_that_do_not_form_one_ring():
    with pytest.raises(ValueError, match="corner"):
        cells_outline([(0, 0), (1, 1)])
    with pytest.raises(ValueError, match="several pieces or have holes"):
        cells_outline([(0, 0), (3, 0)])
    ring = [(x, y) for x in range(3) for y in range(3) if (x, y) != (1, 1)]
    with pytest.raises(ValueError, match="several pieces or have holes"):
        cells_outline(ring)
    assert convex_hull([(0, 0), (2, 0), (1, 1), (2, 2), (0, 2)]) == [(0, 0), (2, 0), (2, 2), (0, 2)]


def test_threat_fences_are_exclusion_polygons_on_the_cell_corners_and_accept_flat_indices():
    g = GRIDS["canberra_rotated"]
    by_xy = threat_fences(g, [(6, 4)], 2)
    by_index = threat_fences(g, [4 * g.Lx + 6], 2)
    assert by_xy == by_index
    (fence,) = by_xy
    assert isinstance(fence, FencePolygon) and not fence.inclusion
    lat, lon = np.array(fence.vertices).T
    gx, gy = g.latlon_to_grid(lat, lon)
    assert np.allclose(np.c_[gx, gy] / g.cell_size, [(4, 2), (9, 2), (9, 7), (4, 7)], atol=1e-6)
    with pytest.raises(ValueError, match="outside"):
        threat_fences(g, [(12, 0)], 2)
