"""What every strategy is made of, the registry that holds them, and the tie-break rule
they share.

A strategy is a subclass of :class:`Strategy` decorated with :func:`register_strategy`:
its name (what ``--strategy`` and spec strings call it), its decision rule
(:meth:`Strategy.moves`), and its parameter object, a frozen dataclass derived from
:class:`StrategyParams`. The base holds what the search session needs of every strategy
(the sensor for the Bayes update, eqs. 7-8, and the mission length T_f); each field a
subclass adds is one of the strategy's variant keys (``cooperative:T=2``).

A parameter object carries its strategy's ``kind``, the name of its decision rule, so
that :func:`~mission_ctrl.search.planner.decide` finds the rule from the parameters alone
(:func:`rule_for`). Strategies that differ only in the values they pin share a kind
(``greedy`` and ``cooperative`` are both the ``lookahead`` rule).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, replace
from typing import Any, Callable, ClassVar, Mapping

import numpy as np

from ...config import ConfigError
from ..grid import Grid
from ..maps import SearchMaps, beta

TIE_TOLERANCE = 1e-9  # decision values closer than this are ties

# a variant key's rule: the test its value must pass, and the rule as the error says it
Limit = tuple[Callable[[Any], bool], str]


@dataclass(frozen=True)
class StrategyParams:
    """Every strategy's parameters: the decision rule's kind, the mission length and the
    sensor (defaults: the paper's Section V). These are scenario keys, never variant keys."""

    kind: str = "random"  # the decision rule (a registered strategy's kind)
    T_f: int = 250  # mission length, in steps
    pc: float = 0.8  # detection rate (eq. 5)
    pf: float = 0.1  # false-alarm rate (eq. 6)
    theta: float = 0.95  # confirmation threshold
    # the variant keys' rules, checked in this order (one-line errors)
    limits: ClassVar[Mapping[str, Limit]] = {}

    @property
    def beta(self) -> float:
        return beta(self.pc, self.pf, self.theta)

    def with_(self, **changes: Any) -> StrategyParams:
        return replace(self, **changes)

    @classmethod
    def from_values(cls, base: Any, **changes: Any) -> StrategyParams:
        """The fields ``base`` has of these parameters (a scenario's
        :class:`~mission_ctrl.search.config.SearchConfig`, or other parameters), with
        ``changes``; the others at their defaults."""
        given = {f.name: getattr(base, f.name) for f in dataclasses.fields(cls)
                 if hasattr(base, f.name)}
        return cls(**{**given, **changes})

    @classmethod
    def variant_keys(cls) -> tuple[str, ...]:
        """The keys a spec may override: every field a subclass adds, in field order."""
        common = {f.name for f in dataclasses.fields(StrategyParams)}
        return tuple(f.name for f in dataclasses.fields(cls) if f.name not in common)

    @classmethod
    def check_variant(cls, overrides: Mapping[str, Any], spec: str) -> None:
        """ValueError (one line, naming the key and ``spec``) if an override breaks its rule."""
        for key, (ok, rule) in cls.limits.items():
            if key in overrides and not ok(overrides[key]):
                raise ConfigError(f"strategies: {key} in {spec!r} {rule}")


def of_vehicles(a: np.ndarray, who: np.ndarray | None) -> np.ndarray:
    """The columns of ``a`` ``(R, N)`` of the vehicles ``who``: all (None), the same ones
    in every run (``(n,)``), or its own per run (``(R, n)``: a UAV deciding on its own
    knowledge, one run per UAV)."""
    if who is None:
        return a
    who = np.asarray(who)
    return a[:, who] if who.ndim == 1 else np.take_along_axis(a, who, axis=1)


def choose(values: np.ndarray, keys: np.ndarray) -> np.ndarray:
    """Index of the best move, ties broken by the largest key (uniform at random)."""
    best = values.max(axis=-1, keepdims=True)
    tied = values >= best - TIE_TOLERANCE
    return np.where(tied, keys, -1.0).argmax(axis=-1)


class Strategy:
    """A way for the UAVs to decide their moves: its name, rule and parameter object.

    ``pinned`` are the values it sets over the scenario's keys (a spec's own overrides
    still win: ``greedy`` pins T = 1, ``greedy:T=2`` looks two steps ahead).
    """

    name: ClassVar[str] = ""
    kind: ClassVar[str] = ""  # the decision rule's name, carried by the parameters
    description: ClassVar[str] = ""  # one line
    Params: ClassVar[type[StrategyParams]] = StrategyParams
    pinned: ClassVar[Mapping[str, Any]] = {}

    def params(self, base: Any, overrides: Mapping[str, Any] | None = None) -> StrategyParams:
        """The strategy's parameters: the fields ``base`` has of them (see
        :meth:`StrategyParams.from_values`), then what it pins, then the spec's ``overrides``."""
        return self.Params.from_values(base, **{"kind": self.kind, **self.pinned,
                                                **(overrides or {})})

    def moves(self, grid: Grid, params: StrategyParams, maps: SearchMaps, committed: np.ndarray,
              alive: np.ndarray, t: int, keys: np.ndarray, who: np.ndarray | None = None
              ) -> np.ndarray:
        """The move (0, 1, 2 = left, straight, right) of every vehicle ``who`` (default
        all; see :func:`of_vehicles`), ``(R, n)``, decided from the maps at time t; it must
        be viable wherever the vehicle has a viable move. ``committed`` and ``alive`` are
        the whole team's ``(R, N)``; ``keys`` ``(R, n, 3)`` in [0, 1) break ties (the same
        keys give the same decisions)."""
        raise NotImplementedError

    def __repr__(self) -> str:
        return f"<{type(self).__name__} {self.name!r} ({self.kind})>"


STRATEGIES: dict[str, Strategy] = {}  # by name, in the order of registration
_RULES: dict[str, Strategy] = {}  # by kind: the first registered strategy of each


def _registration_problem(s: Strategy) -> str | None:
    if not s.name.isidentifier() or s.name != s.name.lower():
        return f"name {s.name!r} must be a lower-case identifier"
    if s.name in STRATEGIES:
        return f"name {s.name!r} is already registered"
    if not s.kind.isidentifier():
        return f"kind {s.kind!r} must be an identifier"
    other = _RULES.get(s.kind)
    if other is not None and type(other).moves is not type(s).moves:
        return f"kind {s.kind!r} is the rule of {other.name!r}, another decision rule"
    if not s.description or "\n" in s.description:
        return "the description must be one line"
    if not (isinstance(s.Params, type) and issubclass(s.Params, StrategyParams)
            and dataclasses.is_dataclass(s.Params) and s.Params.__dataclass_params__.frozen):
        return "Params must be a frozen dataclass derived from StrategyParams"
    keys = s.Params.variant_keys()
    unknown = sorted((set(s.pinned) | set(s.Params.limits)) - set(keys))
    if unknown:
        return f"pins or limits {', '.join(unknown)}, which are not variant keys of its Params"
    return None


def register_strategy(cls: type[Strategy]) -> type[Strategy]:
    """Class decorator: register a :class:`Strategy` by its name (and its rule by its kind)."""
    s = cls()
    problem = _registration_problem(s)
    if problem:
        raise ValueError(f"strategy {cls.__name__}: {problem}")
    STRATEGIES[s.name] = s
    _RULES.setdefault(s.kind, s)
    return cls


def unregister_strategy(name: str) -> Strategy:
    """Take the strategy called ``name`` out of the registry (a test's own, afterwards)."""
    s = STRATEGIES.pop(name)
    if _RULES.get(s.kind) is s:
        del _RULES[s.kind]
        heir = next((o for o in STRATEGIES.values() if o.kind == s.kind), None)
        if heir is not None:
            _RULES[s.kind] = heir
    return s


def strategy_names() -> tuple[str, ...]:
    """The names of every registered strategy, in the order of registration."""
    return tuple(STRATEGIES)


def rule_for(kind: str) -> Strategy:
    """The strategy whose decision rule ``kind`` names (ValueError if none registered)."""
    try:
        return _RULES[kind]
    except KeyError:
        raise ValueError(f"unknown decision kind {kind!r}") from None
