"""Autopilot flavours: everything in which PX4 and ArduPilot differ, as data in one place.

A :class:`Flavour` holds custom-mode tables (per vehicle kind), the parameter set and
its integer encoding on the wire, default telemetry stream rates, arming behaviour,
whether mission item 0 is home, capability bits and version numbers, and its GCS
failsafe (:class:`LinkLossFailsafe`). The rest of the package asks the flavour instead
of testing ``if flavour == ...``. Flavours are registered by the name used in
``VehicleConfig.autopilot`` and on the command line (:data:`FLAVOURS`, filled by the
:func:`register_flavour` class decorator); the tables that depend on the airframe are
keyed by the vehicle model's name (``copter``, ``plane``). One module per flavour:
:mod:`.px4`, :mod:`.ardupilot`; adding one is a module with a registered
:class:`Flavour` subclass, imported here.
"""

from .base import (AUTO, FLAVOURS, GUIDED, HOLD, INT_TYPES, LAND, MANUAL_BEHAVIOURS, RTL, STRAIGHT, TAKEOFF,
                   Flavour, LinkLossFailsafe, ModeDef, ParamDef, Role, flavour_names, get_flavour,
                   register_flavour)
# registration order is the order of the command line's choices: px4 (the default) first
from .px4 import PX4_AUTO_SUB, PX4_MAIN, Px4  # isort: skip
from .ardupilot import ARDUCOPTER_MODES, ARDUPILOT_STREAM_GROUPS, ARDUPLANE_MODES, ArduPilot  # isort: skip

__all__ = ["AUTO", "FLAVOURS", "GUIDED", "HOLD", "INT_TYPES", "LAND", "MANUAL_BEHAVIOURS", "RTL", "STRAIGHT",
           "TAKEOFF", "Flavour", "LinkLossFailsafe", "ModeDef", "ParamDef", "Role", "flavour_names",
           "get_flavour", "register_flavour", "Px4", "PX4_MAIN", "PX4_AUTO_SUB", "ArduPilot", "ARDUCOPTER_MODES",
           "ARDUPLANE_MODES", "ARDUPILOT_STREAM_GROUPS"]
