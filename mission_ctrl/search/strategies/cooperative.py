"""``cooperative``: the paper's planner, eqs. 21-25: the best T-step path from each
candidate cell, with the rivaling force (eqs. 26-27) as the cooperation reward."""

from __future__ import annotations

from .base import register_strategy
from .lookahead import LookAhead


@register_strategy
class Cooperative(LookAhead):
    name = "cooperative"
    description = "eqs. 21-27: the best T-step path, the rivaling force as cooperation reward"
