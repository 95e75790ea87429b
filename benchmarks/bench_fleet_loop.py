"""The closed loop at fleet scale: 100 vehicles over a 100x100 grid, lockstep, over MAVLink.

    python benchmarks/bench_fleet_loop.py [--steps 40] [--vehicles 100] [--side 100]
                                          [--no-profile] [--json FILE]

1. The planner's tables for the grid size are built once (timed apart: every run in the
   process shares them).
2. The direct run of the scenario (in memory), seconds per step.
3. The same scenario and seed flown end to end over MAVLink in lockstep with the built-in
   fake autopilots, all in this process (ground, world and fake autopilots), seconds per
   step, with setup (heartbeats, streams, arming, takeoff, flight to the start cells) and
   the end (RTL, files) apart; the two ``run.csv`` are checked to be identical.
4. Unless ``--no-profile``: the MAVLink run again under cProfile, one profiler in every
   thread of the run (the ground in the main thread, the lockstep world's thread that
   advances the fake autopilots' physics, and the fake autopilots' I/O thread), merged;
   where the time goes, by group (planner, MAVLink encode/parse, sockets/select waiting,
   fake autopilot simulation, other) and the top functions by own and by cumulative time.
   Times are wall time per thread: the threads' totals add up to more than the run's wall
   time (they run side by side, sharing one interpreter lock).

The scenario is the paper preset scaled to the area: ``--side`` squared cells, 5 targets
and 1.25 threats per 100 cells (500 and 125 on 100x100), ``--vehicles`` UAVs.
"""

from __future__ import annotations

import argparse
import cProfile
import filecmp
import json
import pstats
import statistics
import sys
import tempfile
import threading
import time
from pathlib import Path

from sim_bridge.scenario import apply_sets, preset
from mission_ctrl.search.grid import make_grid
from mission_ctrl.search.reach import reach_for
from sim_bridge.runs import LoopOptions, run_mavlink
from sim_bridge.runs import run_direct

GROUPS = ("planner", "MAVLink encode/parse", "sockets/select waiting",
          "fake autopilot simulation", "other")


def scenario(vehicles: int, side: int, steps: int):
    cells = side * side
    return apply_sets(preset("paper"), [
        f"N={vehicles}", f"Lx={side}", f"Ly={side}", f"targets={cells // 20}",
        f"M={cells // 80}", f"T_f={steps}"])


class StepClock:
    """Wall time of every progress call: the step times of a run."""

    def __init__(self) -> None:
        self.t0 = time.perf_counter()
        self.marks: dict[int, float] = {}

    def __call__(self, t: int, m: dict, extra: str = "") -> None:
        self.marks[t] = time.perf_counter()

    def figures(self, end: float) -> dict:
        ts = sorted(self.marks)
        per = [self.marks[b] - self.marks[a] for a, b in zip(ts, ts[1:])]
        return {
            "total_s": end - self.t0,
            "setup_s": self.marks[ts[0]] - self.t0,  # up to step 0 (MAVLink: everyone airborne)
            "search_s": self.marks[ts[-1]] - self.marks[ts[0]],
            "end_s": end - self.marks[ts[-1]],  # RTL, map, plans
            "steps": len(per),
            "step_median_s": statistics.median(per),
            "step_min_s": min(per),
            "step_max_s": max(per),
            "step_mean_s": sum(per) / len(per),
        }


def timed_run(fn, out: Path) -> tuple[dict, dict]:
    clock = StepClock()
    summary = fn(clock)
    return clock.figures(time.perf_counter()), summary


# -- profiling every thread --------------------------------------------------------------
class ThreadProfiles:
    """cProfile in the calling thread and in every thread started while active."""

    def __init__(self) -> None:
        self.profiles: list[tuple[str, cProfile.Profile]] = []
        self._lock = threading.Lock()
        self._orig = threading.Thread.run

    def __enter__(self) -> ThreadProfiles:
        owner = self

        def run(thread: threading.Thread) -> None:
            p = cProfile.Profile()
            with owner._lock:
                owner.profiles.append((thread.name, p))
            p.enable()
            try:
                owner._orig(thread)
            finally:
                p.disable()

        threading.Thread.run = run
        self.main = cProfile.Profile()
        self.profiles.append(("main (ground)", self.main))
        self.main.enable()
        return self

    def __exit__(self, *exc) -> None:
        self.main.disable()
        threading.Thread.run = self._orig

    def stats(self) -> pstats.Stats:
        st = pstats.Stats(self.profiles[0][1])
        for _, p in self.profiles[1:]:
            st.add(p)
        return st

    def thread_totals(self) -> dict[str, float]:
        """Wall seconds each profiled thread ran (sum over threads of one name)."""
        out: dict[str, float] = {}
        for name, p in self.profiles:
            st = pstats.Stats(p)
            out[name] = out.get(name, 0.0) + st.total_tt
        return out


def group_of(func: tuple[str, int, str]) -> str:
    path, _, name = func
    p = path.replace("\\", "/")
    if "/mission_ctrl/search/" in p:
        return "planner"
    if ("pymavlink" in p or "coopsearch_dialect" in p or "_struct" in name
            or name.startswith("<method 'pack") or name.startswith("<method 'unpack")
            or "crc" in name.lower() or "hashlib" in p):
        return "MAVLink encode/parse"
    if (p.endswith("selectors.py") or p.endswith("socket.py")
            or any(k in name for k in ("select.select", "select.epoll", "'poll' of",
                                       "sendto", "recvfrom", "time.sleep", "'acquire'",
                                       "'wait' of", "built-in method time.sleep"))):
        return "sockets/select waiting"
    if "/fake_autopilot/" in p:
        return "fake autopilot simulation"
    return "other"


def where_time_goes(st: pstats.Stats, top: int) -> dict:
    groups = dict.fromkeys(GROUPS, 0.0)
    rows = []
    for func, (cc, nc, tt, ct, _callers) in st.stats.items():
        g = group_of(func)
        groups[g] += tt
        rows.append((func, nc, tt, ct, g))

    def label(func) -> str:
        path, line, name = func
        if path == "~":
            return name
        short = "/".join(Path(path).parts[-2:])
        return f"{short}:{line}({name})"

    own = sorted(rows, key=lambda r: -r[2])[:top]
    cum = sorted(rows, key=lambda r: -r[3])[:top]
    fmt = [{"function": label(f), "calls": n, "own_s": tt, "cumulative_s": ct, "group": g}
           for f, n, tt, ct, g in own]
    fmc = [{"function": label(f), "calls": n, "own_s": tt, "cumulative_s": ct, "group": g}
           for f, n, tt, ct, g in cum]
    return {"groups_own_s": groups, "top_own": fmt, "top_cumulative": fmc}


def print_profile(prof: dict, totals: dict[str, float]) -> None:
    all_s = sum(prof["groups_own_s"].values())
    print("\nprofile (wall time in every thread of the run; threads overlap):")
    for name, t in totals.items():
        print(f"  thread {name:<24} {t:8.2f} s")
    print(f"\n{'group (own time)':<30} {'s':>9} {'share':>7}")
    for g, t in sorted(prof["groups_own_s"].items(), key=lambda kv: -kv[1]):
        print(f"{g:<30} {t:9.2f} {100 * t / all_s:6.1f}%")
    for key, title in (("top_own", "own"), ("top_cumulative", "cumulative")):
        print(f"\ntop functions by {title} time:")
        print(f"  {'own s':>8} {'cum s':>8} {'calls':>10}  {'group':<26} function")
        for r in prof[key]:
            print(f"  {r['own_s']:8.2f} {r['cumulative_s']:8.2f} {r['calls']:>10}  "
                  f"{r['group']:<26} {r['function']}")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=40, help="mission length T_f (default 40)")
    ap.add_argument("--vehicles", type=int, default=100)
    ap.add_argument("--side", type=int, default=100, help="grid side in cells")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--no-profile", action="store_true", help="skip the profiled run")
    ap.add_argument("--top", type=int, default=15, help="functions listed in the profile")
    ap.add_argument("--json", metavar="FILE", help="also write the figures as JSON")
    args = ap.parse_args()
    tmp = Path(tempfile.mkdtemp(prefix="coopsearch-bench-fleet-"))
    s = scenario(args.vehicles, args.side, args.steps)
    print(f"scenario: {s.search.N} vehicles, {s.search.Lx}x{s.search.Ly} cells, {s.world.targets} targets, {s.world.M} threats, "
          f"{s.search.T_f} steps, seed {args.seed}, cooperative (T = {s.search.T})")

    t0 = time.perf_counter()
    reach_for(s.search.Lx, s.search.Ly)
    tables = time.perf_counter() - t0
    print(f"planner tables for {s.search.Lx}x{s.search.Ly} (once per grid size, shared): {tables:.2f} s")

    d, m = tmp / "direct", tmp / "lockstep"
    direct, _ = timed_run(lambda cb: run_direct(s, "cooperative", args.seed, d, cb), d)
    opts = LoopOptions(lockstep=True)
    lock, summary = timed_run(lambda cb: run_mavlink(s, "cooperative", args.seed, m, opts, cb), m)
    same = filecmp.cmp(d / "run.csv", m / "run.csv", shallow=False)
    alive = summary["final"]["alive"]
    ratio = lock["step_median_s"] / direct["step_median_s"]
    print(f"\ndirect run: {direct['step_median_s']:.3f} s per step (median; "
          f"{direct['step_min_s']:.3f}-{direct['step_max_s']:.3f}), {direct['total_s']:.1f} s in all")
    print(f"lockstep MAVLink run: {lock['step_median_s']:.3f} s per step (median; "
          f"{lock['step_min_s']:.3f}-{lock['step_max_s']:.3f}, mean {lock['step_mean_s']:.3f}) "
          f"over {lock['steps']} steps")
    print(f"  setup (heartbeats, streams, GUIDED, arming, takeoff, start cells): {lock['setup_s']:.1f} s; "
          f"search {lock['search_s']:.1f} s; end (RTL, files) {lock['end_s']:.1f} s; "
          f"total {lock['total_s']:.1f} s")
    print(f"  ratio lockstep / direct, per step (medians): {ratio:.1f}x")
    print(f"  link: {summary['link']['received']} messages received, {summary['link']['sent']} sent; "
          f"{alive} of {s.search.N} vehicles alive at the end")
    print(f"run.csv identical: {same}")

    result = {
        "scenario": {"N": s.search.N, "Lx": s.search.Lx, "Ly": s.search.Ly, "targets": s.world.targets, "M": s.world.M,
                     "T_f": s.search.T_f, "seed": args.seed, "strategy": "cooperative"},
        "tables_s": tables, "direct": direct, "lockstep": lock, "ratio_per_step": ratio,
        "run_csv_identical": same, "link": summary["link"], "alive": alive,
    }
    if not args.no_profile:
        p = tmp / "profiled"
        with ThreadProfiles() as tp:
            t0 = time.perf_counter()
            ps = run_mavlink(s, "cooperative", args.seed, p, LoopOptions(lockstep=True))
            wall = time.perf_counter() - t0
        same_p = filecmp.cmp(d / "run.csv", p / "run.csv", shallow=False)
        prof = where_time_goes(tp.stats(), args.top)
        totals = tp.thread_totals()
        print(f"\nprofiled MAVLink run: {wall:.1f} s wall (unprofiled {lock['total_s']:.1f} s); "
              f"run.csv identical: {same_p}; error: {ps['error']}")
        print_profile(prof, totals)
        result["profile"] = {"wall_s": wall, "threads_s": totals, **prof,
                             "run_csv_identical": same_p}
        same &= same_p
    if args.json:
        Path(args.json).write_text(json.dumps(result, indent=2) + "\n")
        print(f"\nwrote {args.json}")
    return 0 if same else 1


if __name__ == "__main__":
    sys.exit(main())
