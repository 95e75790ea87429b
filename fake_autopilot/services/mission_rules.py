"""What the vehicle accepts as a mission, fence or rally item (the specific MAV_MISSION_RESULT
otherwise), and how a MISSION_ITEM / MISSION_ITEM_INT becomes a stored item."""

from __future__ import annotations

import math
from typing import Any

from coopsearch_dialect import mavlink as MT

from ..mission_items import MissionItem

TYPES = (MT.MAV_MISSION_TYPE_MISSION, MT.MAV_MISSION_TYPE_FENCE, MT.MAV_MISSION_TYPE_RALLY)
GLOBAL_FRAMES = {MT.MAV_FRAME_GLOBAL, MT.MAV_FRAME_GLOBAL_RELATIVE_ALT, MT.MAV_FRAME_GLOBAL_INT,
                 MT.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, MT.MAV_FRAME_GLOBAL_TERRAIN_ALT,
                 MT.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT}
FRAMES = GLOBAL_FRAMES | {MT.MAV_FRAME_MISSION}
POSITIONAL = {MT.MAV_CMD_NAV_WAYPOINT, MT.MAV_CMD_NAV_LOITER_UNLIM, MT.MAV_CMD_NAV_LOITER_TURNS,
              MT.MAV_CMD_NAV_LOITER_TIME, MT.MAV_CMD_NAV_LAND, MT.MAV_CMD_NAV_TAKEOFF,
              MT.MAV_CMD_NAV_LOITER_TO_ALT, MT.MAV_CMD_NAV_CONTINUE_AND_CHANGE_ALT,
              MT.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION, MT.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION,
              MT.MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION, MT.MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION,
              MT.MAV_CMD_NAV_FENCE_RETURN_POINT, MT.MAV_CMD_NAV_RALLY_POINT}
INT32 = (-2**31, 2**31 - 1)  # x, y go back to the ground as int32 (MISSION_ITEM_INT)


def _located(it: MissionItem) -> bool:
    """Whether the item's x, y, z are a position: a navigation item, a region of interest,
    or a home given by its coordinates (param1 = 0; 1 means "here")."""
    return (it.command in POSITIONAL or it.command == MT.MAV_CMD_DO_SET_ROI_LOCATION
            or (it.command == MT.MAV_CMD_DO_SET_HOME and it.param1 == 0))


MISSION_COMMANDS = {MT.MAV_CMD_NAV_WAYPOINT, MT.MAV_CMD_NAV_LOITER_UNLIM, MT.MAV_CMD_NAV_LOITER_TURNS,
                    MT.MAV_CMD_NAV_LOITER_TIME, MT.MAV_CMD_NAV_RETURN_TO_LAUNCH, MT.MAV_CMD_NAV_LAND,
                    MT.MAV_CMD_NAV_TAKEOFF, MT.MAV_CMD_NAV_LOITER_TO_ALT,
                    MT.MAV_CMD_NAV_CONTINUE_AND_CHANGE_ALT, MT.MAV_CMD_NAV_DELAY, MT.MAV_CMD_DO_CHANGE_SPEED,
                    MT.MAV_CMD_DO_JUMP, MT.MAV_CMD_DO_SET_HOME, MT.MAV_CMD_DO_SET_ROI,
                    MT.MAV_CMD_DO_SET_ROI_LOCATION, MT.MAV_CMD_DO_SET_ROI_NONE, MT.MAV_CMD_DO_MOUNT_CONTROL,
                    MT.MAV_CMD_DO_DIGICAM_CONTROL, MT.MAV_CMD_DO_SET_CAM_TRIGG_DIST,
                    MT.MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW, MT.MAV_CMD_IMAGE_START_CAPTURE,
                    MT.MAV_CMD_IMAGE_STOP_CAPTURE, MT.MAV_CMD_CONDITION_DELAY, MT.MAV_CMD_CONDITION_YAW,
                    MT.MAV_CMD_DO_VTOL_TRANSITION, MT.MAV_CMD_DO_SET_SERVO, MT.MAV_CMD_DO_LAND_START}
FENCE_COMMANDS = {MT.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION,
                  MT.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION, MT.MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION,
                  MT.MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION, MT.MAV_CMD_NAV_FENCE_RETURN_POINT}
RALLY_COMMANDS = {MT.MAV_CMD_NAV_RALLY_POINT}
COMMANDS = {MT.MAV_MISSION_TYPE_MISSION: MISSION_COMMANDS, MT.MAV_MISSION_TYPE_FENCE: FENCE_COMMANDS,
            MT.MAV_MISSION_TYPE_RALLY: RALLY_COMMANDS}


def decode_item(m: Any, mission_type: int) -> MissionItem:
    """The stored form of a MISSION_ITEM_INT (or legacy MISSION_ITEM: degrees to degE7)."""
    if m.get_type() == "MISSION_ITEM":
        ok = math.isfinite(m.x) and math.isfinite(m.y)
        x = int(round(m.x * 1e7)) if ok and abs(m.x) < 1000 else (2**31 - 1)
        y = int(round(m.y * 1e7)) if ok and abs(m.y) < 1000 else (2**31 - 1)
        if m.frame == MT.MAV_FRAME_MISSION:
            x, y = 0, 0
    else:
        x, y = m.x, m.y
    return MissionItem(m.seq, m.frame, m.command, m.current, m.autocontinue, m.param1, m.param2,
                       m.param3, m.param4, x, y, m.z, mission_type)


def validate_item(it: MissionItem, mtype: int, item0_is_home: bool) -> int:
    """MAV_MISSION_RESULT for one item (ACCEPTED if it can be stored)."""
    if item0_is_home and mtype == MT.MAV_MISSION_TYPE_MISSION and it.seq == 0:
        return MT.MAV_MISSION_ACCEPTED  # overwritten with home anyway
    if it.command not in COMMANDS[mtype]:
        return MT.MAV_MISSION_UNSUPPORTED
    if it.frame not in FRAMES:
        return MT.MAV_MISSION_UNSUPPORTED_FRAME
    if not (INT32[0] <= it.x <= INT32[1]):  # a legacy item's degrees beyond int32 degE7
        return MT.MAV_MISSION_INVALID_PARAM5_X
    if not (INT32[0] <= it.y <= INT32[1]):
        return MT.MAV_MISSION_INVALID_PARAM6_Y
    if _located(it) and it.frame in GLOBAL_FRAMES:
        if not (-900_000_000 <= it.x <= 900_000_000):
            return MT.MAV_MISSION_INVALID_PARAM5_X
        if not (-1_800_000_000 <= it.y <= 1_800_000_000):
            return MT.MAV_MISSION_INVALID_PARAM6_Y
        if not math.isfinite(it.z) or abs(it.z) > 100_000:
            return MT.MAV_MISSION_INVALID_PARAM7
    for i, p in enumerate((it.param1, it.param2, it.param3, it.param4)):
        if math.isinf(p):
            return MT.MAV_MISSION_INVALID_PARAM1 + i
    if it.command == MT.MAV_CMD_DO_JUMP and not math.isfinite(it.param1):
        return MT.MAV_MISSION_INVALID_PARAM1
    return MT.MAV_MISSION_ACCEPTED
