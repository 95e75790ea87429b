"""What the planner needs to know: the grid, the team, the sensor, the rewards.

:class:`SearchConfig` is the planner's part of a scenario (keys named as in the paper, so
``--set T=4`` reads like it); strategies and their variants (``cooperative:T=2:w_c=0``)
are parsed here because only the planner gives them meaning.
"""

from __future__ import annotations

from dataclasses import dataclass

from ..config import ConfigError, check_probabilities, coerce, field_types, parse_value, rule_broken
from .fleet import start_states
from .grid import Grid, GridError, make_grid
from .maps import CONFIRM_RULES
from .planner import STRATEGIES, PlannerParams, Strategy
from .reach_tables import BAND

# fields a strategy variant ("cooperative:T=2:w_c=0") may override
VARIANT_FIELDS = ("T", "w_f", "w_e", "w_t", "w_c", "pi_t", "pi_v", "force_offset", "force_cutoff",
                  "claim", "w_f2")
MAX_T = 8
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
        return PlannerParams(
            T=self.T, T_f=self.T_f, w_f=self.w_f, w_e=self.w_e, w_t=self.w_t, w_c=self.w_c,
            pi_t=self.pi_t, pi_v=self.pi_v, pc=self.pc, pf=self.pf, theta=self.theta,
            force_offset=self.force_offset, force_cutoff=self.force_cutoff,
        )

    def strategy_params(self, spec: str) -> PlannerParams:
        """Planner parameters of a strategy spec such as ``greedy`` or ``cooperative:T=2``."""
        strategy, overrides = parse_strategy(spec)
        return strategy.params(self.planner_params(), overrides)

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


FIELD_TYPES = {**field_types(PlannerParams), **field_types(SearchConfig)}


def parse_strategy(spec: str) -> tuple[Strategy, dict[str, float]]:
    """Split ``name:key=value:...`` into a known strategy and its overrides."""
    name, *parts = str(spec).strip().split(":")
    if name not in STRATEGIES:
        raise ConfigError(
            f"strategies: unknown strategy {name!r} (known: {', '.join(STRATEGIES)})"
        )
    overrides: dict[str, float] = {}
    for part in parts:
        key, eq, value = part.partition("=")
        if not eq or key not in VARIANT_FIELDS:
            raise ConfigError(
                f"strategies: bad variant {part!r} in {spec!r} "
                f"(expected key=value with key one of {', '.join(VARIANT_FIELDS)})"
            )
        overrides[key] = coerce(key, FIELD_TYPES[key], parse_value(value))
    if "T" in overrides and not 1 <= overrides["T"] <= MAX_T:
        raise ConfigError(f"strategies: T in {spec!r} must be in 1..{MAX_T}")
    if overrides.get("force_cutoff", 0) < 0:
        raise ConfigError(f"strategies: force_cutoff in {spec!r} must be >= 0 (0: off)")
    if not 0 < overrides.get("claim", 0.5) <= 1:
        raise ConfigError(f"strategies: claim in {spec!r} must be in (0, 1] (1: no claims)")
    if overrides.get("w_f2", 0.0) < 0:
        raise ConfigError(f"strategies: w_f2 in {spec!r} must be >= 0")
    if overrides.get("force_offset", 1.0) <= 0:
        raise ConfigError(f"strategies: force_offset in {spec!r} must be > 0")
    return STRATEGIES[name], overrides
