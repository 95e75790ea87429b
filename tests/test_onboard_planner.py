"""One planner per vehicle, each knowing only its own news and what reaches it
(mission_ctrl.onboard.news), against the networked direct runner: the same decisions,
the same maps. No sockets: the radio's deliveries are played here as the mesh would."""

from __future__ import annotations

import numpy as np
import pytest

from coopsearch_dialect import mavlink
from mission_ctrl.onboard.news import NewsError, OwnPlanner, StepNews, from_frames, to_frames
from mission_ctrl.search.seeding import tie_keys
from sim_bridge import scenario as sc
from sim_bridge.networked_run import NetworkedRun
from sim_bridge.radio import CommConfig, Radio
from sim_bridge.world import SimWorld

SEED = 4


def fly_own_planners(s, strategy: str, comm: CommConfig, through_frames: bool = False):
    """The team as separate planners; yields after each step (t, committed, local U)."""
    q = s.search
    grid, params = q.grid(), q.strategy_params(strategy)
    sim = SimWorld(s, SEED)
    radio = Radio(comm, SEED, [0], q.N, q.Lx)
    keys = tie_keys(SEED, 0, q.T_f, q.N)
    team = [OwnPlanner(grid, params, sim.threat[0], q.N, i, q.T_f + 1, q.p0, q.confirm,
                       relay=comm.comm_relay) for i in range(q.N)]
    sysids = list(range(1, q.N + 1))
    index = {x: i for i, x in enumerate(sysids)}
    alive = np.ones(q.N, dtype=bool)
    pending: dict[int, list[tuple[int, StepNews]]] = {}
    for t in range(q.T_f):
        moving = [(i, team[i].state) for i in np.flatnonzero(alive)]  # executing u(t)
        for i, _ in moving:
            team[i].decide(t, keys[t, i])
        cells = np.zeros((1, q.N), dtype=np.int64)
        scanned = np.zeros((1, q.N), dtype=bool)
        news = {}
        for i, state in moving:
            cell = int(grid.cell_of[state])
            reading, killed = sim.on_arrival(i, cell, t + 1)
            cells[0, i], scanned[0, i] = cell, True
            news[i] = team[i].observed(t + 1, cell, bool(reading), bool(killed))
            if killed:
                alive[i] = False
        if through_frames:  # every datagram encoded and decoded as the mesh carries it
            mav = {i: mavlink.MAVLink(None, srcSystem=sysids[i], srcComponent=191) for i in news}
            news = {i: from_frames([mavlink.MAVLink(None).decode(bytearray(f.pack(mav[i])))
                                    for f in to_frames(n, sysids, grid, 7, t)],
                                   index, grid, q.T_f + 1) for i, n in news.items()}
        delivered = radio.deliveries(t + 1, cells, scanned, alive[None])[0]
        for k, i in zip(*np.nonzero(delivered)):
            pending.setdefault(t + 1 + comm.comm_delay, []).append((int(i), news[int(k)]))
        for i, n in pending.pop(t + 1, []):
            team[i].receive(n)
        for p in team:
            p.apply(t + 1)
        committed = np.array([p.state for p in team])
        live_u = [team[i].local_uncertainty for i in np.flatnonzero(alive)]
        yield t + 1, committed, (np.mean(live_u) if live_u else np.nan), alive.copy()


@pytest.mark.parametrize("comm", [
    CommConfig(comm_range=3, comm_loss=0.3),
    CommConfig(comm_range=4, comm_delay=1, comm_relay=True),
    CommConfig(comm_range=1e9),
], ids=["range-loss", "relay-delay", "perfect"])
@pytest.mark.parametrize("strategy", ["cooperative", "greedy"])
def test_separate_planners_decide_as_the_networked_direct_run(comm, strategy):
    s = sc.apply_sets(sc.preset("paper"), ["T_f=60", "pkill=0.3"])
    ref = NetworkedRun(s, strategy, [0], comm, seed=SEED)
    deaths = 0
    for t, committed, local_u, alive in fly_own_planners(s, strategy, comm):
        ref.step()
        np.testing.assert_array_equal(committed[alive], ref.session.fleet.committed[0][alive])
        np.testing.assert_array_equal(alive, ref.session.alive[0])
        np.testing.assert_array_equal(local_u, ref.metrics()["local_uncertainty"][0])
        deaths = int((~alive).sum())
    assert deaths > 0, "the comparison should see deaths"


def test_news_through_the_dialects_frames_changes_nothing():
    comm = CommConfig(comm_range=5, comm_loss=0.2, comm_relay=True)
    s = sc.apply_sets(sc.preset("paper"), ["T_f=40"])
    plain = list(fly_own_planners(s, "cooperative", comm))
    framed = list(fly_own_planners(s, "cooperative", comm, through_frames=True))
    for a, b in zip(plain, framed):
        np.testing.assert_array_equal(a[1], b[1])
        assert a[2] == b[2] or (np.isnan(a[2]) and np.isnan(b[2]))


def _frames(**head):
    grid = sc.preset("paper").search.grid()
    n = StepNews(0, 3, grid.cell(4, 5), True, grid.state(4, 6, 0), False,
                 [(1, 2, grid.cell(1, 1), False)], [(2, 2, grid.state(9, 9, 3), True)])
    frames = to_frames(n, [1, 2, 3], grid, 7, 11)
    for k, v in head.items():
        setattr(frames[0], k, v)
    mav = mavlink.MAVLink(None, srcSystem=1, srcComponent=191)
    return grid, [mavlink.MAVLink(None).decode(bytearray(f.pack(mav))) for f in frames]


def test_a_datagram_round_trips_through_the_frames():
    grid, frames = _frames()
    n = from_frames(frames, {1: 0, 2: 1, 3: 2}, grid, 250)
    assert (n.sender, n.step, grid.cell_xy(n.cell), n.reading) == (0, 3, (4, 5), True)
    assert grid.decode(n.next_state) == (4, 6, 0) and not n.terminated
    assert n.observations == [(1, 2, grid.cell(1, 1), False)]
    assert n.records == [(2, 2, grid.state(9, 9, 3), True)]


@pytest.mark.parametrize("change, words", [
    ({"cell_x": 20}, "outside the 20x20 grid"),
    ({"next_heading": 9}, "heading 9"),
    ({"step": 0}, "step 0 is outside"),
    ({"observations": 2}, "do not match"),
])
def test_a_malformed_datagram_is_refused_in_one_line(change, words):
    grid, frames = _frames(**change)
    with pytest.raises(NewsError, match=words):
        from_frames(frames, {1: 0, 2: 1, 3: 2}, grid, 250)


def test_a_stranger_or_a_headless_datagram_is_refused():
    grid, frames = _frames()
    with pytest.raises(NewsError, match="not in the team"):
        from_frames(frames, {2: 1, 3: 2}, grid, 250)
    with pytest.raises(NewsError, match="must start with"):
        from_frames(frames[1:], {1: 0, 2: 1, 3: 2}, grid, 250)
