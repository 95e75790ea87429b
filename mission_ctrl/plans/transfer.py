"""Plans to and from a vehicle over the mission protocol (``coopsearch upload/download``).

A plan file's items become MISSION_ITEM_INT messages in the vehicle's numbering (home as
item 0 for ArduPilot, not for PX4, from the vehicle's own heartbeat); an upload counts only
when the vehicle acknowledged it and a download reads the same items back.

A transfer that failed in a way a second try may mend (the transaction's ``retryable``:
an error the vehicle calls transient, MAV_MISSION_ERROR, OPERATION_CANCELLED or
INVALID_SEQUENCE, or a broken sequence: a jump, an early ack) is run once more, as an
operator would press "upload" again; a vehicle that does not answer, or refuses an item,
fails at once. The error is one line naming the vehicle and what went wrong.
"""

from __future__ import annotations

from dataclasses import replace
from typing import Any, Callable, Sequence

from coopsearch_dialect import mavlink

from ..link import GroundLink, LinkError
from ..link.mission import DownloadTx, UploadTx
from .items import POSITION_COMMANDS, MissionItem, from_int_frame, to_int_frame
from .model import GeoPoint, Plan

FENCE = mavlink.MAV_MISSION_TYPE_FENCE
RALLY = mavlink.MAV_MISSION_TYPE_RALLY
ATTEMPTS = 2  # tries of one transfer whose failure was retryable


def to_wire(items: Sequence[MissionItem]) -> list[Any]:
    """MISSION_ITEM_INT messages of the items (degE7, ``_INT`` frames)."""
    return [
        mavlink.MAVLink_mission_item_int_message(
            0, 0, it.seq, to_int_frame(it.frame), it.command, it.current, it.autocontinue,
            it.param1, it.param2, it.param3, it.param4, it.x_int(), it.y_int(), it.altitude,
            it.mission_type,
        )
        for it in items
    ]


def from_wire(msgs: Sequence[Any]) -> list[MissionItem]:
    """Items of MISSION_ITEM_INT messages, in the files' plain frames."""
    out = []
    for m in msgs:
        frame = from_int_frame(m.frame)
        probe = MissionItem(seq=m.seq, frame=frame, command=m.command)
        lat, lon = (m.x / 1e7, m.y / 1e7) if probe.is_global else (float(m.x), float(m.y))
        out.append(MissionItem(
            seq=m.seq, frame=frame, command=m.command, current=m.current,
            autocontinue=m.autocontinue, param1=m.param1, param2=m.param2, param3=m.param3,
            param4=m.param4, latitude=lat, longitude=lon, altitude=m.z,
            mission_type=getattr(m, "mission_type", 0),
        ))
    return out


def vehicle_uses_home(link: GroundLink, sysid: int) -> bool:
    f = link.vehicles[sysid].flavour
    if f is None:
        raise LinkError(f"vehicle {sysid}: no heartbeat")
    return f.item0_is_home


def run_transfer(link: GroundLink, make: Callable[[], Any], timeout: float = 60.0,
                 attempts: int = ATTEMPTS) -> Any:
    """Run the transaction ``make()`` builds; again (up to ``attempts`` in all) while it
    fails retryably. LinkError (one line, naming the vehicle) when it does not succeed."""
    for attempt in range(1, attempts + 1):
        tx = make()
        try:
            return link.run_one(tx, timeout)
        except LinkError as e:
            if attempt == attempts or not getattr(tx, "retryable", False):
                raise LinkError(f"{e} (all {attempt} tries failed)" if attempt > 1 else str(e)) from None


def upload(link: GroundLink, sysid: int, plan: Plan, fence: bool = False,
           timeout: float = 60.0) -> list[MissionItem]:
    """Write the plan's mission (and, with ``fence``, its geofence and rally points)."""
    with_home = vehicle_uses_home(link, sysid)
    items = plan.vehicle_items(with_home)
    upload_items(link, sysid, to_wire(items), timeout=timeout)
    if fence:
        upload_items(link, sysid, to_wire(plan.fence_items()), FENCE, timeout)
        upload_items(link, sysid, to_wire(plan.rally_items()), RALLY, timeout)
    return items


def upload_items(link: GroundLink, sysid: int, wire: Sequence[Any], mission_type: int = 0,
                 timeout: float = 60.0) -> None:
    """Write MISSION_ITEM_INT messages (seq 0..n-1) as one plan of ``mission_type``."""
    run_transfer(link, lambda: UploadTx(sysid, wire, mission_type), timeout)


def download_items(link: GroundLink, sysid: int, mission_type: int = 0, timeout: float = 60.0) -> list[Any]:
    """The vehicle's plan of ``mission_type`` as MISSION_ITEM_INT messages."""
    return run_transfer(link, lambda: DownloadTx(sysid, mission_type), timeout)


def download(link: GroundLink, sysid: int, timeout: float = 60.0, fence: bool = False,
             **plan_kwargs) -> Plan:
    """Read the vehicle's mission back as a plan (with ``fence``, its geofence and rally
    points too)."""
    with_home = vehicle_uses_home(link, sysid)
    items = from_wire(download_items(link, sysid, timeout=timeout))
    if fence:
        plan_kwargs.setdefault("fence", from_wire(download_items(link, sysid, FENCE, timeout)))
        plan_kwargs.setdefault("rally", from_wire(download_items(link, sysid, RALLY, timeout)))
    v = link.vehicles[sysid]
    if v.vehicle_type is not None:
        plan_kwargs.setdefault("vehicle_type", v.vehicle_type)
    if v.autopilot is not None:
        plan_kwargs.setdefault("firmware_type", v.autopilot)
    if with_home and not items:  # ArduPilot with no mission at all sends none, not even home
        with_home = False
    if not with_home and "home" not in plan_kwargs:
        plan_kwargs["home"] = _home(link, sysid, items)
    return Plan.from_vehicle_items(items, with_home=with_home, **plan_kwargs)


def _home(link: GroundLink, sysid: int, items: Sequence[MissionItem]):
    """The vehicle's home (HOME_POSITION, asked for if need be), else the first position."""
    from ..link.command import CommandTx

    v = link.vehicles[sysid]
    if v.home is None:
        link.run([CommandTx(sysid, mavlink.MAV_CMD_REQUEST_MESSAGE,
                            [float(mavlink.MAVLINK_MSG_ID_HOME_POSITION)], timeout=0.5, retries=3)], 3.0)
        try:
            link.wait_for(lambda: v.home is not None, 1.0, "HOME_POSITION")
        except LinkError:
            pass
    if v.home is not None:
        return GeoPoint(*v.home)
    first = next((it for it in items if it.is_global), None)
    return GeoPoint(first.latitude, first.longitude, 0.0) if first else GeoPoint(0.0, 0.0, 0.0)


def differences(sent: Sequence[MissionItem], got: Sequence[MissionItem],
                with_home: bool = False) -> list[str]:
    """What differs between the items sent and those read back (empty: the same).

    Unused parameters a vehicle does not keep (NaN sent, 0 back, as ArduPilot does), the
    ``current`` flag, the frame of a command with no position (real ArduPilot reads an
    RTL sent in MAV_FRAME_MISSION back in MAV_FRAME_GLOBAL) and, where item 0 is home,
    item 0 (ArduPilot writes its own home there) do not count.
    """
    if len(sent) != len(got):
        return [f"{len(sent)} items sent, {len(got)} read back"]
    out = []
    skip = 1 if with_home else 0
    for a, b in list(zip(sent, got))[skip:]:
        a2 = replace(a, **{f"param{k}": getattr(b, f"param{k}") for k in range(1, 5)
                           if getattr(a, f"param{k}") != getattr(a, f"param{k}")})  # NaN
        if a2.command not in POSITION_COMMANDS and not any(a2.params[4:]) and not any(b.params[4:]):
            a2 = replace(a2, frame=b.frame)
        if not a2.matches(b, ignore_current=True, deg_tol=2e-7):
            out.append(f"item {a.seq}: sent {a}, read back {b}")
    return out
