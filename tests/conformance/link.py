"""The probes' ground station: one pymavlink connection to one vehicle, a log of everything
received, and waits that read that log.

It is deliberately simpler than the project's ground link (mission_ctrl.link): the probes
must see every answer a vehicle gives, including the ones the ground would retry or
ignore, and must send exactly what they script (one try, no retries). It beats as a
ground station (MAV_TYPE_GCS at 1 Hz of wall time) whenever it reads, as the ground,
MAVSDK and MAVProxy do, so that no vehicle's link-loss failsafe acts during the probes.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Any, Callable

import coopsearch_dialect as cd
from coopsearch_dialect import mavlink as mav

GCS_SYSID, GCS_COMPID = 255, 190
NO_ANSWER = "no answer"


@dataclass(frozen=True)
class Received:
    """One message and the wall time (time.monotonic) it was read."""

    t: float
    msg: Any


class ProbeLink:
    """A ground station for probes. ``alive()`` says whether the vehicle's process is
    still running (always True for an in-process fake)."""

    def __init__(self, connect: str, sysid: int, alive: Callable[[], bool] = lambda: True) -> None:
        self.conn = cd.connect(connect, source_system=GCS_SYSID, source_component=GCS_COMPID)
        self.mav = self.conn.mav
        self.sysid = sysid
        self.alive = alive
        self.log: list[Received] = []
        self._last_beat = 0.0

    def close(self) -> None:
        self.conn.close()

    # -- reading ---------------------------------------------------------------------------
    def pump(self) -> None:
        """Read everything waiting (only the vehicle's own messages are kept); beat if due."""
        now = time.monotonic()
        if now - self._last_beat >= 1.0:
            self._last_beat = now
            self.mav.heartbeat_send(mav.MAV_TYPE_GCS, mav.MAV_AUTOPILOT_INVALID, 0, 0, mav.MAV_STATE_ACTIVE)
        while True:
            m = self.conn.recv_msg()
            if m is None:
                return
            if m.get_type() == "BAD_DATA" or m.get_srcSystem() != self.sysid:
                continue
            self.log.append(Received(time.monotonic(), m))

    def mark(self) -> int:
        """A position in the log: later waits look only at what arrives after it."""
        self.pump()
        return len(self.log)

    def wait(self, mtype: str | tuple[str, ...], cond: Callable[[Any], bool] = lambda m: True,
             timeout: float = 5.0, since: int | None = None) -> Any:
        """The first message of a type (and ``cond``) after ``since`` (default: now), or None
        after ``timeout`` wall seconds."""
        types = (mtype,) if isinstance(mtype, str) else mtype
        i = self.mark() if since is None else since
        end = time.monotonic() + timeout
        while True:
            self.pump()
            while i < len(self.log):
                m = self.log[i].msg
                i += 1
                if m.get_type() in types and cond(m):
                    return m
            if time.monotonic() >= end:
                return None
            time.sleep(0.002)

    def since(self, start: int, mtype: str | None = None) -> list[Any]:
        self.pump()
        return [r.msg for r in self.log[start:] if mtype is None or r.msg.get_type() == mtype]

    def heartbeat(self, timeout: float = 5.0, since: int | None = None) -> Any:
        """The autopilot's next HEARTBEAT (component 1)."""
        return self.wait("HEARTBEAT", lambda m: m.get_srcComponent() == 1 and m.type != mav.MAV_TYPE_GCS,
                         timeout, since)

    def wait_heartbeats(self, n: int, timeout: float) -> int:
        """Wait for ``n`` more autopilot heartbeats; returns how many came within ``timeout``."""
        got, end = 0, time.monotonic() + timeout
        start = self.mark()
        while got < n and time.monotonic() < end:
            if self.heartbeat(timeout=max(0.0, end - time.monotonic()), since=start) is None:
                break
            got += 1
            start = self._index_after_last_heartbeat(start)
        return got

    def _index_after_last_heartbeat(self, start: int) -> int:
        for i in range(start, len(self.log)):
            m = self.log[i].msg
            if m.get_type() == "HEARTBEAT" and m.get_srcComponent() == 1:
                return i + 1
        return len(self.log)

    def settled_heartbeat(self, cond: Callable[[Any], bool], timeout: float = 5.0) -> Any:
        """The first heartbeat within ``timeout`` for which ``cond`` holds, else the last one
        seen (a mode read back a beat or two after the ACK, as a ground reads it)."""
        end, last = time.monotonic() + timeout, None
        while time.monotonic() < end:
            hb = self.heartbeat(timeout=max(0.0, end - time.monotonic()))
            if hb is None:
                break
            last = hb
            if cond(hb):
                return hb
        return last

    # -- commands --------------------------------------------------------------------------
    def command(self, command: int, *params: float, timeout: float = 6.0) -> Any:
        """COMMAND_LONG once; the COMMAND_ACK for it, or None."""
        p = [float(x) for x in params] + [0.0] * (7 - len(params))
        start = self.mark()
        self.mav.command_long_send(self.sysid, 1, command, 0, *p)
        return self.wait("COMMAND_ACK", lambda m: m.command == command, timeout, since=start)

    def command_int(self, command: int, frame: int, params: tuple[float, ...], lat: float, lon: float,
                    z: float, timeout: float = 3.0) -> Any:
        """COMMAND_INT once (lat/lon in degrees); the COMMAND_ACK for it, or None."""
        p = [float(x) for x in params] + [0.0] * (4 - len(params))
        start = self.mark()
        self.mav.command_int_send(self.sysid, 1, frame, command, 0, 0, *p,
                                  int(round(lat * 1e7)), int(round(lon * 1e7)), float(z))
        return self.wait("COMMAND_ACK", lambda m: m.command == command, timeout, since=start)

    def position(self, timeout: float = 5.0) -> Any:
        return self.wait("GLOBAL_POSITION_INT", timeout=timeout)

    def wait_for(self, cond: Callable[[], Any], timeout: float, poll: float = 0.05) -> Any:
        """The first true ``cond()`` (the link read in between), or None after ``timeout``."""
        end = time.monotonic() + timeout
        while True:
            self.pump()
            got = cond()
            if got or time.monotonic() >= end:
                return got or None
            time.sleep(poll)


def result_name(ack: Any) -> str:
    """MAV_RESULT of an ACK as its short name (``ACCEPTED``), or ``no answer``."""
    if ack is None:
        return NO_ANSWER
    e = mav.enums["MAV_RESULT"].get(ack.result)
    return e.name.removeprefix("MAV_RESULT_") if e is not None else str(ack.result)


def enum_name(enum: str, value: int, prefix: str) -> str:
    e = mav.enums[enum].get(value)
    return e.name.removeprefix(prefix) if e is not None else str(value)


def flag_names(enum: str, value: int, prefix: str) -> str:
    """The set flags of a bitmask, as short names joined by ``+`` (``-`` for none)."""
    names = [e.name.removeprefix(prefix) for bit, e in sorted(mav.enums[enum].items())
             if bit and bit & (bit - 1) == 0 and value & bit and not e.name.endswith("ENUM_END")]
    return "+".join(names) or "-"


def finite(x: float) -> bool:
    return isinstance(x, (int, float)) and math.isfinite(x)
