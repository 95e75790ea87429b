"""What every autopilot flavour has: mode behaviours, mode/parameter definitions, the
:class:`Flavour` base class and the registry of flavours by name."""

from __future__ import annotations

import math
import struct
from dataclasses import dataclass, field
from typing import ClassVar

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


@dataclass(frozen=True)
class LinkLossFailsafe:
    """A flavour's GCS (data link loss) failsafe: which heartbeats keep it away, the
    parameters that choose its action and timeout, and what it says when it acts.

    ``actions`` maps a value of ``action_param`` to the name of the mode to switch to;
    0 disables the failsafe and any other value means ``fallback`` (as ArduCopter treats
    an unknown FS_GCS_ENABLE). It acts only in the mode behaviours ``watched``.
    """

    action_param: str
    timeout_param: str  # seconds of silence
    actions: dict[int, str]
    fallback: str
    text: str
    severity: int
    cleared_text: str
    cleared_severity: int
    gcs_sysid_param: str | None = None  # heartbeats from this system id count; None: any MAV_TYPE_GCS
    watched: tuple[str, ...] = (GUIDED,)

    def mode_name(self, value: float) -> str | None:
        """The mode an action parameter of ``value`` switches to; None: disabled."""
        v = int(value)
        return None if v == 0 else self.actions.get(v, self.fallback)


def _version(major: int, minor: int, patch: int) -> int:
    return (major << 24) | (minor << 16) | (patch << 8) | mav.FIRMWARE_VERSION_TYPE_OFFICIAL


FLAVOURS: dict[str, type["Flavour"]] = {}


def register_flavour(name: str):
    """Class decorator: make a flavour available under ``name`` (its ``Flavour.name``)."""

    def register(cls: type["Flavour"]) -> type["Flavour"]:
        if name in FLAVOURS:
            raise ValueError(f"autopilot flavour name {name!r} taken")
        cls.registered_name = name
        FLAVOURS[name] = cls
        return cls

    return register


def flavour_names() -> list[str]:
    """Names of the registered flavours, in registration order (``px4``, ``ardupilot``)."""
    return list(FLAVOURS)


def get_flavour(name: str) -> "Flavour":
    """A fresh flavour object by name (``px4`` or ``ardupilot``)."""
    try:
        return FLAVOURS[name]()
    except KeyError:
        raise ValueError(f"unknown autopilot flavour {name!r} (choose from {', '.join(FLAVOURS)})") from None


@dataclass
class Flavour:
    """Base class; see :data:`FLAVOURS` for the registered ones."""

    registered_name: ClassVar[str] = ""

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
    # DO_REPOSITION's altitude: real PX4 reads it AMSL whatever the frame (a relative 30 m
    # lands the vehicle); ArduPilot honours the frame
    reposition_alt_amsl: bool = False
    # SETUP_SIGNING over the link (ArduPilot); PX4 needs MAV_SIGN_CFG, not simulated
    takes_setup_signing: bool = False
    # MAV_RESULT of an arming refusal (still settling, a mode not armable): ArduCopter's
    # prearm checks answer FAILED, PX4's commander TEMPORARILY_REJECTED
    arm_refusal_result: int = mav.MAV_RESULT_FAILED
    # NAV_TAKEOFF while disarmed: ArduCopter FAILED; PX4 ACCEPTED, and it switches to its
    # takeoff mode (it climbs once armed)
    takeoff_disarmed_result: int = mav.MAV_RESULT_DENIED
    takeoff_disarmed_switches_mode: bool = False
    # NAV_RETURN_TO_LAUNCH / NAV_LAND on the ground: ArduCopter switches mode (ACCEPTED)
    rtl_land_on_ground: bool = False
    # DO_FLIGHTTERMINATION while disarmed: PX4 DENIED; ArduCopter ACCEPTED (it disarms,
    # which it is already). Armed, both terminate: PX4's heartbeat stays armed (motors
    # forced off, arming state kept), ArduCopter's is disarmed.
    terminate_disarmed_result: int = mav.MAV_RESULT_ACCEPTED
    terminated_reports_armed: bool = False
    # SET_MESSAGE_INTERVAL refused with this MAV_RESULT, the rate kept (PX4: HEARTBEAT and
    # MISSION_CURRENT, no stream of its own, FAILED); ArduPilot ACCEPTS HEARTBEAT, rate kept
    interval_answers: dict[int, int] = field(default_factory=dict)
    # AUTOPILOT_VERSION capabilities the real autopilot does not announce
    capabilities_left_out: int = 0
    # MISSION_ITEM_INT frames as a download reports them (ArduPilot stores the non-INT frame)
    download_frames: dict[int, int] = field(default_factory=dict)
    mission_capacity: int = 500
    fence_capacity: int = 100
    rally_capacity: int = 20
    link_loss: LinkLossFailsafe | None = None  # the GCS failsafe; None: the flavour has none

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
        """The mode at power-on."""
        raise NotImplementedError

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
        return c & ~self.capabilities_left_out

    def arm_refusal_text(self, remaining_s: float) -> str:
        return "Arming denied: estimator not ready"

    def stream_groups(self) -> dict[str, tuple[int, tuple[int, ...]]]:
        return {}


