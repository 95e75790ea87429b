"""Command service: COMMAND_LONG and COMMAND_INT with COMMAND_ACK, legacy SET_MODE,
and SET_POSITION_TARGET_GLOBAL_INT.

Each supported MAV_CMD has one handler returning a MAV_RESULT, registered in the table
:data:`COMMANDS` by the :func:`handles` decorator. Unknown commands get
MAV_RESULT_UNSUPPORTED; commands not allowed in the current state get DENIED (or
FAILED where the real autopilot says so, e.g. ArduPilot's arming checks). Unused
parameters may be NaN, as MAVSDK sends them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Callable

from coopsearch_dialect import mavlink as mav

from .. import flavours as fl
from . import Service

R = mav
FORCE_MAGIC = 21196.0


@dataclass
class Cmd:
    """A command independent of its carrier (COMMAND_LONG or COMMAND_INT)."""

    command: int
    p: tuple[float, float, float, float, float, float, float]  # params 1..7 (lat/lon in deg)
    frame: int
    is_int: bool
    src: tuple[int, int]

    def param(self, i: int, default: float | None = None) -> float | None:
        v = self.p[i - 1]
        return default if not math.isfinite(v) else v


Handler = Callable[["CommandService", Cmd], int]

# MAV_CMD -> handler, filled by @handles below: adding a command is one decorated method
COMMANDS: dict[int, Handler] = {}


def handles(*commands: int) -> Callable[[Handler], Handler]:
    """Decorator: the method handles the MAV_CMDs ``commands`` and returns a MAV_RESULT."""

    def register(fn: Handler) -> Handler:
        for c in commands:
            if c in COMMANDS:
                raise ValueError(f"MAV_CMD {c} has two handlers")
            COMMANDS[c] = fn
        return fn

    return register


class CommandService(Service):
    """Dispatches commands to the handlers of :data:`COMMANDS` and acknowledges each one."""

    def handlers(self):
        return {
            "COMMAND_LONG": self.on_command_long,
            "COMMAND_INT": self.on_command_int,
            "SET_MODE": self.on_set_mode,
            "SET_POSITION_TARGET_GLOBAL_INT": self.on_position_target,
        }

    # -- carriers -------------------------------------------------------------------------
    def on_command_long(self, m: Any) -> None:
        p = (m.param1, m.param2, m.param3, m.param4, m.param5, m.param6, m.param7)
        self.execute(Cmd(m.command, p, mav.MAV_FRAME_GLOBAL, False, (m.get_srcSystem(), m.get_srcComponent())))

    def on_command_int(self, m: Any) -> None:
        # x/y carry lat/lon in degE7 for global frames
        glob = m.frame in (mav.MAV_FRAME_GLOBAL, mav.MAV_FRAME_GLOBAL_INT, mav.MAV_FRAME_GLOBAL_RELATIVE_ALT,
                           mav.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, mav.MAV_FRAME_GLOBAL_TERRAIN_ALT,
                           mav.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT)
        x = m.x / 1e7 if glob else float(m.x)
        y = m.y / 1e7 if glob else float(m.y)
        if glob and m.x == 0 and m.y == 0:
            x = y = math.nan
        p = (m.param1, m.param2, m.param3, m.param4, x, y, m.z)
        self.execute(Cmd(m.command, p, m.frame, True, (m.get_srcSystem(), m.get_srcComponent())))

    def execute(self, c: Cmd) -> None:
        handler = COMMANDS.get(c.command)
        if handler is None:
            result = mav.MAV_RESULT_UNSUPPORTED
            self.v.stats["cmd_unsupported"] += 1
        else:
            try:
                result = handler(self, c)
            except (ValueError, OverflowError):  # absurd numbers in a parameter
                self.v.stats["rx_invalid_field"] += 1
                result = mav.MAV_RESULT_DENIED
        self.send(mav.MAVLink_command_ack_message(c.command, result, 0, 0, c.src[0], c.src[1]))
        for fn in self.v.after_ack:
            fn()
        self.v.after_ack.clear()

    # -- handlers -------------------------------------------------------------------------
    @handles(mav.MAV_CMD_COMPONENT_ARM_DISARM)
    def arm_disarm(self, c: Cmd) -> int:
        arm = c.param(1)
        force = c.param(2) == FORCE_MAGIC
        if arm == 1.0:
            return self.v.arm(force=force)
        if arm == 0.0:
            return self.v.disarm(force=force)
        return R.MAV_RESULT_DENIED

    @handles(mav.MAV_CMD_NAV_TAKEOFF)
    def takeoff(self, c: Cmd) -> int:
        v = self.v
        if not v.armed:
            v.statustext("Takeoff denied: not armed", mav.MAV_SEVERITY_WARNING)
            if v.flavour.takeoff_disarmed_switches_mode:  # PX4: AUTO.TAKEOFF, climbing once armed
                v.set_mode(v.flavour.mode_for(v.config.vehicle, fl.TAKEOFF), reason="takeoff")
            return v.flavour.takeoff_disarmed_result
        if v.state.airborne:
            return v.model.airborne_takeoff_result
        alt = c.param(7)
        if v.flavour.takeoff_alt_amsl:
            default = v.setting("takeoff_alt", "takeoff_alt", 2.5)
            alt = default if alt is None else alt - v.geo.alt0
            if alt <= 0.5:
                alt = default
        if v.flavour.takeoff_mode:
            v.navigator.request_takeoff(alt)
            v.set_mode(v.flavour.mode_for(v.config.vehicle, fl.TAKEOFF), reason="takeoff")
            return R.MAV_RESULT_ACCEPTED
        if v.mode.behaviour not in (fl.GUIDED, fl.TAKEOFF):
            v.statustext("Takeoff: not in GUIDED mode", mav.MAV_SEVERITY_WARNING)
            return R.MAV_RESULT_FAILED
        if alt is None or alt <= 0 or alt > 10000:
            return R.MAV_RESULT_DENIED
        v.navigator.request_takeoff(alt)
        return R.MAV_RESULT_ACCEPTED

    @handles(mav.MAV_CMD_NAV_LAND)
    def land(self, c: Cmd) -> int:
        if not self.v.state.airborne and not self.v.flavour.rtl_land_on_ground:
            return R.MAV_RESULT_DENIED
        return self._mode_for(fl.LAND, "land")

    @handles(mav.MAV_CMD_NAV_RETURN_TO_LAUNCH)
    def rtl(self, c: Cmd) -> int:
        if not self.v.armed and not self.v.flavour.rtl_land_on_ground:
            return R.MAV_RESULT_DENIED
        return self._mode_for(fl.RTL, "rtl")

    def _mode_for(self, behaviour: str, reason: str) -> int:
        v = self.v
        try:
            mode = v.flavour.mode_for(v.config.vehicle, behaviour)
        except KeyError:
            return R.MAV_RESULT_UNSUPPORTED
        v.set_mode(mode, reason=reason)
        return R.MAV_RESULT_ACCEPTED

    @handles(mav.MAV_CMD_MISSION_START)
    def mission_start(self, c: Cmd) -> int:
        v = self.v
        items = v.mission.plan(mav.MAV_MISSION_TYPE_MISSION)
        first = v.navigator.first_item()
        if len(items) <= first:
            v.statustext("Mission start denied: no mission", mav.MAV_SEVERITY_WARNING)
            return R.MAV_RESULT_DENIED
        if not v.armed:
            return R.MAV_RESULT_DENIED
        start = c.param(1)
        v.set_mode(v.flavour.mode_for(v.config.vehicle, fl.AUTO), reason="mission start")
        if start is not None and first <= int(start) < len(items) and int(start) != 0:
            v.navigator.set_current(int(start))
        return R.MAV_RESULT_ACCEPTED

    @handles(mav.MAV_CMD_DO_SET_MODE)
    def do_set_mode(self, c: Cmd) -> int:
        v = self.v
        mode = v.flavour.mode_from_command(v.config.vehicle, c.p[0], c.p[1], c.p[2])
        if mode is None:
            v.stats["mode_unknown"] += 1
            return R.MAV_RESULT_DENIED
        return v.request_mode(mode)

    def on_set_mode(self, m: Any) -> None:
        if m.target_system != self.v.config.sysid:
            return
        v = self.v
        mode = v.flavour.mode_by_number(v.config.vehicle, m.custom_mode)
        if mode is None:
            v.stats["mode_unknown"] += 1
            return
        v.request_mode(mode)

    @handles(mav.MAV_CMD_DO_REPOSITION)
    def reposition(self, c: Cmd) -> int:
        v = self.v
        if not v.armed or not v.state.airborne:
            return R.MAV_RESULT_DENIED
        lat, lon, alt = c.param(5), c.param(6), c.param(7)
        if (lat is not None and not -90 <= lat <= 90) or (lon is not None and not -180 <= lon <= 180):
            v.stats["rx_invalid_field"] += 1
            return R.MAV_RESULT_DENIED
        guided = v.flavour.mode_for(v.config.vehicle, fl.GUIDED)
        if v.mode.behaviour != fl.GUIDED:
            flags = int(c.param(2, 0) or 0)
            if v.flavour.reposition_needs_mode_flag and not flags & mav.MAV_DO_REPOSITION_FLAGS_CHANGE_MODE:
                return R.MAV_RESULT_DENIED
            v.set_mode(guided, reason="reposition")
        n, e, up = v.state.north, v.state.east, v.state.up
        if lat is not None and lon is not None:
            n, e = v.geo.to_ne(lat, lon)
        if alt is not None:
            amsl = v.flavour.reposition_alt_amsl or c.frame in (mav.MAV_FRAME_GLOBAL,
                                                                 mav.MAV_FRAME_GLOBAL_INT)
            up = alt - v.geo.alt0 if amsl else alt
        speed = c.param(1)
        if speed is not None and speed > 0:
            v.navigator.speed = speed
        v.navigator.guided = (n, e, up)
        v.navigator.arrived = False
        v.navigator.takeoff_alt = None  # a new target supersedes an unfinished takeoff, as in ArduCopter
        return R.MAV_RESULT_ACCEPTED

    def on_position_target(self, m: Any) -> None:
        v = self.v
        if m.type_mask & 0b111:  # position ignored: velocity/acceleration control is not simulated
            v.stats["rx_ignored"] += 1
            return
        lat, lon, alt = m.lat_int / 1e7, m.lon_int / 1e7, m.alt
        if not (-90 <= lat <= 90 and -180 <= lon <= 180 and math.isfinite(alt)):
            v.stats["rx_invalid_field"] += 1
            return
        if not v.armed or not v.state.airborne or v.mode.behaviour != fl.GUIDED:
            v.stats["rx_ignored"] += 1
            return
        n, e = v.geo.to_ne(lat, lon)
        up = alt - v.geo.alt0 if m.coordinate_frame == mav.MAV_FRAME_GLOBAL_INT else alt
        v.navigator.guided = (n, e, up)
        v.navigator.arrived = False

    @handles(mav.MAV_CMD_DO_CHANGE_SPEED)
    def change_speed(self, c: Cmd) -> int:
        spd = c.param(2)
        if spd is None or spd == -1:
            return R.MAV_RESULT_ACCEPTED
        lim = self.v.limits
        if not 0 < spd <= lim.max_speed * 2:
            return R.MAV_RESULT_DENIED
        self.v.navigator.speed = min(spd, lim.max_speed)
        return R.MAV_RESULT_ACCEPTED

    @handles(mav.MAV_CMD_DO_FLIGHTTERMINATION)
    def flight_termination(self, c: Cmd) -> int:
        p1 = c.param(1)
        if p1 is None or p1 < 0.5:
            return R.MAV_RESULT_ACCEPTED  # "no termination"
        if not self.v.armed and not self.v.state.airborne:
            return self.v.flavour.terminate_disarmed_result  # nothing to stop
        self.v.terminate("Flight termination commanded")
        return R.MAV_RESULT_ACCEPTED

    @handles(mav.MAV_CMD_DO_SET_MISSION_CURRENT)
    def set_mission_current(self, c: Cmd) -> int:
        seq = c.param(1)
        if seq is None or seq != int(seq):
            return R.MAV_RESULT_DENIED
        return R.MAV_RESULT_ACCEPTED if self.v.mission.set_current(int(seq)) else R.MAV_RESULT_DENIED

    @handles(mav.MAV_CMD_GET_MESSAGE_INTERVAL)
    def get_message_interval(self, c: Cmd) -> int:
        mid = c.param(1)
        if mid is None or mid != int(mid):
            return R.MAV_RESULT_DENIED
        msg = self.v.telemetry.message_interval(int(mid))
        self.v.after_ack.append(lambda: self.send(msg))
        return R.MAV_RESULT_ACCEPTED

    @handles(mav.MAV_CMD_SET_MESSAGE_INTERVAL)
    def set_message_interval(self, c: Cmd) -> int:
        return self.v.telemetry.set_message_interval(c.p[0], c.p[1])

    @handles(mav.MAV_CMD_REQUEST_MESSAGE)
    def request_message(self, c: Cmd) -> int:
        return self.v.telemetry.request_message(c.p[0])

    @handles(mav.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES)
    def request_autopilot_capabilities(self, c: Cmd) -> int:
        return self.v.telemetry.request_message(mav.MAVLINK_MSG_ID_AUTOPILOT_VERSION)

    @handles(mav.MAV_CMD_GET_HOME_POSITION)
    def get_home_position(self, c: Cmd) -> int:
        return self.v.telemetry.request_message(mav.MAVLINK_MSG_ID_HOME_POSITION)

    @handles(mav.MAV_CMD_DO_SET_HOME)
    def set_home(self, c: Cmd) -> int:
        v = self.v
        if c.param(1) == 1.0:
            lat, lon = v.latlon()
            v.set_home(lat, lon, v.geo.alt0 + v.state.up)
            return R.MAV_RESULT_ACCEPTED
        lat, lon, alt = c.param(5), c.param(6), c.param(7)
        if lat is None or lon is None or alt is None or not (-90 <= lat <= 90 and -180 <= lon <= 180):
            return R.MAV_RESULT_DENIED
        v.set_home(lat, lon, alt)
        return R.MAV_RESULT_ACCEPTED
