"""The direct runner under the networked model: every UAV decides from its own knowledge.

Per step (MODEL.md, *Networked search*): every live UAV decides u(t+1) from its own maps
and records; all execute u(t) and scan; the threats act; the fused map (every
observation, in (step, observer) order: the shared map along the same paths) takes the
scans, for the metrics; every UAV that scanned sends one message (its observation, its
committed next state, whether it was shot down, and with relay what it first learned the
step before), which the radio delivers to the live UAVs in range, ``comm_delay`` steps
later; each UAV applies its own observation and what was delivered at the end of the step.
"""

from __future__ import annotations

from typing import Sequence

import numpy as np

from mission_ctrl.control.networked import radio_summary
from mission_ctrl.search.knowledge import TeamKnowledge

from .direct_run import DirectRun
from .radio import CommConfig, Radio
from .scenario import Scenario

NET_METRICS = ("local_uncertainty", "messages_sent", "messages_delivered")


class NetworkedRun(DirectRun):
    """R runs of one strategy under a radio; :meth:`step` advances one time step."""

    def __init__(self, scenario: Scenario, strategy: str, runs: Sequence[int],
                 comm: CommConfig, seed: int | None = None, window: int | None = None) -> None:
        super().__init__(scenario, strategy, runs, seed)
        q, ses = scenario.search, self.session
        self.comm = comm
        self.knowledge = TeamKnowledge(self.grid, ses.params, self.world.threat, q.N,
                                       ses.fleet.committed, q.p0, q.confirm, q.T_f + 1,
                                       relay=comm.comm_relay, delay=comm.comm_delay,
                                       window=window)
        self.radio = Radio(comm, self.seed, self.runs, q.N, q.Lx)
        R = len(self.runs)
        self.sent = np.zeros(R, dtype=np.int64)  # messages of the last step, per run
        self.delivered = np.zeros(R, dtype=np.int64)
        # per UAV, over the run: messages sent, received, observations relayed; the mean
        # absolute difference of its P from the fused map (summed over its live steps)
        N = q.N
        self.sent_by, self.received_by = np.zeros((R, N), np.int64), np.zeros((R, N), np.int64)
        self.relayed_by = np.zeros((R, N), np.int64)
        self.disagreement = np.zeros((R, N))
        self.live_steps = np.zeros((R, N), np.int64)
        self.inspect = False  # track the maps' disagreement (single runs: summary.json)

    def metrics(self) -> dict[str, np.ndarray]:
        m = super().metrics()
        m["local_uncertainty"] = self.knowledge.local_uncertainty(self.session.alive)
        m["messages_sent"], m["messages_delivered"] = self.sent.copy(), self.delivered.copy()
        return m

    def step(self) -> None:
        ses, t, kn = self.session, self.session.t, self.knowledge
        ses.use_decisions(kn.decide(ses.fleet.committed, ses.fleet.alive, t, self.keys[:, t]))
        cells = ses.advance()
        scanned = ses.alive
        readings, killed = self.world.on_arrivals(t + 1, cells)
        r, i = np.nonzero(scanned)  # run-major, UAV order: the fused map
        ses.report_scans(r, i, cells[r, i], readings[r, i])
        ses.report_loss(scanned & killed)
        delivered = self.radio.deliveries(t + 1, cells, scanned, ses.alive)
        self.sent, self.delivered = scanned.sum(axis=1), delivered.sum(axis=(1, 2))
        self.sent_by += scanned
        self.received_by += delivered.sum(axis=1)
        self.relayed_by += kn.exchange(t + 1, cells, readings, scanned, scanned & killed,
                                       ses.fleet.committed, delivered, self.comm.comm_delay)
        if self.inspect:
            self._inspect()
        ses.end_step()

    def _inspect(self) -> None:
        """Per-UAV disagreement with the fused map, for the live ones."""
        R, N = self.sent_by.shape
        own = self.knowledge.maps.target_probability.reshape(R, N, -1)
        fused = self.session.maps.target_probability[:, None, :]
        alive = self.session.alive
        self.disagreement += np.where(alive, np.abs(own - fused).mean(axis=-1), 0.0)
        self.live_steps += alive

    def network_summary(self, run: int = 0) -> list[dict]:
        """What ``summary.json`` says of each UAV's radio in run ``run``."""
        return radio_summary(self.sent_by[run], self.received_by[run], self.relayed_by[run],
                             self.disagreement[run], self.live_steps[run])
