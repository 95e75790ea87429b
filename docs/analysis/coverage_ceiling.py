"""How low U can go with the team kept alive: the cells a UAV can scan without entering
an attack region, on the paper preset, whatever the planner.

    python docs/analysis/coverage_ceiling.py [--runs 200] [--seed 1]

A cell counts as safely scannable when some state in it is reached from a start state
by moves that enter attack regions only on the way out of the start (a UAV may start
inside one; the first move is forced), and from which the UAV can keep flying for
:data:`~mission_ctrl.search.coordinated.SURVIVAL_STEPS` moves without entering one (the
safe part of the viability kernel). Every other cell keeps certainty 0 unless a UAV
risks a draw of the threat. Prints the share of such cells and the U that a team would
leave if every UAV lived through the mission and spread its N * T_f scans evenly over
them (a bound no planner that keeps out of the attack regions can beat), and how many
targets lie in them (the most such a planner can confirm).
"""

from __future__ import annotations

import argparse

import numpy as np

from mission_ctrl.search.coordinated import survival_of
from mission_ctrl.search.fleet import start_states
from mission_ctrl.search.grid import make_grid
from sim_bridge import scenario as sc
from sim_bridge.world import SimWorld


def scannable(grid, K: np.ndarray, starts: np.ndarray) -> np.ndarray:
    """Cells ``(C,)`` bool: reached as described above."""
    safe_cell = np.append(K == 0, False)
    kernel = (survival_of(grid, K)[:-1] > 0.999) & safe_cell[grid.cell_of[:-1]]
    seen_out = np.zeros(grid.n_states, bool)  # reached, since the first safe cell
    seen_in = np.zeros(grid.n_states, bool)  # reached, still on the way out of the start
    frontier = [(int(s), False) for s in starts]
    while frontier:
        nxt = []
        for s, out in frontier:
            for m in range(3):
                n = int(grid.succ[s, m])
                if n == grid.sentinel:
                    continue
                now_out = out or bool(safe_cell[grid.cell_of[n]])
                if now_out and not kernel[n]:
                    continue  # a safe UAV never enters a trap once out
                seen = seen_out if now_out else seen_in
                if not seen[n]:
                    seen[n] = True
                    nxt.append((n, now_out))
        frontier = nxt
    return np.bincount(grid.cell_of[:-1][seen_out], minlength=grid.n_cells) > 0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=200)
    ap.add_argument("--seed", type=int, default=1)
    a = ap.parse_args()
    s = sc.preset("paper")
    q = s.search
    grid = make_grid(q.Lx, q.Ly)
    world = SimWorld(s, a.seed, range(a.runs))
    starts = start_states(grid, q.N)
    share, bound, threat, targets = [], [], [], []
    for K, is_target in zip(world.threat, world.is_target):
        ok = scannable(grid, K, starts)
        targets.append((is_target & ok).sum())
        n = q.N * q.T_f / ok.sum()  # scans per scannable cell, spread evenly
        lo, hi = np.floor(n), np.floor(n) + 1
        frac_hi = n - lo  # a mix of lo and lo + 1 scans, each cell halving per scan
        resid = (1 - frac_hi) * 0.5 ** lo + frac_hi * 0.5 ** hi
        share.append(ok.mean())
        threat.append((K > 0).mean())
        bound.append(((~ok).sum() + ok.sum() * resid) / grid.n_cells)
    print(f"paper preset, {a.runs} runs, seed {a.seed}:")
    print(f"  area in attack regions        {np.mean(threat):.3f}")
    print(f"  safely scannable cells        {np.mean(share):.3f} (min {np.min(share):.3f}, max {np.max(share):.3f})")
    print(f"  targets in them               {np.mean(targets):.2f} of {s.world.targets}")
    print(f"  U with every UAV alive and its scans spread evenly over them: "
          f"mean {np.mean(bound):.4f} (runs below 0.32: {np.mean(np.array(bound) <= 0.32):.0%})")


if __name__ == "__main__":
    main()
