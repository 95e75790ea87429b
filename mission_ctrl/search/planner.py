"""Path decisions of the three strategies (paper Sec. III-IV, settled by MODEL.md).

Pipeline with q = 1: at step t every live UAV has a committed next state (the state its
move u(t) leads to). It decides u(t+1), choosing among the viable successors of that
committed state, from the shared maps at time t. All vehicles of all runs decide at once:
arrays carry a run axis R and a vehicle axis N.

- ``random``: a uniformly random viable move;
- ``greedy``: eq. 14 with ``w_c = 0`` and ``T = 1``;
- ``cooperative``: eqs. 21-25, the best T-step path from each candidate cell, with the
  rivaling force (eqs. 26-27) as cooperation reward.

Ties are broken uniformly at random with caller-supplied keys ``(R, N, 3)`` in [0, 1):
among the tied (or, for ``random``, the viable) moves, the one with the largest key wins.
Feeding the same keys gives the same decisions, which is what makes a run reproducible
whatever transport carries it.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from functools import lru_cache

import numpy as np

from .coordinated import coordinated_decide
from .grid import DX, DY, N_ORIENT, Grid
from .reach import reach_for
from .maps import SearchMaps, beta
from .rewards import (
    exploration_reward,
    n_bar,
    rivaling_force,
    target_confirmation_reward,
)

KINDS = ("random", "lookahead", "coordinated")
TIE_TOLERANCE = 1e-9  # decision values closer than this are ties


@dataclass(frozen=True)
class PlannerParams:
    """Everything a decision depends on besides the maps and the fleet."""

    kind: str = "lookahead"
    T: int = 3  # look-ahead depth
    T_f: int = 250  # mission length, for n-bar
    w_f: float = 1.0  # target confirmation weight
    w_e: float = 1.0  # exploration weight
    w_t: float = 1.0  # threat avoidance / survival weight
    w_c: float = 1.0  # cooperation (rivaling force) weight
    pi_t: float = 1.0  # value of a confirmed target
    pi_v: float = 1.0  # value of a surviving UAV
    pc: float = 0.8
    pf: float = 0.1
    theta: float = 0.95
    force_offset: float = 1.0  # eq. 26 denominator l_j + offset
    # approximation, off when 0: vehicles more than this many moves away exert no force
    force_cutoff: int = 0
    # the coordinated strategy's own (:mod:`.coordinated`)
    claim: float = 0.5  # a claimed cell's reward counts this much per claim
    w_f2: float = 0.0  # weight of rho_f2, the chance to confirm in two scans

    @property
    def beta(self) -> float:
        return beta(self.pc, self.pf, self.theta)

    def with_(self, **changes) -> PlannerParams:
        return replace(self, **changes)


@dataclass(frozen=True)
class Strategy:
    """A named strategy: its decision kind and the parameters it pins."""

    name: str
    kind: str
    pinned: dict = field(default_factory=dict)

    def params(self, base: PlannerParams, overrides: dict | None = None) -> PlannerParams:
        """The strategy's parameters: base, then what it pins, then explicit overrides."""
        return base.with_(kind=self.kind, **{**self.pinned, **(overrides or {})})


STRATEGIES: dict[str, Strategy] = {
    "random": Strategy("random", "random"),
    "greedy": Strategy("greedy", "lookahead", {"T": 1, "w_c": 0.0}),
    "cooperative": Strategy("cooperative", "lookahead"),
    "coordinated": Strategy("coordinated", "coordinated", {"T": 4, "pi_v": 20.0, "w_f2": 0.5}),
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


def of_vehicles(a: np.ndarray, who: np.ndarray | None) -> np.ndarray:
    """The columns of ``a`` ``(R, N)`` of the vehicles ``who``: all (None), the same ones
    in every run (``(n,)``), or its own per run (``(R, n)``: a UAV deciding on its own
    knowledge, one run per UAV)."""
    if who is None:
        return a
    who = np.asarray(who)
    return a[:, who] if who.ndim == 1 else np.take_along_axis(a, who, axis=1)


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
    vehicles ``who`` (default: all N; ``(n,)``, or per run ``(R, n)``: see :func:`of_vehicles`;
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


def choose(values: np.ndarray, keys: np.ndarray) -> np.ndarray:
    """Index of the best move, ties broken by the largest key (uniform at random)."""
    best = values.max(axis=-1, keepdims=True)
    tied = values >= best - TIE_TOLERANCE
    return np.where(tied, keys, -1.0).argmax(axis=-1)


def decide(
    grid: Grid,
    params: PlannerParams,
    maps: SearchMaps,
    committed: np.ndarray,
    alive: np.ndarray,
    t: int,
    keys: np.ndarray,
    who: np.ndarray | None = None,
) -> np.ndarray:
    """Next committed state of every vehicle (or of the vehicles ``who``), ``(R, n)``;
    dead vehicles keep theirs. ``keys`` are ``(R, n, 3)``."""
    mine, mine_alive = of_vehicles(committed, who), of_vehicles(alive, who)
    candidates = grid.succ[mine]  # (R, n, 3)
    if params.kind == "random":
        move = np.where(candidates != grid.sentinel, keys, -1.0).argmax(axis=-1)
    elif params.kind == "lookahead":
        move = choose(decision_values(grid, params, maps, committed, alive, t, who), keys)
    elif params.kind == "coordinated":
        move = coordinated_decide(grid, params, maps, committed, alive, t, keys, who, choose)
    else:
        raise ValueError(f"unknown decision kind {params.kind!r}")
    nxt = np.take_along_axis(candidates, move[..., None], axis=-1)[..., 0]
    return np.where(mine_alive, nxt, mine)
