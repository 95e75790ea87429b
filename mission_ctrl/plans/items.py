"""Mission items: MAVLink's MISSION_ITEM_INT in degrees, the frames and commands it uses.

A :class:`MissionItem` is MAVLink's MISSION_ITEM_INT with the position in degrees (floats)
instead of degrees x 1e7, so files keep full precision and the protocol layer converts once
(:meth:`MissionItem.x_int`). :data:`GLOBAL_FRAMES` are the frames whose x, y are a position;
:func:`takeoff_item`, :func:`waypoint_item` and :func:`rtl_item` make the items of a search
mission as QGroundControl sets them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence

from pymavlink import mavutil

mavlink = mavutil.mavlink

LatLon = tuple[float, float]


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


# --- the items of a search mission -----------------------------------------------------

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
