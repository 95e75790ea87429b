"""The networked model (MODEL.md, Networked search): per-UAV maps and a radio."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sim_bridge import scenario as sc
from sim_bridge.direct import DirectRun
from sim_bridge.networked import NetworkedRun
from sim_bridge.radio import CommConfig, Radio

METRICS = ("found", "true", "false", "uncertainty", "alive")


def paper(*sets):
    return sc.apply_sets(sc.preset("paper"), list(sets))


@pytest.mark.parametrize("strategy", ["cooperative", "greedy", "random"])
def test_with_perfect_communication_every_uav_holds_the_fused_map_and_decides_as_the_shared_planner(strategy):
    """The per-UAV machinery forced on (an unlimited but finite range): every live UAV's
    maps equal the fused map after every step, and every metric is the shared-map run's."""
    s = paper("T_f=40", "pkill=0.4")
    shared = DirectRun(s, strategy, range(6))
    net = NetworkedRun(s, strategy, range(6), CommConfig(comm_range=1e9))
    for _ in range(40):
        shared.step()
        net.step()
        a, b = shared.metrics(), net.metrics()
        for m in METRICS:
            np.testing.assert_array_equal(a[m], b[m])
        fused, kn, alive = net.session.maps, net.knowledge, net.session.alive
        for r, i in zip(*np.nonzero(alive)):
            P, chi, zeta = kn.maps_of(r, i)
            np.testing.assert_array_equal(P, fused.target_probability[r])
            np.testing.assert_array_equal(chi, fused.certainty[r])
            np.testing.assert_array_equal(zeta, fused.confirmed[r])
        np.testing.assert_allclose(b["local_uncertainty"][alive.any(axis=1)],
                                   a["uncertainty"][alive.any(axis=1)])


def test_out_of_range_and_every_message_lost_each_uav_searches_alone():
    s = paper("T_f=30", "M=0")
    net = NetworkedRun(s, "cooperative", range(4), CommConfig(comm_range=0, comm_loss=1.0))
    for _ in range(30):
        net.step()
        assert (net.metrics()["messages_delivered"] == 0).all()
    kn = net.knowledge
    # each UAV applied exactly its own observations: certainty from its own path only
    made = kn.obs_made[1:31]  # (steps, R, N)
    for r in range(4):
        for i in range(5):
            chi = kn.maps_of(r, i)[1]
            cells, counts = np.unique(kn.obs_cell[1:31, r, i][made[:, r, i]], return_counts=True)
            expect = np.zeros_like(chi)
            expect[cells] = 1 - 0.5 ** counts
            np.testing.assert_allclose(chi, expect)
    # the records never changed: everyone believes the others at their first states
    assert (kn.rec_step == 0).all()


def test_relay_spreads_news_one_hop_per_step_along_a_chain():
    """Start cells 20 apart on the south edge, range 26: in 3 steps two UAVs drift apart
    by at most 6 cells, so each hears its neighbours (<= 26) and never a UAV two along
    (>= 34). Without relay the ends never hear each other; with relay, UAV 0's first
    observation reaches UAV 3, three hops away, three steps later."""
    s = paper("Lx=80", "Ly=20", "N=4", "M=0", "T_f=6")
    runs = {}
    for relay in (False, True):
        net = NetworkedRun(s, "greedy", [0], CommConfig(comm_range=26, comm_relay=relay))
        for _ in range(6):
            net.step()
        runs[relay] = net.knowledge
    kn = runs[True]
    # observation (1, 0) learned by UAV 1 at step 1, UAV 2 at step 2, UAV 3 at step 3
    assert [int(kn.learned[1, 0, i, 0]) for i in range(4)] == [1, 1, 2, 3]
    assert not runs[False].known[1, 0, 3, 0] and runs[False].known[1, 0, 1, 0]


def test_delivery_rate_is_one_minus_the_loss():
    """300 steps x 20 ordered pairs per run x 20 runs: 120,000 draws. With loss 0.3 the
    delivered fraction's standard deviation is 0.0013; the bound 0.01 is 7.5 of them
    (failure probability below 1e-12)."""
    N, R, steps = 5, 20, 300
    radio = Radio(CommConfig(comm_loss=0.3), seed=5, runs=range(R), N=N, Lx=20)
    cells = np.zeros((R, N), dtype=np.int64)
    everyone = np.ones((R, N), dtype=bool)
    got = sum(radio.deliveries(cells, everyone, everyone).sum() for _ in range(steps))
    rate = got / (steps * R * N * (N - 1))
    assert abs(rate - 0.7) < 0.01


def test_range_is_chebyshev_between_cells():
    radio = Radio(CommConfig(comm_range=2), seed=0, runs=[0], N=3, Lx=20)
    cells = np.array([[0 * 20 + 0, 2 * 20 + 2, 3 * 20 + 0]])  # (0,0), (2,2), (0,3)
    d = radio.deliveries(cells, np.ones((1, 3), bool), np.ones((1, 3), bool))[0]
    assert d[0, 1] and d[1, 0] and d[1, 2] and not d[0, 2] and not d[2, 0]


def test_a_delay_applies_news_that_many_steps_later():
    s = paper("T_f=8", "M=0")
    net = NetworkedRun(s, "cooperative", [0], CommConfig(comm_delay=2))
    for _ in range(8):
        net.step()
    kn = net.knowledge
    # another UAV's observation of step 1 is learned at the end of step 3, one's own at once
    assert int(kn.learned[1, 0, 0, 0]) == 1 and int(kn.learned[1, 0, 0, 1]) == 3
    assert kn.rec_step[0, 0, 1] == 6  # at step 8 the newest record of UAV 1 is step 6's
