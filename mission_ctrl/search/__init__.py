"""The paper's planner: pure numpy, no I/O, no clock.

Grid and dynamics (:mod:`.grid`), maps and Bayes update (:mod:`.maps`), rewards and the
rivaling force (:mod:`.rewards`), the three strategies with look-ahead (:mod:`.planner`),
the fleet state (:mod:`.fleet`) and the seeded random streams (:mod:`.seeding`).
"""

from .fleet import Fleet, start_states
from .grid import Grid, GridError, make_grid
from .maps import SearchMaps, bayes_update, beta, certainty_update, threat_map, uncertainty
from .planner import STRATEGIES, PlannerParams, Strategy, decide, decision_values
from .seeding import stream, tie_keys

__all__ = [
    "Fleet", "Grid", "GridError", "PlannerParams", "STRATEGIES", "SearchMaps", "Strategy",
    "bayes_update", "beta", "certainty_update", "decide", "decision_values", "make_grid",
    "start_states", "stream", "threat_map", "tie_keys", "uncertainty",
]
