"""The telemetry service (ground side): ask for the streams the planner needs.

Real ArduCopter streams nothing until asked (its stream-rate parameters default to 0), so
the ground requests each message it uses with MAV_CMD_SET_MESSAGE_INTERVAL.
"""

from __future__ import annotations

from coopsearch_dialect import mavlink

from .command import CommandTx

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


def set_message_interval(sysid: int, msg_id: int, hz: float, **kw) -> CommandTx:
    interval = -1.0 if hz <= 0 else 1e6 / hz
    return CommandTx(sysid, mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, [float(msg_id), interval], **kw)


def request_streams(sysid: int, streams: dict[int, float] | None = None, **kw) -> list[CommandTx]:
    return [set_message_interval(sysid, m, hz, **kw) for m, hz in (streams or STREAMS).items()]
