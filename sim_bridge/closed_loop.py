"""The closed loop over MAVLink: a vehicle source, the world, and the ground side.

:func:`run_mavlink` composes the parts: a vehicle source (built-in fake autopilots under
a clock policy, or external autopilots; :mod:`.vehicles`) that plays the world contract
for its vehicles, and the ground side (:mod:`mission_ctrl.control`), which sees nothing
of this but MAVLink: it brings the team up, flies the search session and sends the
survivors home. The run's folder is written as it goes.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

import numpy as np

from mission_ctrl.control import ControlConfig, SearchController, StepReport, prepare_team, return_team
from mission_ctrl.control.networked import Networked
from mission_ctrl.link import GroundLink, LinkError
from mission_ctrl.search.fleet import start_states
from mission_ctrl.search.knowledge import TeamKnowledge
from mission_ctrl.search.seeding import tie_keys
from mission_ctrl.search.session import SearchSession

from .networked import NET_METRICS
from .output import RUN_COLUMNS, RunWriter, plot_map, write_flown_paths
from .radio import CommConfig, Radio, comm_of, split_variant
from .scenario import Scenario
from .vehicles import FreeRunning, Lockstep, open_vehicles
from .view.frame import scene
from .view.tap import ViewTap, link_of
from .world import SimWorld


@dataclass
class LoopOptions:
    lockstep: bool = True
    speedup: float = 10.0
    loss: float = 0.0  # per datagram, each way
    latency_ms: float = 0.0
    autopilot: str = "ardupilot"
    vehicle: str = "copter"
    wait_timeout: float = 90.0  # s of wall time without any answer after which the lockstep
    # world takes the ground for gone (it never gives up on one vehicle on its own)
    silence: dict[int, float] = field(default_factory=dict)  # vehicle index -> sim time its link dies
    outages: dict[int, tuple[tuple[float, float], ...]] = field(default_factory=dict)  # vehicle
    # index -> (start, end) intervals of simulated time with its link down
    on_ports: Callable[[list[int]], None] | None = None  # told the ground's UDP ports (tests)
    step_timeout: float = 60.0  # s the ground waits for a vehicle's next scan
    retry_s: float | None = None  # resend unanswered commands and scans after this (wall s);
    # default: 0.3 s, or 4 x the injected latency plus 50 ms when that is shorter
    gcs: str | None = None  # a ground station endpoint that watches the team (udpout:HOST:PORT)
    connect: tuple[str, ...] = ()  # external autopilots instead of built-in ones
    vehicles: int | None = None  # how many to wait for at connect (default: every one heard)
    signing_key: bytes | None = None  # MAVLink 2 signing on every link (and built-in vehicle)
    planners: str = "ground"  # or "onboard": a companion process per vehicle (onboard_run)

    def clock(self) -> Lockstep | FreeRunning:
        return Lockstep() if self.lockstep else FreeRunning(self.speedup)


class _Flight:
    """One mission's state: the session, what each vehicle flew, the folder."""

    def __init__(self, s: Scenario, strategy: str, seed: int, sim: SimWorld, sysids: list[int],
                 writer: RunWriter, comm: CommConfig, free: bool) -> None:
        q = s.search
        self.s, self.strategy, self.seed, self.sim, self.sysids = s, strategy, seed, sim, sysids
        self.grid, self.writer = q.grid(), writer
        params = q.strategy_params(split_variant(strategy)[0])
        self.session = SearchSession(self.grid, params, sim.threat[0], q.N, q.p0, q.confirm)
        self.keys = tie_keys(seed, 0, q.T_f, q.N)
        self.network = None if comm.perfect else Networked(
            TeamKnowledge(self.grid, params, sim.threat, q.N, self.session.fleet.committed,
                          q.p0, q.confirm, q.T_f + 1, relay=comm.comm_relay,
                          delay=comm.comm_delay, window=q.T_f + 2 if free else None),
            Radio(comm, seed, [0], q.N, q.Lx, keep=free).deliveries, comm.comm_delay)
        starts = start_states(self.grid, q.N)
        self.start_cells = [self.grid.decode(int(x))[:2] for x in starts]
        self.cells_flown: list[list[int]] = [[int(self.grid.cell_of[x])] for x in starts]

    def on_step(self, t: int, ses: SearchSession, rep: StepReport) -> dict:
        m = ses.metrics(self.sim.is_target)
        if self.network is not None:  # the networked model's columns, as the direct run's
            net = self.network
            m["local_uncertainty"] = net.knowledge.local_uncertainty(ses.alive)
            sent, delivered = net.counts(t)
            m["messages_sent"], m["messages_delivered"] = [sent], [delivered]
            if t > 0:
                net.inspect(ses.maps.target_probability[0], ses.alive[0])
        self.writer.row(t, m)
        if t > 0:
            lost_now = {self.sysids.index(x) for x in rep.lost}  # still over the cell they died in
            alive, cells = ses.alive[0], ses.cells()[0]
            for i in range(ses.N):
                if alive[i] or i in lost_now:
                    self.cells_flown[i].append(int(cells[i]))
        return m

    def finish(self, ctl: SearchController, extra: dict[str, Any], autopilot: str) -> dict:
        ses, world, N = self.session, self.sim.worlds[0], self.s.search.N
        alive = ses.alive[0]
        summary = self.writer.summary({
            **extra,
            "targets": world.targets.tolist(),
            "threats": world.threats.tolist(),
            "vehicles": [
                {"index": i, "sysid": self.sysids[i], "alive": bool(alive[i]),
                 "lost": ctl.lost_reasons.get(i), "cells": self.cells_flown[i],
                 **({} if self.network is None else {"network": self.network.summary()[i]})}
                for i in range(N)
            ],
        })
        confirmed = ses.maps.confirmed[0]
        plot_map(self.writer.out / "map.png", self.grid, self.s, ses.maps.target_probability[0],
                 confirmed, world.target_mask, world.threats, self.cells_flown,
                 [not a for a in alive],
                 f"{self.s.name}, {self.strategy}, seed {self.seed}, MAVLink, t = {ses.t}")
        write_flown_paths(self.writer.out, self.s, self.cells_flown, confirmed, world.threats,
                          autopilot)
        return summary


def _control_config(source, opts: LoopOptions) -> ControlConfig:
    """The ground's timeouts and rates for this vehicle source."""
    return ControlConfig(strict=source.strict, step_timeout=opts.step_timeout,
                         stream_scale=source.stream_scale,
                         slow_search_telemetry=source.slow_search_telemetry,
                         command_timeout=source.retry_s,
                         quiet_streams=not opts.gcs)  # a watching station may want them


def _summary_extra(source, link: GroundLink, ctl: SearchController, opts: LoopOptions,
                   strategy: str, seed: int, steps: int, elapsed: float,
                   error: str | None) -> dict[str, Any]:
    """What summary.json says of the loop itself: clock, link, faults, the world."""
    c, world = link.counters, source.summary()
    return {
        "transport": "mavlink", "clock": source.clock_name, "strategy": strategy,
        "seed": seed, "steps": steps, "elapsed_s": elapsed,
        "error": error or source.error, "late_decisions": ctl.late,
        "effective_speedup": world["effective_speedup"],
        "link": {"received": c.received, "bad_data": c.bad_data,
                 "unknown_system": c.unknown_system, "sent": c.sent, "unsigned": c.unsigned,
                 "bad_signature": c.bad_signature, "replayed": c.replayed, "spoofed": c.spoofed,
                 "unread": c.unread, "unknown_message": c.unknown_message},
        "faults": {"loss": opts.loss, "latency_ms": opts.latency_ms},
        "world": world["world"],
    }


def _view_tap(flight: _Flight, clock: str, out: Path, view: Any) -> tuple[ViewTap, Any]:
    """The view's hook on a MAVLink run, and each UAV's own maps under the networked model."""
    world, net = flight.sim.worlds[0], flight.network
    sc = scene(flight.grid, flight.s, world.threats, world.target_mask,
               strategy=flight.strategy, seed=flight.seed, transport=f"mavlink ({clock})",
               folder=str(out), own_maps=net is not None)
    own = None if net is None else (lambda i: net.knowledge.maps_of(0, i))
    return ViewTap(out, sc, world.target_mask, view), own


def _ground_link(sysids: list[int], opts: LoopOptions) -> tuple[GroundLink, list[int]]:
    """The ground's link, one loopback port per vehicle (told to ``opts.on_ports``)."""
    link = GroundLink(["udpin:127.0.0.1:0" for _ in sysids], team=sysids, forward=opts.gcs,
                      signing_key=opts.signing_key)
    ports = [ep.local_port for ep in link.transport.endpoints]
    if opts.on_ports:
        opts.on_ports(ports)
    return link, ports


def run_mavlink(
    scenario: Scenario,
    strategy: str,
    seed: int,
    out: Path,
    opts: LoopOptions | None = None,
    progress: Callable[[int, dict, str], None] | None = None,
    log: Callable[[str], None] | None = None, view: Any = None,
) -> dict:
    """Fly one mission over MAVLink; write ``out``. With ``opts.connect`` the vehicles are
    the external autopilots heard at those endpoints (N = their number, ``opts.vehicles``
    if given; free-running); otherwise built-in fake autopilots. ``view``: a live view."""
    opts = opts or LoopOptions()
    s, sim, source = open_vehicles(scenario.for_run(strategy, seed), seed, opts)
    comm = comm_of(s.comm, strategy)
    try:
        writer = RunWriter(out, s, columns=RUN_COLUMNS + (() if comm.perfect else NET_METRICS))
    except BaseException:
        source.stop()
        raise
    link, ports = _ground_link(source.sysids, opts)
    flight = _Flight(s, strategy, seed, sim, source.sysids, writer, comm, not source.strict)
    cfg = _control_config(source, opts)
    ctl = SearchController(link, s.geo(), flight.session, source.sysids, flight.keys,
                           s.search.T_f, cfg, network=flight.network)
    tap, own = _view_tap(flight, source.clock_name, out, view)

    def on_step(t: int, ses: SearchSession, rep: StepReport) -> None:
        m = flight.on_step(t, ses, rep)
        tap.step(t, ses, m, link=link_of(link.counters, late=ctl.late), own=own)
        if progress:
            c = link.counters
            progress(t, m, f"late {rep.late} rx {c.received} bad {c.bad_data}")

    t0, error = time.perf_counter(), None
    try:
        source.start(ports)
        prepare_team(link, source.sysids, s.geo(), flight.start_cells, cfg, log)
        ctl.run(on_step)  # begin() sends lambda(1)
        alive = np.flatnonzero(flight.session.alive[0])
        errs = return_team(link, [source.sysids[i] for i in alive])
        if errs and log:
            log("; ".join(errs))
    except LinkError as e:
        error = str(e)
        raise
    except KeyboardInterrupt:
        error = "interrupted"
        raise
    finally:
        source.stop()
        link.close()
        writer.close()
        tap.close()
        extra = _summary_extra(source, link, ctl, opts, strategy, seed, s.search.T_f,
                               time.perf_counter() - t0, error)
        summary = flight.finish(ctl, extra, opts.autopilot)
    return summary
