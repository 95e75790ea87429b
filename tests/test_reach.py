"""The tiled reach lookups give exactly the dense table's l(s, c), edges and corners included,
and the planner built on them makes the straightforward planner's decisions."""

from __future__ import annotations

import numpy as np
import pytest

from sim_bridge.scenario import from_dict, preset
from mission_ctrl.search import reach as reach_mod
from mission_ctrl.search.grid import DX, DY, UNREACHABLE, make_grid
from mission_ctrl.search.reach import (
    BAND,
    DenseReach,
    TiledReach,
    mirror_x,
    mirror_y,
    reach_for,
    transpose_o,
)
from sim_bridge.run_batch import run_batch
from sim_bridge.direct_run import run_reference


def _all_pairs(Lx: int, Ly: int) -> tuple[np.ndarray, np.ndarray]:
    g = make_grid(Lx, Ly)
    viable = np.flatnonzero(g.viable)
    return g.reach_steps()[viable][:, : g.n_cells], TiledReach.build(Lx, Ly).steps(
        viable[:, None], np.arange(g.n_cells)[None, :]
    )


@pytest.mark.parametrize(
    "Lx, Ly",
    [(12, 12), (13, 21), (25, 12), (30, 26), (14, 33)],
)
def test_tiled_reach_equals_the_dense_table_on_every_pair(Lx, Ly):
    dense, tiled = _all_pairs(Lx, Ly)
    assert (dense == UNREACHABLE).any()  # corners: some pairs are unreachable
    np.testing.assert_array_equal(tiled, dense)


@pytest.mark.slow
@pytest.mark.parametrize("Lx, Ly", [(40, 37), (15, 60)])
def test_tiled_reach_equals_the_dense_table_on_larger_grids(Lx, Ly):
    dense, tiled = _all_pairs(Lx, Ly)
    np.testing.assert_array_equal(tiled, dense)


def test_block_and_pairwise_lookups_agree():
    g = make_grid(31, 27)
    r = TiledReach.build(31, 27)
    rng = np.random.default_rng(5)
    states = np.append(rng.choice(np.flatnonzero(g.viable), 300), g.sentinel)
    cells = np.append(rng.integers(0, g.n_cells, 200), g.n_cells)
    block = r.steps(states[:, None], cells[None, :])
    pairwise = r.steps(np.repeat(states, len(cells)), np.tile(cells, len(states)))
    np.testing.assert_array_equal(block.reshape(-1), pairwise)
    np.testing.assert_array_equal(r.steps(states[None, :], cells[:, None]), block.T)
    assert block[-1].max() == UNREACHABLE and block[:, -1].min() == UNREACHABLE


def test_tables_are_contiguous_so_flat_lookups_never_copy_them():
    r = TiledReach.build(20, 18)
    for t in (r.free, r.corner_source, r.corner_target, r.x_edge.near_source,
              r.x_edge.near_target, r.y_edge.near_source, r.y_edge.near_target):
        assert t.flags["C_CONTIGUOUS"]
        assert np.shares_memory(t.reshape(-1), t)


def test_reflections_map_orientations_consistently():
    o = np.arange(8)
    np.testing.assert_array_equal(DX[mirror_x(o)], -DX)
    np.testing.assert_array_equal(DY[mirror_x(o)], DY)
    np.testing.assert_array_equal(DY[mirror_y(o)], -DY)
    np.testing.assert_array_equal(DX[mirror_y(o)], DX)
    np.testing.assert_array_equal(DX[transpose_o(o)], DY)
    np.testing.assert_array_equal(DY[transpose_o(o)], DX)


def test_sentinels_are_unreachable_and_exert_no_force():
    g = make_grid(16, 14)
    r = TiledReach.build(16, 14)
    s = g.state(8, 7, 0)
    steps = r.steps(np.array([s, g.sentinel, s]), np.array([g.n_cells, 3, 40]))
    assert steps[0] == UNREACHABLE and steps[1] == UNREACHABLE
    assert steps[2] == g.reach_steps()[s, 40]
    f = r.force(np.array([g.sentinel]), np.array([3]))
    assert f[0] == 0.0


def test_tables_grow_with_the_sides_not_the_area():
    small, large = TiledReach.build(20, 20), TiledReach.build(40, 40)
    # doubling both sides: 4x the area; the side-only tables grow ~4x (offset x depth),
    # the dense table would grow 16x
    assert large.nbytes < 5 * small.nbytes
    g = make_grid(40, 40)
    assert large.nbytes < g.n_states * g.n_cells * 2 / 10


def test_auto_mode_is_dense_on_small_grids_and_tiled_on_large():
    assert isinstance(reach_for(20, 20), DenseReach)
    assert isinstance(reach_for(3 * BAND + 30, 3 * BAND + 30), TiledReach)
    with pytest.raises(ValueError, match="reach mode"):
        reach_for(21, 21, "sparse")


def test_force_cutoff_drops_exactly_the_far_vehicles():
    g = make_grid(30, 30)
    r = TiledReach.build(30, 30)
    rng = np.random.default_rng(3)
    others = rng.choice(np.flatnonzero(g.viable), size=(2, 12))
    cells = rng.integers(0, g.n_cells + 1, size=(2, 12, 13))
    exact = r.force_pairs(others, cells, 1.0)
    cut = r.force_pairs(others, cells, 1.0, cutoff=6)
    l = r.steps(others[:, :, None, None], cells[:, None])
    np.testing.assert_array_equal(cut, np.where(l <= 6, exact, 0.0))
    assert (cut > 0).any() and (cut < exact).any()
    dense = DenseReach(Lx=30, Ly=30, table=g.reach_steps())
    np.testing.assert_array_equal(dense.force_pairs(others, cells, 1.0, cutoff=6), cut)


@pytest.mark.parametrize(
    "seed, keys",
    [
        (0, {}),
        (1, {}),
        (2, {}),
        (3, {"Lx": 16, "Ly": 48, "N": 6, "attack_metric": "euclidean", "confirm": "literal"}),
        (4, {"Lx": 48, "Ly": 16, "N": 10, "T": 2, "w_c": 2.0, "force_offset": 0.5}),
    ],
)
def test_planner_on_tiled_reach_makes_the_oracle_decisions(seed, keys):
    # beyond the dense size, so the tiled lookups are in use; the UAVs start on the south
    # edge, the east and west ones in the corners' reach
    base = {"Lx": 32, "Ly": 28, "N": 8, "targets": 45, "M": 11, "T_f": 30}
    s = from_dict({**base, **keys}, preset("paper"))
    assert isinstance(reach_for(s.search.Lx, s.search.Ly), TiledReach)
    fast = run_batch(s, "cooperative", [0], seed=seed, record_paths=True)
    oracle = run_reference(s, "cooperative", 0, seed=seed)
    np.testing.assert_array_equal(fast.paths, oracle.paths)
    np.testing.assert_array_equal(fast.found, oracle.found)


def test_planner_with_cutoff_makes_the_oracle_decisions():
    s = from_dict({"Lx": 32, "Ly": 28, "N": 8, "targets": 45, "M": 11, "T_f": 25}, preset("paper"))
    fast = run_batch(s, "cooperative:force_cutoff=5", [0], seed=4, record_paths=True)
    oracle = run_reference(s, "cooperative:force_cutoff=5", 0, seed=4)
    exact = run_batch(s, "cooperative", [0], seed=4, record_paths=True)
    np.testing.assert_array_equal(fast.paths, oracle.paths)
    assert not np.array_equal(fast.paths, exact.paths)  # the cut-off does change decisions


def test_paper_experiment_is_identical_on_tiled_and_dense_reach(monkeypatch):
    s = from_dict({"T_f": 60}, preset("paper"))
    dense = run_batch(s, "cooperative", range(6), record_paths=True)
    monkeypatch.setattr(reach_mod, "DENSE_MAX_ENTRIES", 0)
    reach_mod.reach_for.cache_clear()
    try:
        assert isinstance(reach_for(20, 20), TiledReach)
        tiled = run_batch(s, "cooperative", range(6), record_paths=True)
    finally:
        reach_mod.reach_for.cache_clear()
    np.testing.assert_array_equal(tiled.paths, dense.paths)
    np.testing.assert_array_equal(tiled.uncertainty, dense.uncertainty)


@pytest.mark.parametrize("offset", [1.0, 2.5])
@pytest.mark.parametrize("shared", [True, False])
def test_forces_of_several_runs_equal_those_of_each_run_alone(offset, shared):
    """Several runs at once: with the same UAV states (a team's own records: the
    shared-sources path) or each its own (pair by pair); the forces, with any offset, are
    each run's computed alone."""
    g = make_grid(14, 13)
    rng = np.random.default_rng(2)
    viable = np.flatnonzero(g.viable)
    team = rng.choice(viable, 5, replace=False)
    others = np.stack([team, team, np.where(np.arange(5) == 2, viable[7], team)])  # (3, 5)
    if not shared:  # twelve runs, each its own team: more sources than blocks would pay for
        others = np.stack([rng.choice(viable, 5, replace=False) for _ in range(12)])
    R = len(others)
    cells = rng.integers(0, g.n_cells, size=(R, 4, 6) if shared else (R, 1, 2))
    for reach in (reach_for(14, 13), TiledReach.build(14, 13)):
        got = reach.force_pairs(others, cells, offset)
        for r in range(R):
            alone = reach.force_pairs(others[r:r + 1], cells[r:r + 1], offset)
            np.testing.assert_array_equal(got[r], alone[0])
        assert (got > 0).any() and (got[0] <= 1 / offset).all()
