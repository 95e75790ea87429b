"""The direct runner: equal to the oracle, reproducible, paired, never off the grid."""

import numpy as np
import pytest

from sim_bridge.scenario import apply_sets, preset
from mission_ctrl.search.grid import make_grid
from sim_bridge.run_batch import METRICS, run_batch
from sim_bridge.direct_run import run_reference
from sim_bridge.world import World

SMALL = ["Lx=9", "Ly=7", "N=3", "targets=8", "M=2", "T_f=40"]


def same(a, b):
    return all(np.array_equal(getattr(a, m), getattr(b, m)) for m in METRICS) and np.array_equal(
        a.paths, b.paths
    )


@pytest.mark.parametrize(
    "sets",
    [
        SMALL,
        SMALL + ["confirm=literal", "attack_metric=euclidean", "pkill=0.5"],
        ["Lx=4", "Ly=4", "N=2", "targets=3", "M=1", "phi=1", "T_f=30"],
        ["Lx=12", "Ly=5", "N=6", "T_f=30", "targets=10", "M=3", "w_c=3", "pi_v=4"],
    ],
)
@pytest.mark.parametrize(
    "strategy", ["cooperative", "greedy", "random", "cooperative:T=4:w_c=0.5"]
)
def test_batched_runs_equal_the_straightforward_oracle(sets, strategy):
    s = apply_sets(preset("paper"), sets)
    batch = run_batch(s, strategy, range(3), seed=7, record_paths=True)
    for i in range(3):
        ref = run_reference(s, strategy, i, seed=7)
        one = run_batch(s, strategy, [i], seed=7, record_paths=True)
        assert same(ref, one)
        for m in METRICS:
            assert np.array_equal(getattr(batch, m)[i], getattr(ref, m)[0])


@pytest.mark.slow
def test_full_paper_run_equals_the_oracle():
    s = preset("paper")
    for strategy in ("cooperative", "greedy"):
        assert same(run_reference(s, strategy, 3, seed=1), run_batch(s, strategy, [3], seed=1, record_paths=True))


def test_same_seed_same_result_other_seed_other_result():
    s = apply_sets(preset("paper"), ["T_f=80"])
    a = run_batch(s, "cooperative", range(4), seed=3)
    b = run_batch(s, "cooperative", range(4), seed=3)
    c = run_batch(s, "cooperative", range(4), seed=4)
    assert all(np.array_equal(getattr(a, m), getattr(b, m)) for m in METRICS)
    assert not np.array_equal(a.uncertainty, c.uncertainty)


def test_every_strategy_meets_the_same_environment_in_a_run():
    s = preset("paper")
    w1, w2 = World.draw(s, 0, 5), World.draw(s, 0, 5)
    assert np.array_equal(w1.targets, w2.targets) and np.array_equal(w1.threats, w2.threats)
    assert len(w1.targets) == 20 and len(np.unique(w1.targets)) == 20
    assert len(np.unique(w1.threats)) == 5
    assert not np.array_equal(w1.targets, World.draw(s, 0, 6).targets)


@pytest.mark.parametrize("strategy", ["cooperative", "greedy", "random"])
def test_no_vehicle_of_any_strategy_ever_leaves_the_grid(strategy):
    s = apply_sets(preset("paper"), ["pkill=0.0", "T_f=250"])  # nobody dies: longest paths
    g = make_grid(s.search.Lx, s.search.Ly)
    m = run_batch(s, strategy, range(40), seed=2, record_paths=True)
    states = m.paths.reshape(-1)
    assert (states < g.n_states).all()
    assert g.viable[states].all()
    visited = np.unique(g.cell_of[m.paths[:, 1:]])
    assert not np.isin(visited, np.flatnonzero(~g.visitable_cells())).any()  # no corner
    # consecutive states are legal moves
    for r in range(0, 40, 7):
        for i in range(s.search.N):
            for a, b in zip(m.paths[r, :-1, i], m.paths[r, 1:, i]):
                assert b in g.succ[a]


def test_metrics_are_consistent():
    s = preset("paper")
    m = run_batch(s, "cooperative", range(10), seed=0)
    assert (m.found[:, 0] == 0).all() and (m.uncertainty[:, 0] == 1).all()
    assert (m.alive[:, 0] == s.search.N).all()
    assert (np.diff(m.alive, axis=1) <= 0).all()
    assert (np.diff(m.found, axis=1) >= 0).all()  # sticky confirmation
    assert (np.diff(m.uncertainty, axis=1) <= 0).all()


def test_nobody_dies_without_threats_and_everybody_dies_in_certain_death():
    s = apply_sets(preset("paper"), ["M=0", "T_f=50"])
    assert (run_batch(s, "greedy", range(5)).alive[:, -1] == s.search.N).all()
    s = apply_sets(preset("paper"), ["M=400", "pkill=1.0", "T_f=5"])
    m = run_batch(s, "cooperative", range(3))
    assert (m.alive[:, 1] == 0).all() and (m.uncertainty[:, 1] < 1).all()  # scan, then die
