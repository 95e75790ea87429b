"""The fixture's own MAVLink channel to a SITL instance, for :mod:`fake_autopilot.sitl_fleet`.

The vehicle's ``state`` is read here, not from the client under test:

* ArduPilot: SERIAL1, TCP 5762 + 10 * instance. It streams only what this channel asks
  for (``SET_MESSAGE_INTERVAL`` applies per channel): SIM_STATE (the simulator's own
  position, altitude, attitude and velocity), SYSTEM_TIME, EXTENDED_SYS_STATE, HOME_POSITION,
  MISSION_CURRENT, SYS_STATUS, EKF_STATUS_REPORT; HEARTBEAT comes unasked.
* PX4: the GCS link, UDP 18570 + instance, which answers whoever sent to it last. Its
  HIL_STATE_QUATERNION is SIH's ground truth; its busiest default streams (attitude, local
  position, targets, servo outputs) are turned off on this link only.

The monitor never sends a HEARTBEAT (a client would see a second system through the
autopilot's routing) and every command it sends targets the autopilot itself, so that no
stack forwards it to the client's link.
"""

from __future__ import annotations

import math
import threading
import time
from typing import Any

from pymavlink import mavutil

from fake_autopilot.sitl import SitlError, SitlVehicle

mav = mavutil.mavlink
MONITOR_SYSID, MONITOR_COMPID = 250, 191  # not 255: ArduPilot's GCS failsafe counts sysid 255 only
REPORT_INTERVAL_US = 100_000  # every monitored message at 10 Hz of simulated time
WANTED = {  # stack -> messages the monitor asks for
    "ardupilot": (mav.MAVLINK_MSG_ID_SIM_STATE, mav.MAVLINK_MSG_ID_SYSTEM_TIME,
                  mav.MAVLINK_MSG_ID_EXTENDED_SYS_STATE, mav.MAVLINK_MSG_ID_HOME_POSITION,
                  mav.MAVLINK_MSG_ID_MISSION_CURRENT, mav.MAVLINK_MSG_ID_SYS_STATUS,
                  mav.MAVLINK_MSG_ID_EKF_STATUS_REPORT),
    "px4": (mav.MAVLINK_MSG_ID_HIL_STATE_QUATERNION, mav.MAVLINK_MSG_ID_SYSTEM_TIME,
            mav.MAVLINK_MSG_ID_EXTENDED_SYS_STATE, mav.MAVLINK_MSG_ID_HOME_POSITION,
            mav.MAVLINK_MSG_ID_MISSION_CURRENT, mav.MAVLINK_MSG_ID_SYS_STATUS),
}
TRUTH = {"ardupilot": "SIM_STATE", "px4": "HIL_STATE_QUATERNION"}
PX4_QUIET = (mav.MAVLINK_MSG_ID_ATTITUDE, mav.MAVLINK_MSG_ID_ATTITUDE_QUATERNION,
             mav.MAVLINK_MSG_ID_ATTITUDE_TARGET, mav.MAVLINK_MSG_ID_LOCAL_POSITION_NED,
             mav.MAVLINK_MSG_ID_POSITION_TARGET_LOCAL_NED, mav.MAVLINK_MSG_ID_SERVO_OUTPUT_RAW)
PX4_MAIN = {1: "MANUAL", 2: "ALTCTL", 3: "POSCTL", 4: "AUTO", 5: "ACRO", 6: "OFFBOARD", 7: "STABILIZED",
            8: "RATTITUDE", 9: "SIMPLE", 10: "TERMINATION"}
PX4_AUTO = {1: "READY", 2: "TAKEOFF", 3: "LOITER", 4: "MISSION", 5: "RTL", 6: "LAND", 8: "FOLLOW_TARGET",
            9: "PRECLAND", 10: "VTOL_TAKEOFF"}


def mode_name(stack: str, custom_mode: int) -> str:
    """The mode's name as the fake flavour of the same autopilot spells it (``AUTO.LOITER``,
    ``GUIDED``), so that a test compares ``state.mode`` with the same strings either way."""
    from fake_autopilot.flavours import get_flavour

    known = get_flavour(stack).mode_by_number("copter", custom_mode)
    if known is not None:
        return known.name
    if stack == "px4":
        main, sub = (custom_mode >> 16) & 0xFF, (custom_mode >> 24) & 0xFF
        name = PX4_MAIN.get(main, f"MAIN{main}")
        return f"{name}.{PX4_AUTO.get(sub, sub)}" if main == 4 else name
    names = {v: k for k, v in mavutil.mode_mapping_acm.items()}
    return names.get(custom_mode, f"MODE{custom_mode}")




class Monitor:
    """The fixture's own MAVLink channel to one SITL instance: keeps the newest message of
    every type under a lock, asks for its streams again until each has arrived."""

    def __init__(self, stack: str, sitl: SitlVehicle, connect_timeout: float = 30.0) -> None:
        self.stack, self.sitl = stack, sitl
        self.latest: dict[str, Any] = {}
        self.heard: dict[str, float] = {}  # message type -> wall time it last arrived
        self.lock = threading.Lock()
        self._quieted: dict[int, float] = {}
        self._stop = threading.Event()
        self.conn = self._connect(connect_timeout)
        self.thread = threading.Thread(target=self._run, name=f"sitl-monitor-{sitl.instance}", daemon=True)
        self.thread.start()

    def _connect(self, timeout: float) -> Any:
        kw = {"source_system": MONITOR_SYSID, "source_component": MONITOR_COMPID}
        if self.stack == "px4":
            return mavutil.mavlink_connection(f"udpout:127.0.0.1:{18570 + self.sitl.instance}", **kw)
        url = f"tcp:127.0.0.1:{5762 + 10 * self.sitl.instance}"  # SERIAL1: listens once booted
        deadline = time.monotonic() + timeout
        while True:
            try:
                return mavutil.mavlink_connection(url, autoreconnect=False, retries=0, **kw)
            except OSError:
                if not self.sitl.alive:
                    raise SitlError(f"ardupilot SITL instance {self.sitl.instance} exited: "
                                    f"{self.sitl.output()}") from None
                if time.monotonic() > deadline:
                    raise SitlError(f"ardupilot SITL instance {self.sitl.instance}: {url} not open "
                                    f"within {timeout:g} s") from None
                time.sleep(0.1)

    def _request(self, sysid: int) -> None:
        for msgid in WANTED[self.stack]:
            if mav.mavlink_map[msgid].msgname not in self.latest:
                self.command(sysid, mav.MAV_CMD_SET_MESSAGE_INTERVAL, msgid, REPORT_INTERVAL_US)

    def _quieten(self, msgid: int) -> None:
        """PX4 streams these on its GCS link unasked, hundreds a second: off on this link."""
        now = time.monotonic()
        if now - self._quieted.get(msgid, -math.inf) > 1.0:
            self._quieted[msgid] = now
            self.command(self.sitl.sysid, mav.MAV_CMD_SET_MESSAGE_INTERVAL, msgid, -1)

    def command(self, sysid: int, command: int, *params: float) -> None:
        """COMMAND_LONG to the autopilot (component 1): targeted, so never forwarded."""
        p = list(params) + [0.0] * (7 - len(params))
        with self.lock:
            self.conn.mav.command_long_send(sysid, 1, command, 0, *p)

    def _run(self) -> None:
        next_request = 0.0
        while not self._stop.is_set():
            now = time.monotonic()
            if now >= next_request:
                try:
                    self._request(self.sitl.sysid)
                except OSError:
                    pass  # PX4 not listening yet: ask again
                next_request = now + 1.0
            try:
                m = self.conn.recv_match(blocking=True, timeout=0.2)
            except (OSError, ValueError):
                if self._stop.is_set():
                    return
                time.sleep(0.1)  # the SITL went away; state reports it as not alive
                continue
            if m is None or m.get_srcSystem() != self.sitl.sysid or m.get_srcComponent() != 1:
                continue
            kind = m.get_type()
            if m.get_msgId() in PX4_QUIET:
                try:
                    self._quieten(m.get_msgId())
                except OSError:
                    pass
                continue
            with self.lock:
                if kind == "SIM_STATE" or kind == "HIL_STATE_QUATERNION":
                    self.latest.setdefault("START", m)  # where the simulator put it at boot
                self.latest[kind] = m
                self.heard[kind] = time.monotonic()

    def snapshot(self) -> tuple[dict[str, Any], dict[str, float]]:
        with self.lock:
            return dict(self.latest), dict(self.heard)

    def ready(self) -> bool:
        """Ready to fly as a fake vehicle is when the fixture returns it: heard a heartbeat and
        the simulator's truth, the autopilot's pre-arm checks pass and (ArduPilot, whose
        pre-arm checks in STABILIZE do not ask for one) its EKF has an absolute position."""
        got, _ = self.snapshot()
        if not all(k in got for k in ("HEARTBEAT", TRUTH[self.stack], "SYSTEM_TIME", "SYS_STATUS")):
            return False
        st, prearm = got["SYS_STATUS"], mav.MAV_SYS_STATUS_PREARM_CHECK
        if st.onboard_control_sensors_present & prearm and not st.onboard_control_sensors_health & prearm:
            return False
        if self.stack == "ardupilot":
            ekf = got.get("EKF_STATUS_REPORT")
            return ekf is not None and bool(ekf.flags & mav.EKF_POS_HORIZ_ABS) and not ekf.flags & mav.EKF_CONST_POS_MODE
        return True

    def close(self) -> None:
        self._stop.set()
        self.thread.join(5)
        try:
            self.conn.close()
        except OSError:
            pass


def truth(stack: str, m: Any) -> dict[str, float]:
    """lat, lon (deg), alt_amsl (m), heading (deg), vn, ve (m/s) from the simulator's message."""
    if stack == "ardupilot":  # SIM_STATE: float lat/lon lose precision; the _int fields do not
        return {"lat": m.lat_int / 1e7, "lon": m.lon_int / 1e7, "alt_amsl": m.alt,
                "heading": math.degrees(m.yaw) % 360.0, "vn": m.vn, "ve": m.ve}
    w, x, y, z = m.attitude_quaternion
    yaw = math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    return {"lat": m.lat / 1e7, "lon": m.lon / 1e7, "alt_amsl": m.alt / 1000.0,
            "heading": math.degrees(yaw) % 360.0, "vn": m.vx / 100.0, "ve": m.vy / 100.0}


__all__ = ["MONITOR_SYSID", "TRUTH", "Monitor", "mode_name", "truth"]
