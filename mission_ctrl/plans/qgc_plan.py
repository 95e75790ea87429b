"""QGroundControl ``.plan`` files (JSON), written and read as QGroundControl does.

Layout (QGroundControl's PlanMasterController, MissionController, GeoFenceController and
RallyPointController): ``fileType`` "Plan", ``version`` 1, ``groundStation``; ``mission``
version 2 with ``firmwareType``, ``vehicleType``, ``cruiseSpeed``, ``hoverSpeed``,
``globalPlanAltitudeMode``, ``plannedHomePosition`` [lat, lon, alt AMSL] and ``items``;
``geoFence`` version 2 with ``polygons`` ({inclusion, polygon [[lat, lon]...], version 1}),
``circles`` ({circle {center, radius}, inclusion, version 1}) and an optional
``breachReturn``; ``rallyPoints`` version 2 with ``points`` [[lat, lon, alt]...].

Every item is a ``SimpleItem``: ``command``, ``frame``, 7 ``params`` (NaN as ``null``),
``autoContinue``, ``doJumpId`` (its sequence number, home being 0) and, for items with a
global position, ``Altitude``, ``AltitudeMode`` and ``AMSLAltAboveTerrain``. Keys are written
sorted with 4-space indentation, as QGroundControl saves them. The ``current`` flag is not
part of the format: items read back have ``current = 0``.

MAVSDK's importer needs ``geoFence`` and ``rallyPoints`` to be present (it fails without
them), so they are always written, empty if need be.
"""

from __future__ import annotations

import json
import math
import os
from pathlib import Path
from typing import Any

from pymavlink import mavutil

from .files import PlanFormatError, loads_json, read_text, write_text_atomic
from .items import GLOBAL_FRAMES, MissionItem, position_problem
from .model import FenceCircle, FencePolygon, GeoPoint, Plan

mavlink = mavutil.mavlink

PLAN_FILE_VERSION = 1
MISSION_VERSION = 2
GEOFENCE_VERSION = 2
RALLY_VERSION = 2
FENCE_SHAPE_VERSION = 1

# QGroundControl's AltitudeMode (QGroundControlQmlGlobal::AltMode) and the frames each allows.
ALT_MODE_RELATIVE = 1
ALT_MODE_ABSOLUTE = 2
ALT_MODE_CALC_ABOVE_TERRAIN = 3
ALT_MODE_TERRAIN_FRAME = 4
_MODE_FRAMES = {
    ALT_MODE_RELATIVE: {mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT, mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT},
    ALT_MODE_ABSOLUTE: {mavlink.MAV_FRAME_GLOBAL, mavlink.MAV_FRAME_GLOBAL_INT},
    ALT_MODE_CALC_ABOVE_TERRAIN: {mavlink.MAV_FRAME_GLOBAL, mavlink.MAV_FRAME_GLOBAL_INT},
    ALT_MODE_TERRAIN_FRAME: {mavlink.MAV_FRAME_GLOBAL_TERRAIN_ALT, mavlink.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT},
}


def _alt_mode(frame: int) -> int:
    for mode in (ALT_MODE_RELATIVE, ALT_MODE_ABSOLUTE, ALT_MODE_TERRAIN_FRAME):
        if frame in _MODE_FRAMES[mode]:
            return mode
    raise ValueError(f"frame {frame} has no altitude mode")


def _num(v: float) -> float | int | None:
    """A param as QGroundControl writes it: NaN as null, whole numbers as integers."""
    v = float(v)
    if math.isnan(v):
        return None
    if not math.isfinite(v):
        raise ValueError(f"{v!r} cannot be written to a plan file")
    return int(v) if v.is_integer() and abs(v) < 2**53 else v


def _global_plan_alt_mode(items: list[MissionItem]) -> int:
    modes = {_alt_mode(it.frame) for it in items if it.frame in GLOBAL_FRAMES}
    return modes.pop() if len(modes) == 1 else 0  # 0: QGroundControl's "mixed"


def plan_to_json(plan: Plan) -> dict[str, Any]:
    """The ``.plan`` JSON object of a plan (raises ValueError if the plan is not valid)."""
    plan.check()
    items = []
    for it in plan.items:
        obj: dict[str, Any] = {
            "type": "SimpleItem",
            "command": it.command,
            "frame": it.frame,
            "params": [_num(v) for v in it.params],
            "autoContinue": bool(it.autocontinue),
            "doJumpId": it.seq,
        }
        if it.frame in GLOBAL_FRAMES:
            obj["AltitudeMode"] = _alt_mode(it.frame)
            obj["Altitude"] = _num(it.altitude)
            obj["AMSLAltAboveTerrain"] = None
        items.append(obj)
    h = plan.home
    geofence: dict[str, Any] = {
        "version": GEOFENCE_VERSION,
        "polygons": [{"inclusion": p.inclusion, "polygon": [[lat, lon] for lat, lon in p.vertices],
                      "version": FENCE_SHAPE_VERSION} for p in plan.polygons],
        "circles": [{"circle": {"center": [c.center[0], c.center[1]], "radius": _num(c.radius)},
                     "inclusion": c.inclusion, "version": FENCE_SHAPE_VERSION} for c in plan.circles],
    }
    if plan.breach_return is not None:
        b = plan.breach_return
        geofence["breachReturn"] = [b.latitude, b.longitude, _num(b.altitude)]
    return {
        "fileType": "Plan",
        "version": PLAN_FILE_VERSION,
        "groundStation": "QGroundControl",
        "mission": {
            "version": MISSION_VERSION,
            "firmwareType": plan.firmware_type,
            "vehicleType": plan.vehicle_type,
            "cruiseSpeed": _num(plan.cruise_speed),
            "hoverSpeed": _num(plan.hover_speed),
            "globalPlanAltitudeMode": _global_plan_alt_mode(plan.items),
            "plannedHomePosition": [h.latitude, h.longitude, _num(h.altitude)],
            "items": items,
        },
        "geoFence": geofence,
        "rallyPoints": {
            "version": RALLY_VERSION,
            "points": [[r.latitude, r.longitude, _num(r.altitude)] for r in plan.rally_points],
        },
    }


def dumps_plan(plan: Plan) -> str:
    """The text of a ``.plan`` file."""
    return json.dumps(plan_to_json(plan), indent=4, sort_keys=True, allow_nan=False) + "\n"


def write_plan(plan: Plan, path: str | os.PathLike) -> Path:
    """Write ``plan`` as a QGroundControl ``.plan`` file."""
    return write_text_atomic(path, dumps_plan(plan))


# --- reading ---------------------------------------------------------------------------

class _Reader:
    """Field access that turns every problem into a PlanFormatError naming the place."""

    def __init__(self, source: str) -> None:
        self.source = source

    def fail(self, where: str, problem: str) -> PlanFormatError:
        return PlanFormatError(self.source, where, problem)

    def get(self, obj: dict, key: str, where: str, kind: type | tuple, *, required: bool = True,
            default: Any = None) -> Any:
        if key not in obj:
            if required:
                raise self.fail(where, f"missing field {key!r}")
            return default
        v = obj[key]
        if kind is float:
            ok = isinstance(v, (int, float)) and not isinstance(v, bool)
        elif kind is int:
            ok = (isinstance(v, int) and not isinstance(v, bool)) or (isinstance(v, float) and v.is_integer())
        else:
            ok = isinstance(v, kind) and not (kind is not bool and isinstance(v, bool))
        if not ok:
            expected = {float: "a number", int: "an integer", bool: "true or false", str: "a string",
                        list: "an array", dict: "an object"}.get(kind, str(kind))
            raise self.fail(where, f"{key!r} must be {expected}, got {json.dumps(v)}")
        return int(v) if kind is int else v

    def version(self, obj: dict, where: str, expected: int) -> None:
        v = self.get(obj, "version", where, int)
        if v != expected:
            raise self.fail(where, f"version {v} is not supported (expected {expected})")

    def point(self, v: Any, where: str, *, altitude: bool) -> tuple[float, ...]:
        n = 3 if altitude else 2
        if (not isinstance(v, list) or len(v) not in ((3,) if altitude else (2, 3))
                or not all(isinstance(c, (int, float)) and not isinstance(c, bool) for c in v)):
            raise self.fail(where, f"expected [lat, lon{', alt' if altitude else ''}], got {json.dumps(v)}")
        p = position_problem(*v[:n])
        if p:
            raise self.fail(where, p)
        return tuple(float(c) for c in v[:n])


def _param(v: Any) -> float:
    return math.nan if v is None else float(v)


def plan_from_json(obj: Any, source: str = "<plan>") -> Plan:
    """A Plan from a parsed ``.plan`` object; raises PlanFormatError naming ``source``."""
    r = _Reader(source)
    if not isinstance(obj, dict):
        raise r.fail("", "the file is not a JSON object")
    top = "top level"
    file_type = r.get(obj, "fileType", top, str)
    if file_type != "Plan":
        raise r.fail(top, f"fileType {file_type!r} is not 'Plan'")
    r.get(obj, "groundStation", top, str)
    r.version(obj, top, PLAN_FILE_VERSION)
    mission = r.get(obj, "mission", top, dict)
    r.version(mission, "mission", MISSION_VERSION)
    firmware = r.get(mission, "firmwareType", "mission", int)
    if mavutil.mavlink.enums["MAV_AUTOPILOT"].get(firmware) is None:
        raise r.fail("mission", f"unknown firmwareType {firmware}")
    vehicle = r.get(mission, "vehicleType", "mission", int, required=False, default=mavlink.MAV_TYPE_QUADROTOR)
    if mavutil.mavlink.enums["MAV_TYPE"].get(vehicle) is None:
        raise r.fail("mission", f"unknown vehicleType {vehicle}")
    cruise = float(r.get(mission, "cruiseSpeed", "mission", float, required=False, default=15.0))
    hover = float(r.get(mission, "hoverSpeed", "mission", float, required=False, default=5.0))
    r.get(mission, "globalPlanAltitudeMode", "mission", int, required=False)
    home = GeoPoint(*r.point(r.get(mission, "plannedHomePosition", "mission", list),
                             "mission.plannedHomePosition", altitude=True))
    items = [_read_item(r, v, i) for i, v in enumerate(r.get(mission, "items", "mission", list))]

    polygons, circles, breach = _read_geofence(r, r.get(obj, "geoFence", top, dict, required=False))
    rally: list[GeoPoint] = []
    rp = r.get(obj, "rallyPoints", top, dict, required=False)
    if rp is not None:
        r.version(rp, "rallyPoints", RALLY_VERSION)
        rally = [GeoPoint(*r.point(v, f"rallyPoints.points[{i}]", altitude=True))
                 for i, v in enumerate(r.get(rp, "points", "rallyPoints", list))]

    return Plan(items, home, vehicle_type=vehicle, firmware_type=firmware, cruise_speed=cruise,
                hover_speed=hover, polygons=polygons, circles=circles, rally_points=rally,
                breach_return=breach)


def _read_geofence(r: _Reader, fence: dict | None
                   ) -> tuple[list[FencePolygon], list[FenceCircle], GeoPoint | None]:
    """Polygons, circles and breach return of a ``geoFence`` object (none if it is absent)."""
    polygons: list[FencePolygon] = []
    circles: list[FenceCircle] = []
    breach = None
    if fence is None:
        return polygons, circles, breach
    r.version(fence, "geoFence", GEOFENCE_VERSION)
    for i, p in enumerate(r.get(fence, "polygons", "geoFence", list)):
        where = f"geoFence.polygons[{i}]"
        if not isinstance(p, dict):
            raise r.fail(where, "a polygon must be an object")
        r.version(p, where, FENCE_SHAPE_VERSION)
        inclusion = r.get(p, "inclusion", where, bool)
        verts = r.get(p, "polygon", where, list)
        if len(verts) < 3:
            raise r.fail(where, f"{len(verts)} vertices, a polygon needs at least 3")
        polygons.append(FencePolygon(tuple(r.point(v, f"{where}.polygon[{j}]", altitude=False)
                                           for j, v in enumerate(verts)), inclusion))
    for i, c in enumerate(r.get(fence, "circles", "geoFence", list)):
        where = f"geoFence.circles[{i}]"
        if not isinstance(c, dict):
            raise r.fail(where, "a circle must be an object")
        inclusion = r.get(c, "inclusion", where, bool)
        circle = r.get(c, "circle", where, dict)
        center = r.point(r.get(circle, "center", where + ".circle", list), where + ".circle.center",
                         altitude=False)
        radius = float(r.get(circle, "radius", where + ".circle", float))
        if not radius > 0:
            raise r.fail(where, f"radius {radius} must be > 0 metres")
        circles.append(FenceCircle(center, radius, inclusion))
    if "breachReturn" in fence:
        breach = GeoPoint(*r.point(fence["breachReturn"], "geoFence.breachReturn", altitude=True))
    return polygons, circles, breach


def _read_item(r: _Reader, v: Any, i: int) -> MissionItem:
    where = f"mission.items[{i}]"
    if not isinstance(v, dict):
        raise r.fail(where, "a mission item must be an object")
    kind = r.get(v, "type", where, str)
    if kind != "SimpleItem":
        raise r.fail(where, f"item type {kind!r} is not supported (only 'SimpleItem')")
    command = r.get(v, "command", where, int)
    frame = r.get(v, "frame", where, int)
    auto = r.get(v, "autoContinue", where, bool)
    r.get(v, "doJumpId", where, int, required=False)
    params = r.get(v, "params", where, list)
    if len(params) != 7:
        raise r.fail(where, f"'params' must hold 7 values, got {len(params)}")
    for j, p in enumerate(params):
        if p is not None and (isinstance(p, bool) or not isinstance(p, (int, float))):
            raise r.fail(where, f"params[{j}] must be a number or null, got {json.dumps(p)}")
    if frame in GLOBAL_FRAMES and (params[4] is None or params[5] is None):
        raise r.fail(where, f"frame {frame} needs a latitude and longitude in params[4] and params[5]")
    item = MissionItem.from_params(i + 1, frame, command, [_param(p) for p in params],
                                   autocontinue=int(auto))
    problem = item.problem()
    if problem:
        raise r.fail(where, problem)
    if "AltitudeMode" in v:
        mode = r.get(v, "AltitudeMode", where, int)
        if mode not in _MODE_FRAMES:
            raise r.fail(where, f"unknown AltitudeMode {mode}")
        if frame not in _MODE_FRAMES[mode]:
            raise r.fail(where, f"AltitudeMode {mode} does not agree with frame {frame}")
        alt = r.get(v, "Altitude", where, float, required=False)
        if (alt is not None and mode != ALT_MODE_CALC_ABOVE_TERRAIN and params[6] is not None
                and abs(alt - params[6]) > 1e-6):
            raise r.fail(where, f"Altitude {alt} does not agree with params[6] = {params[6]}")
    return item


def loads_plan(text: str, source: str = "<plan>") -> Plan:
    """A Plan from the text of a ``.plan`` file; raises PlanFormatError naming ``source``."""
    return plan_from_json(loads_json(text, source), source)


def read_plan(path: str | os.PathLike) -> Plan:
    """Read a QGroundControl ``.plan`` file; raises PlanFormatError naming the file."""
    return loads_plan(read_text(path), str(path))
