"""The team's states as the planner sees them, and their advance by one step."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .grid import Grid, GridError


def start_states(grid: Grid, N: int) -> np.ndarray:
    """UAVs evenly spaced on the south edge heading north: ``x_i = floor((i + 1/2) Lx / N)``.

    Raises GridError if a start state is not viable (a corner, with too many UAVs).
    """
    xs = np.floor((np.arange(N) + 0.5) * grid.Lx / N).astype(np.int64)
    states = np.array([grid.state(int(x), 0, 0) for x in xs], dtype=np.int64)
    bad = [int(x) for x, s in zip(xs, states) if not grid.viable[s]]
    if bad:
        raise GridError(
            f"start cell(s) x={bad}, y=0 heading north are not viable on {grid.Lx}x{grid.Ly} "
            f"(too many UAVs for the south edge)"
        )
    return states


@dataclass
class Fleet:
    """States of N UAVs in R runs: ``current`` (t), ``committed`` (t+1), ``alive``."""

    current: np.ndarray  # (R, N) state index at time t
    committed: np.ndarray  # (R, N) state the committed move u(t) leads to
    alive: np.ndarray  # (R, N) bool

    @classmethod
    def start(cls, grid: Grid, N: int, R: int = 1) -> Fleet:
        """All runs at the start states, with the first move u(0) = f (or first viable)."""
        s0 = start_states(grid, N)
        c0 = np.array([grid.succ[s, grid.first_move(int(s))] for s in s0], dtype=np.int64)
        return cls(
            current=np.tile(s0, (R, 1)),
            committed=np.tile(c0, (R, 1)),
            alive=np.ones((R, N), dtype=bool),
        )

    def advance(self, decided: np.ndarray) -> None:
        """Execute u(t): move to the committed state, commit the decided next one."""
        self.current = np.where(self.alive, self.committed, self.current)
        self.committed = np.where(self.alive, decided, self.committed)
