"""The closed loop over MAVLink: built-in fake autopilots, the world, and the ground.

sim_bridge starts the vehicles (one process, loopback UDP, one port per vehicle), places
their homes on the start cells, attaches the world, and drives the clock:

- **lockstep**: the world advances only between step boundaries. At boundary k every live
  vehicle is over its k-th cell: each reports its scan (reading drawn from the run's
  sensor stream) and the world waits until the ground acknowledged it; then the threats
  act (a shot-down vehicle sends its last heartbeat and falls silent); then the world waits
  until every survivor holds its next waypoint, and flies them all there. Results are
  deterministic and equal to the direct run of the same seed.
- **free-running** at ``speedup``: vehicles fly continuously; each one scans when it
  reaches a new waypoint, then the threats act on it.

The ground side (:mod:`mission_ctrl.control`) sees nothing of this but MAVLink.
"""

from __future__ import annotations

import math
import threading
import time
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Callable

import numpy as np

from fake_autopilot.link import FaultConfig
from fake_autopilot.swarm import Swarm
from fake_autopilot.vehicle import Vehicle, VehicleConfig
from mission_ctrl.control import ControlConfig, SearchController, StepReport, prepare_team, return_team
from mission_ctrl.geo import GeoGrid
from mission_ctrl.link import GroundLink, LinkError
from mission_ctrl.search.fleet import start_states
from mission_ctrl.search.grid import make_grid
from mission_ctrl.search.seeding import tie_keys
from mission_ctrl.search.session import SearchSession

from .output import RunWriter, plot_map, write_flown_paths
from .scenario import Scenario
from .world import Outcomes, World

DT = 0.1  # s of simulated time per physics step of the lockstep world
SETUP_SPEEDUP = 5.0  # clock rate until every vehicle is airborne: arming and takeoff
# exchanges happen in wall time, and ArduPilot disarms 10 s (simulated) after arming
CLIMB_SPEEDUP = 40.0  # then at most this until every vehicle is over its first cell: the
# ground's last setup exchanges are in wall time too, and an unbounded clock (a thousand
# times real time with a few vehicles) would spend tens of simulated seconds on each
WAIT_POLL = 0.05  # s: longest sleep while the world waits for the ground (it is woken
# by the vehicles' I/O thread whenever they heard something)
# A lockstep clock runs at tens of times real time while the vehicles fly (about 40x with
# 100 vehicles, faster with fewer), and everything periodic is in simulated time: without
# these the ground would parse some 25 messages per vehicle and step, of which it needs 2
# (the scan and the waypoint's ack). Telemetry rates are scaled down (positions at 0.1 Hz
# of simulated time during the search, a few per wall second) and heartbeats kept to at
# most 5 per wall second per component (every event still beats at once: arming, modes,
# the shot-down vehicle's last word).
LOCKSTEP_STREAM_SCALE = 0.1
LOCKSTEP_HEARTBEAT_S = 0.2


def at_target(v: Vehicle, radius: float) -> bool:
    """Within ``radius`` m of its guided target, and at its altitude (lock held)."""
    tgt = v.navigator.guided
    return tgt is not None and (
        math.hypot(tgt[0] - v.state.north, tgt[1] - v.state.east) <= radius
        and abs(tgt[2] - v.state.up) <= 1.5)


class WorldError(RuntimeError):
    """The world gave up waiting (the ground stopped answering)."""


@dataclass
class LoopOptions:
    lockstep: bool = True
    speedup: float = 10.0
    loss: float = 0.0  # per datagram, each way
    latency_ms: float = 0.0
    autopilot: str = "ardupilot"
    vehicle: str = "copter"
    wait_timeout: float = 10.0  # s of wall time the world waits for one vehicle at a boundary
    silence: dict[int, float] = field(default_factory=dict)  # vehicle index -> sim time its link dies
    on_ports: Callable[[list[int]], None] | None = None  # told the ground's UDP ports (tests)
    step_timeout: float = 60.0  # s the ground waits for a vehicle's next scan
    retry_s: float | None = None  # resend unanswered commands and scans after this (wall s);
    # default: 0.3 s, or 4 x the injected latency plus 50 ms when that is shorter
    gcs: str | None = None  # a ground station endpoint that watches the team (udpout:HOST:PORT)
    connect: tuple[str, ...] = ()  # external autopilots instead of built-in ones


@dataclass
class WorldState:
    """What the world did, for the summary."""

    step: int = 0
    scans: int = 0
    kills: list[tuple[int, int, str]] = field(default_factory=list)  # (step, index, reason)
    abandoned: list[tuple[int, int, str]] = field(default_factory=list)  # (step, index, why)
    done: threading.Event = field(default_factory=threading.Event)
    error: str | None = None


class LockstepWorld:
    """Drives a lockstep swarm through the search's step boundaries (its own thread)."""

    def __init__(self, swarm: Swarm, vehicles: list[Vehicle], s: Scenario,
                 geo: GeoGrid, outcomes: Outcomes, wait_timeout: float = 60.0) -> None:
        self.swarm, self.vehicles, self.s, self.geo = swarm, vehicles, s, geo
        self.outcomes = outcomes
        self.wait_timeout = wait_timeout
        self.state = WorldState()
        self.stop = threading.Event()
        self.radius = geo.cell_size / 4
        self.gone: set[int] = set()  # vehicles the world stopped waiting for
        self.first_cells = self.first_cells_of(s)
        self.thread = threading.Thread(target=self._main, name="world", daemon=True)

    @staticmethod
    def first_cells_of(s: Scenario) -> list[tuple[int, int]]:
        """lambda(1) of every vehicle: the cell its first move u(0) enters."""
        grid = make_grid(s.search.Lx, s.search.Ly)
        first = [grid.succ[x, grid.first_move(int(x))] for x in start_states(grid, s.search.N)]
        return [grid.decode(int(x))[:2] for x in first]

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
    def _wait(self, ok: Callable[[int], bool], what: str) -> None:
        """Until ``ok(i)`` for every live vehicle; one that keeps the world waiting longer
        than the timeout (its link is dead, its ground is gone) is left behind.

        Woken by the vehicles' I/O thread each time it has served their links, the only
        place where what the world waits for (an ack, a waypoint) can change."""
        deadline = time.monotonic() + self.wait_timeout
        with self.swarm.lock:
            waiting = self._live()
            while True:
                waiting = [i for i in waiting if self.vehicles[i].alive and not ok(i)]
                if not waiting:
                    return
                if self.stop.is_set():
                    raise WorldError("stopped")
                if time.monotonic() > deadline:
                    for i in waiting:
                        self.gone.add(i)
                        self.state.abandoned.append((self.state.step, i, f"no answer: {what}"))
                    return
                self.swarm.served.wait(WAIT_POLL)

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
                for i in live:  # scans in vehicle order
                    x, y = cells[i]
                    c = y * s.search.Lx + x
                    b = self.outcomes.reading(k, i, c)
                    self.vehicles[i].sensor.report(x, y, int(b), step=k)
                    self.state.scans += 1
            self._wait(lambda i: self.vehicles[i].sensor.unacked == 0,
                       f"the ground to acknowledge the scan of step {k}")
            if k == s.search.T_f + 1:
                break  # the survivors' last word: the search is over
            with self.swarm.lock:
                for i in live:
                    x, y = cells[i]
                    if self.outcomes.shot(k, i, y * s.search.Lx + x):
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


class FreeWorld:
    """The world of a free-running swarm: a tick callback, one vehicle at a time.

    A vehicle scans each time it reaches a new waypoint (its k-th scan is step k); the
    threat's draw is made then and carried out as soon as the ground has acknowledged
    that scan, so no scan is lost with the vehicle.
    """

    def __init__(self, vehicles: list[Vehicle], s: Scenario, geo: GeoGrid,
                 outcomes: Outcomes, first_cells) -> None:
        self.vehicles, self.s, self.geo = vehicles, s, geo
        self.outcomes = outcomes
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
            b = self.outcomes.reading(k, i, c)
            v.sensor.report(x, y, int(b), step=k)
            self.state.scans += 1
            self.state.step = max(self.state.step, k)
            mark = (swarm.sim_time, time.monotonic())
            self.first_scan = self.first_scan or mark
            self.last_scan = mark
            if k <= s.search.T_f and self.outcomes.shot(k, i, c):
                self.doom[i] = f"shot down over cell ({x}, {y})"
                self.state.kills.append((k, i, f"cell ({x}, {y})"))


def run_mavlink(
    scenario: Scenario,
    strategy: str,
    seed: int,
    out: Path,
    opts: LoopOptions | None = None,
    progress: Callable[[int, dict, str], None] | None = None,
    log: Callable[[str], None] | None = None,
) -> dict:
    """Fly one mission over MAVLink; write ``out``.

    With ``opts.connect`` the vehicles are external autopilots at those endpoints (one
    each, N = their number, free-running); otherwise built-in fake autopilots.
    """
    opts = opts or LoopOptions()
    s = scenario.for_run(strategy, seed)
    if opts.connect:
        s = s.with_values(N=len(opts.connect))
    grid = make_grid(s.search.Lx, s.search.Ly)
    geo = s.geo()
    world = World.draw(s, seed, 0)
    outcomes = Outcomes.draw(s, world, seed)
    N = s.search.N
    first_cells = LockstepWorld.first_cells_of(s)
    starts = start_states(grid, N)
    writer = RunWriter(out, s)
    t0 = time.perf_counter()
    error = None
    swarm = bridge = None

    if opts.connect:
        from .external import ExternalBridge

        bridge = ExternalBridge(list(opts.connect), s, geo, outcomes, first_cells)
        try:
            sysids = bridge.sysids(timeout=15.0)
        except TimeoutError as e:
            bridge.close()
            writer.close()
            raise LinkError(str(e)) from None
        if len(set(sysids)) != len(sysids):
            bridge.close()
            writer.close()
            raise LinkError(f"two endpoints lead to the same system id: {sysids}")
        lw = bridge
    else:
        sysids = list(range(1, N + 1))
    # on loopback a lost message is known lost after a few latencies; an external link may be slower
    retry = opts.retry_s or (0.3 if bridge is not None else
                             min(0.3, 4 * opts.latency_ms / 1000 + 0.05))
    link = GroundLink(["udpin:127.0.0.1:0" for _ in range(N)], team=sysids, forward=opts.gcs)
    ports = [ep.local_port for ep in link.transport.endpoints]
    if opts.on_ports:
        opts.on_ports(ports)
    if bridge is None:
        swarm = Swarm(lockstep=opts.lockstep, speedup=opts.speedup)
        faults = FaultConfig(loss_out=opts.loss, loss_in=opts.loss, latency_ms=opts.latency_ms)
        vehicles = []
        for i, sysid in enumerate(sysids):
            x, y, o = grid.decode(int(starts[i]))
            lat, lon = geo.cell_center(x, y)
            vehicles.append(swarm.add(VehicleConfig(
                sysid=sysid, autopilot=opts.autopilot, vehicle=opts.vehicle,
                endpoint=f"udpout:127.0.0.1:{ports[i]}", home=(float(lat), float(lon), geo.alt0),
                heading_deg=float(geo.yaw(o)), scan_retry_s=retry, scan_retry_max_s=max(retry, 0.5),
                heartbeat_min_wall_s=LOCKSTEP_HEARTBEAT_S if opts.lockstep else 0.0,
                faults=replace(faults, seed=seed * 1000 + i, outages=(
                    ((opts.silence[i], 1e12),) if i in opts.silence else ())),
            )))
        if opts.lockstep:
            lw = LockstepWorld(swarm, vehicles, s, geo, outcomes, opts.wait_timeout)
        else:
            lw = FreeWorld(vehicles, s, geo, outcomes, first_cells)
            if opts.speedup > SETUP_SPEEDUP:  # arming and takeoff at a pace the ground can follow
                lw.speedup, swarm.speedup = opts.speedup, SETUP_SPEEDUP
            swarm.on_tick(lw)
    lockstep = opts.lockstep and bridge is None
    session = SearchSession(grid, s.search.strategy_params(strategy), world.threat, N, s.search.p0, s.search.confirm)
    keys = tie_keys(seed, 0, s.search.T_f, N)
    # telemetry rates are in simulated time: scale them so that a fast clock does not
    # flood the ground (it needs positions only to see the vehicles reach their start)
    scale = (LOCKSTEP_STREAM_SCALE if lockstep else 1.0 if bridge
             else min(1.0, 10.0 / opts.speedup))
    # an external world watches the vehicles' positions to make their scans: keep them fast
    cfg = ControlConfig(strict=lockstep, step_timeout=opts.step_timeout, stream_scale=scale,
                        slow_search_telemetry=bridge is None,
                        command_timeout=retry)
    ctl = SearchController(link, geo, session, sysids, keys, s.search.T_f, cfg)
    cells_flown: list[list[int]] = [[int(grid.cell_of[starts[i]])] for i in range(N)]
    is_target = world.target_mask

    def on_step(t: int, ses: SearchSession, rep: StepReport) -> None:
        m = ses.metrics(is_target[None])
        writer.row(t, m)
        if t > 0:
            lost_now = {sysids.index(x) for x in rep.lost}  # still over the cell they died in
            for i in range(N):
                if ses.fleet.alive[0, i] or i in lost_now:
                    cells_flown[i].append(int(grid.cell_of[ses.fleet.current[0, i]]))
        if progress:
            c = link.counters
            progress(t, m, f"late {rep.late} rx {c.received} bad {c.bad_data}")

    try:
        if bridge is not None:
            bridge.start(ports)
        else:
            swarm.start()
            if lockstep:
                lw.thread.start()
        prepare_team(link, sysids, geo, [grid.decode(int(x))[:2] for x in starts], cfg, log)
        ctl.run(on_step)  # begin() sends lambda(1)
        errs = return_team(link, [sysids[i] for i in np.flatnonzero(session.fleet.alive[0])])
        if errs and log:
            log("; ".join(errs))
    except LinkError as e:
        error = str(e)
        raise
    except KeyboardInterrupt:
        error = "interrupted"
        raise
    finally:
        lw.stop.set()
        if bridge is not None:
            bridge.close()
        else:
            if lockstep:
                lw.thread.join(5.0)
            swarm.stop()
        link.close()
        writer.close()
        c = link.counters
        summary = writer.summary({
            "transport": "mavlink",
            "clock": ("external" if bridge is not None else
                      "lockstep" if lockstep else f"free-running x{opts.speedup:g}"),
            "strategy": strategy,
            "seed": seed,
            "steps": s.search.T_f,
            "elapsed_s": time.perf_counter() - t0,
            "error": error or (None if bridge is not None else lw.state.error),
            "late_decisions": ctl.late,
            "effective_speedup": lw.effective_speedup() if isinstance(lw, FreeWorld) else None,
            "link": {"received": c.received, "bad_data": c.bad_data,
                     "unknown_system": c.unknown_system, "sent": c.sent},
            "faults": {"loss": opts.loss, "latency_ms": opts.latency_ms},
            "world": ({"scans": bridge.scans, "kills": bridge.kills} if bridge is not None else
                      {"scans": lw.state.scans, "kills": lw.state.kills,
                       "left_behind": lw.state.abandoned}),
            "targets": world.targets.tolist(),
            "threats": world.threats.tolist(),
            "vehicles": [
                {"index": i, "sysid": sysids[i], "alive": bool(session.fleet.alive[0, i]),
                 "lost": ctl.lost_reasons.get(i), "cells": cells_flown[i]}
                for i in range(N)
            ],
        })
        plot_map(writer.out / "map.png", grid, s, session.maps.target_probability[0],
                 session.maps.confirmed[0], is_target, world.threats, cells_flown,
                 [not session.fleet.alive[0, i] for i in range(N)],
                 f"{s.name}, {strategy}, seed {seed}, MAVLink, t = {session.t}")
        write_flown_paths(writer.out, s, cells_flown, session.maps.confirmed[0], world.threats,
                          opts.autopilot)
    return summary
