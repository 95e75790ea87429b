"""The coordinated strategy: equal to its straightforward version, deterministic, blind
to the truth, and better than the paper's planner on the paper preset (paired runs)."""

from __future__ import annotations

import numpy as np
import pytest

from mission_ctrl.search.config import parse_strategy
from mission_ctrl.search.coordinated_reference import reference_coordinated, survival_table
from mission_ctrl.search.grid import make_grid
from mission_ctrl.search.maps import SearchMaps
from mission_ctrl.search.planner import PlannerParams, STRATEGIES, decide
from mission_ctrl.search.seeding import tie_keys
from mission_ctrl.search.strategies import coordinated as co
from sim_bridge import scenario as sc
from sim_bridge.run_batch import run_batch
from sim_bridge.direct_run import DirectRun

PARAMS = STRATEGIES["coordinated"].params(PlannerParams(T_f=30))


@pytest.fixture(autouse=True)
def computed_afresh():
    """The survival tables and the layered graph are memoised per process: each test
    computes its own, so that it checks the computation, not what an earlier one left."""
    co._survival_memo.clear()
    co.layers.cache_clear()
    yield


def random_situation(rng, Lx, Ly, N, R=1):
    grid = make_grid(Lx, Ly)
    C = grid.n_cells
    P = rng.choice([0.5, 0.889, 0.64, 0.18, 0.97, 0.3], size=(R, C))
    chi = rng.choice([0.0, 0.5, 0.75, 0.875], size=(R, C))
    zeta = P >= 0.95
    K = np.where(rng.random((R, C)) < 0.3, rng.choice([0.2, 0.36], size=(R, C)), 0.0)
    viable = np.flatnonzero(grid.viable)
    committed = np.stack([rng.choice(viable, size=N, replace=False) for _ in range(R)])
    alive = rng.random((R, N)) < 0.8
    return grid, SearchMaps(P, chi, zeta, K), committed, alive


def test_the_layered_look_ahead_merges_paths_that_reach_the_same_state():
    L = co.layers(6)
    # distinct states m + 1 moves ahead, from a UAV heading north: far fewer than 3^(m+1)
    assert [int(r[0].sum()) for r in L.real] == [3, 9, 23, 53, 115, 239]
    assert all(int(r.sum(axis=1).max()) < 3 ** (m + 1) for m, r in enumerate(L.real) if m > 1)


def test_survival_is_one_where_a_uav_can_stay_clear_of_threats_and_less_in_a_trap():
    grid = make_grid(8, 8)
    K = np.zeros(grid.n_cells)
    K[[grid.cell(x, y) for x in range(8) for y in range(5, 8)]] = 0.2  # the north 3 rows
    S = co.survival_of(grid, K)
    assert S[grid.state(3, 1, 4)] == pytest.approx(1.0)  # heading south, far from them
    # at the north edge of the free part, heading north: it must enter the threat rows
    assert S[grid.state(3, 4, 0)] < 1.0
    ref = survival_table(grid, K)
    got = [S[s] for s in ref]
    assert np.allclose(got, list(ref.values()), rtol=0, atol=1e-12)


@pytest.mark.parametrize("Lx, Ly, N, t, variant", [
    (6, 6, 3, 0, {}), (7, 5, 2, 27, {}), (8, 8, 4, 10, {}), (5, 9, 3, 29, {}),
    (7, 7, 3, 5, {"T": 3, "claim": 0.3, "w_f2": 1.5, "pi_v": 4.0, "w_e": 0.7, "w_t": 1.3,
                  "pi_t": 1.7, "w_f": 1.2}),
])
def test_decisions_and_values_equal_the_straightforward_planner(Lx, Ly, N, t, variant):
    p = PARAMS.with_(**variant)
    rng = np.random.default_rng(Lx * 100 + Ly * 10 + N)
    for trial in range(6):
        grid, maps, committed, alive = random_situation(rng, Lx, Ly, N)
        keys = rng.random((1, N, 3))
        got = co.coordinated_decide(grid, p, maps, committed, alive, t, keys)
        values: list = []
        want = reference_coordinated(grid, p, maps.target_probability[0], maps.certainty[0],
                                     maps.confirmed[0], maps.threat[0], committed[0], alive[0],
                                     t, keys[0], values)
        assert got[0].tolist() == want, f"trial {trial}"
        ours = co.coordinated_values(grid, p, maps, committed, alive, t)[0]
        np.testing.assert_allclose(ours, np.array(values), rtol=0, atol=1e-12)


def test_the_rewards_only_where_the_look_ahead_goes_equal_those_of_the_whole_map(monkeypatch):
    """Large maps (a big team's own) take g cell by cell where the look-ahead goes: the
    values are those of the whole-map rewards."""
    rng = np.random.default_rng(11)
    grid, maps, committed, alive = random_situation(rng, 9, 8, 4, R=3)
    whole = co.coordinated_values(grid, PARAMS, maps, committed, alive, 4)
    monkeypatch.setattr(co, "WHOLE_MAP_CELLS", 0)
    lazy = co.coordinated_values(grid, PARAMS, maps, committed, alive, 4)
    np.testing.assert_allclose(lazy, whole, rtol=0, atol=1e-12)
    assert np.isfinite(whole).sum() > 12  # values to compare, not only -inf


def test_a_uav_deciding_alone_decides_as_it_would_among_its_team():
    """who = one vehicle (free-running, or a UAV on its own knowledge): it takes the same
    turn, predicting the earlier UAVs, as when the whole team decides."""
    rng = np.random.default_rng(5)
    grid, maps, committed, alive = random_situation(rng, 8, 8, 4, R=3)
    alive[:] = True
    keys = rng.random((3, 4, 3))
    everyone = co.coordinated_decide(grid, PARAMS, maps, committed, alive, 3, keys)
    # where a UAV's own tie keys decide, the earlier ones are predicted by their first best
    plain = np.zeros_like(keys)
    plain[..., 0] = 1.0
    first_best = co.coordinated_decide(grid, PARAMS, maps, committed, alive, 3, plain)
    for i in range(4):
        alone = co.coordinated_decide(grid, PARAMS, maps, committed, alive, 3, plain[:, i:i + 1],
                                      np.array([i]))
        assert alone[:, 0].tolist() == first_best[:, i].tolist()
        per_run = co.coordinated_decide(grid, PARAMS, maps, committed, alive, 3,
                                        keys[:, i:i + 1], np.full((3, 1), i))
        assert per_run[:, 0].tolist() == co.coordinated_decide(
            grid, PARAMS, maps, committed, alive, 3, keys[:, i:i + 1], np.array([i]))[:, 0].tolist()
    assert everyone.shape == (3, 4)


def test_claims_spread_the_team():
    """Without claims (claim = 1) two UAVs side by side fly the same way; with them, the
    second turns away from the first one's path."""
    grid = make_grid(12, 12)
    maps = SearchMaps.initial(np.zeros((1, grid.n_cells)))
    maps.certainty[0] = 0.875
    x = [grid.cell(c, 6) for c in range(12)]  # one fresh row ahead of both
    maps.certainty[0, x] = 0.0
    committed = np.array([[grid.state(5, 4, 0), grid.state(6, 4, 0)]])
    alive = np.ones((1, 2), bool)
    keys = np.zeros((1, 2, 3))
    same = co.coordinated_decide(grid, PARAMS.with_(claim=1.0), maps, committed, alive, 0, keys)
    apart = co.coordinated_decide(grid, PARAMS, maps, committed, alive, 0, keys)
    assert same[0, 0] == same[0, 1]
    assert apart[0, 0] != apart[0, 1]


def test_variants_are_checked():
    assert parse_strategy("coordinated:T=6:claim=0.25:w_f2=0")[1] == {"T": 6, "claim": 0.25, "w_f2": 0.0}
    for bad in ("coordinated:claim=0", "coordinated:claim=1.5", "coordinated:w_f2=-1"):
        with pytest.raises(ValueError, match="coordinated"):
            parse_strategy(bad)


def _paper(*sets):
    return sc.apply_sets(sc.preset("paper"), list(sets))


def test_runs_are_deterministic_per_seed_and_the_same_alone_or_in_a_batch():
    s = _paper("T_f=60")
    a = run_batch(s, "coordinated", range(4))
    b = run_batch(s, "coordinated", range(4))
    alone = run_batch(s, "coordinated", [2])
    for m in ("found", "true", "uncertainty", "alive"):
        assert np.array_equal(getattr(a, m), getattr(b, m))
        assert np.array_equal(getattr(a, m)[2], getattr(alone, m)[0])


def test_decisions_depend_only_on_what_the_uavs_know():
    """Replayed from the session's maps, fleet and keys alone (no world, no truth), every
    decision of a run is made again."""
    s = _paper("T_f=40")
    d = DirectRun(s, "coordinated", range(3))
    ses = d.session
    for t in range(40):
        m = ses.maps
        known = SearchMaps(m.target_probability.copy(), m.certainty.copy(), m.confirmed.copy(),
                           m.threat.copy())
        committed, alive = ses.fleet.committed.copy(), ses.fleet.alive.copy()
        again = decide(ses.grid, ses.params, known, committed, alive, t, d.keys[:, t])
        d.step()
        assert np.array_equal(again, ses.fleet.committed), f"step {t}"


def _paired_t(a: np.ndarray, b: np.ndarray) -> float:
    d = np.asarray(a, float) - np.asarray(b, float)
    return float(d.mean() / (d.std(ddof=1) / np.sqrt(len(d))))


@pytest.fixture(scope="module")
def paper_200():
    """The paper preset, 200 paired runs of a seed no parameter was chosen on."""
    from sim_bridge.experiment import run_strategy

    s = _paper("runs=200", "seed=5")
    return {st: run_strategy(s, st).metrics for st in ("coordinated", "cooperative")}


@pytest.mark.slow
def test_coordinated_finds_more_true_targets_leaves_less_uncertainty_and_keeps_the_team(paper_200):
    co_, pa = paper_200["coordinated"], paper_200["cooperative"]
    true, false, U, alive = (getattr(co_, m)[:, -1] for m in ("true", "false", "uncertainty", "alive"))
    assert _paired_t(true, pa.true[:, -1]) > 10 and true.mean() - pa.true[:, -1].mean() > 2
    assert _paired_t(U, pa.uncertainty[:, -1]) < -10
    assert alive.mean() >= 4.0  # of 5
    assert false.mean() <= 0.25 * (true.mean() + false.mean())
    # what it reaches (the goal of 14 true and U 0.32 is not: see the README)
    assert true.mean() >= 13.0 and U.mean() <= 0.36


@pytest.mark.slow
def test_coordinated_avoids_the_kinematic_traps_that_kill_the_paper_planners(paper_200):
    """UAVs lost after step 10 (earlier ones started inside an attack region): paired."""
    later = {st: m.alive[:, 10] - m.alive[:, -1] for st, m in paper_200.items()}
    assert later["coordinated"].mean() < 0.1
    assert _paired_t(later["coordinated"], later["cooperative"]) < -20


@pytest.mark.slow
def test_under_a_limited_radio_coordinated_degrades_gracefully_and_still_beats_cooperative():
    from sim_bridge.experiment import run_strategy

    radio = _paper("runs=100", "seed=6", "comm_range=4", "comm_loss=0.2")
    shared = _paper("runs=100", "seed=6")
    co_net, pa_net = (run_strategy(radio, st).metrics for st in ("coordinated", "cooperative"))
    co_shared = run_strategy(shared, "coordinated").metrics
    assert _paired_t(co_net.true[:, -1], pa_net.true[:, -1]) > 8
    assert _paired_t(co_net.uncertainty[:, -1], pa_net.uncertainty[:, -1]) < -10
    assert co_net.alive[:, -1].mean() >= 4.0
    # what the radio costs: some coverage and some finds, not the team
    lost_u = co_net.uncertainty[:, -1].mean() - co_shared.uncertainty[:, -1].mean()
    assert 0 < lost_u < 0.04
    assert co_shared.true[:, -1].mean() - co_net.true[:, -1].mean() < 2.0
