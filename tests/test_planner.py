"""Planner: decision values against the straightforward oracle and eq. 14, ties, forces."""

import numpy as np
import pytest

from mission_ctrl.search.grid import make_grid
from mission_ctrl.search.maps import SearchMaps, beta
from mission_ctrl.search.planner import PlannerParams, choose, decide, decision_values
from mission_ctrl.search.reach import reach_for
from mission_ctrl.search.reference import reference_decide, reference_values
from mission_ctrl.search.rewards import rivaling_force


def random_situation(rng, Lx, Ly, R, N):
    g = make_grid(Lx, Ly)
    C = g.n_cells
    P = rng.uniform(0.0, 1.0, (R, C))
    P[rng.random((R, C)) < 0.5] = 0.5
    near_beta = rng.random((R, C)) < 0.2
    P[near_beta] = rng.uniform(0.70, 0.75, near_beta.sum())
    chi = rng.choice([0.0, 0.5, 0.75, 0.875], (R, C))
    zeta = P >= 0.95
    K = rng.choice([0.0, 0.0, 0.2, 0.36], (R, C))
    maps = SearchMaps(P, chi, zeta, K)
    viable = np.flatnonzero(g.viable)
    committed = rng.choice(viable, (R, N))
    alive = rng.random((R, N)) < 0.8
    alive[:, 0] = True
    return g, maps, committed, alive


@pytest.mark.parametrize("T", [1, 2, 3, 4])
@pytest.mark.parametrize("size", [(20, 20), (5, 7)])
def test_vectorised_values_equal_the_straightforward_enumeration(T, size):
    rng = np.random.default_rng(T * 100 + size[0])
    params = PlannerParams(T=T, w_f=1.3, w_e=0.7, w_t=0.9, w_c=1.1, pi_t=2.0, pi_v=0.5)
    g, maps, committed, alive = random_situation(rng, *size, R=6, N=4)
    t = 37
    fast = decision_values(g, params, maps, committed, alive, t)
    for r in range(6):
        ref = reference_values(
            g, params, maps.target_probability[r], maps.certainty[r], maps.confirmed[r],
            maps.threat[r], committed[r], alive[r], t,
        )
        for i in np.flatnonzero(alive[r]):
            assert np.array_equal(np.isinf(fast[r, i]), np.isinf(ref[i]))
            ok = np.isfinite(ref[i])
            np.testing.assert_allclose(fast[r, i][ok], ref[i][ok], rtol=0, atol=1e-12)


def test_t1_values_are_eq_14_term_by_term():
    g = make_grid(20, 20)
    p = PlannerParams(T=1, w_f=2.0, w_e=3.0, w_t=0.5, w_c=1.5, T_f=250)
    C = g.n_cells
    P = np.full((1, C), 0.5)
    chi = np.zeros((1, C))
    zeta = np.zeros((1, C), dtype=bool)
    K = np.zeros((1, C))
    a = g.cell(10, 11)  # ahead of vehicle 0
    P[0, a], chi[0, a], K[0, a] = 0.8, 0.5, 0.2
    maps = SearchMaps(P, chi, zeta, K)
    committed = np.array([[g.state(10, 10, 0), g.state(10, 13, 4)]])  # j faces i
    alive = np.ones((1, 2), dtype=bool)
    t = 50
    v = decision_values(g, p, maps, committed, alive, t)[0, 0, 1]  # move f -> (10, 11)
    rho_f = ((0.8 - 0.1) * 0.8 + 0.1) * 1.0  # eq. 17, 0.8 >= beta
    rho_e = 0.5 * (1 - 0.5)  # eq. 18
    nbar = (0.5 * (C - 1) + 0.8) / 2 * (250 - 51) / 250  # n-bar(t + 1)
    rho_t = (1 - 0.2) * (1.0 + nbar * 1.0)  # eq. 19
    l_j = 2  # (10, 13) heading south reaches (10, 11) in two moves
    rho_c = -1.0 / (l_j + 1)  # eqs. 20, 26, 27
    expected = 2.0 * rho_f + 3.0 * rho_e + 0.5 * rho_t + 1.5 * rho_c  # eq. 14
    assert v == pytest.approx(expected, abs=1e-12)


def test_confirmation_reward_is_zero_below_beta_and_on_confirmed_cells():
    g = make_grid(8, 8)
    p = PlannerParams(T=1, w_e=0.0, w_t=0.0, w_c=0.0)
    C = g.n_cells
    s = g.state(4, 3, 0)
    ahead = [g.cell(3, 4), g.cell(4, 4), g.cell(5, 4)]
    P = np.full((1, C), 0.5)
    zeta = np.zeros((1, C), dtype=bool)
    b = beta(p.pc, p.pf, p.theta)
    P[0, ahead] = [b - 1e-9, b, 0.97]
    zeta[0, ahead[2]] = True
    maps = SearchMaps(P, np.zeros((1, C)), zeta, np.zeros((1, C)))
    v = decision_values(g, p, maps, np.array([[s]]), np.ones((1, 1), bool), 0)[0, 0]
    assert v[0] == 0.0 and v[2] == 0.0
    assert v[1] == pytest.approx((p.pc - p.pf) * b + p.pf)


def test_rivaling_force_sums_over_live_others_only():
    g = make_grid(20, 20)
    force = reach_for(g.Lx, g.Ly)
    others = np.array([[g.state(10, 10, 0), g.state(10, 10, 0), g.state(2, 2, 2)]])
    cells = np.full((1, 3, 1), g.cell(10, 12))
    alive = np.array([[True, True, True]])
    f = rivaling_force(force, 1.0, others, alive, cells)
    # by hand: from (2, 2) heading E, turn NE and fly eight moves to (10, 10), turn N, two
    # more to (10, 12): 10 moves, and no fewer, since y must grow by 10
    l2 = 10
    assert f[0, 0, 0] == pytest.approx(1 / 3 + 1 / (l2 + 1))  # i = 0: j = 1 (l = 2), j = 2
    assert f[0, 2, 0] == pytest.approx(2 / 3)
    alive[0, 1] = False  # destroyed UAVs exert no force
    f = rivaling_force(force, 1.0, others, alive, cells)
    assert f[0, 0, 0] == pytest.approx(1 / (l2 + 1))


def test_rivaling_force_pushes_a_vehicle_away_from_a_neighbour():
    g = make_grid(20, 20)
    C = g.n_cells
    maps = SearchMaps(np.full((1, C), 0.5), np.zeros((1, C)), np.zeros((1, C), bool), np.zeros((1, C)))
    # j sits just east, heading north: i should prefer turning left (west)
    committed = np.array([[g.state(10, 10, 0), g.state(11, 10, 0)]])
    alive = np.ones((1, 2), bool)
    v = decision_values(g, PlannerParams(T=1), maps, committed, alive, 0)[0, 0]
    # j can be in (10, 11) or (11, 11) after one move, in (9, 11) only later
    assert v[0] > v[1] and v[1] == pytest.approx(v[2])


def test_ties_are_broken_uniformly():
    rng = np.random.default_rng(5)
    values = np.zeros((30000, 3))
    values[:, 2] = -1.0  # moves 0 and 1 tie, 2 is worse
    picks = choose(values, rng.random((30000, 3)))
    counts = np.bincount(picks, minlength=3)
    assert counts[2] == 0
    assert abs(counts[0] - 15000) < 4 * np.sqrt(30000 * 0.25)


def test_random_strategy_picks_uniformly_among_viable_moves():
    g = make_grid(20, 20)
    C = g.n_cells
    maps = SearchMaps(np.full((1, C), 0.5), np.zeros((1, C)), np.zeros((1, C), bool), np.zeros((1, C)))
    s = g.state(10, 10, 0)
    rng = np.random.default_rng(9)
    picks = [
        decide(g, PlannerParams(kind="random"), maps, np.array([[s]]), np.ones((1, 1), bool), 0,
               rng.random((1, 1, 3)))[0, 0]
        for _ in range(3000)
    ]
    _, counts = np.unique(picks, return_counts=True)
    assert len(counts) == 3 and counts.min() > 850


@pytest.mark.parametrize("kind", ["lookahead", "random"])
def test_decide_matches_the_reference_decisions(kind):
    rng = np.random.default_rng(11)
    params = PlannerParams(kind=kind, T=3)
    for size in [(20, 20), (4, 6), (9, 5)]:
        g, maps, committed, alive = random_situation(rng, *size, R=8, N=5)
        keys = rng.random((8, 5, 3))
        fast = decide(g, params, maps, committed, alive, 10, keys)
        for r in range(8):
            ref = reference_decide(
                g, params, maps.target_probability[r], maps.certainty[r], maps.confirmed[r],
                maps.threat[r], committed[r], alive[r], 10, keys[r],
            )
            assert np.array_equal(fast[r], ref)


def test_deciding_for_some_vehicles_gives_their_rows_of_the_whole_decision():
    rng = np.random.default_rng(21)
    params = PlannerParams(T=3)
    g, maps, committed, alive = random_situation(rng, 20, 20, R=4, N=6)
    keys = rng.random((4, 6, 3))
    full = decide(g, params, maps, committed, alive, 5, keys)
    who = np.array([4, 1])
    part = decide(g, params, maps, committed, alive, 5, keys[:, who], who=who)
    assert np.array_equal(part, full[:, who])
    v_full = decision_values(g, params, maps, committed, alive, 5)
    v_part = decision_values(g, params, maps, committed, alive, 5, who)
    np.testing.assert_array_equal(v_part, v_full[:, who])


@pytest.mark.parametrize("T", [1, 3, 6])
def test_tree_cells_are_the_cells_of_the_look_ahead_nodes(T):
    from mission_ctrl.search.planner import look_ahead_tree, tree_cells

    g = make_grid(20, 20)
    states = np.flatnonzero(g.viable)[None, :]  # every viable state, edges and corners
    nodes = np.concatenate(look_ahead_tree(g, states, T), axis=-1)
    node_cell, dx, dy = tree_cells(T)
    o, c = states % 8, states // 8
    x = (c % 20)[..., None] + np.take_along_axis(dx[o], node_cell[o], axis=-1)
    y = (c // 20)[..., None] + np.take_along_axis(dy[o], node_cell[o], axis=-1)
    possible = nodes != g.sentinel
    assert possible.any() and (~possible).any()
    np.testing.assert_array_equal((y * 20 + x)[possible], g.cell_of[nodes][possible])
