"""Plan geometry from the search grid: the search area, threat regions and cells as polygons.

A threat's attack region is the set of cells within distance ``phi`` of its cell
(:func:`mission_ctrl.search.maps.attack_region`, Chebyshev by default, Euclidean as the
option), clipped to the grid. Its fence polygon is the exact outline of the union of those
cells (the clipped square for Chebyshev, a staircase for Euclidean), or with ``hull=True``
the convex hull of the cells' corners (fewer vertices, a little more area).

Outlines are computed in grid cells, counter-clockwise (the grid plane is right-handed, x
then y, so counter-clockwise there is counter-clockwise on the map), starting from the
south-west-most vertex, and only then placed on the Earth with ``GeoGrid.grid_to_latlon``.
"""

from __future__ import annotations

from typing import Iterable, Sequence

import numpy as np

from mission_ctrl.geo import GeoGrid
from mission_ctrl.search.maps import attack_region

from .items import LatLon
from .model import FencePolygon

Cell = tuple[int, int]
Vertex = tuple[int, int]


def cell_xy(cell, Lx: int) -> Cell:
    """(x, y) of a cell given as (x, y) or as a flat index ``y * Lx + x`` (the maps' convention)."""
    if np.ndim(cell) == 0:
        y, x = divmod(int(cell), Lx)
        return x, y
    x, y = cell
    return int(x), int(y)


def _drop_collinear(ring: list[Vertex]) -> list[Vertex]:
    out: list[Vertex] = []
    n = len(ring)
    for i, p in enumerate(ring):
        a, b = ring[i - 1], ring[(i + 1) % n]
        if (p[0] - a[0]) * (b[1] - p[1]) - (p[1] - a[1]) * (b[0] - p[0]) != 0:
            out.append(p)
    return out


def cells_outline(cells: Iterable[Cell]) -> list[Vertex]:
    """The outline of a union of unit cells: grid vertices, counter-clockwise, open, no collinear points.

    The union must be one piece without holes or cells touching only at a corner (true of
    every attack region); otherwise ValueError.
    """
    cellset = {(int(x), int(y)) for x, y in cells}
    if not cellset:
        raise ValueError("no cells to outline")
    nxt: dict[Vertex, Vertex] = {}
    for x, y in cellset:
        # each side with no neighbour is a boundary edge, directed with the cell on its left
        for (nx, ny), a, b in (((x, y - 1), (x, y), (x + 1, y)),
                               ((x + 1, y), (x + 1, y), (x + 1, y + 1)),
                               ((x, y + 1), (x + 1, y + 1), (x, y + 1)),
                               ((x - 1, y), (x, y + 1), (x, y))):
            if (nx, ny) not in cellset:
                if a in nxt:
                    raise ValueError(f"cells touch only at the corner {a}: the outline is not one ring")
                nxt[a] = b
    start = min(nxt, key=lambda v: (v[1], v[0]))
    ring = [start]
    v = nxt[start]
    while v != start:
        ring.append(v)
        v = nxt[v]
    if len(ring) != len(nxt):
        raise ValueError("the cells form several pieces or have holes: the outline is not one ring")
    out = _drop_collinear(ring)
    k = min(range(len(out)), key=lambda i: (out[i][1], out[i][0]))
    return out[k:] + out[:k]


def convex_hull(points: Iterable[Vertex]) -> list[Vertex]:
    """Counter-clockwise convex hull (Andrew's monotone chain), from the south-west-most point."""
    pts = sorted(set((int(a), int(b)) for a, b in points))
    if len(pts) < 3:
        return pts

    def cross(o, a, b):
        return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])

    lower: list[Vertex] = []
    for p in pts:
        while len(lower) >= 2 and cross(lower[-2], lower[-1], p) <= 0:
            lower.pop()
        lower.append(p)
    upper: list[Vertex] = []
    for p in reversed(pts):
        while len(upper) >= 2 and cross(upper[-2], upper[-1], p) <= 0:
            upper.pop()
        upper.append(p)
    hull = lower[:-1] + upper[:-1]
    k = min(range(len(hull)), key=lambda i: (hull[i][1], hull[i][0]))
    return hull[k:] + hull[:k]


def region_cells(grid: GeoGrid, threat, phi: float, metric: str = "chebyshev") -> list[Cell]:
    """The cells of a threat's attack region, clipped to the grid (``attack_region``'s cells)."""
    tx, ty = cell_xy(threat, grid.Lx)
    if not grid.inside(tx, ty):
        raise ValueError(f"threat cell ({tx}, {ty}) is outside the {grid.Lx}x{grid.Ly} grid")
    mask = attack_region(grid.Lx, grid.Ly, tx, ty, phi, metric).reshape(grid.Ly, grid.Lx)
    ys, xs = np.nonzero(mask)
    return [(int(x), int(y)) for x, y in zip(xs, ys)]


def region_outline(grid: GeoGrid, threat, phi: float, metric: str = "chebyshev", *,
                   hull: bool = False) -> list[Vertex]:
    """A threat region's outline in grid vertices: exact union of cells, or its convex hull."""
    cells = region_cells(grid, threat, phi, metric)
    if hull:
        return convex_hull((x + dx, y + dy) for x, y in cells for dx in (0, 1) for dy in (0, 1))
    return cells_outline(cells)


def vertices_latlon(grid: GeoGrid, vertices: Sequence[Vertex]) -> tuple[LatLon, ...]:
    """Grid vertices (cell corners) placed on the Earth as (lat, lon)."""
    v = np.asarray(vertices, dtype=float).reshape(-1, 2)
    lat, lon = grid.grid_to_latlon(v[:, 0] * grid.cell_size, v[:, 1] * grid.cell_size)
    return tuple((float(a), float(b)) for a, b in zip(np.atleast_1d(lat), np.atleast_1d(lon)))


def search_area_fence(grid: GeoGrid) -> FencePolygon:
    """The search area as an inclusion polygon: the grid's four corners, counter-clockwise from SW."""
    return FencePolygon(tuple(grid.corners()), inclusion=True)


def threat_fences(grid: GeoGrid, threats: Iterable, phi: float, metric: str = "chebyshev", *,
                  hull: bool = False) -> list[FencePolygon]:
    """One exclusion polygon per threat: the outline of its attack region (see the module doc)."""
    return [FencePolygon(vertices_latlon(grid, region_outline(grid, t, phi, metric, hull=hull)),
                         inclusion=False) for t in threats]


def cell_polygon(grid: GeoGrid, cell) -> tuple[LatLon, ...]:
    """A cell's four corners as (lat, lon), counter-clockwise from its south-west corner."""
    x, y = cell_xy(cell, grid.Lx)
    return vertices_latlon(grid, [(x, y), (x + 1, y), (x + 1, y + 1), (x, y + 1)])


def cell_centres(grid: GeoGrid, cells: Iterable) -> list[LatLon]:
    """Centres of cells as (lat, lon), in order."""
    xy = [cell_xy(c, grid.Lx) for c in cells]
    if not xy:
        return []
    x, y = np.asarray(xy, dtype=float).T
    lat, lon = grid.cell_center(x, y)
    return [(float(a), float(b)) for a, b in zip(np.atleast_1d(lat), np.atleast_1d(lon))]
