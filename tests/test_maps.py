"""Maps and sensing: beta, Bayes update, certainty, threat map (hand-worked values)."""

import numpy as np
import pytest

from mission_ctrl.search.maps import (
    SearchMaps,
    attack_region,
    bayes_update,
    beta,
    certainty_update,
    threat_map,
    uncertainty,
)


def test_beta_for_the_paper_values_is_0_70370():
    assert beta(0.8, 0.1, 0.95) == pytest.approx(0.70370, abs=5e-6)


def test_one_positive_reading_from_beta_reaches_theta_and_not_from_below():
    b = beta(0.8, 0.1, 0.95)
    assert bayes_update(np.array(b), np.array(True), 0.8, 0.1) == pytest.approx(0.95)
    assert bayes_update(np.array(b - 1e-6), np.array(True), 0.8, 0.1) < 0.95


def test_bayes_update_hand_values_from_the_prior():
    # 0.8*0.5 / (0.8*0.5 + 0.1*0.5) and 0.2*0.5 / (0.9*0.5 + 0.2*0.5)
    assert bayes_update(np.array(0.5), np.array(True), 0.8, 0.1) == pytest.approx(8 / 9)
    assert bayes_update(np.array(0.5), np.array(False), 0.8, 0.1) == pytest.approx(2 / 11)


def test_two_false_alarms_on_an_empty_cell_confirm_it():
    p = 0.5
    for _ in range(2):
        p = float(bayes_update(np.array(p), np.array(True), 0.8, 0.1))
    assert p >= 0.95  # 64/65: why a quarter of "found" are false confirmations


@pytest.mark.parametrize("pc, pf", [(0.8, 0.1), (0.6, 0.4), (0.99, 0.01), (0.51, 0.5)])
def test_bayes_update_is_monotone_in_the_reading(pc, pf):
    p = np.linspace(0.001, 0.999, 999)
    up = bayes_update(p, np.ones_like(p, dtype=bool), pc, pf)
    down = bayes_update(p, np.zeros_like(p, dtype=bool), pc, pf)
    assert (up > p).all() and (down < p).all()
    assert (np.diff(up) > 0).all() and (np.diff(down) > 0).all()  # order preserving


def test_certainty_halves_what_is_left_at_each_scan():
    chi = np.array(0.0)
    seen = []
    for _ in range(3):
        chi = certainty_update(chi)
        seen.append(float(chi))
    assert seen == [0.5, 0.75, 0.875]


def test_two_overlapping_threats_of_pkill_0_2_give_0_36():
    k = threat_map(10, 10, [10 * 5 + 4, 10 * 5 + 5], 0.2, 2)
    assert k[10 * 5 + 4] == pytest.approx(0.36)
    assert k[10 * 5 + 7] == pytest.approx(0.2)  # only the second covers x = 7
    assert k[10 * 9 + 9] == 0.0


def test_attack_regions_are_5x5_chebyshev_or_13_cell_euclidean():
    assert attack_region(20, 20, 10, 10, 2, "chebyshev").sum() == 25
    assert attack_region(20, 20, 10, 10, 2, "euclidean").sum() == 13
    assert attack_region(20, 20, 0, 0, 2, "chebyshev").sum() == 9  # clipped at a corner


def test_per_threat_kill_probabilities_combine_by_eq_3():
    k = threat_map(10, 10, [0, 1], [0.5, 0.2], 1)
    assert k[0] == pytest.approx(1 - 0.5 * 0.8)


def _scan(maps, cell, reading, confirm):
    maps.apply_scan(np.array([0]), np.array([cell]), np.array([reading]), 0.8, 0.1, 0.95, confirm)


def test_sticky_confirmation_survives_a_negative_reading_literal_does_not():
    for rule, expect in (("sticky", True), ("literal", False)):
        maps = SearchMaps.initial(np.zeros((1, 16)))
        _scan(maps, 3, True, rule)
        _scan(maps, 3, True, rule)
        assert maps.confirmed[0, 3]
        _scan(maps, 3, False, rule)
        assert maps.confirmed[0, 3] == expect
        assert maps.certainty[0, 3] == 0.875


def test_residual_uncertainty_starts_at_one_and_falls_with_scans():
    maps = SearchMaps.initial(np.zeros((1, 4)))
    assert uncertainty(maps.certainty)[0] == 1.0
    _scan(maps, 0, False, "sticky")
    assert uncertainty(maps.certainty)[0] == pytest.approx(3.5 / 4)


@pytest.mark.parametrize("metric", ["chebyshev", "euclidean"])
@pytest.mark.parametrize("phi", [0.0, 1.5, 2.0, 3.0])
def test_threat_map_equals_eq3_over_the_whole_grid(metric, phi):
    rng = np.random.default_rng(7)
    Lx, Ly = 30, 17
    threats = rng.choice(Lx * Ly, size=25, replace=False)
    pk = rng.uniform(0.1, 0.6, size=25)
    survive = np.ones(Lx * Ly)
    for c, p in zip(threats, pk):
        ty, tx = divmod(int(c), Lx)
        survive[attack_region(Lx, Ly, tx, ty, phi, metric)] *= 1.0 - p
    np.testing.assert_array_equal(threat_map(Lx, Ly, threats, pk, phi, metric), 1.0 - survive)
