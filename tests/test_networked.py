"""The networked model (MODEL.md, Networked search): per-UAV maps and a radio."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sim_bridge import scenario as sc
from sim_bridge.direct_run import DirectRun
from sim_bridge.networked_run import NetworkedRun
from sim_bridge.radio import CommConfig, Radio

METRICS = ("found", "true", "false", "uncertainty", "alive")


def paper(*sets):
    return sc.apply_sets(sc.preset("paper"), list(sets))


@pytest.mark.parametrize("strategy", ["cooperative", "greedy", "random", "coordinated"])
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
    scanned = []  # the cells each UAV entered, step by step
    for _ in range(30):
        net.step()
        scanned.append(net.session.cells())
        assert (net.metrics()["messages_delivered"] == 0).all()
    kn, scanned = net.knowledge, np.array(scanned)  # (steps, R, N)
    # each UAV applied exactly its own observations: certainty from its own path only
    for r in range(4):
        for i in range(5):
            chi = kn.maps_of(r, i)[1]
            cells, counts = np.unique(scanned[:, r, i], return_counts=True)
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
    holders = {False: [], True: []}  # after each step: who holds UAV 0's observation of step 1
    for relay in (False, True):
        net = NetworkedRun(s, "greedy", [0], CommConfig(comm_range=26, comm_relay=relay))
        for _ in range(4):
            net.step()
            holders[relay].append([net.knowledge.knows(1, 0, i, 0) for i in range(4)])
    assert holders[True] == [[True, True, False, False], [True, True, True, False],
                             [True, True, True, True], [True, True, True, True]]
    assert holders[False] == [[True, True, False, False]] * 4


@pytest.mark.parametrize("comm", [
    CommConfig(comm_range=5, comm_loss=0.3, comm_relay=True),
    CommConfig(comm_range=4, comm_loss=0.2, comm_delay=2, comm_relay=True),
    CommConfig(comm_range=3, comm_delay=3),
], ids=["relay", "relay-delay", "delay"])
def test_keeping_observations_for_a_window_of_steps_changes_nothing(comm):
    """The knowledge keeps observations for N (delay + 1) + 1 steps with relay (delay + 2
    without): no copy can arrive later. The same runs keeping every step agree exactly."""
    s = paper("T_f=80", "pkill=0.3")
    ring = NetworkedRun(s, "cooperative", range(6), comm)
    full = NetworkedRun(s, "cooperative", range(6), comm, window=81)
    assert ring.knowledge.window < 40 and full.knowledge.window == 81
    for _ in range(80):
        ring.step()
        full.step()
        a, b = ring.metrics(), full.metrics()
        for m in a:
            np.testing.assert_array_equal(a[m], b[m])
    np.testing.assert_array_equal(ring.knowledge.maps.target_probability,
                                  full.knowledge.maps.target_probability)
    np.testing.assert_array_equal(ring.relayed_by, full.relayed_by)


def test_delivery_rate_is_one_minus_the_loss():
    """300 steps x 20 ordered pairs per run x 20 runs: 120,000 draws. With loss 0.3 the
    delivered fraction's standard deviation is 0.0013; the bound 0.01 is 7.5 of them
    (failure probability below 1e-12)."""
    N, R, steps = 5, 20, 300
    radio = Radio(CommConfig(comm_loss=0.3), seed=5, runs=range(R), N=N, Lx=20)
    cells = np.zeros((R, N), dtype=np.int64)
    everyone = np.ones((R, N), dtype=bool)
    got = sum(radio.deliveries(k, cells, everyone, everyone).sum()
              for k in range(1, steps + 1))
    rate = got / (steps * R * N * (N - 1))
    assert abs(rate - 0.7) < 0.01


def test_range_is_chebyshev_between_cells():
    radio = Radio(CommConfig(comm_range=2), seed=0, runs=[0], N=3, Lx=20)
    cells = np.array([[0 * 20 + 0, 2 * 20 + 2, 3 * 20 + 0]])  # (0,0), (2,2), (0,3)
    d = radio.deliveries(1, cells, np.ones((1, 3), bool), np.ones((1, 3), bool))[0]
    assert d[0, 1] and d[1, 0] and d[1, 2] and not d[0, 2] and not d[2, 0]


def test_the_draws_of_a_step_do_not_depend_on_the_order_steps_are_asked_in():
    cfg = CommConfig(comm_loss=0.5)
    cells, everyone = np.zeros((1, 6), np.int64), np.ones((1, 6), bool)
    in_order = Radio(cfg, seed=3, runs=[0], N=6, Lx=20)
    expected = [in_order.deliveries(k, cells, everyone, everyone) for k in (1, 2, 3)]
    shuffled = Radio(cfg, seed=3, runs=[0], N=6, Lx=20, keep=True)
    got = {k: shuffled.deliveries(k, cells, everyone, everyone) for k in (2, 3, 1)}
    assert all((got[k] == expected[k - 1]).all() for k in (1, 2, 3))
    assert not (expected[0] == expected[1]).all()


def test_a_delay_applies_news_that_many_steps_later():
    s = paper("T_f=8", "M=0")
    net = NetworkedRun(s, "cooperative", [0], CommConfig(comm_delay=2))
    held = []  # after each step: UAV 0 holds its own and UAV 1's observation of step 1
    for _ in range(8):
        net.step()
        held.append((net.knowledge.knows(1, 0, 0, 0), net.knowledge.knows(1, 0, 0, 1)))
    kn = net.knowledge
    # another UAV's observation of step 1 is learned at the end of step 3, one's own at once
    assert held[:3] == [(True, False), (True, False), (True, True)]
    assert kn.rec_step[0, 0, 1] == 6  # at step 8 the newest record of UAV 1 is step 6's


def test_on_a_tiled_grid_too_the_per_uav_machinery_with_perfect_radio_is_the_shared_planner():
    s = paper("Lx=40", "Ly=36", "N=8", "T_f=25")
    shared = DirectRun(s, "cooperative", range(2))
    net = NetworkedRun(s, "cooperative", range(2), CommConfig(comm_range=1e9))
    for _ in range(25):
        shared.step()
        net.step()
    for m in METRICS:
        np.testing.assert_array_equal(shared.metrics()[m], net.metrics()[m])


def test_the_radio_keys_are_scenario_keys_variant_keys_and_refused_when_bad():
    s = sc.apply_sets(sc.preset("paper"), ["comm_range=4", "comm_loss=0.25", "comm_delay=1",
                                           "comm_relay=true"])
    assert s.comm == CommConfig(4.0, 0.25, 1, True)
    assert sc.apply_sets(s, ["comm_range=inf"]).comm.comm_range == math.inf
    s2 = sc.apply_sets(sc.preset("paper"), ["strategies=cooperative:comm_range=2:T=2"])
    from sim_bridge.radio import comm_of

    assert comm_of(s2.comm, s2.experiment.strategies[0]) == CommConfig(comm_range=2.0)
    assert s2.search.strategy_params("cooperative:T=2").T == 2
    for bad, words in ((["comm_range=-1"], "comm_range = -1.0: must be >= 0"),
                       (["comm_loss=1.5"], "comm_loss = 1.5: a probability"),
                       (["comm_delay=-2"], "comm_delay = -2: must be >= 0"),
                       (["comm_relay=1"], "comm_relay: must be true or false"),
                       (["comm_rang=3"], "did you mean 'comm_range'"),
                       (["strategies=cooperative:comm_loss=2"], "comm_loss = 2.0")):
        with pytest.raises(sc.ScenarioError, match=words):
            sc.apply_sets(sc.preset("paper"), bad)


def test_with_the_default_radio_the_shared_runner_runs_and_the_files_keep_their_columns(tmp_path):
    from sim_bridge.run_batch import make_run
    from sim_bridge.runs import run_direct

    s = paper("T_f=10")
    assert type(make_run(s, "cooperative", [0])) is DirectRun
    assert type(make_run(s, "cooperative:comm_range=3", [0])) is NetworkedRun
    run_direct(s, "cooperative", 0, tmp_path / "a")
    assert (tmp_path / "a" / "run.csv").read_text().splitlines()[0] == (
        "t,found,true,false,uncertainty,alive")
    run_direct(sc.apply_sets(s, ["comm_range=3"]), "cooperative", 0, tmp_path / "b")
    lines = (tmp_path / "b" / "run.csv").read_text().splitlines()
    assert lines[0] == ("t,found,true,false,uncertainty,alive,local_uncertainty,"
                        "messages_sent,messages_delivered")
    assert len(lines) == 12 and lines[2].split(",")[7] == "5"  # every UAV sends at step 1


def test_an_experiment_with_a_networked_variant_adds_the_local_uncertainty_column(tmp_path):
    from sim_bridge.experiment import run_experiment

    s = paper("T_f=8", "runs=3", "strategies=cooperative,cooperative:comm_range=2")
    run_experiment(s, tmp_path)
    rows = (tmp_path / "summary.csv").read_text().splitlines()
    assert rows[0].endswith(",alive_mean,local_uncertainty_mean")
    shared = [r for r in rows[1:] if r.startswith("cooperative,")]
    net = [r for r in rows[1:] if r.startswith("cooperative:comm_range=2,")]
    assert all(r.endswith(",") for r in shared) and len(net) == 9
    assert all(0.0 < float(r.rsplit(",", 1)[1]) <= 1.0 for r in net)


def test_summary_json_says_what_each_uavs_radio_did_and_how_far_its_map_strayed(tmp_path):
    import json

    from sim_bridge.runs import run_direct

    s = paper("T_f=20", "M=0", "comm_range=3", "comm_relay=true")
    run_direct(s, "cooperative", 1, tmp_path / "n")
    vehicles = json.loads((tmp_path / "n" / "summary.json").read_text())["vehicles"]
    for v in vehicles:
        net = v["network"]
        assert net["sent"] == 20  # no threats: every UAV scans and sends every step
        assert 0 <= net["received"] <= 4 * 20
        assert net["mean_map_disagreement"] > 0.0  # range 3: nobody hears everything
    assert sum(v["network"]["received"] for v in vehicles) > 0
    doc = json.loads((tmp_path / "n" / "summary.json").read_text())
    worst = max(range(5), key=lambda i: vehicles[i]["network"]["mean_map_disagreement"])
    assert doc["own_map"] == {"file": "map-own.png", "vehicle": worst, "sysid": worst + 1}
    assert (tmp_path / "n" / "map-own.png").read_bytes()[:4] == b"\x89PNG"
    assert sum(v["network"]["relayed_observations"] for v in vehicles) > 0
    run_direct(paper("T_f=5"), "cooperative", 1, tmp_path / "s")
    shared = json.loads((tmp_path / "s" / "summary.json").read_text())["vehicles"]
    assert all("network" not in v for v in shared)


def test_runs_under_a_radio_are_stepped_in_chunks_that_fit_in_memory_with_the_same_numbers(
        monkeypatch):
    from sim_bridge import run_batch as batch

    big = paper("N=100", "Lx=200", "Ly=200", "comm_range=4")
    assert [len(c) for c in batch.chunks(big, "cooperative", range(3))] == [1, 1, 1]
    assert [len(c) for c in batch.chunks(paper("comm_range=4"), "cooperative", range(50))] == [50]
    s = paper("T_f=25", "comm_range=3", "comm_relay=true")
    whole = batch.run_batch(s, "cooperative", range(5), record_paths=True)
    monkeypatch.setattr(batch, "NET_CHUNK_BYTES", 2 * 5 * 400 * batch.NET_BYTES_PER_UAV_CELL)
    assert [len(c) for c in batch.chunks(s, "cooperative", range(5))] == [2, 2, 1]
    parts = batch.run_batch(s, "cooperative", range(5), record_paths=True)
    for f in ("runs", "paths", "found", "uncertainty", "alive", "local_uncertainty",
              "messages_delivered"):
        np.testing.assert_array_equal(getattr(whole, f), getattr(parts, f))


def test_relay_makes_each_uavs_own_map_more_certain_in_paired_runs():
    """The README's reading of relay, on 120 paired runs (range 4, the paper preset):
    relay lowers the live UAVs' own-map uncertainty at T_f. On 200 runs the paired
    difference is -0.020 (z = -7.7), so about -6 is expected here; the bound z < -3.3
    (one-sided p < 0.0005) leaves a wide margin. Without relay on both sides z is 0."""
    from sim_bridge.run_batch import run_batch

    final = {}
    for relay in ("false", "true"):
        s = paper("comm_range=4", f"comm_relay={relay}")
        final[relay] = run_batch(s, "cooperative", range(120)).local_uncertainty[:, -1]
    d = final["true"] - final["false"]
    d = d[~np.isnan(d)]  # runs with a UAV alive at T_f under both radios
    z = d.mean() / (d.std(ddof=1) / math.sqrt(d.size))
    assert d.size >= 50 and z < -3.3, (d.size, d.mean(), z)
