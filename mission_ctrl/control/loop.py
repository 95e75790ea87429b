"""The search loop over MAVLink: scans and losses in, waypoints out, every step.

:class:`SearchController` turns what the link hears into the session's events (a scan
reported, a vehicle lost) and the session's decisions into DO_REPOSITION waypoints. Two
schedulers drive it:

- **strict** (lockstep worlds: deterministic, equal to the direct run). The planner
  decides u(t+1) from the maps at time t, which include the deaths of step t. A death is
  known for sure only once the vehicle fails to report its scan of step t + 1 (a
  shot-down vehicle sends its last scan, then falls silent). So the controller decides
  u(t+1) when every vehicle alive at t has either reported its scan of step t + 1 or been
  declared lost; the world holds its clock meanwhile.
- **free-running**: every vehicle goes at its own pace (a diagonal cell is longer than a
  straight one). Each one is sent its next waypoint the moment it reports its current
  scan, and its following decision is made right away from the maps as they are, so
  nobody waits for the slowest; a decision not ready when its vehicle arrived is counted
  ``late``.

Who is lost is the link's liveness policy's to say (:mod:`mission_ctrl.link.liveness`).
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field
from typing import Callable, Sequence

import numpy as np

from coopsearch_dialect import Scan, mavlink

from ..geo import GeoGrid
from ..link import GroundLink, action, telemetry
from ..link.liveness import LivenessPolicy, Loss, LossReason
from ..search.session import SearchSession
from .networked import FreeNews, Networked
from .scans import wait_for_scans
from .team import ControlConfig


@dataclass
class StepReport:
    t: int
    alive: int
    late: int
    lost: list[int] = field(default_factory=list)


OnStep = Callable[[int, SearchSession, StepReport], None]


class SearchController:
    """The search loop for a team flying one :class:`SearchSession` (R = 1).

    Vehicle ``i`` of the session is system ``sysids[i]``; ``keys`` are the planner's
    tie-break keys ``(T_f, N, 3)``.
    """

    def __init__(self, link: GroundLink, geo: GeoGrid, session: SearchSession,
                 sysids: Sequence[int], keys: np.ndarray, T_f: int,
                 cfg: ControlConfig | None = None, network: Networked | None = None) -> None:
        assert session.R == 1 and len(sysids) == session.N
        self.network = network
        self.link, self.geo, self.session = link, geo, session
        self.sysids, self.keys, self.T_f = list(sysids), keys, T_f
        self.cfg = cfg or ControlConfig()
        self.liveness = LivenessPolicy(link.liveness.heartbeat_timeout, self.cfg.step_timeout,
                                       link.liveness.silence_grace)
        self.index = {s: i for i, s in enumerate(self.sysids)}
        self.scans: dict[tuple[int, int], Scan] = {}  # (step, vehicle index) -> scan
        self.late = 0
        self.losses: dict[int, Loss | str] = {}
        self.ignored_scans = 0
        self._centres: dict[tuple[int, int], tuple[float, float]] = {}  # cell -> lat, lon

    @property
    def lost_reasons(self) -> dict[int, str]:
        """Vehicle index -> why it left the search, in words."""
        return {i: str(loss) for i, loss in self.losses.items()}

    # -- events into the session ---------------------------------------------------------
    def _lose(self, lost: Sequence[int], why: Callable[[int], Loss | str]) -> None:
        mask = np.zeros((1, self.session.N), dtype=bool)
        for i in lost:
            mask[0, i] = True
            self.losses[i] = loss = why(i)
            if not (isinstance(loss, Loss) and loss.reason is LossReason.TERMINATED):
                self._retire(i)
        self.session.report_loss(mask)

    def _retire(self, i: int) -> None:
        """A vehicle out of the search but perhaps still flying: no more waypoints; home."""
        sysid = self.sysids[i]
        for tx in list(getattr(self.link, "transactions", ())):
            if tx.sysid == sysid and getattr(tx, "command", None) == mavlink.MAV_CMD_DO_REPOSITION:
                tx.fail("the vehicle left the search")
        self.link.start(action.return_to_launch(sysid, timeout=self.cfg.command_timeout,
                                                retries=self.cfg.command_retries))

    def _link_loss(self, i: int) -> Loss | str:
        return self.link.vehicles[self.sysids[i]].loss or "lost"

    def _report(self, i: int, scan: Scan) -> None:
        self.session.report_scan(i, scan.cell_y * self.session.grid.Lx + scan.cell_x,
                                 bool(scan.detection))

    # -- waypoints out -------------------------------------------------------------------
    def _centre(self, state: int) -> tuple[float, float]:
        """Latitude, longitude of the centre of a state's cell (the geodesy once per cell)."""
        x, y, _ = self.session.grid.decode(state)
        c = self._centres.get((x, y))
        if c is None:
            lat, lon = self.geo.cell_center(x, y)
            c = self._centres[x, y] = (float(lat), float(lon))
        return c

    def _send_state(self, i: int, state: int) -> None:
        lat, lon = self._centre(state)
        # a waypoint must get through: retry until acknowledged or the vehicle is lost
        self.link.start(action.goto(self.link.vehicles[self.sysids[i]], lat, lon, self.geo.altitude,
                                    timeout=self.cfg.command_timeout, retries=10_000,
                                    through_silence=self.cfg.strict))

    def begin(self) -> None:
        """Send every vehicle its committed first move u(0)."""
        for i in range(self.session.N):
            self._send_state(i, self.session.committed_state(i))

    def _slow_telemetry(self) -> None:
        """Positions mattered only to get started: slow them for the search."""
        rates = {m: hz * self.cfg.stream_scale for m, hz in telemetry.SEARCH_STREAMS.items()}
        txs = [tx for s in self.sysids for tx in telemetry.request_streams(
            s, rates, timeout=self.cfg.command_timeout, retries=self.cfg.command_retries)]
        self.link.run(txs, 20.0)
        telemetry.record_refusals(self.link, txs)

    # -- the loop --------------------------------------------------------------------------
    def run(self, on_step: OnStep | None = None) -> None:
        """Fly T_f steps; ``on_step(t, session, report)`` after the deaths of step t are known."""
        if self.cfg.slow_search_telemetry:
            self._slow_telemetry()
        if on_step:
            on_step(0, self.session, StepReport(0, int(self.session.alive.sum()), 0))
        if self.cfg.strict:
            StrictScheduler(self).run(on_step)
        else:
            FreeScheduler(self).run(on_step)


class StrictScheduler:
    """Lockstep: one step of the whole team at a time, deaths known before deciding."""

    def __init__(self, ctl: SearchController) -> None:
        self.ctl = ctl
        self.applied = 0  # the last step whose scans went into the session

    def _collect(self) -> None:
        """Keep each team vehicle's first scan of each step still to come; count the rest
        (strangers, stale steps, second scans of a step, the lost) as ignored."""
        ctl = self.ctl
        alive = ctl.session.alive[0]
        for scan in ctl.link.take_scans():
            i = ctl.index.get(scan.system)
            if (i is None or not alive[i] or scan.step <= self.applied
                    or (scan.step, i) in ctl.scans):
                ctl.ignored_scans += 1
                continue
            ctl.scans[(scan.step, i)] = scan

    def _wait_step(self, step: int) -> list[int]:
        """Pump until every live vehicle reported scan ``step`` or is lost; the lost (a
        short silence is an outage that the world, holding its clock, waits out too)."""
        ctl = self.ctl
        w = wait_for_scans(ctl.link, ctl.liveness, ctl.sysids, step, self._collect,
                           lambda: [i for i in np.flatnonzero(ctl.session.alive[0])
                                    if (step, i) not in ctl.scans])
        ctl._lose(list(w.gone), w.gone.__getitem__)
        if w.stalled is not None:
            ctl._lose([i for i in w.missing if i not in w.gone], w.loss)
        return w.missing

    def _apply_scans(self, step: int) -> None:
        ctl = self.ctl
        N, Lx = ctl.session.N, ctl.session.grid.Lx
        seen = (np.zeros((1, N), np.int64), np.zeros((1, N), bool), np.zeros((1, N), bool))
        for i in np.flatnonzero(ctl.session.alive[0]):
            scan = ctl.scans.pop((step, i), None)
            if scan is not None:
                ctl._report(i, scan)
                seen[0][0, i], seen[1][0, i] = scan.cell_y * Lx + scan.cell_x, bool(scan.detection)
                seen[2][0, i] = True
        self.applied = step
        self.seen = seen  # cells, readings, who scanned: the news of this step

    def _exchange(self, k: int, lost: list[int]) -> None:
        """The networked model's messages of step ``k``, once its deaths are known."""
        ses = self.ctl.session
        cells, readings, scanned = self.seen
        shot = np.zeros_like(scanned)
        shot[0, lost] = True
        self.ctl.network.exchange(k, cells, readings, scanned, shot & scanned,
                                  ses.fleet.committed, ses.alive)

    def _decide(self, t: int) -> np.ndarray:
        ctl, ses = self.ctl, self.ctl.session
        if ctl.network is None:
            return ses.decide(ctl.keys[t])
        kn = ctl.network.knowledge
        return ses.use_decisions(kn.decide(ses.fleet.committed, ses.fleet.alive, t,
                                           ctl.keys[t][None]))

    def _report_step(self, t: int, lost: list[int], on_step: OnStep | None) -> None:
        ctl = self.ctl
        if on_step:
            on_step(t, ctl.session, StepReport(t, int(ctl.session.alive.sum()), ctl.late,
                                               [ctl.sysids[i] for i in lost]))

    def run(self, on_step: OnStep | None) -> None:
        ctl, ses = self.ctl, self.ctl.session
        ctl.begin()
        for t in range(ctl.T_f):
            lost = self._wait_step(t + 1)  # deaths of step t: no scan of step t + 1
            if t > 0 and ctl.network is not None:
                self._exchange(t, lost)
            if t > 0:
                self._report_step(t, lost, on_step)
            decided = self._decide(t)
            for i in np.flatnonzero(ses.alive[0]):
                ctl._send_state(i, int(decided[0, i]))
            ses.advance()
            self._apply_scans(t + 1)
            ses.end_step()
        # deaths of the last step: a survivor reports one more scan (the world stops
        # shooting after T_f), a shot-down vehicle does not
        lost = self._wait_step(ctl.T_f + 1)
        if ctl.network is not None:
            self._exchange(ctl.T_f, lost)
        self._report_step(ctl.T_f, lost, on_step)


class FreeScheduler:
    """Free-running: every vehicle on its own clock.

    Each vehicle is sent its next waypoint the moment it reports the scan of its current
    one, and its decision after that is made at once, from the maps as they are then: the
    team never waits for its slowest member. A decision that was not ready when its
    vehicle arrived is counted late."""

    def __init__(self, ctl: SearchController) -> None:
        self.ctl = ctl
        N = ctl.session.N
        self.step = [0] * N  # last scan applied, per vehicle
        self.ready: dict[int, tuple[int, float]] = {}  # vehicle -> (state after next, when)
        self.progress_at = [ctl.link.clock()] * N  # when each vehicle last reported a scan
        self.rows_done = 0
        self.lost_since_report: list[int] = []
        self.inbox: deque[tuple[Scan, float]] = deque()  # scans read, each with the earliest time
        self.read_at = ctl.link.clock()  # it can have arrived (the read before)
        self.news = None if ctl.network is None else FreeNews(
            ctl.network, ctl.session.cells(), ctl.link.clock())

    def _take(self, since: float) -> None:
        self.read_at = self.ctl.link.clock()
        self.inbox += [(scan, since) for scan in self.ctl.link.take_scans()]

    def _decide_for(self, i: int) -> None:
        ctl, ses = self.ctl, self.ctl.session
        k = self.step[i]
        keys = ctl.keys[min(k, ctl.T_f - 1)][i]
        if ctl.network is None:
            nxt = ses.decide_one(i, k, keys)
        else:  # from its own knowledge
            nxt = ctl.network.knowledge.decide_one(i, ses.fleet.committed, ses.fleet.alive,
                                                   k, keys)
        self.ready[i] = (nxt, ctl.link.clock())

    def _tell(self, i: int, scan: Scan, arrived: float) -> None:
        """Vehicle ``i``'s scan into the fused map and, networked, its own knowledge and
        its message to the others."""
        ctl = self.ctl
        ctl._report(i, scan)
        if self.news is not None:
            ses = ctl.session
            self.news.scanned(i, scan.step, scan.cell_y * ses.grid.Lx + scan.cell_x,
                              bool(scan.detection), ses.fleet.committed, ses.alive, arrived)

    def _on_scan(self, scan: Scan, arrived: float) -> None:
        ctl = self.ctl
        i = ctl.index.get(scan.system)
        if i is None or not ctl.session.alive[0, i] or scan.step != self.step[i] + 1:
            ctl.ignored_scans += 1
            return
        self.step[i] = scan.step
        self.progress_at[i] = arrived
        if self.step[i] >= ctl.T_f:  # over its last cell: the search is over for it
            ctl.session.advance_one(i, None)
            self._tell(i, scan, arrived)
            return
        nxt, when = self.ready.pop(i)
        if when > arrived:
            ctl.late += 1
        ctl.session.advance_one(i, nxt)  # over its committed cell: it moves on at once
        self._tell(i, scan, arrived)
        ctl._send_state(i, nxt)
        started = ctl.link.clock()
        self._decide_for(i)
        # what came in while it was decided is told apart from what came before: a scan of
        # vehicle i read now arrived before its decision was ready, a late one
        ctl.link.pump(0.0)
        self._take(started)

    def _check_liveness(self) -> None:
        ctl = self.ctl
        now = ctl.link.clock()
        for i in np.flatnonzero(ctl.session.alive[0]):
            if not ctl.link.vehicles[ctl.sysids[i]].alive:
                ctl._lose([i], ctl._link_loss)
                self.lost_since_report.append(i)
                loss = ctl.losses[i]
                if self.news is not None and getattr(loss, "reason", None) is LossReason.TERMINATED:
                    ses = ctl.session
                    self.news.terminated(i, ses.fleet.committed, ses.alive, now)
            elif self.step[i] < ctl.T_f:  # heard, but perhaps no longer searching
                stalled = ctl.liveness.no_progress(self.progress_at[i], now,
                                                   f"no scan after step {self.step[i]}")
                if stalled is not None:
                    ctl._lose([i], lambda _: stalled)
                    self.lost_since_report.append(i)

    def run(self, on_step: OnStep | None) -> None:
        ctl, ses = self.ctl, self.ctl.session
        for i in range(ses.N):
            self._decide_for(i)
        ctl.begin()
        self.read_at = ctl.link.clock()
        while True:
            ctl.link.pump(0.005)
            self._take(self.read_at)
            if self.news is not None:
                self.news.deliver_due(self.read_at)
            while self.inbox:
                self._on_scan(*self.inbox.popleft())
            self._check_liveness()
            live = np.flatnonzero(ses.alive[0])
            level = min((self.step[i] for i in live), default=ctl.T_f)
            while self.rows_done < level:
                self.rows_done += 1
                ses.reach(self.rows_done)
                lost, self.lost_since_report = self.lost_since_report, []
                if on_step:
                    on_step(self.rows_done, ses, StepReport(self.rows_done, len(live), ctl.late,
                                                            [ctl.sysids[i] for i in lost]))
            if level >= ctl.T_f:
                return
