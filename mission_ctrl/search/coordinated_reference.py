"""The straightforward ``coordinated`` planner: one run, plain loops, every path.

The test oracle of :mod:`.strategies.coordinated`: the survival table by value iteration over a
dict of states, the look-ahead as the full tree of 3^T paths walked recursively (no
merging of states), the rewards of eqs. 17-18 and rho_f2 in Python floats, the claims in
a dict, the UAVs in turn by index. Slow by design; never used by the runners.
"""

from __future__ import annotations

import math
import numpy as np

from .grid import Grid
from .strategies import TIE_TOLERANCE
from .strategies.coordinated import SURVIVAL_STEPS, CoordinatedParams


def survival_table(grid: Grid, K: np.ndarray) -> dict[int, float]:
    """S(s) for every viable state: the best chance to survive SURVIVAL_STEPS moves."""
    states = [s for s in range(grid.n_states) if grid.viable[s]]
    S = {s: 1.0 for s in states}
    for _ in range(SURVIVAL_STEPS):
        nxt = {}
        for s in states:
            best = 0.0
            for m in range(3):
                n = int(grid.succ[s, m])
                if n != grid.sentinel:
                    best = max(best, (1.0 - float(K[grid.cell_of[n]])) * S[n])
            nxt[s] = best
        S = nxt
    return S


def cell_reward(p: CoordinatedParams, P: float, chi: float, zeta: bool, k: float) -> float:
    """g of one cell: w_f (rho_f + w_f2 rho_f2) + w_e rho_e; rho_f2 only where k = 0."""
    rho_f = rho_f2 = 0.0
    if not zeta:
        if P >= p.beta:
            rho_f = ((p.pc - p.pf) * P + p.pf) * p.pi_t
        else:
            after = p.pc * P / (p.pc * P + p.pf * (1.0 - P)) if P > 0 else 0.0
            if after >= p.beta and k == 0:
                rho_f2 = ((p.pc - p.pf) * P + p.pf) * ((p.pc - p.pf) * after + p.pf) * p.pi_t
    return p.w_f * (rho_f + p.w_f2 * rho_f2) + p.w_e * (0.5 * (1.0 - chi))


def best_path(grid: Grid, p: CoordinatedParams, state: int, depth: int, g: dict[int, float],
              K: np.ndarray, S: dict[int, float], live_levels: int) -> tuple[float, list[int]]:
    """The value of the best path from ``state`` (already entered at level ``depth``) and
    its cells after it; ``-inf`` if no viable path."""
    c = int(grid.cell_of[state])
    reward = g[c] if depth < live_levels else 0.0
    if depth == p.T - 1:
        return reward + (1.0 - float(K[c])) * (p.w_t * p.pi_v * S[state]), []
    best, path = -math.inf, []
    for m in range(3):  # first best in move order, as the vectorised argmax
        n = int(grid.succ[state, m])
        if n == grid.sentinel:
            continue
        v, rest = best_path(grid, p, n, depth + 1, g, K, S, live_levels)
        if v > best:
            best, path = v, [int(grid.cell_of[n])] + rest
    if best == -math.inf:
        return best, []
    return reward + (1.0 - float(K[c])) * best, path


def reference_coordinated(grid: Grid, p: CoordinatedParams, P: np.ndarray, chi: np.ndarray,
                          zeta: np.ndarray, K: np.ndarray, committed: np.ndarray,
                          alive: np.ndarray, t: int, keys: np.ndarray,
                          values_out: list | None = None) -> list[int]:
    """The move index of every vehicle (N,), deciding in turn with claims; each vehicle's
    three values are appended to ``values_out`` if given."""
    S = survival_table(grid, K)
    weight = {c: 1.0 for c in range(grid.n_cells)}
    for j, s in enumerate(committed):
        if alive[j]:
            weight[int(grid.cell_of[s])] *= p.claim
    live_levels = max(p.T_f - t - 1, 0)
    moves = []
    for j, s in enumerate(committed):
        g = {c: cell_reward(p, float(P[c]), float(chi[c]), bool(zeta[c]), float(K[c])) * weight[c]
             for c in range(grid.n_cells)}
        values, paths = [], []
        for m in range(3):
            n = int(grid.succ[int(s), m])
            if n == grid.sentinel:
                values.append(-math.inf)
                paths.append([])
                continue
            v, rest = best_path(grid, p, n, 0, g, K, S, live_levels)
            values.append(v)
            paths.append([int(grid.cell_of[n])] + rest)
        if values_out is not None:
            values_out.append(values)
        top = max(values)
        tied = [m for m in range(3) if values[m] >= top - TIE_TOLERANCE]
        move = max(tied, key=lambda m: keys[j][m])
        moves.append(move)
        if alive[j] and top > -math.inf:  # the first best path is claimed
            for c in paths[values.index(top)]:
                weight[c] *= p.claim
    return moves
