"""The mission protocol (client side): upload, download, clear, set current.

Items travel as MISSION_ITEM_INT messages (the caller builds them, e.g. from a plan
file). Timeouts and retries follow the MAVLink mission microservice: 1500 ms for the
handshake messages (MISSION_COUNT, MISSION_REQUEST_LIST, MISSION_CLEAR_ALL and the final
ack), 250 ms per item while downloading, 5 retries each, after which the transfer fails.
An upload answers both MISSION_REQUEST_INT and the legacy MISSION_REQUEST.
"""

from __future__ import annotations

from typing import Any, Sequence

from coopsearch_dialect import mavlink

from .base import Transaction

TIMEOUT = 1.5  # s
ITEM_TIMEOUT = 0.25  # s
RETRIES = 5

MISSION = mavlink.MAV_MISSION_TYPE_MISSION


def mission_result_name(result: int) -> str:
    entry = mavlink.enums["MAV_MISSION_RESULT"].get(result)
    return entry.name if entry is not None else f"MAV_MISSION_RESULT {result}"


def item_int(
    seq: int, frame: int, command: int, params: Sequence[float], lat: float, lon: float,
    alt: float, current: int = 0, autocontinue: int = 1, mission_type: int = MISSION,
    target_system: int = 0, target_component: int = 0,
) -> Any:
    """A MISSION_ITEM_INT message from degrees and metres."""
    p = list(params) + [0.0] * (4 - len(params))
    return mavlink.MAVLink_mission_item_int_message(
        target_system, target_component, seq, frame, command, current, autocontinue,
        p[0], p[1], p[2], p[3], int(round(lat * 1e7)), int(round(lon * 1e7)), alt, mission_type,
    )


class _MissionTx(Transaction):
    def __init__(self, sysid: int, mission_type: int = MISSION,
                 compid: int = mavlink.MAV_COMP_ID_AUTOPILOT1) -> None:
        super().__init__(sysid)
        self.mission_type, self.compid = mission_type, compid
        self.deadline = 0.0
        self.tries = 0
        self.last: Any = None

    @property
    def key(self) -> tuple:
        return ("mission", self.sysid, self.mission_type)

    def _send(self, msg: Any, now: float, timeout: float = TIMEOUT, retry: bool = False) -> None:
        self.tries = self.tries + 1 if retry else 0
        self.last, self.deadline = msg, now + timeout
        self.send(msg)

    def tick(self, now: float) -> None:
        if self.done or now < self.deadline:
            return
        if self.tries >= RETRIES:
            self.fail(f"mission {self.what}: no answer after {RETRIES + 1} tries "
                      f"(waiting for {self.waiting_for})")
            return
        self._send(self.last, now, self.timeout_now, retry=True)

    what = "transfer"
    waiting_for = "an answer"
    timeout_now = TIMEOUT

    def _mine(self, msg: Any) -> bool:
        return getattr(msg, "mission_type", MISSION) == self.mission_type


class UploadTx(_MissionTx):
    """Write ``items`` (MISSION_ITEM_INT messages, seq 0..n-1) to the vehicle."""

    what = "upload"

    def __init__(self, sysid: int, items: Sequence[Any], mission_type: int = MISSION, **kw) -> None:
        super().__init__(sysid, mission_type, **kw)
        self.items = list(items)
        self.waiting_for = "MISSION_REQUEST_INT 0"

    def start(self, now: float) -> None:
        self._send(mavlink.MAVLink_mission_count_message(
            self.sysid, self.compid, len(self.items), self.mission_type), now)

    def handle(self, msg: Any, now: float) -> None:
        t = msg.get_type()
        if t in ("MISSION_REQUEST_INT", "MISSION_REQUEST") and self._mine(msg):
            if not 0 <= msg.seq < len(self.items):
                return  # a request out of range: ignore, the vehicle retries or acks an error
            it = self.items[msg.seq]
            out = mavlink.MAVLink_mission_item_int_message(
                self.sysid, self.compid, msg.seq, it.frame, it.command, it.current,
                it.autocontinue, it.param1, it.param2, it.param3, it.param4, it.x, it.y, it.z,
                self.mission_type,
            )
            self.waiting_for = "MISSION_ACK" if msg.seq == len(self.items) - 1 else (
                f"MISSION_REQUEST_INT {msg.seq + 1}")
            self._send(out, now)
        elif t == "MISSION_ACK" and self._mine(msg):
            if msg.type == mavlink.MAV_MISSION_ACCEPTED:
                self.finish()
            else:
                self.result = msg.type
                self.fail(f"mission upload refused: {mission_result_name(msg.type)}")


class DownloadTx(_MissionTx):
    """Read the vehicle's items; ``result`` is the list of MISSION_ITEM_INT messages."""

    what = "download"

    def __init__(self, sysid: int, mission_type: int = MISSION, **kw) -> None:
        super().__init__(sysid, mission_type, **kw)
        self.count: int | None = None
        self.items: list[Any] = []
        self.waiting_for = "MISSION_COUNT"

    def start(self, now: float) -> None:
        self._send(mavlink.MAVLink_mission_request_list_message(
            self.sysid, self.compid, self.mission_type), now)

    def _request(self, seq: int, now: float) -> None:
        self.waiting_for = f"MISSION_ITEM_INT {seq}"
        self.timeout_now = ITEM_TIMEOUT
        self._send(mavlink.MAVLink_mission_request_int_message(
            self.sysid, self.compid, seq, self.mission_type), now, ITEM_TIMEOUT)

    def _complete(self, now: float) -> None:
        self.send(mavlink.MAVLink_mission_ack_message(
            self.sysid, self.compid, mavlink.MAV_MISSION_ACCEPTED, self.mission_type))
        self.finish(self.items)

    def handle(self, msg: Any, now: float) -> None:
        t = msg.get_type()
        if not self._mine(msg):
            return
        if t == "MISSION_COUNT" and self.count is None:
            self.count = msg.count
            if self.count == 0:
                self._complete(now)
            else:
                self._request(0, now)
        elif t == "MISSION_ITEM_INT" and self.count is not None:
            if msg.seq != len(self.items):
                return  # a repeat or out of order: keep asking for the one we need
            self.items.append(msg)
            if len(self.items) == self.count:
                self._complete(now)
            else:
                self._request(len(self.items), now)
        elif t == "MISSION_ACK" and msg.type != mavlink.MAV_MISSION_ACCEPTED:
            self.result = msg.type
            self.fail(f"mission download refused: {mission_result_name(msg.type)}")


class ClearTx(_MissionTx):
    """Remove every item of one mission type."""

    what = "clear"
    waiting_for = "MISSION_ACK"

    def start(self, now: float) -> None:
        self._send(mavlink.MAVLink_mission_clear_all_message(
            self.sysid, self.compid, self.mission_type), now)

    def handle(self, msg: Any, now: float) -> None:
        if msg.get_type() == "MISSION_ACK" and self._mine(msg):
            if msg.type == mavlink.MAV_MISSION_ACCEPTED:
                self.finish()
            else:
                self.fail(f"mission clear refused: {mission_result_name(msg.type)}")


class SetCurrentTx(_MissionTx):
    """Make item ``seq`` the current one (MISSION_SET_CURRENT, answered by MISSION_CURRENT)."""

    what = "set current"
    waiting_for = "MISSION_CURRENT"

    def __init__(self, sysid: int, seq: int, **kw) -> None:
        super().__init__(sysid, **kw)
        self.seq = seq

    def start(self, now: float) -> None:
        self._send(mavlink.MAVLink_mission_set_current_message(self.sysid, self.compid, self.seq), now)

    def handle(self, msg: Any, now: float) -> None:
        if msg.get_type() == "MISSION_CURRENT" and msg.seq == self.seq:
            self.finish()
