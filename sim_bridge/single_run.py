"""One mission, step by step, writing its folder as it goes (``coopsearch run``).

The direct transport steps world and planner in memory; run ``0`` of seed ``S`` is the
same as run 0 of an experiment with seed ``S``.
"""

from __future__ import annotations

import json
import time
from pathlib import Path
from typing import Any, Callable

from mission_ctrl.plans.files import write_text_atomic

from .batch import make_run
from .direct import DirectRun
from .networked import NET_METRICS, NetworkedRun
from .output import RUN_COLUMNS, RunWriter, plot_map, set_status, write_flown_paths
from .scenario import Scenario
from .stopping import Terminated, stop_reason
from .view.frame import scene
from .view.tap import ViewTap


def guarded(out: Path, run: Callable[[], Any]) -> Any:
    """Run ``run()``; status.json says interrupted (Ctrl-C, or SIGTERM: ``terminated``) or
    failed if it raises."""
    try:
        return run()
    except KeyboardInterrupt as e:
        set_status(out, status="interrupted", error=stop_reason(e))
        raise
    except BaseException as e:
        set_status(out, status="failed", error=" ".join(f"{type(e).__name__}: {e}".split()))
        raise


def run_mission(scenario: Scenario, strategy: str, seed: int, out: Path,
                progress: Callable[..., None] | None = None, opts: Any = None,
                log: Callable[[str], None] | None = None, view: Any = None) -> dict:
    """One mission: direct (``opts`` None) or over MAVLink with these LoopOptions; its
    folder's status.json says at the end whether it completed. ``view``: a started
    :class:`~sim_bridge.view.server.ViewServer` that shows it live."""
    if opts is None:
        return run_direct(scenario, strategy, seed, out, progress, view=view)
    from .closed_loop import run_mavlink
    from .onboard_run import run_onboard

    fly = run_onboard if opts.planners == "onboard" else run_mavlink
    try:
        summary = guarded(out, lambda: fly(scenario, strategy, seed, out, opts, progress,
                                           log=log, view=view))
    except Terminated:
        _note_in_summary(out, error="terminated")  # the loop knows Ctrl-C only
        raise
    finish_status(out, summary.get("error"))
    return summary


def _note_in_summary(out: Path, **fields: Any) -> None:
    """Update summary.json, if the run wrote one."""
    path = Path(out) / "summary.json"
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return
    doc.update(fields)
    write_text_atomic(path, json.dumps(doc, indent=2))


def run_direct(
    scenario: Scenario,
    strategy: str,
    seed: int,
    out: Path | None,
    progress: Callable[[int, dict], None] | None = None,
    view: Any = None,
    record: bool = True,
) -> dict:
    """Fly one direct run; returns the summary written to ``summary.json`` (``out`` None:
    the same summary, and no file written). ``view``: a live view server; ``record``:
    write ``view.jsonl.gz`` (off only to measure what it costs)."""
    s = scenario.for_run(strategy, seed)
    run = make_run(s, strategy, [0], seed)
    networked = isinstance(run, NetworkedRun)
    if networked:
        run.inspect = True
    writer = RunWriter(out, s, columns=RUN_COLUMNS + (NET_METRICS if networked else ()))
    N, T_f = s.search.N, s.search.T_f
    grid, ses = run.grid, run.session
    cells = [[int(grid.cell_of[ses.fleet.current[0, i]])] for i in range(N)]
    death = [None] * N
    tap = _direct_tap(run, strategy, seed, out, view, record)
    own = (lambda i: run.knowledge.maps_of(0, i)) if networked else None
    t0 = time.perf_counter()
    error = None
    try:
        m = run.metrics()
        writer.row(0, m)
        tap.step(0, ses, m, own=own)
        if progress:
            progress(0, m)
        for t in range(T_f):
            was = ses.alive[0]
            run.step()
            for i in range(N):
                if was[i]:
                    cells[i].append(int(ses.cells()[0, i]))
                    if not ses.alive[0, i]:
                        death[i] = t + 1
            m = run.metrics()
            writer.row(t + 1, m)
            tap.step(t + 1, ses, m, own=own)
            if progress:
                progress(t + 1, m)
    except KeyboardInterrupt as e:
        error = stop_reason(e)
        raise
    except BaseException as e:
        error = f"{type(e).__name__}: {e}"
        raise
    finally:
        writer.close()
        tap.close()
        summary = _finish(run, writer, strategy, seed, cells, death,
                          time.perf_counter() - t0, error)
        if out is not None:
            finish_status(out, error)
    return summary


def _direct_tap(run: DirectRun, strategy: str, seed: int, out: Path | None, view: Any,
                record: bool) -> ViewTap:
    """The view's hook on a direct run."""
    world = run.worlds[0]
    sc = scene(run.grid, run.scenario, world.threats, run.is_target[0], strategy=strategy,
               seed=seed, transport="direct", folder=None if out is None else str(out),
               own_maps=isinstance(run, NetworkedRun))
    return ViewTap(out, sc, run.is_target[0], view, record)


def finish_status(out: Path, error: str | None) -> None:
    """status.json at the end of a run: complete, or why not."""
    status = ("complete" if not error else
              "interrupted" if error in ("interrupted", "terminated") else "failed")
    set_status(out, status=status, error=error)


def _finish(run: DirectRun, writer: RunWriter, strategy: str, seed: int, cells: list,
            death: list, elapsed: float, error: str | None) -> dict:
    """summary.json, map.png and the flown paths of a finished (or stopped) run."""
    s, ses, world = run.scenario, run.session, run.worlds[0]
    summary = writer.summary({
        "transport": "direct",
        "strategy": strategy,
        "seed": seed,
        "steps": s.search.T_f,
        "elapsed_s": elapsed,
        "error": error,
        "targets": world.targets.tolist(),
        "threats": world.threats.tolist(),
        "vehicles": [
            {"index": i, "alive": death[i] is None, "lost_at_step": death[i], "cells": cells[i]}
            for i in range(s.search.N)
        ],
    })
    if isinstance(run, NetworkedRun):  # each UAV's radio and how far its map strayed
        nets = run.network_summary()
        for v, net in zip(summary["vehicles"], nets):
            v["network"] = net
        worst = max(range(len(nets)), key=lambda i: nets[i]["mean_map_disagreement"])
        summary["own_map"] = {"file": "map-own.png", "vehicle": worst}
        summary = writer.summary({k: v for k, v in summary.items()
                                  if k not in ("scenario", "steps_done", "final")})
    if writer.out is None:
        return summary
    if isinstance(run, NetworkedRun):
        P, _, zeta = run.knowledge.maps_of(0, worst)
        plot_map(writer.out / "map-own.png", run.grid, s, P, zeta, run.is_target[0],
                 world.threats, [cells[worst]], [death[worst] is not None],
                 f"UAV {worst}'s own map (the one furthest from the fused map), t = {ses.t}")
    plot_map(
        writer.out / "map.png", run.grid, s, ses.maps.target_probability[0],
        ses.maps.confirmed[0], run.is_target[0], world.threats, cells,
        [d is not None for d in death],
        f"{s.name}, {strategy}, seed {seed}, t = {ses.t}",
    )
    write_flown_paths(writer.out, s, cells, ses.maps.confirmed[0], world.threats)
    return summary


def open_loop_plan(scenario: Scenario, strategy: str) -> tuple[Any, Any]:
    """The open-loop plan of a scenario (the planner with no sensing, from the prior maps
    and the threats, known a priori) and the world whose threats it avoids."""
    from mission_ctrl.search.open_loop import plan_open_loop
    from mission_ctrl.search.seeding import tie_keys

    from .world import World

    q, seed = scenario.search, scenario.experiment.seed
    world = World.draw(scenario, seed, 0)  # the threats are known a priori; targets are not used
    plan = plan_open_loop(q.grid(), q.strategy_params(strategy), world.threat,
                          q.N, q.T_f, tie_keys(seed, 0, q.T_f, q.N), q.p0)
    return plan, world


def write_plan_files(scenario: Scenario, plan: Any, world: Any, autopilot: str,
                     formats: list[str], out: Path) -> list[Path]:
    """``coopsearch plan``'s folder: the open-loop ``plan`` as mission files in ``out``
    (and config.toml, status.json); returns the mission files written."""
    import numpy as np

    q = scenario.search
    set_status(out, "plan", "running")
    write_text_atomic(out / "config.toml", scenario.to_toml())
    files = write_flown_paths(out, scenario, [list(plan.cells[:, i]) for i in range(q.N)],
                              np.zeros(q.cells, dtype=bool), world.threats, autopilot,
                              formats)
    set_status(out, status="complete")
    return files
