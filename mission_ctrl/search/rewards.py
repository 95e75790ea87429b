"""The four rewards of the multi-objective decision (paper Sec. III-A) and n-bar.

All functions are vectorised: map arguments carry leading run axes, cell arguments are
integer index arrays. Cell index ``C`` (one past the last) is the sentinel of impossible
look-ahead nodes; callers pad maps with one extra column for it.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from .reach import Reach



def target_confirmation_reward(
    P: np.ndarray, zeta: np.ndarray, pc: float, pf: float, beta: float, pi_t: float
) -> np.ndarray:
    """rho_f, eq. 17: chance of a new confirmation, ``[(pc - pf) p + pf] pi_t``."""
    return np.where(~zeta & (P >= beta), ((pc - pf) * P + pf) * pi_t, 0.0)


def exploration_reward(chi: np.ndarray) -> np.ndarray:
    """rho_e, eq. 18: expected certainty increase of one more scan."""
    return 0.5 * (1.0 - chi)


def n_bar(
    P: np.ndarray, zeta: np.ndarray, live: np.ndarray, tau: int, T_f: int
) -> np.ndarray:
    """Estimated targets one UAV can still identify after time tau.

    ``(sum of p over unconfirmed cells) / live UAVs * max(T_f - tau, 0) / T_f``
    (MODEL.md; the paper leaves n-bar undefined). Reduces the last axis.
    """
    remaining = np.where(zeta, 0.0, P).sum(axis=-1)
    return remaining / np.maximum(live, 1) * (max(T_f - tau, 0) / T_f)


def threat_avoidance_reward(
    k: np.ndarray, nbar: np.ndarray, pi_v: float, pi_t: float
) -> np.ndarray:
    """rho_t, eq. 19: the terminal payoff kept by surviving the cell."""
    return (1.0 - k) * (pi_v + nbar * pi_t)


def rivaling_force(
    reach: "Reach",
    offset: float,
    others: np.ndarray,
    alive: np.ndarray,
    cells: np.ndarray,
    who: np.ndarray | None = None,
    cutoff: int = 0,
) -> np.ndarray:
    """F_i at ``cells``, eqs. 26-27: ``sum over live j != i of 1 / (l_j + offset)``.

    ``reach`` looks up l, the least moves from a state to a cell (0 force where the cell
    cannot be reached); ``others`` ``(R, N)`` the committed next states of all vehicles,
    ``alive`` ``(R, N)``; ``cells`` ``(R, n, Q)`` the cells that vehicles ``who`` (default:
    all N, in order; or per run, ``(R, n)``) ask about. Returns ``(R, n, Q)``. Dead vehicles exert no force.
    ``cutoff`` > 0 is the optional approximation: no force from more than that many moves.
    """
    R, N = others.shape
    who = np.arange(N) if who is None else np.asarray(who)
    # f[r, j, i, q] = force of vehicle j on the q-th cell of vehicle who[i] (who[r, i])
    f = reach.force_pairs(others, cells, offset, cutoff)
    if who.ndim == 1:
        other = (np.arange(N)[:, None] != who[None, :])[None]  # (1, j, i)
    else:
        other = np.arange(N)[None, :, None] != who[:, None, :]  # (R, j, i)
    mask = alive[:, :, None] & other
    return (f * mask[..., None]).sum(axis=1)
