"""Test helpers: a pymavlink ground station that steps a lockstep swarm while it waits, fleets
of simulated vehicles on free ports for a MAVLink client under test, and waits on conditions.

Used by the project's tests and by the pytest plugin (:mod:`fake_autopilot.pytest_plugin`);
handy in scripts that drive the simulated vehicles too.
"""

from __future__ import annotations

import math
import socket
import time
from dataclasses import dataclass, replace
from typing import Any, Callable, Iterator

import coopsearch_dialect as cd
from coopsearch_dialect import mavlink as mav
from fake_autopilot import FaultConfig, Swarm, Vehicle, VehicleConfig
from fake_autopilot.kinematics import Geo

NAN = math.nan


def free_udp_port() -> int:
    """A UDP port on 127.0.0.1 that was free a moment ago."""
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    return port


def wait_until(cond: Callable[[], Any], timeout: float = 10.0, what: str = "", poll: float = 0.02) -> Any:
    """The first true value of ``cond()``, called every ``poll`` s; AssertionError after ``timeout`` s."""
    end = time.monotonic() + timeout
    while True:
        got = cond()
        if got:
            return got
        assert time.monotonic() < end, f"timed out after {timeout:g} s waiting for {what or cond}"
        time.sleep(poll)


def holds_for(cond: Callable[[], Any], seconds: float, what: str = "", clock: Callable[[], float] = time.monotonic,
              step: Callable[[], None] | None = None, poll: float = 0.02, timeout: float = 30.0) -> None:
    """Assert ``cond()`` stays true until ``clock`` has advanced ``seconds`` (``step()`` between checks)."""
    start = clock()
    end, wall_end = start + seconds, time.monotonic() + timeout
    while True:
        now = clock()
        assert cond(), f"no longer true after {now - start:g} of {seconds:g} s: {what or cond}"
        if now >= end:
            return
        assert time.monotonic() < wall_end, f"the clock did not advance {seconds:g} s within {timeout:g} s"
        if step is not None:
            step()
        time.sleep(poll)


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


@dataclass(frozen=True)
class VehicleState:
    """The simulator's true state of one vehicle at one instant (not what its telemetry says)."""

    sysid: int
    time: float  # simulated seconds since the vehicle started
    lat: float
    lon: float
    alt: float  # above home, m
    alt_amsl: float
    north: float  # m from home
    east: float
    heading_deg: float
    speed: float  # m/s, horizontal
    armed: bool
    airborne: bool
    mode: str  # the flavour's mode name, e.g. "HOLD" (PX4) or "GUIDED" (ArduPilot)
    alive: bool
    mission_seq: int


class FakeVehicle:
    """One simulated vehicle of a :class:`FakeFleet`, sending to its own port on 127.0.0.1.

    The client under test listens on that port: ``mavsdk_url`` for ``Mavsdk.add_any_connection``,
    ``pymavlink_url`` for ``mavutil.mavlink_connection`` (one client per vehicle at a time).
    """

    def __init__(self, fleet: "FakeFleet", vehicle: Vehicle, port: int) -> None:
        self.fleet = fleet
        self.vehicle = vehicle  # the simulator object itself, for faults, kills and the like
        self.port = port

    @property
    def sysid(self) -> int:
        return self.vehicle.sysid

    @property
    def autopilot(self) -> str:
        return self.vehicle.config.autopilot

    @property
    def mavsdk_url(self) -> str:
        return f"udpin://127.0.0.1:{self.port}"

    @property
    def pymavlink_url(self) -> str:
        return f"udpin:127.0.0.1:{self.port}"

    @property
    def state(self) -> VehicleState:
        """A consistent snapshot of the true state, taken under the swarm lock."""
        v = self.vehicle
        with self.fleet.swarm.lock:
            s = v.snapshot()
            alt_amsl = v.geo.alt0 + v.state.up
        return VehicleState(sysid=s["sysid"], time=s["time"], lat=s["lat"], lon=s["lon"], alt=s["alt"],
                            alt_amsl=alt_amsl, north=s["north"], east=s["east"], heading_deg=s["heading_deg"],
                            speed=s["speed"], armed=s["armed"], airborne=s["airborne"], mode=s["mode"],
                            alive=s["alive"], mission_seq=s["mission_seq"])

    def step(self, seconds: float) -> None:
        """Let ``seconds`` of simulated time pass for the whole fleet (see :meth:`FakeFleet.step`)."""
        self.fleet.step(seconds)

    def wait_until(self, cond: Callable[[], Any], timeout: float = 10.0, what: str = "", **kw: Any) -> Any:
        """See :meth:`FakeFleet.wait_until`."""
        return self.fleet.wait_until(cond, timeout=timeout, what=what, **kw)

    def __repr__(self) -> str:
        return f"<FakeVehicle sysid={self.sysid} {self.autopilot} {self.pymavlink_url}>"


class FakeFleet:
    """Simulated vehicles sharing one clock (a :class:`~fake_autopilot.Swarm`), each on a free port.

    ``lockstep=True``: simulated time moves only in :meth:`step` (and :meth:`wait_until`);
    otherwise it runs at ``speedup`` times wall-clock time. Links are served all the time.
    """

    def __init__(self, autopilot: str = "px4", speedup: float = 10.0, lockstep: bool = False,
                 faults: FaultConfig | None = None, **config: Any) -> None:
        self.autopilot = autopilot
        self.faults = faults or FaultConfig()
        self.config = config  # more VehicleConfig fields for every vehicle
        self.swarm = Swarm(lockstep=lockstep, speedup=speedup)
        self.vehicles: list[FakeVehicle] = []

    @property
    def lockstep(self) -> bool:
        return self.swarm.lockstep

    @property
    def speedup(self) -> float:
        return self.swarm.speedup

    @property
    def sysids(self) -> list[int]:
        return [v.sysid for v in self.vehicles]

    def add(self, sysid: int | None = None, **config: Any) -> FakeVehicle:
        """One more vehicle (next free sysid unless given) on a port of its own; keyword
        arguments are VehicleConfig fields and override the fleet's."""
        taken = {v.port for v in self.vehicles}
        port = free_udp_port()
        while port in taken:
            port = free_udp_port()
        if sysid is None:
            sysid = max(self.sysids, default=0) + 1
        fields = {"autopilot": self.autopilot, "faults": self.faults, **self.config, **config}
        v = self.swarm.add(VehicleConfig(sysid=sysid, endpoint=f"udpout:127.0.0.1:{port}", **fields))
        handle = FakeVehicle(self, v, port)
        self.vehicles.append(handle)
        return handle

    def add_many(self, count: int, first_sysid: int = 1, spacing_m: float = 0.0, seed: int | None = None,
                 **config: Any) -> list[FakeVehicle]:
        """``count`` vehicles, sysids ``first_sysid``.., homes ``spacing_m`` apart (east); with a
        fault ``seed``, vehicle i draws its faults from seed + i."""
        lat, lon, alt = config.pop("home", self.config.get("home", VehicleConfig().home))
        faults = config.pop("faults", self.faults)
        out = []
        for i in range(count):
            home = (*Geo(lat, lon, alt).to_latlon(0.0, spacing_m * i), alt)
            f = faults if seed is None else replace(faults, seed=seed + i)
            out.append(self.add(first_sysid + i, home=home, faults=f, **config))
        return out

    def start(self) -> "FakeFleet":
        self.swarm.start()
        return self

    def stop(self) -> None:
        """Stop the I/O thread and close every socket. Idempotent."""
        self.swarm.stop()

    def __enter__(self) -> "FakeFleet":
        return self.start()

    def __exit__(self, *exc: Any) -> None:
        self.stop()

    def __len__(self) -> int:
        return len(self.vehicles)

    def __iter__(self) -> Iterator[FakeVehicle]:
        return iter(list(self.vehicles))

    def __getitem__(self, i: int) -> FakeVehicle:
        return self.vehicles[i]

    def vehicle(self, sysid: int) -> FakeVehicle:
        for v in self.vehicles:
            if v.sysid == sysid:
                return v
        raise KeyError(sysid)

    def _check(self) -> None:
        if self.swarm.error is not None:
            raise RuntimeError("the simulator's I/O thread failed") from self.swarm.error

    def step(self, seconds: float, dt: float = 0.1) -> None:
        """Let ``seconds`` of simulated time pass: in lockstep, advance the clock now; when
        free-running, wait (at most twice the expected wall time plus 5 s) until it has."""
        self._check()
        if self.lockstep:
            self.swarm.run_for(seconds, dt)
            return
        target = self.swarm.sim_time + seconds
        with self.swarm.served:
            ok = self.swarm.served.wait_for(lambda: self.swarm.sim_time >= target or self.swarm.error is not None,
                                            timeout=2 * seconds / self.speedup + 5.0)
        self._check()
        if not ok:
            raise TimeoutError(f"simulated clock stuck at {self.swarm.sim_time:.1f} s, waiting for {target:.1f} s")

    def wait_until(self, cond: Callable[[], Any], timeout: float = 10.0, what: str = "",
                   poll: float = 0.02, step: float | None = None) -> Any:
        """Call ``cond`` every ``poll`` wall seconds until it returns something true, and return
        that; a lockstep fleet is stepped ``step`` simulated seconds between calls (default
        ``poll * speedup``: the pace it would keep free-running). TimeoutError after
        ``timeout`` wall seconds."""
        step = poll * self.speedup if step is None else step
        end = time.monotonic() + timeout
        while True:
            got = cond()
            if got:
                return got
            self._check()
            if time.monotonic() >= end:
                raise TimeoutError(f"timed out after {timeout:g} s waiting for {what or cond}")
            if self.lockstep:
                self.swarm.step(step)
            time.sleep(poll)


__all__ = ["Ground", "free_udp_port", "wait_until", "holds_for", "fly_up", "item", "upload", "download", "NAN",
           "VehicleState", "FakeVehicle", "FakeFleet"]
