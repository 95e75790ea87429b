"""``coopsearch run --transport mavlink --planners onboard``: no central planner.

The built-in fake autopilots fly in lockstep with the world; each has its own companion
process (``coopsearch onboard``) that plans for it alone and talks to its peers over the
simulated mesh (:mod:`.mesh`); the ground only watches (:class:`~mission_ctrl.control.watch.Watcher`):
the fused map from the scans the companions forward, who was lost, each planner's own
uncertainty. The folder is the same as any run's; in lockstep ``run.csv`` is the direct
run's under the same radio.

Every companion is stopped at the end, on Ctrl-C and on any error: terminated, killed
after a grace, and told by the kernel to stop if this process dies first.
"""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any, Callable

from mission_ctrl.control import ControlConfig, StepReport
from mission_ctrl.control.watch import Watcher
from mission_ctrl.link import GroundLink, LinkError
from mission_ctrl.search.fleet import start_states
from mission_ctrl.search.session import SearchSession

from .mesh import SimMesh
from .networked import NET_METRICS
from .output import RUN_COLUMNS, RunWriter, plot_map, write_flown_paths
from .radio import comm_of, split_variant
from .scenario import Scenario
from .vehicles import open_vehicles
from .view.frame import scene
from .view.tap import ViewTap, link_of
from .world import SimWorld

START_TIMEOUT = 60.0  # s for a companion to open its autopilot link


def _die_with_parent() -> None:  # pragma: no cover - runs in the child
    """Linux: the companion gets SIGTERM if the run's process dies without stopping it."""
    try:
        import ctypes

        ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGTERM)  # PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        pass


class Companions:
    """One ``coopsearch onboard`` process per vehicle."""

    def __init__(self, out: Path) -> None:
        self.out = out
        self.procs: list[subprocess.Popen] = []
        self.tmp = tempfile.TemporaryDirectory(prefix="coopsearch-onboard-")
        self.logs: list[Any] = []

    def key_file(self, key: bytes) -> str:
        path = Path(self.tmp.name) / "key"
        fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
        with os.fdopen(fd, "w") as f:
            f.write(key.hex())
        return str(path)

    def start(self, args: list[list[str]]) -> list[int]:
        """Start them; the local port of each one's autopilot link."""
        files = []
        for n, a in enumerate(args):
            port_file = Path(self.tmp.name) / f"port-{n}"
            log = open(self.out / f"onboard-{n + 1}.log", "w")
            self.logs.append(log)
            self.procs.append(subprocess.Popen(
                [sys.executable, "-m", "sim_bridge.cli", "onboard", *a, "--port-file",
                 str(port_file)], stdin=subprocess.DEVNULL, stdout=log, stderr=log,
                preexec_fn=_die_with_parent))
            files.append(port_file)
        deadline = time.monotonic() + START_TIMEOUT
        ports: list[int] = []
        for n, (proc, f) in enumerate(zip(self.procs, files)):
            while not f.exists():
                if proc.poll() is not None:
                    raise LinkError(f"onboard planner {n + 1} exited at start "
                                    f"(status {proc.returncode}; see onboard-{n + 1}.log)")
                if time.monotonic() > deadline:
                    raise LinkError(f"onboard planner {n + 1} did not start within "
                                    f"{START_TIMEOUT:g} s")
                time.sleep(0.02)
            ports.append(int(f.read_text()))
        return ports

    def stop(self, finished: bool, grace: float = 10.0) -> list[int | None]:
        """Stop every companion; their exit codes. After a finished search they are given
        ``grace`` s to send their vehicles home and exit; otherwise, or then, SIGTERM
        (they send their vehicles home and exit), and SIGKILL after another grace."""
        if finished:
            self._wait(grace)
        for p in self.procs:
            if p.poll() is None:
                p.send_signal(signal.SIGTERM)
        self._wait(grace)
        for p in self.procs:
            if p.poll() is None:
                p.kill()
                p.wait(5.0)
        for log in self.logs:
            log.close()
        self.tmp.cleanup()
        return [p.returncode for p in self.procs]

    def _wait(self, grace: float) -> None:
        deadline = time.monotonic() + grace
        for p in self.procs:
            try:
                p.wait(max(0.01, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                pass


def companion_args(s: Scenario, out: Path, strategy: str, seed: int, sysids: list[int],
                   mesh_port: int, report_port: int, key_file: str | None,
                   lockstep: bool) -> list[list[str]]:
    team = ",".join(map(str, sysids))
    base = ["--scenario", str(out / "config.toml"), "--strategy", strategy, "--seed", str(seed),
            "--team", team, "--mesh", f"udpout:127.0.0.1:{mesh_port}",
            "--report", f"udpout:127.0.0.1:{report_port}", *(["--lockstep"] if lockstep else [])]
    if key_file:
        base += ["--signing-key", key_file]
    return [["--connect", "udpin:127.0.0.1:0", "--sysid", str(x), *base] for x in sysids]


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


def run_onboard(scenario: Scenario, strategy: str, seed: int, out: Path, opts: Any,
                progress: Callable[[int, dict, str], None] | None = None,
                log: Callable[[str], None] | None = None, view: Any = None) -> dict:
    """Fly one mission with a companion planner per vehicle; write ``out``; ``view`` it."""
    s, sim, source = open_vehicles(scenario.for_run(strategy, seed), seed, opts)
    q, comm = s.search, comm_of(s.comm, strategy)
    try:
        writer = RunWriter(out, s, columns=RUN_COLUMNS + (() if comm.perfect else NET_METRICS))
    except BaseException:
        source.stop()
        raise
    session = SearchSession(q.grid(), q.strategy_params(split_variant(strategy)[0]),
                            sim.threat[0], q.N, q.p0, q.confirm)
    mesh = SimMesh(comm, seed, source.sysids, session.grid, q.T_f, opts.signing_key,
                   lockstep=source.strict).start()
    link = _watching_link(source.sysids, opts.signing_key)
    companions = Companions(out)
    watcher = Watcher(link, session, source.sysids, q.T_f,
                      ControlConfig(step_timeout=opts.step_timeout),
                      closed=lambda k: _news_in(mesh, session, k), last_word=source.strict)
    tap = _view_tap(s, strategy, seed, sim, session, source.clock_name, out, view)

    def on_step(t: int, ses: SearchSession, rep: StepReport, local_u: float) -> None:
        m = ses.metrics(sim.is_target)
        if not comm.perfect:
            sent, delivered = mesh.counts(t) or (0, 0)
            m["local_uncertainty"] = [local_u]
            m["messages_sent"], m["messages_delivered"] = [sent], [delivered]
        writer.row(t, m)
        tap.step(t, ses, m, link=_links(link, mesh))
        if progress:
            progress(t, m, f"mesh rx {mesh.state.counters.received}")

    t0, error, finished = time.perf_counter(), None, False
    try:
        source.start(_launch(companions, s, out, strategy, seed, source, mesh, link, opts))
        if log:
            log(f"{q.N} onboard planners started")
        watcher.run(on_step)
        finished = True
    except LinkError as e:
        error = str(e)
        raise
    except KeyboardInterrupt:
        error = "interrupted"
        raise
    finally:
        codes = companions.stop(finished)
        source.stop()
        mesh.close()
        link.close()
        writer.close()
        tap.close()
        failed = finished and error is None and _none_searched(codes, watcher, out)
        summary = _finish(s, strategy, seed, sim, session, watcher, mesh, writer, source,
                          time.perf_counter() - t0, error or failed or source.error, codes)
    if failed:
        raise LinkError(failed)
    return summary


def _launch(companions: Companions, s: Scenario, out: Path, strategy: str, seed: int, source: Any,
            mesh: SimMesh, link: GroundLink, opts: Any) -> list[int]:
    """Start one companion per vehicle; the ports of their autopilot links."""
    key = companions.key_file(opts.signing_key) if opts.signing_key else None
    return companions.start(companion_args(s, out, strategy, seed, source.sysids, mesh.port,
                                           link.transport.endpoints[0].local_port, key,
                                           source.strict))


def _none_searched(codes: list[int | None], watcher: Watcher, out: Path) -> str | None:
    """Why the run failed if every companion exited with an error before its first step
    (the run is no search then, whatever the watch saw), else None."""
    if not codes or any(c == 0 or watcher.cells[i] for i, c in enumerate(codes)):
        return None
    try:
        last = (out / "onboard-1.log").read_text(errors="replace").strip().splitlines()[-1]
    except (OSError, IndexError):
        last = f"status {codes[0]}"
    return f"every onboard planner failed before the search; planner 1: {last[:300]}"


def _links(link: GroundLink, mesh: SimMesh) -> dict[str, int]:
    return {**link_of(link.counters), **link_of(mesh.state.counters, "mesh_")}


def _view_tap(s: Scenario, strategy: str, seed: int, sim: SimWorld, ses: SearchSession,
              clock: str, out: Path, view: Any) -> ViewTap:
    """The view's hook on the ground's watch (each UAV's own maps are in its companion)."""
    world = sim.worlds[0]
    sc = scene(ses.grid, s, world.threats, world.target_mask, strategy=strategy, seed=seed,
               transport=f"mavlink ({clock}), onboard planners", folder=str(out),
               own_maps=False)
    return ViewTap(out, sc, world.target_mask, view)


def _finish(s: Scenario, strategy: str, seed: int, sim: SimWorld, ses: SearchSession,
            watcher: Watcher, mesh: SimMesh, writer: RunWriter, source: Any,
            elapsed: float, error: str | None, codes: list[int | None]) -> dict:
    world, N = sim.worlds[0], s.search.N
    alive = ses.alive[0]
    stopped = watcher.stopped_deciding()
    cells = [[int(ses.grid.cell_of[x])] + watcher.cells[i]
             for i, x in enumerate(start_states(ses.grid, N))]
    c = mesh.state.counters
    summary = writer.summary({
        "transport": "mavlink", "planners": "onboard", "clock": source.clock_name,
        "strategy": strategy, "seed": seed, "steps": s.search.T_f, "elapsed_s": elapsed,
        "error": error, "world": source.summary()["world"],
        "mesh": {"received": c.received, "bad_data": c.bad_data, "duplicates": c.duplicates,
                 "malformed": c.malformed, "unknown_system": c.unknown_system,
                 "spoofed": c.spoofed, "unsigned": c.unsigned, "bad_signature": c.bad_signature,
                 "silent_planners": {str(i): k for i, k in mesh.state.gone.items()}},
        "targets": world.targets.tolist(), "threats": world.threats.tolist(),
        "vehicles": [{"index": i, "sysid": watcher.sysids[i], "alive": bool(alive[i]),
                      "lost": str(watcher.losses[i]) if i in watcher.losses else None,
                      "planner": stopped.get(i, "searched to the end"),
                      "planner_exit": codes[i] if i < len(codes) else None,
                      "cells": cells[i]} for i in range(N)],
    })
    plot_map(writer.out / "map.png", ses.grid, s, ses.maps.target_probability[0],
             ses.maps.confirmed[0], world.target_mask, world.threats, cells,
             [not a for a in alive],
             f"{s.name}, {strategy}, seed {seed}, onboard planners, t = {ses.t}")
    write_flown_paths(writer.out, s, cells, ses.maps.confirmed[0], world.threats)
    return summary
