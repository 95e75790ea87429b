"""The lockstep world: the built-in swarm advanced between the search's step boundaries.

At boundary k every live vehicle is over its k-th cell: each reports its scan (the world
contract's reading) and the world waits until the ground acknowledged it; then the
threats act (a shot-down vehicle sends its last heartbeat and falls silent); then the
world waits until every survivor holds its next waypoint, and flies them all there.
Results are deterministic and equal to the direct run of the same seed.
"""

from __future__ import annotations

import math
import threading
import time
from typing import Callable

import numpy as np

from fake_autopilot import flavours as fl
from fake_autopilot.swarm import Swarm
from fake_autopilot.vehicle import Vehicle
from mission_ctrl.geo import GeoGrid
from mission_ctrl.link.liveness import SILENCE_GRACE

from .scenario import Scenario
from .vehicle_world import (CLIMB_SPEEDUP, DT, SETUP_SPEEDUP, WAIT_POLL, WorldError, WorldState,
                            at_target, first_cells_of)
from .world import SimWorld


class LockstepWorld:
    """Drives a lockstep swarm through the search's step boundaries (its own thread)."""

    def __init__(self, swarm: Swarm, vehicles: list[Vehicle], s: Scenario,
                 geo: GeoGrid, world: SimWorld, wait_timeout: float = 90.0,
                 grace: float = SILENCE_GRACE) -> None:
        self.swarm, self.vehicles, self.s, self.geo = swarm, vehicles, s, geo
        self.world = world
        self.wait_timeout = wait_timeout  # s without any answer: the ground is gone
        self.grace = grace  # s of link outage the ground waits out (its silence grace)
        self.state = WorldState()
        self.stop = threading.Event()
        self.radius = geo.cell_size / 4
        self.gone: set[int] = set()  # vehicles that left the search alive (retired)
        self.first_cells = first_cells_of(s)
        self.thread = threading.Thread(target=self._main, name="world", daemon=True)

    # -- vehicle views (lock held) ---------------------------------------------------------
    def _live(self) -> list[int]:
        return [i for i, v in enumerate(self.vehicles) if v.alive and i not in self.gone]

    def _target(self, v: Vehicle):
        return v.navigator.guided

    def _arrived(self, v: Vehicle) -> bool:
        return at_target(v, self.radius)

    def _over(self, v: Vehicle, cell: tuple[int, int]) -> bool:
        lat, lon = v.latlon()
        gx, gy = self.geo.latlon_to_grid(lat, lon)
        cx, cy = (cell[0] + 0.5) * self.geo.cell_size, (cell[1] + 0.5) * self.geo.cell_size
        return (math.hypot(float(gx) - cx, float(gy) - cy) <= self.radius
                and abs(v.state.up - self.geo.altitude) <= 1.5)

    def _cells(self, live: list[int]) -> dict[int, tuple[int, int]]:
        """The cell each of ``live`` is over (one geodetic conversion for all)."""
        if not live:
            return {}
        lat, lon = np.array([self.vehicles[i].latlon() for i in live], float).T
        xs, ys = self.geo.cell_of(lat, lon)
        return {i: (int(x), int(y)) for i, x, y in zip(live, xs, ys)}

    # -- waiting ---------------------------------------------------------------------------
    def _retired(self, i: int) -> bool:
        """Left the search: sent home by the ground (RTL or LAND), or its simulated link has
        been down longer than the grace the ground waits out (the ground lets it go too)."""
        v = self.vehicles[i]
        if v.mode.behaviour in (fl.RTL, fl.LAND):
            return True
        t = self.swarm.sim_time
        down = max((t - a for a, b in v.config.faults.outages if a <= t < b), default=0.0)
        return down > self.grace

    def _wait(self, ok: Callable[[int], bool], what: str) -> None:
        """Until ``ok(i)`` for every vehicle in the search.

        While it waits the clock runs at real time: vehicles hover and beat, and a link
        outage (simulated time) ends as the ground's silence timer (wall time) runs, so
        both sides count a silence in the same clock. The world never gives up on a
        vehicle on its own: only one that the ground retired, or whose link is down longer
        than the ground's grace, leaves the search (:meth:`_retired`). If nothing at all
        changes for ``wait_timeout`` s, the ground is gone: WorldError.

        Woken by the vehicles' I/O thread each time it has served their links."""
        progress = stepped = time.monotonic()
        waiting = self._live()
        while True:
            with self.swarm.lock:
                for i in waiting:
                    if self.vehicles[i].alive and self._retired(i) and i not in self.gone:
                        self.gone.add(i)
                        self.state.abandoned.append((self.state.step, i, f"retired: {what}"))
                still = [i for i in waiting if self.vehicles[i].alive and i not in self.gone
                         and not ok(i)]
                now = time.monotonic()
                if len(still) < len(waiting):
                    progress = now
                waiting = still
                if not waiting:
                    return
                if self.stop.is_set():
                    raise WorldError("stopped")
                if now - progress > self.wait_timeout:
                    raise WorldError(f"no answer from the ground for {self.wait_timeout:g} s: "
                                     f"{what} (vehicles {', '.join(str(i) for i in waiting)})")
                self.swarm.served.wait(WAIT_POLL)
            now = time.monotonic()
            if now - stepped >= WAIT_POLL:  # the clock at real time
                self.swarm.step(min(now - stepped, DT))
                stepped = now

    def _fly_until(self, cond: Callable[[], bool], what: str, max_sim_s: float = 600.0,
                   speedup: float | None = None) -> None:
        """Advance the clock until ``cond()`` (checked under the lock after every step),
        as fast as possible or at most ``speedup`` times wall time."""
        end = self.swarm.sim_time + max_sim_s
        w0, s0 = time.monotonic(), self.swarm.sim_time
        while True:
            if speedup is not None:
                ahead = (self.swarm.sim_time - s0) / speedup - (time.monotonic() - w0)
                if ahead > 0:
                    time.sleep(ahead)
            with self.swarm.lock:
                if cond():
                    return
                if self.swarm.sim_time > end:
                    raise WorldError(f"{what} not reached in {max_sim_s:g} s of flight")
            if self.stop.is_set():
                raise WorldError("stopped")
            self.swarm.step(DT)

    # -- the search ------------------------------------------------------------------------
    def _main(self) -> None:
        try:
            self._run()
        except WorldError as e:
            self.state.error = str(e)
        finally:
            self.state.done.set()

    def _run(self) -> None:
        s = self.s
        # setup: arming and takeoff at a pace the ground can follow, then fast until every
        # vehicle is over lambda(1), holding it
        self._fly_until(lambda: all(v.airborne or not v.alive for v in self.vehicles),
                        "every vehicle airborne", max_sim_s=3600.0, speedup=SETUP_SPEEDUP)
        self._fly_until(
            lambda: all(self._over(v, c) and self._arrived(v)
                        for v, c in zip(self.vehicles, self.first_cells) if v.alive),
            "every vehicle over its first cell", max_sim_s=3600.0, speedup=CLIMB_SPEEDUP)
        for k in range(1, s.search.T_f + 2):
            self.state.step = k
            live = self._live()
            with self.swarm.lock:
                # the waypoints held now are this step's: the next ones cannot come before
                # the ground has these scans
                held = {i: self._target(self.vehicles[i]) for i in live}
                cells = self._cells(live)
                doomed: dict[int, bool] = {}
                for i in live:  # scans in vehicle order
                    x, y = cells[i]
                    c = y * s.search.Lx + x
                    b, doomed[i] = self.world.on_arrival(i, c, k)
                    self.vehicles[i].sensor.report(x, y, int(b), step=k)
                    self.state.scans += 1
            if k == s.search.T_f + 1:
                break  # the survivors' last word: the search is over, nothing to wait for
            self._wait(lambda i: self.vehicles[i].sensor.unacked == 0,
                       f"the ground to acknowledge the scan of step {k}")
            with self.swarm.lock:
                for i in self._live():
                    x, y = cells[i]
                    if doomed[i]:
                        self.vehicles[i].kill(f"shot down over cell ({x}, {y})")
                        self.state.kills.append((k, i, f"cell ({x}, {y})"))
            self._wait(lambda i: i not in held or self._target(self.vehicles[i]) != held[i],
                       f"the waypoint after step {k}")
            self._fly_until(lambda: all(self._arrived(self.vehicles[i]) for i in self._live()),
                            f"the cells of step {k + 1}")
        # the search is over: let the clock run for the flight home
        while not self.stop.is_set():
            self.swarm.step(DT)
            time.sleep(0.001)
