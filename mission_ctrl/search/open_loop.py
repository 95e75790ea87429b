"""An open-loop plan: the search planned in advance, for vehicles that fly without a link.

With no sensing, the target-probability map stays at its prior and nobody is known to be
lost, so the planner is driven by exploration (certainty grows where the team has planned
to go) and threat avoidance alone. What the plan is worth is then an expectation over the
threats' draws: a vehicle scans the cells of its path for as long as it survives.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .grid import Grid
from .session import SearchSession
from .strategies import StrategyParams


@dataclass
class OpenLoopPlan:
    states: np.ndarray  # (T_f + 1, N): each vehicle's state at t = 0..T_f
    cells: np.ndarray  # (T_f + 1, N) its cell
    expected_coverage: float  # expected number of cells scanned at least once
    expected_uncertainty: float  # expected U(T_f), eq. 28
    expected_survivors: float  # expected UAVs alive at T_f


def plan_open_loop(grid: Grid, params: StrategyParams, threat: np.ndarray, N: int, T_f: int,
                   keys: np.ndarray, p0: float = 0.5) -> OpenLoopPlan:
    """Every vehicle's path for T_f steps, and the plan's expected value."""
    ses = SearchSession(grid, params, threat, N, p0)
    states = np.empty((T_f + 1, N), dtype=np.int64)
    states[0] = ses.fleet.current[0]
    for t in range(T_f):
        ses.decide(keys[t][None])
        ses.assume_scanned(ses.advance()[0])  # expected certainty grows where the team goes
        ses.end_step()
        states[t + 1] = ses.fleet.current[0]
    cells = grid.cell_of[states]
    k = np.asarray(threat, dtype=float).reshape(-1)
    C = grid.n_cells
    none_scanned = np.ones(C)  # P(no scan of the cell by anyone)
    residual = np.ones(C)  # E[prod over scans of 1/2] = E[1 - chi]
    survivors = 0.0
    for i in range(N):
        alive_before = 1.0  # P(vehicle i alive when it scans at step t)
        by_cell: dict[int, list[float]] = {}
        for t in range(1, T_f + 1):
            c = int(cells[t, i])
            by_cell.setdefault(c, []).append(alive_before)  # P(n >= j) for its j-th scan
            alive_before *= 1.0 - k[c]
        survivors += alive_before
        for c, p_at_least in by_cell.items():
            p = [1.0, *p_at_least, 0.0]  # P(n >= j), j = 0..m+1
            expect = sum(0.5 ** j * (p[j] - p[j + 1]) for j in range(len(p) - 1))
            residual[c] *= expect
            none_scanned[c] *= 1.0 - p_at_least[0]
    return OpenLoopPlan(
        states=states, cells=cells,
        expected_coverage=float((1.0 - none_scanned).sum()),
        expected_uncertainty=float(residual.sum() / C),
        expected_survivors=float(survivors),
    )
