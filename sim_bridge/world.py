"""The ground truth of a run: where the targets and threats are, and what they do.

Sensor and threat models turn a uniform draw into a reading or a kill, so that any runner
(direct, or over MAVLink) that feeds them the run's streams gets the same outcomes.
"""

from __future__ import annotations

from dataclasses import dataclass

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


def world_draws(scenario: Scenario, seed: int, run: int) -> tuple[np.ndarray, np.ndarray]:
    """Sensor and threat uniforms of one run, each ``(T_f, N)`` (step-major)."""
    shape = (scenario.search.T_f, scenario.search.N)
    return stream(seed, run, "sensor").random(shape), stream(seed, run, "threat").random(shape)


@dataclass(frozen=True)
class Outcomes:
    """What the world decides, one UAV and one step (k = 1, 2, ...) at a time: the reading
    of the cell it is over, and whether the threats destroy it there. The runners over
    MAVLink ask this as each vehicle reaches its cell; the draws are the direct run's,
    plus one extra step (the survivors' last scan after T_f)."""

    world: World
    sensor: SensorModel
    u_sensor: np.ndarray  # (T_f + 1, N)
    u_threat: np.ndarray

    @classmethod
    def draw(cls, scenario: Scenario, world: World, seed: int, run: int = 0) -> Outcomes:
        s = scenario.search
        shape = (s.T_f + 1, s.N)
        return cls(world, SensorModel(s.pc, s.pf),
                   stream(seed, run, "sensor").random(shape), stream(seed, run, "threat").random(shape))

    def reading(self, k: int, i: int, cell: int) -> bool:
        return bool(self.sensor.read(self.world.target_mask[cell], self.u_sensor[k - 1, i]))

    def shot(self, k: int, i: int, cell: int) -> bool:
        return bool(self.u_threat[k - 1, i] < self.world.threat[cell])
