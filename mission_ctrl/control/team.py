"""Bringing a team up to its start cells, and home again.

:func:`prepare_team` takes every vehicle from the ground to its start cell (heartbeat,
streams, GUIDED, arming with retries, takeoff at the flavour's altitude frame); the search
loop (:mod:`.loop`) then flies it; :func:`return_team` sends the survivors home.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable, Sequence

from coopsearch_dialect import mavlink

from ..geo import GeoGrid
from ..link import GroundLink, LinkError
from ..link import action, telemetry
from ..link.command import CommandTx, result_name


NOT_READY = (
    mavlink.MAV_RESULT_TEMPORARILY_REJECTED,
    mavlink.MAV_RESULT_DENIED,
    mavlink.MAV_RESULT_FAILED,
)


# a takeoff refused because the vehicle disarmed itself meanwhile: the fake and PX4 say
# DENIED, real ArduCopter FAILED; either way the vehicle is armed again and retried
DISARMED_TAKEOFF = (mavlink.MAV_RESULT_DENIED, mavlink.MAV_RESULT_FAILED)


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
    quiet_streams: bool = True  # turn off the high-rate streams the search never reads
    # (telemetry.QUIET_STREAMS); off when a ground station watches through this link
    command_timeout: float = 0.3  # s before a command without ack is sent again
    command_retries: int = 40  # at 50% loss each way a round trip fails 3 times in 4:
    # 21 tries left one setup command in 400 unanswered, 41 one in 100,000


class ArmTx(CommandTx):
    """Arm, retrying while the vehicle says it is not ready (estimator settling etc.)."""

    def __init__(self, sysid: int, timeout: float, retry: float, ack_timeout: float = 0.3) -> None:
        # unanswered tries are repeated until the deadline, like refusals, through a
        # silence too (a vehicle still starting up, a busy machine): the deadline bounds it
        super().__init__(sysid, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, [1.0, 0.0],
                         timeout=ack_timeout, retries=10**6, through_silence=True)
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


def setup_command_kw(cfg: ControlConfig) -> dict:
    """How the setup's commands are sent: a vehicle that falls silent for a while in its
    setup (a PX4 still starting its modules, a SITL starved on a busy machine) is asked
    again until the retries run out, not dropped at the heartbeat timeout."""
    return {"timeout": cfg.command_timeout, "retries": cfg.command_retries, "through_silence": True}


def request_telemetry(link: GroundLink, sysids: Sequence[int], rates: dict[int, float], kw: dict,
                      say: Callable[[str], None] = lambda s: None) -> None:
    """Ask every vehicle for the streams at ``rates``; a refused stream is recorded on the
    vehicle's state and said once, an unanswered request fails (LinkError)."""
    txs = [tx for s in sysids for tx in telemetry.request_streams(s, rates, **kw)]
    _run_all(link, txs, 20.0, "requesting telemetry")
    for sysid, new in telemetry.record_refusals(link, txs).items():
        say(f"vehicle {sysid} keeps its own rate of " + ", ".join(
            f"{m} ({result_name(r)})" for m, r in new.items()))


def prepare_team(
    link: GroundLink, sysids: Sequence[int], geo: GeoGrid, start_cells: Sequence[tuple[int, int]],
    cfg: ControlConfig | None = None, log: Callable[[str], None] | None = None,
) -> None:
    """Heartbeats, streams, GUIDED, arm, take off, fly to the start cells."""
    cfg = cfg or ControlConfig()
    say = log or (lambda s: None)
    if cfg.quiet_streams:  # a PX4 floods its link before anything is asked: read none of that
        link.transport.skip = frozenset(telemetry.QUIET_STREAMS)
    link.wait_heartbeats(cfg.heartbeat_wait)
    link.wait_booted(cfg.heartbeat_wait + 15.0)
    say(f"{len(sysids)} vehicles answering")
    kw = setup_command_kw(cfg)
    loud = [s for s in sysids if _flavour(link, s).streams_unasked]
    if cfg.quiet_streams and loud:  # first: a PX4's unasked flood is what drowns the answers
        link.run([tx for s in loud for tx in telemetry.quiet_streams(
            s, timeout=cfg.command_timeout, retries=3)], 5.0)  # best effort: a courtesy
    rates = {m: hz * cfg.stream_scale for m, hz in telemetry.STREAMS.items()}
    request_telemetry(link, sysids, rates, kw, say)
    link.wait_for(lambda: all(link.vehicles[s].lat is not None for s in sysids), 20.0,
                  "positions from every vehicle")
    # an AMSL takeoff altitude needs the home altitude: wait for HOME_POSITION
    needs_home = [s for s in sysids if _flavour(link, s).takeoff_altitude_amsl]
    link.wait_for(lambda: all(link.vehicles[s].home is not None for s in needs_home), 20.0,
                  "the home position of vehicle(s) " + ", ".join(map(str, needs_home)))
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
    param7 = f.takeoff_altitude(geo.altitude, v.home[2] if v.home else 0.0)
    return action.takeoff(sysid, param7, f.default_param, **kw)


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
        if attempt == 2 or any(t.result not in DISARMED_TAKEOFF for t in failed):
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
        txs.append(link.start(action.goto(link.vehicles[s], float(lat), float(lon), geo.altitude,
                                          **setup_command_kw(cfg))))
    link.run(txs, 20.0)
    return txs


def return_team(link: GroundLink, sysids: Sequence[int], timeout: float = 20.0) -> list[str]:
    """RTL every vehicle still alive; returns the errors (a failed RTL is not fatal)."""
    txs = [action.return_to_launch(s, timeout=0.3, retries=30) for s in sysids
           if link.vehicles[s].alive]
    link.run(txs, timeout)
    # a repeated RTL (its first ack lost) is refused once the vehicle has landed: it is home
    home = {tx.sysid for tx in txs if tx.result == mavlink.MAV_RESULT_DENIED
            and not link.vehicles[tx.sysid].armed}
    return [f"vehicle {tx.sysid}: {tx.error}" for tx in txs if tx.error and tx.sysid not in home]

