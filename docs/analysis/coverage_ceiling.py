"""How low U can go with the team kept alive: the cells a UAV can scan without entering
an attack region, on the paper preset, whatever the planner.

    python docs/analysis/coverage_ceiling.py [--runs 200] [--seed 1]

A cell counts as safely scannable when some state in it is reached from a start state
by moves that enter attack regions only on the way out of the start (a UAV may start
inside one; the first move is forced), and from which the UAV can keep flying for
:data:`~mission_ctrl.search.strategies.coordinated.SURVIVAL_STEPS` moves without entering
one (the safe part of the viability kernel). Every other cell keeps certainty 0 unless a UAV
risks a draw of the threat. Prints the share of such cells and the U that a team would
leave if every UAV lived through the mission and spread its N * T_f scans evenly over
them (a bound no planner that keeps out of the attack regions can beat), and how many
targets lie in them (the most such a planner can confirm).

Then the same bound with the losses that cannot be avoided, and with the risks a team
that keeps 4 of 5 UAVs alive on average can take:

- a UAV that starts inside a region is lost within SURVIVAL_STEPS + 1 moves with at least
  the chance that its safest way out costs (1 - its survival, from the survival table),
  and then scans for no more than that many steps;
- every scan of a cell inside a region is a draw of at least pkill, so such a team scans
  inside the regions at most 1 / pkill times per run on average (the ways out included),
  and each of those scans lowers U by at most 1 / (2 cells), a first scan's worth.

The mean U is then at least the mean of the spread bound with those losses, minus
1 / (2 pkill cells). (U is convex in the scans, so an even spread of the expected scans
is the best case.) Not counted: the cells that only a trap reaches (about 10 a run). A
UAV that scans them must then enter a region, so that draws on the same budget, but it
may scan a few of them before it does. The bound also takes every UAV to keep a way
clear of the regions to the end, as one that must fly home does: a UAV caught in a trap
at t = T_f is still counted alive, so in the last SURVIVAL_STEPS steps a team could scan
such cells for nothing that the metrics see.
"""

from __future__ import annotations

import argparse

import numpy as np

from mission_ctrl.search.strategies.coordinated import SURVIVAL_STEPS, survival_of
from mission_ctrl.search.fleet import start_states
from mission_ctrl.search.grid import make_grid
from script import run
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


def least_losses(grid, K: np.ndarray, starts: np.ndarray) -> float:
    """The expected UAVs lost on the way out of their starts by the safest flight: after
    the forced first move, one draw in its cell and the best survival from there."""
    S = survival_of(grid, K)
    lost = 0.0
    for s in starts:
        s1 = int(grid.succ[s, grid.first_move(int(s))])
        lost += 1.0 - (1.0 - K[grid.cell_of[s1]]) * S[s1]
    return lost


def spread(n_scans: float, n_ok: int, n_cells: int) -> float:
    """U when ``n_scans`` are spread evenly over ``n_ok`` cells and the others are never
    scanned (each scan halves a cell's 1 - chi, eq. 4)."""
    n = n_scans / n_ok
    lo = np.floor(n)
    frac_hi = n - lo  # a mix of lo and lo + 1 scans
    resid = (1 - frac_hi) * 0.5 ** lo + frac_hi * 0.5 ** (lo + 1)
    return ((n_cells - n_ok) + n_ok * resid) / n_cells


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=200)
    ap.add_argument("--seed", type=int, default=1)
    a = ap.parse_args()
    s = sc.apply_sets(sc.preset("paper"), [f"runs={a.runs}", f"seed={a.seed}"])
    q = s.search
    grid = make_grid(q.Lx, q.Ly)
    world = SimWorld(s, a.seed, range(a.runs))
    starts = start_states(grid, q.N)
    share, bound, threat, targets, losses, honest = [], [], [], [], [], []
    C = grid.n_cells
    for K, is_target in zip(world.threat, world.is_target):
        ok = scannable(grid, K, starts)
        targets.append((is_target & ok).sum())
        share.append(ok.mean())
        threat.append((K > 0).mean())
        bound.append(spread(q.N * q.T_f, int(ok.sum()), C))
        lost = least_losses(grid, K, starts)
        losses.append(lost)
        scans = q.N * q.T_f - lost * (q.T_f - SURVIVAL_STEPS - 1)
        honest.append(spread(scans, int(ok.sum()), C))
    inside = 1.0 / s.world.pkill  # scans inside the regions per run, at most, on average
    print(f"paper preset, {a.runs} runs, seed {a.seed}:")
    print(f"  area in attack regions        {np.mean(threat):.3f}")
    print(f"  safely scannable cells        {np.mean(share):.3f} (min {np.min(share):.3f}, max {np.max(share):.3f})")
    print(f"  targets in them               {np.mean(targets):.2f} of {s.world.targets}")
    print(f"  U with every UAV alive and its scans spread evenly over them: "
          f"mean {np.mean(bound):.4f} (runs below 0.32: {np.mean(np.array(bound) <= 0.32):.0%})")
    print(f"  least UAVs lost on the way out of a start inside a region: {np.mean(losses):.3f}")
    print(f"  U with those losses and the scans spread evenly: mean {np.mean(honest):.4f}")
    print(f"  keeping 4 of 5 alive on average allows at most {inside:.0f} scans inside the regions "
          f"per run, {inside * 0.5 / C:.4f} of U: mean U >= {np.mean(honest) - inside * 0.5 / C:.4f}"
          " (scans of cells only a trap reaches not counted)")


if __name__ == "__main__":
    run(main, __file__)
