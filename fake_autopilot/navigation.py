"""Flight logic: what each mode behaviour and each mission item asks of the airframe.

The :class:`Navigator` turns the vehicle's mode, its takeoff/guided/hold targets and the
stored mission into one :class:`~fake_autopilot.kinematics.Guidance` per physics step,
and reports mission progress (current item, items reached, mission complete). What
differs between airframes it asks the vehicle model (:mod:`fake_autopilot.models`);
each mission item is flown by its rule in :mod:`fake_autopilot.mission_items`.
"""

from __future__ import annotations

from typing import Any

from coopsearch_dialect import mavlink as mav

from . import flavours as fl
from .kinematics import Guidance
from .mission_items import MissionItem, fly_item, start_item
from .mission_items import param as _p

__all__ = ["Navigator", "MissionItem", "NAV_ALT_FRAMES_AMSL"]

NAV_ALT_FRAMES_AMSL = (mav.MAV_FRAME_GLOBAL, mav.MAV_FRAME_GLOBAL_INT)


class Navigator:
    """Per-vehicle navigation state. Called once per physics step by the vehicle."""

    def __init__(self, v: Any) -> None:  # v: the Vehicle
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
        m = self.v.model
        return self.v.setting(m.acceptance_role, "acceptance", m.default_acceptance)

    def loiter_radius(self) -> float:
        return abs(self.v.setting("loiter_radius", "loiter_radius", 60.0))

    def rtl_alt(self) -> float:
        return self.v.setting(self.v.model.rtl_alt_role, "rtl_alt", 30.0)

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
            self.land_point = self.v.model.land_point(s)
        if b == fl.TAKEOFF and self.takeoff_alt is None:
            self.takeoff_alt = self.v.model.takeoff_alt(self.v.setting("takeoff_alt", "takeoff_alt", 2.5) or 2.5)
        if b == fl.AUTO:
            if self.complete or self.current < self.first_item() or self.current >= len(self.items()):
                self.set_current(self.first_item())
            self.item_started = False
        if not s.airborne and b not in (fl.TAKEOFF, fl.GUIDED, fl.AUTO):
            self.takeoff_alt = None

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
                self._takeoff_done()
            else:
                return Guidance("takeoff", up=self.takeoff_alt)
        if not s.airborne and b != fl.AUTO and b != fl.TAKEOFF:
            return Guidance("idle")
        if b == fl.HOLD or b == fl.TAKEOFF:
            return v.model.hold(self, self.hold or self.here())
        if b == fl.STRAIGHT:
            return v.model.straight(self, self.hold or self.here())
        if b == fl.GUIDED:
            return v.model.guided(self, self.guided or self.hold or self.here())
        if b == fl.RTL:
            return self.rtl()
        if b == fl.LAND:
            lp = self.land_point or v.model.land_point(s)
            return Guidance("land", lp[0], lp[1], 0.0)
        if b == fl.AUTO:
            return self._mission(dt)
        return Guidance("idle")

    def _takeoff_done(self) -> None:
        """The takeoff altitude is reached: hold there (PX4: in its hold mode)."""
        v, s = self.v, self.v.state
        b = v.mode.behaviour
        self.hold = (s.north, s.east, self.takeoff_alt)
        self.takeoff_alt = None
        if b == fl.GUIDED:
            self.guided = self.hold
        if b == fl.TAKEOFF and v.flavour.hold_after_takeoff:
            hold = self.hold
            v.set_mode(v.flavour.mode_for(self.kind, fl.GUIDED), reason="takeoff complete")
            self.hold = self.guided = hold

    def rtl(self) -> Guidance:
        """Return to launch, in the airframe's way (copter: climb, return, land)."""
        alt = max(self.rtl_alt(), 0.0)
        if not self.v.state.airborne:
            return Guidance("idle")
        return self.v.model.rtl(self, alt)

    # -- mission execution ----------------------------------------------------------------
    def _mission(self, dt: float) -> Guidance:
        s = self.v.state
        items = self.items()
        for _ in range(len(items) + 1):  # run through DO items in one step
            if self.complete or self.current >= len(items):
                if not self.complete:
                    self._complete()
                return self.v.model.hold(self, self.hold or self.here()) if s.airborne else Guidance("idle")
            it = items[self.current]
            if not self.item_started:
                self.item_started = True
                self.item_timer = 0.0
                self.arrived = False
                self.item_origin = (s.north, s.east)
                if start_item(self, it):
                    continue
            g = fly_item(self, it, dt)
            if g is None:
                continue  # item finished at once; go on with the next
            return g
        return self.v.model.hold(self, self.here())

    def reached(self, it: MissionItem) -> None:
        """The current item is done: report it and make the next one current."""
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
