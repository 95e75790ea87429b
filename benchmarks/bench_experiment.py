"""Wall time of the paper experiment and cooperative decisions per second, on one core.

    python benchmarks/bench_experiment.py [--repeats 5] [--baseline-runs 2]

Measured in one process, pinned to one core: the full paper experiment (3 strategies x
50 runs x 250 steps, direct runner), cold (first run in the process, including the
per-grid reach table) and warm (median of the repeats); cooperative decisions per second
(decisions = live UAVs deciding, summed over steps and runs); the same for the
straightforward planner (:mod:`mission_ctrl.search.reference`) on a few runs, as the
baseline of the ratio. Figures go into the README.
"""

from __future__ import annotations

import argparse
import json
import platform
import statistics
import sys
import time

import one_core  # noqa: E402  (before numpy: one thread)

import numpy as np  # noqa: E402

from sim_bridge.scenario import preset  # noqa: E402
from sim_bridge.direct_run import run_reference  # noqa: E402
from sim_bridge.experiment import run_strategy  # noqa: E402


def decisions(alive: np.ndarray) -> int:
    """Live UAVs at each decision time t = 0..T_f-1, summed."""
    return int(alive[:, :-1].sum())


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--baseline-runs", type=int, default=2)
    ap.add_argument("--json", metavar="FILE", help="also write the figures as JSON")
    args = ap.parse_args()
    one_core.pin()
    s = preset("paper")

    def experiment() -> tuple[float, float, int]:
        t0 = time.perf_counter()
        coop_time, coop_dec = 0.0, 0
        for name in s.experiment.strategies:
            t1 = time.perf_counter()
            r = run_strategy(s, name)
            if name == "cooperative":
                coop_time = time.perf_counter() - t1
                coop_dec = decisions(r.metrics.alive)
        return time.perf_counter() - t0, coop_time, coop_dec

    cold, _, _ = experiment()
    warm = [experiment() for _ in range(args.repeats)]
    total = statistics.median(w[0] for w in warm)
    coop_rate = statistics.median(w[2] / w[1] for w in warm)

    base_rates = []
    for r in range(args.baseline_runs):
        t0 = time.perf_counter()
        m = run_reference(s, "cooperative", r)
        base_rates.append(decisions(m.alive) / (time.perf_counter() - t0))
    base_rate = statistics.median(base_rates)
    base_total = total * coop_rate / base_rate  # the same work at the baseline's rate

    res = {
        "machine": f"{platform.machine()}, {platform.python_implementation()} "
        f"{platform.python_version()}, numpy {np.__version__}, 1 core",
        "experiment_cold_s": cold,
        "experiment_warm_median_s": total,
        "cooperative_decisions_per_s": coop_rate,
        "baseline_cooperative_decisions_per_s": base_rate,
        "speedup_vs_baseline": coop_rate / base_rate,
        "baseline_experiment_estimate_s": base_total,
        "repeats": args.repeats,
    }
    print(f"machine: {res['machine']}")
    print(f"{'measure':<48} {'value':>12}")
    print(f"{'paper experiment, cold (incl. reach table)':<48} {cold:>10.3f} s")
    print(f"{'paper experiment, warm, median of ' + str(args.repeats):<48} {total:>10.3f} s")
    print(f"{'cooperative decisions / s (vectorised)':<48} {coop_rate:>12,.0f}")
    print(f"{'cooperative decisions / s (straightforward)':<48} {base_rate:>12,.0f}")
    print(f"{'ratio vectorised / straightforward':<48} {coop_rate / base_rate:>11.1f}x")
    if args.json:
        with open(args.json, "w") as f:
            json.dump(res, f, indent=2)
    return 0


if __name__ == "__main__":
    sys.exit(main())
