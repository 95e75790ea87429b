"""``coopsearch run --transport mavlink --planners onboard``: no central planner.

The built-in fake autopilots fly in lockstep with the world; each has its own companion
process (``coopsearch onboard``, :mod:`.companions`) that plans for it alone and talks to
its peers over the simulated mesh (:mod:`sim_bridge.sim_mesh`); the ground only watches
(:class:`~mission_ctrl.control.watch.Watcher`): the fused map from the scans the
companions forward, who was lost, each planner's own uncertainty. The folder is the same
as any run's; in lockstep ``run.csv`` is the direct run's under the same radio.
"""

from __future__ import annotations

import socket
from pathlib import Path
from typing import Any, Callable

from mission_ctrl.control import ControlConfig, StepReport
from mission_ctrl.control.watch import Watcher
from mission_ctrl.link import GroundLink, LinkError
from mission_ctrl.search.fleet import start_states
from mission_ctrl.search.session import SearchSession

from ..sim_mesh import SimMesh
from ..networked_run import NET_METRICS
from ..output import RUN_COLUMNS
from ..radio import comm_of, read_variant
from ..scenario import Scenario
from ..vehicles import open_vehicles
from ..view.frame import scene
from ..view.tap import link_of
from .companions import Companions, companion_args
from .options import LoopOptions
from .mission_record import Ending, MissionRecord
from .table import Runner


def _news_in(mesh: SimMesh, session: SearchSession, k: int) -> bool:
    """Whether the mesh has step ``k``'s news: closed in lockstep; free-running, once it
    has heard as many planners at ``k`` as are alive after it (the rows' counts)."""
    if mesh.lockstep:
        return mesh.counts(k) is not None
    return k == 0 or mesh.state.sent_at.get(k, 0) >= int(session.alive.sum())


def _watching_link(sysids: list[int], key: bytes | None) -> GroundLink:
    link = GroundLink(["udpin:127.0.0.1:0"], team=sysids, signing_key=key)
    # every vehicle's telemetry comes in bursts while the world flies fast: room for it
    link.transport.endpoints[0].sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 21)
    return link


def none_searched(codes: list[int | None], watcher: Watcher, out: Path) -> str | None:
    """Why the run failed if every companion exited with an error before its first step
    (the run is no search then, whatever the watch saw), else None."""
    if not codes or any(c == 0 or watcher.cells[i] for i, c in enumerate(codes)):
        return None
    try:
        last = (out / "onboard-1.log").read_text(errors="replace").strip().splitlines()[-1]
    except (OSError, IndexError):
        last = f"status {codes[0]}"
    return f"every onboard planner failed before the search; planner 1: {last[:300]}"


class OnboardRunner(Runner):
    transport, planners = "mavlink", "onboard"

    def open(self) -> None:
        opts = self.opts = self.opts or LoopOptions(planners="onboard")
        s, self.sim, self.source = open_vehicles(self.scenario.for_run(self.strategy, self.seed),
                                                 self.seed, opts)
        self.s, self.finished, self.failed, self.codes = s, False, None, []
        try:
            self._open_watch(s)
        except BaseException:
            self.source.stop()
            raise

    def _open_watch(self, s: Scenario) -> None:
        q, opts, source, sim = s.search, self.opts, self.source, self.sim
        self.comm = comm = comm_of(s.comm, self.strategy)
        grid = q.grid()
        self.session = session = SearchSession(
            grid, read_variant(self.strategy).params(q), sim.threat[0], q.N, q.p0,
            q.confirm)
        world, truth = sim.worlds[0], sim.targets_at(0)[0]
        sc = scene(grid, s, world.threats, truth, strategy=self.strategy,
                   seed=self.seed, transport=f"mavlink ({source.clock_name}), onboard planners",
                   folder=str(self.out), own_maps=False)
        self.record = MissionRecord(self.out, s, self.strategy, self.seed,
                                    RUN_COLUMNS + (() if comm.perfect else NET_METRICS),
                                    [int(grid.cell_of[x]) for x in start_states(grid, q.N)],
                                    source.sysids, sc, truth, self.view)
        self.mesh = mesh = SimMesh(comm, self.seed, source.sysids, grid, q.T_f, opts.signing_key,
                                   lockstep=source.strict).start()
        self.link = _watching_link(source.sysids, opts.signing_key)
        self.companions = Companions(self.out)
        self.watcher = Watcher(self.link, session, source.sysids, q.T_f,
                               ControlConfig(step_timeout=opts.step_timeout),
                               closed=lambda k: _news_in(mesh, session, k),
                               last_word=source.strict)

    def _on_step(self, t: int, ses: SearchSession, rep: StepReport, local_u: float) -> None:
        m = ses.metrics(self.sim.targets_at(t))
        mesh = self.mesh
        if not self.comm.perfect:
            sent, delivered = mesh.counts(t) or (0, 0)
            m["local_uncertainty"] = [local_u]
            m["messages_sent"], m["messages_delivered"] = [sent], [delivered]
        self.record.step(t, ses, m, link={**link_of(self.link.counters),
                                          **link_of(mesh.state.counters, "mesh_")})
        if self.progress:
            self.progress(t, m, f"mesh rx {mesh.state.counters.received}")

    def search(self) -> None:
        self.source.start(self._launch())
        if self.log:
            self.log(f"{self.s.search.N} onboard planners started")
        self.watcher.run(self._on_step)
        self.finished = True

    def _launch(self) -> list[int]:
        """Start one companion per vehicle; the ports of their autopilot links."""
        opts, c = self.opts, self.companions
        key = c.key_file(opts.signing_key) if opts.signing_key else None
        return c.start(companion_args(self.s, self.out, self.strategy, self.seed,
                                      self.source.sysids, self.mesh.port,
                                      self.link.transport.endpoints[0].local_port, key,
                                      self.source.strict))

    def close(self) -> None:
        self.codes = self.companions.stop(self.finished)
        self.source.stop()
        self.mesh.close()
        self.link.close()
        self.record.close()

    def finish(self, elapsed: float) -> dict[str, Any]:
        w, ses, N, codes = self.watcher, self.session, self.s.search.N, self.codes
        if self.finished and self.error is None:
            self.failed = none_searched(codes, w, self.out)
        stopped = w.stopped_deciding()
        cells = [[int(ses.grid.cell_of[x])] + w.cells[i]
                 for i, x in enumerate(start_states(ses.grid, N))]
        c, mesh = self.mesh.state.counters, self.mesh.state
        fields = {
            "transport": "mavlink", "planners": "onboard", "clock": self.source.clock_name,
            "elapsed_s": elapsed, "error": self.error or self.failed or self.source.error,
            "world": self.source.summary()["world"],
            "mesh": {"received": c.received, "bad_data": c.bad_data, "duplicates": c.duplicates,
                     "malformed": c.malformed, "unknown_system": c.unknown_system,
                     "spoofed": c.spoofed, "unsigned": c.unsigned,
                     "bad_signature": c.bad_signature,
                     "silent_planners": {str(i): k for i, k in mesh.gone.items()}},
        }
        vehicles = [{"planner": stopped.get(i, "searched to the end"),
                     "planner_exit": codes[i] if i < len(codes) else None} for i in range(N)]
        lost = [str(w.losses[i]) if i in w.losses else None for i in range(N)]
        return self.record.finish(ses, self.sim,
                                  Ending(fields, vehicles, lost, "onboard planners, "), cells)

    def after(self, summary: dict[str, Any]) -> None:
        if self.failed:
            raise LinkError(self.failed)


def run_onboard(scenario: Scenario, strategy: str, seed: int, out: Path, opts: Any,
                progress: Callable[[int, dict, str], None] | None = None,
                log: Callable[[str], None] | None = None, view: Any = None) -> dict:
    """Fly one mission with a companion planner per vehicle; write ``out``; ``view`` it."""
    return OnboardRunner(scenario, strategy, seed, out, opts, progress, log, view).fly()
