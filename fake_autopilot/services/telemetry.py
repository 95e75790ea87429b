"""Telemetry streams: periodic messages, SET_MESSAGE_INTERVAL, REQUEST_MESSAGE,
REQUEST_DATA_STREAM and ArduPilot's SRn_ stream-rate groups.

Rates are in simulated time (at ``--speedup 10`` a 5 Hz stream arrives at 50 Hz of wall
time, as with SITL). The flavour decides the defaults: PX4 streams at once, ArduPilot
stays silent until a ground station asks.
"""

from __future__ import annotations

import math
import time
from typing import Any, Callable

from coopsearch_dialect import mavlink as mav

from . import Service

M = mav
SENSORS = (M.MAV_SYS_STATUS_SENSOR_3D_GYRO | M.MAV_SYS_STATUS_SENSOR_3D_ACCEL | M.MAV_SYS_STATUS_SENSOR_3D_MAG
           | M.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE | M.MAV_SYS_STATUS_SENSOR_GPS
           | M.MAV_SYS_STATUS_SENSOR_ANGULAR_RATE_CONTROL | M.MAV_SYS_STATUS_SENSOR_ATTITUDE_STABILIZATION
           | M.MAV_SYS_STATUS_SENSOR_YAW_POSITION | M.MAV_SYS_STATUS_SENSOR_Z_ALTITUDE_CONTROL
           | M.MAV_SYS_STATUS_SENSOR_XY_POSITION_CONTROL | M.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS
           | M.MAV_SYS_STATUS_GEOFENCE | M.MAV_SYS_STATUS_AHRS | M.MAV_SYS_STATUS_SENSOR_BATTERY
           | M.MAV_SYS_STATUS_PREARM_CHECK)
SETTLING = M.MAV_SYS_STATUS_AHRS | M.MAV_SYS_STATUS_PREARM_CHECK | M.MAV_SYS_STATUS_SENSOR_GPS


class TelemetryService(Service):
    """Owns the stream table and builds every telemetry message from the true state."""

    def __init__(self, vehicle: Any) -> None:
        super().__init__(vehicle)
        self.builders: dict[int, Callable[[], Any]] = {
            M.MAVLINK_MSG_ID_SYS_STATUS: self.sys_status,
            M.MAVLINK_MSG_ID_SYSTEM_TIME: self.system_time,
            M.MAVLINK_MSG_ID_GPS_RAW_INT: self.gps_raw_int,
            M.MAVLINK_MSG_ID_ATTITUDE: self.attitude,
            M.MAVLINK_MSG_ID_LOCAL_POSITION_NED: self.local_position_ned,
            M.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: self.global_position_int,
            M.MAVLINK_MSG_ID_VFR_HUD: self.vfr_hud,
            M.MAVLINK_MSG_ID_BATTERY_STATUS: self.battery_status,
            M.MAVLINK_MSG_ID_EXTENDED_SYS_STATE: self.extended_sys_state,
            M.MAVLINK_MSG_ID_HOME_POSITION: self.home_position,
            M.MAVLINK_MSG_ID_MISSION_CURRENT: lambda: self.v.mission.current_message(),
            M.MAVLINK_MSG_ID_AUTOPILOT_VERSION: self.autopilot_version,
            M.MAVLINK_MSG_ID_HEARTBEAT: lambda: self.v.heartbeat.message(),
        }
        self.intervals: dict[int, float] = {}  # msg id -> period (sim s)
        self.next_due: dict[int, float] = {}
        self._earliest = math.inf  # smallest next_due: most ticks have nothing to send
        for msgid, hz in vehicle.flavour.default_streams_hz.items():
            self._set_period(msgid, 1.0 / hz)

    def handlers(self):
        return {"REQUEST_DATA_STREAM": self.on_request_data_stream}

    # -- stream table ---------------------------------------------------------------------
    def _set_period(self, msgid: int, period: float | None) -> None:
        if period is None or period <= 0:
            self.intervals.pop(msgid, None)
            self.next_due.pop(msgid, None)
        else:
            self.intervals[msgid] = period
            self.next_due[msgid] = self.v.sim_time
            self._earliest = self.v.sim_time

    def default_period(self, msgid: int) -> float | None:
        hz = self.v.flavour.default_streams_hz.get(msgid)
        return 1.0 / hz if hz else None

    def set_message_interval(self, msgid: float, interval_us: float) -> int:
        """MAV_CMD_SET_MESSAGE_INTERVAL: -1 stops, 0 restores the default, else microseconds."""
        if not (math.isfinite(msgid) and math.isfinite(interval_us)) or int(msgid) != msgid:
            return M.MAV_RESULT_DENIED
        mid = int(msgid)
        answer = self.v.flavour.interval_answers.get(mid)
        if answer is not None:  # the autopilot keeps this message's rate to itself
            return answer
        if mid not in self.builders or mid == M.MAVLINK_MSG_ID_HEARTBEAT:
            return M.MAV_RESULT_UNSUPPORTED if mid not in self.builders else M.MAV_RESULT_DENIED
        if interval_us == -1:
            self._set_period(mid, None)
        elif interval_us == 0:
            self._set_period(mid, self.default_period(mid))
        elif interval_us > 0:
            self._set_period(mid, max(interval_us / 1e6, 0.01))
        else:
            return M.MAV_RESULT_DENIED
        return M.MAV_RESULT_ACCEPTED

    def message_interval(self, msgid: int) -> Any:
        if msgid == M.MAVLINK_MSG_ID_HEARTBEAT:
            us = 1_000_000
        elif msgid not in self.builders:
            us = 0
        else:
            p = self.intervals.get(msgid)
            us = int(p * 1e6) if p else -1
        return M.MAVLink_message_interval_message(msgid, us)

    def request_message(self, msgid: float) -> int:
        """MAV_CMD_REQUEST_MESSAGE: send the message once (after the ACK, as the spec asks)."""
        if not math.isfinite(msgid) or int(msgid) != msgid:
            return M.MAV_RESULT_DENIED
        build = self.builders.get(int(msgid))
        if build is None:
            return M.MAV_RESULT_UNSUPPORTED
        self.v.after_ack.append(lambda: self.send(build()))
        return M.MAV_RESULT_ACCEPTED

    def set_group_rate(self, group: str, hz: float) -> None:
        """ArduPilot stream group (``SR0_POSITION`` etc.) at ``hz`` (0 stops it)."""
        groups = self.v.flavour.stream_groups()
        if group not in groups:
            return
        for mid in groups[group][1]:
            self._set_period(mid, 1.0 / hz if hz > 0 else None)

    def on_request_data_stream(self, msg: Any) -> None:
        groups = self.v.flavour.stream_groups()
        hz = float(msg.req_message_rate) if msg.start_stop else 0.0
        for name, (stream_id, _ids) in groups.items():
            if msg.req_stream_id in (stream_id, M.MAV_DATA_STREAM_ALL):
                self.set_group_rate(name, hz)
                self.v.params.set_quiet(f"SR0_{name}", hz)
        if not groups:  # PX4 ignores the legacy request
            self.v.stats["rx_ignored"] += 1

    def tick(self) -> None:
        now = self.v.sim_time
        if now < self._earliest:
            return
        due_now = [(mid, due) for mid, due in self.next_due.items() if now >= due]
        for mid, due in due_now:
            self.next_due[mid] = max(due + self.intervals[mid], now)
            self.send(self.builders[mid]())
        self._earliest = min(self.next_due.values(), default=math.inf)

    # -- builders -------------------------------------------------------------------------
    def sys_status(self) -> Any:
        v = self.v
        health = SENSORS & ~SETTLING if v.settling() else SENSORS
        batt = v.battery_remaining()
        enabled = SENSORS & ~M.MAV_SYS_STATUS_GEOFENCE  # fences are stored, not enforced
        return M.MAVLink_sys_status_message(
            SENSORS, enabled, health, 250 if v.armed else 50, int(v.battery_voltage() * 1000),
            int(v.battery_current() * 100), batt, 0, v.link.stats["rx_bad_crc"] & 0xFFFF, 0, 0, 0, 0)

    def system_time(self) -> Any:
        return M.MAVLink_system_time_message(int(time.time() * 1e6), self.v.boot_ms())

    def gps_raw_int(self) -> Any:
        v, s = self.v, self.v.state
        lat, lon = v.latlon()
        fix = M.GPS_FIX_TYPE_NO_FIX if v.settling() else M.GPS_FIX_TYPE_3D_FIX
        return M.MAVLink_gps_raw_int_message(
            int(v.sim_time * 1e6), fix, int(lat * 1e7), int(lon * 1e7), int((v.geo.alt0 + s.up) * 1000),
            80, 120, int(s.speed * 100), int(math.degrees(s.heading) * 100) % 36000, 12)

    def attitude(self) -> Any:
        s = self.v.state
        yaw = s.heading if s.heading <= math.pi else s.heading - 2 * math.pi
        pitch = self.v.model.pitch(s)
        return M.MAVLink_attitude_message(self.v.boot_ms(), s.roll, pitch, yaw, 0.0, 0.0, 0.0)

    def _vel(self) -> tuple[float, float, float]:
        s = self.v.state
        return (s.speed * math.cos(s.heading), s.speed * math.sin(s.heading), -s.vz)

    def local_position_ned(self) -> Any:
        s = self.v.state
        vn, ve, vd = self._vel()
        return M.MAVLink_local_position_ned_message(self.v.boot_ms(), s.north, s.east, -s.up, vn, ve, vd)

    def global_position_int(self) -> Any:
        v, s = self.v, self.v.state
        lat, lon = v.latlon()
        vn, ve, vd = self._vel()
        return M.MAVLink_global_position_int_message(
            v.boot_ms(), int(lat * 1e7), int(lon * 1e7), int((v.geo.alt0 + s.up) * 1000), int(s.up * 1000),
            int(vn * 100), int(ve * 100), int(vd * 100), int(math.degrees(s.heading) * 100) % 36000)

    def vfr_hud(self) -> Any:
        v, s = self.v, self.v.state
        throttle = 0 if not v.armed else (50 if s.airborne else 10)
        return M.MAVLink_vfr_hud_message(s.speed, s.speed, int(math.degrees(s.heading)) % 360, throttle,
                                         v.geo.alt0 + s.up, s.vz)

    def battery_status(self) -> Any:
        v = self.v
        volts = [int(v.battery_voltage() * 1000)] + [65535] * 9
        return M.MAVLink_battery_status_message(
            0, M.MAV_BATTERY_FUNCTION_ALL, M.MAV_BATTERY_TYPE_LIPO, 2500, volts,
            int(v.battery_current() * 100), -1, -1, v.battery_remaining())

    def extended_sys_state(self) -> Any:
        return M.MAVLink_extended_sys_state_message(M.MAV_VTOL_STATE_UNDEFINED, self.v.landed_state())

    def home_position(self) -> Any:
        g = self.v.geo
        return M.MAVLink_home_position_message(
            int(g.lat0 * 1e7), int(g.lon0 * 1e7), int(g.alt0 * 1000), 0.0, 0.0, 0.0,
            [1.0, 0.0, 0.0, 0.0], 0.0, 0.0, 0.0, int(self.v.sim_time * 1e6))

    def autopilot_version(self) -> Any:
        v = self.v
        uid = (0xFA << 56) | (v.config.sysid << 8) | v.model.airframe_id
        return M.MAVLink_autopilot_version_message(
            v.flavour.capabilities(), v.flavour.flight_sw_version, 0, 0, 0,
            [0] * 8, [0] * 8, [0] * 8, 0x1209, 0x5741, uid, [0] * 18)

