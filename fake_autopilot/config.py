"""Configuration of one simulated vehicle (:class:`VehicleConfig`).

Which autopilot flavour and vehicle model it runs are names looked up in the registries
:data:`fake_autopilot.flavours.FLAVOURS` and :data:`fake_autopilot.models.MODELS`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from coopsearch_dialect import mavlink as mav

from . import flavours as fl
from . import models
from .link import FaultConfig
from .services import AUTOPILOT_COMPONENT
from .services.mission import MissionFaults
from .services.param import SYSID_PARAMS

DEFAULT_HOME = (47.397742, 8.545594, 488.0)  # the PX4 SITL default home


@dataclass
class VehicleConfig:
    """Configuration of one simulated vehicle."""

    sysid: int = 1
    autopilot: str = "px4"  # a name in flavours.FLAVOURS: px4 | ardupilot
    vehicle: str = "copter"  # a name in models.MODELS: copter | plane
    endpoint: str = "udpout:127.0.0.1:14540"
    home: tuple[float, float, float] = DEFAULT_HOME  # lat, lon (deg), alt AMSL (m)
    heading_deg: float = 0.0
    arm_settle_s: float | None = None  # None: flavour default (ArduPilot 5 s, PX4 0 s)
    faults: FaultConfig = field(default_factory=FaultConfig)
    mission_faults: MissionFaults = field(default_factory=MissionFaults)
    signing_key: bytes | None = None
    sensor_component: int = mav.MAV_COMP_ID_ONBOARD_COMPUTER
    scan_retry_s: float = 0.2  # first repeat of an unacknowledged scan (wall s) ...
    scan_retry_max_s: float = 0.5  # ... doubling up to this; small, as repeats are cheap
    max_dt: float = 0.1  # largest physics sub-step, simulated seconds
    # periodic heartbeats (autopilot and payload, 1 Hz of simulated time) at most this often
    # in wall time; 0: no limit. A lockstep clock that runs at tens of times real time
    # would otherwise beat tens of times a second. Beats on events are never held back.
    heartbeat_min_wall_s: float = 0.0
    params: dict[str, float] = field(default_factory=dict)  # initial parameter values by name
    # the GCS failsafe counts the controller's silence in wall time as well as in simulated
    # time (a controller beats once per wall second, whatever the simulated clock's pace);
    # False: simulated time only, for a world whose controller beats in simulated time
    failsafe_wall_clock: bool = True

    def validate(self) -> None:
        if not 1 <= self.sysid <= 255:
            raise ValueError(f"sysid must be 1..255, got {self.sysid}")
        if self.autopilot not in fl.FLAVOURS:
            raise ValueError(f"autopilot must be one of {', '.join(fl.FLAVOURS)}, got {self.autopilot!r}")
        if self.vehicle not in models.MODELS:
            raise ValueError(f"vehicle must be {' or '.join(models.MODELS)}, got {self.vehicle!r}")
        lat, lon, alt = self.home
        if not (-90 <= lat <= 90 and -180 <= lon <= 180 and math.isfinite(alt)):
            raise ValueError(f"home out of range: {self.home}")
        if not 1 <= self.sensor_component <= 255 or self.sensor_component == AUTOPILOT_COMPONENT:
            raise ValueError("sensor component must be 2..255")
        if self.arm_settle_s is not None and not self.arm_settle_s >= 0:
            raise ValueError("arm settle time must be >= 0")
        if not 0 < self.scan_retry_s <= self.scan_retry_max_s:
            raise ValueError("scan retry times must satisfy 0 < scan_retry_s <= scan_retry_max_s")
        if not 0 < self.max_dt <= 1.0:
            raise ValueError("max_dt must be in (0, 1]")
        if not 0 <= self.heartbeat_min_wall_s <= 1.0:
            raise ValueError("heartbeat_min_wall_s must be in [0, 1]")
        self.faults.validate()
        self.mission_faults.validate()
        check_params(self.autopilot, self.vehicle, self.params)


def check_params(autopilot: str, vehicle: str, params: dict[str, float]) -> None:
    """Refuse (ValueError) initial values the flavour's parameter table does not take:
    unknown names, the system id's mirrors, non-numbers, values out of range and
    fractions for integer parameters."""
    defs = {d.name: d for d in fl.get_flavour(autopilot).params(vehicle)}
    for name, value in params.items():
        d = defs.get(name)
        if d is None:
            raise ValueError(f"unknown parameter {name!r} ({autopilot} {vehicle})")
        if name in SYSID_PARAMS:
            raise ValueError(f"parameter {name} is the system id: set that instead")
        try:
            v = float(value)
        except (TypeError, ValueError):
            raise ValueError(f"parameter {name}: not a number: {value!r}") from None
        if not (math.isfinite(v) and d.min <= v <= d.max):
            raise ValueError(f"parameter {name} must be in [{d.min:g}, {d.max:g}], got {value!r}")
        if d.type in fl.INT_TYPES and v != int(v):
            raise ValueError(f"parameter {name} takes an integer, got {value!r}")
