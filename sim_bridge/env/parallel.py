"""The search as a PettingZoo environment: every UAV an agent, all moving at once.

``parallel_env(**keys)`` is the :class:`SearchParallelEnv`; ``env(**keys)`` its AEC form
through PettingZoo's own ``parallel_to_aec`` (which adds the order-enforcing wrapper),
with the out-of-bounds assertion PettingZoo's own environments carry.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium import spaces
from pettingzoo import ParallelEnv
from pettingzoo.utils import wrappers
from pettingzoo.utils.conversions import parallel_to_aec

from . import observe, render
from .core import SearchCore
from .options import RENDER_MODES, configure
from .space import agent_space

NAME = "coopsearch_v0"


def _move(agent: str, value: Any) -> int:
    """An agent's action as a move index (range checked by the core, with the mask)."""
    if isinstance(value, np.ndarray) and value.shape in ((), (1,)):
        value = value.reshape(())[()]
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)):
        raise ValueError(f"{agent}: an action is a move 0, 1, 2 (l, f, r), got {value!r}")
    return int(value)


class SearchParallelEnv(ParallelEnv):
    """The team of ``N`` UAVs ``uav_0 .. uav_{N-1}`` searching one episode.

    Each step every live agent gives a move (0, 1, 2 = l, f, r) from its committed next
    state, viable as its observation's ``action_mask`` says; a UAV shot down terminates
    and leaves ``agents``; the rest truncate at T_f. Episodes are runs of the project's
    seeded streams: ``reset(seed=s)`` is run 0 of seed s (the direct runner's run 0),
    each later ``reset()`` the next run of the same seed.
    """

    metadata = {"name": NAME, "render_modes": list(RENDER_MODES), "render_fps": 4,
                "is_parallelizable": True}

    def __init__(self, **keys: Any) -> None:
        self.scenario, self.options = configure(keys)
        self.core = SearchCore(self.scenario, self.options)
        self.render_mode = self.options.render_mode
        self.possible_agents = [f"uav_{i}" for i in range(self.core.N)]
        self.agents: list[str] = []
        self._index = {a: i for i, a in enumerate(self.possible_agents)}
        self._obs_spaces = {a: agent_space(self.core) for a in self.possible_agents}
        self._act_spaces = {a: spaces.Discrete(3) for a in self.possible_agents}
        # the dicts older PettingZoo users read (the methods are the API)
        self.observation_spaces, self.action_spaces = self._obs_spaces, self._act_spaces

    def observation_space(self, agent: str) -> spaces.Dict:
        return self._obs_spaces[agent]

    def action_space(self, agent: str) -> spaces.Discrete:
        return self._act_spaces[agent]

    @property
    def episode(self) -> tuple[int, int]:
        """(seed, run) of the episode under way: the runners' run ``run`` of ``seed``."""
        return int(self.core.seed), int(self.core.runs[0])

    def reset(self, seed: int | None = None, options: dict | None = None
              ) -> tuple[dict[str, dict], dict[str, dict]]:
        """A new episode (``options={"run": k}``: run k of the seed; other options are
        ignored)."""
        self.core.begin(seed, options, 1)
        self.agents = self.possible_agents[:]
        return self._observe(self.agents), {a: {} for a in self.agents}

    def step(self, actions: dict[str, Any]) -> tuple[dict, dict, dict, dict, dict]:
        """Every live agent's move at once; returns observations, rewards, terminations,
        truncations and infos of the agents that acted."""
        if not self.agents:
            raise ValueError("the episode is over: call reset()")
        for a in actions:
            if a not in self.agents:
                raise ValueError(f"{a}: not a live agent (live: {', '.join(self.agents)})")
        missing = [a for a in self.agents if a not in actions]
        if missing:
            raise ValueError(f"{missing[0]}: no action given (every live agent moves each step)")
        moves = np.zeros((1, self.core.N), dtype=np.int64)
        for a, value in actions.items():
            moves[0, self._index[a]] = _move(a, value)
        out = self.core.step(moves)
        acting, over = self.agents, self.core.t >= self.core.T_f
        lost = {a: bool(out.lost[0, self._index[a]]) for a in acting}
        rewards = {a: float(out.rewards[0, self._index[a]]) for a in acting}
        truncations = {a: over and not lost[a] for a in acting}
        infos = {a: self._info(out.replaced[0, self._index[a]]) for a in acting}
        observations = self._observe(acting)
        self.agents = [a for a in acting if not (lost[a] or truncations[a])]
        return observations, rewards, lost, truncations, infos

    def _info(self, replaced: bool) -> dict:
        return {"replaced": bool(replaced)} if self.options.invalid_action == "replace" else {}

    def _observe(self, agents: list[str]) -> dict[str, dict]:
        maps, pose = observe.observations(self.core)[0], observe.poses(self.core)[0]
        mask = observe.action_masks(self.core)[0]
        return {a: {"observation": maps[i], "pose": pose[i], "action_mask": mask[i]}
                for a in agents for i in (self._index[a],)}

    def metrics(self) -> dict[str, float]:
        """found, true, false, uncertainty, alive now, as the runners record them (true
        and false use the truth: for evaluation, never observed)."""
        return {k: v[0].item() for k, v in self.core.metrics().items()}

    def render(self) -> str | np.ndarray | None:
        return render.frame(self.core, self.render_mode)

    def close(self) -> None:
        """Nothing to release: the episode lives in memory."""


def parallel_env(**keys: Any) -> SearchParallelEnv:
    """The PettingZoo parallel environment of a scenario: ``preset`` (default "paper") or
    ``scenario``, then scenario keys (``N=3``, ``T_f=100``, ``comm_range=4``) and env
    options (``reward``, ``window``, ``render_mode``, ``invalid_action``)."""
    return SearchParallelEnv(**keys)


def env(**keys: Any) -> Any:
    """The AEC form of :func:`parallel_env`: PettingZoo's ``parallel_to_aec``, with the
    out-of-bounds assertion of PettingZoo's own environments."""
    return wrappers.AssertOutOfBoundsWrapper(parallel_to_aec(parallel_env(**keys)))
