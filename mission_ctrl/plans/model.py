"""The mission-plan data model: mission items, fences, rally points and the plan that holds them.

A :class:`MissionItem` is MAVLink's MISSION_ITEM_INT with the position in degrees (floats)
instead of degrees x 1e7, so files keep full precision and the protocol layer converts once
(:meth:`MissionItem.x_int`). A :class:`Plan` is what a QGroundControl ``.plan`` file holds:
the mission items of one vehicle, its planned home position, vehicle and firmware type,
default speeds, the geofence and the rally points.

Numbering follows QGroundControl and ArduPilot: sequence number 0 is the planned home
position (kept in :attr:`Plan.home`), so the mission items of a plan are numbered 1..N.
:meth:`Plan.vehicle_items` renumbers them for a vehicle: with home at 0 for ArduPilot,
from 0 without home for PX4 (as QGroundControl and MAVSDK send them).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Iterable, Sequence

from pymavlink import mavutil

mavlink = mavutil.mavlink

LatLon = tuple[float, float]


class PlanFormatError(ValueError):
    """A plan file that did not read cleanly: one line naming the file, the place and the problem."""

    def __init__(self, source: str, where: str, problem: str) -> None:
        self.source, self.where, self.problem = source, where, problem
        super().__init__(f"{source}: {where}: {problem}" if where else f"{source}: {problem}")


# Frames whose x, y are latitude, longitude (and z an altitude), with their _INT twins.
GLOBAL_FRAMES = frozenset({
    mavlink.MAV_FRAME_GLOBAL, mavlink.MAV_FRAME_GLOBAL_INT,
    mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT, mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
    mavlink.MAV_FRAME_GLOBAL_TERRAIN_ALT, mavlink.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT,
})
_INT_FRAME = {
    mavlink.MAV_FRAME_GLOBAL: mavlink.MAV_FRAME_GLOBAL_INT,
    mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT: mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
    mavlink.MAV_FRAME_GLOBAL_TERRAIN_ALT: mavlink.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT,
}
_PLAIN_FRAME = {v: k for k, v in _INT_FRAME.items()}

# Navigation commands whose params 5-7 are a position: they need a global frame.
POSITION_COMMANDS = frozenset({
    mavlink.MAV_CMD_NAV_WAYPOINT, mavlink.MAV_CMD_NAV_TAKEOFF, mavlink.MAV_CMD_NAV_LAND,
    mavlink.MAV_CMD_NAV_LOITER_UNLIM, mavlink.MAV_CMD_NAV_LOITER_TURNS,
    mavlink.MAV_CMD_NAV_LOITER_TIME, mavlink.MAV_CMD_NAV_LOITER_TO_ALT,
    mavlink.MAV_CMD_NAV_SPLINE_WAYPOINT, mavlink.MAV_CMD_NAV_VTOL_TAKEOFF,
    mavlink.MAV_CMD_NAV_VTOL_LAND, mavlink.MAV_CMD_NAV_RALLY_POINT,
    mavlink.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION,
    mavlink.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION,
    mavlink.MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION, mavlink.MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION,
    mavlink.MAV_CMD_NAV_FENCE_RETURN_POINT,
})


def to_int_frame(frame: int) -> int:
    """The ``_INT`` twin of a global frame (MISSION_ITEM_INT's convention); other frames as they are."""
    return _INT_FRAME.get(frame, frame)


def from_int_frame(frame: int) -> int:
    """The plain twin of a global ``_INT`` frame (what QGroundControl writes in files)."""
    return _PLAIN_FRAME.get(frame, frame)


def frame_name(frame: int) -> str:
    entry = mavutil.mavlink.enums["MAV_FRAME"].get(frame)
    return entry.name if entry is not None else f"frame {frame}"


def command_name(command: int) -> str:
    entry = mavutil.mavlink.enums["MAV_CMD"].get(command)
    return entry.name if entry is not None else f"command {command}"


def _same_float(a: float, b: float, tol: float) -> bool:
    if math.isnan(a) or math.isnan(b):
        return math.isnan(a) and math.isnan(b)
    return abs(a - b) <= tol


@dataclass(frozen=True)
class MissionItem:
    """One MISSION_ITEM_INT, with latitude and longitude in degrees.

    For frames outside :data:`GLOBAL_FRAMES` (e.g. ``MAV_FRAME_MISSION``) ``latitude``,
    ``longitude`` and ``altitude`` are simply params 5, 6 and 7. NaN params mean "unset"
    (MAVLink's convention; QGroundControl writes them as ``null``).
    """

    seq: int
    frame: int
    command: int
    current: int = 0
    autocontinue: int = 1
    param1: float = 0.0
    param2: float = 0.0
    param3: float = 0.0
    param4: float = 0.0
    latitude: float = 0.0
    longitude: float = 0.0
    altitude: float = 0.0
    mission_type: int = mavlink.MAV_MISSION_TYPE_MISSION

    @classmethod
    def from_params(cls, seq: int, frame: int, command: int, params: Sequence[float], *,
                    current: int = 0, autocontinue: int = 1,
                    mission_type: int = mavlink.MAV_MISSION_TYPE_MISSION) -> "MissionItem":
        """An item from its seven params (QGroundControl's ``params`` array)."""
        p = [float(v) for v in params]
        if len(p) != 7:
            raise ValueError(f"a mission item has 7 params, got {len(p)}")
        return cls(seq, frame, command, current, autocontinue, *p, mission_type=mission_type)

    @property
    def params(self) -> tuple[float, float, float, float, float, float, float]:
        return (self.param1, self.param2, self.param3, self.param4,
                self.latitude, self.longitude, self.altitude)

    @property
    def is_global(self) -> bool:
        return self.frame in GLOBAL_FRAMES

    def x_int(self) -> int:
        """MISSION_ITEM_INT ``x``: latitude x 1e7 rounded, or param5 as is for other frames (as MAVSDK does)."""
        return round(self.latitude * 1e7) if self.is_global else int(self.latitude)

    def y_int(self) -> int:
        """MISSION_ITEM_INT ``y``: longitude x 1e7 rounded, or param6 as is for other frames."""
        return round(self.longitude * 1e7) if self.is_global else int(self.longitude)

    def problem(self) -> str | None:
        """Why this item cannot be written to or read from a plan file, or None."""
        if mavutil.mavlink.enums["MAV_FRAME"].get(self.frame) is None:
            return f"unknown frame {self.frame}"
        if mavutil.mavlink.enums["MAV_CMD"].get(self.command) is None:
            return f"unknown command {self.command}"
        if self.current not in (0, 1):
            return f"current must be 0 or 1, got {self.current}"
        if self.autocontinue not in (0, 1):
            return f"autocontinue must be 0 or 1, got {self.autocontinue}"
        if self.command in POSITION_COMMANDS and not self.is_global:
            return (f"{command_name(self.command)} needs a global frame, "
                    f"got {self.frame} ({frame_name(self.frame)})")
        if self.is_global:
            return position_problem(self.latitude, self.longitude, self.altitude)
        return None

    def matches(self, other: "MissionItem", *, deg_tol: float = 1e-7, tol: float = 1e-6,
                ignore_seq: bool = False, ignore_current: bool = False) -> bool:
        """Same item: equal integers, positions within ``deg_tol`` degrees, params within ``tol`` (NaN = NaN)."""
        ints = ("frame", "command", "autocontinue", "mission_type")
        ints += () if ignore_seq else ("seq",)
        ints += () if ignore_current else ("current",)
        if any(getattr(self, k) != getattr(other, k) for k in ints):
            return False
        pos_tol = deg_tol if self.is_global else tol
        return (all(_same_float(a, b, tol) for a, b in zip(self.params[:4], other.params[:4]))
                and _same_float(self.latitude, other.latitude, pos_tol)
                and _same_float(self.longitude, other.longitude, pos_tol)
                and _same_float(self.altitude, other.altitude, max(tol, 1e-4)))


def position_problem(lat: float, lon: float, alt: float | None = None) -> str | None:
    """Why (lat, lon[, alt]) is not a position on the Earth, or None."""
    if not isinstance(lat, (int, float)) or not math.isfinite(lat) or not -90.0 <= lat <= 90.0:
        return f"latitude {lat!r} out of range [-90, 90]"
    if not isinstance(lon, (int, float)) or not math.isfinite(lon) or not -180.0 <= lon <= 180.0:
        return f"longitude {lon!r} out of range [-180, 180]"
    if alt is not None and not (isinstance(alt, (int, float)) and math.isfinite(alt)):
        return f"altitude {alt!r} is not a finite number"
    return None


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

        With home (ArduPilot's convention, the default when ``firmware_type`` is ArduPilot):
        home at 0, items 1..N. Without (PX4): items 0..N-1.
        """
        if with_home is None:
            with_home = self.firmware_type == mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA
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

def takeoff_item(seq: int, lat: float, lon: float, alt: float, *, pitch: float = 0.0,
                 yaw: float = math.nan) -> MissionItem:
    """MAV_CMD_NAV_TAKEOFF to ``alt`` metres above home (params: pitch, -, -, yaw NaN = keep heading)."""
    return MissionItem(seq, mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT, mavlink.MAV_CMD_NAV_TAKEOFF,
                       param1=pitch, param4=yaw, latitude=lat, longitude=lon, altitude=alt)


def waypoint_item(seq: int, lat: float, lon: float, alt: float, *, hold: float = 0.0,
                  acceptance_radius: float = 0.0, pass_radius: float = 0.0,
                  yaw: float = math.nan) -> MissionItem:
    """MAV_CMD_NAV_WAYPOINT at ``alt`` metres above home.

    Params as QGroundControl sets them: hold 0 s, acceptance radius 0 (the autopilot's
    default), pass radius 0, yaw NaN (keep the autopilot's heading mode).
    """
    return MissionItem(seq, mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT, mavlink.MAV_CMD_NAV_WAYPOINT,
                       param1=hold, param2=acceptance_radius, param3=pass_radius, param4=yaw,
                       latitude=lat, longitude=lon, altitude=alt)


def rtl_item(seq: int) -> MissionItem:
    """MAV_CMD_NAV_RETURN_TO_LAUNCH: no params, MAV_FRAME_MISSION as QGroundControl writes it."""
    return MissionItem(seq, mavlink.MAV_FRAME_MISSION, mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH)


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
