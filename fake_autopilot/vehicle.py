"""One simulated vehicle: state machine, kinematics, its link and its microservices.

A :class:`Vehicle` is driven from outside: :meth:`Vehicle.step` advances simulated time
(physics in sub-steps of at most ``max_dt``) and :meth:`Vehicle.poll` handles the link
(inbound messages, protocol timers, delayed datagrams) in wall-clock time. A
:class:`~fake_autopilot.swarm.Swarm` does both for many vehicles; a vehicle can also be
used alone.
"""

from __future__ import annotations

import logging
import math
import threading
import time
from collections import Counter
from dataclasses import replace
from typing import Any, Callable

from coopsearch_dialect import mavlink as mav

from . import flavours as fl
from . import models
from .config import DEFAULT_HOME, VehicleConfig
from .kinematics import Geo, Guidance, KinState
from .link import Link
from .navigation import Navigator
from .services import AUTOPILOT_COMPONENT, Service
from .services.command import CommandService
from .services.failsafe import FailsafeService
from .services.ftp import FtpService
from .services.heartbeat import HeartbeatService
from .services.mission import MissionService
from .services.param import ParamService
from .services.sensor import SensorComponent
from .services.signing import SigningService
from .services.telemetry import TelemetryService

log = logging.getLogger(__name__)

__all__ = ["Vehicle", "VehicleConfig", "DEFAULT_HOME"]


class Vehicle:
    """A simulated autopilot (component 1) plus its search-sensor payload component."""

    def __init__(self, config: VehicleConfig, lock: threading.RLock | None = None) -> None:
        config.validate()
        self.config = config
        self.lock = lock or threading.RLock()
        self.flavour = fl.get_flavour(config.autopilot)
        self.model = models.get_model(config.vehicle)
        self.geo = Geo(*config.home)
        self.sim_time = 0.0
        self.state = KinState(heading=math.radians(config.heading_deg) % (2 * math.pi))
        self.limits = replace(self.model.limits)
        self.mav_type = self.model.mav_type
        self.settle_s = self.flavour.default_arm_settle_s if config.arm_settle_s is None else config.arm_settle_s
        self.link = Link(config.endpoint, replace(config.faults), config.signing_key, lambda: self.sim_time)
        self.stats: Counter = self.link.stats  # one set of counters for the link and the services
        self.armed = False
        self.alive = True
        self.terminated = False
        self.motors_off_in_air = False
        self.death_reason = ""
        self.ground_time = 0.0
        self.last_dt = 0.0
        self.armed_time = 0.0
        self.was_airborne = False
        self.last_guidance = Guidance("idle")
        self.gcs_seen: dict[tuple[int, int], float] = {}
        self.after_ack: list[Callable[[], None]] = []
        self.mode = self.flavour.initial_mode(config.vehicle)
        self.navigator = Navigator(self)
        # services: built in dependency order
        self.params = ParamService(self)
        self.heartbeat = HeartbeatService(self)
        self.telemetry = TelemetryService(self)
        self.mission = MissionService(self)
        self.commands = CommandService(self)
        self.ftp = FtpService(self)
        self.failsafe = FailsafeService(self)
        self.signing = SigningService(self)
        self.sensor = SensorComponent(self, config.sensor_component, config.scan_retry_s,
                                      config.scan_retry_max_s)
        self.services: list[Service] = [self.heartbeat, self.telemetry, self.mission, self.params,
                                        self.commands, self.ftp, self.sensor, self.failsafe,
                                        self.signing]
        # only services that do periodic work are called every tick
        self._tickers = [s for s in self.services if type(s).tick is not Service.tick]
        self._wall_tickers = [s for s in self.services if type(s).wall_tick is not Service.wall_tick]
        self._routes: dict[str, list[tuple[int, Callable[[Any], None]]]] = {}
        for s in self.services:
            for name, fn in s.handlers().items():
                self._routes.setdefault(name, []).append((s.component, fn))
        self.params.listeners.append(self._on_param)
        for name, value in config.params.items():  # initial values act as a PARAM_SET would
            self._on_param(name, float(value))
        self._apply_params()
        self.navigator.on_mode(None, self.mode)
        self.boot_wall = time.monotonic()

    # -- read-only view for the world ------------------------------------------------------
    @property
    def sysid(self) -> int:
        return self.config.sysid

    def latlon(self) -> tuple[float, float]:
        return self.geo.to_latlon(self.state.north, self.state.east)

    @property
    def lat(self) -> float:
        return self.latlon()[0]

    @property
    def lon(self) -> float:
        return self.latlon()[1]

    @property
    def alt(self) -> float:
        """Altitude above home, m."""
        return self.state.up

    @property
    def heading_deg(self) -> float:
        return math.degrees(self.state.heading) % 360.0

    @property
    def mode_name(self) -> str:
        return self.mode.name

    @property
    def airborne(self) -> bool:
        return self.state.airborne

    def snapshot(self) -> dict[str, Any]:
        """The true state as a plain dict (for logs and the world model)."""
        lat, lon = self.latlon()
        return {"sysid": self.sysid, "time": self.sim_time, "lat": lat, "lon": lon, "alt": self.state.up,
                "north": self.state.north, "east": self.state.east, "heading_deg": self.heading_deg,
                "speed": self.state.speed, "armed": self.armed, "airborne": self.state.airborne,
                "mode": self.mode.name, "alive": self.alive, "mission_seq": self.navigator.current}

    # -- settings ---------------------------------------------------------------------------
    def setting(self, role: str, fallback_role: str, default: float) -> float:
        """A tunable read through the flavour's parameter names, in SI units."""
        r = self.flavour.roles.get(role) or self.flavour.roles.get(fallback_role)
        if r is None:
            return default
        v = self.params.get(r.param)
        return default if v is None else v * r.scale

    def _on_param(self, name: str, value: float) -> None:
        if name.startswith("SR0_"):
            self.telemetry.set_group_rate(name[4:], value)
        self._apply_params()

    def _apply_params(self) -> None:
        self.model.tune(self)

    def settling(self) -> bool:
        return self.sim_time < self.settle_s

    def boot_ms(self) -> int:
        return int(self.sim_time * 1000) & 0xFFFFFFFF

    def battery_remaining(self) -> int:
        return max(0, min(100, int(100 - self.armed_time / 12.0)))

    def battery_voltage(self) -> float:
        return 12.6 + 4.2 * self.battery_remaining() / 100.0

    def battery_current(self) -> float:
        return 15.0 if self.state.airborne else (1.0 if self.armed else 0.3)

    def system_status(self) -> int:
        if self.terminated or not self.alive:
            return mav.MAV_STATE_FLIGHT_TERMINATION
        return mav.MAV_STATE_ACTIVE if self.armed else mav.MAV_STATE_STANDBY

    def landed_state(self) -> int:
        if not self.state.airborne:
            return mav.MAV_LANDED_STATE_ON_GROUND
        if self.navigator.takeoff_alt is not None:
            return mav.MAV_LANDED_STATE_TAKEOFF
        if self.last_guidance.kind == "land":
            return mav.MAV_LANDED_STATE_LANDING
        return mav.MAV_LANDED_STATE_IN_AIR

    # -- output -----------------------------------------------------------------------------
    def send(self, msg: Any, component: int = AUTOPILOT_COMPONENT) -> None:
        if self.alive:
            self.link.send(self.config.sysid, component, msg)

    def statustext(self, text: str, severity: int = mav.MAV_SEVERITY_INFO) -> None:
        self.send(mav.MAVLink_statustext_message(severity, text[:50].encode(), 0, 0))

    # -- state machine ----------------------------------------------------------------------
    def set_mode(self, mode: fl.ModeDef, reason: str = "") -> None:
        if mode == self.mode:
            return
        old, self.mode = self.mode, mode
        self.navigator.on_mode(old, mode)
        self.heartbeat.send_now()

    def request_mode(self, mode: fl.ModeDef) -> int:
        """A mode change asked for by a ground station; returns a MAV_RESULT."""
        if mode.behaviour == fl.AUTO and len(self.mission.plan(mav.MAV_MISSION_TYPE_MISSION)) <= \
                self.navigator.first_item():
            self.statustext("Mode change to %s failed: no mission" % mode.name, mav.MAV_SEVERITY_WARNING)
            return mav.MAV_RESULT_DENIED
        # RTL and LAND are entered disarmed too, as real PX4 and ArduCopter do (docs/conformance.md)
        self.set_mode(mode, "ground station")
        return mav.MAV_RESULT_ACCEPTED

    def arm(self, force: bool = False) -> int:
        if not self.alive or self.terminated:
            return mav.MAV_RESULT_DENIED
        if self.armed:
            return mav.MAV_RESULT_ACCEPTED
        if not force:
            if self.settling():
                self.statustext(self.flavour.arm_refusal_text(self.settle_s - self.sim_time),
                                mav.MAV_SEVERITY_CRITICAL)
                return self.flavour.arm_refusal_result
            if self.mode.behaviour in self.flavour.unarmable.get(self.config.vehicle, ()):
                self.statustext("Arm: Mode not armable", mav.MAV_SEVERITY_CRITICAL)
                return self.flavour.arm_refusal_result
        self.armed = True
        self.ground_time = 0.0
        self.motors_off_in_air = False
        self.heartbeat.send_now()
        self.statustext("Arming motors")
        return mav.MAV_RESULT_ACCEPTED

    def disarm(self, force: bool = False, reason: str = "") -> int:
        if not self.armed:
            return mav.MAV_RESULT_ACCEPTED
        if self.state.airborne and not force:
            self.statustext("Disarm denied: flying", mav.MAV_SEVERITY_WARNING)
            return mav.MAV_RESULT_DENIED
        self.armed = False
        if self.state.airborne:
            self.motors_off_in_air = True
        self.navigator.takeoff_alt = None
        self.heartbeat.send_now()
        self.statustext("Disarming motors" + (f": {reason}" if reason else ""))
        return mav.MAV_RESULT_ACCEPTED

    def terminate(self, reason: str) -> None:
        """Flight termination: motors off, the vehicle falls but keeps talking."""
        self.terminated = True
        self.armed = False
        self.statustext(reason, mav.MAV_SEVERITY_EMERGENCY)
        self.heartbeat.send_now()

    def set_home(self, lat: float, lon: float, alt: float) -> None:
        with self.lock:
            cur_lat, cur_lon = self.latlon()
            up_amsl = self.geo.alt0 + self.state.up
            self.geo = Geo(lat, lon, alt)
            self.state.north, self.state.east = self.geo.to_ne(cur_lat, cur_lon)
            self.state.up = up_amsl - alt
            self.telemetry.send(self.telemetry.home_position())

    TERMINATION_BEATS = 5  # heartbeats a shot-down vehicle sends on its way down

    def kill(self, reason: str = "destroyed") -> None:
        """Death: HEARTBEATs in MAV_STATE_FLIGHT_TERMINATION (a few, as a falling vehicle
        beats on its way down, so a lossy link still carries one) and a STATUSTEXT from
        the autopilot, a final heartbeat from the payload, then silence on every component."""
        with self.lock:
            if not self.alive:
                return
            self.terminated = True
            self.armed = False
            for _ in range(self.TERMINATION_BEATS):
                self.send(self.heartbeat.message())
            self.statustext(f"Vehicle lost: {reason}", mav.MAV_SEVERITY_EMERGENCY)
            self.send(self.sensor.heartbeat_message(mav.MAV_STATE_FLIGHT_TERMINATION), self.sensor.component)
            self.alive = False
            self.death_reason = reason
            self.link.silent = True

    def report_scan(self, cell_x: int, cell_y: int, detection: bool | int, value: float = math.nan,
                    step: int = 0) -> int:
        """Thread-safe shortcut for ``vehicle.sensor.report``."""
        with self.lock:
            return self.sensor.report(cell_x, cell_y, detection, value, step)

    # -- time -------------------------------------------------------------------------------
    def step(self, dt: float, on_tick: Callable[["Vehicle", float], None] | None = None) -> None:
        """Advance simulated time by ``dt`` seconds in physics sub-steps."""
        if dt <= 0:
            return
        n = max(1, math.ceil(dt / self.config.max_dt - 1e-9))
        sub = dt / n
        for _ in range(n):
            self._tick(sub)
            if on_tick is not None:
                on_tick(self, sub)

    def _tick(self, dt: float) -> None:
        self.sim_time += dt
        self.last_dt = dt
        if not self.alive:
            return
        s = self.state
        g = Guidance("fall") if self.motors_off_in_air else self.navigator.guidance(dt)
        self.last_guidance = g
        self.model.step(s, self.limits, g, dt)
        if self.motors_off_in_air and not s.airborne:
            self.motors_off_in_air = False
        if self.armed:
            self.armed_time += dt
            if s.airborne:
                self.ground_time = 0.0
                self.was_airborne = True
            elif g.kind in ("idle", "land") and s.speed < 0.1:
                self.ground_time += dt
                limit = 2.0 if self.was_airborne else self.setting("disarm_delay", "disarm_delay", 10.0)
                if limit > 0 and self.ground_time >= limit:
                    landed = self.was_airborne
                    self.was_airborne = False
                    self.disarm(reason="landed" if landed else "auto disarm")
            else:
                self.ground_time = 0.0
        for svc in self._tickers:
            svc.tick()

    def poll(self, now: float | None = None) -> None:
        """Handle the link: inbound messages, delayed datagrams, wall-clock timers."""
        now = time.monotonic() if now is None else now
        msgs = self.link.receive()
        if self.link._delayed:
            msgs += self.link.flush_delayed()
        if not self.alive:
            return
        for m in msgs:
            self.handle(m)
        for svc in self._wall_tickers:
            svc.wall_tick(now)

    # -- inbound ----------------------------------------------------------------------------
    def handle(self, msg: Any) -> None:
        """Route one inbound message to the services of the component it is for."""
        if not self.alive:
            return
        if msg.get_srcSystem() == self.config.sysid:
            self.stats["rx_own_system"] += 1
            return
        ts = getattr(msg, "target_system", None)
        if ts is not None and ts not in (0, self.config.sysid):
            self.stats["rx_other_system"] += 1
            return
        tc = getattr(msg, "target_component", 0) if ts is not None else 0
        routes = self._routes.get(msg.get_type())
        if not routes:
            self.stats["rx_unhandled"] += 1
            return
        handled = False
        for comp, fn in routes:
            if tc in (0, comp) or (comp == AUTOPILOT_COMPONENT and tc == mav.MAV_COMP_ID_ALL):
                handled = True
                try:
                    fn(msg)
                except Exception:  # bad input must never bring the vehicle down
                    self.stats["rx_handler_error"] += 1
                    log.debug("handler error for %s", msg.get_type(), exc_info=True)
                    self.after_ack.clear()
        if not handled:
            self.stats["rx_other_component"] += 1

    def close(self) -> None:
        self.link.close()
