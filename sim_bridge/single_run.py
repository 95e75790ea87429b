"""One mission, step by step, writing its folder as it goes (``coopsearch run``).

The direct transport steps world and planner in memory; run ``0`` of seed ``S`` is the
same as run 0 of an experiment with seed ``S``.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Callable

from .direct import DirectRun
from .output import RunWriter, plot_map, write_flown_paths
from .scenario import Scenario


def run_direct(
    scenario: Scenario,
    strategy: str,
    seed: int,
    out: Path,
    progress: Callable[[int, dict], None] | None = None,
) -> dict:
    """Fly one direct run; returns the summary written to ``summary.json``."""
    s = scenario.for_run(strategy, seed)
    run = DirectRun(s, strategy, [0], seed)
    writer = RunWriter(out, s)
    N, T_f = s.search.N, s.search.T_f
    grid, ses = run.grid, run.session
    cells = [[int(grid.cell_of[ses.fleet.current[0, i]])] for i in range(N)]
    death = [None] * N
    t0 = time.perf_counter()
    error = None
    try:
        m = run.metrics()
        writer.row(0, m)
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
            if progress:
                progress(t + 1, m)
    except KeyboardInterrupt:
        error = "interrupted"
        raise
    finally:
        writer.close()
        summary = _finish(run, writer, strategy, seed, cells, death,
                          time.perf_counter() - t0, error)
    return summary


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
    plot_map(
        writer.out / "map.png", run.grid, s, ses.maps.target_probability[0],
        ses.maps.confirmed[0], run.is_target[0], world.threats, cells,
        [d is not None for d in death],
        f"{s.name}, {strategy}, seed {seed}, t = {ses.t}",
    )
    write_flown_paths(writer.out, s, cells, ses.maps.confirmed[0], world.threats)
    return summary
