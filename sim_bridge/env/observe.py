"""What each UAV observes: its maps as channels, its pose, its viable moves.

The maps are the UAV's own: under the networked model (``comm_*`` keys) its per-UAV maps,
with perfect communication the shared maps, which every UAV holds. They are beliefs
(P, chi, zeta, and the threat map K, known a priori); where the targets are is never
part of them. Arrays are ``[channel, y, x]``: row index y grows northwards, column index
x eastwards, as the grid's cells (``c = y * Lx + x``).

With ``window=W`` each UAV sees a ``(2W + 1) x (2W + 1)`` window centred on the cell it
is in (row j is ``y - W + j``, column i is ``x - W + i``); cells outside the grid read
:data:`PADDING`: P 0, chi 1, zeta 0, K 1, that is nothing to find, nothing to learn and
certain loss, so the edge looks like a wall.
"""

from __future__ import annotations

import numpy as np
from numpy.lib.stride_tricks import sliding_window_view

from mission_ctrl.search.grid import N_ORIENT
from mission_ctrl.search.maps import SearchMaps

from .core import SearchCore

CHANNELS = ("target_probability", "certainty", "confirmed", "threat")
PADDING = np.array([0.0, 1.0, 0.0, 1.0], dtype=np.float32)  # per channel, outside the grid
POSE = ("x", "y", "o", "next_x", "next_y", "next_o")  # o: 0..7 = N, NE, E, SE, S, SW, W, NW


def map_channels(maps: SearchMaps) -> np.ndarray:
    """``(K, 4, C)`` float32: P, chi, zeta, K of each of the K map sets."""
    P = maps.target_probability
    out = np.empty((P.shape[0], len(CHANNELS), P.shape[1]), dtype=np.float32)
    out[:, 0], out[:, 1] = P, maps.certainty
    out[:, 2], out[:, 3] = maps.confirmed, maps.threat
    return out


def map_shape(Lx: int, Ly: int, window: int | None) -> tuple[int, int, int]:
    """The shape of one UAV's map observation."""
    side = None if window is None else 2 * window + 1
    return (len(CHANNELS), Ly if side is None else side, Lx if side is None else side)


def observations(core: SearchCore) -> np.ndarray:
    """``(R, N, 4, H, W)`` float32, a new array: every UAV's own maps (or its window)."""
    maps, per_uav = core.own_maps()
    R, N, Lx, Ly = core.R, core.N, core.Lx, core.Ly
    stack = map_channels(maps).reshape(-1, len(CHANNELS), Ly, Lx)
    W = core.options.window
    if W is None:
        if per_uav:
            return stack.reshape(R, N, len(CHANNELS), Ly, Lx)
        return np.repeat(stack[:, None], N, axis=1)
    padded = np.empty((stack.shape[0], len(CHANNELS), Ly + 2 * W, Lx + 2 * W), np.float32)
    padded[:] = PADDING[None, :, None, None]
    padded[:, :, W:W + Ly, W:W + Lx] = stack
    views = sliding_window_view(padded, (2 * W + 1, 2 * W + 1), axis=(2, 3))
    cells = core.grid.cell_of[core.session.fleet.current]  # (R, N)
    k = np.arange(R)[:, None] * (N if per_uav else 1) + (np.arange(N) if per_uav else 0)
    return views[np.broadcast_to(k, (R, N)), :, cells // Lx, cells % Lx]


def poses(core: SearchCore) -> np.ndarray:
    """``(R, N, 6)`` int64: (x, y, o) of each UAV's state at t and of its committed next
    state (the one its move u(t) leads to; the action chooses the move after it)."""
    f = core.session.fleet
    out = np.empty((core.R, core.N, len(POSE)), dtype=np.int64)
    for k, states in enumerate((f.current, f.committed)):
        c, o = np.divmod(states, N_ORIENT)
        out[..., 3 * k + 1], out[..., 3 * k] = np.divmod(c, core.Lx)
        out[..., 3 * k + 2] = o
    return out


def action_masks(core: SearchCore) -> np.ndarray:
    """``(R, N, 3)`` int8: 1 where the move (l, f, r) is viable (all 0 for a dead UAV)."""
    return core.masks().astype(np.int8)
