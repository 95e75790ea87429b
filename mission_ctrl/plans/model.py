"""The mission-plan data model: the plan that holds a vehicle's mission, fences and rally points.

A :class:`Plan` is what a QGroundControl ``.plan`` file holds: the mission items of one
vehicle (:class:`MissionItem`, in :mod:`.items`), its planned home position, vehicle and
firmware type, default speeds, the geofence and the rally points.

Numbering follows QGroundControl and ArduPilot: sequence number 0 is the planned home
position (kept in :attr:`Plan.home`), so the mission items of a plan are numbered 1..N.
:meth:`Plan.vehicle_items` renumbers them for a vehicle: with home at 0 when the firmware
keeps it there (:func:`keeps_home_as_item0`: ArduPilot), from 0 without home otherwise
(PX4, as QGroundControl and MAVSDK send them).

The names of :mod:`.items` and :class:`PlanFormatError` are importable from here too.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Iterable, Sequence

from pymavlink import mavutil

from ..link.flavours import item0_is_home
from .files import PlanFormatError
from .items import (GLOBAL_FRAMES, POSITION_COMMANDS, LatLon, MissionItem, command_name, frame_name,
                    from_int_frame, position_problem, rtl_item, takeoff_item, to_int_frame,
                    waypoint_item)

mavlink = mavutil.mavlink


def keeps_home_as_item0(firmware_type: int) -> bool:
    """Whether a firmware (a MAV_AUTOPILOT) keeps its home position as mission item 0.

    ArduPilot does (its missions are numbered from home at 0); PX4 and the others do not.
    The one place in the plans package that asks; the autopilot flavour registry answers.
    """
    return item0_is_home(firmware_type)

@dataclass(frozen=True)
class GeoPoint:
    """A position: degrees, and metres (AMSL for a home position, above home for a rally point)."""

    latitude: float
    longitude: float
    altitude: float = 0.0


@dataclass(frozen=True)
class FencePolygon:
    """A geofence polygon: vertices (lat, lon) in order, not repeating the first (QGroundControl's way)."""

    vertices: tuple[LatLon, ...]
    inclusion: bool

    def __post_init__(self) -> None:
        object.__setattr__(self, "vertices", tuple((float(a), float(b)) for a, b in self.vertices))


@dataclass(frozen=True)
class FenceCircle:
    """A geofence circle: centre (lat, lon) and radius in metres."""

    center: LatLon
    radius: float
    inclusion: bool

    def __post_init__(self) -> None:
        object.__setattr__(self, "center", (float(self.center[0]), float(self.center[1])))


@dataclass
class Plan:
    """One vehicle's mission with its context, as a QGroundControl ``.plan`` file holds it.

    ``items`` are numbered 1..N (0 is the planned ``home``). ``vehicle_type`` is a MAV_TYPE,
    ``firmware_type`` a MAV_AUTOPILOT; speeds are m/s. ``rally_points`` altitudes are above home.
    """

    items: list[MissionItem]
    home: GeoPoint
    vehicle_type: int = mavlink.MAV_TYPE_QUADROTOR
    firmware_type: int = mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA
    cruise_speed: float = 15.0
    hover_speed: float = 5.0
    polygons: list[FencePolygon] = field(default_factory=list)
    circles: list[FenceCircle] = field(default_factory=list)
    rally_points: list[GeoPoint] = field(default_factory=list)
    breach_return: GeoPoint | None = None

    def problem(self) -> tuple[str, str] | None:
        """(where, what) of the first thing that keeps this plan from being a valid file, or None."""
        p = position_problem(self.home.latitude, self.home.longitude, self.home.altitude)
        if p:
            return "home", p
        if mavutil.mavlink.enums["MAV_TYPE"].get(self.vehicle_type) is None:
            return "vehicle_type", f"unknown MAV_TYPE {self.vehicle_type}"
        if mavutil.mavlink.enums["MAV_AUTOPILOT"].get(self.firmware_type) is None:
            return "firmware_type", f"unknown MAV_AUTOPILOT {self.firmware_type}"
        for i, it in enumerate(self.items):
            if it.seq != i + 1:
                return f"item {i}", f"seq {it.seq}, expected {i + 1} (home is 0)"
            if it.mission_type != mavlink.MAV_MISSION_TYPE_MISSION:
                return f"item {it.seq}", f"mission_type {it.mission_type} is not a mission item"
            p = it.problem()
            if p:
                return f"item {it.seq}", p
        for name, v in (("cruise_speed", self.cruise_speed), ("hover_speed", self.hover_speed)):
            if not math.isfinite(v) or v <= 0:
                return name, f"{v!r} must be a positive number of m/s"
        for i, poly in enumerate(self.polygons):
            if len(poly.vertices) < 3:
                return f"polygon {i}", f"{len(poly.vertices)} vertices, a polygon needs at least 3"
            for lat, lon in poly.vertices:
                p = position_problem(lat, lon)
                if p:
                    return f"polygon {i}", p
        for i, c in enumerate(self.circles):
            p = position_problem(*c.center)
            if p:
                return f"circle {i}", p
            if not math.isfinite(c.radius) or c.radius <= 0:
                return f"circle {i}", f"radius {c.radius!r} must be > 0 metres"
        for i, r in enumerate(self.rally_points):
            p = position_problem(r.latitude, r.longitude, r.altitude)
            if p:
                return f"rally point {i}", p
        if self.breach_return is not None:
            b = self.breach_return
            p = position_problem(b.latitude, b.longitude, b.altitude)
            if p:
                return "breach return", p
        return None

    def check(self) -> None:
        """Raise ValueError if this plan cannot be written as a valid file."""
        bad = self.problem()
        if bad:
            raise ValueError(f"plan {bad[0]}: {bad[1]}")

    def home_item(self, seq: int = 0) -> MissionItem:
        """The planned home as a mission item (ArduPilot's item 0: absolute altitude)."""
        h = self.home
        return MissionItem(seq, mavlink.MAV_FRAME_GLOBAL, mavlink.MAV_CMD_NAV_WAYPOINT,
                           latitude=h.latitude, longitude=h.longitude, altitude=h.altitude)

    def vehicle_items(self, with_home: bool | None = None) -> list[MissionItem]:
        """The mission as a vehicle numbers it.

        With home (ArduPilot's convention, the default when ``firmware_type`` keeps home
        as item 0, see :func:`keeps_home_as_item0`): home at 0, items 1..N. Without (PX4):
        items 0..N-1.
        """
        if with_home is None:
            with_home = keeps_home_as_item0(self.firmware_type)
        first = 1 if with_home else 0
        items = [replace(it, seq=first + i) for i, it in enumerate(self.items)]
        return [self.home_item(0), *items] if with_home else items

    def fence_items(self) -> list[MissionItem]:
        """The geofence as MAV_MISSION_TYPE_FENCE items: polygons, circles, then the return point.

        The same items MAVSDK's importer makes of the file: vertices in MAV_FRAME_GLOBAL with the
        vertex count in param1, circles with the radius in param1, autocontinue 0.
        """
        out: list[MissionItem] = []
        fence = mavlink.MAV_MISSION_TYPE_FENCE
        for poly in self.polygons:
            cmd = (mavlink.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION if poly.inclusion
                   else mavlink.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION)
            for lat, lon in poly.vertices:
                out.append(MissionItem(len(out), mavlink.MAV_FRAME_GLOBAL, cmd, autocontinue=0,
                                       param1=float(len(poly.vertices)), latitude=lat, longitude=lon,
                                       mission_type=fence))
        for c in self.circles:
            cmd = (mavlink.MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION if c.inclusion
                   else mavlink.MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION)
            out.append(MissionItem(len(out), mavlink.MAV_FRAME_GLOBAL, cmd, autocontinue=0, param1=c.radius,
                                   latitude=c.center[0], longitude=c.center[1], mission_type=fence))
        if self.breach_return is not None:
            b = self.breach_return
            out.append(MissionItem(len(out), mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT,
                                   mavlink.MAV_CMD_NAV_FENCE_RETURN_POINT, autocontinue=0, latitude=b.latitude,
                                   longitude=b.longitude, altitude=b.altitude, mission_type=fence))
        return out

    def rally_items(self) -> list[MissionItem]:
        """Rally points as MAV_MISSION_TYPE_RALLY items (MAV_FRAME_GLOBAL_RELATIVE_ALT)."""
        return [MissionItem(i, mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT, mavlink.MAV_CMD_NAV_RALLY_POINT,
                            autocontinue=0, latitude=r.latitude, longitude=r.longitude, altitude=r.altitude,
                            mission_type=mavlink.MAV_MISSION_TYPE_RALLY)
                for i, r in enumerate(self.rally_points)]

    @classmethod
    def from_vehicle_items(cls, items: Sequence[MissionItem], *, with_home: bool,
                           home: GeoPoint | None = None, fence: Sequence[MissionItem] = (),
                           rally: Sequence[MissionItem] = (), **kwargs) -> "Plan":
        """The plan of a mission downloaded from a vehicle (inverse of the ``*_items`` methods).

        ``with_home``: item 0 is the home position (ArduPilot); else ``home`` must be given.
        Other keyword arguments go to :class:`Plan` (vehicle and firmware type, speeds).
        """
        items = list(items)
        if with_home:
            if not items:
                raise ValueError("no home item: the mission is empty")
            h, items = items[0], items[1:]
            home = GeoPoint(h.latitude, h.longitude, h.altitude)
        elif home is None:
            raise ValueError("a mission without a home item needs home=")
        polygons, circles, breach = fence_from_items(fence)
        rally_points = [GeoPoint(r.latitude, r.longitude, r.altitude) for r in rally]
        return cls([replace(it, seq=i + 1, current=0) for i, it in enumerate(items)], home,
                   polygons=polygons, circles=circles, rally_points=rally_points,
                   breach_return=breach, **kwargs)


def fence_from_items(items: Iterable[MissionItem]) -> tuple[list[FencePolygon], list[FenceCircle], GeoPoint | None]:
    """Polygons, circles and return point of MAV_MISSION_TYPE_FENCE items (inverse of :meth:`Plan.fence_items`)."""
    items = list(items)
    polygons: list[FencePolygon] = []
    circles: list[FenceCircle] = []
    breach: GeoPoint | None = None
    vertex_cmds = {mavlink.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION: True,
                   mavlink.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION: False}
    circle_cmds = {mavlink.MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION: True,
                   mavlink.MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION: False}
    i = 0
    while i < len(items):
        it = items[i]
        if it.command in vertex_cmds:
            n = int(it.param1)
            group = items[i:i + n]
            if n < 3 or len(group) < n or any(g.command != it.command for g in group):
                raise ValueError(f"fence item {i}: polygon of {n} vertices is incomplete")
            polygons.append(FencePolygon(tuple((g.latitude, g.longitude) for g in group),
                                         vertex_cmds[it.command]))
            i += n
            continue
        if it.command in circle_cmds:
            circles.append(FenceCircle((it.latitude, it.longitude), it.param1, circle_cmds[it.command]))
        elif it.command == mavlink.MAV_CMD_NAV_FENCE_RETURN_POINT:
            breach = GeoPoint(it.latitude, it.longitude, it.altitude)
        else:
            raise ValueError(f"fence item {i}: {command_name(it.command)} is not a fence command")
        i += 1
    return polygons, circles, breach


# --- building a search mission ---------------------------------------------------------

def search_mission(waypoints: Iterable[LatLon], altitude: float, home: GeoPoint, *,
                   takeoff_altitude: float | None = None, hold: float = 0.0,
                   acceptance_radius: float = 0.0, **plan_kwargs) -> Plan:
    """One vehicle's search mission: takeoff above home, the waypoints at ``altitude``, RTL.

    Altitudes are metres above home (MAV_FRAME_GLOBAL_RELATIVE_ALT); ``home.altitude`` is AMSL.
    Other keyword arguments go to :class:`Plan` (vehicle/firmware type, speeds, fence, rally).
    """
    if not math.isfinite(altitude) or altitude <= 0:
        raise ValueError(f"altitude {altitude!r} must be > 0 metres above home")
    items = [takeoff_item(1, home.latitude, home.longitude,
                          altitude if takeoff_altitude is None else takeoff_altitude)]
    for lat, lon in waypoints:
        items.append(waypoint_item(len(items) + 1, float(lat), float(lon), altitude, hold=hold,
                                   acceptance_radius=acceptance_radius))
    items.append(rtl_item(len(items) + 1))
    plan = Plan(items, home, **plan_kwargs)
    plan.check()
    return plan


__all__ = [
    "FenceCircle", "FencePolygon", "GLOBAL_FRAMES", "GeoPoint", "LatLon", "MissionItem",
    "POSITION_COMMANDS", "Plan", "PlanFormatError", "command_name", "fence_from_items",
    "frame_name", "from_int_frame", "keeps_home_as_item0", "position_problem", "rtl_item",
    "search_mission", "takeoff_item", "to_int_frame", "waypoint_item",
]
