"""HEARTBEAT service: 1 Hz, at once on every arm or mode change, and GCS tracking.

The period is one second of simulated time, but never longer than one second of wall
time, so a lockstep run paused between steps still looks alive to ground stations
(MAVSDK drops a system 3 s after its last component-1 heartbeat); with
``VehicleConfig.heartbeat_min_wall_s`` it is also never shorter than that in wall time.
"""

from __future__ import annotations

import time
from typing import Any

from coopsearch_dialect import mavlink as mav

from . import Service


class HeartbeatService(Service):
    """Sends the autopilot component's heartbeat and notes ground stations that beat."""

    period_s = 1.0

    def __init__(self, vehicle: Any) -> None:
        super().__init__(vehicle)
        self.next_sim = 0.0
        self.last_wall = 0.0

    def handlers(self):
        return {"HEARTBEAT": self.on_heartbeat}

    def on_heartbeat(self, msg: Any) -> None:
        if msg.type == mav.MAV_TYPE_GCS:
            self.v.gcs_seen[(msg.get_srcSystem(), msg.get_srcComponent())] = time.monotonic()

    def message(self) -> Any:
        v = self.v
        armed = v.armed or (v.terminated and v.flavour.terminated_reports_armed)
        return mav.MAVLink_heartbeat_message(
            v.mav_type, v.flavour.autopilot, v.flavour.base_mode(v.mode, armed),
            v.mode.custom_mode, v.system_status(), 3)

    def send_now(self) -> None:
        self.send(self.message())
        self.next_sim = self.v.sim_time + self.period_s
        self.last_wall = time.monotonic()

    def tick(self) -> None:
        if self.v.sim_time >= self.next_sim:
            gap = self.v.config.heartbeat_min_wall_s
            if gap and time.monotonic() - self.last_wall < gap:
                return  # beat again once the wall-clock floor has passed
            self.send_now()

    def wall_tick(self, now: float) -> None:
        if now - self.last_wall >= self.period_s:
            self.send_now()
