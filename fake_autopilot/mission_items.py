"""How each mission item is flown: a table from MAV_CMD to one small function.

:data:`ITEMS` maps a MAV_CMD to an :class:`ItemRule`, filled by the :func:`flies`
decorator: adding a mission item is one decorated function here. A rule's ``fly(nav, it,
dt)`` returns the :class:`~fake_autopilot.kinematics.Guidance` for this physics step, or
``None`` when the item finished at once (the navigator then goes on with the next one).
Items without a rule have nothing to fly (DO_*/CONDITION_*/unknown NAV) and are passed.
Where the airframe matters, the functions ask the vehicle model (``nav.v.model``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Callable

from coopsearch_dialect import mavlink as mav

from .kinematics import Guidance

C = mav


@dataclass
class MissionItem:
    """One stored mission/fence/rally item (MISSION_ITEM_INT fields, lat/lon as degE7)."""

    seq: int
    frame: int
    command: int
    current: int
    autocontinue: int
    param1: float
    param2: float
    param3: float
    param4: float
    x: int
    y: int
    z: float
    mission_type: int = mav.MAV_MISSION_TYPE_MISSION


def param(v: float, default: float = 0.0) -> float:
    """A mission item parameter, ``default`` when it is unset (NaN)."""
    return default if (v is None or not math.isfinite(v)) else v


FlyFn = Callable[[Any, MissionItem, float], "Guidance | None"]


@dataclass(frozen=True)
class ItemRule:
    """How one MAV_CMD is flown.

    ``start(nav, it)`` runs once when the item becomes current and returns True if it is
    already done. Unless ``from_ground``, an item met on the ground waits there for a
    takeoff when the flavour or the airframe needs one.
    """

    fly: FlyFn
    from_ground: bool = False
    start: Callable[[Any, MissionItem], bool] | None = None


ITEMS: dict[int, ItemRule] = {}


def flies(*commands: int, from_ground: bool = False,
          start: Callable[[Any, MissionItem], bool] | None = None) -> Callable[[FlyFn], FlyFn]:
    """Decorator: ``fn`` flies the mission items ``commands``."""

    def register(fn: FlyFn) -> FlyFn:
        for c in commands:
            if c in ITEMS:
                raise ValueError(f"mission item {c} has two rules")
            ITEMS[c] = ItemRule(fn, from_ground, start)
        return fn

    return register


def start_item(nav: Any, it: MissionItem) -> bool:
    """The item just became current; True if it is done already."""
    rule = ITEMS.get(it.command)
    return rule is not None and rule.start is not None and rule.start(nav, it)


def fly_item(nav: Any, it: MissionItem, dt: float) -> Guidance | None:
    """Guidance for the current item (``None``: it finished, go on with the next)."""
    rule = ITEMS.get(it.command, _PASS)
    v = nav.v
    if not rule.from_ground and not v.state.airborne and (v.flavour.needs_takeoff or v.model.needs_takeoff):
        return Guidance("idle")  # waits on the ground (and auto-disarms)
    return rule.fly(nav, it, dt)


def _pass(nav: Any, it: MissionItem, dt: float) -> Guidance | None:
    """Any item without a rule (DO_*/CONDITION_*/unknown NAV): nothing to fly, move on."""
    nav.reached(it)
    return None


_PASS = ItemRule(_pass)


# -- takeoff, land, return ------------------------------------------------------------------
def _start_takeoff(nav: Any, it: MissionItem) -> bool:
    s = nav.v.state
    alt = nav.item_target(it)[2]
    if s.airborne and s.up >= alt - 0.5:
        nav.reached(it)
        return True
    nav.takeoff_alt = alt
    return False


@flies(C.MAV_CMD_NAV_TAKEOFF, from_ground=True, start=_start_takeoff)
def takeoff(nav: Any, it: MissionItem, dt: float) -> Guidance | None:
    s = nav.v.state
    alt = nav.takeoff_alt if nav.takeoff_alt is not None else nav.item_target(it)[2]
    if s.airborne and s.up >= alt - 0.5:
        nav.takeoff_alt = None
        nav.reached(it)
        return None
    return Guidance("takeoff", up=alt)


@flies(C.MAV_CMD_NAV_LAND, from_ground=True)
def land(nav: Any, it: MissionItem, dt: float) -> Guidance | None:
    s = nav.v.state
    if not nav.item_started or nav.land_point is None or nav.arrived is False:
        tgt = nav.item_target(it)
        nav.land_point = (tgt[0], tgt[1]) if (it.x or it.y) else nav.v.model.land_point(s)
        nav.arrived = True
    if not s.airborne and s.speed < 0.1 and nav.item_timer > 0:
        nav.reached(it)
        return None
    nav.item_timer += dt
    return Guidance("land", nav.land_point[0], nav.land_point[1], 0.0)


@flies(C.MAV_CMD_NAV_RETURN_TO_LAUNCH, from_ground=True)
def return_to_launch(nav: Any, it: MissionItem, dt: float) -> Guidance | None:
    if not nav.arrived:
        nav.arrived = True
        nav.rtl_phase = "climb"
        nav.item_timer = 0.0
    nav.item_timer += dt
    if (not nav.v.state.airborne and nav.item_timer > dt) or nav.v.model.rtl_item_done(nav):
        nav.reached(it)
        return None
    return nav.rtl()


# -- position items: fly there, then stay until the item's condition holds -------------------
def _at_position(nav: Any, it: MissionItem, dt: float, acceptance: float,
                 done: Callable[[tuple[float, float, float]], bool], radius: float = 0.0) -> Guidance | None:
    """Fly to the item's point; once within ``acceptance`` count time there until ``done``,
    staying at the point (circling at ``radius`` where the airframe circles)."""
    model = nav.v.model
    tgt = nav.item_target(it)
    if not nav.arrived and model.item_arrived(nav, tgt, acceptance):
        nav.arrived = True
    if not nav.arrived:
        return Guidance("goto", *tgt, speed=nav.speed)
    nav.item_timer += dt
    if done(tgt):
        nav.reached(it)
        return None
    return model.hold(nav, tgt, radius)


def _loiter_acceptance(nav: Any) -> float:
    return max(nav.acceptance(), 1.0)


@flies(C.MAV_CMD_NAV_WAYPOINT)
def waypoint(nav: Any, it: MissionItem, dt: float) -> Guidance | None:
    hold = nav.v.model.waypoint_hold(param(it.param1))
    return _at_position(nav, it, dt, nav.acceptance(it), lambda tgt: nav.item_timer >= hold)


@flies(C.MAV_CMD_NAV_LOITER_TIME)
def loiter_time(nav: Any, it: MissionItem, dt: float) -> Guidance | None:
    return _at_position(nav, it, dt, _loiter_acceptance(nav), lambda tgt: nav.item_timer >= param(it.param1),
                        abs(param(it.param3)))


@flies(C.MAV_CMD_NAV_LOITER_TURNS)
def loiter_turns(nav: Any, it: MissionItem, dt: float) -> Guidance | None:
    def done(tgt: tuple[float, float, float]) -> bool:
        r = max(abs(param(it.param3)), nav.v.model.min_turns_radius(nav))
        spd = nav.speed or nav.v.limits.cruise_speed
        return nav.item_timer >= param(it.param1, 1.0) * 2 * math.pi * r / max(spd, 1.0)

    return _at_position(nav, it, dt, _loiter_acceptance(nav), done, abs(param(it.param3)))


@flies(C.MAV_CMD_NAV_LOITER_UNLIM)
def loiter_unlimited(nav: Any, it: MissionItem, dt: float) -> Guidance | None:
    return _at_position(nav, it, dt, _loiter_acceptance(nav), lambda tgt: False, abs(param(it.param3)))


@flies(C.MAV_CMD_NAV_LOITER_TO_ALT, C.MAV_CMD_NAV_CONTINUE_AND_CHANGE_ALT)
def change_altitude(nav: Any, it: MissionItem, dt: float) -> Guidance | None:
    return _at_position(nav, it, dt, _loiter_acceptance(nav),
                        lambda tgt: abs(tgt[2] - nav.v.state.up) < 1.0, abs(param(it.param3)))


# -- DO items that the navigator acts on ------------------------------------------------------
@flies(C.MAV_CMD_DO_CHANGE_SPEED)
def change_speed(nav: Any, it: MissionItem, dt: float) -> Guidance | None:
    spd = param(it.param2, -1.0)
    if spd > 0:
        nav.speed = spd
    nav.reached(it)
    return None


@flies(C.MAV_CMD_DO_JUMP)
def jump(nav: Any, it: MissionItem, dt: float) -> Guidance | None:
    target, repeat = int(param(it.param1)), int(param(it.param2))
    done = nav.jump_counts.get(it.seq, 0)
    nav.v.mission.item_reached(it.seq)
    if (repeat < 0 or done < repeat) and 0 <= target < len(nav.items()):
        nav.jump_counts[it.seq] = done + 1
        nav.set_current(target)
    else:
        nav.set_current(it.seq + 1)
    return None
