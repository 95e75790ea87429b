"""The one reader of strategy spec strings: ``name:key=value:...``.

A spec names a registered strategy and overrides some of its variant keys
(``cooperative:T=2:w_c=0``). Other parts of a scenario may own keys of a spec too (the
radio's ``comm_range``...): the caller names them, and they are handed back as given, for
their owner to read; the planner never sees them. Every error is one line naming the spec.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Collection

from ...config import ConfigError, coerce, field_types, parse_value
from .base import STRATEGIES, Strategy, StrategyParams


@dataclass(frozen=True)
class StrategySpec:
    """A strategy spec read: the strategy, its own overrides, and the other owners' keys."""

    strategy: Strategy
    overrides: dict[str, Any]  # the strategy's variant keys, typed and checked
    others: dict[str, str]  # keys other parts own, values as text, in the spec's order
    planner_text: str  # the spec without the other owners' keys (``cooperative:T=2``)

    def params(self, base: Any) -> StrategyParams:
        """The strategy's parameters over ``base`` (a SearchConfig: the scenario's keys)."""
        return self.strategy.params(base, self.overrides)


def strategy_named(name: str) -> Strategy:
    """The registered strategy ``name`` (ConfigError listing the known ones if none is)."""
    try:
        return STRATEGIES[name]
    except KeyError:
        raise ConfigError(
            f"strategies: unknown strategy {name!r} (known: {', '.join(STRATEGIES)})"
        ) from None


def read_spec(spec: str, others: Collection[str] = ()) -> StrategySpec:
    """Read ``spec``; ``others``: the keys another part owns (handed back, not checked).

    Messages name the spec without the other owners' keys."""
    name, *parts = str(spec).strip().split(":")
    theirs = [p for p in parts if "=" in p and p.partition("=")[0] in others]
    mine = [p for p in parts if p not in theirs]
    text = ":".join([name, *mine])
    strategy = strategy_named(name)
    Params = strategy.Params
    keys, types = Params.variant_keys(), field_types(Params)
    overrides: dict[str, Any] = {}
    for part in mine:
        key, eq, value = part.partition("=")
        if not eq or key not in keys:
            expected = (f"expected key=value with key one of {', '.join(keys)}" if keys
                        else f"{name} has no variant keys")
            raise ConfigError(f"strategies: bad variant {part!r} in {text!r} ({expected})")
        overrides[key] = coerce(key, types[key], parse_value(value))
    Params.check_variant(overrides, text)
    return StrategySpec(strategy, overrides, dict(p.split("=", 1) for p in theirs), text)
