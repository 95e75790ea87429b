"""The environments' rewards, per episode and UAV, for the step just made.

In step t every live UAV executes its committed move u(t) (decided the step before; the
first is u(0) = f), enters a cell c, scans it, and the threats act. Both options credit
that cell and that loss:

- ``paper``: the paper's decision reward terms of the cell entered, on the team's maps at
  time t (before the step's scans): ``w_f rho_f(c) + w_e rho_e(c)`` (eqs. 17, 18), minus
  ``w_t (pi_v + n_bar(t + 1) pi_t)`` if the UAV is shot down in the step: the survival
  payoff of eq. 19 it loses, n-bar over the UAVs alive before the threats act. The
  rivaling force is left out: it is a planning term about the other UAVs' intentions,
  not an outcome of the move.
- ``targets``: the true confirmations the step made, each shared equally among the UAVs
  that scanned its cell in the step, minus 1 for a UAV shot down. Summed over the team
  this is the change in the ``true`` metric minus the UAVs lost. It uses the truth, for
  the reward only.

A UAV dead before the step gets 0.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mission_ctrl.search.planner import PlannerParams
from mission_ctrl.search.rewards import (
    exploration_reward,
    n_bar,
    target_confirmation_reward,
)
from mission_ctrl.search.session import SearchSession


@dataclass
class Before:
    """What a reward needs of the time-t maps, taken before the step changes them."""

    cells: np.ndarray  # (R, N) the cell each live UAV enters (0 for the dead)
    gain: np.ndarray | None = None  # (R, N) paper: w_f rho_f + w_e rho_e of that cell
    cost: np.ndarray | None = None  # (R,) paper: what a UAV lost in the step costs
    true: np.ndarray | None = None  # (R, C) targets: confirmed cells that hold a target


def snapshot(kind: str, session: SearchSession, is_target: np.ndarray, params: PlannerParams,
             T_f: int, alive: np.ndarray) -> Before:
    """The time-t values of the step about to be made (``alive``: before it, ``(R, N)``)."""
    grid, maps = session.grid, session.maps
    cells = np.where(alive, grid.cell_of[session.fleet.committed], 0)
    if kind == "targets":
        return Before(cells, true=maps.confirmed & is_target)
    p = params
    P = np.take_along_axis(maps.target_probability, cells, axis=1)
    zeta = np.take_along_axis(maps.confirmed, cells, axis=1)
    chi = np.take_along_axis(maps.certainty, cells, axis=1)
    gain = p.w_f * target_confirmation_reward(P, zeta, p.pc, p.pf, p.beta, p.pi_t)
    gain += p.w_e * exploration_reward(chi)
    nbar = n_bar(maps.target_probability, maps.confirmed, alive.sum(axis=1), session.t + 1, T_f)
    return Before(cells, gain=gain, cost=p.w_t * (p.pi_v + nbar * p.pi_t))


def rewards(kind: str, session: SearchSession, is_target: np.ndarray, before: Before,
            alive: np.ndarray, lost: np.ndarray) -> np.ndarray:
    """``(R, N)`` rewards of the step just made (``alive``: before it; ``lost``: in it)."""
    if kind == "paper":
        out = before.gain - lost * before.cost[:, None]
    else:
        now = session.maps.confirmed & is_target
        change = now.astype(np.int64) - before.true  # +1 a new true confirmation
        mine = np.take_along_axis(change, before.cells, axis=1)
        same = (before.cells[:, :, None] == before.cells[:, None, :]) & alive[:, None, :]
        out = mine / np.maximum(same.sum(axis=2), 1) - lost
    return np.where(alive, out, 0.0)
