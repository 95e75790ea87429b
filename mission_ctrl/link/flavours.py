"""What differs between autopilots, as the ground side needs it: one class per family.

Chosen from the vehicle's HEARTBEAT (``autopilot`` and ``type``). Each says how to command
a named flight mode, how to read one back, and whether the vehicle keeps its home
position as mission item 0 (ArduPilot does, PX4 does not).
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


class FlavourError(ValueError):
    """A mode this autopilot does not have."""


@dataclass(frozen=True)
class Flavour:
    name: str
    item0_is_home: bool

    def set_mode_params(self, mode: str) -> tuple[float, float, float]:
        """param1..3 of MAV_CMD_DO_SET_MODE for a generic or native mode name."""
        raise NotImplementedError

    def mode_name(self, custom_mode: int) -> str:
        raise NotImplementedError


@dataclass(frozen=True)
class ArduPilot(Flavour):
    modes: tuple[tuple[str, int], ...] = ()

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


ARDUCOPTER = ArduPilot("ArduCopter", True, tuple(ARDUCOPTER_MODES.items()))
ARDUPLANE = ArduPilot("ArduPlane", True, tuple(ARDUPLANE_MODES.items()))
PX4_FLAVOUR = PX4("PX4", False)

_FIXED_WING = {mavlink.MAV_TYPE_FIXED_WING}


def flavour_of(autopilot: int, vehicle_type: int) -> Flavour:
    """The flavour of a vehicle from its HEARTBEAT fields."""
    if autopilot == mavlink.MAV_AUTOPILOT_PX4:
        return PX4_FLAVOUR
    if vehicle_type in _FIXED_WING:
        return ARDUPLANE
    return ARDUCOPTER
