"""Scenarios: every number of a search experiment, read from TOML and checked up front.

Keys use the paper's symbols where it has them (``pc``, ``pf``, ``theta``, ``phi``,
``pkill``, ``T``, ``T_f``, ``N``, ``M``, ``Lx``, ``Ly``, ``w_f``, ``w_e``, ``w_t``, ``w_c``,
``pi_t``, ``pi_v``), so that ``--set T=4`` reads like the paper. A bad scenario raises
:class:`ScenarioError` with one line naming the field and the rule.
"""

from __future__ import annotations

import difflib
import math
import sys
from dataclasses import asdict, dataclass, fields, replace
from importlib import resources
from pathlib import Path
from typing import Any

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

import tomli_w

from .search.grid import GridError, make_grid
from .search.maps import ATTACK_METRICS, CONFIRM_RULES
from .search.planner import STRATEGIES, PlannerParams, Strategy

# fields a strategy variant ("cooperative:T=2:w_c=0") may override
VARIANT_FIELDS = ("T", "w_f", "w_e", "w_t", "w_c", "pi_t", "pi_v", "force_offset", "force_cutoff")
MAX_T = 8


class ScenarioError(ValueError):
    """A scenario that cannot run; the message names the field and the rule."""


@dataclass(frozen=True)
class Scenario:
    """A complete, validated search scenario (defaults: the paper's Section V)."""

    name: str = "paper"
    # environment
    Lx: int = 20  # cells east-west
    Ly: int = 20  # cells north-south
    N: int = 5  # UAVs
    targets: int = 20
    M: int = 5  # threats
    phi: float = 2.0  # attack-region radius, in cells
    attack_metric: str = "chebyshev"  # or "euclidean"
    pkill: float = 0.2
    # sensor and maps
    pc: float = 0.8  # detection rate
    pf: float = 0.1  # false-alarm rate
    theta: float = 0.95  # confirmation threshold
    confirm: str = "sticky"  # or "literal" (eq. 8 as printed: can un-confirm)
    p0: float = 0.5  # prior target probability
    # planner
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
    # placement on the Earth, for missions over MAVLink and plan files
    lat0: float = 47.397742  # origin: outer corner of cell (0, 0) (PX4 SITL's default home)
    lon0: float = 8.545594
    cell_size: float = 30.0  # metres
    heading: float = 0.0  # degrees clockwise from north of the grid's +y axis
    altitude: float = 30.0  # flight altitude above home, metres
    # experiment
    strategies: tuple[str, ...] = ("cooperative", "greedy", "random")
    runs: int = 50
    seed: int = 0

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

    def geo(self):
        """The grid's placement on the Earth (:class:`mission_ctrl.geo.GeoGrid`)."""
        from .geo import GeoGrid

        return GeoGrid(self.lat0, self.lon0, self.cell_size, self.Lx, self.Ly,
                       heading=self.heading, altitude=self.altitude)

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d["strategies"] = list(self.strategies)
        return d

    def to_toml(self) -> str:
        return tomli_w.dumps(self.to_dict())


_FIELDS = {f.name: f for f in fields(Scenario)}
_INT = {"Lx", "Ly", "N", "targets", "M", "T", "T_f", "runs", "seed", "force_cutoff"}
_STR = {"name", "attack_metric", "confirm"}
_PROB = ("pkill", "pc", "pf", "theta", "p0")


def parse_strategy(spec: str) -> tuple[Strategy, dict[str, float]]:
    """Split ``name:key=value:...`` into a known strategy and its overrides."""
    name, *parts = str(spec).strip().split(":")
    if name not in STRATEGIES:
        raise ScenarioError(
            f"strategies: unknown strategy {name!r} (known: {', '.join(STRATEGIES)})"
        )
    overrides: dict[str, float] = {}
    for part in parts:
        key, eq, value = part.partition("=")
        if not eq or key not in VARIANT_FIELDS:
            raise ScenarioError(
                f"strategies: bad variant {part!r} in {spec!r} "
                f"(expected key=value with key one of {', '.join(VARIANT_FIELDS)})"
            )
        overrides[key] = _coerce(key, _parse_value(value))
    if "T" in overrides and not 1 <= overrides["T"] <= MAX_T:
        raise ScenarioError(f"strategies: T in {spec!r} must be in 1..{MAX_T}")
    if overrides.get("force_cutoff", 0) < 0:
        raise ScenarioError(f"strategies: force_cutoff in {spec!r} must be >= 0 (0: off)")
    if overrides.get("force_offset", 1.0) <= 0:
        raise ScenarioError(f"strategies: force_offset in {spec!r} must be > 0")
    return STRATEGIES[name], overrides


def _parse_value(text: str) -> Any:
    """A --set value: a TOML value if it parses as one, else a bare string."""
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return text


def _coerce(key: str, value: Any) -> Any:
    if key in _INT:
        if isinstance(value, bool) or not isinstance(value, int):
            if isinstance(value, float) and value.is_integer():
                return int(value)
            raise ScenarioError(f"{key}: must be an integer (got {value!r})")
        return value
    if key in _STR:
        if not isinstance(value, str):
            raise ScenarioError(f"{key}: must be a string (got {value!r})")
        return value
    if key == "strategies":
        if isinstance(value, str):
            value = [v for v in value.split(",") if v.strip()]
        if not isinstance(value, (list, tuple)) or not all(isinstance(v, str) for v in value):
            raise ScenarioError(f"strategies: must be a list of strategy names (got {value!r})")
        return tuple(v.strip() for v in value)
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ScenarioError(f"{key}: must be a number (got {value!r})")
    value = float(value)
    if not math.isfinite(value):
        raise ScenarioError(f"{key}: must be finite (got {value!r})")
    return value


def _check_key(key: str) -> None:
    if key not in _FIELDS:
        close = difflib.get_close_matches(key, list(_FIELDS), n=1, cutoff=0.5)
        hint = f" (did you mean {close[0]!r}?)" if close else ""
        raise ScenarioError(f"{key}: unknown field{hint}")


def validate(s: Scenario) -> Scenario:
    """Check every rule; return the scenario unchanged or raise ScenarioError."""
    def bad(key: str, rule: str) -> ScenarioError:
        return ScenarioError(f"{key} = {getattr(s, key)!r}: {rule}")

    for key in ("Lx", "Ly"):
        if getattr(s, key) < 4:
            raise bad(key, "the grid must be at least 4x4 (a 45-degree turn loop needs a 4x4 box)")
    cells = s.Lx * s.Ly
    for key in _PROB:
        if not 0.0 <= getattr(s, key) <= 1.0:
            raise bad(key, "a probability must be in [0, 1]")
    if not s.pc > s.pf:
        raise bad("pc", f"must be greater than pf = {s.pf} (the sensor must be informative)")
    if not 0.0 < s.p0 < 1.0:
        raise bad("p0", "the prior must be strictly between 0 and 1")
    if s.N < 1:
        raise bad("N", "at least one UAV")
    if not 0 <= s.targets <= cells:
        raise bad("targets", f"must be in 0..{cells} (at most one target per cell)")
    if not 0 <= s.M <= cells:
        raise bad("M", f"must be in 0..{cells} (at most one threat per cell)")
    if s.phi < 0:
        raise bad("phi", "must be >= 0")
    if s.attack_metric not in ATTACK_METRICS:
        raise bad("attack_metric", f"must be one of {', '.join(ATTACK_METRICS)}")
    if s.confirm not in CONFIRM_RULES:
        raise bad("confirm", f"must be one of {', '.join(CONFIRM_RULES)}")
    if not 1 <= s.T <= MAX_T:
        raise bad("T", f"look-ahead depth must be in 1..{MAX_T}")
    if s.T_f < 1:
        raise bad("T_f", "at least one step")
    if s.force_offset <= 0:
        raise bad("force_offset", "must be > 0 (eq. 26 divides by l_j + offset, and l_j can be 0)")
    if s.force_cutoff < 0:
        raise bad("force_cutoff", "must be >= 0 steps (0: off, the exact rivaling force)")
    if not -90.0 < s.lat0 < 90.0:
        raise bad("lat0", "a latitude must be in (-90, 90)")
    if not -180.0 <= s.lon0 <= 180.0:
        raise bad("lon0", "a longitude must be in [-180, 180]")
    if s.cell_size <= 0:
        raise bad("cell_size", "must be > 0 metres")
    if s.altitude <= 0:
        raise bad("altitude", "must be > 0 metres above home")
    if s.runs < 1:
        raise bad("runs", "at least one run")
    if s.seed < 0:
        raise bad("seed", "must be >= 0")
    if not s.strategies:
        raise bad("strategies", "at least one strategy")
    for spec in s.strategies:
        parse_strategy(spec)
    if len(set(s.strategies)) != len(s.strategies):
        raise bad("strategies", "each strategy at most once")
    try:
        grid = make_grid(s.Lx, s.Ly)
    except GridError as e:
        raise ScenarioError(f"Lx, Ly: {e}") from None
    from .search.fleet import start_states  # local: fleet needs a grid

    try:
        start_states(grid, s.N)
    except GridError as e:
        raise bad("N", str(e)) from None
    return s


def from_dict(data: dict[str, Any], base: Scenario | None = None) -> Scenario:
    """A validated scenario from ``base`` (the defaults) updated with ``data``."""
    changes = {}
    for key, value in data.items():
        _check_key(key)
        changes[key] = _coerce(key, value)
    return validate(replace(base or Scenario(), **changes))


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
    root = resources.files("mission_ctrl") / "presets"
    return sorted(p.name[:-5] for p in root.iterdir() if p.name.endswith(".toml"))


def preset(name: str) -> Scenario:
    """A built-in scenario by name (``paper``: Section V of the paper)."""
    root = resources.files("mission_ctrl") / "presets"
    res = root / f"{name}.toml"
    if not res.is_file():
        raise ScenarioError(f"preset: unknown preset {name!r} (known: {', '.join(presets())})")
    return from_dict(tomllib.loads(res.read_text(encoding="utf-8")))


def parse_values(key: str, text: str) -> list[Any]:
    """The comma-separated values of one known key (``--vary T=2,3,4``), each coerced."""
    _check_key(key)
    return [_coerce(key, _parse_value(v.strip())) for v in text.split(",") if v.strip()]


def apply_sets(s: Scenario, assignments: list[str]) -> Scenario:
    """Apply ``key=value`` overrides (values in TOML syntax, or bare strings)."""
    changes: dict[str, Any] = {}
    for a in assignments:
        key, eq, value = a.partition("=")
        key = key.strip()
        if not eq or not key:
            raise ScenarioError(f"--set {a!r}: expected key=value")
        _check_key(key)
        changes[key] = _parse_value(value.strip())
    return from_dict(changes, s)
