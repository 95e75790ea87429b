"""The ground station when every vehicle plans for itself: it watches, commands nothing.

Each onboard planner forwards its vehicle's frames to the ground and adds its own
COOPSEARCH_PLANNER_STATUS. From them the watcher keeps the fused map (every scan, each
step's in vehicle order: what a ground that hears every scan knows), who is lost, and
each planner's own-map uncertainty, step by step, as a lockstep search reports them:
step t is complete once every vehicle alive at t has reported its scan of step t + 1 or
is lost, and every survivor's planner has said it applied step t (or fell silent).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable, Sequence

import numpy as np

from coopsearch_dialect import Scan, mavlink

from ..link import GroundLink
from ..link.liveness import LivenessPolicy, Loss
from ..search.session import SearchSession
from .loop import StepReport
from .scans import wait_for_scans
from .team import ControlConfig

FREE_CLOSE_WAIT = 1.0  # s a free-running watcher waits for the mesh after the planners
OnWatch = Callable[[int, SearchSession, StepReport, float], None]


@dataclass
class PlannerView:
    """What the ground heard of one planner."""

    applied: dict[int, float] = field(default_factory=dict)  # step -> its own-map U
    state: int = mavlink.COOPSEARCH_PLANNER_STATE_SEARCHING
    heard: float = -1.0
    stopped: tuple[int, str] | None = None  # (step, why) it stopped deciding


class Watcher:
    """Watches a team of onboard planners fly one :class:`SearchSession` (R = 1)."""

    def __init__(self, link: GroundLink, session: SearchSession, sysids: Sequence[int],
                 T_f: int, cfg: ControlConfig | None = None,
                 closed: Callable[[int], bool] = lambda k: True, last_word: bool = True) -> None:
        self.link, self.session, self.sysids, self.T_f = link, session, list(sysids), T_f
        self.last_word = last_word  # survivors report a scan after the last step (lockstep)
        self.cfg = cfg or ControlConfig()
        self.closed = closed  # whether the mesh closed a step (its counts are known)
        self.liveness = LivenessPolicy(link.liveness.heartbeat_timeout, self.cfg.step_timeout,
                                       link.liveness.silence_grace)
        self.index = {s: i for i, s in enumerate(self.sysids)}
        self.planners = [PlannerView() for _ in self.sysids]
        self.scans: dict[tuple[int, int], Scan] = {}
        self.losses: dict[int, Loss | str] = {}
        self.cells: list[list[int]] = [[] for _ in self.sysids]  # cells reported, per vehicle
        link.listeners.append(self._on_message)

    def _on_message(self, m) -> None:
        if m.get_type() != "COOPSEARCH_PLANNER_STATUS":
            return
        i = self.index.get(m.get_srcSystem())
        if i is None:
            return
        v = self.planners[i]
        v.applied[int(m.step)] = float(m.local_uncertainty)
        v.state, v.heard = int(m.state), self.link.clock()

    def _collect(self) -> None:
        for scan in self.link.take_scans():
            i = self.index.get(scan.system)
            if i is not None and (scan.step, i) not in self.scans:
                self.scans[(scan.step, i)] = scan

    def _wait_scans(self, step: int) -> list[int]:
        """Until every live vehicle reported scan ``step`` or is lost; the lost."""
        w = wait_for_scans(self.link, self.liveness, self.sysids, step, self._collect,
                           lambda: [i for i in np.flatnonzero(self.session.alive[0])
                                    if (step, i) not in self.scans])
        for i in w.missing:
            self.losses[i] = w.loss(i)
        return w.missing

    def _wait_planners(self, t: int) -> None:
        """Until every live vehicle's planner applied step ``t`` (or is silent), and the
        mesh closed it."""
        start = self.link.clock()
        grace = self.liveness.silence_grace
        ready = None  # when every planner had applied step t
        while True:
            now = self.link.clock()
            waiting = [i for i in np.flatnonzero(self.session.alive[0])
                       if t not in self.planners[i].applied
                       and self.planners[i].stopped is None]
            for i in waiting:
                v = self.planners[i]
                if v.heard >= 0 and now - v.heard > grace:
                    v.stopped = (max(v.applied, default=0), "its planner fell silent")
            if not waiting and ready is None:
                ready = now
            # free-running, the mesh's count may lack a planner that died: do not wait long
            late = ready is not None and not self.last_word and now - ready > FREE_CLOSE_WAIT
            if (ready is not None and (self.closed(t) or late)) or \
                    self.liveness.no_progress(start, now, "") is not None:
                return
            self.link.pump(0.005)

    def _terminated(self) -> list[int]:
        self.link.pump(0.05)
        out = []
        for i in np.flatnonzero(self.session.alive[0]):
            loss = self.link.vehicles[self.sysids[i]].loss
            if loss is not None and not self.liveness.recovers(loss):
                self.losses[i] = loss
                out.append(int(i))
        return out

    def _apply(self, step: int) -> None:
        ses, Lx = self.session, self.session.grid.Lx
        for i in np.flatnonzero(ses.alive[0]):
            scan = self.scans.pop((step, i), None)
            if scan is not None:
                ses.report_scan(int(i), scan.cell_y * Lx + scan.cell_x, bool(scan.detection))
                self.cells[i].append(scan.cell_y * Lx + scan.cell_x)

    def local_uncertainty(self, t: int) -> float:
        """Mean over live vehicles of their planners' own-map U after step ``t``."""
        u = [self.planners[i].applied[t] for i in np.flatnonzero(self.session.alive[0])
             if t in self.planners[i].applied]
        return float(np.mean(u)) if u else float("nan")

    def run(self, on_step: OnWatch) -> None:
        """Watch T_f steps: ``on_step(t, session, report, local_uncertainty)`` for each."""
        ses = self.session
        self._wait_planners(0)
        on_step(0, ses, StepReport(0, int(ses.alive.sum()), 0), self.local_uncertainty(0))
        for t in range(1, self.T_f + 1):
            self._wait_scans(t)  # the scans of step t (their fate at t - 1 was waited for)
            self._apply(t)
            if t < self.T_f or self.last_word:
                lost = self._wait_scans(t + 1)  # deaths of step t: no scan of step t + 1
            else:  # free-running, nothing follows the last scan: those who said they died
                lost = self._terminated()
            mask = np.zeros((1, ses.N), dtype=bool)
            mask[0, lost] = True
            ses.report_loss(mask)
            ses.reach(t)
            self._wait_planners(t)
            on_step(t, ses, StepReport(t, int(ses.alive.sum()), 0,
                                       [self.sysids[i] for i in lost]),
                    self.local_uncertainty(t))

    def stopped_deciding(self) -> dict[int, str]:
        """Vehicle index -> when and why its planner stopped before the end, in words."""
        out = {}
        for i, v in enumerate(self.planners):
            last = max(v.applied, default=0)
            if v.state == mavlink.COOPSEARCH_PLANNER_STATE_VEHICLE_LOST:
                out[i] = f"stopped after step {last}: its vehicle was lost"
            elif last < self.T_f:
                out[i] = f"silent after step {last}: its planner fell silent"
        return out
