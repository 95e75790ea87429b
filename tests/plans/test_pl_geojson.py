"""GeoJSON of a search: round trips, RFC 7946 rules, what the layers hold, malformed input."""

from __future__ import annotations

import json

import numpy as np
import pytest
from pl_samples import GRIDS, PATHS, feature_sets, rfc7946_problems

from mission_ctrl.plans import (Feature, PlanFormatError, dumps_geojson, plan_features, read_geojson,
                                same_features, search_features, write_geojson)

SETS = feature_sets()


@pytest.mark.parametrize("name", sorted(SETS))
def test_geojson_round_trip_keeps_geometry_and_properties(name, tmp_path):
    feats = SETS[name]
    back = read_geojson(write_geojson(feats, tmp_path / f"{name}.geojson"))
    assert same_features(feats, back, deg_tol=1e-7)


@pytest.mark.parametrize("name", sorted(SETS))
def test_geojson_written_obeys_rfc7946(name):
    obj = json.loads(dumps_geojson(SETS[name]))
    assert rfc7946_problems(obj) == []


def test_rfc7946_checks_catch_clockwise_open_and_swapped_rings():
    good = json.loads(dumps_geojson(SETS["paper"]))
    ring = good["features"][0]["geometry"]["coordinates"][0]
    cases = [
        ("winds the wrong way", ring[::-1]),
        ("not closed", ring[:-1]),
        ("winds the wrong way", [[lat, lon] for lon, lat in ring]),  # [lat, lon] mirrors the ring
        ("latitude 95.0 out of", [[lon, 95.0 if i == 2 else lat] for i, (lon, lat) in enumerate(ring)]),
    ]
    for problem, bad_ring in cases:
        obj = json.loads(json.dumps(good))
        obj["features"][0]["geometry"]["coordinates"][0] = bad_ring
        assert any(problem in p for p in rfc7946_problems(obj)), problem


def test_positions_are_longitude_then_latitude():
    g = GRIDS["zurich"]
    obj = json.loads(dumps_geojson(SETS["paper"]))
    area = obj["features"][0]
    assert area["properties"]["kind"] == "search_area"
    lon, lat = area["geometry"]["coordinates"][0][0]
    assert (lat, lon) == pytest.approx(g.corners()[0], abs=1e-12)
    path = next(f for f in obj["features"] if f["properties"]["kind"] == "vehicle_path")
    clat, clon = g.cell_center(*PATHS[0][0])
    assert path["geometry"]["coordinates"][0] == pytest.approx([float(clon), float(clat)], abs=1e-12)


def test_layers_hold_area_threats_targets_and_paths_with_styleable_properties():
    feats = SETS["paper"]
    kinds = [f.kind for f in feats]
    assert kinds == ["search_area"] + ["threat_region"] * 3 + ["confirmed_target"] * 2 + ["vehicle_path"] * 2
    threats = [f for f in feats if f.kind == "threat_region"]
    assert [f.properties["threat"] for f in threats] == [0, 1, 2]
    assert [(f.properties["cell_x"], f.properties["cell_y"]) for f in threats] == [(5, 5), (0, 0), (19, 12)]
    assert all(f.properties["pkill"] == 0.2 and f.properties["metric"] == "chebyshev" for f in threats)
    # 5x5 region, the corner one clipped to 3x3, the edge one to 3x5
    assert [f.properties["cells"] for f in threats] == [25, 9, 15]
    assert all(len(f.coords) == 4 for f in threats)  # a Chebyshev region is a square (or clipped rectangle)
    paths = [f for f in feats if f.kind == "vehicle_path"]
    assert [f.properties["vehicle"] for f in paths] == [0, 1]
    assert [len(f.coords) for f in paths] == [len(p) for p in PATHS]
    assert paths[0].properties["stroke"] != paths[1].properties["stroke"]
    targets = [f for f in feats if f.kind == "confirmed_target"]
    assert [(f.properties["cell_x"], f.properties["cell_y"]) for f in targets] == [(4, 4), (10, 3)]
    assert all(f.geometry == "Polygon" and len(f.coords) == 4 for f in targets)


def test_target_points_one_cell_paths_and_empty_paths():
    feats = SETS["euclidean_points"]
    targets = [f for f in feats if f.kind == "confirmed_target"]
    assert [f.geometry for f in targets] == ["Point"]
    g = GRIDS["canberra_rotated"]
    assert targets[0].coords[0] == pytest.approx(tuple(float(v) for v in g.cell_center(2, 2)), abs=1e-12)
    paths = {f.properties["vehicle"]: f for f in feats if f.kind == "vehicle_path"}
    assert paths[7].geometry == "LineString" and paths[9].geometry == "Point"
    hull_paths = [f for f in SETS["hull_no_targets"] if f.kind == "vehicle_path"]
    assert [f.properties["vehicle"] for f in hull_paths] == [0]  # the empty path is left out


def test_threat_polygon_of_a_rotated_grid_lies_on_the_cell_corners():
    g = GRIDS["canberra_rotated"]
    feats = search_features(g, [], threats=[(6, 4)], phi=1)
    region = next(f for f in feats if f.kind == "threat_region")
    lat, lon = np.array(region.coords).T
    gx, gy = g.latlon_to_grid(lat, lon)
    corners = sorted(zip(np.round(gx / g.cell_size, 6), np.round(gy / g.cell_size, 6)))
    assert corners == [(5.0, 3.0), (5.0, 6.0), (8.0, 3.0), (8.0, 6.0)]


def test_plan_features_show_fences_home_and_mission_path():
    from pl_samples import PLANS
    plan = PLANS["paper_chebyshev"]
    feats = plan_features(plan, vehicle=3)
    kinds = [f.kind for f in feats]
    assert kinds == ["fence_inclusion"] + ["fence_exclusion"] * 3 + ["home", "mission_path"]
    path = feats[-1]
    assert len(path.coords) == len(plan.items) - 1  # RTL has no position
    assert all(f.properties["vehicle"] == 3 for f in feats)
    assert rfc7946_problems(json.loads(dumps_geojson(feats))) == []


def _doc(geometry) -> str:
    return json.dumps({"type": "FeatureCollection", "features": [
        {"type": "Feature", "properties": {"kind": "x"}, "geometry": {"type": "Point", "coordinates": [8.5, 47.3]}},
        {"type": "Feature", "properties": None, "geometry": geometry}]})


MALFORMED = {
    "bad_json": ('{"type": "FeatureCollection", "features": [}', "line 1", "invalid JSON"),
    "not_a_collection": ('{"type": "Feature"}', "", "not a GeoJSON FeatureCollection"),
    "latitude_out_of_range": (_doc({"type": "LineString", "coordinates": [[8.5, 47.3], [8.6, 97.3]]}),
                              "features[1]", "position 1: latitude 97.3 out of range"),
    "lat_lon_swapped_out_of_range": (_doc({"type": "Point", "coordinates": [47.3, 181.0]}),
                                     "features[1]", "latitude 181.0"),
    "open_ring": (_doc({"type": "Polygon", "coordinates": [[[8.5, 47.3], [8.6, 47.3], [8.6, 47.4], [8.5, 47.4]]]}),
                  "features[1]", "not closed"),
    "polygon_with_hole": (_doc({"type": "Polygon", "coordinates": [[[0, 0], [1, 0], [1, 1], [0, 0]]] * 2}),
                          "features[1]", "holes are not supported"),
    "one_point_line": (_doc({"type": "LineString", "coordinates": [[8.5, 47.3]]}), "features[1]",
                       "at least 2 positions"),
    "multipolygon": (_doc({"type": "MultiPolygon", "coordinates": []}), "features[1]",
                     "'MultiPolygon' is not supported"),
    "string_position": (_doc({"type": "Point", "coordinates": ["8.5", "47.3"]}), "features[1]",
                        "must be [lon, lat] numbers"),
}


@pytest.mark.parametrize("case", sorted(MALFORMED))
def test_malformed_geojson_raises_one_error_naming_file_feature_and_problem(case, tmp_path):
    text, where, problem = MALFORMED[case]
    path = tmp_path / f"{case}.geojson"
    path.write_text(text)
    with pytest.raises(PlanFormatError) as err:
        read_geojson(path)
    msg = str(err.value)
    assert "\n" not in msg and msg.startswith(f"{path}: {where}"), msg
    assert problem in msg, msg


def test_writing_an_invalid_feature_is_refused():
    with pytest.raises(ValueError, match="feature 0: LineString with 1 positions"):
        dumps_geojson([Feature("LineString", ((47.0, 8.0),))])
    with pytest.raises(ValueError, match="latitude 100.0"):
        dumps_geojson([Feature("Point", ((100.0, 8.0),))])
