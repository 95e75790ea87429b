"""The ``coordinated`` strategy: a planner beyond the paper's (the paper's three stay as
they are).

Each live UAV decides its move u(t+1) from the maps at time t, as the paper's planner
does, by another rule:

- **The look-ahead as a dynamic programme over states.** The 3^T paths of the next T
  moves merge where they reach the same state (x, y, o): a layered graph of far fewer
  nodes (88 instead of 120 at T = 4, 442 instead of 1092 at T = 6), solved backwards,
  ``V_m = g(c_m) + (1 - k(c_m)) max V_{m+1}`` (k: the threat map, eq. 3).
- **Rewards** ``g = w_f (rho_f + w_f2 rho_f2) + w_e rho_e``: eqs. 17-18 at time t, and
  rho_f2 (:func:`second_scan_reward`), the chance that this scan and the next one
  confirm a cell that one detection cannot (p < beta), on cells outside the attack
  regions. Rewards end with the mission.
- **Survival valued for good**, not by n-bar, which falls to zero at the end: after the
  last level a UAV is worth ``w_t pi_v S(x, y, o)``, where S is the best chance to fly
  the next :data:`SURVIVAL_STEPS` moves from that state (value iteration over the viable
  states on the static threat map, once per map), so the look-ahead sees the kinematic
  traps beyond its horizon.
- **Sequential intention sharing** instead of the rivaling force: the UAVs decide in
  turn, by index; the cell each UAV is committed to and the cells of each earlier UAV's
  best path (the first best, whatever its tie keys pick) are claimed, and a claimed cell's reward counts ``claim`` times per claim
  (0.5: one scan halves eq. 18). Under the networked model a UAV takes the same turns
  on its own maps, predicting the earlier UAVs' paths from where it last heard they were.

Ties are broken by the caller's keys as for the other strategies.

Its parameters (:class:`CoordinatedParams`) are the paper's reward weights it uses, with
its own ``claim`` and ``w_f2``; it pins ``T = 4`` and ``pi_v = 20`` over the scenario's.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from typing import ClassVar, Iterator, Mapping

import numpy as np

from ..grid import DX, DY, N_ORIENT, Grid
from ..maps import SearchMaps, bayes_update
from ..rewards import exploration_reward, target_confirmation_reward
from .base import Limit, Strategy, StrategyParams, choose, register_strategy
from .lookahead import T_LIMIT

SURVIVAL_STEPS = 40  # how far beyond its look-ahead a UAV looks for a way clear of threats
WHOLE_MAP_CELLS = 1 << 21  # runs x cells up to which g is computed on the whole maps
_MEMO_ROWS = 4096  # survival tables kept (one per threat map; 2.5 MB each on 200x200)


@dataclass(frozen=True)
class CoordinatedParams(StrategyParams):
    """The coordinated planner's parameters: the paper's weights it uses, and its own."""

    kind: str = "coordinated"
    T: int = 4  # look-ahead depth
    w_f: float = 1.0  # target confirmation weight
    w_e: float = 1.0  # exploration weight
    w_t: float = 1.0  # survival weight
    pi_t: float = 1.0  # value of a confirmed target
    pi_v: float = 20.0  # value of a surviving UAV, for good (S, after the last level)
    claim: float = 0.5  # a claimed cell's reward counts this much per claim
    w_f2: float = 0.5  # weight of rho_f2, the chance to confirm in two scans
    limits: ClassVar[Mapping[str, Limit]] = {
        "T": T_LIMIT,
        "claim": (lambda c: 0 < c <= 1, "must be in (0, 1] (1: no claims)"),
        "w_f2": (lambda w: w >= 0, "must be >= 0"),
    }


@dataclass(frozen=True)
class Layers:
    """The layered look-ahead graph from a committed state, for each orientation.

    Level m (m = 0..T-1, the states m + 1 moves ahead) holds the distinct relative
    states ``(dx, dy, o)``, padded to one width over the 8 start orientations; level 0
    is the three moves (l, f, r) in order. ``kids[m][o0, q]`` indexes level m + 1.
    """

    dx: tuple[np.ndarray, ...]  # per level, (8, Q_m)
    dy: tuple[np.ndarray, ...]
    o: tuple[np.ndarray, ...]
    real: tuple[np.ndarray, ...]  # (8, Q_m) bool: not padding
    kids: tuple[np.ndarray, ...]  # per level but the last, (8, Q_m, 3)


def _levels_from(o0: int, T: int) -> tuple[list[list[tuple[int, int, int]]], list[list[tuple]]]:
    levels, kids, frontier = [], [], [(0, 0, o0)]
    for _ in range(T):
        index: dict[tuple[int, int, int], int] = {}
        links = []
        for x, y, h in frontier:
            row = []
            for m in range(3):
                h2 = (h + m - 1) % N_ORIENT
                row.append(index.setdefault((x + int(DX[h2]), y + int(DY[h2]), h2), len(index)))
            links.append(tuple(row))
        if levels:
            kids.append(links)
        levels.append(list(index))
        frontier = levels[-1]
    return levels, kids


@lru_cache(maxsize=16)
def layers(T: int) -> Layers:
    per_o = [_levels_from(o0, T) for o0 in range(N_ORIENT)]
    out: list[list[np.ndarray]] = [[], [], [], [], []]
    for m in range(T):
        a = np.zeros((4, N_ORIENT, max(len(lv[m]) for lv, _ in per_o)), dtype=np.int64)
        for o0, (levels, _) in enumerate(per_o):
            a[:3, o0, : len(levels[m])] = np.array(levels[m]).T
            a[3, o0, : len(levels[m])] = 1
        out[0].append(a[0])
        out[1].append(a[1])
        out[2].append(a[2])
        out[3].append(a[3].astype(bool))
        if m < T - 1:
            k = np.zeros((N_ORIENT, a.shape[2], 3), dtype=np.int64)
            for o0, (_, links) in enumerate(per_o):
                k[o0, : len(links[m])] = np.array(links[m])
            out[4].append(k)
    for group in out:
        for arr in group:
            arr.setflags(write=False)
    return Layers(*(tuple(g) for g in out))


def second_scan_reward(P: np.ndarray, zeta: np.ndarray, pc: float, pf: float, beta: float,
                       pi_t: float) -> np.ndarray:
    """rho_f2: where p < beta but one detection would lift it to beta or more, the chance
    of a detection now times rho_f (eq. 17) of the cell after it."""
    after = bayes_update(P, True, pc, pf)  # eq. 7 after a detection
    return np.where(~zeta & (P < beta) & (after >= beta),
                    ((pc - pf) * P + pf) * ((pc - pf) * after + pf) * pi_t, 0.0)


def cell_rewards(P: np.ndarray, chi: np.ndarray, zeta: np.ndarray, k: np.ndarray,
                 p: CoordinatedParams) -> np.ndarray:
    """``g`` of cells from their values of the maps at time t (any shape, elementwise)."""
    rho_f = target_confirmation_reward(P, zeta, p.pc, p.pf, p.beta, p.pi_t)
    # the second scan is counted only where it costs no threat draw: elsewhere the look-ahead
    # would take the first entry's risk for a reward that needs a second one
    rho_f2 = np.where(k > 0, 0.0, second_scan_reward(P, zeta, p.pc, p.pf, p.beta, p.pi_t))
    return p.w_f * (rho_f + p.w_f2 * rho_f2) + p.w_e * exploration_reward(chi)


_survival_memo: dict[tuple[int, int, bytes], np.ndarray] = {}


def survival_of(grid: Grid, threat: np.ndarray) -> np.ndarray:
    """S for one threat map ``(C,)``: ``S(s) = max over moves of (1 - k(c')) S(s')``,
    SURVIVAL_STEPS times from S = 1, ``(S + 1,)`` (the sentinel 0)."""
    key = (grid.Lx, grid.Ly, np.ascontiguousarray(threat, dtype=float).tobytes())
    got = _survival_memo.get(key)
    if got is None:
        into = np.append(1.0 - threat, 0.0)[grid.cell_of[grid.succ]]  # (S + 1, 3)
        got = np.append(np.ones(grid.n_states), 0.0)
        for _ in range(SURVIVAL_STEPS):
            got = (into * got[grid.succ]).max(axis=-1)
            got[-1] = 0.0
        if len(_survival_memo) >= _MEMO_ROWS:
            _survival_memo.clear()
        _survival_memo[key] = got
    return got


def survival(grid: Grid, threat: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """S of each run's threat map: distinct tables ``(D, S + 1)`` and each run's row
    ``(R,)`` (runs, or a team's UAVs, that share a map share a table)."""
    rows, out = np.empty(threat.shape[0], dtype=np.int64), []
    for r, k in enumerate(threat):
        if r and np.array_equal(k, threat[r - 1]):  # a team's copies of one map, in a row
            rows[r] = rows[r - 1]
            continue
        rows[r] = len(out)
        out.append(survival_of(grid, k))
    return np.stack(out), rows


@dataclass
class Team:
    """What one round of turns works on: the maps at time t, the claims, the survival
    tables, and how many look-ahead levels the mission still rewards."""

    maps: SearchMaps
    params: CoordinatedParams
    weight: np.ndarray  # (R, C + 1), claims: reward multiplier
    alive_value: np.ndarray  # (D, S + 1): w_t pi_v S
    table_row: np.ndarray  # (R,)
    live_levels: int
    g: np.ndarray | None = None  # (R, C + 1), g of every cell, when the maps are small

    def rewards(self, r: np.ndarray, c: np.ndarray) -> np.ndarray:
        """g times the claims at cells ``c`` of runs ``r`` (the sentinel cell: any value)."""
        if self.g is not None:
            return self.g[r, c] * self.weight[r, c]
        m, cs = self.maps, np.minimum(c, self.weight.shape[1] - 2)
        g = cell_rewards(m.target_probability[r, cs], m.certainty[r, cs], m.confirmed[r, cs],
                         m.threat[r, cs], self.params)
        return g * self.weight[r, c]

    def survive(self, r: np.ndarray, c: np.ndarray) -> np.ndarray:
        return 1.0 - self.maps.threat[r, np.minimum(c, self.weight.shape[1] - 2)]


def plan(grid: Grid, T: int, start: np.ndarray, team: Team, runs: np.ndarray
         ) -> tuple[np.ndarray, list[np.ndarray], list[np.ndarray]]:
    """The layered DP from committed states ``start`` ``(B,)`` of runs ``runs``: the three
    moves' values ``(B, 3)`` (``-inf`` if not viable), each level's cells ``(B, Q_m)``
    and best child ``(B, Q_m)`` (to follow the best path)."""
    L, C = layers(T), grid.n_cells
    B = start.shape[0]
    o0 = start % N_ORIENT
    x0, y0 = (start // N_ORIENT) % grid.Lx, (start // N_ORIENT) // grid.Lx
    r = runs[:, None]
    cells, valid = [], []
    for m in range(T):
        x, y, o = x0[:, None] + L.dx[m][o0], y0[:, None] + L.dy[m][o0], L.o[m][o0]
        inside = L.real[m][o0] & (x >= 0) & (x < grid.Lx) & (y >= 0) & (y < grid.Ly)
        c = np.where(inside, y * grid.Lx + x, C)
        ok = inside & grid.viable[np.where(inside, c * N_ORIENT + o, 0)]
        cells.append(np.where(ok, c, C))
        valid.append(ok)
    last_states = np.where(valid[-1], cells[-1] * N_ORIENT + L.o[-1][o0], grid.n_states)
    after = team.alive_value[team.table_row[runs][:, None], last_states]
    best_kid: list[np.ndarray] = [np.zeros((B, 0), dtype=np.int64)] * T
    V = after
    for m in range(T - 1, -1, -1):
        c = cells[m]
        if m < T - 1:
            kid_idx = L.kids[m][o0]  # (B, Q_m, 3)
            kv = np.take_along_axis(V, kid_idx.reshape(B, -1), axis=1).reshape(kid_idx.shape)
            best_kid[m] = kv.argmax(axis=-1)
            after = kv.max(axis=-1)
        gm = team.rewards(r, c) if m < team.live_levels else 0.0
        with np.errstate(invalid="ignore"):
            V = np.where(valid[m] & (after > -np.inf), gm + team.survive(r, c) * after, -np.inf)
    return V, cells, best_kid


def path_cells(T: int, start: np.ndarray, move: np.ndarray, cells: list[np.ndarray],
               best_kid: list[np.ndarray]) -> np.ndarray:
    """The cells of the best path that begins with ``move``, ``(B, T)``."""
    L = layers(T)
    o0, b = start % N_ORIENT, np.arange(start.shape[0])
    q = np.asarray(move).copy()
    out = np.empty((start.shape[0], T), dtype=np.int64)
    for m in range(T):
        out[:, m] = cells[m][b, q]
        if m < T - 1:
            q = L.kids[m][o0, q, best_kid[m][b, q]]
    return out


def new_team(grid: Grid, p: CoordinatedParams, maps: SearchMaps, t: int) -> Team:
    """g of every cell at once where the maps are small (few calls); on large ones (a big
    team's own maps) g only where the look-ahead goes."""
    tables, rows = survival(grid, maps.threat)
    R = maps.threat.shape[0]
    g = None
    if R * grid.n_cells <= WHOLE_MAP_CELLS:
        g = np.zeros((R, grid.n_cells + 1))
        g[:, :-1] = cell_rewards(maps.target_probability, maps.certainty, maps.confirmed,
                                 maps.threat, p)
    return Team(maps=maps, params=p, weight=np.ones((R, grid.n_cells + 1)),
                alive_value=p.w_t * p.pi_v * tables, table_row=rows,
                live_levels=max(p.T_f - t - 1, 0), g=g)


def turns(grid: Grid, p: CoordinatedParams, maps: SearchMaps, committed: np.ndarray,
          alive: np.ndarray, t: int, latest: np.ndarray) -> Iterator[tuple[int, np.ndarray, np.ndarray]]:
    """The UAVs' turns by index: ``(j, runs, V)``, the three moves' values of UAV j in the
    runs where its turn matters (``latest``: the last UAV each run decides for); after
    each turn, j's first best path is claimed (what every later UAV can predict of it)."""
    R, N = committed.shape
    team = new_team(grid, p, maps, t)
    runs = np.arange(R)
    for j in range(N):  # every live UAV's committed next cell is as good as scanned
        live = alive[:, j]
        np.multiply.at(team.weight, (runs[live], grid.cell_of[committed[live, j]]), p.claim)
    last = int(latest.max()) if latest.size else -1
    for j in range(last + 1):
        act = np.flatnonzero(latest >= j)
        V, cells, best_kid = plan(grid, p.T, committed[act, j], team, act)
        yield j, act, V
        if j < last:
            path = path_cells(p.T, committed[act, j], V.argmax(axis=1), cells, best_kid)
            live = alive[act, j] & np.isfinite(V.max(axis=1))
            for m in range(p.T):
                np.multiply.at(team.weight, (act[live], path[live, m]), p.claim)


def coordinated_values(grid: Grid, p: CoordinatedParams, maps: SearchMaps, committed: np.ndarray,
                       alive: np.ndarray, t: int) -> np.ndarray:
    """Every UAV's three moves' values in its turn, ``(R, N, 3)`` (``-inf``: not viable)."""
    R, N = committed.shape
    out = np.empty((R, N, 3))
    for j, act, V in turns(grid, p, maps, committed, alive, t, np.full(R, N - 1)):
        out[act, j] = V
    return out


def coordinated_decide(grid: Grid, p: CoordinatedParams, maps: SearchMaps,
                       committed: np.ndarray, alive: np.ndarray, t: int, keys: np.ndarray,
                       who: np.ndarray | None = None) -> np.ndarray:
    """The move index ``(R, n)`` of each vehicle ``who`` (default all N; ``(n,)``, or per
    run ``(R, n)``: see :func:`.base.of_vehicles`), the UAVs taking turns by index."""
    R, N = committed.shape
    cols = np.broadcast_to(np.arange(N) if who is None else np.asarray(who),
                           (R, N if who is None else np.shape(who)[-1]))
    moves = np.zeros(cols.shape, dtype=np.int64)
    keys = np.broadcast_to(keys, cols.shape + (3,))
    for j, act, V in turns(grid, p, maps, committed, alive, t, cols.max(axis=1)):
        for col in range(cols.shape[1]):
            sel = cols[act, col] == j
            if sel.any():
                moves[act[sel], col] = choose(V[sel], keys[act[sel], col])
    return moves


@register_strategy
class Coordinated(Strategy):
    """The coordinated rule (:func:`coordinated_decide`)."""

    name = "coordinated"
    kind = "coordinated"
    description = ("a planner beyond the paper's: survival valued for good, the UAVs "
                   "in turn sharing their intended paths")
    Params = CoordinatedParams
    pinned = {"T": 4, "pi_v": 20.0}

    def moves(self, grid: Grid, params: StrategyParams, maps: SearchMaps, committed: np.ndarray,
              alive: np.ndarray, t: int, keys: np.ndarray, who: np.ndarray | None = None
              ) -> np.ndarray:
        assert isinstance(params, CoordinatedParams)
        return coordinated_decide(grid, params, maps, committed, alive, t, keys, who)
