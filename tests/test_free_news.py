"""The networked model on a free-running team: messages leave with the scans the ground
hears and arrive in wall time (mission_ctrl.control.networked.FreeNews), no MAVLink."""

from __future__ import annotations

import numpy as np

from mission_ctrl.control.networked import FreeNews, Networked
from mission_ctrl.search.fleet import start_states
from mission_ctrl.search.knowledge import TeamKnowledge
from mission_ctrl.search.session import SearchSession
from sim_bridge import scenario as sc
from sim_bridge.radio import CommConfig, Radio

N = 4


def team(comm: CommConfig, seed: int = 0, steps: int = 30):
    s = sc.apply_sets(sc.preset("paper"), [f"N={N}", f"T_f={steps}", "M=0"])
    q = s.search
    grid, params = q.grid(), q.strategy_params("cooperative")
    ses = SearchSession(grid, params, np.zeros(q.Lx * q.Ly), N, q.p0, q.confirm)
    kn = TeamKnowledge(grid, params, np.zeros(q.Lx * q.Ly), N, ses.fleet.committed, q.p0,
                       q.confirm, q.T_f + 1, relay=comm.comm_relay, window=q.T_f + 2)
    net = Networked(kn, Radio(comm, seed, [0], N, q.Lx, keep=True).deliveries, comm.comm_delay)
    cells = grid.cell_of[start_states(grid, N)]
    return ses, kn, net, FreeNews(net, cells, now=0.0)


def scans(seed: int, steps: int):
    """Scans out of step order: (vehicle, its step, cell, reading), as a free-running team
    reports them (each vehicle's in its own order)."""
    rng = np.random.default_rng(seed)
    todo = {i: list(range(1, steps + 1)) for i in range(N)}
    while any(todo.values()):
        i = int(rng.choice([v for v, left in todo.items() if left]))
        yield i, todo[i].pop(0), int(rng.integers(0, 400)), bool(rng.random() < 0.3)


def test_with_a_perfect_radio_every_vehicle_holds_the_fused_map_whatever_the_order():
    ses, kn, net, news = team(CommConfig(comm_range=1e9))
    for n, (i, k, cell, reading) in enumerate(scans(1, 12)):
        ses.report_scan(i, cell, reading)  # the fused map: in the order the ground hears
        news.scanned(i, k, cell, reading, ses.fleet.committed, ses.alive, now=0.1 * n)
        for j in range(N):
            P, chi, zeta = kn.maps_of(0, j)
            np.testing.assert_array_equal(P, ses.maps.target_probability[0])
            np.testing.assert_array_equal(chi, ses.maps.certainty[0])
    assert net.counts(5) == (N, N * (N - 1))


def test_a_delay_of_two_steps_arrives_two_step_periods_later_in_wall_time():
    ses, kn, net, news = team(CommConfig(comm_delay=2))
    for k in range(1, 4):  # one scan per vehicle per second: the period is 1 s
        for i in range(N):
            news.scanned(i, k, 20 * k + i, True, ses.fleet.committed, ses.alive, now=float(k))
    assert news.period.seconds == 1.0
    sent_at_3 = 20 * 3 + 0  # vehicle 0's cell of step 3, sent at t = 3 s, due at 5 s
    P1 = kn.maps_of(0, 1)[0]
    assert P1[sent_at_3] == 0.5  # vehicle 1 has not heard it yet
    news.deliver_due(4.99)
    assert P1[sent_at_3] == 0.5
    news.deliver_due(5.0)
    assert P1[sent_at_3] > 0.5
    assert kn.maps_of(0, 0)[0][sent_at_3] > 0.5  # its own observation at once


def test_a_vehicle_alone_never_applies_another_ones_observation():
    ses, kn, net, news = team(CommConfig(comm_range=0, comm_loss=1.0))
    for n, (i, k, cell, reading) in enumerate(scans(2, 10)):
        news.scanned(i, k, cell, reading, ses.fleet.committed, ses.alive, now=0.1 * n)
    news.deliver_due(1e9)
    assert not (kn.known & ~np.eye(N, dtype=bool)[None, None]).any()
    assert net.received_by.sum() == 0 and net.sent_by.tolist() == [10] * N


def test_a_terminated_vehicle_is_believed_dead_by_those_its_last_message_reached():
    ses, kn, net, news = team(CommConfig(comm_loss=0.5))
    for k in range(1, 6):
        for i in range(N):
            news.scanned(i, k, 20 * k + i, False, ses.fleet.committed, ses.alive, now=float(k))
    reached = net.deliveries(5, news.cells, (np.arange(N) == 2)[None], ses.alive)[0, 2]
    lost = np.zeros((1, N), bool)
    lost[0, 2] = True
    ses.report_loss(lost)
    news.terminated(2, ses.fleet.committed, ses.alive, now=5.5)
    believed_dead = kn.rec_term[0, :, 2]
    assert believed_dead.tolist() == reached.tolist()
    assert reached.any() and not reached.all()  # seed 0 splits the team: both cases seen
    assert net.counts(5)[0] == N  # the terminated record is not a second message


def test_delivery_rate_of_a_free_running_team_is_one_minus_the_loss():
    """40 steps x 4 senders x 3 receivers = 480 draws at loss 0.4: the delivered
    fraction's sd is 0.022; the bound 0.11 is 5 of them."""
    ses, kn, net, news = team(CommConfig(comm_loss=0.4), seed=9, steps=40)
    for k in range(1, 41):
        for i in range(N):
            news.scanned(i, k, 0, False, ses.fleet.committed, ses.alive, now=float(k))
    sent = sum(net.counts(k)[0] for k in range(1, 41))
    delivered = sum(net.counts(k)[1] for k in range(1, 41))
    assert sent == 160
    assert abs(delivered / (sent * (N - 1)) - 0.6) < 0.11
