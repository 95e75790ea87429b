"""The analyses behind the claims of docs/coordinated.md (docs/analysis/) count what they
say: the safely scannable cells, and where missed targets are lost."""

from __future__ import annotations

import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "docs" / "analysis"))

import coverage_ceiling as cc  # noqa: E402
import missed_targets as mt  # noqa: E402

from mission_ctrl.search.fleet import start_states  # noqa: E402
from mission_ctrl.search.grid import make_grid  # noqa: E402
from sim_bridge import scenario as sc  # noqa: E402
from sim_bridge.direct_run import DirectRun  # noqa: E402


@pytest.fixture(scope="module")
def params():
    return sc.preset("paper").search.strategy_params("coordinated")


def test_a_target_never_scanned_is_told_apart_from_one_read_low(params):
    assert mt.kind_of_miss([], params, 0.5) == "never scanned"
    assert mt.kind_of_miss([(7, False)], params, 0.5) == "written off"  # p 0.18
    assert mt.kind_of_miss([(3, True), (9, False), (20, False), (31, False)], params, 0.5) \
        == "written off"  # p 0.08: needs two detections more


def test_a_cell_one_detection_from_confirmable_is_open(params):
    assert mt.kind_of_miss([(7, True)], params, 0.5) == "open"  # p 0.89: one more confirms
    assert mt.kind_of_miss([(3, True), (9, False)], params, 0.5) == "open"  # p 0.64: rho_f2


def test_follow_up_gaps_stop_at_confirmation_and_count_to_the_end(params):
    assert mt.follow_up_gaps([(10, True), (30, False)], params, 0.5, 250) == [20]
    # confirmed by the second detection: what follows is no follow-up
    assert mt.follow_up_gaps([(10, True), (12, True), (40, True)], params, 0.5, 250) == [2]
    assert mt.follow_up_gaps([(240, True)], params, 0.5, 250) == [11]
    assert mt.follow_up_gaps([(5, False), (9, False)], params, 0.5, 250) == []


def test_without_kinematics_a_perfect_sensor_confirms_every_target_once_each_cell_is_seen(params):
    perfect = replace(params, pc=1.0, pf=0.0)
    rng = np.random.default_rng(3)
    for by in ("g", "p"):
        assert mt.without_kinematics(perfect, 0.5, 30, 6, 30, rng, by) == (6, 0)
    # too few scans to see every cell: some targets stay unconfirmed
    got = [mt.without_kinematics(perfect, 0.5, 30, 6, 10, rng)[0] for _ in range(20)]
    assert max(got) <= 6 and min(got) < 6


def test_the_scans_a_direct_run_reports_are_the_ones_its_maps_hold():
    s = sc.apply_sets(sc.preset("paper"), ["runs=3", "T_f=40", "seed=4"])
    d = DirectRun(s, "coordinated", range(3))
    seen = mt.histories(d)
    p, chi = d.session.params, d.session.maps.certainty
    for r in range(3):
        for c in range(chi.shape[1]):
            h = seen.get((r, c), [])
            assert chi[r, c] == pytest.approx(1 - 0.5 ** len(h))
            assert d.session.maps.target_probability[r, c] == pytest.approx(
                mt.posterior([b for _, b in h], p, 0.5))
    times = [t for h in seen.values() for t, _ in h]
    assert min(times) == 1 and max(times) == 40


GRID = make_grid(20, 20)
STARTS = start_states(GRID, 5)


def _threat(*centres: tuple[int, int]) -> np.ndarray:
    """The threat map of pkill 0.2 threats at ``centres``, 5x5 Chebyshev regions."""
    K = np.zeros(GRID.n_cells)
    for x, y in centres:
        region = np.zeros((20, 20), bool)
        region[max(0, y - 2): y + 3, max(0, x - 2): x + 3] = True
        K = 1 - (1 - K) * (1 - 0.2 * region.ravel())
    return K


def test_without_threats_every_cell_but_the_four_corners_is_safely_scannable():
    ok = cc.scannable(GRID, np.zeros(GRID.n_cells), STARTS)
    corners = [0, 19, 380, 399]
    assert ok.sum() == 396 and not ok[corners].any()


def test_every_cell_outside_a_region_in_the_open_is_safely_scannable_and_none_inside():
    K = _threat((10, 10))
    ok = cc.scannable(GRID, K, STARTS)
    free = np.ones(GRID.n_cells, bool)
    free[[0, 19, 380, 399]] = False
    assert (ok == (free & (K == 0))).all()


def test_a_dead_end_too_narrow_to_turn_in_is_not_safely_scannable():
    K = np.zeros((20, 20))
    K[5:16, 1] = 0.2  # a wall of threat one cell east of the west edge, y = 5..15
    K[16, 0:3] = 0.2  # closing the corridor x = 0 at its north end
    ok = cc.scannable(GRID, K.ravel(), STARTS).reshape(20, 20)
    assert not ok[5:16, 0].any()  # entered from the south, it can only end in a region
    # (0, 4) is entered heading north or north-west, and from there every move leads
    # into the corridor or the wall; (0, 3) still turns away north-east
    assert ok[1:4, 0].all() and not ok[4, 0]
    assert ok[5:16, 2].all()  # east of the wall is open


def test_a_start_inside_a_region_flies_out_but_scans_nothing_inside_it():
    x0 = STARTS[0] // 8 % 20  # the first UAV's start column
    K = _threat((int(x0), 1))  # its start cell and first cells are in the region
    ok = cc.scannable(GRID, K, STARTS[:1])
    assert K[int(x0)] > 0 and not ok[K > 0].any()
    assert ok.sum() > 300  # the rest of the area is reached once out


def test_the_least_loss_of_a_start_inside_a_region_is_that_of_its_shortest_way_out():
    assert cc.least_losses(GRID, np.zeros(GRID.n_cells), STARTS) == 0.0
    x0 = int(STARTS[0] // 8 % 20)
    K = _threat((x0, 1))  # rows 0..3 around the start: three cells to fly through at best
    assert cc.least_losses(GRID, K, STARTS[:1]) == pytest.approx(1 - 0.8 ** 3)
    assert cc.least_losses(GRID, K, STARTS) == pytest.approx(1 - 0.8 ** 3)  # the others clear


def test_an_even_spread_halves_each_cell_per_scan_and_leaves_the_others_whole():
    assert cc.spread(0, 10, 40) == 1.0
    assert cc.spread(20, 10, 40) == pytest.approx((30 + 10 * 0.25) / 40)
    assert cc.spread(15, 10, 40) == pytest.approx((30 + 5 * 0.5 + 5 * 0.25) / 40)


@pytest.mark.slow
def test_coordinated_loses_no_more_uavs_on_the_way_out_of_its_starts_than_the_safest_flight():
    """Paired over 200 runs: the UAVs it loses in the first SURVIVAL_STEPS + 1 steps
    against the least expected loss of each run's starts."""
    from mission_ctrl.search.strategies.coordinated import SURVIVAL_STEPS
    from sim_bridge.direct_run import DirectRun

    s = sc.apply_sets(sc.preset("paper"), ["runs=200", "seed=5", f"T_f={SURVIVAL_STEPS + 1}"])
    d = DirectRun(s, "coordinated", range(200))
    for _ in range(SURVIVAL_STEPS + 1):
        d.step()
    lost = 5 - d.session.alive.sum(axis=1)
    least = np.array([cc.least_losses(GRID, K, STARTS) for K in d.world.threat])
    diff = lost - least
    se = diff.std(ddof=1) / np.sqrt(len(diff))
    assert least.mean() > 0.3  # starts inside regions are common: the test has power
    assert abs(diff.mean()) < 2.5 * se  # neither more than the least (nor, by chance, less)


@pytest.mark.parametrize("script", ["missed_targets", "coverage_ceiling", "coordinated_ablation",
                                    "survival_by_radio"])
def test_an_analysis_given_a_bad_count_of_runs_says_so_in_one_line(script):
    import subprocess

    path = Path(__file__).resolve().parents[1] / "docs" / "analysis" / f"{script}.py"
    got = subprocess.run([sys.executable, str(path), "--runs", "0"], capture_output=True,
                         text=True, timeout=120)
    assert got.returncode == 2 and got.stdout == ""
    assert got.stderr.strip().splitlines() == [f"{script}.py: error: runs = 0: must be in 1..100,000"]
