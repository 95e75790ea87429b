"""The experiment command: the files it writes and the paper's ordering of strategies."""

import csv
import subprocess
import sys

import numpy as np
import pytest

from sim_bridge import scenario as sc
from sim_bridge.experiment import SUMMARY_COLUMNS, paired_comparison, run_strategy, with_ablation


def test_experiment_writes_summary_runs_config_and_figures(tmp_path):
    out = tmp_path / "exp"
    r = subprocess.run(
        [sys.executable, "-m", "sim_bridge.cli", "experiment", "--runs", "4", "--seed", "3",
         "--set", "T_f=30", "--out", str(out), "-q"],
        capture_output=True, text=True, timeout=120,
    )
    assert r.returncode == 0, r.stderr
    assert "cooperative" in r.stdout and "t = 30" in r.stdout
    with open(out / "summary.csv") as f:
        rows = list(csv.DictReader(f))
    assert tuple(rows[0].keys()) == SUMMARY_COLUMNS
    assert len(rows) == 3 * 31
    assert {row["strategy"] for row in rows} == {"cooperative", "greedy", "random"}
    assert [int(row["t"]) for row in rows[:31]] == list(range(31))
    assert all(int(row["runs"]) == 4 for row in rows)
    with open(out / "runs.csv") as f:
        runs = list(csv.DictReader(f))
    assert len(runs) == 12
    cfg = sc.load(out / "config.toml")
    assert cfg.experiment.runs == 4 and cfg.experiment.seed == 3 and cfg.search.T_f == 30
    assert (out / "figures.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    # summary means agree with the per-run finals
    coop = [float(x["found"]) for x in runs if x["strategy"] == "cooperative"]
    last = [row for row in rows if row["strategy"] == "cooperative"][-1]
    assert float(last["found_mean"]) == pytest.approx(np.mean(coop), rel=1e-5)


def test_the_folder_reproduces_the_experiment(tmp_path):
    s = sc.apply_sets(sc.preset("paper"), ["runs=3", "T_f=40"])
    a = run_strategy(s, "cooperative")
    (tmp_path / "config.toml").write_text(s.to_toml())
    b = run_strategy(sc.load(tmp_path / "config.toml"), "cooperative")
    assert np.array_equal(a.metrics.found, b.metrics.found)


def test_batch_size_does_not_change_results():
    s = sc.apply_sets(sc.preset("paper"), ["runs=7", "T_f=60"])
    a = run_strategy(s, "cooperative", batch=3)
    b = run_strategy(s, "cooperative", batch=64)
    assert np.array_equal(a.metrics.uncertainty, b.metrics.uncertainty)


def test_ablation_adds_the_rivaling_force_and_look_ahead_variants():
    got = with_ablation(("greedy", "random"))
    assert got[:3] == ("greedy", "random", "cooperative")
    assert set(got[3:]) == {"cooperative:w_c=0", "cooperative:T=1", "cooperative:T=2", "cooperative:T=4"}


def test_ablation_flag_runs_the_variants(tmp_path):
    r = subprocess.run(
        [sys.executable, "-m", "sim_bridge.cli", "experiment", "--runs", "2", "--set", "T_f=10",
         "--strategies", "cooperative", "--ablation", "--out", str(tmp_path), "-q"],
        capture_output=True, text=True, timeout=120,
    )
    assert r.returncode == 0, r.stderr
    assert "cooperative:T=4" in r.stdout and "cooperative:w_c=0" in r.stdout


@pytest.mark.slow
def test_cooperative_beats_greedy_beats_random_on_the_paper_preset():
    """Paired over 120 shared environments at t = 250: found up, uncertainty down."""
    s = sc.apply_sets(sc.preset("paper"), ["runs=120", "seed=2026"])
    res = {name: run_strategy(s, name) for name in ("cooperative", "greedy", "random")}
    for better, worse in (("cooperative", "greedy"), ("greedy", "random")):
        found = paired_comparison(res[better], res[worse], "found")
        unc = paired_comparison(res[worse], res[better], "uncertainty")  # worse leaves more
        assert found["mean"] > 0 and found["t"] > 5, (better, worse, found)
        assert unc["mean"] > 0 and unc["t"] > 5, (better, worse, unc)
        assert found["wins"] > 2 * found["losses"]
        # and the mean curves are ordered at every step once the search is under way
        tail = slice(25, None)
        assert (res[better].metrics.found.mean(0)[tail] > res[worse].metrics.found.mean(0)[tail]).all()
        assert (
            res[better].metrics.uncertainty.mean(0)[tail] < res[worse].metrics.uncertainty.mean(0)[tail]
        ).all()
