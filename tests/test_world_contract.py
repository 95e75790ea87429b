"""The world contract at its edges: the survivors' scan one step past T_f, one vehicle's
arrival against every vehicle's at once, and the radio's draws once a step is gone."""

import numpy as np
import pytest

from sim_bridge import scenario as sc
from sim_bridge.radio import CommConfig, Radio
from sim_bridge.world import SimWorld, world_draws


def paper(*sets: str):
    return sc.apply_sets(sc.preset("paper"), ["T_f=6", *sets])


def test_the_survivors_last_scan_one_step_past_T_f_reads_the_next_draw():
    """At step T_f + 1 the reading of a target cell is u < pc and of an empty cell u < pf,
    with u the (T_f + 1)-th sensor draw of the run's stream."""
    s = paper()
    q = s.search
    world = SimWorld(s, seed=4, runs=[2])
    u_sensor, u_threat = world_draws(s, 4, 2, q.T_f + 1)
    target = int(np.flatnonzero(world.targets_at(0)[0])[0])
    empty = int(np.flatnonzero(~world.targets_at(0)[0])[0])
    cells = np.array([[target] * q.N])
    readings, killed = world.on_arrivals(q.T_f + 1, cells)
    assert (readings[0] == (u_sensor[q.T_f] < q.pc)).all()
    assert (killed[0] == (u_threat[q.T_f] < world.threat[0, target])).all()
    readings, _ = world.on_arrivals(q.T_f + 1, np.array([[empty] * q.N]))
    assert (readings[0] == (u_sensor[q.T_f] < q.pf)).all()


def test_one_vehicles_arrival_is_its_entry_of_everyones_and_defaults_to_the_first_run():
    s = paper("pkill=0.5", "M=10", "phi=3")
    q = s.search
    world = SimWorld(s, seed=1, runs=[3, 5])
    alone = SimWorld(s, seed=1, runs=[3])
    rng = np.random.default_rng(0)
    guarded = [np.flatnonzero(world.threat[r] > 0) for r in (0, 1)]  # kills are possible there
    kills = 0
    for step in range(1, q.T_f + 2):
        cells = np.stack([rng.choice(guarded[r], size=q.N) for r in (0, 1)])
        readings, killed = world.on_arrivals(step, cells)
        assert (killed == (world.u_threat[:, step - 1] < np.take_along_axis(world.threat, cells, 1))).all()
        kills += int(killed.sum())
        for v in range(q.N):
            for r in (0, 1):
                got = world.on_arrival(v, int(cells[r, v]), step, run=r)
                assert got == (bool(readings[r, v]), bool(killed[r, v]))
            assert alone.on_arrival(v, int(cells[0, v]), step) == world.on_arrival(
                v, int(cells[0, v]), step, run=0)
    assert 0 < kills < 2 * q.N * (q.T_f + 1)  # both outcomes occur: the comparison is tested


def test_a_radio_that_keeps_only_the_latest_step_refuses_an_older_one():
    cells, everyone = np.zeros((1, 4), np.int64), np.ones((1, 4), bool)
    radio = Radio(CommConfig(comm_loss=0.5), seed=2, runs=[0], N=4, Lx=20)
    radio.deliveries(3, cells, everyone, everyone)
    with pytest.raises(ValueError, match="draws of step 2 are gone"):
        radio.deliveries(2, cells, everyone, everyone)
    kept = Radio(CommConfig(comm_loss=0.5), seed=2, runs=[0], N=4, Lx=20, keep=True)
    late = kept.deliveries(3, cells, everyone, everyone)
    early = kept.deliveries(2, cells, everyone, everyone)
    again = Radio(CommConfig(comm_loss=0.5), seed=2, runs=[0], N=4, Lx=20)
    assert (again.deliveries(2, cells, everyone, everyone) == early).all()
    assert (again.deliveries(3, cells, everyone, everyone) == late).all()


def test_a_uav_never_hears_itself_and_only_live_senders_reach_live_receivers():
    N = 4
    radio = Radio(CommConfig(), seed=0, runs=[0], N=N, Lx=20)
    cells = np.zeros((1, N), np.int64)
    senders = np.array([[True, True, False, True]])
    receivers = np.array([[True, False, True, True]])
    d = radio.deliveries(1, cells, senders, receivers)[0]
    expected = np.outer(senders[0], receivers[0]) & ~np.eye(N, dtype=bool)
    assert (d == expected).all()


def test_a_euclidean_attack_region_is_the_disc_of_radius_phi_around_each_threat():
    """One threat, phi = 2, pkill 0.3 on a 20 x 20 grid: the threat map is 0.3 on the
    cells within distance 2 of it (13 cells with the Euclidean metric, 25 with Chebyshev)
    and 0 elsewhere."""
    from sim_bridge.world import World

    for metric, size in (("euclidean", 13), ("chebyshev", 25)):
        s = sc.apply_sets(sc.preset("paper"), ["Lx=20", "Ly=20", "M=1", "phi=2", "pkill=0.3",
                                                 f"attack_metric={metric}"])
        w = World.draw(s, 3, 0)
        tx, ty = int(w.threats[0]) % 20, int(w.threats[0]) // 20
        x, y = np.arange(400) % 20, np.arange(400) // 20
        if metric == "euclidean":
            inside = (x - tx) ** 2 + (y - ty) ** 2 <= 4
        else:
            inside = np.maximum(abs(x - tx), abs(y - ty)) <= 2
        assert (w.threat == np.where(inside, 1 - (1 - 0.3), 0.0)).all()
        if 2 <= tx <= 17 and 2 <= ty <= 17:
            assert inside.sum() == size


@pytest.mark.parametrize("key, value", [("comm_range", 0), ("comm_range", 0.5),
                                        ("comm_loss", 0.0), ("comm_loss", 1.0)])
def test_the_radios_edge_values_are_allowed(key, value):
    CommConfig(**{key: value}).check()


@pytest.mark.parametrize("spec, word", [("cooperative:comm_range=-1", "comm_range"),
                                        ("cooperative:comm_loss=1.5", "comm_loss"),
                                        ("cooperative:comm_delay=x", "comm_delay")])
def test_a_bad_radio_key_in_a_variant_is_named(spec, word):
    from mission_ctrl.config import ConfigError
    from sim_bridge.radio import comm_of

    with pytest.raises(ConfigError, match=word):
        comm_of(CommConfig(), spec)
