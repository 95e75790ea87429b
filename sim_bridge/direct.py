"""The direct runner: world and planner stepped together in memory, no MAVLink.

Many runs advance at once (a run axis on every array), so a Monte Carlo experiment costs
a few hundred numpy calls per step whatever the number of runs. Run ``r`` of seed ``S``
is the same whether it is computed alone or in a batch.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Sequence

import numpy as np

from mission_ctrl.scenario import Scenario
from mission_ctrl.search.fleet import Fleet
from mission_ctrl.search.grid import make_grid
from mission_ctrl.search.maps import SearchMaps, uncertainty
from mission_ctrl.search.planner import decide
from mission_ctrl.search.seeding import tie_keys

from .world import SensorModel, World, world_draws

METRICS = ("found", "true", "false", "uncertainty", "alive")


@dataclass
class RunMetrics:
    """Per-step metrics of R runs, each ``(R, T_f + 1)`` for t = 0..T_f."""

    runs: np.ndarray  # (R,) run indices
    found: np.ndarray  # cells with zeta = 1
    true: np.ndarray  # confirmed cells that hold a target
    false: np.ndarray  # confirmed cells that do not
    uncertainty: np.ndarray  # U(t), eq. 28
    alive: np.ndarray  # UAVs alive
    paths: np.ndarray | None = None  # (R, T_f + 1, N) state of each UAV, if recorded

    def final(self) -> dict[str, np.ndarray]:
        return {m: getattr(self, m)[:, -1] for m in METRICS}


def run_batch(
    scenario: Scenario,
    strategy: str,
    runs: Sequence[int],
    seed: int | None = None,
    record_paths: bool = False,
    on_step: Callable[[int], None] | None = None,
) -> RunMetrics:
    """Run ``strategy`` on the given run indices of ``seed`` (default: the scenario's)."""
    s = scenario
    seed = s.seed if seed is None else seed
    runs = np.asarray(list(runs), dtype=np.int64)
    R, N, T_f, C = len(runs), s.N, s.T_f, s.Lx * s.Ly
    grid = make_grid(s.Lx, s.Ly)
    params = s.strategy_params(strategy)
    sensor = SensorModel(s.pc, s.pf)

    worlds = [World.draw(s, seed, int(r)) for r in runs]
    is_target = np.stack([w.target_mask for w in worlds])  # (R, C)
    maps = SearchMaps.initial(np.stack([w.threat for w in worlds]), s.p0, 0.0, s.theta)
    draws = [world_draws(s, seed, int(r)) for r in runs]
    u_sensor = np.stack([d[0] for d in draws])  # (R, T_f, N)
    u_threat = np.stack([d[1] for d in draws])
    keys = np.stack([tie_keys(seed, int(r), T_f, N) for r in runs])  # (R, T_f, N, 3)
    fleet = Fleet.start(grid, N, R)

    out = {m: np.zeros((R, T_f + 1)) for m in METRICS}
    paths = np.zeros((R, T_f + 1, N), dtype=np.int64) if record_paths else None
    rr = np.arange(R)

    def record(t: int) -> None:
        zeta = maps.confirmed
        out["found"][:, t] = zeta.sum(axis=1)
        out["true"][:, t] = (zeta & is_target).sum(axis=1)
        out["false"][:, t] = (zeta & ~is_target).sum(axis=1)
        out["uncertainty"][:, t] = uncertainty(maps.certainty)
        out["alive"][:, t] = fleet.alive.sum(axis=1)
        if paths is not None:
            paths[:, t] = fleet.current

    record(0)
    for t in range(T_f):
        decided = decide(grid, params, maps, fleet.committed, fleet.alive, t, keys[:, t])
        fleet.advance(decided)
        cells = grid.cell_of[fleet.current]  # (R, N) the cells just entered
        for i in range(N):  # scans of one cell are applied one after another
            live = np.flatnonzero(fleet.alive[:, i])
            c = cells[live, i]
            b = sensor.read(is_target[live, c], u_sensor[live, t, i])
            maps.apply_scan(live, c, b, s.pc, s.pf, s.theta, s.confirm)
        killed = fleet.alive & (u_threat[:, t] < maps.threat[rr[:, None], cells])
        fleet.alive &= ~killed
        record(t + 1)
        if on_step is not None:
            on_step(t + 1)
    return RunMetrics(runs=runs, paths=paths, **out)


def run_reference(
    scenario: Scenario, strategy: str, run: int, seed: int | None = None
) -> RunMetrics:
    """One run with the straightforward planner and plain loops (the test oracle)."""
    from mission_ctrl.search.maps import bayes_update, certainty_update
    from mission_ctrl.search.reference import reference_decide

    s = scenario
    seed = s.seed if seed is None else seed
    N, T_f = s.N, s.T_f
    grid = make_grid(s.Lx, s.Ly)
    params = s.strategy_params(strategy)
    world = World.draw(s, seed, run)
    is_target = world.target_mask
    K = world.threat
    u_sensor, u_threat = world_draws(s, seed, run)
    keys = tie_keys(seed, run, T_f, N)
    C = s.Lx * s.Ly
    P = np.full(C, s.p0)
    chi = np.zeros(C)
    zeta = np.full(C, s.p0 >= s.theta)
    fleet = Fleet.start(grid, N, 1)
    current, committed, alive = fleet.current[0], fleet.committed[0], fleet.alive[0]
    out = {m: np.zeros((1, T_f + 1)) for m in METRICS}
    paths = np.zeros((1, T_f + 1, N), dtype=np.int64)

    def record(t: int) -> None:
        out["found"][0, t] = zeta.sum()
        out["true"][0, t] = (zeta & is_target).sum()
        out["false"][0, t] = (zeta & ~is_target).sum()
        out["uncertainty"][0, t] = (1 - chi).sum() / C
        out["alive"][0, t] = alive.sum()
        paths[0, t] = current

    record(0)
    for t in range(T_f):
        nxt = reference_decide(grid, params, P, chi, zeta, K, committed, alive, t, keys[t])
        for i in range(N):
            if not alive[i]:
                continue
            current[i], committed[i] = committed[i], nxt[i]
        for i in range(N):
            if not alive[i]:
                continue
            c = int(grid.cell_of[current[i]])
            u = u_sensor[t, i]
            b = u < (s.pc if is_target[c] else s.pf)
            P[c] = float(bayes_update(np.array(P[c]), np.array(b), s.pc, s.pf))
            chi[c] = float(certainty_update(np.array(chi[c])))
            if s.confirm == "sticky":
                zeta[c] = zeta[c] or P[c] >= s.theta
            else:
                zeta[c] = P[c] >= s.theta
        for i in range(N):
            if alive[i] and u_threat[t, i] < K[grid.cell_of[current[i]]]:
                alive[i] = False
        record(t + 1)
    return RunMetrics(runs=np.array([run]), paths=paths, **out)
