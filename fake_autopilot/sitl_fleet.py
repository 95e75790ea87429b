"""Fleets of real SITL vehicles behind the interface of :class:`fake_autopilot.testing.FakeFleet`.

The pytest plugin uses this module for ``--fake-autopilot sitl-px4`` and ``sitl-ardupilot``:
a test written against ``fake_vehicle`` / ``fake_fleet`` then talks to real PX4 or ArduCopter
SITL (started by :mod:`fake_autopilot.sitl`) instead of the fake simulator. The client under
test gets the vehicle's own link (``mavsdk_url``, ``pymavlink_url``); the fixture reads the
vehicle's ``state`` on a second MAVLink channel of the same SITL, so that what the test checks
comes from the simulator and not from the client under test: a
:class:`~fake_autopilot.sitl_monitor.Monitor` (ArduPilot's SERIAL1, PX4's GCS link), which the
client never sees.
"""

from __future__ import annotations

import math
import time
from typing import Any, Callable, Iterator

from pymavlink import mavutil

from fake_autopilot.sitl import HOME, SitlError, SitlVehicle, get_stack, start_sitl, stop_all
from fake_autopilot.sitl_monitor import MONITOR_SYSID, TRUTH, Monitor, mode_name, truth
from fake_autopilot.testing import VehicleState

mav = mavutil.mavlink
STACK_OF = {"sitl-px4": "px4", "sitl-ardupilot": "ardupilot"}  # plugin choice -> sitl.STACKS name
IN_AIR = (mav.MAV_LANDED_STATE_IN_AIR, mav.MAV_LANDED_STATE_TAKEOFF, mav.MAV_LANDED_STATE_LANDING)
SILENT_AFTER_S = 3.0  # wall seconds without a heartbeat after which a vehicle is not alive
EARTH_RADIUS_M = 6378137.0


class Unavailable(Exception):
    """Raised for what only the fake simulator has, or real SITL cannot give (a PX4 system id
    outside 1-10, one this process already runs); the plugin turns it into a skip."""


_RUNNING: set[tuple[str, int]] = set()  # (stack, instance) started by this process and not stopped


def _east_of(home: tuple[float, float, float], metres: float) -> tuple[float, float, float]:
    lat, lon, alt = home
    return (lat, lon + math.degrees(metres / (EARTH_RADIUS_M * math.cos(math.radians(lat)))), alt)


class SitlTestVehicle:
    """One real SITL instance with the interface of :class:`~fake_autopilot.testing.FakeVehicle`
    where real SITL can give it; ``vehicle`` (the fake simulator's object) raises
    :class:`Unavailable`. ``sitl`` is the running process (``.kill()``, ``.output()``)."""

    def __init__(self, fleet: "SitlFleet", sitl: SitlVehicle, monitor: Monitor) -> None:
        self.fleet, self.sitl, self.monitor = fleet, sitl, monitor

    @property
    def sysid(self) -> int:
        return self.sitl.sysid

    @property
    def autopilot(self) -> str:
        return self.fleet.stack

    @property
    def mavsdk_url(self) -> str:
        return self.sitl.mavsdk_url

    @property
    def pymavlink_url(self) -> str:
        return self.sitl.pymavlink_url

    @property
    def port(self) -> int:
        """The UDP port on 127.0.0.1 the vehicle sends to and the client listens on."""
        return int(self.sitl.connect.rsplit(":", 1)[1])

    @property
    def vehicle(self) -> Any:
        raise Unavailable("needs the fake simulator: fake_vehicle.vehicle is its own object (kill, "
                          f"sensor, stats); real {self.fleet.stack} SITL has none (its process is .sitl)")

    @property
    def state(self) -> VehicleState:
        """The newest reports of the SITL's second channel, as a frozen snapshot: position,
        altitude, heading and speed are the simulator's own (SIM_STATE, HIL_STATE_QUATERNION);
        ``alt`` and ``north``/``east`` are measured from where it stood at boot; ``time`` is the
        autopilot's simulated boot time; ``armed``, ``mode``, ``airborne`` (its land detector)
        and ``mission_seq`` are what the autopilot reports, as the simulator knows no modes."""
        got, heard = self.monitor.snapshot()
        now = time.monotonic()
        t = truth(self.fleet.stack, got[TRUTH[self.fleet.stack]])
        start = truth(self.fleet.stack, got["START"])
        hb, ext, cur = got["HEARTBEAT"], got.get("EXTENDED_SYS_STATE"), got.get("MISSION_CURRENT")
        north = math.radians(t["lat"] - start["lat"]) * EARTH_RADIUS_M
        east = math.radians(t["lon"] - start["lon"]) * EARTH_RADIUS_M * math.cos(math.radians(start["lat"]))
        alive = self.sitl.alive and now - heard.get("HEARTBEAT", -math.inf) < SILENT_AFTER_S
        return VehicleState(
            sysid=self.sysid, time=got["SYSTEM_TIME"].time_boot_ms / 1000.0, lat=t["lat"], lon=t["lon"],
            alt=t["alt_amsl"] - start["alt_amsl"], alt_amsl=t["alt_amsl"], north=north, east=east,
            heading_deg=t["heading"], speed=math.hypot(t["vn"], t["ve"]),
            armed=bool(hb.base_mode & mav.MAV_MODE_FLAG_SAFETY_ARMED),
            airborne=ext is not None and ext.landed_state in IN_AIR,
            mode=mode_name(self.fleet.stack, hb.custom_mode), alive=alive,
            mission_seq=cur.seq if cur is not None else 0)

    def step(self, seconds: float) -> None:
        """Wait until ``seconds`` of simulated time have passed (see :meth:`SitlFleet.step`)."""
        self.fleet.step(seconds)

    def wait_until(self, cond: Callable[[], Any], timeout: float = 10.0, what: str = "", **kw: Any) -> Any:
        """See :meth:`SitlFleet.wait_until`."""
        return self.fleet.wait_until(cond, timeout=timeout, what=what, **kw)

    def __repr__(self) -> str:
        return f"<SitlTestVehicle sysid={self.sysid} {self.autopilot} SITL {self.pymavlink_url}>"


class SitlFleet:
    """Real SITL instances of one stack, with the interface of
    :class:`~fake_autopilot.testing.FakeFleet` where SITL can give it. Always free-running at
    the SITL's own ``speedup``; no lockstep, no fault injection, no ``swarm``."""

    lockstep = False

    def __init__(self, stack: str, speedup: float = 10.0, home: tuple[float, float, float] = HOME,
                 params: dict[str, float] | None = None, ready_timeout: float = 90.0) -> None:
        self.stack = get_stack(stack).name
        self.speedup = float(speedup)
        self.home = home
        self.params = dict(params or {})
        self.ready_timeout = ready_timeout
        self.vehicles: list[SitlTestVehicle] = []
        self._started: list[SitlVehicle] = []
        self._monitors: list[Monitor] = []

    @property
    def sysids(self) -> list[int]:
        return [v.sysid for v in self.vehicles]

    @property
    def swarm(self) -> Any:
        raise Unavailable(f"needs the fake simulator: fleet.swarm is the fake's clock and I/O; "
                          f"real {self.stack} SITL has none")

    def add_many(self, count: int, first_sysid: int = 1, spacing_m: float = 0.0,
                 home: tuple[float, float, float] | None = None) -> list[SitlTestVehicle]:
        """Start ``count`` instances (system ids ``first_sysid``..; PX4 on the instances that
        give those ids), homes ``spacing_m`` apart eastwards, and wait until each is ready:
        heartbeat, simulator truth and a home position (it has a position to arm with)."""
        home = home or self.home
        if self.stack == "px4":
            instances = [first_sysid - 1 + k for k in range(count)]
            if instances and not (instances[0] >= 0 and instances[-1] <= 9):
                raise Unavailable(f"PX4 SITL has system ids 1-10 only (instance + 1); asked for "
                                  f"{first_sysid}-{first_sysid + count - 1}")
            mine = [i + 1 for i in instances if ("px4", i) in _RUNNING]
            if mine:
                raise Unavailable(f"PX4 SITL system id {mine[0]} is running already in this test: "
                                  f"a PX4 instance's id is its instance number + 1, so two cannot share it")
        else:
            instances = None
        out = []
        for k in range(count):  # one at a time: each its own home
            sysid = first_sysid + k
            vs = start_sitl(self.stack, 1, sysid, home=_east_of(home, spacing_m * k), speedup=self.speedup,
                            params=self.params if self.stack == "px4" else None,
                            instances=None if instances is None else [instances[k]])
            self._started.extend(vs)
            _RUNNING.update((self.stack, v.instance) for v in vs)
            mon = Monitor(self.stack, vs[0])
            self._monitors.append(mon)
            handle = SitlTestVehicle(self, vs[0], mon)
            self.vehicles.append(handle)
            out.append(handle)
        for v in out:
            self._wait_ready(v)
            if self.stack == "ardupilot":
                for name, value in self.params.items():
                    self._set_param(v, name, value)
        return out

    def add(self, sysid: int | None = None) -> SitlTestVehicle:
        """One more instance (the next system id unless given)."""
        if sysid is None:
            sysid = max(self.sysids, default=0) + 1
        return self.add_many(1, first_sysid=sysid)[0]

    def _wait_ready(self, v: SitlTestVehicle) -> None:
        deadline = time.monotonic() + self.ready_timeout
        while not v.monitor.ready():
            if not v.sitl.alive:
                raise SitlError(f"{self.stack} SITL instance {v.sitl.instance} exited: {v.sitl.output()}")
            if time.monotonic() > deadline:
                got, _ = v.monitor.snapshot()
                raise SitlError(f"{self.stack} SITL instance {v.sitl.instance} not ready within "
                                f"{self.ready_timeout:g} s (heard {sorted(got)})")
            time.sleep(0.05)

    def _set_param(self, v: SitlTestVehicle, name: str, value: float, timeout: float = 10.0) -> None:
        """PARAM_SET on the monitor's channel until the autopilot echoes the value."""
        deadline = time.monotonic() + timeout
        while True:
            with v.monitor.lock:
                v.monitor.latest.pop("PARAM_VALUE", None)
                v.monitor.conn.mav.param_set_send(v.sysid, 1, name.encode(), float(value),
                                                  mav.MAV_PARAM_TYPE_REAL32)
            end = min(deadline, time.monotonic() + 1.0)
            while time.monotonic() < end:
                got, _ = v.monitor.snapshot()
                pv = got.get("PARAM_VALUE")
                if pv is not None and pv.param_id == name and math.isclose(pv.param_value, value, abs_tol=1e-6):
                    return
                time.sleep(0.02)
            if time.monotonic() >= deadline:
                raise SitlError(f"{self.stack} SITL sysid {v.sysid} did not set {name} = {value:g}")

    def start(self) -> "SitlFleet":
        return self

    def stop(self) -> None:
        """Close every monitor and stop every instance (SIGTERM, then SIGKILL). Idempotent."""
        for m in self._monitors:
            m.close()
        stop_all(self._started)
        _RUNNING.difference_update((self.stack, v.instance) for v in self._started)
        self._monitors, self._started = [], []

    def __enter__(self) -> "SitlFleet":
        return self

    def __exit__(self, *exc: Any) -> None:
        self.stop()

    def __len__(self) -> int:
        return len(self.vehicles)

    def __iter__(self) -> Iterator[SitlTestVehicle]:
        return iter(list(self.vehicles))

    def __getitem__(self, i: int) -> SitlTestVehicle:
        return self.vehicles[i]

    def vehicle(self, sysid: int) -> SitlTestVehicle:
        for v in self.vehicles:
            if v.sysid == sysid:
                return v
        raise KeyError(sysid)

    def step(self, seconds: float, dt: float = 0.1) -> None:
        """Wait until every vehicle's simulated clock has advanced ``seconds`` (at most twice
        the expected wall time plus 10 s); SITL's clock cannot be moved from outside."""
        targets = [(v, v.state.time + seconds) for v in self.vehicles]
        limit = 2 * seconds / self.speedup + 10.0
        self.wait_until(lambda: all(v.state.time >= t for v, t in targets), timeout=limit,
                        what=f"{seconds:g} simulated s")

    def wait_until(self, cond: Callable[[], Any], timeout: float = 10.0, what: str = "",
                   poll: float = 0.02, step: float | None = None) -> Any:
        """Call ``cond`` every ``poll`` wall seconds until it returns something true, and return
        that; TimeoutError after ``timeout`` wall seconds. ``step`` is accepted for the fake's
        signature and ignored: SITL runs on by itself."""
        end = time.monotonic() + timeout
        while True:
            got = cond()
            if got:
                return got
            if time.monotonic() >= end:
                raise TimeoutError(f"timed out after {timeout:g} s waiting for {what or cond}")
            time.sleep(poll)


def start_fleet(choice: str, n: int, *, speedup: float, first_sysid: int = 1, spacing_m: float = 0.0,
                home: tuple[float, float, float] = HOME, params: dict[str, float] | None = None) -> SitlFleet:
    """A started, ready fleet of ``n`` SITL vehicles for a plugin choice (``sitl-px4``);
    everything is stopped again if any of it fails."""
    fleet = SitlFleet(STACK_OF[choice], speedup=speedup, home=home, params=params)
    try:
        fleet.add_many(n, first_sysid=first_sysid, spacing_m=spacing_m)
    except BaseException:
        fleet.stop()
        raise
    return fleet


__all__ = ["STACK_OF", "MONITOR_SYSID", "SitlFleet", "SitlTestVehicle", "Monitor", "Unavailable", "mode_name",
           "start_fleet"]
