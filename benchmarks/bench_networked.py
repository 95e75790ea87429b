"""The networked model's cost: the paper experiment with comm_range=4 against shared maps,
and 100 UAVs on 200x200 with per-UAV maps.

    python benchmarks/bench_networked.py [--repeats 3] [--big-steps 10]

In one process, pinned to one core, alternating so both see the same machine:
- the paper experiment (3 strategies x 50 runs x 250 steps, direct runner) with shared
  maps, and the same with ``comm_range = 4`` (per-UAV maps and the radio), each the
  median of ``--repeats``; the ratio is the figure the README gives (the issue's bound: 3x);
- 100 UAVs on a 200x200 grid, cooperative, with ``comm_range = 8`` and 20% loss: the
  median wall time of a step after a few warm-up steps, and the process's peak resident
  memory (the bounds: 50 ms per step, 1 GB).
"""

from __future__ import annotations

import argparse
import json
import platform
import resource
import statistics
import sys
import time

import one_core  # noqa: E402  (before numpy: one thread)

from sim_bridge.experiment import run_strategy  # noqa: E402
from sim_bridge.networked_run import NetworkedRun  # noqa: E402
from sim_bridge.radio import CommConfig  # noqa: E402
from sim_bridge.scenario import from_dict, preset  # noqa: E402


def experiment(s) -> float:
    t0 = time.perf_counter()
    for name in s.experiment.strategies:
        run_strategy(s, name)
    return time.perf_counter() - t0


def big_step_ms(steps: int) -> tuple[float, float, float]:
    s = from_dict({"Lx": 200, "Ly": 200, "N": 100, "targets": 2000, "M": 500,
                   "T_f": steps + 5}, preset("paper"))
    run = NetworkedRun(s, "cooperative", [0], CommConfig(comm_range=8, comm_loss=0.2))
    for _ in range(3):
        run.step()
    times = []
    for _ in range(steps):
        t0 = time.perf_counter()
        run.step()
        times.append(time.perf_counter() - t0)
    return 1e3 * statistics.median(times), 1e3 * min(times), 1e3 * max(times)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--big-steps", type=int, default=10)
    ap.add_argument("--json", metavar="FILE")
    args = ap.parse_args()
    one_core.pin()
    shared = preset("paper")
    net = from_dict({"comm_range": 4}, shared)
    experiment(shared)  # tables built once, as in any process
    times = {"shared": [], "comm_range=4": []}
    for _ in range(args.repeats):  # alternating: the same machine state for both
        times["shared"].append(experiment(shared))
        times["comm_range=4"].append(experiment(net))
    med = {k: statistics.median(v) for k, v in times.items()}
    ratio = med["comm_range=4"] / med["shared"]
    print(f"paper experiment, shared maps: {med['shared']:.2f} s (median of {args.repeats}; "
          f"{', '.join(f'{t:.2f}' for t in times['shared'])})")
    print(f"paper experiment, comm_range=4: {med['comm_range=4']:.2f} s "
          f"({', '.join(f'{t:.2f}' for t in times['comm_range=4'])}); ratio {ratio:.2f}x")
    ms, lo, hi = big_step_ms(args.big_steps)
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(f"100 UAVs on 200x200, per-UAV maps, comm_range=8, 20% loss: {ms:.1f} ms per step "
          f"(median of {args.big_steps}; {lo:.1f}-{hi:.1f}); peak RSS {rss:.0f} MB")
    if args.json:
        with open(args.json, "w") as f:
            json.dump({"machine": platform.platform(), "python": sys.version.split()[0],
                       "experiment_s": med, "ratio": ratio, "big_step_ms": ms,
                       "peak_rss_MB": rss}, f, indent=2)
    return 0


if __name__ == "__main__":
    sys.exit(main())
