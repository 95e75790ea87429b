"""Independent anchors: values worked out by hand from MODEL.md and the paper's equations
(in the comments), not values the code produced. They pin the parts the fast planner and
its straightforward oracle share (start states, first moves, the tie rule, the grid), so
that an error there cannot pass by agreeing with itself."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mission_ctrl.search.fleet import Fleet, start_states
from mission_ctrl.search.grid import make_grid
from mission_ctrl.search.maps import SearchMaps, bayes_update, beta, threat_map
from mission_ctrl.search.planner import PlannerParams, choose, decision_values
from mission_ctrl.search.reach import reach_for
from mission_ctrl.search.rewards import n_bar, rivaling_force


def test_start_states_are_evenly_spaced_on_the_south_edge_heading_north():
    # x_i = floor((i + 1/2) Lx / N): 20 / 5 = 4 -> 2, 6, 10, 14, 18; 7 / 3 -> 1.17, 3.5, 5.83
    g = make_grid(20, 20)
    assert [g.decode(s) for s in start_states(g, 5)] == [(2, 0, 0), (6, 0, 0), (10, 0, 0),
                                                        (14, 0, 0), (18, 0, 0)]
    g7 = make_grid(7, 9)
    assert [g7.decode(s) for s in start_states(g7, 3)] == [(1, 0, 0), (3, 0, 0), (5, 0, 0)]


def test_the_first_move_is_forward_else_the_first_viable_of_left_and_right():
    g = make_grid(20, 20)
    # in the open, f: (10, 10) heading N -> (10, 11) heading N
    assert g.first_move(g.state(10, 10, 0)) == 1
    assert g.decode(Fleet.start(g, 5).committed[0, 0]) == (2, 1, 0)
    # (18, 10) heading E: f enters (19, 10) heading E, from where every move leaves the grid;
    # l turns NE into (19, 11), then N up the edge: viable, and l comes before r
    assert g.first_move(g.state(18, 10, 2)) == 0
    # (1, 10) heading W: f enters (0, 10) heading W (a dead end); l turns SW into (0, 9),
    # whose way on is l again, to (0, 8) heading S, down the edge: viable, l first again
    assert g.first_move(g.state(1, 10, 6)) == 0
    # (18, 18) heading E: f enters (19, 18) heading E (a dead end), l turns NE into the
    # corner (19, 19), from where nothing is in bounds; only r, SE into (19, 17), then S
    assert g.first_move(g.state(18, 18, 2)) == 2


def test_a_difference_of_a_millionth_is_not_a_tie_and_exact_ties_go_to_the_largest_key():
    values = np.array([[[1.0, 1.0 - 1e-6, 0.5]]])
    favour_second = np.array([[[0.1, 0.9, 0.5]]])
    assert choose(values, favour_second)[0, 0] == 0  # not tied: the best wins
    tied = np.array([[[1.0, 1.0, 0.5]]])
    assert choose(tied, favour_second)[0, 0] == 1  # tied: the larger key
    assert choose(tied, np.array([[[0.7, 0.2, 0.9]]]))[0, 0] == 0  # the third is not tied


def test_ties_are_broken_uniformly():
    """Three exact ties and uniform keys: each move chosen a third of the time. With
    n = 60,000, Hoeffding's bound gives |share - 1/3| < 0.0157 with probability above
    1 - 1e-6 per move (2 exp(-2 n eps^2) = 2.6e-13)."""
    rng = np.random.default_rng(20261215)
    n = 60_000
    keys = rng.random((n, 1, 3))
    got = choose(np.zeros((n, 1, 3)), keys)[:, 0]
    shares = np.bincount(got, minlength=3) / n
    assert np.all(np.abs(shares - 1 / 3) < 0.0157), shares


def test_beta_is_the_least_probability_that_one_detection_lifts_to_theta():
    # beta = theta pf / (theta pf + (1 - theta) pc) = 0.095 / (0.095 + 0.04) = 0.703703...
    assert beta(0.8, 0.1, 0.95) == pytest.approx(0.095 / 0.135, abs=1e-12)
    assert beta(0.8, 0.1, 0.95) == pytest.approx(19 / 27, abs=1e-12)
    # and one detection takes beta exactly to theta: 0.8 b / (0.8 b + 0.1 (1 - b)) = 0.95
    assert float(bayes_update(np.array(19 / 27), np.array(True), 0.8, 0.1)) == pytest.approx(0.95)
    # two false alarms from 0.5 confirm: 0.5 -> 0.4 / 0.45 = 0.889 -> 0.7111 / 0.7222 = 0.985
    p1 = float(bayes_update(np.array(0.5), np.array(True), 0.8, 0.1))
    assert p1 == pytest.approx(8 / 9)
    assert float(bayes_update(np.array(p1), np.array(True), 0.8, 0.1)) == pytest.approx(64 / 65)


def test_n_bar_counts_unconfirmed_probability_per_live_uav_scaled_by_time_left():
    # (0.5 + 0.25) / 2 UAVs * (250 - 50) / 250 = 0.375 * 0.8 = 0.3; the confirmed 1.0 is out
    P = np.array([0.5, 0.25, 1.0])
    zeta = np.array([False, False, True])
    assert float(n_bar(P, zeta, np.array(2), 50, 250)) == pytest.approx(0.3)
    assert float(n_bar(P, zeta, np.array(2), 300, 250)) == 0.0  # past the end


def test_overlapping_threats_kill_with_one_minus_the_product_of_survivals():
    # two threats 2 cells apart, phi = 2 (5x5 squares): (3, 3) is in both, 1 - 0.8^2 = 0.36;
    # (1, 3) in the first only, 0.2; (7, 3) in the second only; (3, 7) in neither
    k = threat_map(10, 10, np.array([3 * 10 + 2, 3 * 10 + 4]), 0.2, 2.0)
    assert k[3 * 10 + 3] == pytest.approx(0.36)
    assert k[3 * 10 + 1] == pytest.approx(0.2)
    assert k[3 * 10 + 6] == pytest.approx(0.2)
    assert k[7 * 10 + 3] == 0.0
    assert np.count_nonzero(k) == 5 * 7  # the union of the two squares: 5 rows x 7 columns


def test_rivaling_forces_follow_the_hand_counted_least_moves():
    """MODEL.md's worked values from (10, 10) heading N: the three successor cells 1 move,
    (10, 12) 2, (13, 10) 3, five cells straight ahead 5, the cell behind 7; F = 1 / (l + 1)."""
    g = make_grid(20, 20)
    j = g.state(10, 10, 0)
    committed = np.array([[j, g.state(2, 2, 0)]])  # vehicle 0 exerts the force on vehicle 1
    alive = np.ones((1, 2), dtype=bool)
    cells = np.array([[[g.cell(9, 11), g.cell(10, 11), g.cell(11, 11), g.cell(10, 12),
                        g.cell(13, 10), g.cell(10, 15), g.cell(10, 9)]]])
    f = rivaling_force(reach_for(20, 20), 1.0, committed, alive, cells, np.array([1]))
    assert f[0, 0].tolist() == pytest.approx([1 / 2, 1 / 2, 1 / 2, 1 / 3, 1 / 4, 1 / 6, 1 / 8])
    dead = rivaling_force(reach_for(20, 20), 1.0, committed, np.array([[False, True]]), cells,
                          np.array([1]))
    assert not dead.any()  # a destroyed UAV exerts no force


def _one_uav(grid, committed_state, T, chi_cells, P_cells=(), K_cells=(), T_f=100):
    C = grid.n_cells
    chi = np.ones((1, C))
    P = np.zeros((1, C))
    K = np.zeros((1, C))
    for (x, y), v in chi_cells:
        chi[0, grid.cell(x, y)] = v
    for (x, y), v in P_cells:
        P[0, grid.cell(x, y)] = v
    for (x, y), v in K_cells:
        K[0, grid.cell(x, y)] = v
    maps = SearchMaps(P, chi, np.zeros((1, C), dtype=bool), K)
    p = PlannerParams(T=T, T_f=T_f)
    return decision_values(grid, p, maps, np.array([[committed_state]]), np.ones((1, 1), bool), 0)[0, 0]


def test_a_two_step_look_ahead_value_worked_by_hand():
    """13x13, one UAV committed to (6, 6) heading N, T = 2, T_f = 100; every cell certain
    (chi = 1, so rho_e = 0) and empty (P = 0) but:
    chi(4, 7) = 0 (rho_e = 0.5), chi(6, 8) = 0.5 (rho_e = 0.25), P(8, 8) = 0.8 (rho_f =
    (0.7 * 0.8 + 0.1) = 0.66), k(7, 7) = 0.2, k(8, 8) = 0.36. No other UAV: no force.
    n-bar(t + T = 2) = 0.8 / 1 * 98 / 100 = 0.784, so the terminal pays 1 + 0.784 = 1.784.
    Moves: l -> (5, 7) NW, then (4, 7) W, (4, 8) NW, (5, 8) N:  0 + max(0.5 + 1.784, ...) = 2.284
           f -> (6, 7) N, then (5, 8), (6, 8), (7, 8):           0 + (0.25 + 1.784) = 2.034
           r -> (7, 7) NE, k 0.2, then (7, 8), (8, 8) k 0.36, (8, 7):
                0 + 0.8 * max(1.784, 0.66 + 0.64 * 1.784, 1.784) = 0.8 * 1.80176 = 1.441408."""
    g = make_grid(13, 13)
    v = _one_uav(g, g.state(6, 6, 0), 2, [((4, 7), 0.0), ((6, 8), 0.5)], [((8, 8), 0.8)],
                 [((7, 7), 0.2), ((8, 8), 0.36)])
    assert v.tolist() == pytest.approx([2.284, 2.034, 1.441408], abs=1e-12)


def test_a_three_step_look_ahead_value_worked_by_hand():
    """13x13, one UAV committed to (6, 6) heading N, T = 3; every cell certain and empty
    (terminal 1, n-bar 0) but chi(3, 9) = 0 (rho_e = 0.5), and k(4, 8) = 0.2.
    (3, 9) is 3 moves away only through l, f, f: (5, 7) NW, (4, 8) NW, (3, 9) NW.
    l: the best continuation is through (4, 8): 0 + 0.8 * (0.5 + 1) = 1.2 (the others 1);
    f and r reach nothing: 1 and 1 ((4, 8) is also on f's tree, at depth 3 it pays 0.8)."""
    g = make_grid(13, 13)
    v = _one_uav(g, g.state(6, 6, 0), 3, [((3, 9), 0.0)], K_cells=[((4, 8), 0.2)])
    assert v.tolist() == pytest.approx([1.2, 1.0, 1.0], abs=1e-12)
    assert math.isclose(v.max(), 1.2)


def test_the_metrics_of_each_run_are_counted_from_its_own_maps():
    """Three runs of two UAVs on a 6x6 grid (36 cells), maps set by hand: the counts below
    are read off the cells set, not computed by the code under test."""
    from mission_ctrl.search.session import SearchSession

    grid = make_grid(6, 6)
    ses = SearchSession(grid, PlannerParams(), np.zeros((3, 36)), 2)
    is_target = np.zeros((3, 36), dtype=bool)
    is_target[:, [1, 2, 3]] = True
    ses.maps.confirmed[0, [1, 2, 10]] = True  # 2 true, 1 false
    ses.maps.confirmed[1, [20]] = True  # 0 true, 1 false
    ses.maps.certainty[0, :18] = 0.5  # U = (18 x 0.5 + 18) / 36 = 0.75
    ses.maps.certainty[2, :] = 1.0  # U = 0
    ses.fleet.alive[1, 0] = False
    ses.fleet.alive[2, :] = False
    m = ses.metrics(is_target)
    assert m["found"].tolist() == [3, 1, 0]
    assert m["true"].tolist() == [2, 0, 0]
    assert m["false"].tolist() == [1, 1, 0]
    assert m["uncertainty"].tolist() == [0.75, 1.0, 0.0]
    assert m["alive"].tolist() == [2, 1, 0]
