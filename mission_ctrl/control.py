"""The closed loop: fly a team through the cooperative search over MAVLink.

:func:`prepare_team` takes every vehicle from the ground to its start cell (heartbeat,
streams, arming with retries, takeoff); :class:`SearchController` then runs the paper's
pipeline on live vehicles: each step it feeds the scans and deaths that arrived into the
planner and sends every live vehicle its next waypoint (DO_REPOSITION in GUIDED); at the
end :func:`return_team` sends the survivors home.

Timing. The planner decides u(t+1) from the maps at time t, which include the deaths of
step t. A death is known for sure only once the vehicle fails to report its scan of step
t + 1 (a shot-down vehicle sends its last scan, then falls silent). So in ``strict`` mode
(lockstep worlds: deterministic, equal to the direct run) the controller decides u(t+1)
when every vehicle alive at t has either reported its scan of step t + 1 or been declared
lost; the world holds its clock meanwhile. In free-running mode every vehicle goes at its
own pace (a diagonal cell is longer than a straight one): each one is sent its next
waypoint the moment it reports its current scan, and its following decision is made
right away from the maps as they are, so nobody waits for the slowest; a decision not
ready when its vehicle arrived is counted ``late``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Callable, Sequence

import numpy as np

from coopsearch_dialect import Scan, mavlink

from .geo import GeoGrid
from .link import GroundLink, LinkError
from .link import action, telemetry
from .link.command import CommandTx, result_name
from .search.planner import decide
from .search.session import SearchSession

NOT_READY = (
    mavlink.MAV_RESULT_TEMPORARILY_REJECTED,
    mavlink.MAV_RESULT_DENIED,
    mavlink.MAV_RESULT_FAILED,
)


@dataclass
class ControlConfig:
    """Timeouts and tolerances of the closed loop (seconds of wall time, metres)."""

    heartbeat_wait: float = 15.0  # for the first heartbeat of every vehicle
    arm_timeout: float = 90.0  # keep trying to arm while the vehicle is not ready
    arm_retry: float = 1.0
    takeoff_timeout: float = 120.0
    goto_timeout: float = 120.0
    step_timeout: float = 60.0  # longest wait for one step's scans before giving up on a vehicle
    arrive_radius: float = 0.0  # 0: a quarter of the cell size
    alt_tolerance: float = 1.5
    strict: bool = True  # lockstep: decide with exact knowledge of deaths
    stream_scale: float = 1.0  # telemetry rates times this (rates are in the vehicle's time)
    slow_search_telemetry: bool = True  # positions at 1 Hz once the search runs
    command_timeout: float = 0.3  # s before a command without ack is sent again
    command_retries: int = 20


@dataclass
class StepReport:
    t: int
    alive: int
    late: int
    lost: list[int] = field(default_factory=list)


class ArmTx(CommandTx):
    """Arm, retrying while the vehicle says it is not ready (estimator settling etc.)."""

    def __init__(self, sysid: int, timeout: float, retry: float, ack_timeout: float = 0.3) -> None:
        # unanswered tries are repeated until the deadline, like refusals
        super().__init__(sysid, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, [1.0, 0.0],
                         timeout=ack_timeout, retries=10**6)
        self.until, self.retry_period, self.wait_until = timeout, retry, None

    def start(self, now: float) -> None:
        self.start_time = now
        self.until += now
        super().start(now)

    def fail(self, error: str) -> None:
        if self.result in NOT_READY and self.link is not None and self.link.clock() < self.until:
            self.result, self.wait_until = None, self.link.clock() + self.retry_period
            return  # not ready yet: try again shortly
        super().fail(error)

    def tick(self, now: float) -> None:
        if now > self.until and not self.done:
            super().fail(f"not armed within {self.until - self.start_time:g} s"
                         + (f" ({result_name(self.result)})" if self.result is not None else ""))
            return
        if self.wait_until is not None:
            if now >= self.wait_until:
                self.wait_until, self.attempts = None, 0
                self._send(now)
            return
        super().tick(now)


def _flavour(link: GroundLink, sysid: int):
    f = link.vehicles[sysid].flavour
    if f is None:
        raise LinkError(f"vehicle {sysid}: no heartbeat yet")
    return f


def _run_all(link: GroundLink, txs: Sequence[CommandTx], timeout: float, what: str) -> None:
    link.run(txs, timeout)
    bad = [f"vehicle {tx.sysid}: {tx.error}" for tx in txs if tx.error]
    if bad:
        raise LinkError(f"{what} failed: " + "; ".join(bad))


def prepare_team(
    link: GroundLink, sysids: Sequence[int], geo: GeoGrid, start_cells: Sequence[tuple[int, int]],
    cfg: ControlConfig | None = None, log: Callable[[str], None] | None = None,
) -> None:
    """Heartbeats, streams, GUIDED, arm, take off, fly to the start cells."""
    cfg = cfg or ControlConfig()
    say = log or (lambda s: None)
    link.wait_heartbeats(cfg.heartbeat_wait)
    say(f"{len(sysids)} vehicles answering")
    kw = {"timeout": cfg.command_timeout, "retries": cfg.command_retries}
    rates = {m: hz * cfg.stream_scale for m, hz in telemetry.STREAMS.items()}
    _run_all(link, [tx for s in sysids for tx in telemetry.request_streams(s, rates, **kw)], 20.0,
             "requesting telemetry")
    link.wait_for(lambda: all(link.vehicles[s].lat is not None for s in sysids), 20.0,
                  "positions from every vehicle")
    _run_all(link, [action.set_mode(s, _flavour(link, s), "GUIDED", **kw) for s in sysids], 20.0,
             "switching to GUIDED")
    _arm_and_take_off(link, sysids, geo, cfg, kw)
    say("armed, taking off")
    link.wait_for(
        lambda: all((link.vehicles[s].relative_alt or 0.0) >= geo.altitude - cfg.alt_tolerance
                    or not link.vehicles[s].alive for s in sysids),
        cfg.takeoff_timeout, "every vehicle at flight altitude")
    say(f"at {geo.altitude:g} m")
    goto_cells(link, sysids, geo, start_cells, cfg)
    radius = cfg.arrive_radius or geo.cell_size / 4
    link.wait_for(lambda: all(_near(link, s, geo, c, radius) for s, c in zip(sysids, start_cells)),
                  cfg.goto_timeout, "every vehicle over its start cell")
    say("over the start cells")


def _takeoff_tx(link: GroundLink, sysid: int, geo: GeoGrid, kw: dict) -> CommandTx:
    v, f = link.vehicles[sysid], _flavour(link, sysid)
    home_amsl = v.home[2] if v.home else 0.0
    param7 = geo.altitude + (home_amsl if f.name == "PX4" else 0.0)
    return CommandTx(sysid, mavlink.MAV_CMD_NAV_TAKEOFF,
                     [0.0, math.nan, math.nan, math.nan, math.nan, math.nan, param7], **kw)


def _arm_and_take_off(link: GroundLink, sysids: Sequence[int], geo: GeoGrid,
                      cfg: ControlConfig, kw: dict) -> None:
    """Arm every vehicle and send each its takeoff as soon as it is armed (ArduPilot
    disarms itself a few seconds after arming on the ground); a vehicle that disarmed
    anyway (takeoff DENIED) is armed again, up to 3 rounds."""
    pending = list(sysids)
    for attempt in range(3):
        arms = [link.start(ArmTx(s, cfg.arm_timeout, cfg.arm_retry, cfg.command_timeout))
                for s in pending]
        takeoffs: dict[int, CommandTx] = {}
        deadline = link.clock() + cfg.arm_timeout + 30.0
        while link.clock() < deadline:
            for tx in arms:
                if tx.done and not tx.error and tx.sysid not in takeoffs:
                    takeoffs[tx.sysid] = link.start(_takeoff_tx(link, tx.sysid, geo, kw))
            if all(tx.done for tx in arms) and all(t.done for t in takeoffs.values()) and len(
                takeoffs
            ) == sum(not tx.error for tx in arms):
                break
            link.pump(0.01)
        link.run(arms + list(takeoffs.values()), 0.0)  # whatever is still open: timed out
        bad = [f"vehicle {tx.sysid}: {tx.error}" for tx in arms if tx.error]
        if bad:
            raise LinkError("arming failed: " + "; ".join(bad))
        failed = [t for t in takeoffs.values() if t.error]
        pending = [t.sysid for t in failed]
        if not pending:
            return
        if attempt == 2 or any(t.result != mavlink.MAV_RESULT_DENIED for t in failed):
            raise LinkError("takeoff failed: " + "; ".join(
                f"vehicle {t.sysid}: {t.error}" for t in failed))


def _near(link: GroundLink, sysid: int, geo: GeoGrid, cell: tuple[int, int], radius: float) -> bool:
    v = link.vehicles[sysid]
    if not v.alive or v.lat is None:
        return not v.alive
    gx, gy = geo.latlon_to_grid(v.lat, v.lon)
    cx, cy = (cell[0] + 0.5) * geo.cell_size, (cell[1] + 0.5) * geo.cell_size
    return math.hypot(float(gx) - cx, float(gy) - cy) <= radius


def goto_cells(link: GroundLink, sysids: Sequence[int], geo: GeoGrid,
               cells: Sequence[tuple[int, int]], cfg: ControlConfig | None = None) -> list[CommandTx]:
    """DO_REPOSITION every vehicle to the centre of its cell at flight altitude."""
    cfg = cfg or ControlConfig()
    txs = []
    for s, (x, y) in zip(sysids, cells):
        lat, lon = geo.cell_center(x, y)
        txs.append(link.start(action.reposition(s, float(lat), float(lon), geo.altitude,
                                                timeout=cfg.command_timeout,
                                                retries=cfg.command_retries)))
    link.run(txs, 20.0)
    return txs


def return_team(link: GroundLink, sysids: Sequence[int], timeout: float = 20.0) -> list[str]:
    """RTL every vehicle still alive; returns the errors (a failed RTL is not fatal)."""
    txs = [action.return_to_launch(s, timeout=0.3, retries=30) for s in sysids
           if link.vehicles[s].alive]
    link.run(txs, timeout)
    return [f"vehicle {tx.sysid}: {tx.error}" for tx in txs if tx.error]


class SearchController:
    """The search loop over MAVLink for a team flying one :class:`SearchSession` (R = 1).

    Vehicle ``i`` of the session is system ``sysids[i]``; ``keys`` are the planner's
    tie-break keys ``(T_f, N, 3)``.
    """

    def __init__(self, link: GroundLink, geo: GeoGrid, session: SearchSession,
                 sysids: Sequence[int], keys: np.ndarray, T_f: int,
                 cfg: ControlConfig | None = None) -> None:
        assert session.R == 1 and len(sysids) == session.N
        self.link, self.geo, self.session = link, geo, session
        self.sysids, self.keys, self.T_f = list(sysids), keys, T_f
        self.cfg = cfg or ControlConfig()
        self.index = {s: i for i, s in enumerate(self.sysids)}
        self.scans: dict[tuple[int, int], Scan] = {}  # (step, vehicle index) -> scan
        self.late = 0
        self.lost_reasons: dict[int, str] = {}
        self.ignored_scans = 0
        self._centres: dict[tuple[int, int], tuple[float, float]] = {}  # cell -> lat, lon

    # -- helpers ---------------------------------------------------------------------------
    def _collect(self) -> None:
        for scan in self.link.take_scans():
            i = self.index.get(scan.system)
            if i is None:
                self.ignored_scans += 1
                continue
            self.scans[(scan.step, i)] = scan

    def _cell(self, state: int) -> tuple[int, int]:
        x, y, _ = self.session.grid.decode(state)
        return x, y

    def _centre(self, x: int, y: int) -> tuple[float, float]:
        """Latitude, longitude of a cell's centre (the geodesy once per cell)."""
        c = self._centres.get((x, y))
        if c is None:
            lat, lon = self.geo.cell_center(x, y)
            c = self._centres[x, y] = (float(lat), float(lon))
        return c

    def _send_state(self, i: int, state: int) -> None:
        lat, lon = self._centre(*self._cell(state))
        # a waypoint must get through: retry until acknowledged or the vehicle is lost
        self.link.start(action.reposition(self.sysids[i], lat, lon, self.geo.altitude,
                                          timeout=self.cfg.command_timeout, retries=10_000))

    def _alive(self) -> np.ndarray:
        return self.session.fleet.alive[0]

    def _wait_step(self, step: int) -> list[int]:
        """Pump until every live vehicle reported scan ``step`` or is lost; the lost."""
        deadline = self.link.clock() + self.cfg.step_timeout
        while True:
            self._collect()
            missing = [i for i in np.flatnonzero(self._alive()) if (step, i) not in self.scans]
            lost = [i for i in missing if not self.link.vehicles[self.sysids[i]].alive]
            if len(lost) == len(missing):
                for i in lost:
                    self.lost_reasons[i] = self.link.vehicles[self.sysids[i]].lost or "lost"
                return lost
            if self.link.clock() >= deadline:
                for i in missing:
                    if i not in lost:
                        self.lost_reasons[i] = f"no scan of step {step} within {self.cfg.step_timeout:g} s"
                return missing
            self.link.pump(0.005)

    def _apply_scans(self, step: int) -> None:
        ses = self.session
        for i in np.flatnonzero(self._alive()):
            scan = self.scans.pop((step, i), None)
            if scan is None:
                continue
            c = scan.cell_y * ses.grid.Lx + scan.cell_x
            ses.scan(i, np.array([0]), np.array([c]), np.array([bool(scan.detection)]))

    # -- the loop --------------------------------------------------------------------------
    def begin(self) -> None:
        """Send every vehicle its committed first move u(0)."""
        for i in range(self.session.N):
            self._send_state(i, int(self.session.fleet.committed[0, i]))

    def run(self, on_step: Callable[[int, SearchSession, StepReport], None] | None = None) -> None:
        """Fly T_f steps; ``on_step(t, session, report)`` after the deaths of step t are known."""
        ses = self.session
        if self.cfg.slow_search_telemetry:  # positions mattered only to get started
            rates = {m: hz * self.cfg.stream_scale for m, hz in telemetry.SEARCH_STREAMS.items()}
            self.link.run([tx for s in self.sysids for tx in telemetry.request_streams(
                s, rates, timeout=self.cfg.command_timeout, retries=self.cfg.command_retries)],
                20.0)
        if on_step:
            on_step(0, ses, StepReport(0, int(self._alive().sum()), 0))
        if not self.cfg.strict:
            self._run_async(on_step)
            return
        self.begin()
        for t in range(self.T_f):
            self._strict_step(t, on_step)
        # deaths of the last step: a survivor reports one more scan (the world stops
        # shooting after T_f), a shot-down vehicle does not
        lost = self._wait_step(self.T_f + 1)
        self._kill(lost)
        if on_step:
            on_step(self.T_f, ses, StepReport(self.T_f, int(self._alive().sum()), self.late,
                                              [self.sysids[i] for i in lost]))

    def _kill(self, lost: list[int]) -> None:
        killed = np.zeros_like(self.session.fleet.alive)
        killed[0, lost] = True
        self.session.fleet.alive &= ~killed

    def _strict_step(self, t: int, on_step) -> None:
        ses = self.session
        lost = self._wait_step(t + 1)  # deaths of step t: no scan of step t + 1
        self._kill(lost)
        if on_step and t > 0:
            on_step(t, ses, StepReport(t, int(self._alive().sum()), self.late,
                                       [self.sysids[i] for i in lost]))
        decided = ses.decide(self.keys[t])
        for i in np.flatnonzero(self._alive()):
            self._send_state(i, int(decided[0, i]))
        ses.advance()
        self._apply_scans(t + 1)
        ses.t += 1

    # -- free-running: every vehicle on its own clock ---------------------------------------
    def _run_async(self, on_step) -> None:
        """Each vehicle is sent its next waypoint the moment it reports the scan of its
        current one, and its decision after that is made at once, from the maps as they
        are then: the team never waits for its slowest member. A decision that was not
        ready when its vehicle arrived is counted late."""
        ses, N, T_f = self.session, self.session.N, self.T_f
        grid = ses.grid
        step = [0] * N  # last scan applied, per vehicle
        ready: dict[int, tuple[int, float]] = {}  # vehicle -> (state after next, time decided)
        clock = self.link.clock

        def decide_for(i: int) -> None:
            k = step[i]
            keys = self.keys[min(k, T_f - 1)][None, [i]]
            d = decide(grid, ses.params, ses.maps, ses.fleet.committed, ses.fleet.alive, k, keys,
                       who=np.array([i]))
            ready[i] = (int(d[0, 0]), clock())

        for i in range(N):
            decide_for(i)
        self.begin()
        rows_done = 0
        progress_at = [clock()] * N  # when each vehicle last reported a scan
        while True:
            arrived = clock()
            self.link.pump(0.005)
            for scan in self.link.take_scans():
                i = self.index.get(scan.system)
                if i is None or not ses.fleet.alive[0, i] or scan.step != step[i] + 1:
                    self.ignored_scans += 1
                    continue
                step[i] = scan.step
                progress_at[i] = arrived
                # the vehicle is over its committed cell: it moves on at once
                ses.fleet.current[0, i] = ses.fleet.committed[0, i]
                c = scan.cell_y * grid.Lx + scan.cell_x
                ses.scan(i, np.array([0]), np.array([c]), np.array([bool(scan.detection)]))
                if step[i] >= T_f:
                    continue
                nxt, when = ready.pop(i)
                if when > arrived:
                    self.late += 1
                ses.fleet.committed[0, i] = nxt
                self._send_state(i, nxt)
                decide_for(i)
            now = clock()
            for i in range(N):
                v = self.link.vehicles[self.sysids[i]]
                if ses.fleet.alive[0, i] and not v.alive:
                    ses.fleet.alive[0, i] = False
                    self.lost_reasons[i] = v.lost or "lost"
                elif (ses.fleet.alive[0, i] and step[i] < T_f
                      and now - progress_at[i] > self.cfg.step_timeout):
                    ses.fleet.alive[0, i] = False  # heard, but no longer searching
                    self.lost_reasons[i] = (f"no scan after step {step[i]} within "
                                            f"{self.cfg.step_timeout:g} s")
            live = np.flatnonzero(ses.fleet.alive[0])
            level = min((step[i] for i in live), default=T_f)
            while rows_done < level:
                rows_done += 1
                ses.t = rows_done
                if on_step:
                    on_step(rows_done, ses, StepReport(rows_done, len(live), self.late))
            if level >= T_f:
                return
