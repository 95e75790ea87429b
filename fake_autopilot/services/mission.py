"""Mission protocol (vehicle side): upload, download, clear, set-current, progress.

Follows https://mavlink.io/en/services/mission.html as PX4 runs it (``mavlink_mission.cpp``):
mission, fence and rally plans; uploads driven by MISSION_REQUEST_INT, re-requested every
250 ms and cancelled (MAV_MISSION_OPERATION_CANCELLED) after 5 s without a word from the
ground; a repeated MISSION_COUNT before item 0 is answered with the request again; a
repeated earlier item with a request for the one due; a repeated last item, after the
upload ended, with the final MISSION_ACK again (the ground's answer to a lost ack). A
MISSION_ACK OPERATION_CANCELLED from the ground ends its upload. Also a capacity limit
(MAV_MISSION_NO_SPACE); validation with the specific MAV_MISSION_RESULT; legacy
MISSION_ITEM/MISSION_REQUEST accepted. Flavour: ArduPilot keeps item 0 as home
(overwritten on upload, filled with home on download), PX4 does not.
:class:`~.mission_faults.MissionFaults` makes it misbehave the way MockLink can, on purpose.
"""

from __future__ import annotations

import time
import zlib
from dataclasses import dataclass, field, replace
from typing import Any

from coopsearch_dialect import mavlink as mav

from .. import flavours as fl
from ..navigation import MissionItem
from . import Service
from .mission_faults import ALWAYS, DOWNLOAD_REQUEST, UPLOAD_REQUEST, MissionFaults
from .mission_rules import COMMANDS, MISSION_COMMANDS, TYPES, decode_item, validate_item

__all__ = ["MissionService", "MissionFaults", "ALWAYS", "COMMANDS", "MISSION_COMMANDS"]

ITEM_TIMEOUT_S = 0.25  # re-request an item not received (PX4 MAVLINK_MISSION_RETRY_TIMEOUT_DEFAULT)
PROTOCOL_TIMEOUT_S = 5.0  # give an upload up after this long without a message from the ground

MT = mav


@dataclass
class _Upload:
    mission_type: int
    count: int
    partner: tuple[int, int]
    items: list[MissionItem] = field(default_factory=list)
    deadline: float = 0.0  # next re-request (wall clock)
    heard: float = 0.0  # last message of this upload from the ground (wall clock)


@dataclass
class _Ended:
    """The last upload that ended after its last item: a repeat of that item gets ``result``."""

    mission_type: int
    count: int
    partner: tuple[int, int]
    result: int


class MissionService(Service):
    """Stores plans, runs the upload state machine, serves downloads, reports progress."""

    def __init__(self, vehicle: Any) -> None:
        super().__init__(vehicle)
        self.plans: dict[int, list[MissionItem]] = {t: [] for t in TYPES}
        self.upload: _Upload | None = None
        self.ended: _Ended | None = None
        self.faults: MissionFaults = vehicle.config.mission_faults.copy()  # counters per vehicle
        self.capacity = {MT.MAV_MISSION_TYPE_MISSION: vehicle.flavour.mission_capacity,
                         MT.MAV_MISSION_TYPE_FENCE: vehicle.flavour.fence_capacity,
                         MT.MAV_MISSION_TYPE_RALLY: vehicle.flavour.rally_capacity}
        if vehicle.flavour.item0_is_home:
            self.plans[MT.MAV_MISSION_TYPE_MISSION] = [self._home_item()]

    def handlers(self):
        return {
            "MISSION_COUNT": self.on_count, "MISSION_ITEM_INT": self.on_item, "MISSION_ITEM": self.on_item,
            "MISSION_REQUEST_LIST": self.on_request_list, "MISSION_REQUEST_INT": self.on_request,
            "MISSION_REQUEST": self.on_request, "MISSION_CLEAR_ALL": self.on_clear,
            "MISSION_SET_CURRENT": self.on_set_current, "MISSION_ACK": self.on_ack,
        }

    # -- stored plans ---------------------------------------------------------------------
    def plan(self, mission_type: int) -> list[MissionItem]:
        return self.plans[mission_type]

    def _home_item(self) -> MissionItem:
        g = self.v.geo
        return MissionItem(0, MT.MAV_FRAME_GLOBAL, MT.MAV_CMD_NAV_WAYPOINT, 0, 1, 0, 0, 0, 0,
                           int(round(g.lat0 * 1e7)), int(round(g.lon0 * 1e7)), g.alt0)

    def opaque_id(self, mission_type: int) -> int:
        """CRC32 of the stored plan: a ground station can tell whether it changed."""
        crc = 0
        for it in self.plans[mission_type]:
            crc = zlib.crc32(repr((it.frame, it.command, it.param1, it.param2, it.param3, it.param4,
                                   it.x, it.y, it.z)).encode(), crc)
        return crc

    def total(self) -> int:
        n = len(self.plans[MT.MAV_MISSION_TYPE_MISSION])
        return max(0, n - 1) if self.v.flavour.item0_is_home else n

    # -- progress -------------------------------------------------------------------------
    def current_message(self) -> Any:
        nav = self.v.navigator
        items = self.plans[MT.MAV_MISSION_TYPE_MISSION]
        first = nav.first_item()
        in_auto = self.v.mode.behaviour == fl.AUTO
        if len(items) <= first:
            state = MT.MISSION_STATE_NO_MISSION
        elif nav.complete:
            state = MT.MISSION_STATE_COMPLETE
        elif in_auto and self.v.armed:
            state = MT.MISSION_STATE_ACTIVE
        elif nav.current > first or nav.item_started:
            state = MT.MISSION_STATE_PAUSED
        else:
            state = MT.MISSION_STATE_NOT_STARTED
        seq = min(nav.current, max(len(items) - 1, 0)) if not nav.complete else max(len(items) - 1, 0)
        total = self.total() if len(items) > first else 65535
        return MT.MAVLink_mission_current_message(seq, total, state, 1 if in_auto else 2)

    def announce_current(self) -> None:
        self.send(self.current_message())

    def item_reached(self, seq: int) -> None:
        self.send(MT.MAVLink_mission_item_reached_message(seq))
        self.v.stats["items_reached"] += 1

    def set_current(self, seq: int) -> bool:
        items = self.plans[MT.MAV_MISSION_TYPE_MISSION]
        first = self.v.navigator.first_item()
        if not first <= seq < len(items):
            return False
        self.v.navigator.set_current(seq)
        return True

    # -- helpers --------------------------------------------------------------------------
    def _ack(self, partner: tuple[int, int], result: int, mission_type: int) -> None:
        self.send(MT.MAVLink_mission_ack_message(partner[0], partner[1], result, mission_type))

    @staticmethod
    def _mtype(msg: Any) -> int:
        return getattr(msg, "mission_type", 0) or 0

    def _fault(self, name: str) -> bool:
        if self.faults.take(name):
            self.v.stats[f"fault_{name}"] += 1
            return True
        return False

    def _request(self, up: _Upload) -> None:
        """Ask for the item due (or misbehave as a fault says)."""
        seq = len(up.items)
        up.deadline = time.monotonic() + ITEM_TIMEOUT_S
        fault = self.faults.fire(seq, (("early_ack",) if seq == up.count - 1 else ()) + UPLOAD_REQUEST)
        if fault is not None:
            self.v.stats[f"fault_{fault}"] += 1
            if fault.startswith("no_"):
                return
            if fault.startswith("wrong_"):
                seq += 1
            else:  # an ack instead of the request: the upload ends here
                self.upload = None
                ok = fault == "early_ack"
                self._ack(up.partner, MT.MAV_MISSION_ACCEPTED if ok else MT.MAV_MISSION_ERROR, up.mission_type)
                return
        self.send(MT.MAVLink_mission_request_int_message(up.partner[0], up.partner[1], seq, up.mission_type))

    # -- upload ---------------------------------------------------------------------------
    def on_count(self, m: Any) -> None:
        partner = (m.get_srcSystem(), m.get_srcComponent())
        mtype = self._mtype(m)
        up = self.upload
        if mtype not in TYPES:
            self._ack(partner, MT.MAV_MISSION_UNSUPPORTED, mtype)
            return
        if up is not None and up.partner != partner:
            self._ack(partner, MT.MAV_MISSION_DENIED, mtype)  # busy with another ground station
            return
        if m.count > self.capacity[mtype]:
            self.upload = None
            self._ack(partner, MT.MAV_MISSION_NO_SPACE, mtype)
            return
        if m.count == 0:
            self.upload = None
            self._clear(mtype)
            self._ack(partner, MT.MAV_MISSION_ACCEPTED, mtype)
            return
        if up is not None and (up.mission_type, up.count, up.items) == (mtype, m.count, []):
            up.heard = time.monotonic()  # our request for item 0 was lost: ask again (PX4)
            self.v.stats["mission_count_repeated"] += 1
            self._request(up)
            return
        self.upload = None
        if self._fault("no_request_item0"):
            return
        self.ended = None
        self.upload = _Upload(mtype, m.count, partner, heard=time.monotonic())
        self._request(self.upload)

    def validate(self, it: MissionItem, mtype: int) -> int:
        """MAV_MISSION_RESULT for one item (ACCEPTED if it can be stored)."""
        return validate_item(it, mtype, self.v.flavour.item0_is_home)

    def on_item(self, m: Any) -> None:
        up = self.upload
        partner = (m.get_srcSystem(), m.get_srcComponent())
        if up is None or partner != up.partner or self._mtype(m) != up.mission_type:
            self._after_upload(m, partner)
            return
        up.heard = time.monotonic()
        expected = len(up.items)
        if m.seq != expected:
            # a repeat (our request was lost, or a late copy) or a skip: ask for the one due
            self.v.stats["mission_item_repeated" if m.seq < expected else "mission_item_out_of_sequence"] += 1
            self._request(up)
            return
        it = decode_item(m, self._mtype(m))
        result = self.validate(it, up.mission_type)
        if result != MT.MAV_MISSION_ACCEPTED:
            self.v.stats["mission_item_rejected"] += 1
            self.upload = None
            self._ack(partner, result, up.mission_type)
            return
        up.items.append(it)
        if len(up.items) < up.count:
            self._request(up)
            return
        self._complete(up)

    def _complete(self, up: _Upload) -> None:
        """Every item is in: store the plan and send the final MISSION_ACK (faults permitting)."""
        self.upload = None
        if self._fault("nack_upload"):
            self.ended = _Ended(up.mission_type, up.count, up.partner, MT.MAV_MISSION_ERROR)
            self._ack(up.partner, MT.MAV_MISSION_ERROR, up.mission_type)
            return
        self._store(up.mission_type, up.items)
        self.ended = _Ended(up.mission_type, up.count, up.partner, MT.MAV_MISSION_ACCEPTED)
        if self._fault("nack_final_resend"):
            self.ended.result = MT.MAV_MISSION_ERROR
            return
        if self._fault("drop_final_ack"):
            return
        self._ack(up.partner, MT.MAV_MISSION_ACCEPTED, up.mission_type)

    def _after_upload(self, m: Any, partner: tuple[int, int]) -> None:
        """An item outside an upload: the last one again (its ack was lost) is acked again."""
        e = self.ended
        if e is None or (partner, self._mtype(m), m.seq) != (e.partner, e.mission_type, e.count - 1):
            self.v.stats["mission_item_unexpected"] += 1
            return
        self.v.stats["mission_final_item_repeated"] += 1
        if e.result == MT.MAV_MISSION_ACCEPTED and self.faults.drop_final_ack == ALWAYS:
            self.v.stats["fault_drop_final_ack"] += 1
            return
        self._ack(partner, e.result, e.mission_type)

    def _store(self, mtype: int, items: list[MissionItem]) -> None:
        for i, it in enumerate(items):
            it.seq, it.mission_type = i, mtype
        if mtype == MT.MAV_MISSION_TYPE_MISSION and self.v.flavour.item0_is_home:
            items[0] = self._home_item()
        self.plans[mtype] = items
        if mtype == MT.MAV_MISSION_TYPE_MISSION:
            self.v.navigator.mission_changed()
            self.announce_current()
        self.v.stats["missions_stored"] += 1

    def _clear(self, mtype: int) -> None:
        for t in (TYPES if mtype == MT.MAV_MISSION_TYPE_ALL else (mtype,)):
            self.plans[t] = [self._home_item()] if (t == MT.MAV_MISSION_TYPE_MISSION and
                                                    self.v.flavour.item0_is_home) else []
            if t == MT.MAV_MISSION_TYPE_MISSION:
                self.v.navigator.mission_changed()

    def wall_tick(self, now: float) -> None:
        up = self.upload
        if up is None or now < up.deadline:
            return
        if now - up.heard >= PROTOCOL_TIMEOUT_S:
            self.upload = None
            self.v.stats["mission_upload_timeout"] += 1
            self._ack(up.partner, MT.MAV_MISSION_OPERATION_CANCELLED, up.mission_type)
            return
        self.v.stats["mission_request_retry"] += 1
        self._request(up)

    # -- download and others --------------------------------------------------------------
    def on_request_list(self, m: Any) -> None:
        partner = (m.get_srcSystem(), m.get_srcComponent())
        mtype = self._mtype(m)
        if mtype not in TYPES:
            self._ack(partner, MT.MAV_MISSION_UNSUPPORTED, mtype)
            return
        if self._fault("no_count"):
            return
        if mtype == MT.MAV_MISSION_TYPE_MISSION and self.v.flavour.item0_is_home:
            self.plans[mtype][0] = self._home_item()
        self.send(MT.MAVLink_mission_count_message(partner[0], partner[1], len(self.plans[mtype]), mtype))

    def on_request(self, m: Any) -> None:
        partner = (m.get_srcSystem(), m.get_srcComponent())
        mtype = self._mtype(m)
        if mtype not in TYPES:
            self._ack(partner, MT.MAV_MISSION_UNSUPPORTED, mtype)
            return
        items = self.plans[mtype]
        if not 0 <= m.seq < len(items):
            self.v.stats["mission_request_out_of_range"] += 1
            self._ack(partner, MT.MAV_MISSION_INVALID_SEQUENCE, mtype)
            return
        seq, fault = m.seq, self.faults.fire(m.seq, DOWNLOAD_REQUEST)
        if fault is not None:
            self.v.stats[f"fault_{fault}"] += 1
            if fault.startswith("nack_"):
                self._ack(partner, MT.MAV_MISSION_ERROR, mtype)
            if not fault.startswith("wrong_"):
                return
            seq += 1
        self._send_item(partner, m, items[seq] if seq < len(items) else replace(items[m.seq], seq=seq))

    def _send_item(self, partner: tuple[int, int], m: Any, it: MissionItem) -> None:
        mtype = self._mtype(m)
        cur = 1 if (mtype == MT.MAV_MISSION_TYPE_MISSION and it.seq == self.v.navigator.current) else 0
        it = replace(it, frame=self.v.flavour.download_frames.get(it.frame, it.frame))
        if m.get_type() == "MISSION_REQUEST":
            self.send(MT.MAVLink_mission_item_message(
                partner[0], partner[1], it.seq, it.frame, it.command, cur, it.autocontinue, it.param1,
                it.param2, it.param3, it.param4, it.x / 1e7, it.y / 1e7, it.z, mtype))
        else:
            self.send(MT.MAVLink_mission_item_int_message(
                partner[0], partner[1], it.seq, it.frame, it.command, cur, it.autocontinue, it.param1,
                it.param2, it.param3, it.param4, it.x, it.y, it.z, mtype))

    def on_clear(self, m: Any) -> None:
        partner = (m.get_srcSystem(), m.get_srcComponent())
        mtype = self._mtype(m)
        if mtype not in TYPES and mtype != MT.MAV_MISSION_TYPE_ALL:
            self._ack(partner, MT.MAV_MISSION_UNSUPPORTED, mtype)
            return
        self.upload = None
        self._clear(mtype)
        self._ack(partner, MT.MAV_MISSION_ACCEPTED, mtype)

    def on_set_current(self, m: Any) -> None:
        if self.set_current(m.seq):
            return  # set_current announced MISSION_CURRENT
        self.v.stats["mission_request_out_of_range"] += 1
        self.v.statustext(f"Mission set current: no item {m.seq}", MT.MAV_SEVERITY_WARNING)
        self._ack((m.get_srcSystem(), m.get_srcComponent()), MT.MAV_MISSION_INVALID_SEQUENCE,
                  MT.MAV_MISSION_TYPE_MISSION)

    def on_ack(self, m: Any) -> None:
        self.v.stats["mission_ack_received"] += 1
        up = self.upload
        if (up is not None and m.type == MT.MAV_MISSION_OPERATION_CANCELLED
                and (m.get_srcSystem(), m.get_srcComponent(), self._mtype(m)) == (*up.partner, up.mission_type)):
            self.upload = None  # the ground gave the upload up
            self.v.stats["mission_upload_cancelled"] += 1
