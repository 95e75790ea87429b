"""Grid dynamics: viability, the corners, reach steps l_j (MODEL.md worked values)."""

import numpy as np
import pytest

from mission_ctrl.search.grid import UNREACHABLE, GridError, make_grid
from mission_ctrl.search.reference import steps_to_cells


def test_exactly_96_of_3200_states_on_20x20_are_not_viable():
    g = make_grid(20, 20)
    assert g.n_states == 3200
    assert int((~g.viable).sum()) == 96


def test_the_four_corner_cells_can_never_be_entered():
    g = make_grid(20, 20)
    never = {g.cell_xy(c) for c in np.flatnonzero(~g.visitable_cells())}
    assert never == {(0, 0), (19, 0), (0, 19), (19, 19)}


@pytest.mark.parametrize("size", [(4, 4), (4, 9), (7, 5), (12, 12)])
def test_every_viable_state_has_a_viable_successor(size):
    g = make_grid(*size)
    succ = g.succ[: g.n_states][g.viable]
    assert ((succ != g.sentinel).any(axis=1)).all()
    # and no move leads out of the viable set
    assert g.viable[succ[succ != g.sentinel]].all()


@pytest.mark.parametrize("size", [(3, 3), (3, 20), (20, 3), (1, 1)])
def test_grids_smaller_than_4x4_are_refused(size):
    make_grid.cache_clear()
    with pytest.raises(GridError, match="4x4"):
        make_grid(*size)


def test_moves_turn_at_most_45_degrees_and_advance_one_cell():
    g = make_grid(10, 10)
    for s in np.flatnonzero(g.viable):
        x, y, o = g.decode(s)
        for m in range(3):
            n = g.succ[s, m]
            if n == g.sentinel:
                continue
            x2, y2, o2 = g.decode(n)
            assert o2 == (o + m - 1) % 8
            assert max(abs(x2 - x), abs(y2 - y)) == 1


WORKED = [  # from (10, 10) heading north, MODEL.md
    ((10, 11), 1), ((11, 11), 1), ((9, 11), 1), ((10, 12), 2), ((13, 10), 3),
    ((10, 15), 5), ((10, 9), 7), ((10, 10), 0),
]


@pytest.mark.parametrize("cell, steps", WORKED)
def test_reach_steps_match_the_worked_values(cell, steps):
    g = make_grid(20, 20)
    s = g.state(10, 10, 0)
    assert g.reach_steps()[s, g.cell(*cell)] == steps
    assert steps_to_cells(g, s)[g.cell(*cell)] == steps


@pytest.mark.parametrize("size", [(20, 20), (6, 9)])
def test_reach_table_equals_breadth_first_search_from_every_state(size):
    g = make_grid(*size)
    table = g.reach_steps()
    rng = np.random.default_rng(1)
    states = np.flatnonzero(g.viable)
    for s in rng.choice(states, size=min(60, len(states)), replace=False):
        bfs = steps_to_cells(g, int(s))
        row = np.full(g.n_cells, UNREACHABLE)
        for c, d in bfs.items():
            row[c] = d
        assert np.array_equal(table[s, : g.n_cells], row)
