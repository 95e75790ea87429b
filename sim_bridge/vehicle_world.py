"""What the built-in vehicles' worlds share: the clock's pace, arrival, what they did."""

from __future__ import annotations

import math
import threading
from dataclasses import dataclass, field

from fake_autopilot.vehicle import Vehicle
from mission_ctrl.search.fleet import start_states

from .scenario import Scenario

DT = 0.1  # s of simulated time per physics step of the lockstep world
SETUP_SPEEDUP = 5.0  # clock rate until every vehicle is airborne: arming and takeoff
# exchanges happen in wall time, and ArduPilot disarms 10 s (simulated) after arming
CLIMB_SPEEDUP = 40.0  # then at most this until every vehicle is over its first cell: the
# ground's last setup exchanges are in wall time too, and an unbounded clock (a thousand
# times real time with a few vehicles) would spend tens of simulated seconds on each
WAIT_POLL = 0.05  # s: longest sleep while the world waits for the ground (it is woken
# by the vehicles' I/O thread whenever they heard something)
# A lockstep clock runs at tens of times real time while the vehicles fly (about 40x with
# 100 vehicles, faster with fewer), and everything periodic is in simulated time: without
# these the ground would parse some 25 messages per vehicle and step, of which it needs 2
# (the scan and the waypoint's ack). Telemetry rates are scaled down (positions at 0.1 Hz
# of simulated time during the search, a few per wall second) and heartbeats kept to at
# most 5 per wall second per component (every event still beats at once: arming, modes,
# the shot-down vehicle's last word).
LOCKSTEP_STREAM_SCALE = 0.1
LOCKSTEP_HEARTBEAT_S = 0.2


def at_target(v: Vehicle, radius: float) -> bool:
    """Within ``radius`` m of its guided target, and at its altitude (lock held)."""
    tgt = v.navigator.guided
    return tgt is not None and (
        math.hypot(tgt[0] - v.state.north, tgt[1] - v.state.east) <= radius
        and abs(tgt[2] - v.state.up) <= 1.5)


class WorldError(RuntimeError):
    """The world gave up waiting (the ground stopped answering)."""


@dataclass
class WorldState:
    """What the world did, for the summary."""

    step: int = 0
    scans: int = 0
    kills: list[tuple[int, int, str]] = field(default_factory=list)  # (step, index, reason)
    abandoned: list[tuple[int, int, str]] = field(default_factory=list)  # (step, index, why)
    done: threading.Event = field(default_factory=threading.Event)
    error: str | None = None


def first_cells_of(s: Scenario) -> list[tuple[int, int]]:
    """lambda(1) of every vehicle: the cell its first move u(0) enters."""
    grid = s.search.grid()
    first = [grid.succ[x, grid.first_move(int(x))] for x in start_states(grid, s.search.N)]
    return [grid.decode(int(x))[:2] for x in first]
