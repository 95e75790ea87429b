"""The planner's view of a search in progress: maps, fleet, time, and the step cycle.

Both runners drive the same object: the direct runner feeds it readings and kills drawn
by the world in memory; the closed loop feeds it the scans and deaths that arrive over
MAVLink. One step of the paper's pipeline (q = 1) is

1. :meth:`decide`: every live UAV picks u(t+1) from the maps at time t;
2. :meth:`advance`: every live UAV executes u(t) and enters a new cell;
3. :meth:`scan` (once per UAV, in UAV order): Bayes and certainty updates;
4. :meth:`lose`: the UAVs the threats destroyed;

after which time is t + 1.
"""

from __future__ import annotations

import numpy as np

from .fleet import Fleet
from .grid import Grid
from .maps import SearchMaps, uncertainty
from .planner import PlannerParams, decide


class SearchSession:
    """R independent searches of N UAVs on one grid (R = 1 for a live mission)."""

    def __init__(
        self,
        grid: Grid,
        params: PlannerParams,
        threat: np.ndarray,
        N: int,
        p0: float = 0.5,
        confirm: str = "sticky",
    ) -> None:
        threat = np.atleast_2d(np.asarray(threat, dtype=float))
        self.grid, self.params, self.confirm = grid, params, confirm
        self.R, self.N = threat.shape[0], N
        self.maps = SearchMaps.initial(threat, p0, 0.0, params.theta)
        self.fleet = Fleet.start(grid, N, self.R)
        self.t = 0
        self.decided: np.ndarray | None = None

    def decide(self, keys: np.ndarray) -> np.ndarray:
        """Next committed states ``(R, N)`` from the time-t maps (tie keys ``(R, N, 3)``)."""
        self.decided = decide(
            self.grid, self.params, self.maps, self.fleet.committed, self.fleet.alive, self.t, keys
        )
        return self.decided

    def advance(self) -> np.ndarray:
        """Execute u(t): returns the cells entered ``(R, N)``."""
        assert self.decided is not None, "decide() before advance()"
        self.fleet.advance(self.decided)
        self.decided = None
        return self.grid.cell_of[self.fleet.current]

    def scan(self, i: int, runs: np.ndarray, cells: np.ndarray, readings: np.ndarray) -> None:
        """Readings of UAV ``i`` in the given runs (call in UAV order)."""
        p = self.params
        self.maps.apply_scan(runs, cells, readings, p.pc, p.pf, p.theta, self.confirm)

    def lose(self, killed: np.ndarray) -> None:
        """UAVs destroyed in this step (``(R, N)`` bool); then time moves on."""
        self.fleet.alive &= ~killed
        self.t += 1

    def metrics(self, is_target: np.ndarray) -> dict[str, np.ndarray]:
        """found, true, false, uncertainty, alive per run, against the ground truth."""
        zeta = self.maps.confirmed
        return {
            "found": zeta.sum(axis=1),
            "true": (zeta & is_target).sum(axis=1),
            "false": (zeta & ~is_target).sum(axis=1),
            "uncertainty": uncertainty(self.maps.certainty),
            "alive": self.fleet.alive.sum(axis=1),
        }
