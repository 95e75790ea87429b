"""The planner's view of a search in progress, and the one authority over it.

Maps, fleet and time change only through the events below; every runner is a scheduler
that calls them in its own order. One step of the paper's pipeline (q = 1) is

1. :meth:`decide`: every live UAV picks u(t+1) from the maps at time t;
2. :meth:`advance`: every live UAV executes u(t) and enters a new cell;
3. :meth:`report_scans`: the readings of the cells entered (Bayes and certainty updates);
4. :meth:`report_loss`: the UAVs the threats destroyed;
5. :meth:`end_step`: time is t + 1.

The direct runner calls them for R runs at once; the lockstep closed loop for one run as
scans and deaths arrive over MAVLink. A free-running team has no common step: each
vehicle decides (:meth:`decide_one`) and moves on (:meth:`advance_one`) on its own
clock, and :meth:`reach` records how far the whole team has come.
"""

from __future__ import annotations

import numpy as np

from .fleet import Fleet
from .grid import Grid
from .maps import SearchMaps, certainty_update, uncertainty
from .planner import StrategyParams, decide


class SearchSession:
    """R independent searches of N UAVs on one grid (R = 1 for a live mission)."""

    def __init__(
        self,
        grid: Grid,
        params: StrategyParams,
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

    # -- the step of a team that moves together ----------------------------------------------
    def decide(self, keys: np.ndarray) -> np.ndarray:
        """Next committed states ``(R, N)`` from the time-t maps (tie keys ``(R, N, 3)``)."""
        self.decided = decide(
            self.grid, self.params, self.maps, self.fleet.committed, self.fleet.alive, self.t, keys
        )
        return self.decided

    def use_decisions(self, decided: np.ndarray) -> np.ndarray:
        """Next committed states ``(R, N)`` decided elsewhere: by each UAV from its own
        knowledge (:class:`~.knowledge.TeamKnowledge`), under the networked model."""
        self.decided = np.asarray(decided, dtype=np.int64)
        return self.decided

    def advance(self) -> np.ndarray:
        """Execute u(t): returns the cells entered ``(R, N)``."""
        assert self.decided is not None, "decide() before advance()"
        self.fleet.advance(self.decided)
        self.decided = None
        return self.grid.cell_of[self.fleet.current]

    def report_scans(self, runs: np.ndarray, vehicles: np.ndarray, cells: np.ndarray,
                     readings: np.ndarray) -> None:
        """Readings of the given (run, vehicle) pairs, applied in the order given; scans
        of one cell in one run are applied one after another, as separate scans."""
        p = self.params
        self.maps.apply_scans_in_order(runs, cells, readings, p.pc, p.pf, p.theta, self.confirm)

    def report_scan(self, vehicle: int, cell: int, reading: bool, run: int = 0) -> None:
        """One vehicle's reading of one cell."""
        self.report_scans(np.array([run]), np.array([vehicle]), np.array([cell]),
                          np.array([reading]))

    def assume_scanned(self, cells: np.ndarray, run: int = 0) -> None:
        """Certainty grows in ``cells`` (one after another) with no reading: what an
        open-loop plan expects of the cells its vehicles will scan."""
        chi = self.maps.certainty
        for c in np.asarray(cells).reshape(-1):
            chi[run, c] = certainty_update(chi[run, c])

    def report_loss(self, lost: np.ndarray) -> None:
        """UAVs lost, ``(R, N)`` bool: destroyed, or no longer heard from."""
        self.fleet.alive &= ~np.asarray(lost, bool)

    def end_step(self) -> None:
        """Time moves on: t + 1."""
        self.t += 1

    # -- a team on its own clocks (free-running) ---------------------------------------------
    def decide_one(self, vehicle: int, step: int, keys: np.ndarray, run: int = 0) -> int:
        """The state after vehicle ``vehicle``'s committed one, decided now from the maps as
        they are, at its own step (tie keys ``(3,)``)."""
        d = decide(self.grid, self.params, self.maps, self.fleet.committed, self.fleet.alive,
                   step, np.asarray(keys)[None, None], who=np.array([vehicle]))
        return int(d[0, 0])

    def advance_one(self, vehicle: int, next_state: int | None, run: int = 0) -> None:
        """The vehicle entered its committed state and commits ``next_state`` (None: its
        search is over, it stays)."""
        f = self.fleet
        f.current[run, vehicle] = f.committed[run, vehicle]
        if next_state is not None:
            f.committed[run, vehicle] = next_state

    def reach(self, t: int) -> None:
        """Every live vehicle has completed step ``t``."""
        self.t = max(self.t, t)

    # -- reading ---------------------------------------------------------------------------
    @property
    def alive(self) -> np.ndarray:
        """``(R, N)`` bool, a copy."""
        return self.fleet.alive.copy()

    def cells(self) -> np.ndarray:
        """``(R, N)`` the cell each vehicle is in."""
        return self.grid.cell_of[self.fleet.current]

    def committed_state(self, vehicle: int, run: int = 0) -> int:
        return int(self.fleet.committed[run, vehicle])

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
