"""Test helpers: a pymavlink ground station that steps a lockstep swarm while it waits.

Used by the project's tests; handy in scripts that drive the simulated vehicles too.
"""

from __future__ import annotations

import math
import socket
import time
from typing import Any, Callable

import coopsearch_dialect as cd
from coopsearch_dialect import mavlink as mav
from fake_autopilot import Swarm

NAN = math.nan


def free_udp_port() -> int:
    """A UDP port on 127.0.0.1 that was free a moment ago."""
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    return port


class Ground:
    """A pymavlink ground station (sysid 255, comp 190) listening on a free port."""

    def __init__(self, swarm: Swarm | None = None, port: int | None = None, **kw: Any) -> None:
        self.port = port or free_udp_port()
        self.conn = cd.connect(f"udpin:127.0.0.1:{self.port}", **kw)
        self.mav = self.conn.mav
        self.swarm = swarm
        self.seen: list[Any] = []
        self.inbox: list[Any] = []

    @property
    def endpoint(self) -> str:
        return f"udpout:127.0.0.1:{self.port}"

    def _pump(self) -> None:
        while True:
            m = self.conn.recv_msg()
            if m is None:
                break
            self.inbox.append(m)
            self.seen.append(m)

    def drain(self) -> list[Any]:
        """Everything received and not yet consumed; empties the inbox."""
        self._pump()
        out, self.inbox = self.inbox, []
        return out

    def wait(self, mtype: str | tuple[str, ...], cond: Callable[[Any], bool] = lambda m: True,
             timeout: float = 5.0, dt: float = 0.05) -> Any:
        """Next matching message (earlier ones are consumed), stepping a lockstep swarm by
        ``dt`` meanwhile; None on timeout."""
        types = (mtype,) if isinstance(mtype, str) else mtype
        end = time.monotonic() + timeout
        while True:
            self._pump()
            for i, m in enumerate(self.inbox):
                if m.get_type() in types and cond(m):
                    del self.inbox[: i + 1]
                    return m
            self.inbox.clear()
            if time.monotonic() >= end:
                return None
            if self.swarm is not None and self.swarm.lockstep and dt > 0:
                self.swarm.step(dt)
            time.sleep(0.002)

    def wait_all(self, quiet_s: float = 0.3) -> list[Any]:
        """Everything received until nothing arrives for ``quiet_s`` (no stepping)."""
        out: list[Any] = []
        last = time.monotonic()
        while time.monotonic() - last < quiet_s:
            got = self.drain()
            if got:
                out.extend(got)
                last = time.monotonic()
            time.sleep(0.005)
        return out

    def command(self, sysid: int, command: int, *params: float, comp: int = 1, timeout: float = 3.0) -> Any:
        p = list(params) + [0.0] * (7 - len(params))
        self.drain()
        self.mav.command_long_send(sysid, comp, command, 0, *p)
        return self.wait("COMMAND_ACK", lambda m: m.command == command and m.get_srcSystem() == sysid,
                         timeout=timeout)

    def command_int(self, sysid: int, command: int, *params: float, frame: int = mav.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
                    comp: int = 1, timeout: float = 3.0) -> Any:
        """COMMAND_INT: params 1-4, x, y (int, e.g. degE7), z; returns the COMMAND_ACK (or None)."""
        p = list(params) + [0.0] * (7 - len(params))
        self.drain()
        self.mav.command_int_send(sysid, comp, frame, command, 0, 0, *p[:4], int(p[4]), int(p[5]), p[6])
        return self.wait("COMMAND_ACK", lambda m: m.command == command and m.get_srcSystem() == sysid,
                         timeout=timeout)

    def close(self) -> None:
        self.conn.close()


def fly_up(ground: Ground, v: Any, alt: float = 10.0) -> None:
    """Arm and take off (flavour-appropriate) and wait until near ``alt``."""
    if not v.flavour.takeoff_mode:  # ArduPilot: takeoff only in GUIDED
        guided = v.flavour.mode_by_name(v.config.vehicle, "GUIDED")
        assert ground.command(v.sysid, mav.MAV_CMD_DO_SET_MODE, 1, guided.custom_mode).result == 0
    assert ground.command(v.sysid, mav.MAV_CMD_COMPONENT_ARM_DISARM, 1).result == 0
    alt_param = v.geo.alt0 + alt if v.flavour.takeoff_alt_amsl else alt
    assert ground.command(v.sysid, mav.MAV_CMD_NAV_TAKEOFF, NAN, NAN, NAN, NAN, NAN, NAN, alt_param).result == 0
    end = time.monotonic() + 10
    while v.alt < alt - 0.5 and time.monotonic() < end:
        ground.swarm.step(0.5)
        ground.drain()
    assert v.alt >= alt - 0.5





def item(seq: int, command: int, lat: float = 0.0, lon: float = 0.0, alt: float = 0.0,
         p1: float = 0.0, p2: float = 0.0, p3: float = 0.0, p4: float = 0.0,
         frame: int = mav.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, mission_type: int = mav.MAV_MISSION_TYPE_MISSION,
         target: tuple[int, int] = (1, 1)) -> Any:
    """A MISSION_ITEM_INT message (lat/lon in degrees)."""
    return mav.MAVLink_mission_item_int_message(
        target[0], target[1], seq, frame, command, 0, 1, p1, p2, p3, p4,
        int(round(lat * 1e7)), int(round(lon * 1e7)), alt, mission_type)


def upload(ground: Ground, sysid: int, items: list[Any], mission_type: int = mav.MAV_MISSION_TYPE_MISSION,
           timeout: float = 5.0) -> Any:
    """Upload with the mission protocol; returns the vehicle's final MISSION_ACK (or None)."""
    ground.drain()
    ground.mav.mission_count_send(sysid, 1, len(items), mission_type)
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        m = ground.wait(("MISSION_REQUEST_INT", "MISSION_REQUEST", "MISSION_ACK"),
                        lambda m: m.get_srcSystem() == sysid, timeout=max(0.0, end - time.monotonic()))
        if m is None or m.get_type() == "MISSION_ACK":
            return m
        it = items[m.seq]
        it.target_system, it.seq, it.mission_type = sysid, m.seq, mission_type
        ground.mav.send(it)
    return None


def download(ground: Ground, sysid: int, mission_type: int = mav.MAV_MISSION_TYPE_MISSION,
             timeout: float = 5.0) -> list[Any] | None:
    """Download with MISSION_REQUEST_INT; returns the items (None on failure)."""
    ground.drain()
    ground.mav.mission_request_list_send(sysid, 1, mission_type)
    cnt = ground.wait("MISSION_COUNT", lambda m: m.get_srcSystem() == sysid, timeout=timeout)
    if cnt is None:
        return None
    out = []
    for seq in range(cnt.count):
        ground.mav.mission_request_int_send(sysid, 1, seq, mission_type)
        it = ground.wait("MISSION_ITEM_INT", lambda m: m.seq == seq, timeout=timeout)
        if it is None:
            return None
        out.append(it)
    ground.mav.mission_ack_send(sysid, 1, mav.MAV_MISSION_ACCEPTED, mission_type)
    return out
__all__ = ["Ground", "free_udp_port", "fly_up", "item", "upload", "download", "NAN"]
