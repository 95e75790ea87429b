"""The search sensor: a payload component of the vehicle's system with its own heartbeat.

The world (``sim_bridge``) decides when the vehicle is over a cell and what the sensor
reads, and calls :meth:`SensorComponent.report`. Each scan goes out as COOPSEARCH_SCAN
with a session number and a sequence number and is repeated (with back-off) until the
ground answers COOPSEARCH_SCAN_ACK (``coopsearch_dialect.ScanSender``, the protocol's
sending half); the ground drops repeats by sequence number
(``coopsearch_dialect.ScanReceiver``). So under packet loss no scan is lost while the
vehicle lives, and none is counted twice. COOPSEARCH_SENSOR_STATUS (with every payload
heartbeat and on :meth:`SensorComponent.mark_step`) tells how many scans exist, so the
ground also knows when it has the last ones.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Any, Callable, Iterable

from coopsearch_dialect import ScanSender
from coopsearch_dialect import mavlink as mav

from . import Service


@dataclass(frozen=True)
class Reading:
    """What a world hook returns for one scanned cell."""

    cell_x: int
    cell_y: int
    detection: bool
    value: float = math.nan
    step: int = 0


SensorHook = Callable[[Any, float], Iterable[Reading] | None]


class SensorComponent(Service):
    """Payload component (default MAV_COMP_ID_ONBOARD_COMPUTER) that reports scans."""

    def __init__(self, vehicle: Any, component: int, retry_s: float = 0.2, max_retry_s: float = 0.5) -> None:
        super().__init__(vehicle)
        self.component = component
        self.sender = ScanSender(retry_s, max(retry_s, max_retry_s))
        self.next_hb_sim = 0.0
        self.last_hb_wall = 0.0
        self.hook: SensorHook | None = None
        self.step_marked = 0

    def attach(self, hook: SensorHook | None) -> None:
        """Let the world answer for the sensor: ``hook(vehicle, dt)`` is called after every
        physics sub-step and returns the readings to report (or None)."""
        self.hook = hook

    def handlers(self):
        return {"COOPSEARCH_SCAN_ACK": self.on_ack, "COMMAND_LONG": self.on_command,
                "COMMAND_INT": self.on_command}

    # -- public API -----------------------------------------------------------------------
    def report(self, cell_x: int, cell_y: int, detection: bool | int, value: float = math.nan,
               step: int = 0) -> int:
        """Report one scan of cell (``cell_x``, ``cell_y``); returns its sequence number.

        Thread-safe (takes the vehicle's lock). Ignored (returns -1) once the vehicle
        is dead.
        """
        with self.v.lock:
            return self._report(cell_x, cell_y, detection, value, step)

    def _report(self, cell_x: int, cell_y: int, detection: bool | int, value: float, step: int) -> int:
        v = self.v
        if not v.alive:
            return -1
        lat, lon = v.latlon()
        sender, abandoned = self.sender, self.sender.abandoned
        msg = sender.scan(time.monotonic(), int(v.sim_time * 1e6), step, cell_x, cell_y,
                          int(lat * 1e7), int(lon * 1e7), v.state.up, detection, value)
        v.stats["scans_abandoned"] += sender.abandoned - abandoned
        self.send(msg)
        v.stats["scans_reported"] += 1
        return msg.seq

    def mark_step(self, step: int) -> None:
        """The world finished step ``step``: announce how many scans exist so far
        (COOPSEARCH_SENSOR_STATUS), so the ground can tell it has them all."""
        with self.v.lock:
            self.step_marked = int(step)
            self.send_status()

    def status_message(self) -> Any:
        sender = self.sender
        return mav.MAVLink_coopsearch_sensor_status_message(
            sender.session, sender.seq, self.step_marked, int(self.v.sim_time * 1e6),
            min(sender.unacked, 65535))

    def send_status(self) -> None:
        if self.v.alive:
            self.send(self.status_message())

    @property
    def unacked(self) -> int:
        """Scans sent but not yet acknowledged."""
        return self.sender.unacked

    # -- protocol -------------------------------------------------------------------------
    def on_ack(self, m: Any) -> None:
        outcome = self.sender.on_ack(m)
        key = {"acked": "scans_acked", "duplicate": "scan_ack_duplicate"}.get(outcome, "scan_ack_stale")
        self.v.stats[key] += 1

    def on_command(self, m: Any) -> None:
        if m.target_component != self.component:
            return  # broadcast commands are the autopilot's
        self.send(mav.MAVLink_command_ack_message(m.command, mav.MAV_RESULT_UNSUPPORTED, 0, 0,
                                                  m.get_srcSystem(), m.get_srcComponent()))

    def heartbeat_message(self, status: int | None = None) -> Any:
        return mav.MAVLink_heartbeat_message(
            mav.MAV_TYPE_ONBOARD_CONTROLLER, mav.MAV_AUTOPILOT_INVALID, 0, 0,
            mav.MAV_STATE_ACTIVE if status is None else status, 3)

    def tick(self) -> None:
        if self.hook is not None and self.v.alive:
            for r in self.hook(self.v, self.v.last_dt) or ():
                self._report(r.cell_x, r.cell_y, r.detection, r.value, r.step)
        if self.v.sim_time >= self.next_hb_sim:
            gap = self.v.config.heartbeat_min_wall_s
            if gap and time.monotonic() - self.last_hb_wall < gap:
                return  # as the autopilot's heartbeat: not faster than the wall-clock floor
            self._beat()

    def _beat(self) -> None:
        self.send(self.heartbeat_message())
        self.send(self.status_message())
        self.next_hb_sim = self.v.sim_time + 1.0
        self.last_hb_wall = time.monotonic()

    def wall_tick(self, now: float) -> None:
        if now - self.last_hb_wall >= 1.0:
            self._beat()
        for msg in self.sender.due(now) if self.sender.unacked else ():
            self.send(msg)
            self.v.stats["scans_retransmitted"] += 1
