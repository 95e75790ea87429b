"""The free-running world: the built-in swarm flies on, each vehicle scans on arrival."""

from __future__ import annotations

import threading
import time

from fake_autopilot.swarm import Swarm
from fake_autopilot.vehicle import Vehicle
from mission_ctrl.geo import GeoGrid

from .scenario import Scenario
from .vehicle_world import WorldState, at_target
from .world import SimWorld


class FreeWorld:
    """The world of a free-running swarm: a tick callback, one vehicle at a time.

    A vehicle scans each time it reaches a new waypoint (its k-th scan is step k); the
    threat's draw is made then and carried out as soon as the ground has acknowledged
    that scan, so no scan is lost with the vehicle.
    """

    def __init__(self, vehicles: list[Vehicle], s: Scenario, geo: GeoGrid,
                 world: SimWorld, first_cells) -> None:
        self.vehicles, self.s, self.geo = vehicles, s, geo
        self.world = world
        self.first_cells = first_cells
        self.radius = geo.cell_size / 4
        self.state = WorldState()
        self.stop = threading.Event()
        N = len(vehicles)
        self.step = [0] * N  # scans made by each vehicle
        self.last_target: list = [None] * N
        self.doom: dict[int, str] = {}  # vehicle -> reason, once its last scan is acked
        self.speedup: float | None = None  # the run's speedup, restored once all are airborne
        self.first_scan: tuple[float, float] | None = None  # (sim, wall) time
        self.last_scan: tuple[float, float] | None = None

    def effective_speedup(self) -> float | None:
        """Simulated seconds per wall second between the first and the last scan."""
        if not self.first_scan or not self.last_scan or self.last_scan[1] <= self.first_scan[1]:
            return None
        return (self.last_scan[0] - self.first_scan[0]) / (self.last_scan[1] - self.first_scan[1])

    def __call__(self, swarm: Swarm, dt: float) -> None:
        s = self.s
        if self.speedup is not None and all(v.airborne or not v.alive for v in self.vehicles):
            swarm.speedup, self.speedup = self.speedup, None  # takeoff done: full speed
        for i, v in enumerate(self.vehicles):
            if not v.alive:
                continue
            if i in self.doom:
                if v.sensor.unacked == 0:
                    v.kill(self.doom.pop(i))
                continue
            if self.step[i] > s.search.T_f or not at_target(v, self.radius):
                continue
            tgt = v.navigator.guided
            if tgt == self.last_target[i]:
                continue
            x, y = (int(a) for a in self.geo.cell_of(*v.latlon()))
            if self.step[i] == 0 and (x, y) != tuple(self.first_cells[i]):
                continue  # not yet in the search: flying to the start
            self.last_target[i] = tgt
            k = self.step[i] = self.step[i] + 1
            c = y * s.search.Lx + x
            b, killed = self.world.on_arrival(i, c, k)
            v.sensor.report(x, y, int(b), step=k)
            self.state.scans += 1
            self.state.step = max(self.state.step, k)
            mark = (swarm.sim_time, time.monotonic())
            self.first_scan = self.first_scan or mark
            self.last_scan = mark
            if k <= s.search.T_f and killed:
                self.doom[i] = f"shot down over cell ({x}, {y})"
                self.state.kills.append((k, i, f"cell ({x}, {y})"))
