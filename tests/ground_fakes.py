"""Fakes for unit tests of the ground side: a clock, a transport, vehicles' messages, and a
link with a scripted team for the search loop. Nothing here sleeps or opens a socket."""

from __future__ import annotations

from contextlib import contextmanager
from dataclasses import dataclass, field
from typing import Any, Callable, Iterator

from coopsearch_dialect import Scan, mavlink
from mission_ctrl.geo import GeoGrid
from mission_ctrl.link import GroundLink
from mission_ctrl.link.command import CommandTx
from mission_ctrl.link.heartbeat import VehicleState
from mission_ctrl.link.liveness import LivenessPolicy
from mission_ctrl.link.transport import GCS_SYSID, LinkCounters

AUTOPILOT = mavlink.MAV_COMP_ID_AUTOPILOT1
SENSOR = mavlink.MAV_COMP_ID_ONBOARD_COMPUTER


class FakeClock:
    """A clock that moves only when told to."""

    def __init__(self, now: float = 100.0) -> None:
        self.now = now

    def __call__(self) -> float:
        return self.now

    def advance(self, dt: float) -> float:
        self.now += dt
        return self.now


# -- messages as they come from a vehicle ----------------------------------------------------
def from_vehicle(msg: Any, sysid: int, compid: int = AUTOPILOT) -> Any:
    """``msg`` packed by system ``sysid``/``compid`` and parsed back, as the link receives it."""
    buf = msg.pack(mavlink.MAVLink(None, srcSystem=sysid, srcComponent=compid))
    parsed = mavlink.MAVLink(None).parse_buffer(buf)
    assert parsed is not None and len(parsed) == 1
    return parsed[0]


def heartbeat(sysid: int, status: int = mavlink.MAV_STATE_ACTIVE, compid: int = AUTOPILOT,
              vtype: int = mavlink.MAV_TYPE_QUADROTOR) -> Any:
    return from_vehicle(mavlink.MAVLink_heartbeat_message(
        vtype, mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA,
        mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 4, status, 3), sysid, compid)


def command_ack(sysid: int, command: int, result: int = mavlink.MAV_RESULT_ACCEPTED,
                target: int = GCS_SYSID) -> Any:
    return from_vehicle(mavlink.MAVLink_command_ack_message(
        command, result, 0, 0, target, mavlink.MAV_COMP_ID_MISSIONPLANNER), sysid)


def scan_message(sysid: int, seq: int, step: int, cell: tuple[int, int], detection: int = 0,
                 session: int = 7, compid: int = SENSOR) -> Any:
    return from_vehicle(mavlink.MAVLink_coopsearch_scan_message(
        session, seq, 1_000_000 * step, step, cell[0], cell[1], 470000000, 80000000, 50.0,
        0.9 if detection else 0.1, detection), sysid, compid)


# -- a transport in memory -------------------------------------------------------------------
class FakeTransport:
    """What GroundLink uses of a Transport: ``inbox`` is returned by the next receive, which
    moves the clock on by its timeout instead of waiting; ``sent`` is every (msg, sysid)."""

    def __init__(self, clock: FakeClock, endpoints: list) -> None:
        self.clock = clock
        self.endpoints = endpoints
        self.counters = LinkCounters()
        self.inbox: list[Any] = []
        self.sent: list[tuple[Any, int | None]] = []
        self.closed = False

    def receive(self, timeout: float) -> list[Any]:
        self.clock.advance(max(timeout, 0.0))
        out, self.inbox = self.inbox, []
        self.counters.received += len(out)
        return out

    def send(self, msg: Any, sysid: int | None = None) -> bool:
        self.sent.append((msg, sysid))
        self.counters.sent += 1
        return True

    def close(self) -> None:
        self.closed = True

    def sent_of(self, kind: str, sysid: int | None = None) -> list[Any]:
        return [m for m, s in self.sent if m.get_type() == kind and (sysid is None or s == sysid)]


class RecordingLink:
    """What a transaction needs of a link, and no more: keeps what it sent."""

    sysid = GCS_SYSID
    vehicles: dict = {}

    def __init__(self) -> None:
        self.sent: list = []

    def send(self, msg: Any, sysid: int | None = None) -> bool:
        self.sent.append(msg)
        return True


@contextmanager
def fake_link(team=(1,), clock: FakeClock | None = None, **kw) -> Iterator[tuple[GroundLink, FakeTransport]]:
    """A GroundLink on the fake clock whose transport is a FakeTransport (the real one's
    socket, opened on 127.0.0.1:0, is closed at once; the link is closed at the end)."""
    clock = clock or FakeClock()
    link = GroundLink(["udpin:127.0.0.1:0"], team=team, clock=clock, **kw)
    real = link.transport
    fake = FakeTransport(clock, real.endpoints)
    link.transport = fake
    real.close()
    try:
        yield link, fake
    finally:
        link.close()
        assert fake.closed


# -- a link with a scripted team, for the search loop ----------------------------------------
@dataclass
class Waypoint:
    sysid: int
    n: int  # 1 for the first waypoint the vehicle was sent
    at: float  # link clock when sent
    tx: CommandTx
    cell: tuple[int, int]  # where lat/lon fall on the grid


@dataclass
class FakeVehicle:
    sysid: int
    travel: float = 1.0  # s from a waypoint to its scan
    scans_until: int | None = None  # last step it reports (None: all)
    heartbeats: bool = True  # False: silent from the moment its scans stop
    outage: tuple[float, float] | None = None  # link clock [start, end): not heard at all
    waypoints: list[Waypoint] = field(default_factory=list)
    due: list[tuple[float, Scan]] = field(default_factory=list)


class FakeTeamLink:
    """The attributes SearchController uses of a GroundLink, with vehicles that fly each
    waypoint in ``travel`` s of the fake clock and report the scan of its cell (step n for
    their n-th waypoint). A vehicle stops scanning after ``scans_until``; with
    ``heartbeats=False`` it falls silent then and the liveness policy loses it, as
    GroundLink.pump does."""

    def __init__(self, geo: GeoGrid, vehicles: list[FakeVehicle], clock: FakeClock | None = None,
                 heartbeat_timeout: float = 3.0, targets=()) -> None:
        self.geo = geo
        self.targets = set(targets)  # cells whose scans detect
        self.clock = clock or FakeClock()
        self.liveness = LivenessPolicy(heartbeat_timeout=heartbeat_timeout)
        self.team = {v.sysid: v for v in vehicles}
        self.vehicles = {v.sysid: VehicleState(v.sysid) for v in vehicles}
        self.started: list[Any] = []
        self.waypoints: list[Waypoint] = []
        self.new_scans: list[Scan] = []
        self.delivered: list[tuple[float, Scan]] = []  # (clock, scan) of every scan taken
        self.extra: list[Scan] = []  # delivered as they are by the next pump
        self.pumps = 0
        self.on_pump: Callable[[FakeTeamLink], None] | None = None
        self._seq = 0
        for s in self.team:
            self._hear(s)

    def _hear(self, sysid: int) -> None:
        v = self.vehicles[sysid]
        if v.loss is not None and self.liveness.recovers(v.loss):
            v.loss = None
        v.heard, v.last_seen, v.last_heartbeat = True, self.clock(), self.clock()

    def scan(self, sysid: int, step: int, cell: tuple[int, int], detection: int = 0) -> Scan:
        self._seq += 1
        return Scan(sysid, SENSOR, 7, self._seq, 0, step, cell[0], cell[1], 0, 0, 50.0,
                    0.9 if detection else 0.1, detection)

    # what SearchController calls
    def start(self, tx: Any) -> Any:
        self.started.append(tx)
        if isinstance(tx, CommandTx) and tx.command == mavlink.MAV_CMD_DO_REPOSITION:
            fv = self.team[tx.sysid]
            x, y = self.geo.cell_of(tx.params[4], tx.params[5])
            wp = Waypoint(tx.sysid, len(fv.waypoints) + 1, self.clock(), tx, (int(x), int(y)))
            fv.waypoints.append(wp)
            self.waypoints.append(wp)
            if fv.scans_until is None or wp.n <= fv.scans_until:
                scan = self.scan(tx.sysid, wp.n, wp.cell, int(wp.cell in self.targets))
                fv.due.append((self.clock() + fv.travel, scan))
        tx.link = self
        tx.finish(mavlink.MAV_RESULT_ACCEPTED)
        return tx

    def run(self, txs, timeout: float):
        for tx in txs:
            self.start(tx)
        return list(txs)

    def pump(self, timeout: float = 0.02) -> list:
        self.pumps += 1
        now = self.clock.advance(timeout)
        if self.on_pump is not None:
            self.on_pump(self)
        for fv in self.team.values():
            if fv.outage is not None and fv.outage[0] <= now < fv.outage[1]:
                continue  # its link is down: nothing heard, its scans wait
            ready = [d for d in fv.due if d[0] <= now]
            fv.due = [d for d in fv.due if d[0] > now]
            self.new_scans += [s for _, s in ready]
            stopped = fv.scans_until is not None and len(fv.waypoints) > fv.scans_until
            if fv.heartbeats or not stopped:
                self._hear(fv.sysid)
        self.new_scans += self.extra
        self.extra = []
        for v in self.vehicles.values():
            if v.heard and v.loss is None:
                v.loss = self.liveness.silence(v.last_seen, now)
        return []

    def take_scans(self) -> list[Scan]:
        out, self.new_scans = self.new_scans, []
        self.delivered += [(self.clock(), s) for s in out]
        return out

    def waypoints_of(self, sysid: int) -> list[Waypoint]:
        return [w for w in self.waypoints if w.sysid == sysid]
