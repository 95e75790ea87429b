"""The radio between UAVs under the networked model: range, loss, delay, relay.

A message of sender k reaches receiver i if i is within ``comm_range`` cells of k
(Chebyshev distance between their cells after the step's moves) and a loss draw says so:
one uniform per sender, receiver and step, from a stream of its own (``comm``), drawn
every step whether used or not, so one run's draws do not depend on what the planner
did. Delivery is applied ``comm_delay`` steps later (the runner queues it).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Any, Sequence

import numpy as np

from mission_ctrl.config import coerce, field_types, parse_value, rule_broken
from mission_ctrl.search.seeding import stream
from mission_ctrl.search.strategies import StrategySpec, read_spec


@dataclass(frozen=True)
class CommConfig:
    """The radio's scenario keys (defaults: perfect communication, the paper's)."""

    comm_range: float = field(default=math.inf, metadata={"kind": "float_or_inf"})  # cells,
    # Chebyshev; 0: same cell only; inf: unlimited
    comm_loss: float = 0.0  # probability one message is lost for one receiver
    comm_delay: int = 0  # steps before a message is applied
    comm_relay: bool = False  # messages carry what the sender learned the step before

    @property
    def perfect(self) -> bool:
        """Every message reaches every UAV at once: the shared map of the paper."""
        return self.comm_range == math.inf and self.comm_loss == 0.0 and self.comm_delay == 0

    def check(self) -> None:
        if math.isnan(self.comm_range) or self.comm_range < 0:
            raise rule_broken(self, "comm_range", "must be >= 0 cells (inf: unlimited)")
        if not 0.0 <= self.comm_loss <= 1.0:
            raise rule_broken(self, "comm_loss", "a probability must be in [0, 1]")
        if self.comm_delay < 0:
            raise rule_broken(self, "comm_delay", "must be >= 0 steps")
        if not isinstance(self.comm_relay, bool):
            raise rule_broken(self, "comm_relay", "must be true or false")


COMM_KEYS = ("comm_range", "comm_loss", "comm_delay", "comm_relay")


def read_variant(spec: str) -> StrategySpec:
    """A strategy spec read with the radio's keys handed back (``others``) for the radio."""
    return read_spec(spec, COMM_KEYS)


def split_variant(spec: str) -> tuple[str, dict[str, Any]]:
    """``cooperative:T=2:comm_range=4`` -> (``cooperative:T=2``, {comm_range: '4'}): the
    radio's keys of a strategy variant apart from the planner's (values as text), as
    :func:`read_variant` reads them."""
    read = read_variant(spec)
    return read.planner_text, read.others


def comm_of(base: CommConfig, spec: str) -> CommConfig:
    """The radio of a strategy variant: the scenario's, with the variant's comm keys."""
    kinds = field_types(CommConfig)
    given = read_variant(spec).others
    changes = {k: coerce(k, kinds[k], parse_value(v)) for k, v in given.items()}
    comm = replace(base, **changes)
    comm.check()
    return comm


class Radio:
    """Which messages of one step reach whom, for R runs of N UAVs on a grid Lx wide.

    The loss draws of step k are the k-th ``(N, N)`` draw of each run's stream, whatever
    order the steps are asked in (a free-running team's messages come out of step
    order): ``keep`` holds every step drawn; otherwise only the latest (runs in step
    order, many runs at once).
    """

    def __init__(self, cfg: CommConfig, seed: int, runs: Sequence[int], N: int, Lx: int,
                 keep: bool = False) -> None:
        self.cfg, self.N, self.Lx, self.keep = cfg, N, Lx, keep
        self.rngs = [stream(seed, int(r), "comm") for r in runs]
        self._drawn: dict[int, np.ndarray] = {}
        self._last = 0  # the last step drawn

    def _draws(self, step: int) -> np.ndarray:
        while self._last < step:
            self._last += 1
            u = np.stack([g.random((self.N, self.N)) for g in self.rngs])
            if not self.keep:
                self._drawn.clear()
            self._drawn[self._last] = u
        if step not in self._drawn:
            raise ValueError(f"the radio's draws of step {step} are gone (steps in order, "
                             "or keep=True)")
        return self._drawn[step]

    def deliveries(self, step: int, cells: np.ndarray, senders: np.ndarray,
                   receivers: np.ndarray) -> np.ndarray:
        """``(R, N_sender, N_receiver)``: the sender's message of step ``step`` reaches
        the receiver (all ``(R, N)``: cells, who sends, who listens)."""
        u = self._draws(step)
        x, y = cells % self.Lx, cells // self.Lx
        dist = np.maximum(np.abs(x[:, :, None] - x[:, None, :]),
                          np.abs(y[:, :, None] - y[:, None, :]))
        ok = (dist <= self.cfg.comm_range) & (u >= self.cfg.comm_loss)
        ok &= senders[:, :, None] & receivers[:, None, :] & ~np.eye(self.N, dtype=bool)[None]
        return ok
