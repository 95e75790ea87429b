"""Flight logic: what each mode behaviour and each mission item asks of the airframe.

The :class:`Navigator` turns the vehicle's mode, its takeoff/guided/hold targets and the
stored mission into one :class:`~fake_autopilot.kinematics.Guidance` per physics step,
and reports mission progress (current item, items reached, mission complete).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

from coopsearch_dialect import mavlink as mav

from . import flavours as fl
from .kinematics import Guidance

if TYPE_CHECKING:
    from .vehicle import Vehicle

NAV_ALT_FRAMES_AMSL = (mav.MAV_FRAME_GLOBAL, mav.MAV_FRAME_GLOBAL_INT)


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


def _p(v: float, default: float = 0.0) -> float:
    return default if (v is None or not math.isfinite(v)) else v


class Navigator:
    """Per-vehicle navigation state. Called once per physics step by the vehicle."""

    def __init__(self, v: "Vehicle") -> None:
        self.v = v
        self.hold: tuple[float, float, float] | None = None
        self.guided: tuple[float, float, float] | None = None
        self.takeoff_alt: float | None = None
        self.speed: float | None = None  # DO_CHANGE_SPEED
        self.rtl_phase = ""
        self.land_point: tuple[float, float] | None = None
        # mission execution
        self.current = 0
        self.item_started = False
        self.item_timer = 0.0
        self.item_origin: tuple[float, float] = (0.0, 0.0)
        self.arrived = False
        self.complete = False
        self.jump_counts: dict[int, int] = {}

    # -- helpers --------------------------------------------------------------------------
    @property
    def kind(self) -> str:
        return self.v.config.vehicle

    def first_item(self) -> int:
        return 1 if self.v.flavour.item0_is_home else 0

    def items(self) -> list[MissionItem]:
        return self.v.mission.plan(mav.MAV_MISSION_TYPE_MISSION)

    def here(self) -> tuple[float, float, float]:
        s = self.v.state
        return (s.north, s.east, s.up)

    def item_target(self, it: MissionItem) -> tuple[float, float, float]:
        s = self.v.state
        if it.x == 0 and it.y == 0:
            n, e = s.north, s.east
        else:
            n, e = self.v.geo.to_ne(it.x / 1e7, it.y / 1e7)
        up = _p(it.z, s.up)
        if it.frame in NAV_ALT_FRAMES_AMSL:
            up -= self.v.geo.alt0
        return (n, e, up)

    def acceptance(self, it: MissionItem | None = None) -> float:
        r = _p(it.param2) if it is not None and it.command == mav.MAV_CMD_NAV_WAYPOINT else 0.0
        if r > 0:
            return r
        return self.v.setting("plane_acceptance" if self.kind == "plane" else "acceptance",
                              "acceptance", 2.0 if self.kind == "copter" else 20.0)

    def loiter_radius(self) -> float:
        return abs(self.v.setting("loiter_radius", "loiter_radius", 60.0))

    def rtl_alt(self) -> float:
        return self.v.setting("plane_rtl_alt" if self.kind == "plane" else "rtl_alt", "rtl_alt", 30.0)

    # -- events from the vehicle ----------------------------------------------------------
    def on_mode(self, old: fl.ModeDef | None, new: fl.ModeDef) -> None:
        s = self.v.state
        b = new.behaviour
        self.hold = self.here()
        self.rtl_phase = ""
        if b == fl.GUIDED and (old is None or old.behaviour != fl.GUIDED):
            self.guided = None
        if b == fl.RTL:
            self.rtl_phase = "climb"
        if b == fl.LAND:
            self.land_point = self._land_point()
        if b == fl.TAKEOFF and self.takeoff_alt is None:
            self.takeoff_alt = self.v.setting("takeoff_alt", "takeoff_alt", 2.5) or 2.5
            if self.kind == "plane":
                self.takeoff_alt = max(self.takeoff_alt, 30.0)
        if b == fl.AUTO:
            if self.complete or self.current < self.first_item() or self.current >= len(self.items()):
                self.set_current(self.first_item())
            self.item_started = False
        if not s.airborne and b not in (fl.TAKEOFF, fl.GUIDED, fl.AUTO):
            self.takeoff_alt = None

    def _land_point(self) -> tuple[float, float]:
        s = self.v.state
        if self.kind == "plane":
            d = max(200.0, s.up * 12.0)
            return (s.north + math.cos(s.heading) * d, s.east + math.sin(s.heading) * d)
        return (s.north, s.east)

    def set_current(self, seq: int) -> None:
        self.current = seq
        self.item_started = False
        self.arrived = False
        self.complete = False
        self.v.mission.announce_current()

    def mission_changed(self) -> None:
        """A new mission was stored: restart from its first item."""
        self.jump_counts.clear()
        self.complete = False
        self.current = min(self.first_item(), max(0, len(self.items()) - 1)) if self.items() else 0
        self.item_started = False

    def request_takeoff(self, alt: float) -> None:
        self.takeoff_alt = alt

    # -- one step -------------------------------------------------------------------------
    def guidance(self, dt: float) -> Guidance:
        v, s = self.v, self.v.state
        if v.terminated:
            return Guidance("fall")
        if not v.armed:
            return Guidance("idle")
        b = v.mode.behaviour
        if self.takeoff_alt is not None and b in (fl.GUIDED, fl.TAKEOFF, fl.HOLD):
            if s.up >= self.takeoff_alt - 0.3 and s.airborne:
                self.hold = (s.north, s.east, self.takeoff_alt)
                self.takeoff_alt = None
                if b == fl.GUIDED:
                    self.guided = self.hold
                if b == fl.TAKEOFF and v.flavour.hold_after_takeoff:
                    hold = self.hold
                    v.set_mode(v.flavour.mode_for(self.kind, fl.GUIDED), reason="takeoff complete")
                    self.hold = self.guided = hold
            else:
                return Guidance("takeoff", up=self.takeoff_alt)
        if not s.airborne and b != fl.AUTO and b != fl.TAKEOFF:
            return Guidance("idle")
        if b == fl.HOLD or b == fl.TAKEOFF:
            return self._hold_at(self.hold or self.here())
        if b == fl.STRAIGHT:
            if self.kind == "plane":
                return Guidance("straight", up=(self.hold or self.here())[2])
            return self._hold_at(self.hold or self.here())
        if b == fl.GUIDED:
            tgt = self.guided or self.hold or self.here()
            if self.kind == "plane":
                if math.hypot(tgt[0] - s.north, tgt[1] - s.east) < self.loiter_radius() * 1.5 or self.arrived:
                    return Guidance("loiter", *tgt, radius=self.loiter_radius())
            return Guidance("goto", *tgt, speed=self.speed)
        if b == fl.RTL:
            return self._rtl()
        if b == fl.LAND:
            lp = self.land_point or self._land_point()
            return Guidance("land", lp[0], lp[1], 0.0)
        if b == fl.AUTO:
            return self._mission(dt)
        return Guidance("idle")

    def _hold_at(self, p: tuple[float, float, float]) -> Guidance:
        if self.kind == "plane":
            return Guidance("loiter", *p, radius=self.loiter_radius())
        return Guidance("goto", *p)

    def _rtl(self) -> Guidance:
        s = self.v.state
        alt = max(self.rtl_alt(), 0.0)
        if not s.airborne:
            return Guidance("idle")
        if self.rtl_phase == "climb":
            if s.up >= alt - 0.5 or self.kind == "plane":
                self.rtl_phase = "return"
            else:
                return Guidance("goto", s.north, s.east, alt)
        target_alt = max(alt, 0.0) if self.kind == "copter" else max(alt, 30.0)
        dist = math.hypot(s.north, s.east)
        if self.kind == "plane":
            if dist < self.loiter_radius() * 1.5:
                return Guidance("loiter", 0.0, 0.0, target_alt, radius=self.loiter_radius())
            return Guidance("goto", 0.0, 0.0, target_alt, speed=self.speed)
        if self.rtl_phase == "return":
            if dist < 1.0:
                self.rtl_phase = "land"
            else:
                return Guidance("goto", 0.0, 0.0, max(s.up, target_alt), speed=self.speed)
        return Guidance("land", 0.0, 0.0, 0.0)

    # -- mission execution ----------------------------------------------------------------
    def _mission(self, dt: float) -> Guidance:
        s = self.v.state
        items = self.items()
        for _ in range(len(items) + 1):  # run through DO items in one step
            if self.complete or self.current >= len(items):
                if not self.complete:
                    self._complete()
                return self._hold_at(self.hold or self.here()) if s.airborne else Guidance("idle")
            it = items[self.current]
            if not self.item_started:
                self.item_started = True
                self.item_timer = 0.0
                self.arrived = False
                self.item_origin = (s.north, s.east)
                if it.command == mav.MAV_CMD_NAV_TAKEOFF:
                    alt = self.item_target(it)[2]
                    if s.airborne and s.up >= alt - 0.5:
                        self._reached(it)
                        continue
                    self.takeoff_alt = alt
            g = self._item(it, dt)
            if g is None:
                continue  # item finished at once; go on with the next
            return g
        return self._hold_at(self.here())

    def _reached(self, it: MissionItem) -> None:
        self.v.mission.item_reached(it.seq)
        self.hold = self.here()
        nxt = it.seq + 1
        self.set_current(nxt)
        if nxt >= len(self.items()):
            self._complete()

    def _complete(self) -> None:
        if not self.complete:
            self.complete = True
            self.hold = self.here()
            self.v.mission.announce_current()

    def _item(self, it: MissionItem, dt: float) -> Guidance | None:
        v, s = self.v, self.v.state
        c = it.command
        if c == mav.MAV_CMD_NAV_TAKEOFF:
            alt = self.takeoff_alt if self.takeoff_alt is not None else self.item_target(it)[2]
            if s.airborne and s.up >= alt - 0.5:
                self.takeoff_alt = None
                self._reached(it)
                return None
            return Guidance("takeoff", up=alt)
        if not s.airborne and c not in (mav.MAV_CMD_NAV_LAND, mav.MAV_CMD_NAV_RETURN_TO_LAUNCH):
            if v.flavour.needs_takeoff or self.kind == "plane":
                return Guidance("idle")  # waits on the ground (and auto-disarms)
        if c in (mav.MAV_CMD_NAV_WAYPOINT, mav.MAV_CMD_NAV_LOITER_TIME, mav.MAV_CMD_NAV_LOITER_TURNS,
                 mav.MAV_CMD_NAV_LOITER_UNLIM, mav.MAV_CMD_NAV_LOITER_TO_ALT,
                 mav.MAV_CMD_NAV_CONTINUE_AND_CHANGE_ALT):
            tgt = self.item_target(it)
            dn, de = tgt[0] - s.north, tgt[1] - s.east
            dist = math.hypot(dn, de)
            if not self.arrived:
                acc = self.acceptance(it) if c == mav.MAV_CMD_NAV_WAYPOINT else max(self.acceptance(), 1.0)
                passed = False
                if self.kind == "plane":
                    on, oe = self.item_origin
                    ln, le = tgt[0] - on, tgt[1] - oe
                    passed = (ln or le) and ((s.north - tgt[0]) * ln + (s.east - tgt[1]) * le) > 0
                vertical_ok = abs(tgt[2] - s.up) < (3.0 if self.kind == "copter" else 10.0)
                if (dist <= acc or passed) and (vertical_ok or self.kind == "plane"):
                    self.arrived = True
            if self.arrived:
                self.item_timer += dt
                if c == mav.MAV_CMD_NAV_WAYPOINT:
                    hold = _p(it.param1) if self.kind == "copter" else 0.0
                    if self.item_timer >= hold:
                        self._reached(it)
                        return None
                elif c == mav.MAV_CMD_NAV_LOITER_TIME:
                    if self.item_timer >= _p(it.param1):
                        self._reached(it)
                        return None
                elif c == mav.MAV_CMD_NAV_LOITER_TURNS:
                    r = max(abs(_p(it.param3)), self.loiter_radius() if self.kind == "plane" else 5.0)
                    spd = self.speed or self.v.limits.cruise_speed
                    if self.item_timer >= _p(it.param1, 1.0) * 2 * math.pi * r / max(spd, 1.0):
                        self._reached(it)
                        return None
                elif c in (mav.MAV_CMD_NAV_LOITER_TO_ALT, mav.MAV_CMD_NAV_CONTINUE_AND_CHANGE_ALT):
                    if abs(tgt[2] - s.up) < 1.0:
                        self._reached(it)
                        return None
                if self.kind == "plane":
                    r = abs(_p(it.param3)) if c != mav.MAV_CMD_NAV_WAYPOINT else 0.0
                    return Guidance("loiter", *tgt, radius=r or self.loiter_radius())
                return Guidance("goto", *tgt)
            return Guidance("goto", *tgt, speed=self.speed)
        if c == mav.MAV_CMD_NAV_LAND:
            if not self.item_started or self.land_point is None or self.arrived is False:
                tgt = self.item_target(it)
                self.land_point = (tgt[0], tgt[1]) if (it.x or it.y) else self._land_point()
                self.arrived = True
            if not s.airborne and s.speed < 0.1 and self.item_timer > 0:
                self._reached(it)
                return None
            self.item_timer += dt
            return Guidance("land", self.land_point[0], self.land_point[1], 0.0)
        if c == mav.MAV_CMD_NAV_RETURN_TO_LAUNCH:
            if not self.arrived:
                self.arrived = True
                self.rtl_phase = "climb"
                self.item_timer = 0.0
            self.item_timer += dt
            if not s.airborne and self.item_timer > dt:
                self._reached(it)
                return None
            if self.kind == "plane" and math.hypot(s.north, s.east) < self.loiter_radius() * 1.5:
                self._reached(it)
                return None
            return self._rtl()
        if c == mav.MAV_CMD_DO_CHANGE_SPEED:
            spd = _p(it.param2, -1.0)
            if spd > 0:
                self.speed = spd
            self._reached(it)
            return None
        if c == mav.MAV_CMD_DO_JUMP:
            target, repeat = int(_p(it.param1)), int(_p(it.param2))
            done = self.jump_counts.get(it.seq, 0)
            self.v.mission.item_reached(it.seq)
            if (repeat < 0 or done < repeat) and 0 <= target < len(self.items()):
                self.jump_counts[it.seq] = done + 1
                self.set_current(target)
            else:
                self.set_current(it.seq + 1)
            return None
        # any other item (DO_*/CONDITION_*/unknown NAV): nothing to fly, move on
        self._reached(it)
        return None
