"""The search session's one-vehicle events (a free-running team, an open-loop plan) agree
with its whole-team ones and change run 0 unless told otherwise."""

import numpy as np

from mission_ctrl.search.grid import make_grid
from mission_ctrl.search.planner import PlannerParams
from mission_ctrl.search.seeding import tie_keys
from mission_ctrl.search.session import SearchSession


def session(N: int = 4) -> SearchSession:
    grid = make_grid(12, 12)
    threat = np.zeros((1, 144))
    threat[0, 60:70] = 0.4
    return SearchSession(grid, PlannerParams(), threat, N)


def test_one_vehicles_decision_is_its_entry_of_the_teams():
    ses = session()
    keys = tie_keys(3, 0, 10, 4)  # (T_f, N, 3)
    team = ses.decide(keys[None, 0])[0]
    for i in range(4):
        assert ses.decide_one(i, 0, keys[0, i]) == team[i]


def test_cells_assumed_scanned_gain_certainty_one_scan_each_in_run_0():
    ses = session()
    ses.assume_scanned(np.array([5, 5, 7]))
    chi = ses.maps.certainty[0]
    assert chi[5] == 0.75 and chi[7] == 0.5  # eq. 4 twice from 0, and once
    assert np.count_nonzero(chi) == 2


def test_one_reading_updates_the_cell_of_run_0_by_bayes():
    ses = session()
    p = ses.params
    ses.report_scan(vehicle=2, cell=9, reading=True)
    P = ses.maps.target_probability[0]
    expected = p.pc * 0.5 / (p.pc * 0.5 + p.pf * 0.5)  # eq. 8 from the prior 0.5
    assert abs(P[9] - expected) < 1e-12
    assert ses.maps.certainty[0, 9] == 0.5
    assert np.count_nonzero(P != 0.5) == 1


def test_each_strategy_plans_with_its_own_kind_of_planner():
    from mission_ctrl.search.planner import STRATEGIES

    kinds = {name: s.params(PlannerParams()).kind for name, s in STRATEGIES.items()}
    assert kinds == {"random": "random", "greedy": "lookahead", "cooperative": "lookahead",
                     "coordinated": "coordinated"}
