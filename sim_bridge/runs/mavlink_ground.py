"""The closed loop over MAVLink with the ground planning for every vehicle.

A vehicle source (built-in fake autopilots under a clock policy, or external autopilots;
:mod:`sim_bridge.vehicles`) plays the world contract for its vehicles; the ground side
(:mod:`mission_ctrl.control`) sees nothing of this but MAVLink: it brings the team up,
flies the search session and sends the survivors home. The run's folder is written as it
goes.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Callable

import numpy as np

from mission_ctrl.control import ControlConfig, SearchController, StepReport, prepare_team, return_team
from mission_ctrl.control.networked import Networked
from mission_ctrl.link import GroundLink
from mission_ctrl.search.fleet import start_states
from mission_ctrl.search.knowledge import TeamKnowledge
from mission_ctrl.search.seeding import tie_keys
from mission_ctrl.search.session import SearchSession

from ..networked_run import NET_METRICS
from ..output import RUN_COLUMNS
from ..radio import CommConfig, Radio, comm_of, read_variant
from ..scenario import Scenario
from ..vehicles import open_vehicles
from ..view.frame import scene
from ..view.tap import link_of
from ..world import SimWorld
from .options import LoopOptions
from .mission_record import Ending, MissionRecord
from .table import Runner


def networked_planners(s: Scenario, strategy: str, seed: int, sim: SimWorld,
                       session: SearchSession, comm: CommConfig, free: bool) -> Networked | None:
    """Each UAV's own planner under an imperfect radio, hosted by the ground (None: one
    shared map, the radio is perfect)."""
    if comm.perfect:
        return None
    q = s.search
    params = read_variant(strategy).params(q)
    return Networked(
        TeamKnowledge(session.grid, params, sim.threat, q.N, session.fleet.committed, q.p0,
                      q.confirm, q.T_f + 1, relay=comm.comm_relay, delay=comm.comm_delay,
                      window=q.T_f + 2 if free else None),
        Radio(comm, seed, [0], q.N, q.Lx, keep=free).deliveries, comm.comm_delay)


def control_config(source: Any, opts: LoopOptions) -> ControlConfig:
    """The ground's timeouts and rates for this vehicle source."""
    return ControlConfig(strict=source.strict, step_timeout=opts.step_timeout,
                         stream_scale=source.stream_scale,
                         slow_search_telemetry=source.slow_search_telemetry,
                         command_timeout=source.retry_s,
                         quiet_streams=not opts.gcs)  # a watching station may want them


def ground_link(sysids: list[int], opts: LoopOptions) -> tuple[GroundLink, list[int]]:
    """The ground's link, one loopback port per vehicle (told to ``opts.on_ports``)."""
    link = GroundLink(["udpin:127.0.0.1:0" for _ in sysids], team=sysids, forward=opts.gcs,
                      signing_key=opts.signing_key)
    ports = [ep.local_port for ep in link.transport.endpoints]
    if opts.on_ports:
        opts.on_ports(ports)
    return link, ports


class GroundRunner(Runner):
    transport, planners = "mavlink", "ground"

    def open(self) -> None:
        opts = self.opts = self.opts or LoopOptions()
        s, self.sim, self.source = open_vehicles(self.scenario.for_run(self.strategy, self.seed),
                                                 self.seed, opts)
        self.s, source, q = s, self.source, s.search
        try:
            self._open_ground(s, q)
        except BaseException:
            source.stop()
            raise

    def _open_ground(self, s: Scenario, q: Any) -> None:
        opts, source, sim = self.opts, self.source, self.sim
        comm = comm_of(s.comm, self.strategy)
        grid = q.grid()
        params = read_variant(self.strategy).params(q)
        self.session = SearchSession(grid, params, sim.threat[0], q.N, q.p0, q.confirm)
        self.network = net = networked_planners(s, self.strategy, self.seed, sim, self.session,
                                                comm, not source.strict)
        starts = start_states(grid, q.N)
        self.start_cells = [grid.decode(int(x))[:2] for x in starts]
        world, truth = sim.worlds[0], sim.targets_at(0)[0]
        sc = scene(grid, s, world.threats, truth, strategy=self.strategy,
                   seed=self.seed, transport=f"mavlink ({source.clock_name})",
                   folder=str(self.out), own_maps=net is not None)
        self.record = MissionRecord(self.out, s, self.strategy, self.seed,
                                    RUN_COLUMNS + (() if net is None else NET_METRICS),
                                    [int(grid.cell_of[x]) for x in starts], source.sysids, sc,
                                    truth, self.view)
        self.own = None if net is None else (lambda i: net.knowledge.maps_of(0, i))
        try:
            self.link, self.ports = ground_link(source.sysids, opts)
        except BaseException:
            self.record.close()
            raise
        self.cfg = control_config(source, opts)
        self.ctl = SearchController(self.link, s.geo(), self.session, source.sysids,
                                    tie_keys(self.seed, 0, q.T_f, q.N), q.T_f, self.cfg,
                                    network=net)

    def _on_step(self, t: int, ses: SearchSession, rep: StepReport) -> None:
        m = ses.metrics(self.sim.targets_at(t))
        if self.network is not None:  # the networked model's columns, as the direct run's
            net = self.network
            m["local_uncertainty"] = net.knowledge.local_uncertainty(ses.alive)
            sent, delivered = net.counts(t)
            m["messages_sent"], m["messages_delivered"] = [sent], [delivered]
            if t > 0:
                net.inspect(ses.maps.target_probability[0], ses.alive[0])
        c = self.link.counters
        self.record.step(t, ses, m, link=link_of(c, late=self.ctl.late), own=self.own)
        if self.progress:
            self.progress(t, m, f"late {rep.late} rx {c.received} bad {c.bad_data}")

    def search(self) -> None:
        source, link = self.source, self.link
        source.start(self.ports)
        prepare_team(link, source.sysids, self.s.geo(), self.start_cells, self.cfg, self.log)
        self.ctl.run(self._on_step)  # begin() sends lambda(1)
        alive = np.flatnonzero(self.session.alive[0])
        errs = return_team(link, [source.sysids[i] for i in alive])
        if errs and self.log:
            self.log("; ".join(errs))

    def close(self) -> None:
        self.source.stop()
        self.link.close()
        self.record.close()

    def finish(self, elapsed: float) -> dict[str, Any]:
        c, world, opts = self.link.counters, self.source.summary(), self.opts
        fields = {
            "transport": "mavlink", "planners": "ground", "clock": self.source.clock_name,
            "elapsed_s": elapsed, "error": self.error or self.source.error,
            "late_decisions": self.ctl.late, "effective_speedup": world["effective_speedup"],
            "link": {"received": c.received, "bad_data": c.bad_data,
                     "unknown_system": c.unknown_system, "sent": c.sent, "unsigned": c.unsigned,
                     "bad_signature": c.bad_signature, "replayed": c.replayed,
                     "spoofed": c.spoofed, "unread": c.unread,
                     "unknown_message": c.unknown_message},
            "faults": {"loss": opts.loss, "latency_ms": opts.latency_ms},
            "world": world["world"],
        }
        N = self.s.search.N
        vehicles = ([{} for _ in range(N)] if self.network is None
                    else [{"network": net} for net in self.network.summary()])
        lost = [self.ctl.lost_reasons.get(i) for i in range(N)]
        return self.record.finish(self.session, self.sim,
                                  Ending(fields, vehicles, lost, "MAVLink, ", opts.autopilot))


def run_mavlink(scenario: Scenario, strategy: str, seed: int, out: Path,
                opts: LoopOptions | None = None, progress: Callable[..., None] | None = None,
                log: Callable[[str], None] | None = None, view: Any = None) -> dict:
    """Fly one mission over MAVLink; write ``out``. With ``opts.connect`` the vehicles are
    the external autopilots heard at those endpoints (N = their number, ``opts.vehicles``
    if given; free-running); otherwise built-in fake autopilots. ``view``: a live view."""
    return GroundRunner(scenario, strategy, seed, out, opts, progress, log, view).fly()
