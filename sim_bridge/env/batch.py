"""Many episodes of the search stepped together, for training at speed.

:class:`BatchEnv` steps ``n_envs`` episodes in one set of numpy calls: they are the runs
of one batched session (R = n_envs), so a step costs about what one episode's step costs,
whatever ``n_envs``. Episode k of ``reset(seed=s)`` is run k of seed s, the direct
runner's; each later ``reset()`` takes the next ``n_envs`` runs.

The episodes move in lockstep: a team lost before T_f stays finished (no reward, an
all-zero mask, its moves ignored) until the batch ends, at T_f or when no UAV of any
episode is alive (:attr:`BatchEnv.done`); then :meth:`BatchEnv.reset` starts the next.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium import spaces

from .core import SearchCore
from .options import configure
from .space import team_actions, team_space
from .team import team_observation


class BatchEnv:
    """``n_envs`` episodes of one scenario (keys as :func:`parallel_env`'s).

    Observations are the team observations of :func:`gym_env` with a leading episode
    axis: ``observation`` ``(n_envs, N, 4, H, W)``, ``pose`` ``(n_envs, N, 6)``,
    ``action_mask`` ``(n_envs, N, 3)``, ``alive`` ``(n_envs, N)``; actions are an
    ``(n_envs, N)`` integer array of moves; rewards, terminations (shot down in the
    step) and truncations (alive at T_f) are ``(n_envs, N)``.
    """

    def __init__(self, n_envs: int = 64, **keys: Any) -> None:
        if isinstance(n_envs, bool) or not isinstance(n_envs, (int, np.integer)) or n_envs < 1:
            raise ValueError(f"n_envs: must be an integer >= 1 (got {n_envs!r})")
        self.scenario, self.options = configure(keys)
        self.core = SearchCore(self.scenario, self.options)
        self.n_envs, self.N = int(n_envs), self.core.N
        self.single_observation_space = team_space(self.core)
        self.single_action_space = team_actions(self.N)
        self.action_space = spaces.MultiDiscrete(np.full((self.n_envs, self.N), 3))

    @property
    def episodes(self) -> tuple[int, np.ndarray]:
        """(seed, runs) of the episodes under way."""
        return int(self.core.seed), self.core.runs.copy()

    @property
    def t(self) -> int:
        return self.core.t

    @property
    def done(self) -> bool:
        """Every episode is over: T_f reached, or no UAV alive in any."""
        return self.core.over

    def reset(self, seed: int | None = None, options: dict | None = None
              ) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        """The next ``n_envs`` episodes (with a seed: runs 0.. of it, or from
        ``options["run"]``)."""
        self.core.begin(seed, options, self.n_envs)
        return team_observation(self.core), {"t": 0}

    def step(self, actions: Any) -> tuple[dict[str, np.ndarray], np.ndarray, np.ndarray,
                                          np.ndarray, dict[str, Any]]:
        """One step of every episode: ``(obs, rewards, terminated, truncated, info)``."""
        out = self.core.step(actions)
        at_end = self.core.t >= self.core.T_f
        truncated = self.core.session.fleet.alive & at_end
        return (team_observation(self.core), out.rewards, out.lost, truncated,
                {"t": self.core.t, "replaced": out.replaced})

    def action_masks(self) -> np.ndarray:
        """``(n_envs, N, 3)`` bool: each UAV's viable moves."""
        return self.core.masks()

    def metrics(self) -> dict[str, np.ndarray]:
        """The runners' metrics of every episode (true and false use the truth)."""
        return self.core.metrics()

    def close(self) -> None:
        """Nothing to release."""
