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


def test_ablation_with_coordinated_takes_out_each_of_its_ingredients():
    got = with_ablation(("coordinated",))
    assert got[:2] == ("coordinated", "cooperative")
    assert {"coordinated:w_f2=0", "coordinated:claim=1", "coordinated:pi_v=1",
            "coordinated:T=2"} <= set(got)
    assert not any(g.startswith("coordinated:") for g in with_ablation(("greedy",)))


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


# -- statistics: one sign convention for the paired t, Student's t for the intervals -------

def _result(name, **final):
    """A StrategyResult whose runs end with these final values (other steps zero)."""
    from sim_bridge.run_batch import RunMetrics
    from sim_bridge.experiment import StrategyResult

    n = len(next(iter(final.values())))
    arrays = {m: np.zeros((n, 2)) for m in ("found", "true", "false", "uncertainty", "alive")}
    for m, v in final.items():
        arrays[m][:, -1] = v
    return StrategyResult(name, RunMetrics(runs=np.arange(n), **arrays))


def test_every_paired_t_statistic_is_first_minus_second():
    a = _result("cooperative", found=[9, 8, 10, 9], uncertainty=[0.30, 0.35, 0.32, 0.31])
    b = _result("greedy", found=[5, 6, 4, 6], uncertainty=[0.60, 0.58, 0.65, 0.61])
    f = paired_comparison(a, b, "found")
    assert f["mean"] == pytest.approx(3.75) and f["t"] > 0 and (f["wins"], f["losses"]) == (4, 0)
    u = paired_comparison(a, b, "uncertainty")
    assert u["mean"] < 0 and u["t"] < 0  # cooperative leaves less uncertainty: negative
    d = np.array([0.30, 0.35, 0.32, 0.31]) - np.array([0.60, 0.58, 0.65, 0.61])
    assert u["t"] == pytest.approx(d.mean() / (d.std(ddof=1) / 2))
    swapped = paired_comparison(b, a, "uncertainty")
    assert swapped["t"] == pytest.approx(-u["t"]) and swapped["mean"] == pytest.approx(-u["mean"])
    same = paired_comparison(a, _result("x", found=[8, 7, 9, 8]), "found")
    assert same["t"] == np.inf and same["se"] == 0  # every difference +1
    assert paired_comparison(_result("x", found=[8, 7, 9, 8]), a, "found")["t"] == -np.inf


def test_the_report_prints_each_difference_with_the_sign_of_its_t():
    from sim_bridge.experiment import comparisons, report

    a = _result("cooperative", found=[9, 8, 10, 9], uncertainty=[0.30, 0.35, 0.32, 0.31])
    b = _result("greedy", found=[5, 6, 4, 6], uncertainty=[0.60, 0.58, 0.65, 0.61])
    s = sc.apply_sets(sc.preset("paper"), ["runs=4", "T_f=1", "strategies=cooperative,greedy"])
    [line] = [ln for ln in report(s, [a, b], 0.0).splitlines() if "cooperative - greedy" in ln]
    u = paired_comparison(a, b, "uncertainty")
    assert f"uncertainty {u['mean']:+.4f} (t = {u['t']:+.1f})" in line
    assert u["mean"] < 0 and "(t = -" in line.split("uncertainty")[1]
    assert "found +3.75 (t = +" in line
    rows = {(r["first"], r["second"], r["metric"]): r for r in comparisons([a, b])}
    assert rows["cooperative", "greedy", "uncertainty"]["t"] == pytest.approx(u["t"])


def test_student_t_quantiles_match_the_tables():
    from sim_bridge.stats import t_quantile

    for df, want in ((1, 12.706205), (2, 4.302653), (9, 2.262157), (30, 2.042272),
                     (200, 1.971896), (10**6, 1.959966)):
        assert t_quantile(0.975, df) == pytest.approx(want, abs=5e-7), df
    assert t_quantile(0.995, 3) == pytest.approx(5.840909, abs=5e-7)
    assert t_quantile(0.025, 9) == pytest.approx(-2.262157, abs=5e-7)
    assert t_quantile(0.5, 7) == 0.0
    with pytest.raises(ValueError):
        t_quantile(1.0, 3)


def test_confidence_intervals_use_student_t_with_n_minus_1_degrees_of_freedom():
    from sim_bridge.experiment import final_table
    from sim_bridge.stats import half_width

    x = np.array([3.0, 5, 4, 6, 2, 5, 4, 7, 3, 5])
    assert half_width(x) == pytest.approx(2.262157 * x.std(ddof=1) / np.sqrt(10), rel=1e-6)
    assert half_width(x[:1]) == 0.0
    a = np.stack([x, 2 * x], axis=1)
    assert half_width(a, axis=0) == pytest.approx([half_width(x), half_width(2 * x)])
    r = _result("cooperative", found=x, uncertainty=x / 10)
    line = final_table([r]).splitlines()[-1]
    assert f"±{half_width(x):5.2f}" in line and f"±{half_width(x / 10):6.4f}" in line
