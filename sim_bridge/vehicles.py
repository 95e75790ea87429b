"""Where a closed loop's vehicles come from: one interface, two sources.

A vehicle source gives the ground side its vehicles' system ids and plays the world
for them (through the world contract, :class:`~sim_bridge.world.SimWorld`):

- :class:`BuiltInVehicles`: fake autopilots in this process, one loopback UDP port each,
  homes on the start cells, advanced by a clock policy (:class:`Lockstep` or
  :class:`FreeRunning` at X times real time);
- :class:`ExternalVehicles`: autopilots at ``--connect`` endpoints (SITL, real
  vehicles, ``fake-autopilot`` processes), relayed by :class:`~.external.ExternalBridge`;
  they keep their own clocks, so such a run is free-running.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from fake_autopilot.link import FaultConfig
from fake_autopilot.swarm import Swarm
from fake_autopilot.vehicle import VehicleConfig
from mission_ctrl.link import LinkError
from mission_ctrl.search.fleet import start_states

from .external import ExternalBridge
from .free_running import FreeWorld
from .lockstep import LockstepWorld
from .scenario import Scenario
from .vehicle_world import (LOCKSTEP_HEARTBEAT_S, LOCKSTEP_STREAM_SCALE, SETUP_SPEEDUP,
                            first_cells_of)
from .world import SimWorld


@dataclass(frozen=True)
class Lockstep:
    """The world waits for the planner at every step: deterministic, equal to direct."""

    name = "lockstep"
    strict = True
    stream_scale = LOCKSTEP_STREAM_SCALE  # a fast clock must not flood the ground
    heartbeat_min_wall_s = LOCKSTEP_HEARTBEAT_S

    def swarm(self) -> Swarm:
        return Swarm(lockstep=True)

    def world(self, swarm: Swarm, vehicles: list, s: Scenario, sim: SimWorld, opts: Any):
        return LockstepWorld(swarm, vehicles, s, s.geo(), sim, opts.wait_timeout)

    def start(self, swarm: Swarm, world: Any) -> None:
        swarm.start()
        world.thread.start()

    def stop(self, swarm: Swarm, world: Any) -> None:
        world.thread.join(5.0)
        swarm.stop()


@dataclass(frozen=True)
class FreeRunning:
    """The vehicles fly continuously at ``speedup`` times real time."""

    speedup: float = 10.0
    strict = False
    heartbeat_min_wall_s = 0.0

    @property
    def name(self) -> str:
        return f"free-running x{self.speedup:g}"

    @property
    def stream_scale(self) -> float:
        return min(1.0, 10.0 / self.speedup)

    def swarm(self) -> Swarm:
        return Swarm(lockstep=False, speedup=self.speedup)

    def world(self, swarm: Swarm, vehicles: list, s: Scenario, sim: SimWorld, opts: Any):
        world = FreeWorld(vehicles, s, s.geo(), sim, first_cells_of(s))
        if self.speedup > SETUP_SPEEDUP:  # arming and takeoff at a pace the ground can follow
            world.speedup, swarm.speedup = self.speedup, SETUP_SPEEDUP
        swarm.on_tick(world)
        return world

    def start(self, swarm: Swarm, world: Any) -> None:
        swarm.start()

    def stop(self, swarm: Swarm, world: Any) -> None:
        swarm.stop()


class BuiltInVehicles:
    """Fake autopilots in this process, flown by a clock policy."""

    def __init__(self, s: Scenario, sim: SimWorld, seed: int, opts: Any,
                 clock: Lockstep | FreeRunning) -> None:
        self.s, self.sim, self.seed, self.opts, self.clock = s, sim, seed, opts, clock
        self.sysids = list(range(1, s.search.N + 1))
        self.strict, self.stream_scale, self.clock_name = clock.strict, clock.stream_scale, clock.name
        self.slow_search_telemetry = True
        # on loopback a lost message is known lost after a few latencies
        self.retry_s = opts.retry_s or min(0.3, 4 * opts.latency_ms / 1000 + 0.05)
        self.swarm = clock.swarm()
        self.world = None

    def _config(self, i: int, sysid: int, start: int, port: int) -> VehicleConfig:
        o, geo = self.opts, self.s.geo()
        x, y, heading = self.s.search.grid().decode(int(start))
        lat, lon = geo.cell_center(x, y)
        faults = FaultConfig(loss_out=o.loss, loss_in=o.loss, latency_ms=o.latency_ms,
                             seed=self.seed * 1000 + i,
                             outages=tuple(o.outages.get(i, ())) + (
                                 ((o.silence[i], 1e12),) if i in o.silence else ()))
        return VehicleConfig(
            sysid=sysid, autopilot=o.autopilot, vehicle=o.vehicle,
            endpoint=f"udpout:127.0.0.1:{port}", home=(float(lat), float(lon), geo.alt0),
            heading_deg=float(geo.yaw(heading)), scan_retry_s=self.retry_s,
            scan_retry_max_s=max(self.retry_s, min(0.5, 4 * self.retry_s)),
            heartbeat_min_wall_s=self.clock.heartbeat_min_wall_s, faults=faults,
            signing_key=o.signing_key)

    def start(self, ports: list[int]) -> None:
        starts = start_states(self.s.search.grid(), self.s.search.N)
        vehicles = [self.swarm.add(self._config(i, sysid, starts[i], ports[i]))
                    for i, sysid in enumerate(self.sysids)]
        self.world = self.clock.world(self.swarm, vehicles, self.s, self.sim, self.opts)
        self.clock.start(self.swarm, self.world)

    def stop(self) -> None:
        if self.world is None:
            self.swarm.stop()
            return
        self.world.stop.set()
        self.clock.stop(self.swarm, self.world)

    @property
    def error(self) -> str | None:
        return None if self.world is None else self.world.state.error

    def summary(self) -> dict[str, Any]:
        st = self.world.state if self.world is not None else None
        eff = self.world.effective_speedup() if isinstance(self.world, FreeWorld) else None
        return {"effective_speedup": eff,
                "world": {"scans": st.scans if st else 0, "kills": st.kills if st else [],
                          "left_behind": st.abandoned if st else []}}


class ExternalVehicles:
    """Autopilots at ``connect`` endpoints, relayed to the ground with the world attached."""

    strict = False
    stream_scale = 1.0
    clock_name = "external"
    slow_search_telemetry = False  # the bridge watches positions to make the scans
    error = None

    def __init__(self, connect: tuple[str, ...], opts: Any) -> None:
        """Opens the endpoints and hears the team (LinkError if it cannot)."""
        self.retry_s = opts.retry_s or 0.3  # an external link may be slower than loopback
        self.bridge = ExternalBridge(list(connect), signing_key=opts.signing_key)
        try:
            self.sysids = self.bridge.sysids(timeout=15.0, count=opts.vehicles)
        except LinkError:
            self.bridge.close()
            raise

    def attach(self, s: Scenario, sim: SimWorld) -> None:
        """The world of the run, for a scenario with N = len(self.sysids)."""
        self.bridge.attach(s, s.geo(), sim, first_cells_of(s))

    def start(self, ports: list[int]) -> None:
        self.bridge.start(ports)

    def stop(self) -> None:
        self.bridge.close()

    def summary(self) -> dict[str, Any]:
        return {"effective_speedup": None,
                "world": {"scans": self.bridge.scans, "kills": self.bridge.kills,
                          "foreign_frames": self.bridge.foreign}}


def open_vehicles(s: Scenario, seed: int, opts: Any) -> tuple[Scenario, SimWorld, Any]:
    """The run's scenario, world and vehicles: the autopilots heard at ``opts.connect``
    (N: their number; LinkError if none answers) or built-in fake ones."""
    if opts.connect:
        source = ExternalVehicles(opts.connect, opts)
        s = s.with_values(N=len(source.sysids))
        sim = SimWorld(s, seed)
        source.attach(s, sim)
        return s, sim, source
    sim = SimWorld(s, seed)
    return s, sim, BuiltInVehicles(s, sim, seed, opts, opts.clock())
