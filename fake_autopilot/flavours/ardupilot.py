"""The ArduPilot flavour (ArduCopter and ArduPlane)."""

from __future__ import annotations

import math
from dataclasses import dataclass

from coopsearch_dialect import mavlink as mav

from .base import _I8, _I16, _I32, AUTO, GUIDED, HOLD, LAND, RTL, STRAIGHT, TAKEOFF, Flavour, LinkLossFailsafe, \
    ModeDef, ParamDef, Role, _version, register_flavour

# ArduPilot stream groups (MAV_DATA_STREAM ids and SRn_ parameter names) -> message ids
ARDUPILOT_STREAM_GROUPS: dict[str, tuple[int, tuple[int, ...]]] = {
    "RAW_SENSORS": (mav.MAV_DATA_STREAM_RAW_SENSORS, ()),
    "EXT_STAT": (mav.MAV_DATA_STREAM_EXTENDED_STATUS, (
        mav.MAVLINK_MSG_ID_SYS_STATUS, mav.MAVLINK_MSG_ID_GPS_RAW_INT,
        mav.MAVLINK_MSG_ID_MISSION_CURRENT, mav.MAVLINK_MSG_ID_EXTENDED_SYS_STATE)),
    "RC_CHAN": (mav.MAV_DATA_STREAM_RC_CHANNELS, ()),
    "POSITION": (mav.MAV_DATA_STREAM_POSITION, (
        mav.MAVLINK_MSG_ID_GLOBAL_POSITION_INT, mav.MAVLINK_MSG_ID_LOCAL_POSITION_NED)),
    "EXTRA1": (mav.MAV_DATA_STREAM_EXTRA1, (mav.MAVLINK_MSG_ID_ATTITUDE,)),
    "EXTRA2": (mav.MAV_DATA_STREAM_EXTRA2, (mav.MAVLINK_MSG_ID_VFR_HUD,)),
    "EXTRA3": (mav.MAV_DATA_STREAM_EXTRA3, (
        mav.MAVLINK_MSG_ID_BATTERY_STATUS, mav.MAVLINK_MSG_ID_SYSTEM_TIME,
        mav.MAVLINK_MSG_ID_HOME_POSITION)),
}



ARDUCOPTER_MODES = [
    ModeDef("STABILIZE", 0, HOLD), ModeDef("ACRO", 1, HOLD), ModeDef("ALT_HOLD", 2, HOLD),
    ModeDef("AUTO", 3, AUTO), ModeDef("GUIDED", 4, GUIDED), ModeDef("LOITER", 5, HOLD),
    ModeDef("RTL", 6, RTL), ModeDef("CIRCLE", 7, HOLD), ModeDef("LAND", 9, LAND),
    ModeDef("POSHOLD", 16, HOLD), ModeDef("BRAKE", 17, HOLD), ModeDef("SMART_RTL", 21, RTL),
]
ARDUPLANE_MODES = [
    ModeDef("MANUAL", 0, STRAIGHT), ModeDef("CIRCLE", 1, HOLD), ModeDef("STABILIZE", 2, STRAIGHT),
    ModeDef("TRAINING", 3, STRAIGHT), ModeDef("ACRO", 4, STRAIGHT), ModeDef("FBWA", 5, STRAIGHT),
    ModeDef("FBWB", 6, STRAIGHT), ModeDef("CRUISE", 7, STRAIGHT), ModeDef("AUTO", 10, AUTO),
    ModeDef("RTL", 11, RTL), ModeDef("LOITER", 12, HOLD), ModeDef("TAKEOFF", 13, TAKEOFF),
    ModeDef("GUIDED", 15, GUIDED),
]
# ArduCopter modes that run the position controller disarmed too (base_mode's GUIDED flag)
COPTER_POSITION_MODES = frozenset({"GUIDED", "AUTO", "LOITER", "LAND", "CIRCLE", "POSHOLD", "BRAKE"})
# ArduCopter and ArduPlane, by vehicle model
ARDUPILOT_MODES = {"copter": ARDUCOPTER_MODES, "plane": ARDUPLANE_MODES}
ARDUPILOT_INITIAL_MODES = {"copter": "STABILIZE", "plane": "MANUAL"}
# ArduCopter's GCS failsafe (events.cpp failsafe_gcs_on_event): heartbeats from SYSID_MYGCS
# keep it away; FS_GCS_ENABLE 1 RTL, 5 LAND, any other non-zero value RTL (SmartRTL and
# DO_LAND_START are not simulated, and RTL is ArduCopter's own fallback)
ARDUPILOT_LINK_LOSS = LinkLossFailsafe(
    action_param="FS_GCS_ENABLE", timeout_param="FS_GCS_TIMEOUT", actions={1: "RTL", 5: "LAND"},
    fallback="RTL", text="GCS Failsafe", severity=mav.MAV_SEVERITY_WARNING,
    cleared_text="GCS Failsafe Cleared", cleared_severity=mav.MAV_SEVERITY_WARNING,
    gcs_sysid_param="SYSID_MYGCS")


# parameters that only ArduCopter or only ArduPlane has, by vehicle model
ARDUPILOT_AIRFRAME_PARAMS: dict[str, list[ParamDef]] = {
    "copter": [
        ParamDef("WPNAV_SPEED", 1000.0, min=20, max=2000),
        ParamDef("WPNAV_RADIUS", 200.0, min=5, max=1000),
        ParamDef("RTL_ALT", 1500.0, min=200, max=300000),
        ParamDef("PILOT_TKOFF_ALT", 0.0, min=0, max=1000),
        ParamDef("PILOT_SPEED_UP", 250.0, min=50, max=500),
        ParamDef("WP_LOITER_RAD", 60.0, min=-500, max=500),
        ParamDef("FRAME_CLASS", 1, _I8, 0, 20),
    ],
    "plane": [
        ParamDef("AIRSPEED_CRUISE", 18.0, min=12, max=25),
        ParamDef("RTL_ALTITUDE", 100.0, min=-1, max=500),
        ParamDef("TKOFF_ALT", 50.0, min=0, max=300),
        ParamDef("PILOT_TKOFF_ALT", 5000.0, min=0, max=100000),
        ParamDef("WP_RADIUS", 30.0, min=1, max=500),
        ParamDef("WP_LOITER_RAD", 60.0, min=-500, max=500),
    ],
}


@register_flavour("ardupilot")
@dataclass
class ArduPilot(Flavour):
    """ArduPilot: silent until asked, arming refused while the EKF settles, item 0 is home."""

    def __post_init__(self) -> None:
        self.name = self.registered_name
        self.autopilot = mav.MAV_AUTOPILOT_ARDUPILOTMEGA
        self.item0_is_home = True
        self.default_arm_settle_s = 5.0
        self.needs_takeoff = True
        self.streams_by_default = False
        self.param_bytewise = False
        self.flight_sw_version = _version(4, 5, 7)
        self.unarmable = {"copter": (AUTO, RTL, LAND), "plane": (RTL,)}
        self.reposition_needs_mode_flag = True
        self.takeoff_disarmed_result = mav.MAV_RESULT_FAILED  # do_user_takeoff refuses
        self.rtl_land_on_ground = True
        self.interval_answers = {mav.MAVLINK_MSG_ID_HEARTBEAT: mav.MAV_RESULT_ACCEPTED}
        self.capabilities_left_out = mav.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_C_CAST
        self.download_frames = {mav.MAV_FRAME_GLOBAL_INT: mav.MAV_FRAME_GLOBAL,
                                mav.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT: mav.MAV_FRAME_GLOBAL_RELATIVE_ALT,
                                mav.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT: mav.MAV_FRAME_GLOBAL_TERRAIN_ALT}
        self.takes_setup_signing = True
        self.link_loss = ARDUPILOT_LINK_LOSS
        self.default_streams_hz = {}
        self.roles = {
            "disarm_delay": Role("DISARM_DELAY"), "wp_speed": Role("WPNAV_SPEED", 0.01),
            "plane_speed": Role("AIRSPEED_CRUISE"), "rtl_alt": Role("RTL_ALT", 0.01),
            "plane_rtl_alt": Role("RTL_ALTITUDE"),
            "takeoff_alt": Role("PILOT_TKOFF_ALT", 0.01), "acceptance": Role("WPNAV_RADIUS", 0.01),
            "plane_acceptance": Role("WP_RADIUS"), "loiter_radius": Role("WP_LOITER_RAD"),
            "climb": Role("PILOT_SPEED_UP", 0.01),
        }

    def modes(self, kind: str) -> list[ModeDef]:
        return ARDUPILOT_MODES[kind]

    def base_mode(self, mode: ModeDef, armed: bool) -> int:
        """As ArduCopter's GCS_MAVLINK_Copter::base_mode sets it: STABILIZE and MANUAL_INPUT
        always, GUIDED while the position controller runs (the position modes; RTL only
        armed), never AUTO. ArduPlane keeps the generic flags."""
        if mode not in ARDUCOPTER_MODES:
            return super().base_mode(mode, armed)
        flags = (mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | mav.MAV_MODE_FLAG_STABILIZE_ENABLED
                 | mav.MAV_MODE_FLAG_MANUAL_INPUT_ENABLED)
        if mode.name in COPTER_POSITION_MODES or (armed and mode.behaviour == RTL):
            flags |= mav.MAV_MODE_FLAG_GUIDED_ENABLED
        if armed:
            flags |= mav.MAV_MODE_FLAG_SAFETY_ARMED
        return flags

    def initial_mode(self, kind: str) -> ModeDef:
        return self.mode_by_name(kind, ARDUPILOT_INITIAL_MODES[kind])  # type: ignore[return-value]

    def mode_from_command(self, kind: str, p1: float, p2: float, p3: float) -> ModeDef | None:
        if not math.isfinite(p2) or p2 != int(p2):
            return None
        return self.mode_by_number(kind, int(p2))

    def params(self, kind: str) -> list[ParamDef]:
        sr = [ParamDef(f"SR0_{g}", 0, _I16, 0, 50) for g in ARDUPILOT_STREAM_GROUPS]
        sr.append(ParamDef("SR0_PARAMS", 0, _I16, 0, 50))
        common = [
            ParamDef("SYSID_THISMAV", 1, _I16, 1, 255),
            ParamDef("SYSID_MYGCS", 255, _I16, 1, 255),
            ParamDef("FORMAT_VERSION", 120, _I16, 0, 1000),
            ParamDef("DISARM_DELAY", 10, _I8, 0, 127),
            ParamDef("ARMING_CHECK", 1, _I32, 0, 2**20),
            ParamDef("FENCE_ENABLE", 0, _I8, 0, 1),
            ParamDef("BATT_CAPACITY", 5000, _I32, 0, 10**6),
            ParamDef("FS_GCS_ENABLE", 1, _I8, 0, 7),  # ArduCopter ships 0 (README)
            ParamDef("FS_GCS_TIMEOUT", 10.0, min=2, max=120),  # s; ArduCopter ships 5
        ]
        return common + sr + ARDUPILOT_AIRFRAME_PARAMS[kind]

    def arm_refusal_text(self, remaining_s: float) -> str:
        return "PreArm: EKF3 still initialising"

    def stream_groups(self) -> dict[str, tuple[int, tuple[int, ...]]]:
        return ARDUPILOT_STREAM_GROUPS
