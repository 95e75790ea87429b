"""``greedy``: the paper's eq. 14, the look-ahead planner one step deep (T = 1) and
without the cooperation reward (w_c = 0)."""

from __future__ import annotations

from .base import register_strategy
from .lookahead import LookAhead


@register_strategy
class Greedy(LookAhead):
    name = "greedy"
    description = "eq. 14: the best next cell, no look-ahead, no cooperation (T = 1, w_c = 0)"
    pinned = {"T": 1, "w_c": 0.0}
