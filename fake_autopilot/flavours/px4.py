"""The PX4 flavour."""

from __future__ import annotations

import math
from dataclasses import dataclass

from coopsearch_dialect import mavlink as mav

from .base import _I32, AUTO, GUIDED, HOLD, LAND, RTL, STRAIGHT, TAKEOFF, Flavour, LinkLossFailsafe, ModeDef, \
    ParamDef, Role, _version, register_flavour


def _px4_mode(main: int, sub: int = 0) -> int:
    return (main << 16) | (sub << 24)


# defaults that depend on the airframe (PX4 SITL's quadrotor x and standard plane)
PX4_AIRFRAME_PARAMS: dict[str, dict[str, float]] = {
    "copter": {"MAV_TYPE": 2, "SYS_AUTOSTART": 4001, "NAV_ACC_RAD": 2.0},
    "plane": {"MAV_TYPE": 1, "SYS_AUTOSTART": 2100, "NAV_ACC_RAD": 10.0},
}
PX4_MAIN = {"MANUAL": 1, "ALTCTL": 2, "POSCTL": 3, "AUTO": 4, "ACRO": 5, "OFFBOARD": 6, "STABILIZED": 7}
PX4_AUTO_SUB = {"READY": 1, "TAKEOFF": 2, "LOITER": 3, "MISSION": 4, "RTL": 5, "LAND": 6}
# PX4's data link loss failsafe: any MAV_TYPE_GCS heartbeat keeps it away; NAV_DLL_ACT 1 hold
# (AUTO.LOITER where the vehicle is), 2 return, 3 land; 5 (terminate) and 6 (disarm) are not
# simulated and return instead
PX4_LINK_LOSS = LinkLossFailsafe(
    action_param="NAV_DLL_ACT", timeout_param="COM_DL_LOS_T",
    actions={1: "AUTO.LOITER", 2: "AUTO.RTL", 3: "AUTO.LAND"}, fallback="AUTO.RTL",
    text="Failsafe activated: no datalink", severity=mav.MAV_SEVERITY_CRITICAL,
    cleared_text="Data link regained", cleared_severity=mav.MAV_SEVERITY_INFO)


@register_flavour("px4")
@dataclass
class Px4(Flavour):
    """PX4: streams at once, bytewise parameter encoding, mission item 0 is a real item."""

    def __post_init__(self) -> None:
        self.name = self.registered_name
        self.autopilot = mav.MAV_AUTOPILOT_PX4
        self.param_bytewise = True
        self.flight_sw_version = _version(1, 15, 4)
        self.unarmable = {"copter": (RTL, LAND), "plane": (RTL, LAND)}
        self.takeoff_alt_amsl = self.takeoff_mode = self.hold_after_takeoff = True
        self.reposition_alt_amsl = True
        # commander's arming checks; without manual control (SIH has no RC) the manual
        # modes are not armable (measured against PX4 SITL: docs/conformance.md)
        self.arm_refusal_result = mav.MAV_RESULT_TEMPORARILY_REJECTED
        self.unarmable = {"copter": (RTL, LAND, HOLD, STRAIGHT), "plane": (RTL, LAND, HOLD, STRAIGHT)}
        self.takeoff_disarmed_result = mav.MAV_RESULT_ACCEPTED
        self.takeoff_disarmed_switches_mode = True
        self.rtl_land_on_ground = True  # NAV_RETURN_TO_LAUNCH / NAV_LAND disarmed: ACCEPTED
        self.terminate_disarmed_result = mav.MAV_RESULT_DENIED
        self.terminated_reports_armed = True
        # MavlinkReceiver::set_message_interval: HEARTBEAT is refused, and MISSION_CURRENT
        # has no stream (the mission manager sends it at its own rate): PX4_ERROR, FAILED
        self.interval_answers = {mav.MAVLINK_MSG_ID_HEARTBEAT: mav.MAV_RESULT_FAILED,
                                 mav.MAVLINK_MSG_ID_MISSION_CURRENT: mav.MAV_RESULT_FAILED}
        self.capabilities_left_out = mav.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_GLOBAL_INT
        self.link_loss = PX4_LINK_LOSS
        self.default_streams_hz = {
            mav.MAVLINK_MSG_ID_SYS_STATUS: 1.0, mav.MAVLINK_MSG_ID_EXTENDED_SYS_STATE: 1.0,
            mav.MAVLINK_MSG_ID_GPS_RAW_INT: 1.0, mav.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: 5.0,
            mav.MAVLINK_MSG_ID_ATTITUDE: 5.0, mav.MAVLINK_MSG_ID_VFR_HUD: 2.0,
            mav.MAVLINK_MSG_ID_HOME_POSITION: 0.5, mav.MAVLINK_MSG_ID_MISSION_CURRENT: 1.0,
            mav.MAVLINK_MSG_ID_BATTERY_STATUS: 0.5, mav.MAVLINK_MSG_ID_LOCAL_POSITION_NED: 1.0,
            mav.MAVLINK_MSG_ID_SYSTEM_TIME: 1.0,
        }
        self.roles = {
            "disarm_delay": Role("COM_DISARM_PRFLT"), "wp_speed": Role("MPC_XY_CRUISE"),
            "plane_speed": Role("FW_AIRSPD_TRIM"), "rtl_alt": Role("RTL_RETURN_ALT"),
            "takeoff_alt": Role("MIS_TAKEOFF_ALT"), "acceptance": Role("NAV_ACC_RAD"),
            "loiter_radius": Role("NAV_LOITER_RAD"), "climb": Role("MPC_Z_VEL_MAX_UP"),
        }

    def modes(self, kind: str) -> list[ModeDef]:
        m = _px4_mode
        return [
            ModeDef("MANUAL", m(1), STRAIGHT), ModeDef("ALTCTL", m(2), HOLD),
            ModeDef("POSCTL", m(3), HOLD), ModeDef("AUTO.LOITER", m(4, 3), GUIDED),
            ModeDef("AUTO.MISSION", m(4, 4), AUTO), ModeDef("AUTO.RTL", m(4, 5), RTL),
            ModeDef("AUTO.LAND", m(4, 6), LAND), ModeDef("AUTO.TAKEOFF", m(4, 2), TAKEOFF),
            ModeDef("AUTO.READY", m(4, 1), HOLD), ModeDef("STABILIZED", m(7), STRAIGHT),
            ModeDef("ACRO", m(5), STRAIGHT),
        ]

    def base_mode(self, mode: ModeDef, armed: bool) -> int:
        """As PX4's HEARTBEAT stream sets it: every AUTO.* mode (Hold too) and OFFBOARD are
        AUTO|GUIDED|STABILIZE, POSCTL MANUAL_INPUT|STABILIZE|GUIDED, the other manual modes
        MANUAL_INPUT|STABILIZE."""
        main = (mode.custom_mode >> 16) & 0xFF
        flags = mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | mav.MAV_MODE_FLAG_STABILIZE_ENABLED
        if main in (PX4_MAIN["AUTO"], PX4_MAIN["OFFBOARD"]):
            flags |= mav.MAV_MODE_FLAG_AUTO_ENABLED | mav.MAV_MODE_FLAG_GUIDED_ENABLED
        else:
            flags |= mav.MAV_MODE_FLAG_MANUAL_INPUT_ENABLED
            if main == PX4_MAIN["POSCTL"]:
                flags |= mav.MAV_MODE_FLAG_GUIDED_ENABLED
        if armed:
            flags |= mav.MAV_MODE_FLAG_SAFETY_ARMED
        return flags

    def initial_mode(self, kind: str) -> ModeDef:
        return self.mode_by_name(kind, "AUTO.LOITER")  # type: ignore[return-value]

    def mode_from_command(self, kind: str, p1: float, p2: float, p3: float) -> ModeDef | None:
        if not (math.isfinite(p2) and math.isfinite(p1)):
            return None
        main = int(p2)
        sub = int(p3) if math.isfinite(p3) else 0
        if main == PX4_MAIN["AUTO"] and sub == 0:
            sub = PX4_AUTO_SUB["LOITER"]
        if main != PX4_MAIN["AUTO"]:
            sub = 0
        return self.mode_by_number(kind, _px4_mode(main, sub))

    def params(self, kind: str) -> list[ParamDef]:
        airframe = PX4_AIRFRAME_PARAMS[kind]
        return [
            ParamDef("MAV_SYS_ID", 1, _I32, 1, 254),
            ParamDef("MAV_TYPE", airframe["MAV_TYPE"], _I32, 0, 100),
            ParamDef("SYS_AUTOSTART", airframe["SYS_AUTOSTART"], _I32, 0, 9999999),
            ParamDef("COM_DISARM_PRFLT", 10.0, min=-1, max=20),
            ParamDef("COM_DISARM_LAND", 2.0, min=-1, max=20),
            ParamDef("MPC_XY_CRUISE", 10.0, min=3, max=20),
            ParamDef("MPC_Z_VEL_MAX_UP", 2.5, min=0.5, max=8),
            ParamDef("FW_AIRSPD_TRIM", 18.0, min=12, max=25),
            ParamDef("MIS_TAKEOFF_ALT", 2.5, min=0, max=100),
            ParamDef("RTL_RETURN_ALT", 30.0, min=0, max=150),
            ParamDef("NAV_ACC_RAD", airframe["NAV_ACC_RAD"], min=0.05, max=200),
            ParamDef("NAV_LOITER_RAD", 80.0, min=25, max=1000),
            ParamDef("NAV_DLL_ACT", 2, _I32, 0, 6),  # PX4 ships 0 (README)
            ParamDef("COM_DL_LOS_T", 10, _I32, 5, 300),  # s
            ParamDef("COM_RC_IN_MODE", 4, _I32, 0, 4),
            ParamDef("SDLOG_MODE", 0, _I32, -1, 4),
            ParamDef("MIS_TKO_LAND_REQ", 0, _I32, 0, 5),
        ]


