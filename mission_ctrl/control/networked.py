"""Each vehicle's own planner under a radio (the networked model), in the closed loop.

The ground hosts one planner per vehicle (:class:`~mission_ctrl.search.knowledge.TeamKnowledge`)
and feeds each only what the radio delivers. The radio is not the ground's to know: it
is a function ``deliveries(step, cells, senders, receivers) -> (1, sender, receiver)``
that the simulator (or whoever models the radio) plays from the cells the vehicles
report. Two schedules:

- **lockstep** (:meth:`Networked.exchange`): the model's messages of step k once its
  deaths are known, applied ``delay`` steps later, exactly as the direct run does;
- **free-running** (:class:`FreeNews`): a vehicle's message leaves when the ground hears
  its scan, and is applied by its receivers ``delay`` step periods later in wall time
  (the period: the median of the team's recent intervals between scans). A vehicle shot
  down sends its terminated record when the ground hears it terminate.
"""

from __future__ import annotations

import heapq
import itertools
from collections import deque
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from ..search.knowledge import TeamKnowledge

Deliveries = Callable[[int, np.ndarray, np.ndarray, np.ndarray], np.ndarray]
_NO_OBS = (np.zeros(0, np.int64),) * 4


@dataclass
class Networked:
    """Each vehicle's knowledge, the radio, and what went over it."""

    knowledge: TeamKnowledge
    deliveries: Deliveries
    delay: int = 0  # steps
    sent_at: dict[int, int] = field(default_factory=dict)  # step -> messages sent
    delivered_at: dict[int, int] = field(default_factory=dict)

    def __post_init__(self) -> None:
        N = self.knowledge.N
        self.sent_by, self.received_by = np.zeros(N, np.int64), np.zeros(N, np.int64)
        self.relayed_by = np.zeros(N, np.int64)
        self.disagreement, self.live_steps = np.zeros(N), np.zeros(N, np.int64)

    def count(self, step: int, sent: np.ndarray, delivered: np.ndarray,
               relayed: np.ndarray) -> None:
        """Messages sent (``(N,)`` bool), delivered (``(1, sender, receiver)``) and
        observations relayed (``(1, N)``) at step ``step``."""
        self.sent_at[step] = self.sent_at.get(step, 0) + int(sent.sum())
        self.delivered_at[step] = self.delivered_at.get(step, 0) + int(delivered.sum())
        self.sent_by += sent
        self.received_by += delivered[0].sum(axis=0)
        self.relayed_by += relayed[0]

    def exchange(self, k: int, cells: np.ndarray, readings: np.ndarray, scanned: np.ndarray,
                 shot: np.ndarray, committed: np.ndarray, alive: np.ndarray) -> None:
        """Lockstep: step ``k``'s messages (all ``(1, N)``), once its deaths are known."""
        delivered = self.deliveries(k, cells, scanned, alive)
        relayed = self.knowledge.exchange(k, cells, readings, scanned, shot, committed,
                                          delivered, self.delay)
        self.count(k, scanned[0], delivered, relayed)

    def counts(self, step: int) -> tuple[int, int]:
        """Messages sent and delivered at step ``step``."""
        return self.sent_at.get(step, 0), self.delivered_at.get(step, 0)

    def inspect(self, fused_p: np.ndarray, alive: np.ndarray) -> None:
        """Each live vehicle's disagreement with the fused map (``(cells,)``, ``(N,)``)."""
        own = self.knowledge.maps.target_probability.reshape(self.knowledge.N, -1)
        self.disagreement += np.where(alive, np.abs(own - fused_p[None]).mean(axis=-1), 0.0)
        self.live_steps += alive

    def summary(self) -> list[dict]:
        """What ``summary.json`` says of each vehicle's radio."""
        return radio_summary(self.sent_by, self.received_by, self.relayed_by,
                             self.disagreement, self.live_steps)


def radio_summary(sent: np.ndarray, received: np.ndarray, relayed: np.ndarray,
                  disagreement: np.ndarray, live_steps: np.ndarray) -> list[dict]:
    """Per vehicle (all ``(N,)``): messages sent and received, observations relayed, and
    the mean over its live steps of its map's disagreement with the fused map."""
    steps = np.maximum(live_steps, 1)
    return [{"sent": int(sent[i]), "received": int(received[i]),
             "relayed_observations": int(relayed[i]),
             "mean_map_disagreement": float(disagreement[i] / steps[i])}
            for i in range(len(sent))]


class StepPeriod:
    """The team's step period in wall seconds: the median of its recent scan intervals."""

    def __init__(self, N: int, now: float, window: int = 32) -> None:
        self.last = [now] * N
        self.intervals: deque[float] = deque(maxlen=window)

    def scanned(self, i: int, now: float) -> None:
        self.intervals.append(now - self.last[i])
        self.last[i] = now

    @property
    def seconds(self) -> float:
        return float(np.median(self.intervals)) if self.intervals else 0.0


class FreeNews:
    """The networked model on a free-running team (R = 1): messages in wall time."""

    def __init__(self, net: Networked, cells: np.ndarray, now: float) -> None:
        self.net, self.kn = net, net.knowledge
        N = self.kn.N
        self.cells = np.asarray(cells, np.int64).reshape(1, N).copy()  # last reported
        self.steps = np.zeros((1, N), np.int64)  # each vehicle's own step
        self.period = StepPeriod(N, now)
        self._queue: list[tuple[float, int, tuple, tuple]] = []
        self._seq = itertools.count()

    def _send(self, i: int, k: int, alive: np.ndarray, shot: bool, committed: np.ndarray,
              now: float, with_obs: bool) -> None:
        N = self.kn.N
        sender = (np.arange(N) == i)[None]
        delivered = self.net.deliveries(k, self.cells, sender, alive)
        flag = sender & shot
        obs, recs, relayed = self.kn.messages(k, delivered, sender, flag, committed)
        if with_obs:
            self.net.count(k, sender[0], delivered, relayed)
        else:  # the terminated record only: the scan's message went out before
            obs = _NO_OBS
        due = now + self.net.delay * self.period.seconds
        heapq.heappush(self._queue, (due, next(self._seq), obs, recs))
        self.deliver_due(now)

    def scanned(self, i: int, k: int, cell: int, reading: bool, committed: np.ndarray,
                alive: np.ndarray, now: float) -> None:
        """The ground heard vehicle ``i``'s scan of its step ``k``; ``committed`` holds
        its next state: it learns its observation and sends its message."""
        self.deliver_due(now)
        self.cells[0, i], self.steps[0, i] = cell, k
        self.period.scanned(i, now)
        self.kn.observe_one(k, i, cell, reading)
        self._send(i, k, alive, False, committed, now, with_obs=True)

    def terminated(self, i: int, committed: np.ndarray, alive: np.ndarray, now: float) -> None:
        """Vehicle ``i`` said it was terminated: its last record says so, to the same
        receivers as its last scan's message (the same draws)."""
        k = int(self.steps[0, i])
        if k > 0:
            self._send(i, k, alive, True, committed, now, with_obs=False)

    def deliver_due(self, now: float) -> None:
        """Apply every message due by ``now``, one batch, in (step, observer) order."""
        batch = []
        while self._queue and self._queue[0][0] <= now:
            batch.append(heapq.heappop(self._queue))
        if batch:
            obs = tuple(np.concatenate([b[2][n] for b in batch]) for n in range(4))
            recs = tuple(np.concatenate([b[3][n] for b in batch]) for n in range(6))
            self.kn.learn(obs, recs, self.steps)
