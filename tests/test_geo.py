"""The grid on the Earth: cell centres and their inverse, to the centimetre."""

import math

import numpy as np
import pymap3d.vincenty as vincenty
import pytest

from mission_ctrl.geo import GeoError, GeoGrid


@pytest.mark.parametrize(
    "lat0, lon0, heading, size",
    [(47.397742, 8.545594, 0.0, 30.0), (-35.363262, 149.165237, 37.5, 50.0),
     (64.1, -21.9, 90.0, 10.0), (0.0, 179.99, 200.0, 25.0)],
)
def test_cell_centres_map_back_to_their_cell_and_sit_cell_size_apart(lat0, lon0, heading, size):
    g = GeoGrid(lat0, lon0, size, 20, 20, heading=heading)
    x, y = np.meshgrid(np.arange(20), np.arange(20))
    lat, lon = g.cell_center(x, y)
    cx, cy = g.cell_of(lat, lon)
    assert np.array_equal(cx, x) and np.array_equal(cy, y)
    gx, gy = g.latlon_to_grid(lat, lon)
    assert np.abs(gx - (x + 0.5) * size).max() < 0.01 and np.abs(gy - (y + 0.5) * size).max() < 0.01
    # geodesic distance on the ellipsoid between neighbours: the cell size, to 1 cm
    d, az = vincenty.vdist(lat[0, 0], lon[0, 0], lat[0, 19], lon[0, 19])
    assert d == pytest.approx(19 * size, abs=0.01)
    assert az == pytest.approx((heading + 90) % 360, abs=0.01)
    d, az = vincenty.vdist(lat[0, 0], lon[0, 0], lat[19, 0], lon[19, 0])
    assert d == pytest.approx(19 * size, abs=0.01)


def test_points_inside_a_cell_belong_to_it():
    g = GeoGrid(47.0, 8.0, 40.0, 10, 10, heading=30.0)
    rng = np.random.default_rng(0)
    gx, gy = rng.uniform(0, 400, 500), rng.uniform(0, 400, 500)
    lat, lon = g.grid_to_latlon(gx, gy)
    cx, cy = g.cell_of(lat, lon)
    inner = (np.abs(gx / 40 - np.round(gx / 40)) > 1e-6) & (np.abs(gy / 40 - np.round(gy / 40)) > 1e-6)
    assert np.array_equal(cx[inner], np.floor(gx / 40)[inner].astype(int))
    assert np.array_equal(cy[inner], np.floor(gy / 40)[inner].astype(int))
    assert g.inside(cx, cy).all()
    assert not g.inside(-1, 3) and not g.inside(3, 10)


def test_orientations_become_true_headings():
    g = GeoGrid(47.0, 8.0, 40.0, 10, 10, heading=30.0)
    assert list(g.yaw(range(8))) == [30, 75, 120, 165, 210, 255, 300, 345]


def test_outline_is_counter_clockwise():
    g = GeoGrid(47.0, 8.0, 40.0, 10, 20)
    (la, lo) = zip(*g.corners())
    area2 = sum(lo[i] * la[(i + 1) % 4] - lo[(i + 1) % 4] * la[i] for i in range(4))
    assert area2 > 0


@pytest.mark.parametrize(
    "kwargs, field",
    [({"lat0": 91.0}, "lat0"), ({"lon0": -181.0}, "lon0"), ({"cell_size": 0.0}, "cell_size"),
     ({"altitude": 0.0}, "altitude"), ({"lat0": math.nan}, "lat0")],
)
def test_bad_placements_are_refused(kwargs, field):
    args = dict(lat0=47.0, lon0=8.0, cell_size=30.0, Lx=20, Ly=20) | kwargs
    with pytest.raises(GeoError, match=f"^{field}"):
        GeoGrid(**args)
