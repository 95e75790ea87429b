"""Scenarios: every number of a simulated search, read from TOML and checked up front.

A scenario is four typed parts, each owned by the package that uses it: the planner's
:class:`~mission_ctrl.search.config.SearchConfig`, the grid's
:class:`~mission_ctrl.geo.Placement`, the world's :class:`WorldConfig` and the
experiment's :class:`ExperimentConfig`. A scenario *file* keeps their keys side by side,
flat, named with the paper's symbols (``pc``, ``theta``, ``T``, ``w_c``...), so that
``--set T=4`` reads like the paper. A bad scenario raises :class:`ScenarioError` with one
line naming the field and the rule.
"""

from __future__ import annotations

import sys
from dataclasses import asdict, dataclass, field, replace
from importlib import resources
from pathlib import Path
from typing import Any

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

import tomli_w

from mission_ctrl.config import (ConfigError, check_probabilities, coerce, field_types,
                                 parse_value, rule_broken, unknown_key)
from mission_ctrl.geo import GeoGrid, Placement
from mission_ctrl.search.config import (MAX_ASPECT, MAX_CELLS, MAX_T, MAX_T_F, VARIANT_FIELDS,
                                        SearchConfig)
from mission_ctrl.search.maps import ATTACK_METRICS
from mission_ctrl.search.strategies import Strategy

from .radio import CommConfig, comm_of, read_variant

ScenarioError = ConfigError
MAX_RUNS = 100_000  # Monte Carlo runs of one strategy (the paper: 50; the sweep benchmark: 1,667)
__all__ = ["ExperimentConfig", "MAX_ASPECT", "MAX_CELLS", "MAX_RUNS", "MAX_T", "MAX_T_F",
           "Scenario", "ScenarioError", "VARIANT_FIELDS", "WorldConfig", "apply_sets",
           "from_dict", "load", "parse_strategy", "parse_values", "preset", "presets", "strategy_list",
           "validate"]


def parse_strategy(spec: str) -> tuple[Strategy, dict[str, Any]]:
    """A strategy spec with the planner's variant keys and the radio's
    (``cooperative:T=2:comm_range=4``): the strategy and all its overrides."""
    read = read_variant(spec)
    try:
        radio = comm_of(CommConfig(), spec)
    except ConfigError as e:
        raise ConfigError(f"strategies: {e} in {spec!r}") from None
    return read.strategy, {**read.overrides, **{k: getattr(radio, k) for k in read.others}}


@dataclass(frozen=True)
class WorldConfig:
    """The world's truth: how many targets and threats, and what a threat does."""

    targets: int = 20
    M: int = 5  # threats
    phi: float = 2.0  # attack-region radius, in cells
    attack_metric: str = "chebyshev"  # or "euclidean"
    pkill: float = 0.2  # kill probability of one threat

    def check_pkill(self) -> None:
        check_probabilities(self, ("pkill",))

    def check(self, cells: int) -> None:
        """Raise ScenarioError naming the first key that breaks a rule on ``cells`` cells."""
        if not 0 <= self.targets <= cells:
            raise rule_broken(self, "targets", f"must be in 0..{cells} (at most one target per cell)")
        if not 0 <= self.M <= cells:
            raise rule_broken(self, "M", f"must be in 0..{cells} (at most one threat per cell)")
        if self.phi < 0:
            raise rule_broken(self, "phi", "must be >= 0")
        if self.attack_metric not in ATTACK_METRICS:
            raise rule_broken(self, "attack_metric", f"must be one of {', '.join(ATTACK_METRICS)}")


@dataclass(frozen=True)
class ExperimentConfig:
    """How an experiment runs: which strategies, how many paired runs, from which seed."""

    strategies: tuple[str, ...] = ("cooperative", "greedy", "random")
    runs: int = 50
    seed: int = 0

    def check(self) -> None:
        if not 1 <= self.runs <= MAX_RUNS:
            raise rule_broken(self, "runs", f"must be in 1..{MAX_RUNS:,}")
        if self.seed < 0:
            raise rule_broken(self, "seed", "must be >= 0")
        if not self.strategies:
            raise rule_broken(self, "strategies", "at least one strategy")
        for spec in self.strategies:
            parse_strategy(spec)
        if len(set(self.strategies)) != len(self.strategies):
            raise rule_broken(self, "strategies", "each strategy at most once")


PARTS: dict[str, type] = {
    "search": SearchConfig, "world": WorldConfig, "comm": CommConfig, "placement": Placement,
    "experiment": ExperimentConfig,
}
# every key of a scenario file, in the order files are written, and the part that owns it
KEYS: tuple[tuple[str, str], ...] = (
    ("name", ""),
    *((k, "search") for k in ("Lx", "Ly", "N")),
    *((k, "world") for k in ("targets", "M", "phi", "attack_metric", "pkill")),
    *((k, "comm") for k in ("comm_range", "comm_loss", "comm_delay", "comm_relay")),
    *((k, "search") for k in ("pc", "pf", "theta", "confirm", "p0", "T", "T_f", "w_f", "w_e",
                              "w_t", "w_c", "pi_t", "pi_v", "force_offset", "force_cutoff")),
    *((k, "placement") for k in ("lat0", "lon0", "cell_size", "heading", "altitude")),
    *((k, "experiment") for k in ("strategies", "runs", "seed")),
)
OWNER = dict(KEYS)
_TYPES = {"name": "str", **{k: t for cls in PARTS.values() for k, t in field_types(cls).items()}}


@dataclass(frozen=True)
class Scenario:
    """A complete search scenario (defaults: the paper's Section V), by part."""

    name: str = "paper"
    search: SearchConfig = field(default_factory=SearchConfig)
    world: WorldConfig = field(default_factory=WorldConfig)
    comm: CommConfig = field(default_factory=CommConfig)
    placement: Placement = field(default_factory=Placement)
    experiment: ExperimentConfig = field(default_factory=ExperimentConfig)

    def get(self, key: str) -> Any:
        """The value of one file key."""
        if key not in OWNER:
            raise unknown_key(key, OWNER)
        owner = OWNER[key]
        return getattr(getattr(self, owner) if owner else self, key)

    def with_values(self, **changes: Any) -> Scenario:
        """A copy with file keys changed (not validated: see :func:`validate`)."""
        by_part: dict[str, dict[str, Any]] = {}
        for key, value in changes.items():
            if key not in OWNER:
                raise unknown_key(key, OWNER)
            by_part.setdefault(OWNER[key], {})[key] = value
        top = by_part.pop("", {})
        parts = {p: replace(getattr(self, p), **kv) for p, kv in by_part.items()}
        return replace(self, **top, **parts)

    def for_run(self, strategy: str, seed: int) -> Scenario:
        """This scenario as one run of one strategy (what a run's config.toml holds)."""
        return self.with_values(strategies=(strategy,), runs=1, seed=seed)

    def geo(self) -> GeoGrid:
        """The grid's placement on the Earth."""
        return self.placement.grid(self.search.Lx, self.search.Ly)

    def to_dict(self) -> dict[str, Any]:
        parts = {p: asdict(getattr(self, p)) for p in PARTS}
        d = {k: (self.name if not owner else parts[owner][k]) for k, owner in KEYS}
        d["strategies"] = list(self.experiment.strategies)
        return d

    def to_toml(self) -> str:
        return tomli_w.dumps(self.to_dict())


def validate(s: Scenario) -> Scenario:
    """Check every rule; return the scenario unchanged or raise ScenarioError."""
    s.search.check_grid_size()
    s.world.check_pkill()
    s.search.check_sensor()
    s.world.check(s.search.cells)
    s.comm.check()
    s.search.check_planner()
    s.placement.check()
    s.experiment.check()
    s.search.check_team()
    return s


def from_dict(data: dict[str, Any], base: Scenario | None = None) -> Scenario:
    """A validated scenario from ``base`` (the defaults) updated with file keys ``data``."""
    changes = {}
    for key, value in data.items():
        if key not in OWNER:
            raise unknown_key(key, OWNER)
        changes[key] = coerce(key, _TYPES[key], value)
    return validate((base or Scenario()).with_values(**changes))


def load(path: str | Path, base: Scenario | None = None) -> Scenario:
    """Read and validate a scenario TOML file."""
    path = Path(path)
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise ScenarioError(f"{path}: no such scenario file") from None
    except (OSError, UnicodeDecodeError) as e:
        raise ScenarioError(f"{path}: cannot read: {e}") from None
    except tomllib.TOMLDecodeError as e:
        raise ScenarioError(f"{path}: not valid TOML: {e}") from None
    try:
        return from_dict(data, base)
    except ScenarioError as e:
        raise ScenarioError(f"{path}: {e}") from None


def presets() -> list[str]:
    root = resources.files("sim_bridge") / "presets"
    return sorted(p.name[:-5] for p in root.iterdir() if p.name.endswith(".toml"))


def preset(name: str) -> Scenario:
    """A built-in scenario by name (``paper``: Section V of the paper)."""
    res = resources.files("sim_bridge") / "presets" / f"{name}.toml"
    if not res.is_file():
        raise ScenarioError(f"preset: unknown preset {name!r} (known: {', '.join(presets())})")
    return from_dict(tomllib.loads(res.read_text(encoding="utf-8")))


def parse_values(key: str, text: str) -> list[Any]:
    """The comma-separated values of one known key (``--vary T=2,3,4``), each coerced."""
    if key not in OWNER:
        raise unknown_key(key, OWNER)
    return [coerce(key, _TYPES[key], parse_value(v.strip())) for v in text.split(",") if v.strip()]


def strategy_list(text: str | None) -> list[str] | None:
    """``--strategies a,b`` as names (None: not given); an empty list is refused, not read
    as "the default"."""
    if text is None:
        return None
    names = [n.strip() for n in text.split(",") if n.strip()]
    if not names:
        raise ScenarioError(f"--strategies {text!r}: no strategy given (e.g. cooperative,greedy)")
    return names


def apply_sets(s: Scenario, assignments: list[str]) -> Scenario:
    """Apply ``key=value`` overrides (values in TOML syntax, or bare strings)."""
    changes: dict[str, Any] = {}
    for a in assignments:
        key, eq, value = a.partition("=")
        key = key.strip()
        if not eq or not key:
            raise ScenarioError(f"--set {a!r}: expected key=value")
        if key not in OWNER:
            raise unknown_key(key, OWNER)
        changes[key] = parse_value(value.strip())
    return from_dict(changes, s)
