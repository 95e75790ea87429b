"""``QGC WPL 110`` text missions (``.waypoints``, also ``.txt`` and ``.mission``), ArduPilot's convention.

The first line is ``QGC WPL 110``; every further line one item, 12 tab-separated columns::

    INDEX CURRENT_WP COORD_FRAME COMMAND PARAM1 PARAM2 PARAM3 PARAM4 LAT LON ALT AUTOCONTINUE

Item 0 is the home position (MAV_FRAME_GLOBAL, altitude AMSL), as Mission Planner, MAVProxy
and ArduPilot itself number a mission; items 1..N are the plan's items. The format carries
neither vehicle type, speeds, geofence nor rally points: a plan written this way keeps only
its home and mission. NaN params are written ``NaN`` (read by Python, Qt and .NET alike).

Reading is as strict as QGroundControl's reader (exactly 12 tab-separated columns on every
line, no comments) and stricter in what it checks: indices in order, known frames and
commands, positions on the Earth.
"""

from __future__ import annotations

import math
import os
from pathlib import Path

from pymavlink import mavutil

from .files import PlanFormatError, read_text, write_text_atomic
from .items import GLOBAL_FRAMES, MissionItem, position_problem
from .model import GeoPoint, Plan

mavlink = mavutil.mavlink

HEADER = "QGC WPL 110"
COLUMNS = 12


def _fmt(v: float) -> str:
    v = float(v)
    if math.isnan(v):
        return "NaN"
    if not math.isfinite(v):
        raise ValueError(f"{v!r} cannot be written to a waypoints file")
    return repr(v)


def _line(it: MissionItem) -> str:
    cols = [str(it.seq), str(it.current), str(it.frame), str(it.command),
            *(_fmt(p) for p in it.params), str(it.autocontinue)]
    return "\t".join(cols)


def dumps_waypoints(plan: Plan) -> str:
    """The text of a ``QGC WPL 110`` file: home as item 0, then the plan's items."""
    plan.check()
    home = plan.home_item(0)
    home = MissionItem(0, home.frame, home.command, 1, 1, latitude=home.latitude,
                       longitude=home.longitude, altitude=home.altitude)  # current = 1, as Mission Planner writes
    return "\n".join([HEADER, _line(home), *(_line(it) for it in plan.items)]) + "\n"


def write_waypoints(plan: Plan, path: str | os.PathLike) -> Path:
    """Write ``plan`` (home and mission) as a ``QGC WPL 110`` file."""
    return write_text_atomic(path, dumps_waypoints(plan))


def _int(col: str, name: str, fail) -> int:
    try:
        return int(col)
    except ValueError:
        raise fail(f"{name} {col!r} is not an integer") from None


def _float(col: str, name: str, fail) -> float:
    try:
        v = float(col)
    except ValueError:
        raise fail(f"{name} {col!r} is not a number") from None
    if math.isinf(v):
        raise fail(f"{name} {col!r} is not a finite number")
    return v


def loads_waypoints(text: str, source: str = "<waypoints>", **plan_kwargs) -> Plan:
    """A Plan from ``QGC WPL 110`` text; raises PlanFormatError naming ``source`` and the line.

    Keyword arguments go to :class:`Plan` for what the format does not carry
    (``vehicle_type``, ``firmware_type``, speeds).
    """
    lines = text.splitlines()
    while lines and not lines[-1].strip():
        lines.pop()
    if not lines:
        raise PlanFormatError(source, "line 1", "empty file, expected 'QGC WPL 110'")
    if lines[0].strip() != HEADER:
        raise PlanFormatError(source, "line 1", f"{lines[0].strip()[:40]!r} is not {HEADER!r}")
    if len(lines) < 2:
        raise PlanFormatError(source, "line 2", "no home item (item 0)")
    items: list[MissionItem] = []
    for n, line in enumerate(lines[1:], start=2):
        def fail(problem: str, _n: int = n) -> PlanFormatError:
            return PlanFormatError(source, f"line {_n}", problem)
        cols = line.rstrip("\r\n").split("\t")
        if len(cols) != COLUMNS:
            raise fail(f"expected {COLUMNS} tab-separated columns, found {len(cols)}")
        seq = _int(cols[0], "INDEX", fail)
        if seq != n - 2:
            raise fail(f"INDEX {seq} out of order, expected {n - 2}")
        current = _int(cols[1], "CURRENT_WP", fail)
        frame = _int(cols[2], "COORD_FRAME", fail)
        command = _int(cols[3], "COMMAND", fail)
        params = [_float(c, f"PARAM{k + 1}", fail) for k, c in enumerate(cols[4:8])]
        lat = _float(cols[8], "LAT", fail)
        lon = _float(cols[9], "LON", fail)
        alt = _float(cols[10], "ALT", fail)
        auto = _int(cols[11], "AUTOCONTINUE", fail)
        item = MissionItem(seq, frame, command, current, auto, *params, lat, lon, alt)
        if seq == 0:
            # home: what matters is a position (QGroundControl takes item 0's coordinate as home)
            if frame not in GLOBAL_FRAMES:
                raise fail(f"home item must have a global frame, got {frame}")
            problem = position_problem(lat, lon, alt)
        else:
            problem = item.problem()
        if problem:
            raise fail(problem)
        items.append(item)
    h = items[0]
    plan = Plan([it for it in items[1:]], GeoPoint(h.latitude, h.longitude, h.altitude), **plan_kwargs)
    return plan


def read_waypoints(path: str | os.PathLike, **plan_kwargs) -> Plan:
    """Read a ``QGC WPL 110`` file; raises PlanFormatError naming the file and the line."""
    return loads_waypoints(read_text(path), str(path), **plan_kwargs)
