"""The world for external autopilots (ArduPilot or PX4 SITL, real vehicles, or
``fake-autopilot`` processes): a MAVLink router with the world attached.

The vehicles are reached at ``--connect`` endpoints of any form the ground takes (UDP, a
TCP client of SITL's ``tcp:HOST:5760``, a TCP server, serial, MAVSDK URLs); one endpoint
may carry several (MAVProxy, mavlink-router, SITL instances sharing a port), told apart by
their system ids. The team is every autopilot heard (or the lowest ``count`` system ids),
in the order of their system ids; the bridge relays each one's frames to the ground link
and back, unchanged. On the way it watches the vehicle's
telemetry (GLOBAL_POSITION_INT) and the waypoints the ground sends it (DO_REPOSITION):
when the vehicle reaches a new waypoint it makes a scan there and sends it to the ground
as the vehicle's own sensor component would (COOPSEARCH_SCAN from the vehicle's system id,
component 191, repeated with back-off until acknowledged, as the sensor does); a vehicle the threats destroy is sent
MAV_CMD_DO_FLIGHTTERMINATION once its last scan is acknowledged. External vehicles keep
their own clock, so such a run is free-running.
"""

from __future__ import annotations

import math
import select
import socket
import threading
import time
from dataclasses import dataclass, field
from typing import Any

from coopsearch_dialect import ScanSender, mavlink
from coopsearch_dialect.datagrams import read_datagrams
from coopsearch_dialect.endpoints import frame_header, split_frames
from coopsearch_dialect.signing import sign_outgoing, stamp
from mission_ctrl.geo import GeoGrid
from mission_ctrl.link import LinkError
from mission_ctrl.link.transport import Endpoint

from .scenario import Scenario
from .world import SimWorld

SENSOR_COMPID = mavlink.MAV_COMP_ID_ONBOARD_COMPUTER  # 191
RETRY_S = 0.2  # first repeat of an unacknowledged scan, then twice as long each time
MAX_RETRY_S = 0.5


DISCOVERY_GRACE_S = 1.5  # s to listen for more vehicles on a link once each link has one
# (every vehicle beats at 1 Hz: one heartbeat of each, with room for a busy machine)


@dataclass
class _Link:
    """One ``--connect`` endpoint; it may carry several vehicles (a router, MAVProxy, one
    SITL port or UDP port shared by several instances)."""

    endpoint: Endpoint
    heard_at: dict[int, Any] = field(default_factory=dict)  # sysid -> where it was last heard


@dataclass
class _Vehicle:
    link: _Link
    sysid: int
    to_ground: socket.socket | None = None
    ground_parser: Any = None
    lat: float | None = None
    lon: float | None = None
    alt: float | None = None
    target: tuple[float, float] | None = None
    last_scanned: tuple[float, float] | None = None
    step: int = 0
    sender: ScanSender = field(default_factory=lambda: ScanSender(RETRY_S, MAX_RETRY_S))
    doomed: str | None = None
    terminated_at: float | None = None
    encoder: Any = None
    index: int = -1  # its place in the team (and its ground port), once chosen


# the frames the bridge decodes; every other frame is routed by its header alone
DECODED = frozenset({mavlink.MAVLINK_MSG_ID_HEARTBEAT, mavlink.MAVLINK_MSG_ID_GLOBAL_POSITION_INT})


def _is_autopilot(m: Any) -> bool:
    return (m.get_type() == "HEARTBEAT" and m.get_srcComponent() == mavlink.MAV_COMP_ID_AUTOPILOT1
            and m.type != mavlink.MAV_TYPE_GCS and m.autopilot != mavlink.MAV_AUTOPILOT_INVALID)


class ExternalBridge:
    """Relays the vehicles heard at ``connects`` to a ground link (one loopback port per
    vehicle, in the order of their system ids) and plays the world for them."""

    def __init__(self, connects: list[str], signing_key: bytes | None = None) -> None:
        self.signing_key = signing_key  # the bridge signs what it sends itself
        self.links: list[_Link] = []
        self.heard: dict[int, _Vehicle] = {}  # every autopilot heard, by system id
        self.vehicles: list[_Vehicle] = []  # the team, by system id, once chosen
        self.ground_ports: list[int] | None = None
        self.stop = threading.Event()
        self.lock = threading.Lock()
        self.scans = 0
        self.foreign = 0  # frames from systems outside the team
        self.clashes: dict[str, int] = {}  # endpoint -> a system id already heard elsewhere
        self.kills: list[tuple[int, int, str]] = []
        self._ground_encoder = self._encoder(254, 1)  # the world as a ground station (254)
        self.thread = threading.Thread(target=self._loop, name="external-world", daemon=True)
        try:
            for spec in connects:
                self.links.append(_Link(Endpoint.open(spec)))  # EndpointError: malformed, or cannot be opened
        except BaseException:
            self.close()
            raise

    def sysids(self, timeout: float, count: int | None = None,
               grace: float = DISCOVERY_GRACE_S) -> list[int]:
        """The team's system ids, from the autopilots' heartbeats (before the ground starts).

        ``count``: wait for that many vehicles and fly the lowest ``count`` system ids heard;
        by default every vehicle heard until each link has one and ``grace`` s more."""
        deadline = time.monotonic() + timeout
        while True:
            quiet = [ln.endpoint.spec for ln in self.links
                     if not any(v.link is ln for v in self.heard.values())]
            if not quiet and (count is None or len(self.heard) >= count):
                break
            clash = [f"{spec} (system id {self.clashes[spec]})" for spec in quiet
                     if spec in self.clashes]
            if clash:
                raise LinkError(f"two endpoints lead to the same system id: {', '.join(clash)}")
            if time.monotonic() > deadline:
                if quiet:
                    raise LinkError(f"no heartbeat at {', '.join(quiet)} within {timeout:g} s")
                raise LinkError(f"{len(self.heard)} of {count} vehicles heard within "
                                   f"{timeout:g} s (system ids {sorted(self.heard)})")
            self._poll(0.05)
        grace_end = time.monotonic() + (grace if count is None else 0.0)
        while time.monotonic() < grace_end:
            self._poll(0.05)
        team = sorted(self.heard)[:count]
        for x in team:
            v = self.heard[x]
            v.to_ground = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            v.to_ground.bind(("127.0.0.1", 0))
            v.to_ground.setblocking(False)
            v.encoder = self._encoder(x, SENSOR_COMPID)
            v.index = len(self.vehicles)
            self.vehicles.append(v)
        return team

    def attach(self, s: Scenario, geo: GeoGrid, world: SimWorld,
               first_cells: list[tuple[int, int]]) -> None:
        """The world the team flies in, once its size is known."""
        self.s, self.geo, self.world = s, geo, world
        self.first_cells = first_cells
        self.radius = geo.cell_size / 4

    def start(self, ground_ports: list[int]) -> None:
        self.ground_ports = ground_ports
        self.thread.start()

    def close(self) -> None:
        self.stop.set()
        if self.thread.is_alive():
            self.thread.join(5.0)
        for ln in self.links:
            ln.endpoint.close()
        for v in self.vehicles:
            if v.to_ground is not None:
                v.to_ground.close()

    # -- relaying --------------------------------------------------------------------------
    def _loop(self) -> None:
        while not self.stop.is_set():
            self._poll(0.01)
            now = time.monotonic()
            for i, v in enumerate(self.vehicles):
                self._world(i, v, now)

    def _poll(self, timeout: float) -> None:
        fds: dict[int, tuple[_Link | None, _Vehicle | None]] = {}
        for ln in self.links:
            fds.update((fd, (ln, None)) for fd in ln.endpoint.fds())
        for v in self.vehicles:
            fds[v.to_ground.fileno()] = (None, v)
        ready, _, _ = select.select(list(fds), [], [], timeout)
        for fd in ready:
            ln, v = fds[fd]
            if ln is not None:
                for addr, data in ln.endpoint.read(fd):
                    if not data:  # a stream that ended: its partial frame goes with it
                        ln.endpoint.parsers.pop(addr, None)
                        continue
                    self._from_link(ln, data, addr)
                continue
            for _, data in read_datagrams(v.to_ground):
                self._from_ground(v, data)

    def _to_vehicle(self, v: _Vehicle, data: bytes) -> None:
        ep = v.link.endpoint
        at = v.link.heard_at.get(v.sysid)
        for addr in ep.default_peers() or ([at] if at is not None else []):
            try:
                ep.send_to(data, addr)
            except OSError:
                pass

    def _to_ground(self, v: _Vehicle, data: bytes) -> None:
        if self.ground_ports is None or v.to_ground is None:
            return
        try:
            v.to_ground.sendto(data, ("127.0.0.1", self.ground_ports[v.index]))
        except OSError:
            pass

    def _from_link(self, ln: _Link, data: bytes, addr: Any) -> None:
        """Route each frame by its header; decode only what the world reads (heartbeats,
        positions). Real PX4 sends hundreds of frames a second per vehicle: decoding them
        all, in Python, is what made a busy machine fall seconds behind. The ground checks
        every frame it gets (CRC, signature), so the bridge need not."""
        frames = [data] if ln.endpoint.stream else split_frames(bytearray(data))
        for frame in frames:
            head = frame_header(frame)
            if head is None:
                continue  # bytes that start no frame
            x, msgid = head
            v = self.heard.get(x)
            if msgid in DECODED:
                msgs = ln.endpoint.parser(addr).parse_buffer(frame) or []
                m = msgs[0] if msgs else None
                if m is None or m.get_type() == "BAD_DATA":
                    continue
                if v is None and _is_autopilot(m) and not self.vehicles:
                    v = self.heard[x] = _Vehicle(ln, x)
            else:
                m = None
            if v is None or v.to_ground is None and self.vehicles:
                self.foreign += 1  # not one of the team
                continue
            if v.link is not ln:  # the same system id on another link
                self.clashes.setdefault(ln.endpoint.spec, x)
                continue
            ln.heard_at[x] = addr
            if m is not None and msgid == mavlink.MAVLINK_MSG_ID_GLOBAL_POSITION_INT:
                with self.lock:
                    v.lat, v.lon, v.alt = m.lat / 1e7, m.lon / 1e7, m.relative_alt / 1000.0
            self._to_ground(v, frame)

    def _from_ground(self, v: _Vehicle, data: bytes) -> None:
        if v.ground_parser is None:
            v.ground_parser = mavlink.MAVLink(None)
            v.ground_parser.robust_parsing = True
        for m in v.ground_parser.parse_buffer(data) or []:
            t = m.get_type()
            if t == "BAD_DATA":
                continue
            if t == "COOPSEARCH_SCAN_ACK" and m.target_system == v.sysid:
                with self.lock:
                    v.sender.on_ack(m)
                continue  # for the sensor this bridge plays, not for the autopilot
            if t in ("COMMAND_INT", "COMMAND_LONG") and m.command == mavlink.MAV_CMD_DO_REPOSITION:
                lat, lon = ((m.x / 1e7, m.y / 1e7) if t == "COMMAND_INT" else (m.param5, m.param6))
                if math.isfinite(lat) and math.isfinite(lon):
                    with self.lock:
                        v.target = (lat, lon)
            self._to_vehicle(v, bytes(m.get_msgbuf()))

    def _encoder(self, sysid: int, compid: int) -> Any:
        enc = mavlink.MAVLink(None, srcSystem=sysid, srcComponent=compid)
        if self.signing_key is not None:
            sign_outgoing(enc, self.signing_key)
        return enc

    def _pack(self, msg: Any, encoder: Any) -> bytes:
        stamp(encoder)
        frame = msg.pack(encoder)
        encoder.seq = (encoder.seq + 1) % 256
        return frame

    def _send_scan(self, v: _Vehicle, msg: Any) -> None:
        """A scan to the ground as the vehicle's own sensor component would send it."""
        self._to_ground(v, self._pack(msg, v.encoder))

    # -- the world ---------------------------------------------------------------------------
    def _world(self, i: int, v: _Vehicle, now: float) -> None:
        s = self.s
        with self.lock:
            for msg in v.sender.due(now):
                self._send_scan(v, msg)
            if v.doomed is not None:
                if not v.sender.unacked and (v.terminated_at is None or now - v.terminated_at > 0.5):
                    v.terminated_at = now  # repeated until the vehicle stops flying
                    cmd = mavlink.MAVLink_command_long_message(
                        v.sysid, 1, mavlink.MAV_CMD_DO_FLIGHTTERMINATION, 0, 1, 0, 0, 0, 0, 0, 0)
                    self._to_vehicle(v, self._pack(cmd, self._ground_encoder))
                return
            if v.target is None or v.lat is None or v.step > s.search.T_f or v.target == v.last_scanned:
                return
            gx, gy = self.geo.latlon_to_grid(v.lat, v.lon)
            tx, ty = self.geo.latlon_to_grid(*v.target)
            if (math.hypot(float(gx - tx), float(gy - ty)) > self.radius
                    or abs((v.alt or 0.0) - self.geo.altitude) > 1.5):
                return
            x, y = (int(a) for a in self.geo.cell_of(v.lat, v.lon))
            if v.step == 0 and (x, y) != tuple(self.first_cells[i]):
                return  # still flying to the start
            v.last_scanned = v.target
            k = v.step = v.step + 1
            c = y * s.search.Lx + x
            b, killed = self.world.on_arrival(i, c, k)
            self._send_scan(v, v.sender.scan(now, int(k * 1e6), k, x, y, int(v.lat * 1e7),
                                             int(v.lon * 1e7), float(v.alt or 0.0), b))
            self.scans += 1
            if k <= s.search.T_f and killed:
                v.doomed = f"shot down over cell ({x}, {y})"
                self.kills.append((k, i, v.doomed))
