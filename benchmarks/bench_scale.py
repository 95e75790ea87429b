"""Time per step against team size and grid size, on one core; peak memory; the baseline.

    python benchmarks/bench_scale.py [--sizes 20,100,200,500] [--teams 5,20,100,500]
        [--steps 12] [--T 3] [--baseline-budget 60] [--cutoff 10] [--json FILE]

For every grid L x L and team size N: the cooperative strategy (T = 3) on one run, the
paper's densities of targets (1 in 20 cells) and threats (1 in 80), UAVs spread along the
south edge. After 3 warm-up steps, the median wall time of a whole step (decision, scans,
kills) and of the decision alone over ``--steps`` steps. Each grid runs in a fresh
process; 100 UAVs on 200x200 also get a process of their own, whose peak resident memory
(the whole process: interpreter, world, maps, the reach tables, whose build time is
reported apart) is taken before the baseline runs, for the memory bound. The baseline is the straightforward planner
(:mod:`mission_ctrl.search.reference`, breadth-first search for every l_j at every step)
deciding the same step from the same maps, where its estimated time fits the budget.
Teams of 100 or more are also timed with the optional force cut-off, for what it buys.
"""

from __future__ import annotations

import argparse
import json
import platform
import resource
import statistics
import subprocess
import sys
import time

import one_core  # noqa: E402  (before numpy: one thread)

import numpy as np  # noqa: E402


def _scenario(L: int, N: int, T: int, T_f: int):
    from sim_bridge.scenario import from_dict, preset

    return from_dict(
        {"Lx": L, "Ly": L, "N": N, "targets": L * L // 20, "M": max(1, L * L // 80), "T": T,
         "T_f": T_f},
        preset("paper"),
    )


def force_lookups(grid, committed, T: int) -> int:
    """(vehicle, cell) pairs the rivaling force looks up in one decision of run 0: every
    vehicle against each distinct cell of all look-ahead trees."""
    from mission_ctrl.search.planner import distinct_tree_cells

    cells, inside = distinct_tree_cells(grid, committed[0], T)
    return len(np.unique(cells[inside])) * committed.shape[1]


def measure_grid(
    L: int, teams: list[int], steps: int, T: int, budget: float, cutoff: int
) -> dict:
    """All team sizes on one grid, in this process."""
    from mission_ctrl.search.grid import make_grid
    from mission_ctrl.search.reach import reach_for
    from mission_ctrl.search.planner import decide
    from mission_ctrl.search.reference import reference_values, steps_to_cells
    from sim_bridge.direct_run import DirectRun

    t0 = time.perf_counter()
    grid = make_grid(L, L)
    reach = reach_for(grid.Lx, grid.Ly)
    build = time.perf_counter() - t0
    t1 = time.perf_counter()
    steps_to_cells(grid, grid.state(L // 2, L // 2, 0))
    bfs = time.perf_counter() - t1
    rows = []
    specs = [(N, "cooperative") for N in teams]
    if cutoff:
        specs += [(N, f"cooperative:force_cutoff={cutoff}") for N in teams if N >= 100]
    for N, spec in specs:
        run = DirectRun(_scenario(L, N, T, steps + 4), spec, [0])
        ses = run.session
        for _ in range(3):
            run.step()
        step_t, dec_t = [], []
        for _ in range(steps):
            t = ses.t
            a = time.perf_counter()
            decide(grid, ses.params, ses.maps, ses.fleet.committed, ses.fleet.alive, t, run.keys[:, t])
            b = time.perf_counter()
            run.step()
            c = time.perf_counter()
            dec_t.append(b - a)
            step_t.append(c - b)
        row = {
            "L": L,
            "N": N,
            "strategy": spec,
            "step_ms": 1e3 * statistics.median(step_t),
            "step_ms_range": [1e3 * min(step_t), 1e3 * max(step_t)],
            "decision_ms": 1e3 * statistics.median(dec_t),
            "alive": int(ses.fleet.alive.sum()),
            "force_lookups": force_lookups(grid, ses.fleet.committed, T),
        }
        # peak so far (monotone): the planner's, when no baseline has run in this process yet
        row["peak_rss_MB"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
        # the straightforward planner on the same step, if it fits the budget
        estimate = N * bfs + N * N * 3**T * T * 3 * 2e-7
        row["baseline_estimate_s"] = estimate
        if estimate <= budget and spec == "cooperative":
            m, f = ses.maps, ses.fleet
            a = time.perf_counter()
            ref = reference_values(
                grid, ses.params, m.target_probability[0], m.certainty[0], m.confirmed[0],
                m.threat[0], f.committed[0], f.alive[0], ses.t,
            )
            row["baseline_decision_s"] = time.perf_counter() - a
            from mission_ctrl.search.planner import decision_values

            ours = decision_values(grid, ses.params, ses.maps, f.committed, f.alive, ses.t)[0]
            live = f.alive[0]
            row["baseline_agrees"] = bool(
                np.allclose(np.where(np.isinf(ref), 0, ref)[live], np.where(np.isinf(ours), 0, ours)[live],
                            rtol=0, atol=1e-9)
            )
            row["ratio"] = row["baseline_decision_s"] / (row["decision_ms"] / 1e3)
        rows.append(row)
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024  # kB -> MB on Linux
    return {"L": L, "reach": type(reach).__name__, "reach_build_s": build,
            "reach_MB": reach.nbytes / 1e6, "peak_rss_MB": peak, "rows": rows}


def _child(args: list[str]) -> dict:
    out = subprocess.run(
        [sys.executable, __file__, "--child", *args], capture_output=True, text=True, timeout=7200
    )
    if out.returncode != 0:
        raise RuntimeError(out.stderr.strip().splitlines()[-1] if out.stderr else "child failed")
    return json.loads(out.stdout.strip().splitlines()[-1])


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", default="20,100,200,500")
    ap.add_argument("--teams", default="5,20,100,500")
    ap.add_argument("--steps", type=int, default=12)
    ap.add_argument("--T", type=int, default=3)
    ap.add_argument("--baseline-budget", type=float, default=60.0,
                    help="seconds; skip the straightforward planner where its estimate is over")
    ap.add_argument("--cutoff", type=int, default=10,
                    help="also time teams of 100 or more with this force cut-off (0: no)")
    ap.add_argument("--json", metavar="FILE")
    ap.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args()
    one_core.pin()
    sizes = [int(v) for v in args.sizes.split(",")]
    teams = [int(v) for v in args.teams.split(",")]
    if args.child:
        res = measure_grid(sizes[0], teams, args.steps, args.T, args.baseline_budget, args.cutoff)
        print(json.dumps(res))
        return 0
    common = ["--steps", str(args.steps), "--T", str(args.T), "--cutoff", str(args.cutoff)]
    grids = []
    for L in sizes:
        print(f"grid {L}x{L} ...", file=sys.stderr, flush=True)
        grids.append(
            _child(["--sizes", str(L), "--teams", args.teams, *common,
                    "--baseline-budget", str(args.baseline_budget)])
        )
    print("100 UAVs on 200x200, own process ...", file=sys.stderr, flush=True)
    headline = _child(["--sizes", "200", "--teams", "100", *common[:-2], "--cutoff", "0",
                       "--baseline-budget", str(max(args.baseline_budget, 1e9))])
    res = {
        "machine": f"{platform.machine()}, {platform.python_implementation()} "
        f"{platform.python_version()}, numpy {np.__version__}, 1 core",
        "T": args.T,
        "grids": grids,
        "headline": headline,
    }
    print(f"machine: {res['machine']}; T = {args.T}; median ms per step (decision alone)")
    print(f"{'N / grid':>9}" + "".join(f"{str(L) + 'x' + str(L):>20}" for L in sizes))
    for i, N in enumerate(teams):
        cells = []
        for g in grids:
            r = g["rows"][i]
            cells.append(f"{r['step_ms']:.1f} ({r['decision_ms']:.1f})")
        print(f"{N:>9}" + "".join(f"{c:>20}" for c in cells))
    print("(vehicle, cell) pairs the rivaling force looks up per decision, thousands:")
    for i, N in enumerate(teams):
        print(f"{N:>9}" + "".join(f"{g['rows'][i]['force_lookups'] / 1e3:>20,.1f}" for g in grids))
    if args.cutoff:
        print(f"with force_cutoff = {args.cutoff} (an approximation, off by default):")
        for g in grids:
            for r in g["rows"]:
                if r["strategy"] != "cooperative":
                    exact = next(x for x in g["rows"] if x["N"] == r["N"] and x["strategy"] == "cooperative")
                    print(f"  {g['L']}x{g['L']} N={r['N']}: {r['step_ms']:.1f} ms per step "
                          f"(exact {exact['step_ms']:.1f})")
    print("reach tables: " + ", ".join(
        f"{g['L']}x{g['L']} {g['reach']} {g['reach_MB']:.1f} MB built in {g['reach_build_s']:.1f} s"
        for g in grids))
    print("straightforward planner, same step (s per decision step; ratio):")
    for g in grids:
        for r in g["rows"]:
            if "baseline_decision_s" in r:
                print(f"  {g['L']}x{g['L']} N={r['N']}: {r['baseline_decision_s']:.2f} s, "
                      f"{r['ratio']:,.0f}x, same values: {r['baseline_agrees']}")
    h = headline["rows"][0]
    print(
        f"100 UAVs on 200x200: {h['step_ms']:.1f} ms per step (range {h['step_ms_range'][0]:.1f}-"
        f"{h['step_ms_range'][1]:.1f}), decision {h['decision_ms']:.1f} ms, peak memory "
        f"{h['peak_rss_MB']:.0f} MB, straightforward {h.get('baseline_decision_s', float('nan')):.1f} s "
        f"per decision step ({h.get('ratio', float('nan')):,.0f}x)"
    )
    if args.json:
        with open(args.json, "w") as f:
            json.dump(res, f, indent=2)
    return 0


if __name__ == "__main__":
    sys.exit(main())
