"""``random``: the paper's baseline, a uniformly random viable move."""

from __future__ import annotations

import numpy as np

from ..grid import Grid
from ..maps import SearchMaps
from .base import Strategy, StrategyParams, of_vehicles, register_strategy


@register_strategy
class Random(Strategy):
    """Among the viable moves, the one with the largest tie key: uniform at random, and
    the same move whenever the keys are the same. No variant keys."""

    name = "random"
    kind = "random"
    description = "a uniformly random viable move"

    def moves(self, grid: Grid, params: StrategyParams, maps: SearchMaps, committed: np.ndarray,
              alive: np.ndarray, t: int, keys: np.ndarray, who: np.ndarray | None = None
              ) -> np.ndarray:
        candidates = grid.succ[of_vehicles(committed, who)]  # (R, n, 3)
        return np.where(candidates != grid.sentinel, keys, -1.0).argmax(axis=-1)
