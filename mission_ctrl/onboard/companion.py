"""The onboard planner: one companion process flies its own vehicle through the search.

It connects to its autopilot (PX4 or ArduPilot, fake or real) as that vehicle's ground
station would, brings it to its start cell (GUIDED, arm, takeoff), and then, step by
step, takes its scans from the vehicle's sensor component, keeps its own maps
(:class:`~.news.OwnPlanner`), tells its peers over the mesh what it saw and where it
goes, and sends one DO_REPOSITION per step. No central planner: each vehicle decides for
itself from what reached it. At the end it sends the vehicle home.

Two schedules:

- **lockstep** (a simulated mesh that sends COOPSEARCH_MESH_TICK): at step t it waits
  for its own fate (the scan of step t + 1, or its termination), sends its news of step
  t, waits for the mesh's end of step t, learns, decides u(t+1). Equal to the direct
  run of the networked model.
- **free** (a real mesh): on each scan it sends the waypoint decided before, its news,
  learns what has arrived, and decides the next move at once; a vehicle that says it is
  terminated sends that as its last news.

With a ground station to report to (``report``), the vehicle's frames are forwarded to
it and the planner's COOPSEARCH_PLANNER_STATUS goes with them.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Callable, Sequence

import numpy as np

from coopsearch_dialect import Scan, mavlink

from ..control.scans import wait_for_scans
from ..control.team import ControlConfig, prepare_team, return_team
from ..geo import GeoGrid
from ..link import GroundLink, action
from ..link.liveness import LivenessPolicy, LossReason
from ..search.fleet import start_states
from ..search.grid import Grid
from ..search.strategies import StrategyParams
from .mesh import MeshLink
from .news import NewsError, OwnPlanner, from_frames, to_frames

RESEND_S = 1.0  # a lockstep planner repeats its news until the mesh closes the step
REPORT_RESEND_S = 0.3  # its vehicle's scans go up to the ground until the ground acks them
HEARTBEAT_S = 1.0  # on the mesh, and the planner's status to the ground


@dataclass
class OnboardConfig:
    """Who this planner is and where it talks."""

    sysid: int
    team: Sequence[int]  # every vehicle's system id, in team order
    connect: str  # its autopilot
    mesh: str  # the mesh endpoint
    report: str | None = None  # a ground station watching (its vehicle's frames and status)
    lockstep: bool = False  # the mesh closes each step (simulation)
    signing_key: bytes | None = None
    control: ControlConfig = field(default_factory=ControlConfig)


@dataclass
class Plan:
    """What the search is: the grid, the planner, the a-priori threat map, the keys."""

    grid: Grid
    params: StrategyParams
    threat: np.ndarray
    geo: GeoGrid
    T_f: int
    keys: np.ndarray  # (T_f, N, 3) tie-break keys
    p0: float = 0.5
    confirm: str = "sticky"
    relay: bool = False


class Onboard:
    """One vehicle's companion: its autopilot link, its mesh, its planner."""

    def __init__(self, cfg: OnboardConfig, plan: Plan,
                 log: Callable[[str], None] | None = None) -> None:
        if cfg.sysid not in cfg.team:
            raise ValueError(f"--sysid {cfg.sysid} is not in the team {list(cfg.team)}")
        self.cfg, self.plan, self.say = cfg, plan, log or (lambda s: None)
        self.me = list(cfg.team).index(cfg.sysid)
        self.index = {s: i for i, s in enumerate(cfg.team)}
        self.planner = OwnPlanner(plan.grid, plan.params, plan.threat, len(cfg.team), self.me,
                                  plan.T_f + 1, plan.p0, plan.confirm, relay=plan.relay)
        self.link = GroundLink([cfg.connect], team=[cfg.sysid], forward=cfg.report,
                               signing_key=cfg.signing_key)
        try:
            self.mesh = MeshLink(cfg.mesh, cfg.sysid, cfg.team, cfg.signing_key)
        except Exception:
            self.link.close()
            raise
        self.liveness = LivenessPolicy(self.link.liveness.heartbeat_timeout,
                                       cfg.control.step_timeout, self.link.liveness.silence_grace)
        self.scans: dict[int, Scan] = {}  # step -> its vehicle's scan
        self.ticked = 0  # the last step the mesh closed
        self.applied = 0
        self.stopped: tuple[int, str] | None = None  # (step, why) it stopped deciding
        self._beat = 0.0
        self._centres: dict[int, tuple[float, float]] = {}
        self.link.listeners.append(self._on_vehicle_frame)
        self.unreported: dict[tuple[int, int], tuple[bytes, float]] = {}  # scans the ground
        # has not acknowledged: (session, seq) -> (frame, last sent)
        self.link.transport.down_filter = self._ground_ack

    @property
    def vehicle_port(self) -> int:
        """The local port of the autopilot link (for ``udpin:...:0``)."""
        return self.link.transport.endpoints[0].local_port

    def close(self) -> None:
        self.link.close()
        self.mesh.close()

    # -- I/O -------------------------------------------------------------------------------
    def _status(self, state: int) -> None:
        fw = self.link.transport.forward
        if fw is None:
            return
        frame = mavlink.MAVLink_coopsearch_planner_status_message(
            self.applied, self.planner.local_uncertainty, state)
        self.link.transport.send_up(self.mesh.pack([frame]))

    def pump(self, timeout: float = 0.005) -> None:
        """The autopilot link, the mesh, heartbeats and status."""
        self.link.pump(timeout)
        for frames in self.mesh.receive(0.0):
            kind = frames[0].get_type()
            if kind == "COOPSEARCH_MESH_TICK":
                self.ticked = max(self.ticked, int(frames[0].step))
            elif kind == "COOPSEARCH_MESH_STATE":
                try:
                    self.planner.receive(from_frames(frames, self.index, self.plan.grid,
                                                     self.plan.T_f + 1))
                except NewsError:
                    self.mesh.counters.malformed += 1
        for scan in self.link.take_scans():
            if scan.system == self.cfg.sysid and scan.step not in self.scans:
                self.scans[scan.step] = scan
        if self.unreported:
            self._report_scans()
        self._heartbeat()

    def _on_vehicle_frame(self, m) -> None:
        if m.get_type() == "COOPSEARCH_SCAN" and self.link.transport.forward is not None:
            key = (m.session, m.seq)
            if key not in self.unreported:
                self.unreported[key] = (bytes(m.get_msgbuf()), time.monotonic())
        self._heartbeat()

    def _ground_ack(self, m) -> bool:
        """A scan acknowledgement from the ground: the scan reached it; the vehicle's sensor
        was answered already (by this planner)."""
        if m.get_type() != "COOPSEARCH_SCAN_ACK":
            return False
        self.unreported.pop((m.session, m.seq), None)
        return True

    def _report_scans(self) -> None:
        """Scans the ground has not acknowledged go up again (a forwarded frame may be lost)."""
        now = time.monotonic()
        for key, (frame, sent) in list(self.unreported.items()):
            if now - sent >= REPORT_RESEND_S:
                self.link.transport.send_up(frame)
                self.unreported[key] = (frame, now)

    def _heartbeat(self, _msg: object = None) -> None:
        """On the mesh and to the ground, once a second (also while the vehicle is being
        brought up: every frame from it calls this)."""
        now = time.monotonic()
        if now >= self._beat:
            self._beat = now + HEARTBEAT_S
            self.mesh.heartbeat()
            self._status(mavlink.COOPSEARCH_PLANNER_STATE_SEARCHING if self.stopped is None
                         else mavlink.COOPSEARCH_PLANNER_STATE_VEHICLE_LOST)

    def _send_state(self, state: int) -> None:
        c = self._centres.get(state)
        if c is None:
            x, y, _ = self.plan.grid.decode(state)
            lat, lon = self.plan.geo.cell_center(x, y)
            c = self._centres[state] = (float(lat), float(lon))
        cc = self.cfg.control
        self.link.start(action.goto(self.link.vehicles[self.cfg.sysid], c[0], c[1],
                                    self.plan.geo.altitude, timeout=cc.command_timeout,
                                    retries=10_000, through_silence=self.cfg.lockstep))

    def _news(self, step: int, terminated: bool) -> bytes:
        """Its news of ``step`` as one datagram, sent now."""
        scan = self.scans[step]
        cell = self.plan.grid.cell(scan.cell_x, scan.cell_y)
        news = self.planner.observed(step, cell, bool(scan.detection), terminated)
        data = self.mesh.pack(to_frames(news, self.cfg.team, self.plan.grid, self.mesh.session,
                                        self.mesh.next_seq()))
        self.mesh.send(data)
        return data

    # -- waiting ---------------------------------------------------------------------------
    def _fate(self, step: int) -> str | None:
        """Pump until the vehicle reported scan ``step`` (None) or is gone (why)."""
        w = wait_for_scans(self.link, self.liveness, self.cfg.team, step, self.pump,
                           lambda: [] if step in self.scans else [self.me], pump=lambda: None)
        if not w.missing:
            return None
        why = w.loss(self.me)
        return "terminated" if why.reason is LossReason.TERMINATED else str(why)

    def _close_step(self, step: int, data: bytes) -> None:
        """Lockstep: wait for the mesh to close ``step``, repeating the news meanwhile."""
        start = resent = self.link.clock()
        while self.ticked < step:
            self.pump()
            now = self.link.clock()
            if now - resent >= RESEND_S:
                self.mesh.send(data)
                resent = now
            if self.liveness.no_progress(start, now, "") is not None:
                self.say(f"vehicle {self.cfg.sysid}: the mesh did not close step {step}; "
                         "going on with what arrived")
                return

    def _exchange(self, step: int, terminated: bool) -> None:
        data = self._news(step, terminated)
        if self.cfg.lockstep:
            self._close_step(step, data)
        self.planner.apply(step)
        self.applied = step
        self._status(mavlink.COOPSEARCH_PLANNER_STATE_SEARCHING if not terminated
                     else mavlink.COOPSEARCH_PLANNER_STATE_VEHICLE_LOST)

    # -- the search ------------------------------------------------------------------------
    def prepare(self) -> None:
        x, y, _ = self.plan.grid.decode(int(self._start_state()))
        prepare_team(self.link, [self.cfg.sysid], self.plan.geo, [(x, y)], self.cfg.control,
                     self.say)

    def _start_state(self) -> int:
        return int(start_states(self.plan.grid, len(self.cfg.team))[self.me])

    def run(self) -> None:
        """Fly the search; the vehicle goes home at the end (unless it was lost)."""
        self._send_state(self.planner.state)  # u(0)
        if self.cfg.lockstep:
            self._run_lockstep()
        else:
            self._run_free()
        if self.stopped is None:
            return_team(self.link, [self.cfg.sysid])
            self._status(mavlink.COOPSEARCH_PLANNER_STATE_FINISHED)

    def _stop(self, step: int, why: str) -> None:
        self.stopped = (step, why)
        self._status(mavlink.COOPSEARCH_PLANNER_STATE_VEHICLE_LOST)
        self.say(f"vehicle {self.cfg.sysid}: lost at step {step} ({why}); deciding no more")

    def _run_lockstep(self) -> None:
        keys, T_f = self.plan.keys, self.plan.T_f
        for t in range(T_f + 1):
            why = self._fate(t + 1)  # its fate at step t: the scan of step t + 1 or not
            if t > 0:
                self._exchange(t, why is not None)
            if why is not None:
                self._stop(t, why)
                return
            if t < T_f:
                self._send_state(self.planner.decide(t, keys[t, self.me]))

    def _run_free(self) -> None:
        keys, T_f = self.plan.keys, self.plan.T_f
        self.planner.decide(0, keys[0, self.me])  # u(1), sent on arrival
        for k in range(1, T_f + 1):
            why = self._fate(k)
            if why is not None:
                if k > 1 and why == "terminated":
                    self._news(k - 1, True)  # its last word: shot down over its last cell
                self._stop(k - 1, why)
                return
            if k < T_f:
                self._send_state(self.planner.state)
            self._exchange(k, False)
            if k < T_f:
                self.planner.decide(k, keys[k, self.me])
