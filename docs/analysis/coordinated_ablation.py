"""What each ingredient of ``coordinated`` buys, and where the UAVs of each strategy die.

    python docs/analysis/coordinated_ablation.py [--runs 200] [--seed 0]

The paper preset; every variant on the same paired runs. For each: true and false
confirmations, U and UAVs alive at t = 250, and the UAVs lost after step 10 (deaths by
then are of UAVs that start inside an attack region and must fly out; later ones are
the kinematic traps and the risks the planner takes). Differences are to the full
``coordinated``, paired, with their t-statistic (first minus second).
"""

from __future__ import annotations

import argparse
import math

import numpy as np

from script import run
from sim_bridge import scenario as sc
from sim_bridge.experiment import run_strategy

VARIANTS = (
    ("coordinated", "coordinated (T = 4, claims, survival, rho_f2)"),
    ("coordinated:w_f2=0", "without the two-scan reward (w_f2 = 0)"),
    ("coordinated:claim=1", "without intention sharing (claim = 1)"),
    ("coordinated:pi_v=1", "survival worth 1, as the paper's pi_v"),
    ("coordinated:T=2", "look-ahead T = 2"),
    ("coordinated:T=6", "look-ahead T = 6"),
    ("cooperative", "cooperative (the paper's, T = 3)"),
    ("greedy", "greedy (the paper's)"),
)
EARLY = 10


def measures(metrics) -> dict[str, np.ndarray]:
    return {"true": metrics.true[:, -1], "false": metrics.false[:, -1],
            "U": metrics.uncertainty[:, -1], "alive": metrics.alive[:, -1],
            "lost later": metrics.alive[:, EARLY] - metrics.alive[:, -1]}


def paired(a: np.ndarray, b: np.ndarray) -> str:
    d = a - b
    se = d.std(ddof=1) / math.sqrt(len(d))
    t = d.mean() / se if se > 0 else 0.0
    return f"{d.mean():+.2f} ({t:+.1f})" if abs(d.mean()) >= 0.005 else f"{d.mean():+.3f} ({t:+.1f})"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=200)
    ap.add_argument("--seed", type=int, default=0)
    a = ap.parse_args()
    s = sc.apply_sets(sc.preset("paper"), [f"runs={a.runs}", f"seed={a.seed}"])
    got = {spec: measures(run_strategy(s, spec).metrics) for spec, _ in VARIANTS}
    base = got["coordinated"]
    print(f"paper preset, {a.runs} paired runs, seed {a.seed}, t = {s.search.T_f}; "
          "differences to coordinated (t-statistic)")
    print("| variant | true | Δ true | false | U | Δ U | alive | Δ alive | lost after t = 10 |")
    print("| --- | --- | --- | --- | --- | --- | --- | --- | --- |")
    for spec, name in VARIANTS:
        m = got[spec]
        same = spec == "coordinated"
        print(f"| {name} | {m['true'].mean():.2f} | {'' if same else paired(m['true'], base['true'])} "
              f"| {m['false'].mean():.2f} | {m['U'].mean():.3f} | "
              f"{'' if same else paired(m['U'], base['U'])} | {m['alive'].mean():.2f} | "
              f"{'' if same else paired(m['alive'], base['alive'])} | {m['lost later'].mean():.2f} |")


if __name__ == "__main__":
    run(main, __file__)
