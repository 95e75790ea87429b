"""The search grid on the Earth: cells <-> WGS84 latitude/longitude.

The grid lies in the local east-north-up tangent plane of its origin (the outer corner of
cell (0, 0)), on the WGS84 ellipsoid (``pymap3d``). ``heading`` is the azimuth of the
grid's +y axis (its "north") in degrees clockwise from true north; +x points
``heading + 90``. Cell ``(x, y)`` is the square ``[x, x+1) x [y, y+1)`` times ``cell_size``
metres, and its centre is where a vehicle flies to scan it, at ``altitude`` metres above
the origin (MAV_FRAME_GLOBAL_RELATIVE_ALT).

Both directions are exact to well under a centimetre: the conversion is the ellipsoid's
own ENU transform, not a flat-Earth approximation.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pymap3d

from .config import rule_broken


class GeoError(ValueError):
    """An origin, cell size or altitude that cannot place a grid on the Earth."""


@dataclass(frozen=True)
class GeoGrid:
    """Placement of an ``Lx`` x ``Ly`` search grid on the Earth."""

    lat0: float  # origin latitude, degrees (the outer corner of cell (0, 0))
    lon0: float  # origin longitude, degrees
    cell_size: float  # metres
    Lx: int
    Ly: int
    heading: float = 0.0  # degrees clockwise from north of the grid's +y axis
    altitude: float = 50.0  # flight altitude above the origin (home), metres
    alt0: float = 0.0  # origin's height above the ellipsoid, metres (AMSL for plans)

    def __post_init__(self) -> None:
        for name, v in (("lat0", self.lat0), ("lon0", self.lon0), ("cell_size", self.cell_size),
                        ("heading", self.heading), ("altitude", self.altitude), ("alt0", self.alt0)):
            if not math.isfinite(v):
                raise GeoError(f"{name} = {v!r}: must be a finite number")
        if not -90.0 < self.lat0 < 90.0:
            raise GeoError(f"lat0 = {self.lat0}: a latitude must be in (-90, 90)")
        if not -180.0 <= self.lon0 <= 180.0:
            raise GeoError(f"lon0 = {self.lon0}: a longitude must be in [-180, 180]")
        if self.cell_size <= 0:
            raise GeoError(f"cell_size = {self.cell_size}: must be > 0 metres")
        if self.altitude <= 0:
            raise GeoError(f"altitude = {self.altitude}: must be > 0 metres above home")
        if self.Lx < 1 or self.Ly < 1:
            raise GeoError(f"grid {self.Lx}x{self.Ly}: must have at least one cell")

    # grid metres <-> east/north metres
    def _to_en(self, gx, gy):
        h = math.radians(self.heading)
        return gx * math.cos(h) + gy * math.sin(h), -gx * math.sin(h) + gy * math.cos(h)

    def _from_en(self, e, n):
        h = math.radians(self.heading)
        return e * math.cos(h) - n * math.sin(h), e * math.sin(h) + n * math.cos(h)

    def grid_to_latlon(self, gx, gy):
        """Latitude, longitude of grid-plane coordinates in metres (arrays allowed)."""
        e, n = self._to_en(np.asarray(gx, float), np.asarray(gy, float))
        lat, lon, _ = pymap3d.enu2geodetic(e, n, 0.0, self.lat0, self.lon0, self.alt0)
        return lat, lon

    def latlon_to_grid(self, lat, lon):
        """Grid-plane coordinates in metres of a latitude, longitude (arrays allowed)."""
        e, n, _ = pymap3d.geodetic2enu(
            np.asarray(lat, float), np.asarray(lon, float), self.alt0, self.lat0, self.lon0, self.alt0
        )
        return self._from_en(e, n)

    def cell_center(self, x, y):
        """Latitude, longitude of the centre of cell ``(x, y)``."""
        return self.grid_to_latlon(
            (np.asarray(x, float) + 0.5) * self.cell_size, (np.asarray(y, float) + 0.5) * self.cell_size
        )

    def cell_of(self, lat, lon):
        """Cell ``(x, y)`` that holds a latitude, longitude (may be outside the grid)."""
        gx, gy = self.latlon_to_grid(lat, lon)
        return (np.floor(gx / self.cell_size).astype(int), np.floor(gy / self.cell_size).astype(int))

    def inside(self, x, y):
        x, y = np.asarray(x), np.asarray(y)
        return (x >= 0) & (x < self.Lx) & (y >= 0) & (y < self.Ly)

    def yaw(self, orientation):
        """True heading in degrees [0, 360) of a grid orientation 0..7 (N, NE, ... NW)."""
        return (self.heading + 45.0 * np.asarray(orientation, float)) % 360.0

    def corners(self):
        """The grid's outline as (lat, lon) of its four corners, counter-clockwise from SW."""
        W, H = self.Lx * self.cell_size, self.Ly * self.cell_size
        return [tuple(float(v) for v in self.grid_to_latlon(gx, gy))
                for gx, gy in ((0, 0), (W, 0), (W, H), (0, H))]


@dataclass(frozen=True)
class Placement:
    """Where the search grid lies on the Earth: a scenario's placement keys."""

    lat0: float = 47.397742  # origin: outer corner of cell (0, 0) (PX4 SITL's default home)
    lon0: float = 8.545594
    cell_size: float = 30.0  # metres
    heading: float = 0.0  # degrees clockwise from north of the grid's +y axis
    altitude: float = 30.0  # flight altitude above home, metres

    def check(self) -> None:
        """Raise ConfigError naming the first key that cannot place a grid."""
        if not -90.0 < self.lat0 < 90.0:
            raise rule_broken(self, "lat0", "a latitude must be in (-90, 90)")
        if not -180.0 <= self.lon0 <= 180.0:
            raise rule_broken(self, "lon0", "a longitude must be in [-180, 180]")
        if self.cell_size <= 0:
            raise rule_broken(self, "cell_size", "must be > 0 metres")
        if self.altitude <= 0:
            raise rule_broken(self, "altitude", "must be > 0 metres above home")

    def grid(self, Lx: int, Ly: int) -> GeoGrid:
        """The :class:`GeoGrid` of an ``Lx`` x ``Ly`` grid placed here."""
        return GeoGrid(self.lat0, self.lon0, self.cell_size, Lx, Ly,
                       heading=self.heading, altitude=self.altitude)
