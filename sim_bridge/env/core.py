"""The engine of the environments: R episodes of the search stepped by the agents' moves.

An episode is one run of the project's runners: run ``r`` of seed ``S`` draws its world,
sensor, threats (and radio) from the run's seeded streams, so episode (S, r) is the
direct runner's run r of seed S. One step is the runner's own step (the shared-map
:class:`~sim_bridge.direct_run.DirectRun`, or :class:`~sim_bridge.networked_run.NetworkedRun`
under an imperfect radio, as :func:`~sim_bridge.run_batch.make_run` picks them) with one
change: the moves u(t+1) come from the agents instead of the planner. Everything else
(the pipeline, the scans in UAV order, the threats, the radio, the fused map) is the
runner's code, so what the agents see and what the metrics say is what the runners do.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass
from typing import Any, Iterable

import numpy as np

from mission_ctrl.search.grid import MOVES, ORIENTATION_NAMES, Grid, make_grid
from mission_ctrl.search.knowledge import TeamKnowledge
from mission_ctrl.search.maps import SearchMaps
from mission_ctrl.search.session import SearchSession

from ..run_batch import make_run
from ..direct_run import DirectRun
from ..networked_run import NetworkedRun
from ..scenario import Scenario
from . import reward as rw
from .options import EnvOptions

ENGINE_STRATEGY = "cooperative"  # the runner's planner parameters (its decisions are replaced)
_EPISODE_IDS = itertools.count(1)  # one per reset of any core: tells episodes apart


def default_moves(grid: Grid) -> np.ndarray:
    """Per state, the move taken for an invalid one: f, else l, else r (the rule of u(0),
    :meth:`Grid.first_move`), as a table over all states and the sentinel."""
    ok = grid.succ != grid.sentinel
    return np.where(ok[:, 1], 1, np.where(ok[:, 0], 0, 2))


@dataclass
class Outcome:
    """What one step did, per episode and UAV ``(R, N)``."""

    rewards: np.ndarray  # float, the reward option's (0 for UAVs dead before the step)
    lost: np.ndarray  # bool, shot down in this step
    replaced: np.ndarray  # bool, an invalid move replaced (invalid_action="replace")


def _index(value: Any, what: str) -> int:
    """A non-negative integer option (a seed, a run index), or ValueError naming it."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)):
        raise ValueError(f"{what}: must be a non-negative integer (got {value!r})")
    if value < 0:
        raise ValueError(f"{what}: must be >= 0 (got {value})")
    return int(value)


class SearchCore:
    """R episodes of one scenario, stepped together (R = 1 for the single environments)."""

    def __init__(self, scenario: Scenario, options: EnvOptions) -> None:
        q = scenario.search
        self.scenario, self.options = scenario, options
        self.N, self.T_f, self.Lx, self.Ly = q.N, q.T_f, q.Lx, q.Ly
        self.grid = make_grid(q.Lx, q.Ly)
        self.params = q.planner_params()
        self.default_move = default_moves(self.grid)
        self.run: DirectRun | None = None
        self.seed: int | None = None  # of the episodes under way
        self.runs = np.zeros(0, dtype=np.int64)
        self._next_run = 0
        self.episode_id = 0  # of the episodes under way, unique in the process (0: none)
        self._decided: np.ndarray | None = None

    # -- episodes --------------------------------------------------------------------------
    def begin(self, seed: int | None, options: dict | None, count: int) -> None:
        """Start ``count`` episodes, Gymnasium's way: with a seed, runs 0.. of that seed
        (``options={"run": k}``: from run k); without, the next runs of the seed in use
        (at first the scenario's ``seed`` key). Other options are ignored."""
        if seed is not None:
            self.seed, self._next_run = _index(seed, "seed"), 0
        elif self.seed is None:
            self.seed = self.scenario.experiment.seed
        run = (options or {}).get("run")
        if run is not None:
            self._next_run = _index(run, "options['run']")
        first, self._next_run = self._next_run, self._next_run + count
        self.reset(self.seed, range(first, first + count))

    def reset(self, seed: int, runs: Iterable[int]) -> None:
        """Episodes of the given runs of ``seed``, at t = 0."""
        run = make_run(self.scenario, ENGINE_STRATEGY, list(runs), seed)
        # the runner's own step, with its planner's decision replaced by the agents' moves
        if isinstance(run, NetworkedRun):
            run.knowledge.decide = lambda *_: self._decided
        else:
            session = run.session
            session.decide = lambda _keys: session.use_decisions(self._decided)
        self.run, self.seed, self.runs = run, int(seed), run.runs
        self.episode_id = next(_EPISODE_IDS)

    def _running(self) -> DirectRun:
        if self.run is None:
            raise ValueError("no episode yet: call reset() first")
        return self.run

    # -- reading ---------------------------------------------------------------------------
    @property
    def R(self) -> int:
        return len(self.runs)

    @property
    def session(self) -> SearchSession:
        return self._running().session

    @property
    def knowledge(self) -> TeamKnowledge | None:
        """Each UAV's own maps and records (networked model), else None."""
        run = self._running()
        return run.knowledge if isinstance(run, NetworkedRun) else None

    @property
    def t(self) -> int:
        return self.session.t

    @property
    def over(self) -> bool:
        """The episodes have reached T_f, or no UAV of any is alive."""
        return self.t >= self.T_f or not self.session.fleet.alive.any()

    def own_maps(self) -> tuple[SearchMaps, bool]:
        """The maps each UAV decides from: ``(R * N, C)`` per-UAV maps (networked), or the
        shared ``(R, C)`` maps; and whether they are per UAV."""
        kn = self.knowledge
        return (kn.maps, True) if kn is not None else (self.session.maps, False)

    def masks(self) -> np.ndarray:
        """``(R, N, 3)`` bool: the viable moves (l, f, r) from each live UAV's committed
        next state; none for a dead UAV."""
        f = self.session.fleet
        return (self.grid.succ[f.committed] != self.grid.sentinel) & f.alive[..., None]

    def metrics(self) -> dict[str, np.ndarray]:
        """found, true, false, uncertainty, alive per episode (true and false use the
        truth: for evaluation, never part of an observation)."""
        return self._running().metrics()

    # -- stepping --------------------------------------------------------------------------
    def step(self, moves: Any) -> Outcome:
        """One step with the moves ``(R, N)`` (0, 1, 2 = l, f, r from each UAV's committed
        next state; dead UAVs' are ignored)."""
        run = self._running()
        if self.over:
            raise ValueError("the episode is over: call reset()")
        fleet = run.session.fleet
        moves = self._as_moves(moves)
        alive = fleet.alive.copy()
        cand = self.grid.succ[fleet.committed]  # (R, N, 3)
        valid = (moves >= 0) & (moves <= 2)
        nxt = np.take_along_axis(cand, np.where(valid, moves, 0)[..., None], axis=-1)[..., 0]
        bad = alive & (~valid | (nxt == self.grid.sentinel))
        if bad.any():
            if self.options.invalid_action == "raise":
                raise ValueError(self._refusal(bad, moves, cand))
            fix = self.default_move[fleet.committed][..., None]
            nxt = np.where(bad, np.take_along_axis(cand, fix, axis=-1)[..., 0], nxt)
        self._decided = np.where(alive, nxt, fleet.committed)
        kind = self.options.reward
        before = rw.snapshot(kind, run.session, run.world.targets_at(run.t), self.params, self.T_f,
                             alive)
        run.step()
        self._decided = None
        lost = alive & ~run.session.fleet.alive
        truth = run.world.targets_at(run.t)
        return Outcome(rw.rewards(kind, run.session, truth, before, alive, lost), lost, bad)

    def _as_moves(self, moves: Any) -> np.ndarray:
        a = np.asarray(moves)
        if a.shape != (self.R, self.N):
            raise ValueError(f"actions: expected shape {(self.R, self.N)} (episodes, UAVs), "
                             f"got {a.shape}")
        if a.dtype.kind not in "iu":
            raise ValueError(f"actions: must be integers 0, 1, 2 (l, f, r), got dtype {a.dtype}")
        return a.astype(np.int64, copy=False)

    def _refusal(self, bad: np.ndarray, moves: np.ndarray, cand: np.ndarray) -> str:
        """The message for the first invalid move."""
        r, i = (int(v[0]) for v in np.nonzero(bad))
        where = f"env {r}, uav_{i}" if self.R > 1 else f"uav_{i}"
        m = int(moves[r, i])
        if not 0 <= m <= 2:
            return f"{where}: action {m} is not a move (0, 1, 2 = l, f, r)"
        x, y, o = self.grid.decode(int(self.session.fleet.committed[r, i]))
        viable = ", ".join(f"{k} ({MOVES[k]})" for k in range(3)
                           if cand[r, i, k] != self.grid.sentinel)
        return (f"{where}: move {m} ({MOVES[m]}) is not viable from its committed next state "
                f"(x={x}, y={y}, heading {ORIENTATION_NAMES[o]}); viable: {viable} "
                "(see its action_mask)")
