"""The command protocol (client side): COMMAND_LONG / COMMAND_INT and COMMAND_ACK.

A command is resent, with ``confirmation`` incremented, until its COMMAND_ACK arrives or
the retries run out; MAV_RESULT_IN_PROGRESS extends the wait. The result is the
MAV_RESULT of the ack.
"""

from __future__ import annotations

import math
from typing import Any, Sequence

from coopsearch_dialect import mavlink

from .base import Transaction

RESULT_NAMES = {v.name: k for k, v in mavlink.enums["MAV_RESULT"].items()}
ACK_TIMEOUT = 1.0  # s, as MAVSDK's default
RETRIES = 3


def result_name(result: int) -> str:
    entry = mavlink.enums["MAV_RESULT"].get(result)
    return entry.name if entry is not None else f"MAV_RESULT {result}"


def command_name(command: int) -> str:
    entry = mavlink.enums["MAV_CMD"].get(command)
    return entry.name if entry is not None else f"MAV_CMD {command}"


class CommandTx(Transaction):
    """Send one command and wait for its ack.

    ``params`` are param1..param7; those not given are sent as 0, as the spec asks of a
    reserved parameter (real ArduPilot SITL traps the floating-point exception of a NaN
    cast to an integer field, and aborts). With
    ``frame`` given, COMMAND_INT is sent: param5/6 are latitude/longitude in degrees
    (sent as degE7 integers) and param7 the altitude.
    """

    def __init__(
        self,
        sysid: int,
        command: int,
        params: Sequence[float] = (),
        compid: int = mavlink.MAV_COMP_ID_AUTOPILOT1,
        frame: int | None = None,
        timeout: float = ACK_TIMEOUT,
        retries: int = RETRIES,
        accept: Sequence[int] = (mavlink.MAV_RESULT_ACCEPTED,),
        through_silence: bool = False,
    ) -> None:
        super().__init__(sysid)
        # keep trying while the vehicle is only silent (it may come back), not once it is
        # lost for good: what a waypoint in a lockstep search needs
        self.through_silence = through_silence
        p = list(params) + [0.0] * (7 - len(params))
        self.command, self.params, self.compid, self.frame = command, p[:7], compid, frame
        self.timeout, self.retries, self.accept = timeout, retries, tuple(accept)
        self.attempts = 0
        self.deadline = 0.0

    @property
    def key(self) -> tuple:
        return ("command", self.sysid, self.command)

    def _message(self) -> Any:
        p = self.params
        if self.frame is None:
            return mavlink.MAVLink_command_long_message(
                self.sysid, self.compid, self.command, min(self.attempts - 1, 255), *p
            )
        lat = 0 if math.isnan(p[4]) else int(round(p[4] * 1e7))
        lon = 0 if math.isnan(p[5]) else int(round(p[5] * 1e7))
        return mavlink.MAVLink_command_int_message(
            self.sysid, self.compid, self.frame, self.command, 0, 0,
            p[0], p[1], p[2], p[3], lat, lon, p[6],
        )

    def _send(self, now: float) -> None:
        self.attempts += 1
        self.deadline = now + self.timeout
        self.send(self._message())

    def start(self, now: float) -> None:
        self._send(now)

    def handle(self, msg: Any, now: float) -> None:
        if msg.get_type() != "COMMAND_ACK" or msg.command != self.command:
            return
        target = getattr(msg, "target_system", 0)
        if target not in (0, self.link.sysid if self.link else 0):
            return
        if msg.result == mavlink.MAV_RESULT_IN_PROGRESS:
            self.deadline = now + self.timeout
            return
        if msg.result in self.accept:
            self.finish(msg.result)
        else:
            self.result = msg.result
            self.fail(f"{command_name(self.command)} {result_name(msg.result)}")

    def tick(self, now: float) -> None:
        v = self.link.vehicles.get(self.sysid) if self.link else None
        if v is not None and v.loss is not None and not (
                self.through_silence and self.link.liveness.recovers(v.loss)):
            self.fail(f"{command_name(self.command)}: vehicle lost ({v.lost})")
            return
        if now < self.deadline:
            return
        if self.attempts > self.retries:
            lost = f", vehicle {v.lost}" if v is not None and v.loss is not None else ""
            self.fail(f"{command_name(self.command)}: no COMMAND_ACK after {self.attempts} tries"
                      + lost)
        else:
            self._send(now)
