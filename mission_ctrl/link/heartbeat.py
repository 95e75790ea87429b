"""The heartbeat service (ground side): who is there, and in what state.

Each vehicle's messages are folded into its :class:`VehicleState`; whether it is lost is
decided by :mod:`.liveness`. The ground sends its own GCS heartbeat twice a second (ground
stations send one a second; twice keeps a lossy link clear of the vehicles' link-loss
failsafes).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from coopsearch_dialect import mavlink

from .flavours import Flavour, flavour_of
from .liveness import HEARTBEAT_TIMEOUT, Loss

GCS_HEARTBEAT_PERIOD = 0.5  # s: twice a second, so that at 50% loss each way a vehicle
# still hears one in 20 tries before its link-loss failsafe (10 s) gives up on its ground
__all__ = ["GCS_HEARTBEAT_PERIOD", "HEARTBEAT_TIMEOUT", "VehicleState", "gcs_heartbeat",
           "says_terminated", "update_state"]


@dataclass
class VehicleState:
    """What the ground knows of one vehicle, from its messages."""

    sysid: int
    heard: bool = False
    last_seen: float = -1.0  # time of the last message of any kind
    last_heartbeat: float = -1.0
    autopilot: int | None = None
    vehicle_type: int | None = None
    base_mode: int = 0
    custom_mode: int = 0
    system_status: int = 0
    loss: Loss | None = None  # set by the link's liveness policy
    lat: float | None = None  # degrees, GLOBAL_POSITION_INT
    lon: float | None = None
    relative_alt: float | None = None  # m
    heading: float | None = None  # degrees
    position_time: float = -1.0
    landed_state: int | None = None
    mission_current: int | None = None
    reached: list[int] = field(default_factory=list)
    statustext: list[str] = field(default_factory=list)
    home: tuple[float, float, float] | None = None  # lat, lon, AMSL alt
    refused_streams: dict[str, int] = field(default_factory=dict)  # message -> MAV_RESULT

    @property
    def armed(self) -> bool:
        return bool(self.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED)

    @property
    def flavour(self) -> Flavour | None:
        if self.autopilot is None:
            return None
        return flavour_of(self.autopilot, self.vehicle_type or 0)

    @property
    def mode(self) -> str:
        f = self.flavour
        return f.mode_name(self.custom_mode) if f else "?"

    @property
    def lost(self) -> str | None:
        """Why the vehicle is lost, in words (None: it is not)."""
        return None if self.loss is None else str(self.loss)

    @property
    def lost_at(self) -> float | None:
        return None if self.loss is None else self.loss.at

    @property
    def alive(self) -> bool:
        return self.heard and self.loss is None


def update_state(v: VehicleState, msg: Any, now: float) -> None:
    """Fold one message from the vehicle into its state (autopilot component only)."""
    v.last_seen = now
    v.heard = True
    t = msg.get_type()
    if msg.get_srcComponent() != mavlink.MAV_COMP_ID_AUTOPILOT1 and t != "STATUSTEXT":
        return
    if t == "HEARTBEAT":
        if msg.type == mavlink.MAV_TYPE_GCS:
            return
        v.last_heartbeat = now
        v.autopilot, v.vehicle_type = msg.autopilot, msg.type
        v.base_mode, v.custom_mode, v.system_status = msg.base_mode, msg.custom_mode, msg.system_status
    elif t == "GLOBAL_POSITION_INT":
        v.lat, v.lon = msg.lat / 1e7, msg.lon / 1e7
        v.relative_alt = msg.relative_alt / 1000.0
        v.heading = msg.hdg / 100.0 if msg.hdg != 65535 else None
        v.position_time = now
    elif t == "EXTENDED_SYS_STATE":
        v.landed_state = msg.landed_state
    elif t == "MISSION_CURRENT":
        v.mission_current = msg.seq
    elif t == "MISSION_ITEM_REACHED":
        v.reached.append(msg.seq)
    elif t == "HOME_POSITION":
        v.home = (msg.latitude / 1e7, msg.longitude / 1e7, msg.altitude / 1000.0)
    elif t == "STATUSTEXT":
        v.statustext = (v.statustext + [msg.text])[-20:]


def says_terminated(msg: Any) -> bool:
    """A vehicle's HEARTBEAT in MAV_STATE_FLIGHT_TERMINATION: its last word."""
    return (msg.get_type() == "HEARTBEAT" and msg.get_srcComponent() == mavlink.MAV_COMP_ID_AUTOPILOT1
            and msg.type != mavlink.MAV_TYPE_GCS
            and msg.system_status == mavlink.MAV_STATE_FLIGHT_TERMINATION)


def gcs_heartbeat() -> Any:
    return mavlink.MAVLink_heartbeat_message(
        mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, mavlink.MAV_STATE_ACTIVE, 3
    )
