"""A sweep of 10,000 runs on the default local pool and on a 2-worker Dask LocalCluster.

    python benchmarks/bench_sweep.py [--runs 1667] [--steps 250]

The paper preset with ``--vary w_c=0,1`` (2 settings x 3 strategies x RUNS runs, 10,002 by
default), once on the local process pool (all cores) and once on a LocalCluster of 2
single-threaded workers, each from an empty folder; prints both wall times, the serial
estimate from one task timed alone, and whether the two ``sweep.csv`` are identical.
"""

from __future__ import annotations

import argparse
import filecmp
import sys
import tempfile
import time
from pathlib import Path

from sim_bridge.scenario import apply_sets, preset
from sim_bridge import sweep as sw


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=1667)
    ap.add_argument("--steps", type=int, default=250)
    args = ap.parse_args()
    base = apply_sets(preset("paper"), [f"runs={args.runs}", f"T_f={args.steps}"])
    vary = sw.parse_vary(["w_c=0,1"])
    tasks = sw.plan_tasks(base, vary)
    total_runs = len(sw.settings(vary)) * len(base.experiment.strategies) * base.experiment.runs
    tmp = Path(tempfile.mkdtemp(prefix="coopsearch-sweep-"))

    t0 = time.perf_counter()
    sw.run_task(base, tasks[0])  # a cooperative block: the most expensive kind
    one = time.perf_counter() - t0
    walls = {}
    for name, ex in (("local pool", sw.Executor("pool")),
                     ("Dask LocalCluster, 2 workers", sw.Executor("dask", 2, "local"))):
        t0 = time.perf_counter()
        sw.run_sweep(base, vary, tmp / name.split()[0], ex)
        walls[name] = time.perf_counter() - t0
    same = filecmp.cmp(tmp / "local" / "sweep.csv", tmp / "Dask" / "sweep.csv", shallow=False)
    print(f"sweep: {total_runs} runs x {args.steps} steps in {len(tasks)} tasks "
          f"of {sw.BLOCK} runs")
    print(f"one cooperative task alone: {one:.2f} s")
    for name, w in walls.items():
        print(f"{name:<30} {w:7.1f} s  ({total_runs / w:,.0f} runs/s)")
    print(f"sweep.csv identical: {same}")
    return 0 if same else 1


if __name__ == "__main__":
    sys.exit(main())
