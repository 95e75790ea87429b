"""Batches of runs of one strategy: the shared-map runner, or the networked one when the
strategy's radio is not perfect (``comm_*`` keys of the scenario or of the variant)."""

from __future__ import annotations

from typing import Callable, Sequence

import numpy as np

from .direct_run import METRICS, DirectRun, RunMetrics
from .networked_run import NET_METRICS, NetworkedRun
from .radio import comm_of
from .scenario import Scenario

__all__ = ["METRICS", "NET_METRICS", "RunMetrics", "chunks", "make_run", "run_batch"]

NET_CHUNK_BYTES = 512 * 2**20  # what the runs stepped together under a radio may take
NET_BYTES_PER_UAV_CELL = 80  # per-UAV maps and the planner's work on them (measured: 73)


def make_run(scenario: Scenario, strategy: str, runs: Sequence[int],
             seed: int | None = None) -> DirectRun:
    """The runner of ``strategy``: shared maps with perfect communication (the paper's,
    exactly), per-UAV maps and the radio otherwise."""
    comm = comm_of(scenario.comm, strategy)
    if comm.perfect:
        return DirectRun(scenario, strategy, runs, seed)
    return NetworkedRun(scenario, strategy, runs, comm, seed)


def chunks(scenario: Scenario, strategy: str, runs: Sequence[int]) -> list[Sequence[int]]:
    """The runs stepped together: all of them with the shared map; under a radio, as many
    as fit in :data:`NET_CHUNK_BYTES` (each UAV keeps its own maps), at least one. A run's
    numbers do not depend on the runs stepped with it."""
    q = scenario.search
    if comm_of(scenario.comm, strategy).perfect:
        return [runs]
    per_run = q.N * q.Lx * q.Ly * NET_BYTES_PER_UAV_CELL
    size = max(1, NET_CHUNK_BYTES // per_run)
    return [runs[lo:lo + size] for lo in range(0, len(runs), size)]


def run_batch(
    scenario: Scenario,
    strategy: str,
    runs: Sequence[int],
    seed: int | None = None,
    record_paths: bool = False,
    on_step: Callable[[int], None] | None = None,
) -> RunMetrics:
    """Run ``strategy`` on the given run indices of ``seed`` (default: the scenario's), in
    :func:`chunks`."""
    return RunMetrics.concat([_run_chunk(scenario, strategy, c, seed, record_paths, on_step)
                              for c in chunks(scenario, strategy, list(runs))])


def _run_chunk(scenario: Scenario, strategy: str, runs: Sequence[int], seed: int | None,
               record_paths: bool, on_step: Callable[[int], None] | None) -> RunMetrics:
    run = make_run(scenario, strategy, runs, seed)
    R, T_f, N = len(run.runs), scenario.search.T_f, scenario.search.N
    names = METRICS + (NET_METRICS if isinstance(run, NetworkedRun) else ())
    out = {m: np.zeros((R, T_f + 1)) for m in names}
    paths = np.zeros((R, T_f + 1, N), dtype=np.int64) if record_paths else None

    def record(t: int) -> None:
        for m, v in run.metrics().items():
            out[m][:, t] = v
        if paths is not None:
            paths[:, t] = run.session.fleet.current

    record(0)
    for t in range(T_f):
        run.step()
        record(t + 1)
        if on_step is not None:
            on_step(t + 1)
    return RunMetrics(runs=run.runs, paths=paths, **out)
