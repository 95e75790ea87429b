"""The planner's strategies as policies that act through the environments.

A :class:`Baseline` reads what an environment exposes of its search (``env.unwrapped.core``:
the maps each UAV holds, under the networked model its records of the others, the
committed states, who is alive, t) and decides as the planner does, with the direct
runner's tie-break keys (``tie_keys(seed, run, T_f, N)`` of the episode's seed and run).
Its moves through the environment reproduce the runners' episodes exactly: the direct
runner's with perfect communication, the networked runner's under a radio.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from mission_ctrl.config import ConfigError
from mission_ctrl.search.knowledge import TeamKnowledge
from mission_ctrl.search.planner import decide
from mission_ctrl.search.seeding import tie_keys
from mission_ctrl.search.strategies import STRATEGIES

from ..radio import read_variant
from ..scenario import parse_strategy
from .batch import BatchEnv
from .core import SearchCore
from .parallel import SearchParallelEnv
from .team import TeamEnv

BASELINES = tuple(STRATEGIES)  # the strategies registered when this module is imported


class Baseline:
    """A strategy (``random``, ``greedy``, ``cooperative``, ``coordinated``, or a planner
    variant such as ``cooperative:T=2``) as a policy: ``policy(env)`` is the action of
    ``env`` (any of the environments of :mod:`sim_bridge.env`) for its state now."""

    def __init__(self, strategy: str = "cooperative") -> None:
        parse_strategy(strategy)  # the radio's values checked too, as everywhere
        if read_variant(strategy).others:
            raise ConfigError(f"strategies: {strategy!r}: the radio (comm_*) is the "
                              "environment's scenario, not the policy's")
        self.strategy = strategy
        self._keys: tuple[tuple, np.ndarray] | None = None
        self._moves: tuple[tuple, np.ndarray] | None = None

    def __repr__(self) -> str:
        return f"Baseline({self.strategy!r})"

    def keys(self, core: SearchCore) -> np.ndarray:
        """The tie-break keys of the episodes under way, ``(R, T_f, N, 3)``."""
        tag = (core.seed, tuple(core.runs.tolist()), core.T_f, core.N)
        if self._keys is None or self._keys[0] != tag:
            self._keys = (tag, np.stack([tie_keys(core.seed, int(r), core.T_f, core.N)
                                         for r in core.runs]))
        return self._keys[1]

    def moves(self, core: SearchCore) -> np.ndarray:
        """``(R, N)`` the move (0, 1, 2 = l, f, r) of every UAV, as the planner decides it
        now (dead UAVs: 0, ignored)."""
        tag = (core.episode_id, core.t)
        if self._moves is not None and self._moves[0] == tag:
            return self._moves[1]
        ses, grid, t = core.session, core.grid, core.t
        if core.over:
            return np.zeros((core.R, core.N), dtype=np.int64)
        params = core.scenario.search.strategy_params(self.strategy)
        keys = self.keys(core)[:, t]
        committed, alive = ses.fleet.committed, ses.fleet.alive
        kn = core.knowledge
        if kn is None:
            nxt = decide(grid, params, ses.maps, committed, alive, t, keys)
        else:  # each UAV from its own knowledge: the class's rule (the environment puts
            # its agents' moves in place of the instance's decide)
            nxt = TeamKnowledge.decide(kn, committed, alive, t, keys, params)
        moves = (grid.succ[committed] == nxt[..., None]).argmax(axis=-1)
        self._moves = (tag, moves)
        return moves

    def __call__(self, env: Any) -> Any:
        """The action of ``env``: for the parallel form, ``{agent: move}`` of the live
        agents; for the AEC form, the move of ``env.agent_selection`` (None once it is
        done); for ``gym_env``, the ``(N,)`` moves; for :class:`BatchEnv`, ``(n_envs, N)``."""
        base = env if isinstance(env, BatchEnv) else env.unwrapped
        if isinstance(base, SearchParallelEnv):
            index = base.possible_agents.index
            if hasattr(env, "agent_selection"):  # the AEC form
                agent = env.agent_selection
                if env.terminations[agent] or env.truncations[agent]:
                    return None
                return int(self.moves(base.core)[0, index(agent)])
            return {a: int(self.moves(base.core)[0, index(a)]) for a in base.agents}
        moves = self.moves(base.core)
        return moves[0].copy() if isinstance(base, TeamEnv) else moves.copy()
