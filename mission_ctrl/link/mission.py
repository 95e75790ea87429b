"""The mission protocol (client side): upload, download, clear, set current.

Items travel as MISSION_ITEM_INT messages (the caller builds them, e.g. from a plan
file). The rules, after the MAVLink mission microservice, PX4 (``mavlink_mission.cpp``)
and QGroundControl (``PlanManager``):

* A message that wants an answer is sent again while the answer is missing: MISSION_COUNT
  and MISSION_REQUEST_LIST every :data:`RESEND`, an item (upload) or an item request
  (download) every :data:`ITEM_RESEND` (both the spec's 250 ms item timeout). A
  vehicle answers a repeated MISSION_COUNT with its request again, a repeated item with
  the request for the next, and a repeated last item with the final MISSION_ACK again
  (PX4), so a lost final ack costs one re-send.
* A transfer fails when the vehicle has not answered for :data:`GIVE_UP` (5 s, PX4's
  own protocol timeout), naming what it waited for and how often it asked. The spec's
  default of 5 retries gives up after six losses in a row: at 30 % loss each way half
  of all round trips fail (0.7 x 0.7 get through), six in a row one time in 60, and a
  13-item upload with its final ack then fails every few tries. Re-sending every
  0.25-0.5 s for 5 s makes that 20 tries (0.51^20, about 1e-6).
* An error MISSION_ACK fails at once with its MAV_MISSION_RESULT name.
* Out-of-sequence requests, items and acks are refused (see :class:`UploadTx` and
  :class:`DownloadTx`); a failed upload tells the vehicle (MISSION_ACK
  OPERATION_CANCELLED) so that it drops the transfer.

Every failure says whether trying the whole transfer again may help (``retryable``:
an error the vehicle called transient, or the vehicle broke the sequence); a timeout or
a refused item does not retry. :mod:`mission_ctrl.plans.transfer` retries such failures
once.
"""

from __future__ import annotations

from typing import Any, Sequence

from coopsearch_dialect import mavlink

from .base import Transaction

RESEND = 0.25  # s: MISSION_COUNT / MISSION_REQUEST_LIST unanswered (at 0.5 s the first
# round trip had 10 tries in GIVE_UP: at 30 % loss each way one download in 800 failed)
ITEM_RESEND = 0.25  # s: an item (upload) or item request (download) unanswered
GIVE_UP = 5.0  # s without an answer from the vehicle
HANDSHAKE_TIMEOUT = 1.5  # s: MISSION_CLEAR_ALL, MISSION_SET_CURRENT (the spec's default) ...
HANDSHAKE_RETRIES = 5  # ... and retries

MISSION = mavlink.MAV_MISSION_TYPE_MISSION
ACCEPTED = mavlink.MAV_MISSION_ACCEPTED
# results after which the same transfer may well succeed when tried again
TRANSIENT = frozenset({mavlink.MAV_MISSION_ERROR, mavlink.MAV_MISSION_OPERATION_CANCELLED,
                       mavlink.MAV_MISSION_INVALID_SEQUENCE})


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


def _label(msg: Any) -> str:
    seq = getattr(msg, "seq", None)
    return msg.get_type() if seq is None else f"{msg.get_type()} {seq}"


class _MissionTx(Transaction):
    """Re-sends its last message every ``interval`` until answered; fails after
    ``give_up`` seconds without an answer (:meth:`answered` restarts that clock)."""

    what = "transfer"
    waiting_for = "an answer"

    def __init__(self, sysid: int, mission_type: int = MISSION,
                 compid: int = mavlink.MAV_COMP_ID_AUTOPILOT1) -> None:
        super().__init__(sysid)
        self.mission_type, self.compid = mission_type, compid
        self.deadline = 0.0
        self.interval = RESEND
        self.give_up = GIVE_UP
        self.heard = 0.0  # when the vehicle last answered (or the transfer began)
        self.sends = 0  # of the current message
        self.last: Any = None
        self.retryable = False  # whether the whole transfer may succeed if tried again

    @property
    def key(self) -> tuple:
        return ("mission", self.sysid, self.mission_type)

    def _send(self, msg: Any, now: float, interval: float) -> None:
        same = self.last is not None and _label(msg) == _label(self.last)
        self.sends = self.sends + 1 if same else 1
        self.last, self.interval, self.deadline = msg, interval, now + interval
        self.send(msg)

    def answered(self, now: float) -> None:
        self.heard = now

    def tick(self, now: float) -> None:
        if self.done or now < self.deadline:
            return
        if now - self.heard >= self.give_up - 1e-9:
            self.refuse(f"no {self.waiting_for} ({_label(self.last)} sent {self.sends} times "
                        f"in {now - self.heard:.1f} s)", retryable=False)
            return
        self._send(self.last, now, self.interval)

    def refuse(self, why: str, retryable: bool, cancel: bool = True) -> None:
        """Fail with ``mission <what>: <why>``; tell the vehicle unless it ended it itself."""
        self.retryable = retryable
        self.fail(f"mission {self.what}: {why}")
        if cancel:
            self.send(mavlink.MAVLink_mission_ack_message(
                self.sysid, self.compid, mavlink.MAV_MISSION_OPERATION_CANCELLED, self.mission_type))

    def refused_by_vehicle(self, result: int) -> None:
        self.result = result
        sent = f", {_label(self.last)} sent {self.sends} times" if self.sends > 1 else ""
        self.refuse(f"refused by the vehicle: {mission_result_name(result)} "
                    f"(awaiting {self.waiting_for}{sent})", retryable=result in TRANSIENT, cancel=False)

    def _mine(self, msg: Any) -> bool:
        return getattr(msg, "mission_type", MISSION) == self.mission_type


class UploadTx(_MissionTx):
    """Write ``items`` (MISSION_ITEM_INT messages, seq 0..n-1) to the vehicle.

    MISSION_COUNT goes out until the first request. A request for the next item (one past
    the highest sent) is answered, and so is one for an item already sent: the vehicle
    did not get it, or the request is a late copy, and QGC and MAVSDK answer such
    repeats. A request for an item never announced (seq >= count) or one that jumps
    ahead of the next fails at once, naming the item and the one expected: the spec has
    the vehicle ask in order, so a jump means it lost track, and answering it would
    leave a hole (QGC answers and fails at the final ack with "did not request all
    items"; failing at the jump says the same sooner). A MISSION_ACK ACCEPTED before
    the last item was sent is an early ack: a failure, as in QGC and MAVSDK, never a
    success. An answered last item is re-sent until the final ack comes.
    """

    what = "upload"

    def __init__(self, sysid: int, items: Sequence[Any], mission_type: int = MISSION, **kw) -> None:
        super().__init__(sysid, mission_type, **kw)
        self.items = list(items)
        self.top = -1  # highest item sent
        self.waiting_for = "MISSION_REQUEST_INT 0"

    def start(self, now: float) -> None:
        self.heard = now
        if not self.items:
            self.waiting_for = "MISSION_ACK"
        self._send(mavlink.MAVLink_mission_count_message(
            self.sysid, self.compid, len(self.items), self.mission_type), now, RESEND)

    def handle(self, msg: Any, now: float) -> None:
        t = msg.get_type()
        if not self._mine(msg):
            return
        if t in ("MISSION_REQUEST_INT", "MISSION_REQUEST"):
            self._on_request(msg.seq, now)
        elif t == "MISSION_ACK":
            self._on_ack(msg.type)

    def _on_request(self, seq: int, now: float) -> None:
        n, expected = len(self.items), self.top + 1
        if seq >= n:
            self.refuse(f"the vehicle requested item {seq}, but the mission has {n} items "
                        f"(items 0..{n - 1}; expected item {min(expected, n - 1)})", retryable=True)
            return
        if seq > expected:
            repeat = f" (or a repeat of 0..{expected - 1})" if expected else ""
            self.refuse(f"the vehicle requested item {seq}, expected item {expected}{repeat}", retryable=True)
            return
        self.answered(now)
        self.top = max(self.top, seq)
        it = self.items[seq]
        self.waiting_for = "MISSION_ACK" if seq == n - 1 else f"MISSION_REQUEST_INT {seq + 1}"
        self._send(mavlink.MAVLink_mission_item_int_message(
            self.sysid, self.compid, seq, it.frame, it.command, it.current, it.autocontinue,
            it.param1, it.param2, it.param3, it.param4, it.x, it.y, it.z, self.mission_type,
        ), now, ITEM_RESEND)

    def _on_ack(self, result: int) -> None:
        n = len(self.items)
        if result != ACCEPTED:
            self.refused_by_vehicle(result)
        elif self.top == n - 1:
            self.finish()
        else:
            self.refuse(f"early MISSION_ACK: the vehicle accepted the upload after {self.top + 1} "
                        f"of {n} items were sent (expected {self.waiting_for})", retryable=True)


class DownloadTx(_MissionTx):
    """Read the vehicle's items; ``result`` is the list of MISSION_ITEM_INT messages.

    MISSION_REQUEST_LIST goes out until MISSION_COUNT comes (later copies are ignored);
    then each item is requested in order until it comes. An item already received is a
    late copy and ignored; any other item than the one requested (beyond it, or beyond
    count) fails at once naming both, as it cannot be an answer to anything asked. The
    end is acknowledged with MISSION_ACK ACCEPTED.
    """

    what = "download"

    def __init__(self, sysid: int, mission_type: int = MISSION, **kw) -> None:
        super().__init__(sysid, mission_type, **kw)
        self.count: int | None = None
        self.items: list[Any] = []
        self.waiting_for = "MISSION_COUNT"

    def start(self, now: float) -> None:
        self.heard = now
        self._send(mavlink.MAVLink_mission_request_list_message(
            self.sysid, self.compid, self.mission_type), now, RESEND)

    def _request(self, seq: int, now: float) -> None:
        self.waiting_for = f"MISSION_ITEM_INT {seq}"
        self._send(mavlink.MAVLink_mission_request_int_message(
            self.sysid, self.compid, seq, self.mission_type), now, ITEM_RESEND)

    def _complete(self) -> None:
        self.send(mavlink.MAVLink_mission_ack_message(
            self.sysid, self.compid, ACCEPTED, self.mission_type))
        self.finish(self.items)

    def handle(self, msg: Any, now: float) -> None:
        t = msg.get_type()
        if not self._mine(msg):
            return
        if t == "MISSION_COUNT" and self.count is None:
            self.answered(now)
            self.count = msg.count
            if self.count == 0:
                self._complete()
            else:
                self._request(0, now)
        elif t == "MISSION_ITEM_INT" and self.count is not None:
            self._on_item(msg, now)
        elif t == "MISSION_ACK" and msg.type != ACCEPTED:
            self.refused_by_vehicle(msg.type)

    def _on_item(self, msg: Any, now: float) -> None:
        expected = len(self.items)
        if msg.seq < expected:
            return  # a late copy of one we have
        if msg.seq != expected:
            what = "" if msg.seq < self.count else f" of a {self.count}-item mission"
            self.refuse(f"the vehicle sent item {msg.seq}{what}, expected item {expected}", retryable=True)
            return
        self.answered(now)
        self.items.append(msg)
        if len(self.items) == self.count:
            self._complete()
        else:
            self._request(len(self.items), now)


class _HandshakeTx(_MissionTx):
    """One message, one answer: sent every HANDSHAKE_TIMEOUT, HANDSHAKE_RETRIES times more."""

    def _send(self, msg: Any, now: float, interval: float = HANDSHAKE_TIMEOUT) -> None:
        super()._send(msg, now, interval)

    def tick(self, now: float) -> None:
        if self.done or now < self.deadline:
            return
        if self.sends > HANDSHAKE_RETRIES:
            self.fail(f"mission {self.what}: no answer after {self.sends} tries "
                      f"(waiting for {self.waiting_for})")
            return
        self._send(self.last, now)


class ClearTx(_HandshakeTx):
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


class SetCurrentTx(_HandshakeTx):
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
