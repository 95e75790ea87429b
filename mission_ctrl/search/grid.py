"""The search area as a cellular grid and the UAV dynamics on it (paper Sec. II-B).

A state is ``(x, y, o)``: cell ``(x, y)`` (0-indexed, x east, y north) and orientation
``o`` in 0..7 = N, NE, E, SE, S, SW, W, NW. It is encoded as one integer
``s = (y * Lx + x) * 8 + o``. A move ``m`` in {0, 1, 2} = (l, f, r) turns by ``m - 1``
(mod 8) and then advances one cell in the new orientation.

The *viable* states are those from which an infinite in-bounds path exists (the greatest
fixed point of "some move lands in the set"): vehicles start in it and only ever move
inside it, so none leaves the area or gets trapped against an edge.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import lru_cache

import numpy as np

N_ORIENT = 8
MOVES = ("l", "f", "r")
ORIENTATION_NAMES = ("N", "NE", "E", "SE", "S", "SW", "W", "NW")
# unit step (dx, dy) of each orientation
DX = np.array([0, 1, 1, 1, 0, -1, -1, -1], dtype=np.int64)
DY = np.array([1, 1, 0, -1, -1, -1, 0, 1], dtype=np.int64)
UNREACHABLE = np.iinfo(np.uint16).max


class GridError(ValueError):
    """A grid on which the dynamics cannot run (too small to hold a 45-degree loop)."""


@dataclass(frozen=True, eq=False)
class Grid:
    """Geometry fixed by the grid size: successor table, viability, reach steps.

    Build it with :func:`make_grid`, which caches one instance per size.

    ``succ[s, m]`` is the viable successor state of state ``s`` under move ``m``, or the
    sentinel ``S = n_states`` where that successor is not viable (the sentinel's own
    successors are the sentinel, and its cell is the sentinel cell ``C = n_cells``), so
    that look-ahead trees can be expanded by plain indexing.
    """

    Lx: int
    Ly: int
    succ: np.ndarray = field(repr=False)  # (S + 1, 3) int64
    viable: np.ndarray = field(repr=False)  # (S,) bool
    cell_of: np.ndarray = field(repr=False)  # (S + 1,) int64, sentinel -> C

    @property
    def n_cells(self) -> int:
        return self.Lx * self.Ly

    @property
    def n_states(self) -> int:
        return self.n_cells * N_ORIENT

    @property
    def sentinel(self) -> int:
        return self.n_states

    def state(self, x: int, y: int, o: int) -> int:
        return (y * self.Lx + x) * N_ORIENT + o

    def cell(self, x: int, y: int) -> int:
        return y * self.Lx + x

    def decode(self, s: int) -> tuple[int, int, int]:
        """``(x, y, o)`` of state ``s``."""
        c, o = divmod(int(s), N_ORIENT)
        y, x = divmod(c, self.Lx)
        return x, y, o

    def cell_xy(self, c: int) -> tuple[int, int]:
        y, x = divmod(int(c), self.Lx)
        return x, y

    def visitable_cells(self) -> np.ndarray:
        """Cells some viable state can move into (on a full grid: all but the corners).

        A corner may hold a viable state (heading diagonally inwards) that no move enters.
        """
        out = np.zeros(self.n_cells + 1, dtype=bool)
        out[self.cell_of[self.succ[: self.n_states][self.viable]]] = True
        return out[: self.n_cells]

    def first_move(self, s: int) -> int:
        """The first move u(0): ``f``, else the first viable of ``l``, ``r``."""
        for m in (1, 0, 2):
            if self.succ[s, m] != self.sentinel:
                return m
        raise GridError(f"state {self.decode(s)} has no viable successor")

    def force_table(self, offset: float = 1.0) -> np.ndarray:
        """``1 / (l[s, c] + offset)`` (eq. 26), 0 where unreachable; cached per grid size."""
        return _force_table(self.Lx, self.Ly, float(offset))

    def reach_steps(self) -> np.ndarray:
        """``l[s, c]``: least moves from viable state ``s`` to be in cell ``c``.

        Moves go through viable states only; the own cell is 0; ``UNREACHABLE`` where no
        path exists. Shape ``(S + 1, C + 1)`` with sentinel row and column unreachable.
        Computed once per grid size (cached).
        """
        return _reach_steps(self.Lx, self.Ly)


def _raw_successors(Lx: int, Ly: int) -> tuple[np.ndarray, np.ndarray]:
    """Successor state of every state under every move, and whether it is in bounds."""
    S = Lx * Ly * N_ORIENT
    s = np.arange(S)
    c, o = np.divmod(s, N_ORIENT)
    y, x = np.divmod(c, Lx)
    succ = np.empty((S, 3), dtype=np.int64)
    inb = np.empty((S, 3), dtype=bool)
    for m in range(3):
        o2 = (o + m - 1) % N_ORIENT
        x2 = x + DX[o2]
        y2 = y + DY[o2]
        inb[:, m] = (x2 >= 0) & (x2 < Lx) & (y2 >= 0) & (y2 < Ly)
        succ[:, m] = np.where(inb[:, m], (y2 * Lx + x2) * N_ORIENT + o2, 0)
    return succ, inb


@lru_cache(maxsize=16)
def make_grid(Lx: int, Ly: int) -> Grid:
    """The grid of ``Lx`` x ``Ly`` cells with its viable-state set (cached per size)."""
    if Lx < 4 or Ly < 4:
        raise GridError(
            f"grid {Lx}x{Ly} is too small: a 45-degree turn loop needs a 4x4 box, "
            "so no state is viable"
        )
    raw, inb = _raw_successors(Lx, Ly)
    S = Lx * Ly * N_ORIENT
    viable = np.ones(S, dtype=bool)
    while True:  # greatest fixed point
        ok = (inb & viable[raw]).any(axis=1)
        new = viable & ok
        if np.array_equal(new, viable):
            break
        viable = new
    if not viable.any():
        raise GridError(f"grid {Lx}x{Ly} has no viable state")
    succ = np.full((S + 1, 3), S, dtype=np.int64)
    good = inb & viable[raw] & viable[:, None]
    succ[:S][good] = raw[good]
    cell_of = np.empty(S + 1, dtype=np.int64)
    cell_of[:S] = np.arange(S) // N_ORIENT
    cell_of[S] = Lx * Ly
    for a in (succ, viable, cell_of):
        a.setflags(write=False)
    return Grid(Lx=Lx, Ly=Ly, succ=succ, viable=viable, cell_of=cell_of)


@lru_cache(maxsize=4)
def _force_table(Lx: int, Ly: int, offset: float) -> np.ndarray:
    reach = _reach_steps(Lx, Ly)
    with np.errstate(divide="ignore"):
        f = np.where(reach == UNREACHABLE, 0.0, 1.0 / (reach + offset))
    f.setflags(write=False)
    return f


@lru_cache(maxsize=4)
def _reach_steps(Lx: int, Ly: int) -> np.ndarray:
    """Reverse breadth-first search from every cell at once over the viable graph."""
    g = make_grid(Lx, Ly)
    S, C = g.n_states, g.n_cells
    succ = g.succ[:S]  # sentinel column S is never reached
    out = np.full((S + 1, C + 1), UNREACHABLE, dtype=np.uint16)
    # reached[c, s]: state s reaches cell c within the current number of moves
    reached = np.zeros((C, S + 1), dtype=bool)
    own = np.arange(S) // N_ORIENT
    start = g.viable
    reached[own[start], np.arange(S)[start]] = True
    out[:S][start, own[start]] = 0
    level = 0
    viable_cols = np.flatnonzero(g.viable)
    while True:
        level += 1
        nxt = reached[:, succ[viable_cols]].any(axis=2)  # (C, V)
        new = nxt & ~reached[:, viable_cols]
        if not new.any():
            break
        ci, vi = np.nonzero(new)
        out[viable_cols[vi], ci] = level
        reached[ci, viable_cols[vi]] = True
    out.setflags(write=False)
    return out
