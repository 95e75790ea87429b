"""Point-mass kinematics for a multicopter and a fixed-wing plane.

Positions are metres in a local tangent plane at home (north, east, up above home);
:class:`Geo` converts to and from latitude/longitude. The models are deliberately
simple (no wind, no attitude dynamics) but respect the limits ground stations and the
planner care about: horizontal speed and acceleration, climb and sink rates, yaw rate
for the copter, and for the plane a speed band (it cannot stop) and a bank-limited turn
rate (it cannot turn on the spot). Each airframe's limits and step function are chosen
by its vehicle model (:mod:`fake_autopilot.models`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

EARTH_RADIUS_M = 6_378_137.0
G = 9.80665


@dataclass(frozen=True)
class Geo:
    """Flat-earth conversion around a home point (good to a few cm over tens of km)."""

    lat0: float
    lon0: float
    alt0: float  # AMSL of home, m

    def to_latlon(self, north: float, east: float) -> tuple[float, float]:
        lat = self.lat0 + math.degrees(north / EARTH_RADIUS_M)
        lon = self.lon0 + math.degrees(east / (EARTH_RADIUS_M * math.cos(math.radians(self.lat0))))
        return lat, lon

    def to_ne(self, lat: float, lon: float) -> tuple[float, float]:
        north = math.radians(lat - self.lat0) * EARTH_RADIUS_M
        east = math.radians(lon - self.lon0) * EARTH_RADIUS_M * math.cos(math.radians(self.lat0))
        return north, east


@dataclass
class Limits:
    """Performance limits of one airframe (SI units)."""

    cruise_speed: float
    max_speed: float
    min_speed: float  # 0 for a copter; stall margin for a plane
    climb_rate: float
    sink_rate: float
    accel: float
    yaw_rate: float = math.radians(90.0)  # copter heading slew
    max_bank: float = math.radians(45.0)  # plane
    land_speed: float = 0.7  # copter final descent

    def turn_rate(self, speed: float) -> float:
        """Largest heading rate (rad/s) at ``speed``: yaw rate for a copter, g*tan(bank)/v for a plane."""
        if self.min_speed <= 0.0:
            return self.yaw_rate
        return G * math.tan(self.max_bank) / max(speed, self.min_speed)

    def turn_radius(self, speed: float | None = None) -> float:
        v = self.cruise_speed if speed is None else speed
        return v / self.turn_rate(v) if self.min_speed > 0 else 0.0


@dataclass
class KinState:
    """True kinematic state of one vehicle."""

    north: float = 0.0
    east: float = 0.0
    up: float = 0.0  # above home
    heading: float = 0.0  # rad, 0 = north, clockwise
    speed: float = 0.0  # horizontal ground speed, m/s
    vz: float = 0.0  # up positive
    airborne: bool = False
    roll: float = 0.0


@dataclass
class Guidance:
    """What the navigator asks of the airframe for the next step.

    kinds: ``idle`` (on the ground, motors off), ``goto`` (fly to the point; a copter
    stops there), ``loiter`` (circle the point at ``radius``; a copter holds it),
    ``straight`` (plane: hold heading and altitude), ``land`` (descend onto the point),
    ``takeoff`` (climb to ``up`` over the current spot, plane along its heading),
    ``fall`` (flight termination).
    """

    kind: str = "idle"
    north: float = 0.0
    east: float = 0.0
    up: float = 0.0
    speed: float | None = None
    radius: float = 0.0


def _wrap(a: float) -> float:
    return (a + math.pi) % (2.0 * math.pi) - math.pi


def _slew(value: float, target: float, rate: float, dt: float) -> float:
    step = rate * dt
    if target > value + step:
        return value + step
    if target < value - step:
        return value - step
    return target


def _turn_towards(st: KinState, heading: float, max_rate: float, dt: float) -> None:
    err = _wrap(heading - st.heading)
    step = max_rate * dt
    turn = max(-step, min(step, err))
    st.heading = (st.heading + turn) % (2.0 * math.pi)
    st.roll = math.atan(turn / dt * st.speed / G) if dt > 0 else 0.0


def _climb(st: KinState, lim: Limits, target_up: float, dt: float) -> None:
    err = target_up - st.up
    if dt <= 0:
        return
    vz = max(-lim.sink_rate, min(lim.climb_rate, err / dt))
    st.vz = vz
    st.up += vz * dt


def step_copter(st: KinState, lim: Limits, g: Guidance, dt: float) -> None:
    """Advance a multicopter by ``dt`` seconds."""
    st.roll = 0.0
    if g.kind == "idle" or (not st.airborne and g.kind in ("land", "loiter", "straight")):
        st.speed, st.vz = 0.0, 0.0
        return
    if g.kind == "fall":
        st.speed = max(0.0, st.speed - 3.0 * dt)
        st.vz = max(-20.0, st.vz - G * dt)
        st.up += st.vz * dt
        _move(st, st.speed * dt)
        _ground(st)
        return
    if g.kind == "takeoff":
        st.airborne = True
        st.speed = 0.0
        _climb(st, lim, g.up, dt)
        return
    tn, te = g.north, g.east
    dn, de = tn - st.north, te - st.east
    dist = math.hypot(dn, de)
    vmax = min(lim.max_speed, g.speed if g.speed and g.speed > 0 else lim.cruise_speed)
    # speed that still lets us stop at the point
    v_des = min(vmax, math.sqrt(2.0 * lim.accel * dist))
    st.speed = _slew(st.speed, v_des, lim.accel, dt)
    if dist > 1e-6:
        travel = min(dist, st.speed * dt)
        st.north += dn / dist * travel
        st.east += de / dist * travel
        if dist > 0.5:
            _turn_towards(st, math.atan2(de, dn), lim.yaw_rate, dt)
            st.roll = 0.0
    else:
        st.speed = 0.0
    if g.kind == "land":
        if dist < 2.0:
            rate = lim.land_speed if st.up < 10.0 else lim.sink_rate
            st.vz = -rate
            st.up -= rate * dt
        else:
            st.vz = 0.0
        _ground(st)
        return
    st.airborne = True
    _climb(st, lim, g.up, dt)
    if st.up <= 0.0 and st.vz <= 0.0:  # a target at or below the ground: it lands there
        _ground(st)


def _move(st: KinState, d: float) -> None:
    st.north += math.cos(st.heading) * d
    st.east += math.sin(st.heading) * d


def _ground(st: KinState) -> None:
    if st.up <= 0.0:
        st.up, st.vz, st.airborne = 0.0, 0.0, False


def step_plane(st: KinState, lim: Limits, g: Guidance, dt: float) -> None:
    """Advance a fixed-wing plane by ``dt`` seconds."""
    if g.kind == "fall":
        st.vz = max(-25.0, st.vz - G * dt)
        st.up += st.vz * dt
        _move(st, st.speed * dt)
        if st.up <= 0.0:
            st.speed = 0.0
        _ground(st)
        return
    if not st.airborne:
        if g.kind == "takeoff":
            st.speed = _slew(st.speed, lim.cruise_speed, lim.accel * 2.0, dt)
            _move(st, st.speed * dt)
            if st.speed >= lim.min_speed:
                st.airborne = True
        else:  # roll out and stop
            st.speed = max(0.0, st.speed - 3.0 * dt)
            _move(st, st.speed * dt)
            st.vz = 0.0
        st.roll = 0.0
        return
    v_cmd = g.speed if g.speed and g.speed > 0 else lim.cruise_speed
    v_cmd = max(lim.min_speed, min(lim.max_speed, v_cmd))
    st.speed = _slew(st.speed, v_cmd, lim.accel, dt)
    rate = lim.turn_rate(st.speed)
    if g.kind == "takeoff":
        _turn_towards(st, st.heading, rate, dt)
        _climb(st, lim, g.up, dt)
    elif g.kind == "straight":
        _turn_towards(st, st.heading, rate, dt)
        _climb(st, lim, g.up, dt)
    elif g.kind == "loiter":
        radius = max(g.radius, lim.turn_radius(st.speed) * 1.05)
        dn, de = st.north - g.north, st.east - g.east
        r = math.hypot(dn, de)
        if r < 1e-3:
            desired = st.heading
        else:
            tangent = math.atan2(de, dn) + math.pi / 2.0  # clockwise circle
            desired = tangent + math.atan2(r - radius, radius * 0.5)
        _turn_towards(st, desired, rate, dt)
        _climb(st, lim, g.up, dt)
    elif g.kind in ("goto", "land"):
        dn, de = g.north - st.north, g.east - st.east
        dist = math.hypot(dn, de)
        _turn_towards(st, math.atan2(de, dn), rate, dt)
        if g.kind == "land":
            # glide slope of about 6 degrees onto the point, flare at the end
            target_up = min(st.up, 0.1 * dist) if dist > 30.0 else -1.0
            _climb(st, lim, target_up, dt)
        else:
            _climb(st, lim, g.up, dt)
    else:  # idle in the air: keep going straight
        _climb(st, lim, st.up, dt)
    _move(st, st.speed * dt)
    _ground(st)
