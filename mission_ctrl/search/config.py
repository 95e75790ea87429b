"""What the planner needs to know: the grid, the team, the sensor, the rewards.

:class:`SearchConfig` is the planner's part of a scenario (keys named as in the paper, so
``--set T=4`` reads like it). A strategy spec (``cooperative:T=2:w_c=0``) is read by
:func:`~.strategies.spec.read_spec`; each strategy's parameters take their values from
these keys (:meth:`SearchConfig.strategy_params`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from ..config import ConfigError, check_probabilities, rule_broken
from .fleet import start_states
from .grid import Grid, GridError, make_grid
from .maps import CONFIRM_RULES
from .reach_tables import BAND
from .strategies import MAX_T, STRATEGIES, PlannerParams, Strategy, StrategyParams, read_spec

# the variant keys of the strategies known at import, each strategy's in its Params order
VARIANT_FIELDS = tuple(dict.fromkeys(k for s in STRATEGIES.values()
                                     for k in s.Params.variant_keys()))
# Bounds on the size of a search, checked before anything is built. A grid of 10^6 cells
# (1000 x 1000) takes about 2 GB and a few minutes to build its reach tables; the
# benchmarks go to 500 x 500 with 500 UAVs. The longer side is at most MAX_ASPECT times the
# shorter, so the map of a run stays drawable and legible (hence each side <= 10,000).
MAX_CELLS = 1_000_000
MAX_ASPECT = 100
MAX_T_F = 100_000  # steps; the run keeps one row of metrics and one tie-break key per step
# A grid with a side narrower than NARROW is planned with the full reach table (states x
# cells entries, built in seconds up to about 500 cells, minutes beyond 1,000).
NARROW = 3 * BAND
MAX_NARROW_CELLS = 500


@dataclass(frozen=True)
class SearchConfig:
    """The planner's keys (defaults: the paper's Section V)."""

    Lx: int = 20  # cells east-west
    Ly: int = 20  # cells north-south
    N: int = 5  # UAVs
    pc: float = 0.8  # detection rate (eq. 5), the sensor's specification
    pf: float = 0.1  # false-alarm rate (eq. 6)
    theta: float = 0.95  # confirmation threshold
    confirm: str = "sticky"  # or "literal" (eq. 8 as printed: can un-confirm)
    p0: float = 0.5  # prior target probability
    T: int = 3  # look-ahead depth
    T_f: int = 250  # mission length in steps
    w_f: float = 1.0
    w_e: float = 1.0
    w_t: float = 1.0
    w_c: float = 1.0
    pi_t: float = 1.0
    pi_v: float = 1.0
    force_offset: float = 1.0
    force_cutoff: int = 0  # approximation, off (0): no rivaling force beyond this many steps

    @property
    def cells(self) -> int:
        return self.Lx * self.Ly

    def grid(self) -> Grid:
        return make_grid(self.Lx, self.Ly)

    def planner_params(self) -> PlannerParams:
        """The look-ahead planner's parameters of these keys (the paper's reward weights)."""
        return PlannerParams.from_values(self)

    def strategy_params(self, spec: str) -> StrategyParams:
        """The parameters of a strategy spec such as ``greedy`` or ``cooperative:T=2``: the
        strategy's own object, from these keys, what it pins and the spec's overrides."""
        return read_spec(spec).params(self)

    def check_grid_size(self) -> None:
        for key in ("Lx", "Ly"):
            if getattr(self, key) < 4:
                raise rule_broken(self, key, "the grid must be at least 4x4 "
                                  "(a 45-degree turn loop needs a 4x4 box)")
        if self.Lx * self.Ly > MAX_CELLS:
            raise ConfigError(f"Lx, Ly = {self.Lx}, {self.Ly}: {self.Lx * self.Ly:,} cells, at "
                              f"most {MAX_CELLS:,} (Lx * Ly <= {MAX_CELLS:,})")
        if min(self.Lx, self.Ly) < NARROW and self.Lx * self.Ly > MAX_NARROW_CELLS:
            raise ConfigError(f"Lx, Ly = {self.Lx}, {self.Ly}: a grid narrower than {NARROW} "
                              f"cells has at most {MAX_NARROW_CELLS} cells (it is planned with "
                              "a full reach table)")
        long, short = sorted((("Lx", self.Lx), ("Ly", self.Ly)), key=lambda kv: -kv[1])
        if long[1] > MAX_ASPECT * short[1]:
            raise rule_broken(self, long[0], f"at most {MAX_ASPECT} times {short[0]} = "
                              f"{short[1]} (the longer side <= {MAX_ASPECT} x the shorter)")

    def check_sensor(self) -> None:
        check_probabilities(self, ("pc", "pf", "theta", "p0"))
        if not self.pc > self.pf:
            raise rule_broken(self, "pc", f"must be greater than pf = {self.pf} "
                              "(the sensor must be informative)")
        if not 0.0 < self.p0 < 1.0:
            raise rule_broken(self, "p0", "the prior must be strictly between 0 and 1")
        if self.N < 1:
            raise rule_broken(self, "N", "at least one UAV")

    def check_planner(self) -> None:
        if self.confirm not in CONFIRM_RULES:
            raise rule_broken(self, "confirm", f"must be one of {', '.join(CONFIRM_RULES)}")
        if not 1 <= self.T <= MAX_T:
            raise rule_broken(self, "T", f"look-ahead depth must be in 1..{MAX_T}")
        if not 1 <= self.T_f <= MAX_T_F:
            raise rule_broken(self, "T_f", f"mission length must be in 1..{MAX_T_F:,} steps")
        if self.force_offset <= 0:
            raise rule_broken(self, "force_offset", "must be > 0 (eq. 26 divides by "
                              "l_j + offset, and l_j can be 0)")
        if self.force_cutoff < 0:
            raise rule_broken(self, "force_cutoff", "must be >= 0 steps (0: off, the exact "
                              "rivaling force)")

    def check_team_size(self) -> None:
        """Start cells x_i = floor((i + 1/2) Lx / N) on y = 0 are distinct iff N <= Lx."""
        if self.N > self.Lx:
            raise rule_broken(self, "N", f"at most Lx = {self.Lx} UAVs (they start on distinct "
                              "cells of the south edge)")

    def check_team(self) -> None:
        """The grid has viable states and the team's start states are viable."""
        self.check_team_size()
        try:
            grid = self.grid()
        except GridError as e:
            raise ConfigError(f"Lx, Ly: {e}") from None
        try:
            start_states(grid, self.N)
        except GridError as e:
            raise rule_broken(self, "N", str(e)) from None


def parse_strategy(spec: str) -> tuple[Strategy, dict[str, Any]]:
    """Split ``name:key=value:...`` into a known strategy and its overrides."""
    read = read_spec(spec)
    return read.strategy, read.overrides
