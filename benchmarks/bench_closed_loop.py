"""The closed loop over MAVLink: lockstep run time, and the free-running speedup.

    python benchmarks/bench_closed_loop.py [--repeats 3] [--steps 250] [--free-steps 40]

1. The paper scenario (5 vehicles, 250 steps) flown end to end over MAVLink in lockstep
   with the built-in fake autopilots (setup, takeoff, search, RTL), median of the repeats,
   against the direct run of the same seed measured in the same process; the two
   ``run.csv`` are checked to be identical.
2. Free-running: for 5 and for 50 vehicles, the highest speedup among those tried at which
   a run of ``--free-steps`` steps made no late decision (a vehicle reached its waypoint
   before its next decision was ready) and the clock really ran at that speed (the
   simulated time per wall second during the search, at least 90% of the asked speedup).
"""

from __future__ import annotations

import argparse
import filecmp
import statistics
import sys
import tempfile
import time
from pathlib import Path

from sim_bridge.scenario import apply_sets, preset
from sim_bridge.runs import LoopOptions, run_mavlink
from sim_bridge.runs import run_direct

SPEEDUPS = (10, 25, 50, 100, 200, 400, 800)


def timed(fn) -> float:
    t0 = time.perf_counter()
    fn()
    return time.perf_counter() - t0


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--steps", type=int, default=250)
    ap.add_argument("--free-steps", type=int, default=40)
    args = ap.parse_args()
    tmp = Path(tempfile.mkdtemp(prefix="coopsearch-bench-"))
    s = apply_sets(preset("paper"), [f"T_f={args.steps}"])

    lock, direct, same = [], [], True
    for r in range(args.repeats):
        d, m = tmp / f"direct{r}", tmp / f"lockstep{r}"
        direct.append(timed(lambda: run_direct(s, "cooperative", 0, d)))
        lock.append(timed(lambda: run_mavlink(s, "cooperative", 0, m, LoopOptions(lockstep=True))))
        same &= filecmp.cmp(d / "run.csv", m / "run.csv", shallow=False)
    lm, dm = statistics.median(lock), statistics.median(direct)
    print(f"lockstep MAVLink run, 5 vehicles x {args.steps} steps, end to end: "
          f"median {lm:.2f} s of {args.repeats} (min {min(lock):.2f}, max {max(lock):.2f})")
    print(f"direct run, same seed: median {dm:.3f} s; ratio lockstep / direct = {lm / dm:.0f}x; "
          f"run.csv identical: {same}")

    print(f"\nfree-running, {args.free_steps} steps per run "
          f"(late decisions / speedup reached during the search):")
    print(f"{'vehicles':>8} " + " ".join(f"{x:>9}x" for x in SPEEDUPS))
    best = {}
    for N, sets in ((5, []), (50, ["Lx=50", "Ly=20", "targets=50", "M=10"])):
        sf = apply_sets(preset("paper"), [f"T_f={args.free_steps}", f"N={N}", *sets])
        cells = []
        best[N] = None
        for sp in SPEEDUPS:
            out = tmp / f"free{N}-{sp}"
            try:
                res = run_mavlink(sf, "cooperative", 0, out, LoopOptions(lockstep=False, speedup=sp,
                                                                      step_timeout=10.0))
                late, err, eff = res["late_decisions"], res["error"], res["effective_speedup"]
            except Exception as e:  # a run that breaks down at this speed
                late, err, eff = None, str(e), None
            ok = err is None and late == 0 and eff is not None and eff >= 0.9 * sp
            cells.append(f"{'-' if late is None else late:>3}/{(eff or 0):5.0f}x")
            if ok:
                best[N] = sp
            else:
                break
        print(f"{N:>8} " + " ".join(f"{c:>10}" for c in cells))
    for N, sp in best.items():
        print(f"highest speedup with no late decision, {N} vehicles: "
              f"{'none of those tried' if sp is None else f'{sp}x'}")
    return 0 if same else 1


if __name__ == "__main__":
    sys.exit(main())
