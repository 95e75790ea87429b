"""The coordinated strategy's speed, on one core: the paper experiment and a large team.

    python benchmarks/bench_coordinated.py [--repeats 5] [--steps 12] [--json FILE]

Measured in one process pinned to one core, in the same run:
- the paper experiment with ``coordinated`` alone (50 runs x 250 steps, direct runner),
  cold (first in the process, survival tables included) and warm (median of the
  repeats), and ``cooperative`` alone as the baseline of the ratio;
- 100 UAVs on 200x200 (the paper's densities of targets and threats, one run), with
  shared maps and under a radio of range 10: after 3 warm-up steps, the median of
  ``--steps`` whole steps (decision, scans, kills; messages under the radio), and the
  build of the survival table (once per threat map) apart;
- the straightforward planner (:mod:`mission_ctrl.search.coordinated_reference`) on one
  step of the paper preset, against the vectorised one on the same step.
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

from mission_ctrl.search.coordinated_reference import reference_coordinated  # noqa: E402
from mission_ctrl.search.strategies import coordinated as co  # noqa: E402
from sim_bridge.run_batch import make_run  # noqa: E402
from sim_bridge.direct_run import DirectRun  # noqa: E402
from sim_bridge.experiment import run_strategy  # noqa: E402
from sim_bridge.scenario import from_dict, preset  # noqa: E402


def experiment(strategy: str) -> float:
    s = preset("paper")
    t0 = time.perf_counter()
    run_strategy(s, strategy)
    return time.perf_counter() - t0


def large_team(steps: int, radio: dict | None = None) -> dict:
    s = from_dict({"Lx": 200, "Ly": 200, "N": 100, "targets": 2000, "M": 500, "T_f": steps + 4,
                   **(radio or {})}, preset("paper"))
    run = make_run(s, "coordinated", [0])
    t0 = time.perf_counter()
    co.survival(run.grid, run.session.maps.threat)
    build = time.perf_counter() - t0
    for _ in range(3):
        run.step()
    times = []
    for _ in range(steps):
        a = time.perf_counter()
        run.step()
        times.append(time.perf_counter() - a)
    return {"survival_table_s": build, "step_ms": 1e3 * statistics.median(times),
            "step_ms_range": [1e3 * min(times), 1e3 * max(times)],
            "alive": int(run.session.fleet.alive.sum())}


def one_step_against_reference() -> dict:
    run = DirectRun(preset("paper"), "coordinated", [0])
    for _ in range(20):
        run.step()
    ses, t = run.session, run.session.t
    m, f, keys = ses.maps, ses.fleet, run.keys[:, t]
    a = time.perf_counter()
    ours = co.coordinated_decide(ses.grid, ses.params, m, f.committed, f.alive, t, keys)
    b = time.perf_counter()
    ref = reference_coordinated(ses.grid, ses.params, m.target_probability[0], m.certainty[0],
                                m.confirmed[0], m.threat[0], f.committed[0], f.alive[0], t, keys[0])
    c = time.perf_counter()
    return {"vectorised_ms": 1e3 * (b - a), "straightforward_ms": 1e3 * (c - b),
            "agree": ours[0].tolist() == ref}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--steps", type=int, default=12)
    ap.add_argument("--json", metavar="FILE", help="also write the figures as JSON")
    args = ap.parse_args()
    one_core.pin()
    cold = experiment("coordinated")
    warm = [(experiment("coordinated"), experiment("cooperative")) for _ in range(args.repeats)]
    ours = statistics.median(w[0] for w in warm)
    base = statistics.median(w[1] for w in warm)
    res = {
        "machine": f"{platform.machine()}, {platform.python_implementation()} "
        f"{platform.python_version()}, numpy {np.__version__}, 1 core",
        "paper_coordinated_cold_s": cold,
        "paper_coordinated_warm_median_s": ours,
        "paper_cooperative_warm_median_s": base,
        "ratio_to_cooperative": ours / base,
        "team_100_on_200x200": large_team(args.steps),
        "team_100_on_200x200_comm_range_10": large_team(args.steps, {"comm_range": 10}),
        "one_step_paper": one_step_against_reference(),
        "repeats": args.repeats,
    }
    big, one = res["team_100_on_200x200"], res["one_step_paper"]
    net = res["team_100_on_200x200_comm_range_10"]
    print(f"machine: {res['machine']}")
    print(f"paper experiment, coordinated (50 runs x 250 steps): cold {cold:.3f} s, "
          f"warm median {ours:.3f} s ({ours / base:.2f}x cooperative's {base:.3f} s)")
    print(f"100 UAVs on 200x200: {big['step_ms']:.1f} ms per step (median of {args.steps}; "
          f"{big['step_ms_range'][0]:.1f}-{big['step_ms_range'][1]:.1f}), survival table "
          f"{big['survival_table_s']:.2f} s once")
    print(f"the same with comm_range = 10 (each UAV's own maps): {net['step_ms']:.1f} ms per step "
          f"({net['step_ms_range'][0]:.1f}-{net['step_ms_range'][1]:.1f})")
    print(f"one paper step: vectorised {one['vectorised_ms']:.2f} ms, straightforward "
          f"{one['straightforward_ms']:.0f} ms ({one['straightforward_ms'] / one['vectorised_ms']:.0f}x), "
          f"agree: {one['agree']}")
    if args.json:
        with open(args.json, "w") as f:
            json.dump(res, f, indent=2)
    return 0


if __name__ == "__main__":
    sys.exit(main())
