"""The world's random parts checked statistically: the sensor's rates, the kill rate of
overlapping threats, the placement of targets and threats, the independence of the
streams, and the radio's delivery rate. Every bound is stated with its failure
probability, below 1e-6: Hoeffding's ``P(|mean - p| >= eps) <= 2 exp(-2 n eps^2)`` for
rates, the Wilson-Hilferty normal approximation of chi-square (|z| < 5.5, two-sided 4e-8)
for uniformity, and |r| sqrt(n) < 5.5 for correlations of independent uniforms."""

from __future__ import annotations

import math

import numpy as np

from sim_bridge import scenario as sc
from sim_bridge.radio import CommConfig, Radio
from sim_bridge.world import SensorModel, SimWorld, World, world_draws

FAIL = 1e-6


def hoeffding_eps(n: int, fail: float = FAIL) -> float:
    """The half-width that a mean of n draws in [0, 1] leaves with probability < fail."""
    return math.sqrt(math.log(2 / fail) / (2 * n))


def chi_square_z(counts: np.ndarray, expected: np.ndarray) -> float:
    """Wilson-Hilferty: chi-square with k degrees of freedom as a standard normal z."""
    x = float(((counts - expected) ** 2 / expected).sum())
    k = counts.size - 1
    return ((x / k) ** (1 / 3) - (1 - 2 / (9 * k))) / math.sqrt(2 / (9 * k))


def test_the_sensor_detects_a_target_with_pc_and_false_alarms_with_pf():
    s = sc.preset("paper")
    u = np.concatenate([world_draws(s, 11, r)[0].reshape(-1) for r in range(200)])  # 250 000
    n = u.size
    sensor = SensorModel(0.8, 0.1)
    on_target = sensor.read(np.ones(n, bool), u).mean()
    on_empty = sensor.read(np.zeros(n, bool), u).mean()
    eps = hoeffding_eps(n)  # 0.0054
    assert abs(on_target - 0.8) < eps and abs(on_empty - 0.1) < eps, (on_target, on_empty, eps)


def test_a_uav_in_two_overlapping_attack_regions_dies_with_probability_0_36():
    """Every UAV of every run that has such a cell sits in a cell of two regions
    (k = 1 - 0.8^2) at every step: the world's kills, n of about 100 000 draws."""
    s = sc.preset("paper")
    world = SimWorld(s, 12, range(200))
    overlap = np.isclose(world.threat, 0.36)
    has = overlap.any(axis=1)
    cells = np.repeat(overlap.argmax(axis=1)[:, None], s.search.N, axis=1)  # (R, N)
    killed = np.stack([world.on_arrivals(step, cells)[1] for step in range(1, s.search.T_f + 1)])
    draws = killed[:, has]  # (T_f, runs with an overlap, N)
    n = draws.size
    assert n > 50_000, n  # enough runs have an overlap
    assert abs(draws.mean() - 0.36) < hoeffding_eps(n), (draws.mean(), n)
    # and where k = 0 nobody dies
    safe = np.repeat(np.argmin(world.threat, axis=1)[:, None], s.search.N, axis=1)
    assert world.threat[0, safe[0, 0]] == 0.0
    assert not any(world.on_arrivals(step, safe)[1].any() for step in range(1, 50))


def test_targets_and_threats_are_placed_uniformly_on_distinct_cells():
    s = sc.preset("paper")
    runs = 4000
    C = s.search.Lx * s.search.Ly
    tcount, hcount = np.zeros(C), np.zeros(C)
    for r in range(runs):
        w = World.draw(s, 13, r)
        assert len(set(w.targets.tolist())) == s.world.targets  # distinct
        assert len(set(w.threats.tolist())) == s.world.M
        tcount[w.targets] += 1
        hcount[w.threats] += 1
    # every cell equally likely: runs * k / C expected in each (200 targets, 50 threats)
    assert abs(chi_square_z(tcount, np.full(C, runs * s.world.targets / C))) < 5.5
    assert abs(chi_square_z(hcount, np.full(C, runs * s.world.M / C))) < 5.5


def test_a_cell_placement_is_not_biased_towards_low_indices():
    """A placement that always takes the lowest free cells would pass the count test with
    runs x k a multiple of C; the mean cell index must be the middle one, (C - 1) / 2."""
    s = sc.preset("paper")
    C = s.search.Lx * s.search.Ly
    idx = np.concatenate([World.draw(s, 14, r).targets for r in range(2000)])  # 40 000
    # a uniform index on 0..C-1 has sd C / sqrt(12); without replacement the sd is smaller
    z = (idx.mean() - (C - 1) / 2) / (C / math.sqrt(12) / math.sqrt(idx.size))
    assert abs(z) < 5.5, z


def test_the_random_streams_are_independent_of_each_other_and_across_runs():
    s = sc.preset("paper")
    sensor = np.concatenate([world_draws(s, 15, r)[0].reshape(-1) for r in range(100)])
    threat = np.concatenate([world_draws(s, 15, r)[1].reshape(-1) for r in range(100)])
    other_run = np.concatenate([world_draws(s, 15, r + 1)[0].reshape(-1) for r in range(100)])
    other_seed = np.concatenate([world_draws(s, 16, r)[0].reshape(-1) for r in range(100)])
    n = sensor.size  # 125 000
    for a, b in ((sensor, threat), (sensor, other_run), (sensor, other_seed)):
        r = np.corrcoef(a, b)[0, 1]
        assert abs(r) * math.sqrt(n) < 5.5, r
    # and each stream is uniform on [0, 1): ten equal bins
    for u in (sensor, threat):
        counts = np.histogram(u, bins=10, range=(0, 1))[0]
        assert abs(chi_square_z(counts, np.full(10, n / 10))) < 5.5


def test_the_radio_delivers_a_message_in_range_with_probability_one_minus_comm_loss():
    N, R, steps = 6, 50, 200
    radio = Radio(CommConfig(comm_range=100, comm_loss=0.3), 17, range(R), N, 20)
    cells = np.zeros((R, N), dtype=np.int64)  # all in one cell: in range
    every = np.ones((R, N), dtype=bool)
    got = np.stack([radio.deliveries(k, cells, every, every) for k in range(1, steps + 1)])
    pairs = ~np.eye(N, dtype=bool)  # no message to oneself
    delivered = got[..., pairs]
    n = delivered.size  # 300 000
    assert abs(delivered.mean() - 0.7) < hoeffding_eps(n), delivered.mean()
    assert not got[..., np.eye(N, dtype=bool)].any()
    # out of range nothing arrives, whatever the draw
    far = np.tile(np.arange(N) * 5, (R, 1))  # 5 cells apart, range 4
    near = Radio(CommConfig(comm_range=4, comm_loss=0.0), 17, range(R), N, 40)
    d = near.deliveries(1, far, every, every)
    assert not d.any()
