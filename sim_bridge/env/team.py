"""The search as a Gymnasium environment: one agent commands the whole team.

The action is one move per UAV, ``MultiDiscrete([3] * N)``; the observation stacks every
UAV's observation of the PettingZoo form on a first axis and adds ``alive``; the reward
is the team's sum. A dead UAV's move is ignored.

Gymnasium has no action masks: its checker and unmasked learners sample the whole
``MultiDiscrete`` space. So here ``invalid_action`` defaults to ``"replace"``: a move
outside a UAV's mask becomes the default move (f, else l, else r), counted in the info's
``replaced``; ``invalid_action="raise"`` refuses it as the PettingZoo forms do. Masked
learners read :meth:`TeamEnv.action_masks`.
"""

from __future__ import annotations

from typing import Any

import gymnasium
import numpy as np

from . import observe, render
from .core import SearchCore
from .options import RENDER_MODES, configure
from .space import team_actions, team_space


def team_observation(core: SearchCore) -> dict[str, np.ndarray]:
    """Every episode's team observation, each entry with a leading episode axis."""
    return {"observation": observe.observations(core), "pose": observe.poses(core),
            "action_mask": observe.action_masks(core),
            "alive": core.session.fleet.alive.astype(np.int8)}


class TeamEnv(gymnasium.Env):
    """The team of N UAVs as one Gymnasium agent (episodes and seeds as
    :class:`~sim_bridge.env.parallel.SearchParallelEnv`'s)."""

    metadata = {"render_modes": list(RENDER_MODES), "render_fps": 4}

    def __init__(self, **keys: Any) -> None:
        self.scenario, self.options = configure(keys, invalid_action="replace")
        self.core = SearchCore(self.scenario, self.options)
        self.render_mode = self.options.render_mode
        self.action_space = team_actions(self.core.N)
        self.observation_space = team_space(self.core)

    @property
    def episode(self) -> tuple[int, int]:
        """(seed, run) of the episode under way."""
        return int(self.core.seed), int(self.core.runs[0])

    def reset(self, *, seed: int | None = None, options: dict | None = None
              ) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        super().reset(seed=seed)
        self.core.begin(seed, options, 1)
        return self._observe(), self._info(0)

    def step(self, action: Any) -> tuple[dict[str, np.ndarray], float, bool, bool, dict]:
        a = np.asarray(action)
        if a.shape != (self.core.N,):
            raise ValueError(f"action: expected shape ({self.core.N},), one move per UAV, "
                             f"got {a.shape}")
        out = self.core.step(a[None])
        terminated = not self.core.session.fleet.alive.any()
        truncated = self.core.t >= self.core.T_f and not terminated
        return (self._observe(), float(out.rewards.sum()), terminated, truncated,
                self._info(int(out.replaced.sum())))

    def action_masks(self) -> np.ndarray:
        """``(N * 3,)`` bool, the viable moves of each UAV in turn (the convention of
        masked learners for ``MultiDiscrete``, e.g. sb3-contrib's MaskablePPO)."""
        return self.core.masks()[0].reshape(-1)

    def _observe(self) -> dict[str, np.ndarray]:
        return {k: v[0] for k, v in team_observation(self.core).items()}

    def _info(self, replaced: int) -> dict[str, Any]:
        """What the team knows, from its maps (the truth is never given)."""
        zeta, chi = self.core.session.maps.confirmed[0], self.core.session.maps.certainty[0]
        return {"t": self.core.t, "found": int(zeta.sum()),
                "uncertainty": float((1.0 - chi).mean()),
                "alive": int(self.core.session.fleet.alive.sum()), "replaced": replaced}

    def metrics(self) -> dict[str, float]:
        """The runners' metrics now (true and false use the truth: for evaluation)."""
        return {k: v[0].item() for k, v in self.core.metrics().items()}

    def render(self) -> str | np.ndarray | None:
        return render.frame(self.core, self.render_mode)

    def close(self) -> None:
        """Nothing to release."""


def gym_env(**keys: Any) -> TeamEnv:
    """The Gymnasium environment of a scenario (keys as :func:`parallel_env`'s)."""
    return TeamEnv(**keys)


GYM_ID = "coopsearch/Search-v0"


def register() -> None:
    """Make ``gymnasium.make("coopsearch/Search-v0", **keys)`` build a :class:`TeamEnv`."""
    if GYM_ID not in gymnasium.registry:
        gymnasium.register(id=GYM_ID, entry_point=f"{__name__}:TeamEnv")
