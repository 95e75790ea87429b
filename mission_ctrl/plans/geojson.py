"""GeoJSON (RFC 7946) feature collections of a search: paths, area, threat regions, targets.

Positions are written [longitude, latitude] (RFC 7946 section 3.1.1), polygon rings closed
and exterior rings counter-clockwise (section 3.1.6; a clockwise ring is written reversed),
with no ``crs`` member (WGS84 is implied). In Python, as everywhere else in the plans
package, a position is (latitude, longitude) and a ring does not repeat its first vertex.

Only the geometries the project writes are read back: Point, LineString and a Polygon
without holes. ``properties["kind"]`` tells what a feature is (``search_area``,
``threat_region``, ``confirmed_target``, ``vehicle_path``, ...), for a GIS user to style on;
``stroke``/``fill`` follow the simplestyle convention that geojson.io and GitHub render.
"""

from __future__ import annotations

import json
import math
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterable, Sequence

from .files import PlanFormatError, loads_json, read_text, write_text_atomic
from .items import LatLon, position_problem

GEOMETRIES = ("Point", "LineString", "Polygon")


@dataclass
class Feature:
    """One GeoJSON feature: geometry type, (lat, lon) positions and properties.

    Point: one position; LineString: at least two; Polygon: its exterior ring, open
    (the first vertex is not repeated), at least three vertices.
    """

    geometry: str
    coords: tuple[LatLon, ...]
    properties: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.coords = tuple((float(a), float(b)) for a, b in self.coords)

    @property
    def kind(self) -> str | None:
        return self.properties.get("kind")

    def problem(self) -> str | None:
        if self.geometry not in GEOMETRIES:
            return f"geometry type {self.geometry!r} is not one of {', '.join(GEOMETRIES)}"
        need = {"Point": 1, "LineString": 2, "Polygon": 3}[self.geometry]
        if len(self.coords) < need or (self.geometry == "Point" and len(self.coords) != 1):
            return f"{self.geometry} with {len(self.coords)} positions"
        for lat, lon in self.coords:
            p = position_problem(lat, lon)
            if p:
                return p
        return None


def signed_area(ring: Sequence[LatLon]) -> float:
    """Twice the signed area of an open ring in the (lon, lat) plane: > 0 when counter-clockwise."""
    s = 0.0
    n = len(ring)
    for i in range(n):
        (la1, lo1), (la2, lo2) = ring[i], ring[(i + 1) % n]
        s += lo1 * la2 - lo2 * la1
    return s


def _geometry(f: Feature) -> dict[str, Any]:
    pos = [[lon, lat] for lat, lon in f.coords]
    if f.geometry == "Point":
        return {"type": "Point", "coordinates": pos[0]}
    if f.geometry == "LineString":
        return {"type": "LineString", "coordinates": pos}
    if signed_area(f.coords) < 0:
        pos.reverse()
    return {"type": "Polygon", "coordinates": [pos + [pos[0]]]}


def feature_collection(features: Iterable[Feature]) -> dict[str, Any]:
    """The GeoJSON FeatureCollection object of features (ValueError on an invalid feature)."""
    out = []
    for i, f in enumerate(features):
        p = f.problem()
        if p:
            raise ValueError(f"feature {i}: {p}")
        out.append({"type": "Feature", "geometry": _geometry(f), "properties": dict(f.properties)})
    return {"type": "FeatureCollection", "features": out}


def dumps_geojson(features: Iterable[Feature]) -> str:
    return json.dumps(feature_collection(features), indent=2, allow_nan=False) + "\n"


def write_geojson(features: Iterable[Feature], path: str | os.PathLike) -> Path:
    """Write features as a GeoJSON FeatureCollection file."""
    return write_text_atomic(path, dumps_geojson(features))


def _positions(v: Any, fail, where: str) -> list[LatLon]:
    if not isinstance(v, list):
        raise fail(where, "coordinates must be an array of positions")
    out = []
    for j, p in enumerate(v):
        if (not isinstance(p, list) or len(p) not in (2, 3)
                or not all(isinstance(c, (int, float)) and not isinstance(c, bool) for c in p)):
            raise fail(where, f"position {j} must be [lon, lat] numbers, got {json.dumps(p)}")
        lon, lat = float(p[0]), float(p[1])
        problem = position_problem(lat, lon)
        if problem:
            raise fail(where, f"position {j}: {problem}")
        out.append((lat, lon))
    return out


def features_from_json(obj: Any, source: str = "<geojson>") -> list[Feature]:
    """Features of a parsed FeatureCollection; raises PlanFormatError naming ``source``."""
    def fail(where: str, problem: str) -> PlanFormatError:
        return PlanFormatError(source, where, problem)

    if not isinstance(obj, dict) or obj.get("type") != "FeatureCollection":
        raise fail("", "not a GeoJSON FeatureCollection")
    feats = obj.get("features")
    if not isinstance(feats, list):
        raise fail("", "missing field 'features'")
    out = []
    for i, f in enumerate(feats):
        where = f"features[{i}]"
        if not isinstance(f, dict) or f.get("type") != "Feature":
            raise fail(where, "not a GeoJSON Feature")
        props = f.get("properties")
        if props is None:
            props = {}
        if not isinstance(props, dict):
            raise fail(where, "properties must be an object or null")
        g = f.get("geometry")
        if not isinstance(g, dict):
            raise fail(where, "missing geometry")
        kind = g.get("type")
        if kind not in GEOMETRIES:
            raise fail(where, f"geometry type {kind!r} is not supported ({', '.join(GEOMETRIES)})")
        c = g.get("coordinates")
        if kind == "Point":
            coords = _positions([c], fail, where)
        elif kind == "LineString":
            coords = _positions(c, fail, where)
            if len(coords) < 2:
                raise fail(where, f"a LineString needs at least 2 positions, got {len(coords)}")
        else:
            if not isinstance(c, list) or len(c) != 1:
                raise fail(where, "a Polygon must have exactly one ring (holes are not supported)")
            ring = _positions(c[0], fail, where)
            if len(ring) < 4:
                raise fail(where, f"a Polygon ring needs at least 4 positions, got {len(ring)}")
            if ring[0] != ring[-1]:
                raise fail(where, "the Polygon ring is not closed (last position must repeat the first)")
            coords = ring[:-1]
        out.append(Feature(kind, tuple(coords), props))
    return out


def loads_geojson(text: str, source: str = "<geojson>") -> list[Feature]:
    return features_from_json(loads_json(text, source), source)


def read_geojson(path: str | os.PathLike) -> list[Feature]:
    """Read a GeoJSON FeatureCollection file; raises PlanFormatError naming the file and feature."""
    return loads_geojson(read_text(path), str(path))


def same_features(a: Sequence[Feature], b: Sequence[Feature], deg_tol: float = 1e-7) -> bool:
    """Same geometries (positions within ``deg_tol`` degrees) and equal properties, in order."""
    if len(a) != len(b):
        return False
    for fa, fb in zip(a, b):
        if fa.geometry != fb.geometry or fa.properties != fb.properties or len(fa.coords) != len(fb.coords):
            return False
        if any(not (math.isclose(p[0], q[0], abs_tol=deg_tol) and math.isclose(p[1], q[1], abs_tol=deg_tol))
               for p, q in zip(fa.coords, fb.coords)):
            return False
    return True
