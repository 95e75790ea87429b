"""The world for external autopilots (ArduPilot or PX4 SITL, real vehicles, or
``fake-autopilot`` processes): a MAVLink router with the world attached.

Each external vehicle is reached at its own ``--connect`` endpoint, of any form the ground
takes (UDP, a TCP client of SITL's ``tcp:HOST:5760``, a TCP server, serial, MAVSDK URLs);
the bridge relays its frames to the ground link and back, unchanged. On the way it watches the vehicle's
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
from mission_ctrl.geo import GeoGrid
from mission_ctrl.link.signing import sign_outgoing, stamp
from mission_ctrl.link.transport import Endpoint

from .scenario import Scenario
from .world import SimWorld

SENSOR_COMPID = mavlink.MAV_COMP_ID_ONBOARD_COMPUTER  # 191
RETRY_S = 0.2  # first repeat of an unacknowledged scan, then twice as long each time
MAX_RETRY_S = 0.5


@dataclass
class _Vehicle:
    endpoint: Endpoint
    to_ground: socket.socket
    sysid: int | None = None
    vehicle_addr: tuple[str, int] | None = None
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


class ExternalBridge:
    """Relays N external vehicles to a ground link and plays the world for them."""

    def __init__(self, connects: list[str], s: Scenario, geo: GeoGrid, world: SimWorld,
                 first_cells: list[tuple[int, int]], signing_key: bytes | None = None) -> None:
        self.signing_key = signing_key  # the bridge signs what it sends itself
        self.s, self.geo, self.world = s, geo, world
        self.first_cells = first_cells
        self.radius = geo.cell_size / 4
        self.vehicles: list[_Vehicle] = []
        self.ground_ports: list[int] | None = None
        self.stop = threading.Event()
        self.lock = threading.Lock()
        self.scans = 0
        self.kills: list[tuple[int, int, str]] = []
        self._ground_encoder = self._encoder(254, 1)  # the world as a ground station (254)
        self.thread = threading.Thread(target=self._loop, name="external-world", daemon=True)
        try:
            for spec in connects:
                ep = Endpoint.open(spec)  # EndpointError: malformed, or cannot be opened
                g = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
                g.bind(("127.0.0.1", 0))
                g.setblocking(False)
                self.vehicles.append(_Vehicle(ep, g))
        except BaseException:
            self.close()
            raise

    def sysids(self, timeout: float) -> list[int]:
        """The vehicles' system ids, from their first heartbeats (before the ground starts)."""
        deadline = time.monotonic() + timeout
        while any(v.sysid is None for v in self.vehicles):
            if time.monotonic() > deadline:
                missing = [v.endpoint.spec for v in self.vehicles if v.sysid is None]
                raise TimeoutError(f"no heartbeat at {', '.join(missing)} within {timeout:g} s")
            self._poll(0.05)
        return [int(v.sysid) for v in self.vehicles]

    def start(self, ground_ports: list[int]) -> None:
        self.ground_ports = ground_ports
        self.thread.start()

    def close(self) -> None:
        self.stop.set()
        if self.thread.is_alive():
            self.thread.join(5.0)
        for v in self.vehicles:
            v.endpoint.close()
            v.to_ground.close()

    # -- relaying --------------------------------------------------------------------------
    def _loop(self) -> None:
        while not self.stop.is_set():
            self._poll(0.01)
            now = time.monotonic()
            for i, v in enumerate(self.vehicles):
                self._world(i, v, now)

    def _poll(self, timeout: float) -> None:
        fds: dict[int, tuple[str, _Vehicle]] = {}
        for v in self.vehicles:
            fds.update((fd, ("vehicle", v)) for fd in v.endpoint.fds())
            fds[v.to_ground.fileno()] = ("ground", v)
        ready, _, _ = select.select(list(fds), [], [], timeout)
        for fd in ready:
            side, v = fds[fd]
            if side == "vehicle":
                for addr, data in v.endpoint.read(fd):
                    if not data:  # a stream that ended: its partial frame goes with it
                        v.endpoint.parsers.pop(addr, None)
                        continue
                    v.vehicle_addr = addr
                    self._from_vehicle(v, data, addr)
                continue
            while True:
                try:
                    data = v.to_ground.recv(65535)
                except (BlockingIOError, InterruptedError, OSError):
                    break
                self._from_ground(v, data)

    def _to_vehicle(self, v: _Vehicle, data: bytes) -> None:
        addrs = v.endpoint.default_peers() or ([v.vehicle_addr] if v.vehicle_addr else [])
        for addr in addrs:
            try:
                v.endpoint.send_to(data, addr)
            except OSError:
                pass

    def _to_ground(self, v: _Vehicle, data: bytes) -> None:
        if self.ground_ports is None:
            return
        try:
            v.to_ground.sendto(data, ("127.0.0.1", self.ground_ports[self.vehicles.index(v)]))
        except OSError:
            pass

    def _from_vehicle(self, v: _Vehicle, data: bytes, addr) -> None:
        for m in v.endpoint.parser(addr).parse_buffer(data) or []:
            if m.get_type() == "BAD_DATA":
                continue
            if m.get_type() == "HEARTBEAT" and m.get_srcComponent() == 1 and v.sysid is None:
                v.sysid = m.get_srcSystem()
                v.encoder = self._encoder(v.sysid, SENSOR_COMPID)
            if m.get_type() == "GLOBAL_POSITION_INT" and m.get_srcSystem() == v.sysid:
                with self.lock:
                    v.lat, v.lon, v.alt = m.lat / 1e7, m.lon / 1e7, m.relative_alt / 1000.0
            self._to_ground(v, bytes(m.get_msgbuf()))

    def _from_ground(self, v: _Vehicle, data: bytes) -> None:
        parser = getattr(v, "_gparser", None)
        if parser is None:
            parser = v._gparser = mavlink.MAVLink(None)  # type: ignore[attr-defined]
            parser.robust_parsing = True
        for m in parser.parse_buffer(data) or []:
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
