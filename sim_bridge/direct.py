"""The direct runner: world and planner stepped together in memory, no MAVLink.

Many runs advance at once (a run axis on every array), so a Monte Carlo experiment costs
a few hundred numpy calls per step whatever the number of runs. Run ``r`` of seed ``S``
is the same whether it is computed alone or in a batch.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Sequence

import numpy as np

from mission_ctrl.search.fleet import Fleet
from mission_ctrl.search.grid import make_grid
from mission_ctrl.search.seeding import tie_keys
from mission_ctrl.search.session import SearchSession

from .scenario import Scenario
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


class DirectRun:
    """R runs of one strategy stepped together; :meth:`step` advances one time step."""

    def __init__(self, scenario: Scenario, strategy: str, runs: Sequence[int],
                 seed: int | None = None) -> None:
        self.scenario, s = scenario, scenario.search
        self.seed = scenario.experiment.seed if seed is None else seed
        self.runs = np.asarray(list(runs), dtype=np.int64)
        self.grid = make_grid(s.Lx, s.Ly)
        self.sensor = SensorModel(s.pc, s.pf)
        self.worlds = [World.draw(scenario, self.seed, int(r)) for r in self.runs]
        self.is_target = np.stack([w.target_mask for w in self.worlds])  # (R, C)
        threat = np.stack([w.threat for w in self.worlds])
        self.session = SearchSession(
            self.grid, s.strategy_params(strategy), threat, s.N, s.p0, s.confirm
        )
        draws = [world_draws(scenario, self.seed, int(r)) for r in self.runs]
        self.u_sensor = np.stack([d[0] for d in draws])  # (R, T_f, N)
        self.u_threat = np.stack([d[1] for d in draws])
        self.keys = np.stack([tie_keys(self.seed, int(r), s.T_f, s.N) for r in self.runs])

    @property
    def t(self) -> int:
        return self.session.t

    def metrics(self) -> dict[str, np.ndarray]:
        return self.session.metrics(self.is_target)

    def step(self) -> None:
        ses, t = self.session, self.session.t
        ses.decide(self.keys[:, t])
        cells = ses.advance()  # (R, N) the cells just entered
        alive = ses.fleet.alive
        run_of = np.broadcast_to(np.arange(cells.shape[0])[:, None], cells.shape)
        readings = self.sensor.read(np.take_along_axis(self.is_target, cells, axis=1), self.u_sensor[:, t])
        # scans of one cell are applied one after another, in UAV order: the k-th live UAV
        # in a cell of a run scans in round k, and each round is one vectorised update
        same = (cells[:, :, None] == cells[:, None, :]) & alive[:, None, :]
        rank = np.tril(same, k=-1).sum(axis=2)  # live UAVs before i in i's cell
        for k in range(int(rank[alive].max(initial=-1)) + 1):
            r, i = np.nonzero(alive & (rank == k))
            ses.maps.apply_scan(
                run_of[r, i], cells[r, i], readings[r, i], ses.params.pc, ses.params.pf,
                ses.params.theta, ses.confirm,
            )
        k_here = np.take_along_axis(ses.maps.threat, cells, axis=1)
        ses.lose(alive & (self.u_threat[:, t] < k_here))


def run_batch(
    scenario: Scenario,
    strategy: str,
    runs: Sequence[int],
    seed: int | None = None,
    record_paths: bool = False,
    on_step: Callable[[int], None] | None = None,
) -> RunMetrics:
    """Run ``strategy`` on the given run indices of ``seed`` (default: the scenario's)."""
    run = DirectRun(scenario, strategy, runs, seed)
    R, T_f, N = len(run.runs), scenario.search.T_f, scenario.search.N
    out = {m: np.zeros((R, T_f + 1)) for m in METRICS}
    paths = np.zeros((R, T_f + 1, N), dtype=np.int64) if record_paths else None

    def record(t: int) -> None:
        for m, v in run.metrics().items():
            out[m][:, t] = v
        if paths is not None:
            paths[:, t] = run.session.fleet.current

    record(0)
    for t in range(T_f):
        run.step()
        record(t + 1)
        if on_step is not None:
            on_step(t + 1)
    return RunMetrics(runs=run.runs, paths=paths, **out)


def run_reference(
    scenario: Scenario, strategy: str, run: int, seed: int | None = None
) -> RunMetrics:
    """One run with the straightforward planner and plain loops (the test oracle)."""
    from mission_ctrl.search.maps import bayes_update, certainty_update
    from mission_ctrl.search.reference import reference_decide

    s = scenario.search
    seed = scenario.experiment.seed if seed is None else seed
    N, T_f = s.N, s.T_f
    grid = make_grid(s.Lx, s.Ly)
    params = s.strategy_params(strategy)
    world = World.draw(scenario, seed, run)
    is_target = world.target_mask
    K = world.threat
    u_sensor, u_threat = world_draws(scenario, seed, run)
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
