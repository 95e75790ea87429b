"""The Gymnasium spaces of the environments: one UAV's, and the whole team's."""

from __future__ import annotations

import numpy as np
from gymnasium import spaces

from mission_ctrl.search.grid import N_ORIENT

from .core import SearchCore
from .observe import POSE, map_shape


def _pose_box(Lx: int, Ly: int, lead: tuple[int, ...] = ()) -> spaces.Box:
    high = np.broadcast_to(np.array([Lx - 1, Ly - 1, N_ORIENT - 1] * 2, np.int64),
                           lead + (len(POSE),))
    return spaces.Box(0, high.copy(), dtype=np.int64)


def agent_space(core: SearchCore) -> spaces.Dict:
    """One UAV: its maps ``(4, H, W)``, its pose ``(6,)`` and its action mask ``(3,)``."""
    shape = map_shape(core.Lx, core.Ly, core.options.window)
    return spaces.Dict({
        "observation": spaces.Box(0.0, 1.0, shape, dtype=np.float32),
        "pose": _pose_box(core.Lx, core.Ly),
        "action_mask": spaces.Box(0, 1, (3,), dtype=np.int8),
    })


def team_space(core: SearchCore) -> spaces.Dict:
    """The team: every UAV's entry of :func:`agent_space` stacked on a first axis of N,
    and ``alive`` ``(N,)``."""
    N, shape = core.N, map_shape(core.Lx, core.Ly, core.options.window)
    return spaces.Dict({
        "observation": spaces.Box(0.0, 1.0, (N, *shape), dtype=np.float32),
        "pose": _pose_box(core.Lx, core.Ly, (N,)),
        "action_mask": spaces.Box(0, 1, (N, 3), dtype=np.int8),
        "alive": spaces.Box(0, 1, (N,), dtype=np.int8),
    })


def team_actions(N: int) -> spaces.MultiDiscrete:
    """One move (0, 1, 2 = l, f, r) per UAV."""
    return spaces.MultiDiscrete(np.full(N, 3, dtype=np.int64))
