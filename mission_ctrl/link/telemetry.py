"""The telemetry service (ground side): ask for the streams the planner needs.

Real ArduCopter streams nothing until asked (its stream-rate parameters default to 0), so
the ground requests each message it uses with MAV_CMD_SET_MESSAGE_INTERVAL. A vehicle may
refuse a request (real PX4 answers MAV_RESULT_FAILED for MISSION_CURRENT, which it sends at
a rate of its own): a refusal is an answer, not a failure. The request is done, the
refusal is recorded (:func:`refusals`), and what the ground truly needs (positions, the
home) it waits for afterwards, whatever rate brings it.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from coopsearch_dialect import mavlink

from .command import CommandTx

if TYPE_CHECKING:
    from .ground import GroundLink

# message id -> rate in Hz
STREAMS = {
    mavlink.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: 10.0,
    mavlink.MAVLINK_MSG_ID_EXTENDED_SYS_STATE: 2.0,
    mavlink.MAVLINK_MSG_ID_MISSION_CURRENT: 2.0,
    mavlink.MAVLINK_MSG_ID_SYS_STATUS: 1.0,
    mavlink.MAVLINK_MSG_ID_HOME_POSITION: 0.5,
}


# during the search the ground needs no fast telemetry: scans carry the cells
SEARCH_STREAMS = {
    mavlink.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: 1.0,
    mavlink.MAVLINK_MSG_ID_EXTENDED_SYS_STATE: 0.5,
    mavlink.MAVLINK_MSG_ID_MISSION_CURRENT: 0.5,
    mavlink.MAVLINK_MSG_ID_SYS_STATUS: 0.5,
    mavlink.MAVLINK_MSG_ID_HOME_POSITION: 0.1,
}


# what real PX4 streams unasked on its offboard/API link ("onboard" mode, port 14540 + i),
# up to 100 Hz each, and the search never reads: about 430 of its 500 messages a second.
# Turned off on the ground's own link (PX4 applies an interval to the link it was asked
# on; ArduPilot sends none of these unasked), so that a ground in Python keeps up with a
# team of them on a busy machine instead of dropping their acknowledgements with the rest.
QUIET_STREAMS = (
    mavlink.MAVLINK_MSG_ID_ATTITUDE, mavlink.MAVLINK_MSG_ID_ATTITUDE_QUATERNION,
    mavlink.MAVLINK_MSG_ID_HIGHRES_IMU, mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED,
    mavlink.MAVLINK_MSG_ID_ODOMETRY, mavlink.MAVLINK_MSG_ID_ALTITUDE,
    mavlink.MAVLINK_MSG_ID_DISTANCE_SENSOR, mavlink.MAVLINK_MSG_ID_ATTITUDE_TARGET,
    mavlink.MAVLINK_MSG_ID_POSITION_TARGET_LOCAL_NED, mavlink.MAVLINK_MSG_ID_SERVO_OUTPUT_RAW,
)

# the answers that say "not this stream": the vehicle is there and keeps its own rate
REFUSED = (mavlink.MAV_RESULT_DENIED, mavlink.MAV_RESULT_FAILED, mavlink.MAV_RESULT_UNSUPPORTED,
           mavlink.MAV_RESULT_TEMPORARILY_REJECTED)


def set_message_interval(sysid: int, msg_id: int, hz: float, **kw) -> CommandTx:
    """MAV_CMD_SET_MESSAGE_INTERVAL (param3, the response target, 0: the requester). A
    refusal completes it (``tx.result`` says which); only silence fails it."""
    interval = -1.0 if hz <= 0 else 1e6 / hz
    kw.setdefault("accept", (mavlink.MAV_RESULT_ACCEPTED,) + REFUSED)
    return CommandTx(sysid, mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, [float(msg_id), interval], **kw)


def request_streams(sysid: int, streams: dict[int, float] | None = None, **kw) -> list[CommandTx]:
    return [set_message_interval(sysid, m, hz, **kw) for m, hz in (streams or STREAMS).items()]


def quiet_streams(sysid: int, **kw) -> list[CommandTx]:
    """Interval requests that turn off :data:`QUIET_STREAMS` on this link."""
    return [set_message_interval(sysid, m, 0.0, **kw) for m in QUIET_STREAMS]


def message_name(msg_id: int) -> str:
    cls = mavlink.mavlink_map.get(msg_id)
    return cls.msgname if cls is not None else f"message {msg_id}"


def refusals(txs: list[CommandTx]) -> dict[int, dict[str, int]]:
    """{sysid: {message name: MAV_RESULT}} of the interval requests a vehicle refused."""
    out: dict[int, dict[str, int]] = {}
    for tx in txs:
        if tx.command == mavlink.MAV_CMD_SET_MESSAGE_INTERVAL and tx.result in REFUSED \
                and not tx.error:
            out.setdefault(tx.sysid, {})[message_name(int(tx.params[0]))] = int(tx.result)
    return out


def record_refusals(link: GroundLink, txs: list[CommandTx]) -> dict[int, dict[str, int]]:
    """Note on each vehicle's state the streams it refused (:func:`refusals`); what it had
    not refused before, per vehicle, to be said once."""
    new: dict[int, dict[str, int]] = {}
    for sysid, refused in refusals(txs).items():
        known = link.vehicles[sysid].refused_streams
        fresh = {m: r for m, r in refused.items() if m not in known}
        known.update(refused)
        if fresh:
            new[sysid] = fresh
    return new
