"""The paper's planner: pure numpy, no I/O, no clock.

Grid and dynamics (:mod:`.grid`), maps and Bayes update (:mod:`.maps`), rewards and the
rivaling force (:mod:`.rewards`), the strategies, one module each in a registry
(:mod:`.strategies`), the decision of every vehicle by its strategy (:mod:`.planner`), the
fleet state (:mod:`.fleet`) and the seeded random streams (:mod:`.seeding`).
"""

from .fleet import Fleet, start_states
from .grid import Grid, GridError, make_grid
from .maps import SearchMaps, bayes_update, beta, certainty_update, threat_map, uncertainty
from .planner import decide
from .strategies import (STRATEGIES, PlannerParams, Strategy, StrategyParams, decision_values,
                         read_spec, register_strategy, unregister_strategy)
from .seeding import stream, tie_keys

__all__ = [
    "Fleet", "Grid", "GridError", "PlannerParams", "STRATEGIES", "SearchMaps", "Strategy",
    "StrategyParams", "bayes_update", "beta", "certainty_update", "decide", "decision_values",
    "make_grid", "read_spec", "register_strategy", "start_states", "stream", "threat_map",
    "tie_keys", "uncertainty", "unregister_strategy",
]
