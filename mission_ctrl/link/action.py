"""The action service (ground side): arm, modes, takeoff, reposition, RTL, land.

Each function returns a :class:`CommandTx` for :meth:`GroundLink.run`; the flavour of the
vehicle (from its heartbeat) picks the mode numbers.
"""

from __future__ import annotations

import math

from coopsearch_dialect import mavlink

from .command import CommandTx
from .flavours import ARDUCOPTER, Flavour
from .heartbeat import VehicleState

NAN = math.nan


def arm(sysid: int, force: bool = False, **kw) -> CommandTx:
    return CommandTx(sysid, mavlink.MAV_CMD_COMPONENT_ARM_DISARM,
                     [1.0, 21196.0 if force else 0.0], **kw)


def disarm(sysid: int, **kw) -> CommandTx:
    return CommandTx(sysid, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, [0.0, 0.0], **kw)


def set_mode(sysid: int, flavour: Flavour, mode: str, **kw) -> CommandTx:
    return CommandTx(sysid, mavlink.MAV_CMD_DO_SET_MODE, list(flavour.set_mode_params(mode)), **kw)


def takeoff(sysid: int, altitude: float, default: float = NAN, **kw) -> CommandTx:
    """MAV_CMD_NAV_TAKEOFF to ``altitude`` (param7, in the flavour's frame) here: yaw and
    lat/lon are ``default``, the flavour's "the vehicle's own" (:attr:`Flavour.default_param`)."""
    return CommandTx(sysid, mavlink.MAV_CMD_NAV_TAKEOFF, [0.0, 0.0, 0.0] + [default] * 3 + [altitude],
                     **kw)


def reposition(sysid: int, lat: float, lon: float, alt: float, yaw: float = NAN,
               speed: float = -1.0, frame: int = mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
               **kw) -> CommandTx:
    """MAV_CMD_DO_REPOSITION as COMMAND_INT (GUIDED goto); ``alt`` in ``frame``."""
    return CommandTx(
        sysid, mavlink.MAV_CMD_DO_REPOSITION,
        [speed, float(mavlink.MAV_DO_REPOSITION_FLAGS_CHANGE_MODE), 0.0, yaw, lat, lon, alt],
        frame=frame, **kw,
    )


def goto(v: VehicleState, lat: float, lon: float, above_home: float, **kw) -> CommandTx:
    """DO_REPOSITION of vehicle ``v`` to ``above_home`` metres over (lat, lon), in the
    altitude frame its flavour reads (FlavourError: PX4 with no home position yet)."""
    frame, z = (v.flavour or ARDUCOPTER).goto_altitude(above_home, v.home[2] if v.home else None)
    return reposition(v.sysid, lat, lon, z, frame=frame, **kw)


def change_speed(sysid: int, speed: float, **kw) -> CommandTx:
    return CommandTx(sysid, mavlink.MAV_CMD_DO_CHANGE_SPEED, [1.0, speed, -1.0, 0.0], **kw)


def return_to_launch(sysid: int, **kw) -> CommandTx:
    return CommandTx(sysid, mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH, [], **kw)


def land(sysid: int, **kw) -> CommandTx:
    return CommandTx(sysid, mavlink.MAV_CMD_NAV_LAND, [], **kw)


def mission_start(sysid: int, first: int = 0, last: int = 0, **kw) -> CommandTx:
    return CommandTx(sysid, mavlink.MAV_CMD_MISSION_START, [float(first), float(last)], **kw)


def terminate(sysid: int, **kw) -> CommandTx:
    """MAV_CMD_DO_FLIGHTTERMINATION: how the world shoots down an external vehicle."""
    return CommandTx(sysid, mavlink.MAV_CMD_DO_FLIGHTTERMINATION, [1.0], **kw)
