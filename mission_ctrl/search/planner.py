"""Path decisions: every vehicle's next committed state, by its strategy's rule.

Pipeline with q = 1: at step t every live UAV has a committed next state (the state its
move u(t) leads to). It decides u(t+1), choosing among the viable successors of that
committed state, from the shared maps at time t. All vehicles of all runs decide at once:
arrays carry a run axis R and a vehicle axis N.

The strategies themselves (random, greedy, cooperative, coordinated, and any other
registered) are in :mod:`.strategies`, one module each; :func:`decide` finds the rule of
the parameters it is given by their ``kind``. The names below them (parameters, the
look-ahead machinery, the tie-break) are kept here for the code that imports them so.

Ties are broken uniformly at random with caller-supplied keys ``(R, N, 3)`` in [0, 1):
among the tied (or, for ``random``, the viable) moves, the one with the largest key wins.
Feeding the same keys gives the same decisions, which is what makes a run reproducible
whatever transport carries it.
"""

from __future__ import annotations

import numpy as np

from .grid import Grid
from .maps import SearchMaps
from .strategies import (STRATEGIES, TIE_TOLERANCE, PlannerParams, Strategy, StrategyParams,
                         choose, decision_values, of_vehicles, rule_for)
from .strategies.lookahead import distinct_tree_cells, look_ahead_tree, tree_cells

__all__ = [
    "PlannerParams", "STRATEGIES", "Strategy", "StrategyParams", "TIE_TOLERANCE", "choose",
    "decide", "decision_values", "distinct_tree_cells", "look_ahead_tree", "of_vehicles",
    "tree_cells",
]


def decide(
    grid: Grid,
    params: StrategyParams,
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
    move = rule_for(params.kind).moves(grid, params, maps, committed, alive, t, keys, who)
    candidates = grid.succ[mine]  # (R, n, 3)
    nxt = np.take_along_axis(candidates, move[..., None], axis=-1)[..., 0]
    return np.where(mine_alive, nxt, mine)
