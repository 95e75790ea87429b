"""The ground truth of a run: where the targets and threats are, and what they do.

Sensor and threat models turn a uniform draw into a reading or a kill, so that any runner
(direct, or over MAVLink) that feeds them the run's streams gets the same outcomes.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np

from mission_ctrl.search.maps import threat_map
from mission_ctrl.search.seeding import stream

from .scenario import Scenario


def _distinct_cells(rng: np.random.Generator, n_cells: int, k: int) -> np.ndarray:
    """k distinct cells uniformly at random (argsort of uniforms: stable across numpy)."""
    return np.sort(np.argsort(rng.random(n_cells), kind="stable")[:k])


@dataclass(frozen=True)
class SensorModel:
    """Detection rate pc and false-alarm rate pf (eqs. 5-6)."""

    pc: float
    pf: float

    def read(self, is_target: np.ndarray, u: np.ndarray) -> np.ndarray:
        """Reading b = 1 with probability pc on a target cell, pf elsewhere."""
        return u < np.where(is_target, self.pc, self.pf)


@dataclass(frozen=True)
class ThreatModel:
    """Kill chance k per cell (eq. 3); one draw per UAV per step."""

    k: np.ndarray  # (..., C)

    def kills(self, k_here: np.ndarray, u: np.ndarray) -> np.ndarray:
        return u < k_here


@dataclass(frozen=True)
class World:
    """Targets and threats of one run, drawn from the run's ``world`` stream."""

    Lx: int
    Ly: int
    targets: np.ndarray  # cell indices, sorted
    threats: np.ndarray  # cell indices, sorted
    threat: np.ndarray  # k per cell, eq. 3

    @classmethod
    def draw(cls, scenario: Scenario, seed: int, run: int) -> World:
        Lx, Ly, w = scenario.search.Lx, scenario.search.Ly, scenario.world
        rng = stream(seed, run, "world")
        targets = _distinct_cells(rng, Lx * Ly, w.targets)
        threats = _distinct_cells(rng, Lx * Ly, w.M)
        k = threat_map(Lx, Ly, threats, w.pkill, w.phi, w.attack_metric)
        return cls(Lx=Lx, Ly=Ly, targets=targets, threats=threats, threat=k)

    @property
    def target_mask(self) -> np.ndarray:
        m = np.zeros(self.Lx * self.Ly, dtype=bool)
        m[self.targets] = True
        return m


def world_draws(scenario: Scenario, seed: int, run: int, steps: int | None = None
                ) -> tuple[np.ndarray, np.ndarray]:
    """Sensor and threat uniforms of one run, each ``(steps, N)`` (step-major; default
    ``T_f`` steps). A longer draw begins with the same values."""
    shape = (scenario.search.T_f if steps is None else steps, scenario.search.N)
    return stream(seed, run, "sensor").random(shape), stream(seed, run, "threat").random(shape)


class SimWorld:
    """The world contract, one for every runner: what happens when a vehicle arrives.

    R runs of a scenario (run indices ``runs`` of ``seed``): their truth (targets,
    threats, the threat map) and their sensor and threat draws. At its k-th arrival
    (step k = 1, 2, ...) a vehicle scans the cell it is over and the threats then act on
    it there: :meth:`on_arrival` for one vehicle (the runners over MAVLink ask as each
    vehicle reaches its cell), :meth:`on_arrivals` for every vehicle of every run at once
    (the direct runner). The draws go one step past T_f: the survivors' last scan.
    """

    def __init__(self, scenario: Scenario, seed: int, runs: Sequence[int] = (0,)) -> None:
        s = scenario.search
        self.runs = np.asarray(list(runs), dtype=np.int64)
        self.worlds = [World.draw(scenario, seed, int(r)) for r in self.runs]
        self.sensor = SensorModel(s.pc, s.pf)
        self._targets = np.stack([w.target_mask for w in self.worlds])  # (R, C)
        self.threat = np.stack([w.threat for w in self.worlds])  # (R, C), eq. 3
        draws = [world_draws(scenario, seed, int(r), s.T_f + 1) for r in self.runs]
        self.u_sensor = np.stack([d[0] for d in draws])  # (R, T_f + 1, N)
        self.u_threat = np.stack([d[1] for d in draws])

    def targets_at(self, step: int) -> np.ndarray:
        """``(R, C)``: which cells hold a target at step ``step`` (0: the start), the truth
        every runner scores against, draws readings from and shows. This world's targets
        stay put, so every step gives the same mask; a world whose targets move answers
        here per step, and nothing else holds a mask of its own."""
        return self._targets

    def on_arrival(self, vehicle: int, cell: int, step: int, run: int = 0) -> tuple[bool, bool]:
        """(reading, killed) of ``vehicle`` over ``cell`` at step ``step``."""
        reading = self.sensor.read(self.targets_at(step)[run, cell],
                                   self.u_sensor[run, step - 1, vehicle])
        killed = self.u_threat[run, step - 1, vehicle] < self.threat[run, cell]
        return bool(reading), bool(killed)

    def on_arrivals(self, step: int, cells: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(readings, killed), each ``(R, N)``, of every vehicle over ``cells`` ``(R, N)``."""
        readings = self.sensor.read(np.take_along_axis(self.targets_at(step), cells, axis=1),
                                    self.u_sensor[:, step - 1])
        killed = self.u_threat[:, step - 1] < np.take_along_axis(self.threat, cells, axis=1)
        return readings, killed
