"""The straightforward planner: one run, one vehicle at a time, formulas as printed.

It is the test oracle of the vectorised look-ahead planner (:mod:`.strategies.lookahead`) and the baseline of the
benchmarks: l_j by breadth-first search from each vehicle at every step, every one of the
3^(T-1) continuations enumerated, eqs. 14 and 21-25 evaluated term by term in Python
floats. Slow by design; never used by the runners.
"""

from __future__ import annotations

import itertools
from collections import deque

import numpy as np

from .grid import Grid
from .strategies import TIE_TOLERANCE, PlannerParams, StrategyParams


def steps_to_cells(grid: Grid, start: int) -> dict[int, int]:
    """Least moves from ``start`` to every reachable cell, through viable states."""
    seen = {start: 0}
    best: dict[int, int] = {int(grid.cell_of[start]): 0}
    queue = deque([start])
    while queue:
        s = queue.popleft()
        for m in range(3):
            n = int(grid.succ[s, m])
            if n == grid.sentinel or n in seen:
                continue
            seen[n] = seen[s] + 1
            best.setdefault(int(grid.cell_of[n]), seen[n])
            queue.append(n)
    return best


def _paths(grid: Grid, first: int, T: int):
    """The cells of every viable T-move path that begins with state ``first``."""
    for cont in itertools.product(range(3), repeat=T - 1):
        path = [first]
        for m in cont:
            path.append(int(grid.succ[path[-1], m]))
        if grid.sentinel not in path:
            yield [int(grid.cell_of[s]) for s in path]


def reference_values(
    grid: Grid,
    p: PlannerParams,
    P: np.ndarray,
    chi: np.ndarray,
    zeta: np.ndarray,
    K: np.ndarray,
    committed: np.ndarray,
    alive: np.ndarray,
    t: int,
) -> np.ndarray:
    """phi of eq. 25 for each vehicle's three moves, ``(N, 3)``, -inf where impossible."""
    N = len(committed)
    live = int(np.sum(alive))
    beta = p.theta * p.pf / (p.theta * p.pf + (1 - p.theta) * p.pc)
    unconfirmed = float(sum(P[c] for c in range(len(P)) if not zeta[c]))

    def nbar(tau: int) -> float:
        return unconfirmed / live * max(p.T_f - tau, 0) / p.T_f

    def rho_f(c: int) -> float:  # eq. 17
        if not zeta[c] and P[c] >= beta:
            return ((p.pc - p.pf) * P[c] + p.pf) * p.pi_t
        return 0.0

    def rho_e(c: int) -> float:  # eq. 18
        return 0.5 * (1 - chi[c])

    reach = [steps_to_cells(grid, int(committed[j])) if alive[j] else {} for j in range(N)]

    def rho_c(i: int, c: int) -> float:  # eq. 20, 26, 27
        force = 0.0
        for j in range(N):
            if j != i and alive[j] and c in reach[j]:
                if p.force_cutoff and reach[j][c] > p.force_cutoff:
                    continue
                force += 1.0 / (reach[j][c] + p.force_offset)
        return -force

    def value_of(i: int, cells: list[int]) -> float:
        if p.T == 1:  # eq. 14
            c = cells[0]
            rho_t = (1 - K[c]) * (p.pi_v + nbar(t + 1) * p.pi_t)  # eq. 19
            return p.w_f * rho_f(c) + p.w_e * rho_e(c) + p.w_t * rho_t + p.w_c * rho_c(i, c)
        value = 0.0  # eqs. 21-24 with eq. 22's time-t values
        for m, c in enumerate(cells):
            alive_to_here = float(np.prod([1 - K[cc] for cc in cells[:m]]))
            value += alive_to_here * (p.w_f * rho_f(c) + p.w_e * rho_e(c) + p.w_c * rho_c(i, c))
        survive_all = float(np.prod([1 - K[cc] for cc in cells]))
        return value + p.w_t * survive_all * (p.pi_v + nbar(t + p.T) * p.pi_t)  # eq. 23

    out = np.full((N, 3), -np.inf)
    for i in range(N):
        for u in range(3) if alive[i] else ():
            first = int(grid.succ[committed[i], u])
            if first != grid.sentinel:
                out[i, u] = max((value_of(i, cells) for cells in _paths(grid, first, p.T)),
                                default=-np.inf)
    return out


def reference_decide(
    grid: Grid,
    p: StrategyParams,
    P: np.ndarray,
    chi: np.ndarray,
    zeta: np.ndarray,
    K: np.ndarray,
    committed: np.ndarray,
    alive: np.ndarray,
    t: int,
    keys: np.ndarray,
) -> np.ndarray:
    """Next committed state of each vehicle of one run, ``(N,)``: by the look-ahead rule,
    or for ``random`` (``p.kind``) uniformly among the viable moves."""
    N = len(committed)
    out = np.array(committed, dtype=np.int64)
    values = None
    if p.kind != "random":
        assert isinstance(p, PlannerParams)
        values = reference_values(grid, p, P, chi, zeta, K, committed, alive, t)
    for i in range(N):
        if not alive[i]:
            continue
        options = [u for u in range(3) if grid.succ[committed[i], u] != grid.sentinel]
        if values is not None:
            top = max(values[i, u] for u in options)
            options = [u for u in options if values[i, u] >= top - TIE_TOLERANCE]
        u = max(options, key=lambda m: keys[i, m])
        out[i] = grid.succ[committed[i], u]
    return out
