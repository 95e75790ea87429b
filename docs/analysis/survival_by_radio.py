"""Why UAVs survive more with a poor radio: where and when they die, shared maps or own.

    python docs/analysis/survival_by_radio.py [--runs 50]

The paper preset, cooperative, the same paired runs with shared maps, comm_range = 4 and
each UAV alone (comm_range = 0, comm_loss = 1). Prints, per radio: UAVs alive at a few
steps; the unexplored share (mean 1 - chi) of threat cells and of safe cells in the live
UAVs' own maps; the share of live UAVs inside a threat region, by block of steps.
"""

from __future__ import annotations

import argparse

import numpy as np

from script import run
from sim_bridge import scenario as sc
from sim_bridge.run_batch import make_run

RADIOS = {"shared": [], "comm_range=4": ["comm_range=4"],
          "alone": ["comm_range=0", "comm_loss=1"]}
BLOCKS = ((0, 50), (50, 100), (100, 150), (150, 200), (200, 250))


def measure(sets: list[str], runs: int) -> dict[str, np.ndarray]:
    s = sc.apply_sets(sc.preset("paper"), [*sets, f"runs={runs}"])
    run = make_run(s, "cooperative", range(runs))
    threat = run.world.threat > 0  # (R, cells)
    out: dict[str, list] = {"alive": [], "threat": [], "safe": [], "inside": []}
    for _ in range(s.search.T_f):
        run.step()
        alive = run.session.alive
        kn = getattr(run, "knowledge", None)
        chi = (run.session.maps.certainty[:, None] if kn is None
               else kn.maps.certainty.reshape(runs, s.search.N, -1))
        unexplored = 1 - chi
        live = np.broadcast_to(alive[..., None] if kn is not None else alive.any(1)[:, None, None],
                               unexplored.shape[:2] + (1,))[..., 0]
        for name, mask in (("threat", threat), ("safe", ~threat)):
            share = (unexplored * mask[:, None]).sum(-1) / mask[:, None].sum(-1)
            out[name].append(share[live].mean() if live.any() else np.nan)
        inside = np.take_along_axis(threat, run.session.cells(), 1) & alive
        out["alive"].append(alive.sum(1).mean())
        out["inside"].append(inside.sum() / max(alive.sum(), 1))
    return {k: np.array(v) for k, v in out.items()}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=50)
    runs = ap.parse_args().runs
    for name, sets in RADIOS.items():
        m = measure(sets, runs)
        print(f"{name}: alive at t = 50, 100, 150, 200, 250:",
              " ".join(f"{m['alive'][t - 1]:.2f}" for t in (50, 100, 150, 200, 250)))
        print("  unexplored, threat cells / safe cells, at t = 50, 150, 250:",
              " ".join(f"{m['threat'][t - 1]:.2f}/{m['safe'][t - 1]:.2f}" for t in (50, 150, 250)))
        print("  live UAVs inside a threat region, by 50 steps:",
              " ".join(f"{m['inside'][a:b].mean():.3f}" for a, b in BLOCKS))


if __name__ == "__main__":
    run(main, __file__)
