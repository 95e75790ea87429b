"""The tables behind :class:`~.reach.TiledReach`: breadth-first searches on boxes.

Reflections of orientations, the viable states of a box, a bit-parallel breadth-first
search (64 searches per pass, one bit each, advancing only the states that gained bits),
and the half-plane tables of one grid edge.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .grid import DX, DY, N_ORIENT, UNREACHABLE

BAND = 4  # an end closer than this to an edge is "near" it (least width that is exact)
MARGIN = BAND + 4  # room left beyond a virtual grid's absent edges

_TURNS = np.array([-1, 0, 1], dtype=np.int64)


_MIRROR_X = (8 - np.arange(8)) % 8
_MIRROR_Y = (4 - np.arange(8)) % 8
_TRANSPOSE = (2 - np.arange(8)) % 8


def mirror_x(o: np.ndarray) -> np.ndarray:
    """Orientation seen in the grid reflected east-west (the move set is symmetric)."""
    return _MIRROR_X.take(o)


def mirror_y(o: np.ndarray) -> np.ndarray:
    """Orientation seen in the grid reflected north-south."""
    return _MIRROR_Y.take(o)


def transpose_o(o: np.ndarray) -> np.ndarray:
    """Orientation seen in the grid reflected about its diagonal (x and y swapped)."""
    return _TRANSPOSE.take(o)


# --- breadth-first search on a W x H box (all four sides are edges) ------------------


def box_viable(W: int, H: int) -> np.ndarray:
    """Viable states of a ``W x H`` box, flat ``(y * W + x) * 8 + o`` (greatest fixed point)."""
    v = np.ones((H, W, N_ORIENT), dtype=bool)
    while True:
        ok = np.zeros_like(v)
        for o in range(N_ORIENT):
            for t in _TURNS:
                o2 = (o + int(t)) % N_ORIENT
                dx, dy = int(DX[o2]), int(DY[o2])
                ys = slice(max(0, -dy), H - max(0, dy))
                xs = slice(max(0, -dx), W - max(0, dx))
                yt = slice(max(0, dy), H - max(0, -dy))
                xt = slice(max(0, dx), W - max(0, -dx))
                ok[ys, xs, o] |= v[yt, xt, o2]
        new = v & ok
        if np.array_equal(new, v):
            return v.reshape(-1)
        v = new


def box_bfs(
    W: int,
    H: int,
    viable: np.ndarray,
    groups: list[np.ndarray],
    reverse: bool,
    per_cell: bool,
) -> np.ndarray:
    """Moves from each group of start states (forward) or to it (``reverse``), over viable
    states of a ``W x H`` box: ``(len(groups), H, W)`` to cells if ``per_cell``, else
    ``(len(groups), H, W, 8)`` from or to states; ``UNREACHABLE`` where no path exists.

    Up to 64 searches run at once, one bit each in a word per state, advancing only the
    states that gained a bit in the last move; searches from nearby starts share most work.
    """
    S = W * H * N_ORIENT
    size = W * H if per_cell else S
    out = np.full((len(groups), size), UNREACHABLE, dtype=np.uint16)
    for first in range(0, len(groups), 64):
        batch = groups[first : first + 64]
        reached = np.zeros(S, dtype=np.uint64)
        cell_seen = np.zeros(W * H, dtype=np.uint64) if per_cell else None
        st = np.concatenate([np.asarray(g, dtype=np.int64) for g in batch])
        bits = np.concatenate(
            [np.full(len(g), np.uint64(1) << np.uint64(i), dtype=np.uint64) for i, g in enumerate(batch)]
        )
        merge = _Merge(S)
        merge_cells = _Merge(W * H) if per_cell else None
        keep = viable[st]
        st, bits = merge(st[keep], bits[keep])
        level = 0
        while st.size:
            reached[st] |= bits
            _record(out, first, level, st, bits, cell_seen, merge_cells)
            level += 1
            o = st & 7
            c = st >> 3
            x = c % W
            y = c // W
            if reverse:  # predecessors: came from the cell behind, turned by -1, 0, +1
                x2 = np.repeat((x - DX[o])[:, None], 3, axis=1)
                y2 = np.repeat((y - DY[o])[:, None], 3, axis=1)
                o2 = (o[:, None] - _TURNS) % N_ORIENT
            else:
                o2 = (o[:, None] + _TURNS) % N_ORIENT
                x2 = x[:, None] + DX[o2]
                y2 = y[:, None] + DY[o2]
            inside = (x2 >= 0) & (x2 < W) & (y2 >= 0) & (y2 < H)
            nxt = ((y2 * W + x2) * N_ORIENT + o2)[inside]
            nb = np.repeat(bits[:, None], 3, axis=1)[inside]
            ok = viable[nxt]
            nxt, nb = merge(nxt[ok], nb[ok])
            nb &= ~reached[nxt]
            ok = nb != 0
            st, bits = nxt[ok], nb[ok]
    shape = (len(groups), H, W) if per_cell else (len(groups), H, W, N_ORIENT)
    return out.reshape(shape)


class _Merge:
    """Unique keys and the OR of the bits of each, by scatter into scratch arrays of
    ``size`` (no sort)."""

    def __init__(self, size: int) -> None:
        self.pos = np.zeros(size, dtype=np.int64)
        self.acc = np.zeros(size, dtype=np.uint64)

    def __call__(self, keys: np.ndarray, bits: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        if not keys.size:
            return keys, bits
        order = np.arange(keys.size)
        self.pos[keys] = order  # the last occurrence of each key wins
        uniq = keys[self.pos[keys] == order]
        self.acc[uniq] = 0
        np.bitwise_or.at(self.acc, keys, bits)
        return uniq, self.acc[uniq]


def _record(out, first, level, st, bits, cell_seen, merge_cells) -> None:
    """Write ``level`` where a search reached a state (or a cell, first time) just now."""
    if cell_seen is not None:
        st, bits = merge_cells(st >> 3, bits)
        bits = bits & ~cell_seen[st]
        cell_seen[st] |= bits
        keep = bits != 0
        st, bits = st[keep], bits[keep]
    if not st.size:
        return
    flags = np.unpackbits(bits.astype("<u8").view(np.uint8).reshape(-1, 8), axis=1, bitorder="little")
    row, bit = np.nonzero(flags)
    out[first + bit, st[row]] = level


@dataclass(eq=False)
class EdgeTables:
    """Half-plane distances for the edge ``x = 0`` of a grid ``P`` wide and ``A`` long.

    ``near_source[o, a, k, x]``: from state ``(a, y, o)``, ``a < BAND``, to cell
    ``(x, y + k - (A - 1))``. ``near_target[b, k, x, o]``: from state ``(x, y, o)`` to cell
    ``(b, y + k - (A - 1))``, ``b < BAND``.
    """

    P: int
    A: int
    near_source: np.ndarray = field(repr=False)
    near_target: np.ndarray = field(repr=False)

    @classmethod
    def build(cls, P: int, A: int) -> "EdgeTables":
        M = MARGIN
        W, H = P + M, 2 * A - 1 + 2 * M
        y0 = A - 1 + M
        viable = box_viable(W, H)
        rows = slice(M, M + 2 * A - 1)
        sources = [
            np.array([(y0 * W + a) * N_ORIENT + o]) for o in range(N_ORIENT) for a in range(BAND)
        ]
        ns = box_bfs(W, H, viable, sources, reverse=False, per_cell=True)[:, rows, :P]
        ns = np.ascontiguousarray(ns.reshape(N_ORIENT, BAND, 2 * A - 1, P))  # flat lookups
        targets = [(y0 * W + b) * N_ORIENT + np.arange(N_ORIENT) for b in range(BAND)]
        nt = box_bfs(W, H, viable, targets, reverse=True, per_cell=False)[:, rows, :P]
        nt = np.ascontiguousarray(nt[:, ::-1])  # source row y0 - dy  ->  index dy + A - 1
        return cls(P=P, A=A, near_source=ns, near_target=nt)

    @property
    def nbytes(self) -> int:
        return self.near_source.nbytes + self.near_target.nbytes
