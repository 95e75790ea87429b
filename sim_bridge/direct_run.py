"""The direct runner: world and planner stepped together in memory, no MAVLink.

Many runs advance at once (a run axis on every array), so a Monte Carlo experiment costs
a few hundred numpy calls per step whatever the number of runs. Run ``r`` of seed ``S``
is the same whether it is computed alone or in a batch.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np

from mission_ctrl.search.fleet import Fleet
from mission_ctrl.search.grid import make_grid
from mission_ctrl.search.seeding import tie_keys
from mission_ctrl.search.session import SearchSession

from .radio import read_variant
from .scenario import Scenario
from .world import SimWorld, World, world_draws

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
    # under the networked model (None with perfect communication): mean U of the live
    # UAVs' own maps, and the messages of each step
    local_uncertainty: np.ndarray | None = None
    messages_sent: np.ndarray | None = None
    messages_delivered: np.ndarray | None = None

    def final(self) -> dict[str, np.ndarray]:
        return {m: getattr(self, m)[:, -1] for m in METRICS}

    @classmethod
    def concat(cls, parts: list[RunMetrics]) -> RunMetrics:
        """The runs of several parts, in order."""
        if len(parts) == 1:
            return parts[0]
        fields = [f for f in ("paths", *METRICS, "local_uncertainty", "messages_sent",
                              "messages_delivered") if getattr(parts[0], f) is not None]
        return cls(runs=np.concatenate([p.runs for p in parts]),
                   **{f: np.concatenate([getattr(p, f) for p in parts]) for f in fields})


class DirectRun:
    """R runs of one strategy stepped together; :meth:`step` advances one time step.

    A scheduler of the batched search session over the world contract: decide, move,
    scan (the world's readings), lose (the world's kills), next step."""

    def __init__(self, scenario: Scenario, strategy: str, runs: Sequence[int],
                 seed: int | None = None) -> None:
        self.scenario, s = scenario, scenario.search
        self.seed = scenario.experiment.seed if seed is None else seed
        self.world = SimWorld(scenario, self.seed, runs)
        self.runs, self.worlds = self.world.runs, self.world.worlds
        self.grid = make_grid(s.Lx, s.Ly)
        self.session = SearchSession(
            self.grid, read_variant(strategy).params(s), self.world.threat, s.N,
            s.p0, s.confirm
        )
        self.keys = np.stack([tie_keys(self.seed, int(r), s.T_f, s.N) for r in self.runs])
        self.scans: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None  # (runs, cells, readings)

    @property
    def t(self) -> int:
        return self.session.t

    def metrics(self) -> dict[str, np.ndarray]:
        return self.session.metrics(self.world.targets_at(self.session.t))

    def step(self) -> None:
        ses, t = self.session, self.session.t
        ses.decide(self.keys[:, t])
        cells = ses.advance()  # (R, N) the cells just entered
        alive = ses.alive
        readings, killed = self.world.on_arrivals(t + 1, cells)
        r, i = np.nonzero(alive)  # run-major, UAV order within a run
        self.scans = (r, cells[r, i], readings[r, i])  # this step's scans, for analyses
        ses.report_scans(r, i, *self.scans[1:])
        ses.report_loss(alive & killed)
        ses.end_step()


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
    params = read_variant(strategy).params(s)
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
