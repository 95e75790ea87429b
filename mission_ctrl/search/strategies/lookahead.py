"""The paper's look-ahead planner (eqs. 14 and 21-27), shared by ``greedy`` and
``cooperative``: its parameters, its look-ahead tree and its decision values.

A UAV's value of each of its three next moves is the best T-step path that begins with
it: rewards for target confirmation (eq. 17), exploration (eq. 18) and cooperation (the
rivaling force, eqs. 26-27, weighted ``w_c``), survival weighted by the threat map
(eq. 3), and what is left of the mission at the end of the path (eq. 23). ``greedy`` is
eq. 14: T = 1 and no cooperation reward; ``cooperative`` is eqs. 21-25.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from typing import ClassVar, Mapping

import numpy as np

from ..grid import DX, DY, N_ORIENT, Grid
from ..maps import SearchMaps
from ..reach import reach_for
from ..rewards import (
    exploration_reward,
    n_bar,
    rivaling_force,
    target_confirmation_reward,
)
from .base import Limit, Strategy, StrategyParams, choose, of_vehicles

MAX_T = 8  # the deepest look-ahead (3^8 = 6561 paths from each candidate cell)
T_LIMIT: Limit = (lambda T: 1 <= T <= MAX_T, f"must be in 1..{MAX_T}")


@dataclass(frozen=True)
class PlannerParams(StrategyParams):
    """The look-ahead planner's parameters (defaults: the paper's Section V)."""

    kind: str = "lookahead"
    T: int = 3  # look-ahead depth
    w_f: float = 1.0  # target confirmation weight
    w_e: float = 1.0  # exploration weight
    w_t: float = 1.0  # threat avoidance / survival weight
    w_c: float = 1.0  # cooperation (rivaling force) weight
    pi_t: float = 1.0  # value of a confirmed target
    pi_v: float = 1.0  # value of a surviving UAV
    force_offset: float = 1.0  # eq. 26 denominator l_j + offset
    # approximation, off when 0: vehicles more than this many moves away exert no force
    force_cutoff: int = 0
    limits: ClassVar[Mapping[str, Limit]] = {
        "T": T_LIMIT,
        "force_cutoff": (lambda c: c >= 0, "must be >= 0 (0: off)"),
        "force_offset": (lambda o: o > 0, "must be > 0"),
    }


def look_ahead_tree(grid: Grid, committed: np.ndarray, T: int) -> list[np.ndarray]:
    """States of the look-ahead tree, one array per depth m = 1..T.

    Depth m has shape ``committed.shape + (3**m,)``; impossible nodes hold the sentinel.
    """
    levels = [grid.succ[committed]]
    for _ in range(T - 1):
        prev = levels[-1]
        levels.append(grid.succ[prev].reshape(prev.shape[:-1] + (-1,)))
    return levels


@lru_cache(maxsize=16)
def tree_cells(T: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Where the look-ahead tree's nodes lie, relative to the committed cell.

    For each committed orientation o: ``node_cell[o, q]`` indexes the distinct cell offsets
    ``(dx[o, u], dy[o, u])`` of node q (nodes in :func:`look_ahead_tree` order). Many paths
    cross the same cells (39 nodes on at most 23 cells at T = 3; 1092 on at most 120 at
    T = 6), so
    rewards and forces are computed once per distinct cell.
    """
    per_o = []
    for o in range(N_ORIENT):
        heading = np.array([o])
        x = np.zeros(1, dtype=np.int64)
        y = np.zeros(1, dtype=np.int64)
        xs, ys = [], []
        for _ in range(T):
            heading = ((heading[:, None] + np.array([-1, 0, 1])) % N_ORIENT).reshape(-1)
            x = np.repeat(x, 3) + DX[heading]
            y = np.repeat(y, 3) + DY[heading]
            xs.append(x)
            ys.append(y)
        offsets = np.stack((np.concatenate(xs), np.concatenate(ys)), axis=1)
        uniq, inverse = np.unique(offsets, axis=0, return_inverse=True)
        per_o.append((uniq, inverse.reshape(-1)))
    U = max(len(u) for u, _ in per_o)
    dx = np.zeros((N_ORIENT, U), dtype=np.int64)
    dy = np.zeros((N_ORIENT, U), dtype=np.int64)
    node_cell = np.stack([inv for _, inv in per_o])
    for o, (uniq, _) in enumerate(per_o):
        dx[o, : len(uniq)], dy[o, : len(uniq)] = uniq[:, 0], uniq[:, 1]
    for a in (dx, dy, node_cell):
        a.setflags(write=False)
    return node_cell, dx, dy


def distinct_tree_cells(grid: Grid, states: np.ndarray, T: int) -> tuple[np.ndarray, np.ndarray]:
    """The distinct cells of the look-ahead tree of each state, ``states.shape + (U,)``
    (:func:`tree_cells` order), the sentinel cell where off the grid; and which are on it."""
    _, dx, dy = tree_cells(T)
    o = states % N_ORIENT
    x = (states // N_ORIENT) % grid.Lx
    y = (states // N_ORIENT) // grid.Lx
    ux, uy = x[..., None] + dx[o], y[..., None] + dy[o]
    inside = (ux >= 0) & (ux < grid.Lx) & (uy >= 0) & (uy < grid.Ly)
    return np.where(inside, uy * grid.Lx + ux, grid.n_cells), inside


def decision_values(
    grid: Grid,
    params: PlannerParams,
    maps: SearchMaps,
    committed: np.ndarray,
    alive: np.ndarray,
    t: int,
    who: np.ndarray | None = None,
) -> np.ndarray:
    """phi(x, y, t+1) of eq. 25 for the three candidate moves, ``(R, n, 3)``, of the
    vehicles ``who`` (default: all N; ``(n,)``, or per run ``(R, n)``: see :func:`.base.of_vehicles`;
    the others still exert their rivaling force).

    Impossible moves are ``-inf``. Computed by a backward recursion over the look-ahead
    tree, ``V_m = g(c_m) + (1 - k(c_m)) max V_{m+1}``, with
    ``V_T = g(c_T) + (1 - k(c_T)) w_t (pi_v + n_bar(t+T) pi_t)`` and
    ``g = w_f rho_f + w_e rho_e + w_c rho_c``: expanded, it is eq. 24 (with eq. 22's
    time-t values) maximised over the paths of eq. 25. For T = 1 it is eq. 14.
    """
    P, zeta = maps.target_probability, maps.confirmed
    R = committed.shape[0]
    mine = of_vehicles(committed, who)
    N = mine.shape[1]
    C = grid.n_cells
    p = params
    live = alive.sum(axis=1)
    terminal = p.w_t * (p.pi_v + n_bar(P, zeta, live, t + p.T, p.T_f) * p.pi_t)  # eq. 23

    levels = look_ahead_tree(grid, mine, p.T)
    sizes = [lv.shape[-1] for lv in levels]
    possible = np.concatenate(levels, axis=-1) != grid.sentinel  # (R, N, Q)
    cells, inside = distinct_tree_cells(grid, mine, p.T)  # (R, N, U)
    # rewards at time t on those cells only (off-grid ones are never a possible node)
    at = np.where(inside, cells, 0) + (np.arange(R) * C)[:, None, None]  # into (R, C) maps
    g_cell = p.w_f * target_confirmation_reward(
        P.reshape(-1).take(at), zeta.reshape(-1).take(at), p.pc, p.pf, p.beta, p.pi_t
    )
    g_cell += p.w_e * exploration_reward(maps.certainty.reshape(-1).take(at))
    survive = 1.0 - maps.threat.reshape(-1).take(at)
    if p.w_c != 0.0:
        g_cell -= p.w_c * rivaling_force(
            reach_for(grid.Lx, grid.Ly), p.force_offset, committed, alive, cells, who, cutoff=p.force_cutoff
        )
    # each node's cell among the distinct ones, as a flat index into (R, N, U)
    U = cells.shape[-1]
    nodes = tree_cells(p.T)[0][mine % N_ORIENT] + (np.arange(R * N) * U).reshape(R, N, 1)
    g = np.where(possible, g_cell.reshape(-1).take(nodes), -np.inf)
    s = np.where(possible, survive.reshape(-1).take(nodes), 1.0)
    bounds = np.cumsum([0] + sizes)
    lo, hi = bounds[-2], bounds[-1]
    V = g[..., lo:hi] + s[..., lo:hi] * terminal[:, None, None]
    for m in range(p.T - 2, -1, -1):
        lo, hi = bounds[m], bounds[m + 1]
        kids = V.reshape(R, N, hi - lo, 3)
        best_child = np.maximum(np.maximum(kids[..., 0], kids[..., 1]), kids[..., 2])
        V = g[..., lo:hi] + s[..., lo:hi] * best_child
    return V



class LookAhead(Strategy):
    """The look-ahead rule: each UAV takes its move of best decision value (eq. 25),
    ties broken by the keys. ``greedy`` and ``cooperative`` are this rule with their
    own pinned values."""

    kind = "lookahead"
    Params = PlannerParams

    def moves(self, grid: Grid, params: StrategyParams, maps: SearchMaps, committed: np.ndarray,
              alive: np.ndarray, t: int, keys: np.ndarray, who: np.ndarray | None = None
              ) -> np.ndarray:
        assert isinstance(params, PlannerParams)
        return choose(decision_values(grid, params, maps, committed, alive, t, who), keys)
