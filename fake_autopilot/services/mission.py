"""Mission protocol (vehicle side): upload, download, clear, set-current, progress.

Follows https://mavlink.io/en/services/mission.html: mission, fence and rally plans;
uploads driven by MISSION_REQUEST_INT with the spec's item timeout (250 ms) and up to
5 retries; a capacity limit (MAV_MISSION_NO_SPACE); validation with the specific
MAV_MISSION_RESULT; legacy MISSION_ITEM/MISSION_REQUEST accepted. Flavour: ArduPilot
keeps item 0 as home (overwritten on upload, filled with home on download), PX4 does not.
:class:`MissionFaults` makes it misbehave the way MockLink can, on purpose.
"""

from __future__ import annotations

import math
import time
import zlib
from dataclasses import dataclass, field
from typing import Any

from coopsearch_dialect import mavlink as mav

from .. import flavours as fl
from ..navigation import MissionItem
from . import Service

ITEM_TIMEOUT_S = 0.25
ACK_TIMEOUT_S = 1.5
MAX_RETRIES = 5

MT = mav
TYPES = (MT.MAV_MISSION_TYPE_MISSION, MT.MAV_MISSION_TYPE_FENCE, MT.MAV_MISSION_TYPE_RALLY)
GLOBAL_FRAMES = {MT.MAV_FRAME_GLOBAL, MT.MAV_FRAME_GLOBAL_RELATIVE_ALT, MT.MAV_FRAME_GLOBAL_INT,
                 MT.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, MT.MAV_FRAME_GLOBAL_TERRAIN_ALT,
                 MT.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT}
FRAMES = GLOBAL_FRAMES | {MT.MAV_FRAME_MISSION}
POSITIONAL = {MT.MAV_CMD_NAV_WAYPOINT, MT.MAV_CMD_NAV_LOITER_UNLIM, MT.MAV_CMD_NAV_LOITER_TURNS,
              MT.MAV_CMD_NAV_LOITER_TIME, MT.MAV_CMD_NAV_LAND, MT.MAV_CMD_NAV_TAKEOFF,
              MT.MAV_CMD_NAV_LOITER_TO_ALT, MT.MAV_CMD_NAV_CONTINUE_AND_CHANGE_ALT,
              MT.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION, MT.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION,
              MT.MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION, MT.MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION,
              MT.MAV_CMD_NAV_FENCE_RETURN_POINT, MT.MAV_CMD_NAV_RALLY_POINT}
MISSION_COMMANDS = {MT.MAV_CMD_NAV_WAYPOINT, MT.MAV_CMD_NAV_LOITER_UNLIM, MT.MAV_CMD_NAV_LOITER_TURNS,
                    MT.MAV_CMD_NAV_LOITER_TIME, MT.MAV_CMD_NAV_RETURN_TO_LAUNCH, MT.MAV_CMD_NAV_LAND,
                    MT.MAV_CMD_NAV_TAKEOFF, MT.MAV_CMD_NAV_LOITER_TO_ALT,
                    MT.MAV_CMD_NAV_CONTINUE_AND_CHANGE_ALT, MT.MAV_CMD_NAV_DELAY,
                    MT.MAV_CMD_DO_CHANGE_SPEED, MT.MAV_CMD_DO_JUMP, MT.MAV_CMD_DO_SET_HOME,
                    MT.MAV_CMD_DO_SET_ROI, MT.MAV_CMD_DO_SET_ROI_LOCATION, MT.MAV_CMD_DO_SET_ROI_NONE,
                    MT.MAV_CMD_DO_MOUNT_CONTROL, MT.MAV_CMD_DO_DIGICAM_CONTROL,
                    MT.MAV_CMD_DO_SET_CAM_TRIGG_DIST, MT.MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW,
                    MT.MAV_CMD_IMAGE_START_CAPTURE, MT.MAV_CMD_IMAGE_STOP_CAPTURE,
                    MT.MAV_CMD_CONDITION_DELAY, MT.MAV_CMD_CONDITION_YAW, MT.MAV_CMD_DO_VTOL_TRANSITION,
                    MT.MAV_CMD_DO_SET_SERVO, MT.MAV_CMD_DO_LAND_START}
FENCE_COMMANDS = {MT.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION, MT.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION,
                  MT.MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION, MT.MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION,
                  MT.MAV_CMD_NAV_FENCE_RETURN_POINT}
RALLY_COMMANDS = {MT.MAV_CMD_NAV_RALLY_POINT}
COMMANDS = {MT.MAV_MISSION_TYPE_MISSION: MISSION_COMMANDS, MT.MAV_MISSION_TYPE_FENCE: FENCE_COMMANDS,
            MT.MAV_MISSION_TYPE_RALLY: RALLY_COMMANDS}


@dataclass
class MissionFaults:
    """Deliberate protocol misbehaviour; each counter fires that many times, then stops.

    ``no_answer_item0``: on download, ignore the ground's request for item 0.
    ``no_request_item0``: on upload, do not answer MISSION_COUNT (the ground must resend it).
    ``nack_upload``: end an upload with MISSION_ACK MAV_MISSION_ERROR (nothing stored).
    ``drop_final_ack``: store an upload but do not send its final MISSION_ACK.
    """

    no_answer_item0: int = 0
    no_request_item0: int = 0
    nack_upload: int = 0
    drop_final_ack: int = 0

    NAMES = ("no_answer_item0", "no_request_item0", "nack_upload", "drop_final_ack")

    def take(self, name: str) -> bool:
        n = getattr(self, name)
        if n > 0:
            setattr(self, name, n - 1)
            return True
        return False


@dataclass
class _Upload:
    mission_type: int
    count: int
    partner: tuple[int, int]
    items: list[MissionItem] = field(default_factory=list)
    deadline: float = 0.0
    retries: int = 0


class MissionService(Service):
    """Stores plans, runs the upload state machine, serves downloads, reports progress."""

    def __init__(self, vehicle: Any) -> None:
        super().__init__(vehicle)
        self.plans: dict[int, list[MissionItem]] = {t: [] for t in TYPES}
        self.upload: _Upload | None = None
        self.faults: MissionFaults = vehicle.config.mission_faults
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

    def _request(self, up: _Upload) -> None:
        seq = len(up.items)
        self.send(MT.MAVLink_mission_request_int_message(up.partner[0], up.partner[1], seq, up.mission_type))
        up.deadline = time.monotonic() + ITEM_TIMEOUT_S

    # -- upload ---------------------------------------------------------------------------
    def on_count(self, m: Any) -> None:
        partner = (m.get_srcSystem(), m.get_srcComponent())
        mtype = self._mtype(m)
        if mtype not in TYPES:
            self._ack(partner, MT.MAV_MISSION_UNSUPPORTED, mtype)
            return
        if self.upload is not None and self.upload.partner != partner:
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
        if self.faults.take("no_request_item0"):
            self.v.stats["fault_no_request_item0"] += 1
            return
        self.upload = _Upload(mtype, m.count, partner)
        self._request(self.upload)

    def _decode_item(self, m: Any) -> MissionItem:
        if m.get_type() == "MISSION_ITEM":
            ok = math.isfinite(m.x) and math.isfinite(m.y)
            x = int(round(m.x * 1e7)) if ok and abs(m.x) < 1000 else (2**31 - 1)
            y = int(round(m.y * 1e7)) if ok and abs(m.y) < 1000 else (2**31 - 1)
            if m.frame == MT.MAV_FRAME_MISSION:
                x, y = 0, 0
        else:
            x, y = m.x, m.y
        return MissionItem(m.seq, m.frame, m.command, m.current, m.autocontinue, m.param1, m.param2,
                           m.param3, m.param4, x, y, m.z, self._mtype(m))

    def validate(self, it: MissionItem, mtype: int) -> int:
        """MAV_MISSION_RESULT for one item (ACCEPTED if it can be stored)."""
        if self.v.flavour.item0_is_home and mtype == MT.MAV_MISSION_TYPE_MISSION and it.seq == 0:
            return MT.MAV_MISSION_ACCEPTED  # overwritten with home anyway
        if it.command not in COMMANDS[mtype]:
            return MT.MAV_MISSION_UNSUPPORTED
        if it.frame not in FRAMES:
            return MT.MAV_MISSION_UNSUPPORTED_FRAME
        if it.command in POSITIONAL and it.frame in GLOBAL_FRAMES:
            if not (-900_000_000 <= it.x <= 900_000_000):
                return MT.MAV_MISSION_INVALID_PARAM5_X
            if not (-1_800_000_000 <= it.y <= 1_800_000_000):
                return MT.MAV_MISSION_INVALID_PARAM6_Y
            if not math.isfinite(it.z) or abs(it.z) > 100_000:
                return MT.MAV_MISSION_INVALID_PARAM7
        for i, p in enumerate((it.param1, it.param2, it.param3, it.param4)):
            if math.isinf(p):
                return MT.MAV_MISSION_INVALID_PARAM1 + i
        if it.command == MT.MAV_CMD_DO_JUMP and not math.isfinite(it.param1):
            return MT.MAV_MISSION_INVALID_PARAM1
        return MT.MAV_MISSION_ACCEPTED

    def on_item(self, m: Any) -> None:
        up = self.upload
        partner = (m.get_srcSystem(), m.get_srcComponent())
        if up is None or partner != up.partner or self._mtype(m) != up.mission_type:
            self.v.stats["mission_item_unexpected"] += 1
            return
        expected = len(up.items)
        if m.seq != expected:
            # out of sequence: a late duplicate or a skipped item; ask again for the one we need
            self.v.stats["mission_item_out_of_sequence"] += 1
            self._request(up)
            return
        it = self._decode_item(m)
        result = self.validate(it, up.mission_type)
        if result != MT.MAV_MISSION_ACCEPTED:
            self.v.stats["mission_item_rejected"] += 1
            self.upload = None
            self._ack(partner, result, up.mission_type)
            return
        up.items.append(it)
        up.retries = 0
        if len(up.items) < up.count:
            self._request(up)
            return
        self.upload = None
        if self.faults.take("nack_upload"):
            self._ack(partner, MT.MAV_MISSION_ERROR, up.mission_type)
            return
        self._store(up.mission_type, up.items)
        if self.faults.take("drop_final_ack"):
            self.v.stats["fault_drop_final_ack"] += 1
            return
        self._ack(partner, MT.MAV_MISSION_ACCEPTED, up.mission_type)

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
        if up.retries >= MAX_RETRIES:
            self.upload = None
            self.v.stats["mission_upload_timeout"] += 1
            self._ack(up.partner, MT.MAV_MISSION_OPERATION_CANCELLED, up.mission_type)
            return
        up.retries += 1
        self.v.stats["mission_request_retry"] += 1
        self._request(up)

    # -- download and others --------------------------------------------------------------
    def on_request_list(self, m: Any) -> None:
        partner = (m.get_srcSystem(), m.get_srcComponent())
        mtype = self._mtype(m)
        if mtype not in TYPES:
            self._ack(partner, MT.MAV_MISSION_UNSUPPORTED, mtype)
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
        if m.seq == 0 and self.faults.take("no_answer_item0"):
            self.v.stats["fault_no_answer_item0"] += 1
            return
        it = items[m.seq]
        cur = 1 if (mtype == MT.MAV_MISSION_TYPE_MISSION and m.seq == self.v.navigator.current) else 0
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
