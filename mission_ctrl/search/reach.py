"""Reach steps ``l(s, c)`` (eq. 26) by lookup, at a cost that does not grow with the grid.

``l(s, c)`` is the least number of moves, through viable states only, that takes a vehicle
from state ``s`` to be in cell ``c``. Two exact implementations:

* :class:`DenseReach` holds the whole ``states x cells`` table (one reverse breadth-first
  search from every cell). Fastest lookups; used on small grids (the paper's 20x20 table is
  2.5 MB, a 100x100 one would be 1.6 GB).
* :class:`TiledReach` holds tables that the geometry fixes once per grid, each by
  breadth-first search on a *virtual* grid that has only some of the four edges, and looks
  a pair up by where its two ends lie. Call an end *near* an edge when its cell is less
  than ``BAND`` cells from it, and a cell in a *corner* when it is near two edges.

  - Neither end near any edge: the free-space distance, a table by heading and relative
    offset.
  - The target cell in a corner, or else the source in a corner: one table per corner cell
    (reverse search from it), or per corner state (forward search), on the real grid: exact
    by construction.
  - Otherwise each end is near at most one edge, and the distance is the free-space one
    plus, for each edge that one end is near, the delay that this edge alone causes:
    ``l = l_free + sum over those edges e of (l_e - l_free)``, where ``l_e`` is the distance
    on the half-plane bounded by ``e`` only (tables by the near end's depth, the other end's
    depth and the offset along the edge).

  The delays of two edges add exactly and an edge further than ``BAND`` cells from both
  ends never changes a shortest path; both facts were established by comparing against the
  dense table on all pairs of many grids (the tests keep doing that), with 4 the least
  band width at which they hold.

Tables for 200x200 take about 45 MB, for 500x500 about 270 MB, against 640 GB for dense.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import lru_cache

import numpy as np

from .grid import N_ORIENT, UNREACHABLE, make_grid
from .reach_tables import (BAND, MARGIN, EdgeTables, box_bfs, box_viable, mirror_x, mirror_y,
                           transpose_o)

DENSE_MAX_ENTRIES = 1 << 22  # states x cells at or below which the dense table is used

# --- the exact implementations --------------------------------------------------------


class Reach:
    """``steps(states, cells)`` and ``force(states, cells, offset)`` for broadcastable
    integer arrays; the sentinel state ``S`` and sentinel cell ``C`` are unreachable."""

    Lx: int
    Ly: int

    def steps(self, states: np.ndarray, cells: np.ndarray) -> np.ndarray:
        raise NotImplementedError

    def force(
        self, states: np.ndarray, cells: np.ndarray, offset: float = 1.0, cutoff: int = 0
    ) -> np.ndarray:
        """``1 / (l + offset)`` (eq. 26), 0 where unreachable or, if ``cutoff``, where
        ``l > cutoff`` (the optional approximation)."""
        return _force_of(self.steps(states, cells), offset, cutoff)

    def force_pairs(
        self, others: np.ndarray, cells: np.ndarray, offset: float, cutoff: int = 0
    ) -> np.ndarray:
        """Force of every vehicle on every asked cell of its run: ``others`` ``(R, N)``
        states, ``cells`` ``(R, n, Q)`` -> ``(R, N, n, Q)``."""
        R, N = others.shape
        Lx, C = self.Lx, self.Lx * self.Ly
        # each distinct (run, cell) once: look-ahead trees overlap a lot
        keys = (np.arange(R)[:, None, None] * (C + 1) + cells).reshape(-1)
        uniq, inv = np.unique(keys, return_inverse=True)
        run, cell = np.divmod(uniq, C + 1)
        # (U, N) sources; with one run, (1, N) broadcast: each side is decoded once
        src = others[run] if R > 1 else others[:1]
        if cutoff and R > 1:
            src = np.broadcast_to(src, (len(uniq), N))
            # several runs: only vehicles within the cut-off (Chebyshev, which l never
            # undercuts) are looked up
            jc = np.minimum(src, C * N_ORIENT - 1) >> 3
            far = np.maximum(
                np.abs(jc % Lx - (cell % Lx)[:, None]), np.abs(jc // Lx - (cell // Lx)[:, None])
            )
            u, j = np.nonzero((far <= cutoff) & (cell < C)[:, None])
            fu = np.zeros((len(uniq), N))
            fu[u, j] = self.force(src[u, j], cell[u], offset, cutoff)
        elif R > 1 and (shared := self._shared_sources(others, run, cell, offset)) is not None:
            fu = shared
        else:  # one run: every vehicle against every cell by blocks, the fastest
            fu = self.force(src, cell[:, None], offset, cutoff)  # (U, N)
        return np.moveaxis(fu[inv.reshape(-1)].reshape(cells.shape + (N,)), -1, 1)

    def _shared_sources(self, others: np.ndarray, run: np.ndarray, cell: np.ndarray,
                        offset: float) -> np.ndarray | None:
        """Forces ``(U, N)`` of the sources of each asked (run, cell), looked up once per
        distinct (source state, cell) by blocks, when runs share most of their sources
        (the UAVs of one team, each deciding from its own records): exact, the same values
        as pair by pair; None where that would look up more than it saves."""
        states, sinv = np.unique(others, return_inverse=True)
        cells, cinv = np.unique(cell, return_inverse=True)
        if states.size * cells.size > 8 * cell.size * others.shape[1]:  # blocks: ~10x faster
            return None
        table = self.force(states[None, :], cells[:, None], offset)  # (cells, states)
        return table[cinv[:, None], sinv.reshape(others.shape)[run]]

    @property
    def nbytes(self) -> int:
        raise NotImplementedError


def _force_of(l: np.ndarray, offset: float, cutoff: int) -> np.ndarray:
    none = l == UNREACHABLE
    if cutoff:
        none |= l > cutoff
    return np.where(none, 0.0, 1.0 / (l.astype(np.float64) + offset))


@dataclass(eq=False)
class DenseReach(Reach):
    """The whole ``(S + 1) x (C + 1)`` table (:meth:`Grid.reach_steps`)."""

    Lx: int
    Ly: int
    table: np.ndarray = field(repr=False)
    _force: dict = field(default_factory=dict, repr=False)

    def steps(self, states, cells):
        return self.table[states, cells]

    def force_table(self, offset: float = 1.0, cutoff: int = 0) -> np.ndarray:
        """``force(s, c)`` for all pairs, cached per (offset, cutoff)."""
        f = self._force.get((offset, cutoff))
        if f is None:
            if cutoff:
                f = _force_of(self.table, offset, cutoff)
            else:
                f = make_grid(self.Lx, self.Ly).force_table(offset)
            self._force[offset, cutoff] = f
        return f

    def force(self, states, cells, offset: float = 1.0, cutoff: int = 0):
        return self.force_table(offset, cutoff)[states, cells]

    def force_pairs(self, others, cells, offset, cutoff: int = 0):
        flat = self.force_table(offset, cutoff).reshape(-1)  # one flat take is the fastest
        return flat.take(others[:, :, None, None] * (self.Lx * self.Ly + 1) + cells[:, None])

    @property
    def nbytes(self) -> int:
        return self.table.nbytes


@dataclass(eq=False)
class TiledReach(Reach):
    """Exact reach steps from tables whose size grows with the grid's sides, not its area."""

    Lx: int
    Ly: int
    free: np.ndarray = field(repr=False)  # (8, 2Ly-1, 2Lx-1)
    x_edge: EdgeTables = field(repr=False)  # west edge (east by reflection)
    y_edge: EdgeTables = field(repr=False)  # south edge, transposed (north by reflection)
    corner_source: np.ndarray = field(repr=False)  # (B, B, 8, Ly, Lx) from (a, b, o)
    corner_target: np.ndarray = field(repr=False)  # (B, B, Ly, Lx, 8) to cell (a, b)

    @classmethod
    def build(cls, Lx: int, Ly: int) -> "TiledReach":
        if min(Lx, Ly) < 3 * BAND:
            raise ValueError(f"tiled reach needs a grid at least {3 * BAND} cells wide")
        M = MARGIN
        W, H = 2 * Lx - 1 + 2 * M, 2 * Ly - 1 + 2 * M
        viable = box_viable(W, H)
        x0, y0 = Lx - 1 + M, Ly - 1 + M
        starts = [np.array([(y0 * W + x0) * N_ORIENT + o]) for o in range(N_ORIENT)]
        free = box_bfs(W, H, viable, starts, reverse=False, per_cell=True)
        free = np.ascontiguousarray(free[:, M : M + 2 * Ly - 1, M : M + 2 * Lx - 1])
        real = make_grid(Lx, Ly).viable
        B = BAND
        corner = [(b * Lx + a) * N_ORIENT for b in range(B) for a in range(B)]
        sources = [np.array([base + o]) for base in corner for o in range(N_ORIENT)]
        cs = box_bfs(Lx, Ly, real, sources, reverse=False, per_cell=True)
        cs = cs.reshape(B, B, N_ORIENT, Ly, Lx)
        targets = [base + np.arange(N_ORIENT) for base in corner]
        ct = box_bfs(Lx, Ly, real, targets, reverse=True, per_cell=False)
        ct = ct.reshape(B, B, Ly, Lx, N_ORIENT)
        return cls(
            Lx=Lx,
            Ly=Ly,
            free=free,
            x_edge=EdgeTables.build(Lx, Ly),
            y_edge=EdgeTables.build(Ly, Lx),
            corner_source=cs,
            corner_target=ct,
        )

    @property
    def nbytes(self) -> int:
        return (
            self.free.nbytes
            + self.x_edge.nbytes
            + self.y_edge.nbytes
            + self.corner_source.nbytes
            + self.corner_target.nbytes
        )

    # Every table lookup is ``table.take(src + cell)``: a flat index made of a part that
    # depends on the source state only and a part that depends on the cell only. Pairs add
    # the two elementwise; blocks (every state against every cell) add them as an outer sum.

    def _decode(self, states, cells):
        S, C = self.Lx * self.Ly * N_ORIENT, self.Lx * self.Ly
        s_ok, c_ok = states < S, cells < C
        s = np.where(s_ok, states, 0)
        c = np.where(c_ok, cells, 0)
        src = ((s >> 3) % self.Lx, (s >> 3) // self.Lx, s & 7)  # xs, ys, o
        return s_ok, c_ok, src, (c % self.Lx, c // self.Lx)

    def _near(self, x, y) -> np.ndarray:
        """Near the west, east, south, north edge, stacked on a first axis of 4."""
        B = BAND
        return np.stack((x < B, x >= self.Lx - B, y < B, y >= self.Ly - B))

    def _free_parts(self, o, xs, ys, xc, yc):
        W = 2 * self.Lx - 1
        src = o * ((2 * self.Ly - 1) * W) + (self.Ly - 1 - ys) * W + (self.Lx - 1 - xs)
        return self.free.reshape(-1), src, yc * W + xc

    def _edge_parts(self, edge, source_near, o, xs, ys, xc, yc):
        """Half-plane distance of edge 0..3 (west, east, south, north), by its source-near
        or its target-near table."""
        Lx, Ly = self.Lx, self.Ly
        if edge == 1:
            xs, xc, o = Lx - 1 - xs, Lx - 1 - xc, mirror_x(o)
        elif edge == 3:
            ys, yc, o = Ly - 1 - ys, Ly - 1 - yc, mirror_y(o)
        if edge in (0, 1):
            t, p_s, p_c, a_s, a_c = self.x_edge, xs, xc, ys, yc
        else:  # transposed: the south edge is the west edge of a Ly x Lx grid
            t, p_s, p_c, a_s, a_c = self.y_edge, ys, yc, xs, xc
            o = transpose_o(o)
        P, A = t.P, t.A
        if source_near:  # near_source[o, p_s, k, p_c], k = a_c - a_s + A - 1
            src = ((o * BAND + p_s) * (2 * A - 1) + (A - 1) - a_s) * P
            return t.near_source.reshape(-1), src, a_c * P + p_c
        # near_target[p_c, k, p_s, o]
        src = -a_s * (P * N_ORIENT) + p_s * N_ORIENT + o
        return t.near_target.reshape(-1), src, (p_c * (2 * A - 1) + a_c + A - 1) * (P * N_ORIENT)

    def _corner_parts(self, target, fx, fy, o, xs, ys, xc, yc):
        """The table of the corner cell (``target``) or corner state, for the corner
        reflected by ``fx``, ``fy`` onto the south-west one."""
        Lx, Ly, B, C = self.Lx, self.Ly, BAND, self.Lx * self.Ly
        if fx:
            o, xs, xc = mirror_x(o), Lx - 1 - xs, Lx - 1 - xc
        if fy:
            o, ys, yc = mirror_y(o), Ly - 1 - ys, Ly - 1 - yc
        if target:  # corner_target[yc, xc, ys, xs, o]
            return (self.corner_target.reshape(-1), (ys * Lx + xs) * N_ORIENT + o,
                    (yc * B + xc) * (C * N_ORIENT))
        # corner_source[ys, xs, o, yc, xc]
        return self.corner_source.reshape(-1), ((ys * B + xs) * N_ORIENT + o) * C, yc * Lx + xc

    @staticmethod
    def _corners(near):
        """(fx, fy, mask) of the four corner boxes, from the 4 near-edge flags."""
        for fx in (False, True):
            for fy in (False, True):
                yield fx, fy, (near[1] if fx else near[0]) & (near[3] if fy else near[2])

    def steps(self, states, cells):
        states = np.asarray(states, dtype=np.int64)
        cells = np.asarray(cells, dtype=np.int64)
        if states.ndim == 2 and cells.ndim == 2:  # every state against every cell
            if states.shape[1] == 1 and cells.shape[0] == 1:
                return self.steps_outer(states[:, 0], cells[0])
            if states.shape[0] == 1 and cells.shape[1] == 1:
                return self.steps_outer(states[0], cells[:, 0]).T
        shape = np.broadcast_shapes(states.shape, cells.shape)
        # decode each side at its own (unbroadcast) shape; only sums are full size
        s_ok, c_ok, (xs, ys, o), (xc, yc) = self._decode(states, cells)
        table, src, cell = self._free_parts(o, xs, ys, xc, yc)
        out = table.take(src + cell)
        near_s = self._near(xs, ys).any(axis=0)
        near_c = self._near(xc, yc).any(axis=0)
        idx = np.flatnonzero(np.broadcast_to(near_s, shape) | near_c)
        if idx.size:
            pick = [np.broadcast_to(v, shape).flat[idx] for v in (o, xs, ys, xc, yc)]
            fixed = self._near_edges(*pick, out.flat[idx].astype(np.int64))
            out.flat[idx] = np.minimum(fixed, UNREACHABLE)
        if not (s_ok.all() and c_ok.all()):
            out[~(s_ok & c_ok)] = UNREACHABLE
        return out

    def _near_edges(self, o, xs, ys, xc, yc, free):
        """Pairs with an end near an edge: the corner tables, else the added delays."""
        ns, nc = self._near(xs, ys), self._near(xc, yc)
        res = free.copy()
        corner_c = (nc[0] | nc[1]) & (nc[2] | nc[3])
        corner_s = (ns[0] | ns[1]) & (ns[2] | ns[3]) & ~corner_c
        k = np.flatnonzero(~corner_c & ~corner_s)
        if k.size:
            total = free[k].copy()
            unreachable = np.zeros(k.size, dtype=bool)
            for edge in range(4):
                ks, kc = ns[edge, k], nc[edge, k]
                for source_near, sel in ((True, ks), (False, kc & ~ks)):
                    j = np.flatnonzero(sel)
                    if j.size:
                        q = k[j]
                        table, src, cell = self._edge_parts(
                            edge, source_near, o[q], xs[q], ys[q], xc[q], yc[q]
                        )
                        d = table.take(src + cell)
                        unreachable[j] |= d == UNREACHABLE
                        total[j] += d - free[q]
            res[k] = np.where(unreachable, UNREACHABLE, total)
        for target, mask, near in ((False, corner_s, ns), (True, corner_c, nc)):
            for fx, fy, box in self._corners(near):
                q = np.flatnonzero(mask & box)
                if q.size:
                    table, src, cell = self._corner_parts(
                        target, fx, fy, o[q], xs[q], ys[q], xc[q], yc[q]
                    )
                    res[q] = table.take(src + cell)
        return res

    def steps_outer(self, states: np.ndarray, cells: np.ndarray) -> np.ndarray:
        """``l`` of every state against every cell, ``(len(states), len(cells))``: the
        rules of :meth:`steps` by blocks (sources near an edge x all cells, all sources x
        cells in a corner, ...), each one outer sum and one lookup."""
        s_ok, c_ok, (xs, ys, o), (xc, yc) = self._decode(states, cells)

        def block(parts):
            table, src, cell = parts
            return table.take(src[:, None] + cell[None, :])

        free = block(self._free_parts(o, xs, ys, xc, yc))
        ns, nc = self._near(xs, ys), self._near(xc, yc)
        if not (ns.any() or nc.any()):
            out = free
        else:
            corner_s = (ns[0] | ns[1]) & (ns[2] | ns[3])
            corner_c = (nc[0] | nc[1]) & (nc[2] | nc[3])
            out = free.astype(np.int64)
            bad = np.zeros(out.shape, dtype=bool)
            for edge in range(4):
                rows = np.flatnonzero(ns[edge] & ~corner_s)  # sources near this edge
                if rows.size:
                    d = block(self._edge_parts(edge, True, o[rows], xs[rows], ys[rows], xc, yc))
                    out[rows] += d - free[rows]
                    bad[rows] |= d == UNREACHABLE
                cols = np.flatnonzero(nc[edge] & ~corner_c)  # cells near it, other sources
                rows = np.flatnonzero(~ns[edge] & ~corner_s)
                if cols.size and rows.size:
                    d = block(self._edge_parts(
                        edge, False, o[rows], xs[rows], ys[rows], xc[cols], yc[cols]
                    ))
                    at = np.ix_(rows, cols)
                    out[at] += d - free[at]
                    bad[at] |= d == UNREACHABLE
            out[bad] = UNREACHABLE
            for fx, fy, box in self._corners(ns):
                rows = np.flatnonzero(box)
                if rows.size:
                    out[rows] = block(self._corner_parts(
                        False, fx, fy, o[rows], xs[rows], ys[rows], xc, yc
                    ))
            for fx, fy, box in self._corners(nc):  # a corner target takes precedence
                cols = np.flatnonzero(box)
                if cols.size:
                    out[:, cols] = block(self._corner_parts(
                        True, fx, fy, o, xs, ys, xc[cols], yc[cols]
                    ))
        out = np.minimum(out, UNREACHABLE).astype(np.uint16)
        if not (s_ok.all() and c_ok.all()):
            out[~s_ok] = UNREACHABLE
            out[:, ~c_ok] = UNREACHABLE
        return out


@lru_cache(maxsize=4)
def reach_for(Lx: int, Ly: int, mode: str = "auto") -> Reach:
    """The reach lookup of a grid (cached): dense when small or ``mode="dense"``."""
    g = make_grid(Lx, Ly)
    dense = g.n_states * g.n_cells <= DENSE_MAX_ENTRIES or min(Lx, Ly) < 3 * BAND
    if mode == "dense" or (mode == "auto" and dense):
        return DenseReach(Lx=Lx, Ly=Ly, table=g.reach_steps())
    if mode not in ("auto", "tiled"):
        raise ValueError(f"reach mode must be auto, dense or tiled, not {mode!r}")
    return TiledReach.build(Lx, Ly)
