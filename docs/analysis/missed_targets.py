"""Where a planner loses the targets it could have confirmed, on the paper preset.

    python docs/analysis/missed_targets.py [--strategy coordinated] [--runs 200] [--seed 5]

Only targets in cells that a UAV can scan without entering an attack region count
(:func:`coverage_ceiling.scannable`); the others cost a threat draw per scan. Each of
those that is not confirmed at t = T_f is:

- **never scanned**;
- **written off**: its p is so low that neither rho_f nor rho_f2 asks for another scan (it
  would need at least two detections more; with 20 targets in 400 cells a cell read that
  way holds a target at most 1 time in 60), so only the exploration reward brings a UAV
  back;
- **still open**: one detection more would have confirmed it or made it confirmable; these
  are the follow-ups that came too late, listed by the time of the cell's last scan.

It also gives how long after a detection that left a target's cell unconfirmed the cell
was scanned again, and, as bounds, what two rules reach **without kinematics**: every
step, the best cell anywhere is scanned (no turning radius, no travel), with as many
scans as the planner spent on those cells; best by the planner's own rewards, or the
most likely target first.
"""

from __future__ import annotations

import argparse
from collections import Counter

import numpy as np

from coverage_ceiling import scannable
from mission_ctrl.search.strategies.coordinated import cell_rewards, second_scan_reward
from mission_ctrl.search.fleet import start_states
from mission_ctrl.search.maps import bayes_update, certainty_update
from mission_ctrl.search.rewards import target_confirmation_reward
from script import run
from sim_bridge import scenario as sc
from sim_bridge.direct_run import DirectRun

LATE = (50, 100, 150, 200, 230)  # bucket edges of the last scan of an open target


def histories(d: DirectRun) -> dict[tuple[int, int], list[tuple[int, bool]]]:
    """Run ``d`` to the end: every (run, cell)'s scans as ``(t, detection)``, in order."""
    out: dict[tuple[int, int], list[tuple[int, bool]]] = {}
    for t in range(1, d.scenario.search.T_f + 1):
        d.step()
        r, c, b = d.scans
        for key in zip(r.tolist(), c.tolist(), b.tolist()):
            out.setdefault(key[:2], []).append((t, key[2]))
    return out


def posterior(readings: list[bool], p, p0: float) -> float:
    """p after ``readings`` from the prior ``p0`` (eq. 7 in turn)."""
    P = np.array(p0)
    for b in readings:
        P = bayes_update(P, np.array(b), p.pc, p.pf)
    return float(P)


def kind_of_miss(history: list[tuple[int, bool]], p, p0: float) -> str:
    """``never scanned``, ``written off`` or ``open`` (see the module's docstring)."""
    if not history:
        return "never scanned"
    P, no = np.array([posterior([b for _, b in history], p, p0)]), np.zeros(1, bool)
    wanted = target_confirmation_reward(P, no, p.pc, p.pf, p.beta, p.pi_t) + \
        second_scan_reward(P, no, p.pc, p.pf, p.beta, p.pi_t)
    return "open" if wanted[0] > 0 else "written off"


def follow_up_gaps(history: list[tuple[int, bool]], p, p0: float, T_f: int) -> list[int]:
    """Steps from each detection that left the cell unconfirmed to its next scan (to T_f + 1
    if none came)."""
    gaps, P = [], np.array(p0)
    for k, (t, b) in enumerate(history):
        P = bayes_update(P, np.array(b), p.pc, p.pf)
        if P >= p.theta:
            break
        if b:
            gaps.append((history[k + 1][0] if k + 1 < len(history) else T_f + 1) - t)
    return gaps


def without_kinematics(p, p0: float, n_cells: int, targets: int, scans: int,
                       rng: np.random.Generator, by: str = "g") -> tuple[int, int]:
    """True and false confirmations when each scan goes to the unconfirmed cell of the
    largest reward ``g`` anywhere (``by="g"``) or of the largest p (``by="p"``, the most
    likely target first), ties at random, ``scans`` times: bounds for routing."""
    is_target = np.zeros(n_cells, bool)
    is_target[rng.choice(n_cells, targets, replace=False)] = True
    P, chi = np.full(n_cells, p0), np.zeros(n_cells)
    zeta, safe = np.zeros(n_cells, bool), np.zeros(n_cells)
    for _ in range(scans):
        g = np.where(zeta, -np.inf, cell_rewards(P, chi, zeta, safe, p) if by == "g" else P)
        c = int(np.argmax(g + rng.random(n_cells) * 1e-9))
        b = rng.random() < (p.pc if is_target[c] else p.pf)
        P[c] = bayes_update(P[c], b, p.pc, p.pf)
        chi[c] = certainty_update(chi[c])
        zeta[c] |= P[c] >= p.theta
    return int((zeta & is_target).sum()), int((zeta & ~is_target).sum())


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--strategy", default="coordinated")
    ap.add_argument("--runs", type=int, default=200)
    ap.add_argument("--seed", type=int, default=5)
    a = ap.parse_args()
    s = sc.apply_sets(sc.preset("paper"), [f"runs={a.runs}", f"seed={a.seed}"])
    d = DirectRun(s, a.strategy, range(a.runs))
    p, p0, T_f = d.session.params, s.search.p0, s.search.T_f
    seen = histories(d)
    starts = start_states(d.grid, s.search.N)
    zeta = d.session.maps.confirmed
    kinds: Counter = Counter()
    late, gaps, bound, confirmed, in_reach = Counter(), [], [], 0, 0
    rng = np.random.default_rng(a.seed)
    for r in range(a.runs):
        ok = scannable(d.grid, d.world.threat[r], starts)
        targets = np.flatnonzero(d.is_target[r] & ok)
        in_reach += targets.size
        confirmed += int(zeta[r, targets].sum())
        for c in targets:
            h = seen.get((r, int(c)), [])
            gaps += follow_up_gaps(h, p, p0, T_f)
            if not zeta[r, c]:
                kinds[kind := kind_of_miss(h, p, p0)] += 1
                if kind == "open":
                    late[int(np.searchsorted(LATE, h[-1][0], side="right"))] += 1
        scans = sum(len(seen.get((r, int(c)), [])) for c in np.flatnonzero(ok))
        bound.append([without_kinematics(p, p0, int(ok.sum()), targets.size, scans, rng, by)
                      for by in ("g", "p")])
    R = a.runs
    print(f"paper preset, {a.strategy}, {R} runs, seed {a.seed}, t = {T_f}:")
    print(f"  targets in safely scannable cells  {in_reach / R:.2f}, confirmed {confirmed / R:.2f}"
          f" ({confirmed / in_reach:.1%})")
    for kind in ("never scanned", "written off", "open"):
        print(f"  missed, {kind:<14} {kinds[kind] / R:.3f} per run")
    edges = ("0",) + tuple(map(str, LATE)) + (str(T_f),)
    print("  open ones by their last scan: " + ", ".join(
        f"t {edges[i]}-{edges[i + 1]}: {late[i] / R:.3f}" for i in range(len(edges) - 1)))
    g = np.array(gaps)
    print(f"  next scan after a detection that left a target unconfirmed: median {np.median(g):.0f}"
          f" steps, 75% within {np.percentile(g, 75):.0f}, 90% within {np.percentile(g, 90):.0f}")
    for (t_b, f_b), rule in zip(np.mean(bound, axis=0), ("the same rewards", "the largest p")):
        print(f"  without kinematics, as many scans, by {rule}: {t_b:.2f} true "
              f"({t_b * R / in_reach:.1%}), {f_b:.2f} false")


if __name__ == "__main__":
    run(main, __file__)
