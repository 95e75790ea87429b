"""Vehicle models: everything in which a multicopter and a fixed-wing plane differ.

A :class:`VehicleModel` carries the airframe's MAVLink type, its kinematic limits and
point-mass step function, the parameters that tune it, and how it takes off, holds a
point, flies to a guided target, returns to launch, lands and flies a mission item. The
navigator and the services ask the model instead of testing the vehicle kind.
Models are registered by the name used in ``VehicleConfig.vehicle`` and on the command
line (:data:`MODELS`); adding an airframe is one subclass here (plus its mode and
parameter tables in each flavour, :mod:`fake_autopilot.flavours`).

The methods that decide guidance take the :class:`~fake_autopilot.navigation.Navigator`
as ``nav`` (its vehicle is ``nav.v``); they may update the navigator's state.
"""

from __future__ import annotations

import math
from typing import Any, Callable, ClassVar

from coopsearch_dialect import mavlink as mav

from .kinematics import Guidance, KinState, Limits, step_copter, step_plane

Point = tuple[float, float, float]

MODELS: dict[str, type["VehicleModel"]] = {}


def register_model(cls: type["VehicleModel"]) -> type["VehicleModel"]:
    """Class decorator: make a model available under ``cls.name``."""
    if not cls.name or cls.name in MODELS:
        raise ValueError(f"vehicle model name {cls.name!r} missing or taken")
    MODELS[cls.name] = cls
    return cls


def model_names() -> list[str]:
    """Names of the registered models, in registration order (``copter``, ``plane``)."""
    return list(MODELS)


def get_model(name: str) -> "VehicleModel":
    """A model object by name."""
    try:
        return MODELS[name]()
    except KeyError:
        raise ValueError(f"unknown vehicle model {name!r} (choose from {', '.join(MODELS)})") from None


class VehicleModel:
    """Base class of an airframe model; see :data:`MODELS` for the registered ones."""

    name: ClassVar[str] = ""
    mav_type: ClassVar[int] = mav.MAV_TYPE_GENERIC
    airframe_id: ClassVar[int] = 0  # low byte of AUTOPILOT_VERSION.uid
    limits: ClassVar[Limits]  # defaults; each vehicle works on a copy
    step: ClassVar[Callable[[KinState, Limits, Guidance, float], None]]  # point-mass physics
    # flavour roles (fake_autopilot.flavours.Role) of the waypoint acceptance radius and the
    # RTL altitude, and the acceptance radius when the flavour has no such parameter
    acceptance_role: ClassVar[str] = "acceptance"
    default_acceptance: ClassVar[float] = 2.0
    rtl_alt_role: ClassVar[str] = "rtl_alt"
    # whether the airframe must fly a takeoff item before AUTO can move it off the ground
    # (it waits on the ground otherwise, whatever the flavour)
    needs_takeoff: ClassVar[bool] = False
    airborne_takeoff_result: ClassVar[int] = mav.MAV_RESULT_ACCEPTED  # NAV_TAKEOFF while flying

    def tune(self, v: Any) -> None:
        """Apply the vehicle's parameters to its limits (at start and after every PARAM_SET)."""

    def pitch(self, s: KinState) -> float:
        """Pitch angle reported in ATTITUDE, rad."""
        return 0.0

    def takeoff_alt(self, alt: float) -> float:
        """Takeoff altitude of the takeoff mode, from the flavour's default ``alt``."""
        return alt

    def land_point(self, s: KinState) -> tuple[float, float]:
        """Where a LAND started at state ``s`` touches down."""
        raise NotImplementedError

    def hold(self, nav: Any, p: Point, radius: float = 0.0) -> Guidance:
        """Stay at ``p`` (``radius``: a loiter radius asked for, 0 for the default)."""
        raise NotImplementedError

    def straight(self, nav: Any, p: Point) -> Guidance:
        """The manual modes ("wings level") entered at ``p``."""
        return self.hold(nav, p)

    def guided(self, nav: Any, tgt: Point) -> Guidance:
        """Fly to the guided target ``tgt``."""
        return Guidance("goto", *tgt, speed=nav.speed)

    def rtl(self, nav: Any, alt: float) -> Guidance:
        """Return to launch at ``alt`` above home (the vehicle is in the air)."""
        raise NotImplementedError

    # -- mission items ----------------------------------------------------------------------
    def item_arrived(self, nav: Any, tgt: Point, acceptance: float) -> bool:
        """Whether a position item with target ``tgt`` counts as reached."""
        raise NotImplementedError

    def waypoint_hold(self, requested: float) -> float:
        """Seconds to stay at a waypoint whose hold time (param1) is ``requested``."""
        return requested

    def min_turns_radius(self, nav: Any) -> float:
        """Smallest circle radius of a LOITER_TURNS item (it sets how long the turns take)."""
        raise NotImplementedError

    def rtl_item_done(self, nav: Any) -> bool:
        """Whether an RTL mission item is complete while still flying."""
        return False


@register_model
class Copter(VehicleModel):
    """Multicopter: hovers, climbs on the spot, lands where it stands."""

    name = "copter"
    mav_type = mav.MAV_TYPE_QUADROTOR
    airframe_id = 1
    limits = Limits(cruise_speed=10.0, max_speed=15.0, min_speed=0.0, climb_rate=2.5,
                    sink_rate=1.5, accel=4.0)
    step = staticmethod(step_copter)

    def tune(self, v: Any) -> None:
        v.limits.cruise_speed = v.setting("wp_speed", "wp_speed", v.limits.cruise_speed)
        v.limits.climb_rate = v.setting("climb", "climb", v.limits.climb_rate)

    def land_point(self, s: KinState) -> tuple[float, float]:
        return (s.north, s.east)

    def hold(self, nav: Any, p: Point, radius: float = 0.0) -> Guidance:
        return Guidance("goto", *p)

    def rtl(self, nav: Any, alt: float) -> Guidance:
        """Climb to ``alt`` over the spot, fly home, land."""
        s = nav.v.state
        if nav.rtl_phase == "climb":
            if s.up >= alt - 0.5:
                nav.rtl_phase = "return"
            else:
                return Guidance("goto", s.north, s.east, alt)
        target_alt = max(alt, 0.0)
        if nav.rtl_phase == "return":
            if math.hypot(s.north, s.east) < 1.0:
                nav.rtl_phase = "land"
            else:
                return Guidance("goto", 0.0, 0.0, max(s.up, target_alt), speed=nav.speed)
        return Guidance("land", 0.0, 0.0, 0.0)

    def item_arrived(self, nav: Any, tgt: Point, acceptance: float) -> bool:
        s = nav.v.state
        return math.hypot(tgt[0] - s.north, tgt[1] - s.east) <= acceptance and abs(tgt[2] - s.up) < 3.0

    def min_turns_radius(self, nav: Any) -> float:
        return 5.0


@register_model
class Plane(VehicleModel):
    """Fixed-wing plane: cannot stop (loiters instead), takes off along its heading after a
    ground roll, glides in to land ahead of where the landing started."""

    name = "plane"
    mav_type = mav.MAV_TYPE_FIXED_WING
    airframe_id = 2
    limits = Limits(cruise_speed=18.0, max_speed=25.0, min_speed=12.0, climb_rate=4.0,
                    sink_rate=3.0, accel=2.0, max_bank=math.radians(45.0))
    step = staticmethod(step_plane)
    acceptance_role = "plane_acceptance"
    default_acceptance = 20.0
    rtl_alt_role = "plane_rtl_alt"
    needs_takeoff = True
    airborne_takeoff_result = mav.MAV_RESULT_DENIED
    min_takeoff_alt = 30.0
    min_rtl_alt = 30.0

    def tune(self, v: Any) -> None:
        v.limits.cruise_speed = v.setting("plane_speed", "plane_speed", v.limits.cruise_speed)

    def pitch(self, s: KinState) -> float:
        return math.atan2(s.vz, max(s.speed, 1.0))

    def takeoff_alt(self, alt: float) -> float:
        return max(alt, self.min_takeoff_alt)

    def land_point(self, s: KinState) -> tuple[float, float]:
        d = max(200.0, s.up * 12.0)
        return (s.north + math.cos(s.heading) * d, s.east + math.sin(s.heading) * d)

    def hold(self, nav: Any, p: Point, radius: float = 0.0) -> Guidance:
        return Guidance("loiter", *p, radius=radius or nav.loiter_radius())

    def straight(self, nav: Any, p: Point) -> Guidance:
        return Guidance("straight", up=p[2])

    def guided(self, nav: Any, tgt: Point) -> Guidance:
        """Fly to the target, then circle it."""
        s = nav.v.state
        if math.hypot(tgt[0] - s.north, tgt[1] - s.east) < nav.loiter_radius() * 1.5 or nav.arrived:
            return Guidance("loiter", *tgt, radius=nav.loiter_radius())
        return super().guided(nav, tgt)

    def _near_home(self, nav: Any) -> bool:
        s = nav.v.state
        return math.hypot(s.north, s.east) < nav.loiter_radius() * 1.5

    def rtl(self, nav: Any, alt: float) -> Guidance:
        """Fly home climbing on the way, then loiter over home (no automatic landing)."""
        if nav.rtl_phase == "climb":
            nav.rtl_phase = "return"
        target_alt = max(alt, self.min_rtl_alt)
        if self._near_home(nav):
            return Guidance("loiter", 0.0, 0.0, target_alt, radius=nav.loiter_radius())
        return Guidance("goto", 0.0, 0.0, target_alt, speed=nav.speed)

    def item_arrived(self, nav: Any, tgt: Point, acceptance: float) -> bool:
        """Within the acceptance radius, or past the target along the leg from where the item
        began (a plane that misses the circle does not come back for it); altitude is ignored."""
        s = nav.v.state
        if math.hypot(tgt[0] - s.north, tgt[1] - s.east) <= acceptance:
            return True
        on, oe = nav.item_origin
        ln, le = tgt[0] - on, tgt[1] - oe
        return bool((ln or le) and ((s.north - tgt[0]) * ln + (s.east - tgt[1]) * le) > 0)

    def waypoint_hold(self, requested: float) -> float:
        return 0.0

    def min_turns_radius(self, nav: Any) -> float:
        return nav.loiter_radius()

    def rtl_item_done(self, nav: Any) -> bool:
        return self._near_home(nav)
