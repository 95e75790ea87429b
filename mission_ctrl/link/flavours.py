"""What differs between autopilots, as the ground side needs it: a registry of flavours.

Each flavour is one small class carrying every difference the ground side knows of: the
MAV_AUTOPILOT id it is recognised by (and written as, in plan files), the name users
give it on the command line, how a named flight mode is commanded and read back, the
frame of the takeoff altitude, and whether mission item 0 is the home position. The
flavour of a vehicle is looked up from its HEARTBEAT (:func:`flavour_of`); adding an
autopilot is one class with ``@register``, and nothing else on the ground side changes.
"""

from __future__ import annotations

from dataclasses import dataclass

from coopsearch_dialect import mavlink

CUSTOM = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED

ARDUCOPTER_MODES = {
    "STABILIZE": 0, "ACRO": 1, "ALT_HOLD": 2, "AUTO": 3, "GUIDED": 4, "LOITER": 5, "RTL": 6,
    "CIRCLE": 7, "LAND": 9, "BRAKE": 17, "SMART_RTL": 21,
}
ARDUPLANE_MODES = {
    "MANUAL": 0, "CIRCLE": 1, "STABILIZE": 2, "FBWA": 5, "FBWB": 6, "CRUISE": 7, "AUTO": 10,
    "RTL": 11, "LOITER": 12, "TAKEOFF": 13, "GUIDED": 15,
}
# PX4: custom_mode = main << 16 | sub << 24 (px4_custom_mode.h)
PX4_MODES = {
    "MANUAL": (1, 0), "ALTCTL": (2, 0), "POSCTL": (3, 0), "READY": (4, 1), "TAKEOFF": (4, 2),
    "LOITER": (4, 3), "MISSION": (4, 4), "RTL": (4, 5), "LAND": (4, 6), "OFFBOARD": (6, 0),
}
# the project's generic names for the modes a search needs
GENERIC = ("GUIDED", "AUTO", "RTL", "LAND", "LOITER", "TAKEOFF")
_FIXED_WING = frozenset({mavlink.MAV_TYPE_FIXED_WING})


class FlavourError(ValueError):
    """A mode this autopilot does not have, or an autopilot name nobody registered."""


@dataclass(frozen=True)
class Flavour:
    """One autopilot family as the ground side sees it."""

    name: str  # as the autopilot calls itself
    cli_name: str  # as users name it (``--autopilot``)
    firmware: int  # MAV_AUTOPILOT: recognised by, and written into plan files as
    item0_is_home: bool  # mission item 0 is the home position (not a mission item)
    takeoff_altitude_amsl: bool  # NAV_TAKEOFF param7 is AMSL (else relative to home)
    # a command parameter left to the vehicle ("use the current position", "keep the yaw"):
    # NaN for PX4, as the spec and MAVSDK send it; 0 for ArduPilot, which reads 0 so and
    # whose SITL aborts on the floating-point exception of a NaN it converts
    default_param: float = 0.0
    streams_unasked: bool = False  # PX4 streams at high rates before anything is asked

    def matches(self, autopilot: int, vehicle_type: int) -> bool:
        """Whether a HEARTBEAT with these fields comes from this flavour."""
        return autopilot == self.firmware

    def takeoff_altitude(self, above_home: float, home_amsl: float) -> float:
        """NAV_TAKEOFF param7 for a flight altitude ``above_home`` metres."""
        return above_home + (home_amsl if self.takeoff_altitude_amsl else 0.0)

    def goto_altitude(self, above_home: float, home_amsl: float | None) -> tuple[int, float]:
        """(frame, z) of a DO_REPOSITION to ``above_home`` metres. Real PX4 takes z as AMSL
        whatever the frame says (a relative 30 m lands it), so it is sent AMSL in
        MAV_FRAME_GLOBAL_INT; ArduPilot honours MAV_FRAME_GLOBAL_RELATIVE_ALT_INT."""
        if self.takeoff_altitude_amsl:
            if home_amsl is None:
                raise FlavourError(f"{self.name}: no home position yet for an AMSL altitude")
            return mavlink.MAV_FRAME_GLOBAL_INT, above_home + home_amsl
        return mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, above_home

    def set_mode_params(self, mode: str) -> tuple[float, float, float]:
        """param1..3 of MAV_CMD_DO_SET_MODE for a generic or native mode name."""
        raise NotImplementedError

    def mode_name(self, custom_mode: int) -> str:
        raise NotImplementedError


# registration order is lookup order: the most specific match first
_REGISTRY: list[Flavour] = []


def register(flavour: Flavour) -> Flavour:
    """Add a flavour to the registry (the first that matches a heartbeat wins)."""
    if any(f.name == flavour.name for f in _REGISTRY):
        raise ValueError(f"flavour {flavour.name!r} registered twice")
    _REGISTRY.append(flavour)
    return flavour


@dataclass(frozen=True)
class ArduPilot(Flavour):
    modes: tuple[tuple[str, int], ...] = ()
    fixed_wing: bool = False

    def matches(self, autopilot: int, vehicle_type: int) -> bool:
        # ArduPilot is the fallback of every non-PX4 autopilot id (SITL, old firmware)
        return autopilot != mavlink.MAV_AUTOPILOT_PX4 and (vehicle_type in _FIXED_WING) == self.fixed_wing

    def set_mode_params(self, mode: str) -> tuple[float, float, float]:
        table = dict(self.modes)
        if mode not in table:
            raise FlavourError(f"{self.name} has no mode {mode!r}")
        return float(CUSTOM), float(table[mode]), 0.0

    def mode_name(self, custom_mode: int) -> str:
        return {v: k for k, v in self.modes}.get(custom_mode, f"MODE{custom_mode}")


@dataclass(frozen=True)
class PX4(Flavour):
    # generic name -> PX4 name: PX4 flies GUIDED targets (DO_REPOSITION) in LOITER (Hold)
    aliases: tuple[tuple[str, str], ...] = (("GUIDED", "LOITER"), ("AUTO", "MISSION"))

    def set_mode_params(self, mode: str) -> tuple[float, float, float]:
        mode = dict(self.aliases).get(mode, mode)
        if mode not in PX4_MODES:
            raise FlavourError(f"PX4 has no mode {mode!r}")
        main, sub = PX4_MODES[mode]
        return float(CUSTOM), float(main), float(sub)

    def mode_name(self, custom_mode: int) -> str:
        main, sub = (custom_mode >> 16) & 0xFF, (custom_mode >> 24) & 0xFF
        for name, (m, s) in PX4_MODES.items():
            if m == main and (s == sub or s == 0):
                return name
        return f"PX4 {main}/{sub}"


PX4_FLAVOUR = register(PX4("PX4", "px4", mavlink.MAV_AUTOPILOT_PX4, item0_is_home=False,
                           takeoff_altitude_amsl=True, default_param=float("nan"),
                           streams_unasked=True))
ARDUCOPTER = register(ArduPilot("ArduCopter", "ardupilot", mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA,
                                item0_is_home=True, takeoff_altitude_amsl=False,
                                modes=tuple(ARDUCOPTER_MODES.items())))
ARDUPLANE = register(ArduPilot("ArduPlane", "arduplane", mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA,
                               item0_is_home=True, takeoff_altitude_amsl=False,
                               modes=tuple(ARDUPLANE_MODES.items()), fixed_wing=True))


def flavours() -> tuple[Flavour, ...]:
    return tuple(_REGISTRY)


def flavour_of(autopilot: int, vehicle_type: int) -> Flavour:
    """The flavour of a vehicle from its HEARTBEAT fields."""
    for f in _REGISTRY:
        if f.matches(autopilot, vehicle_type):
            return f
    return ARDUCOPTER


def flavour_named(cli_name: str) -> Flavour:
    """The flavour users call ``cli_name`` (``--autopilot px4``)."""
    for f in _REGISTRY:
        if f.cli_name == cli_name:
            return f
    raise FlavourError(f"unknown autopilot {cli_name!r} (known: {', '.join(cli_names())})")


def cli_names() -> tuple[str, ...]:
    """The names users may give (``choices`` of every ``--autopilot``), ArduPilot first."""
    return tuple(sorted((f.cli_name for f in _REGISTRY), key=lambda n: (n != "ardupilot", n)))


def flavour_of_firmware(firmware: int) -> Flavour | None:
    """The flavour a plan file's ``firmwareType`` stands for (None: no registered one)."""
    for f in _REGISTRY:
        if f.firmware == firmware:
            return f
    return None


def item0_is_home(firmware: int) -> bool:
    """Whether missions for this firmware hold the home position as item 0: as its flavour
    says, and not for a firmware no flavour knows (QGroundControl's generic convention)."""
    f = flavour_of_firmware(firmware)
    return f is not None and f.item0_is_home
