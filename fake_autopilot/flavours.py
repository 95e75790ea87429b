"""Autopilot flavours: everything in which PX4 and ArduPilot differ, as data in one place.

A :class:`Flavour` holds custom-mode tables (per vehicle kind), the parameter set and
its integer encoding on the wire, default telemetry stream rates, arming behaviour,
whether mission item 0 is home, capability bits and version numbers. The rest of the
package asks the flavour instead of testing ``if flavour == ...``.
"""

from __future__ import annotations

import math
import struct
from dataclasses import dataclass, field

from coopsearch_dialect import mavlink as mav

# Behaviours a mode can have (see navigation.Navigator)
HOLD = "hold"  # stay where the mode was entered (copter hover, plane loiter)
GUIDED = "guided"  # fly to the guided target set by reposition commands
AUTO = "auto"  # run the mission
RTL = "rtl"
LAND = "land"
TAKEOFF = "takeoff"
STRAIGHT = "straight"  # plane manual modes: wings level, hold course (copter: hold)
MANUAL_BEHAVIOURS = (HOLD, STRAIGHT)


@dataclass(frozen=True)
class ModeDef:
    """One flight mode: its name, the custom_mode number on the wire, its behaviour."""

    name: str
    custom_mode: int
    behaviour: str


@dataclass(frozen=True)
class ParamDef:
    """One parameter: default value, MAV_PARAM_TYPE and accepted range."""

    name: str
    default: float
    type: int = mav.MAV_PARAM_TYPE_REAL32
    min: float = -math.inf
    max: float = math.inf


@dataclass(frozen=True)
class Role:
    """Where the simulation reads a setting: parameter name and factor to SI units."""

    param: str
    scale: float = 1.0


INT_TYPES = {
    mav.MAV_PARAM_TYPE_UINT8: (0, 255), mav.MAV_PARAM_TYPE_INT8: (-128, 127),
    mav.MAV_PARAM_TYPE_UINT16: (0, 65535), mav.MAV_PARAM_TYPE_INT16: (-32768, 32767),
    mav.MAV_PARAM_TYPE_UINT32: (0, 2**32 - 1), mav.MAV_PARAM_TYPE_INT32: (-2**31, 2**31 - 1),
}

_I8, _I16, _I32 = mav.MAV_PARAM_TYPE_INT8, mav.MAV_PARAM_TYPE_INT16, mav.MAV_PARAM_TYPE_INT32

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


def _version(major: int, minor: int, patch: int) -> int:
    return (major << 24) | (minor << 16) | (patch << 8) | mav.FIRMWARE_VERSION_TYPE_OFFICIAL


@dataclass
class Flavour:
    """Base class; see :data:`FLAVOURS` for the instances."""

    name: str = ""
    autopilot: int = mav.MAV_AUTOPILOT_GENERIC
    item0_is_home: bool = False
    default_arm_settle_s: float = 0.0
    auto_disarm_s: float = 10.0
    needs_takeoff: bool = False  # ArduPilot: AUTO/GUIDED leave the ground only via a takeoff
    streams_by_default: bool = True
    default_streams_hz: dict[int, float] = field(default_factory=dict)
    flight_sw_version: int = 0
    roles: dict[str, Role] = field(default_factory=dict)
    unarmable: dict[str, tuple[str, ...]] = field(default_factory=dict)  # behaviours, per kind
    # MAV_CMD_NAV_TAKEOFF: PX4 takes param7 as AMSL (NaN: MIS_TAKEOFF_ALT) and switches to its
    # takeoff mode, then holds; ArduPilot takes it relative to home and only in GUIDED.
    takeoff_alt_amsl: bool = False
    takeoff_mode: bool = False
    hold_after_takeoff: bool = False
    # DO_REPOSITION outside GUIDED: ArduPilot only with MAV_DO_REPOSITION_FLAGS_CHANGE_MODE
    reposition_needs_mode_flag: bool = False
    mission_capacity: int = 500
    fence_capacity: int = 100
    rally_capacity: int = 20

    # -- modes ---------------------------------------------------------------------------
    def modes(self, kind: str) -> list[ModeDef]:
        raise NotImplementedError

    def mode_for(self, kind: str, behaviour: str) -> ModeDef:
        """The mode this flavour enters for a behaviour (first match in the table)."""
        for m in self.modes(kind):
            if m.behaviour == behaviour:
                return m
        raise KeyError(behaviour)

    def mode_by_name(self, kind: str, name: str) -> ModeDef | None:
        for m in self.modes(kind):
            if m.name == name.upper():
                return m
        return None

    def mode_by_number(self, kind: str, custom_mode: int) -> ModeDef | None:
        for m in self.modes(kind):
            if m.custom_mode == custom_mode:
                return m
        return None

    def initial_mode(self, kind: str) -> ModeDef:
        return self.mode_for(kind, STRAIGHT if kind == "plane" else HOLD)

    def mode_from_command(self, kind: str, p1: float, p2: float, p3: float) -> ModeDef | None:
        """Decode MAV_CMD_DO_SET_MODE parameters (base mode, custom mode, custom sub mode)."""
        raise NotImplementedError

    def base_mode(self, mode: ModeDef, armed: bool) -> int:
        flags = mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | mav.MAV_MODE_FLAG_STABILIZE_ENABLED
        if mode.behaviour in (GUIDED, AUTO, RTL, LAND, TAKEOFF):
            flags |= mav.MAV_MODE_FLAG_GUIDED_ENABLED
        if mode.behaviour in (AUTO, RTL, LAND, TAKEOFF):
            flags |= mav.MAV_MODE_FLAG_AUTO_ENABLED
        if mode.behaviour in MANUAL_BEHAVIOURS:
            flags |= mav.MAV_MODE_FLAG_MANUAL_INPUT_ENABLED
        if armed:
            flags |= mav.MAV_MODE_FLAG_SAFETY_ARMED
        return flags

    # -- parameters ----------------------------------------------------------------------
    def params(self, kind: str) -> list[ParamDef]:
        raise NotImplementedError

    param_bytewise: bool = False

    def encode_param(self, value: float, ptype: int) -> float:
        """Value as it goes into PARAM_VALUE.param_value for this flavour."""
        if ptype in INT_TYPES and self.param_bytewise:
            lo, hi = INT_TYPES[ptype]
            iv = int(max(lo, min(hi, round(value))))
            fmt = "<I" if ptype == mav.MAV_PARAM_TYPE_UINT32 else "<i"
            return struct.unpack("<f", struct.pack(fmt, iv))[0]
        return float(value)

    def decode_param(self, wire: float, ptype: int) -> float:
        """Inverse of :meth:`encode_param` for a PARAM_SET value."""
        if ptype in INT_TYPES and self.param_bytewise:
            fmt = "<I" if ptype == mav.MAV_PARAM_TYPE_UINT32 else "<i"
            raw = struct.pack("<f", wire)
            iv = struct.unpack(fmt, raw)[0]
            if ptype in (mav.MAV_PARAM_TYPE_INT8, mav.MAV_PARAM_TYPE_UINT8):
                iv = struct.unpack("<b" if ptype == mav.MAV_PARAM_TYPE_INT8 else "<B", raw[:1])[0]
            elif ptype in (mav.MAV_PARAM_TYPE_INT16, mav.MAV_PARAM_TYPE_UINT16):
                iv = struct.unpack("<h" if ptype == mav.MAV_PARAM_TYPE_INT16 else "<H", raw[:2])[0]
            return float(iv)
        return float(wire)

    def capabilities(self) -> int:
        c = (mav.MAV_PROTOCOL_CAPABILITY_MISSION_FLOAT | mav.MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT
             | mav.MAV_PROTOCOL_CAPABILITY_MISSION_INT | mav.MAV_PROTOCOL_CAPABILITY_COMMAND_INT
             | mav.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_GLOBAL_INT
             | mav.MAV_PROTOCOL_CAPABILITY_FLIGHT_TERMINATION | mav.MAV_PROTOCOL_CAPABILITY_MAVLINK2
             | mav.MAV_PROTOCOL_CAPABILITY_MISSION_FENCE | mav.MAV_PROTOCOL_CAPABILITY_MISSION_RALLY)
        if self.param_bytewise:
            c |= mav.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE
        else:
            c |= mav.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_C_CAST
        return c

    def arm_refusal_text(self, remaining_s: float) -> str:
        return "Arming denied: estimator not ready"

    def stream_groups(self) -> dict[str, tuple[int, tuple[int, ...]]]:
        return {}


def _px4_mode(main: int, sub: int = 0) -> int:
    return (main << 16) | (sub << 24)


PX4_MAIN = {"MANUAL": 1, "ALTCTL": 2, "POSCTL": 3, "AUTO": 4, "ACRO": 5, "OFFBOARD": 6, "STABILIZED": 7}
PX4_AUTO_SUB = {"READY": 1, "TAKEOFF": 2, "LOITER": 3, "MISSION": 4, "RTL": 5, "LAND": 6}


@dataclass
class Px4(Flavour):
    """PX4: streams at once, bytewise parameter encoding, mission item 0 is a real item."""

    def __post_init__(self) -> None:
        self.name = "px4"
        self.autopilot = mav.MAV_AUTOPILOT_PX4
        self.param_bytewise = True
        self.flight_sw_version = _version(1, 15, 4)
        self.unarmable = {"copter": (RTL, LAND), "plane": (RTL, LAND)}
        self.takeoff_alt_amsl = self.takeoff_mode = self.hold_after_takeoff = True
        self.default_streams_hz = {
            mav.MAVLINK_MSG_ID_SYS_STATUS: 1.0, mav.MAVLINK_MSG_ID_EXTENDED_SYS_STATE: 1.0,
            mav.MAVLINK_MSG_ID_GPS_RAW_INT: 1.0, mav.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: 5.0,
            mav.MAVLINK_MSG_ID_ATTITUDE: 5.0, mav.MAVLINK_MSG_ID_VFR_HUD: 2.0,
            mav.MAVLINK_MSG_ID_HOME_POSITION: 0.5, mav.MAVLINK_MSG_ID_MISSION_CURRENT: 1.0,
            mav.MAVLINK_MSG_ID_BATTERY_STATUS: 0.5,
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
        return [
            ParamDef("MAV_SYS_ID", 1, _I32, 1, 254),
            ParamDef("MAV_TYPE", 2 if kind == "copter" else 1, _I32, 0, 100),
            ParamDef("SYS_AUTOSTART", 4001 if kind == "copter" else 2100, _I32, 0, 9999999),
            ParamDef("COM_DISARM_PRFLT", 10.0, min=-1, max=20),
            ParamDef("COM_DISARM_LAND", 2.0, min=-1, max=20),
            ParamDef("MPC_XY_CRUISE", 10.0, min=3, max=20),
            ParamDef("MPC_Z_VEL_MAX_UP", 2.5, min=0.5, max=8),
            ParamDef("FW_AIRSPD_TRIM", 18.0, min=12, max=25),
            ParamDef("MIS_TAKEOFF_ALT", 2.5, min=0, max=100),
            ParamDef("RTL_RETURN_ALT", 30.0, min=0, max=150),
            ParamDef("NAV_ACC_RAD", 2.0 if kind == "copter" else 10.0, min=0.05, max=200),
            ParamDef("NAV_LOITER_RAD", 80.0, min=25, max=1000),
            ParamDef("NAV_DLL_ACT", 0, _I32, 0, 6),
            ParamDef("COM_RC_IN_MODE", 4, _I32, 0, 4),
            ParamDef("SDLOG_MODE", 0, _I32, -1, 4),
            ParamDef("MIS_TKO_LAND_REQ", 0, _I32, 0, 5),
        ]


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


@dataclass
class ArduPilot(Flavour):
    """ArduPilot: silent until asked, arming refused while the EKF settles, item 0 is home."""

    def __post_init__(self) -> None:
        self.name = "ardupilot"
        self.autopilot = mav.MAV_AUTOPILOT_ARDUPILOTMEGA
        self.item0_is_home = True
        self.default_arm_settle_s = 5.0
        self.needs_takeoff = True
        self.streams_by_default = False
        self.param_bytewise = False
        self.flight_sw_version = _version(4, 5, 7)
        self.unarmable = {"copter": (AUTO, RTL, LAND), "plane": (RTL,)}
        self.reposition_needs_mode_flag = True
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
        return ARDUPLANE_MODES if kind == "plane" else ARDUCOPTER_MODES

    def initial_mode(self, kind: str) -> ModeDef:
        return self.mode_by_name(kind, "MANUAL" if kind == "plane" else "STABILIZE")  # type: ignore[return-value]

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
        ]
        if kind == "plane":
            return common + sr + [
                ParamDef("AIRSPEED_CRUISE", 18.0, min=12, max=25),
                ParamDef("RTL_ALTITUDE", 100.0, min=-1, max=500),
                ParamDef("TKOFF_ALT", 50.0, min=0, max=300),
                ParamDef("PILOT_TKOFF_ALT", 5000.0, min=0, max=100000),
                ParamDef("WP_RADIUS", 30.0, min=1, max=500),
                ParamDef("WP_LOITER_RAD", 60.0, min=-500, max=500),
            ]
        return common + sr + [
            ParamDef("WPNAV_SPEED", 1000.0, min=20, max=2000),
            ParamDef("WPNAV_RADIUS", 200.0, min=5, max=1000),
            ParamDef("RTL_ALT", 1500.0, min=200, max=300000),
            ParamDef("PILOT_TKOFF_ALT", 0.0, min=0, max=1000),
            ParamDef("PILOT_SPEED_UP", 250.0, min=50, max=500),
            ParamDef("WP_LOITER_RAD", 60.0, min=-500, max=500),
            ParamDef("FRAME_CLASS", 1, _I8, 0, 20),
        ]

    def arm_refusal_text(self, remaining_s: float) -> str:
        return "PreArm: EKF3 still initialising"

    def stream_groups(self) -> dict[str, tuple[int, tuple[int, ...]]]:
        return ARDUPILOT_STREAM_GROUPS


FLAVOURS: dict[str, type[Flavour]] = {"px4": Px4, "ardupilot": ArduPilot}


def get_flavour(name: str) -> Flavour:
    """A fresh flavour object by name (``px4`` or ``ardupilot``)."""
    try:
        return FLAVOURS[name]()
    except KeyError:
        raise ValueError(f"unknown autopilot flavour {name!r} (choose from {', '.join(FLAVOURS)})") from None
