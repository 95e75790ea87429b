"""The mission service's edges, field by field: what each message answers, on which boundary.

Most tests drive one :class:`~fake_autopilot.vehicle.Vehicle` directly (a ``Bench``):
messages from a ground station are encoded and decoded as on the wire and handed to
``Vehicle.handle``; what the vehicle sends is encoded too (a message that cannot go on the
wire fails the test) and kept in order. Wall-clock timers are driven by calling
``wall_tick`` with chosen times. A few tests use the lockstep swarm and the ``ground``
fixture end to end, as test_fa_mission.py does.
"""

from __future__ import annotations

import math

import pytest

from coopsearch_dialect import mavlink as mav
from fake_autopilot import MissionFaults, VehicleConfig
from fake_autopilot import flavours as fl
from fake_autopilot.mission_items import MissionItem
from fake_autopilot.services import mission as mission_service
from fake_autopilot.services.mission_faults import ALWAYS
from fake_autopilot.services.mission_rules import decode_item, validate_item
from fake_autopilot.testing import NAN, download, free_udp_port, item, upload
from fake_autopilot.vehicle import Vehicle

M = mav
MISSION, FENCE, RALLY, ALL = (M.MAV_MISSION_TYPE_MISSION, M.MAV_MISSION_TYPE_FENCE,
                              M.MAV_MISSION_TYPE_RALLY, M.MAV_MISSION_TYPE_ALL)
GCS = (255, 190)
OTHER_GCS = (250, 191)
HOME = (-35.363261, 149.165230, 584.0)
HOME_E7 = (-353632610, 1491652300)
SENTINEL = 2**31 - 1  # what a legacy MISSION_ITEM's unusable lat/lon becomes


class Bench:
    """One vehicle, not in a swarm: ``rx`` hands it a ground station's message, ``sent``
    is everything it sent since the last ``take``/``clear``."""

    def __init__(self, **kw) -> None:
        kw.setdefault("endpoint", f"udpout:127.0.0.1:{free_udp_port()}")
        self.v = Vehicle(VehicleConfig(**kw))
        self.sent: list = []
        self._enc = mav.MAVLink(None, srcSystem=self.v.sysid, srcComponent=1)
        self.v.send = self._send  # the link is not used: we look at what would go out

    def _send(self, msg, component=1) -> None:
        msg.pack(self._enc)  # what cannot be encoded could not be sent either
        self.sent.append(msg)

    def rx(self, msg, src=GCS):
        enc = mav.MAVLink(None, srcSystem=src[0], srcComponent=src[1])
        m = enc.decode(bytearray(msg.pack(enc)))
        self.v.handle(m)
        return m

    def clear(self) -> None:
        self.sent.clear()

    def take(self, mtype: str | None = None) -> list:
        """The messages of type ``mtype`` sent so far (all if None); forgets everything sent."""
        out = [m for m in self.sent if mtype is None or m.get_type() == mtype]
        self.sent.clear()
        return out

    def one(self, mtype: str):
        got = self.take(mtype)
        assert len(got) == 1, f"expected one {mtype}, got {got}"
        return got[0]

    @property
    def mission(self):
        return self.v.mission

    def count(self, n: int, mtype: int = MISSION, src=GCS) -> None:
        self.rx(M.MAVLink_mission_count_message(self.v.sysid, 1, n, mtype), src)

    def send_item(self, it, seq: int, mtype: int = MISSION, src=GCS) -> None:
        it.target_system, it.target_component, it.seq, it.mission_type = self.v.sysid, 1, seq, mtype
        self.rx(it, src)

    def upload(self, items, mtype: int = MISSION, src=GCS):
        """The whole upload as the vehicle asks for it; the vehicle's last message (the final
        MISSION_ACK, or None if it went quiet)."""
        self.clear()
        self.count(len(items), mtype, src)
        others, ack = [], None
        for _ in range(4 * len(items) + 8):  # a vehicle that asks for ever fails the test
            if not self.sent or ack is not None:
                break
            m = self.sent.pop(0)
            if m.get_type() == "MISSION_ACK":
                ack = m
            elif m.get_type() == "MISSION_REQUEST_INT":
                self.send_item(items[m.seq], m.seq, mtype, src)
            else:
                others.append(m)
        else:
            raise AssertionError("the upload did not end")
        self.sent[:0] = others  # anything else sent meanwhile (MISSION_CURRENT) is kept
        return ack

    def request(self, seq: int, mtype: int = MISSION, legacy: bool = False, src=GCS):
        make = M.MAVLink_mission_request_message if legacy else M.MAVLink_mission_request_int_message
        self.clear()
        self.rx(make(self.v.sysid, 1, seq, mtype), src)
        return self.take()

    def close(self) -> None:
        self.v.close()


@pytest.fixture
def bench():
    made = []

    def make(**kw) -> Bench:
        b = Bench(**kw)
        made.append(b)
        return b

    yield make
    for b in made:
        b.close()


def waypoints(v, n: int, alt: float = 10.0) -> list:
    return [item(0, M.MAV_CMD_NAV_WAYPOINT, *v.geo.to_latlon(10.0 * (i + 1), 5.0 * i), alt) for i in range(n)]


def fence_items(v, n: int = 3) -> list:
    return [item(0, M.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION, *v.geo.to_latlon(100.0 * i, -50.0), 0, p1=n,
                 frame=M.MAV_FRAME_GLOBAL_INT, mission_type=FENCE) for i in range(n)]


def rally_items(v) -> list:
    return [item(0, M.MAV_CMD_NAV_RALLY_POINT, *v.geo.to_latlon(20, 20), 30, mission_type=RALLY)]


def ack_fields(a):
    return (a.target_system, a.target_component, a.type, a.mission_type)


# -- message routing --------------------------------------------------------------------------
def test_every_mission_message_reaches_the_mission_service(bench):
    b = bench(autopilot="px4")
    b.upload(waypoints(b.v, 2))
    b.clear()
    for msg in (M.MAVLink_mission_count_message(1, 1, 0, RALLY),
                M.MAVLink_mission_request_list_message(1, 1, MISSION),
                M.MAVLink_mission_request_int_message(1, 1, 0, MISSION),
                M.MAVLink_mission_request_message(1, 1, 1, MISSION),
                M.MAVLink_mission_clear_all_message(1, 1, FENCE),
                M.MAVLink_mission_set_current_message(1, 1, 1),
                M.MAVLink_mission_ack_message(1, 1, M.MAV_MISSION_ACCEPTED, MISSION)):
        b.rx(msg)
    assert [m.get_type() for m in b.sent] == ["MISSION_ACK", "MISSION_COUNT", "MISSION_ITEM_INT", "MISSION_ITEM",
                                              "MISSION_ACK", "MISSION_CURRENT"]
    assert b.v.stats["rx_unhandled"] == 0 and b.v.stats["mission_ack_received"] == 1
    b.count(1)
    b.send_item(item(0, M.MAV_CMD_NAV_TAKEOFF, 0, 0, 5), 0)
    b.clear()
    b.count(2)  # and the legacy MISSION_ITEM is taken as an upload item
    b.rx(M.MAVLink_mission_item_message(1, 1, 0, M.MAV_FRAME_GLOBAL_RELATIVE_ALT, M.MAV_CMD_NAV_WAYPOINT,
                                        0, 1, 0, 0, 0, 0, 47.25, 8.5, 12.0, MISSION))
    assert [r.seq for r in b.take("MISSION_REQUEST_INT")] == [0, 1]


# -- ArduPilot's home item ---------------------------------------------------------------------
def test_ardupilot_home_item_is_a_plain_global_waypoint_at_home(ground, make_vehicle):
    v = make_vehicle(autopilot="ardupilot", home=HOME)
    got = download(ground, v.sysid)
    assert len(got) == 1
    h = got[0]
    assert (h.seq, h.frame, h.command, h.autocontinue, h.mission_type) == (0, M.MAV_FRAME_GLOBAL,
                                                                          M.MAV_CMD_NAV_WAYPOINT, 1, MISSION)
    assert (h.param1, h.param2, h.param3, h.param4) == (0, 0, 0, 0)
    assert (h.x, h.y) == HOME_E7 and abs(h.z - HOME[2]) < 1e-3


def test_ardupilot_stored_home_item_has_every_field_of_home(bench):
    b = bench(autopilot="ardupilot", home=HOME)
    expect = MissionItem(0, M.MAV_FRAME_GLOBAL, M.MAV_CMD_NAV_WAYPOINT, 0, 1, 0, 0, 0, 0, *HOME_E7, HOME[2])
    assert b.mission.plan(MISSION) == [expect]
    items = waypoints(b.v, 3)
    assert b.upload(items).type == M.MAV_MISSION_ACCEPTED
    stored = b.mission.plan(MISSION)
    assert stored[0] == expect  # whatever the ground sent as item 0
    assert [(s.seq, s.x, s.y) for s in stored[1:]] == [(i, items[i].x, items[i].y) for i in (1, 2)]


def test_ardupilot_accepts_any_item_0_and_stores_home_instead(bench):
    b = bench(autopilot="ardupilot", home=HOME)
    items = waypoints(b.v, 3)
    items[0].command, items[0].frame, items[0].x = 31999, M.MAV_FRAME_LOCAL_NED, 950_000_000
    assert b.upload(items).type == M.MAV_MISSION_ACCEPTED
    assert b.mission.plan(MISSION)[0] == b.mission._home_item()
    items[1].command = 31999  # item 1 is checked as ever
    assert b.upload(items).type == M.MAV_MISSION_UNSUPPORTED


def test_ardupilot_download_reports_the_home_of_now(bench):
    b = bench(autopilot="ardupilot", home=HOME)
    b.upload(waypoints(b.v, 3))
    b.v.set_home(-35.0, 149.0, 600.0)
    b.clear()
    b.rx(M.MAVLink_mission_request_list_message(1, 1, MISSION))
    assert b.one("MISSION_COUNT").count == 3
    h = b.request(0)[0]
    assert (h.x, h.y, h.z) == (-350000000, 1490000000, 600.0)


def test_ardupilot_fence_and_rally_have_no_home_item(bench):
    b = bench(autopilot="ardupilot")
    for mtype in (FENCE, RALLY):
        b.clear()
        b.rx(M.MAVLink_mission_request_list_message(1, 1, mtype))
        c = b.one("MISSION_COUNT")
        assert (c.count, c.mission_type) == (0, mtype)
    fence = fence_items(b.v)
    assert b.upload(fence, FENCE).type == M.MAV_MISSION_ACCEPTED
    b.clear()
    b.rx(M.MAVLink_mission_request_list_message(1, 1, FENCE))
    assert b.one("MISSION_COUNT").count == 3
    got = b.request(0, FENCE)[0]
    assert (got.command, got.x, got.y) == (M.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION, fence[0].x, fence[0].y)
    assert b.mission.plan(MISSION) == [b.mission._home_item()]


# -- MISSION_CURRENT and the item counters --------------------------------------------------------
def _current(b):
    m = b.mission.current_message()
    return (m.seq, m.total, m.mission_state, m.mission_mode)


def test_mission_current_without_a_mission(bench):
    px4 = bench(autopilot="px4")
    assert _current(px4) == (0, 65535, M.MISSION_STATE_NO_MISSION, 2)
    ardu = bench(autopilot="ardupilot")  # home only: no mission either
    assert _current(ardu) == (0, 65535, M.MISSION_STATE_NO_MISSION, 2)


def test_mission_current_not_started_paused_active_and_complete(bench):
    b = bench(autopilot="px4")
    b.upload(waypoints(b.v, 4))
    nav = b.v.navigator
    assert _current(b) == (0, 4, M.MISSION_STATE_NOT_STARTED, 2)
    nav.item_started = True
    assert _current(b) == (0, 4, M.MISSION_STATE_PAUSED, 2)
    nav.item_started = False
    assert b.mission.set_current(2)
    assert _current(b) == (2, 4, M.MISSION_STATE_PAUSED, 2)
    b.v.armed = True  # armed but not in the mission mode: not active
    assert _current(b) == (2, 4, M.MISSION_STATE_PAUSED, 2)
    b.v.mode = b.v.flavour.mode_for("copter", fl.AUTO)
    assert _current(b) == (2, 4, M.MISSION_STATE_ACTIVE, 1)
    b.v.armed = False  # in the mission mode but disarmed: not active
    assert _current(b) == (2, 4, M.MISSION_STATE_PAUSED, 1)
    nav.current = 4  # past the last item, as announced while reaching it: the last item
    assert _current(b) == (3, 4, M.MISSION_STATE_PAUSED, 1)
    nav.complete = True
    assert _current(b) == (3, 4, M.MISSION_STATE_COMPLETE, 1)


def test_mission_current_of_a_one_item_mission_reaching_its_end(bench):
    b = bench(autopilot="px4")
    b.upload(waypoints(b.v, 1))
    nav = b.v.navigator
    nav.current = 1  # the item was reached: announced before the mission is marked complete
    assert _current(b) == (0, 1, M.MISSION_STATE_PAUSED, 2)
    nav.complete = True
    assert _current(b) == (0, 1, M.MISSION_STATE_COMPLETE, 2)


def test_ardupilot_mission_current_total_leaves_home_out(bench):
    b = bench(autopilot="ardupilot")
    b.upload(waypoints(b.v, 4))  # home + 3
    assert _current(b) == (1, 3, M.MISSION_STATE_NOT_STARTED, 2)


def test_storing_a_mission_announces_mission_current_and_other_plans_do_not(bench):
    b = bench(autopilot="px4")
    b.upload(fence_items(b.v), FENCE)
    assert b.take("MISSION_CURRENT") == []
    b.upload(waypoints(b.v, 3))
    assert [m.seq for m in b.take("MISSION_CURRENT")] == [0]
    assert b.v.stats["missions_stored"] == 2


def test_every_item_reached_is_reported_and_counted(bench):
    b = bench(autopilot="px4")
    b.mission.item_reached(2)
    b.mission.item_reached(3)
    b.mission.item_reached(3)
    assert [m.seq for m in b.take("MISSION_ITEM_REACHED")] == [2, 3, 3]
    assert b.v.stats["items_reached"] == 3


# -- MISSION_SET_CURRENT ----------------------------------------------------------------------------
def test_set_current_accepts_first_to_last_item_and_nothing_else_px4(bench):
    b = bench(autopilot="px4")
    b.upload(waypoints(b.v, 4))
    assert [b.mission.set_current(s) for s in (-1, 0, 3, 4)] == [False, True, True, False]
    for seq in (3, 0):
        b.clear()
        b.rx(M.MAVLink_mission_set_current_message(1, 1, seq))
        assert [m.seq for m in b.take("MISSION_CURRENT")] == [seq]
        assert b.v.navigator.current == seq
    b.clear()
    b.rx(M.MAVLink_mission_set_current_message(1, 1, 3))
    assert [m.get_type() for m in b.sent] == ["MISSION_CURRENT"]  # no nack, no warning
    assert b.v.stats["mission_request_out_of_range"] == 0


def test_set_current_one_past_the_end_is_nacked_with_a_warning(bench):
    b = bench(autopilot="px4")
    b.upload(waypoints(b.v, 4))
    b.mission.set_current(1)
    for seq in (4, 7):
        b.clear()
        b.rx(M.MAVLink_mission_set_current_message(1, 1, seq), OTHER_GCS)
        got = b.take()
        assert [m.get_type() for m in got] == ["STATUSTEXT", "MISSION_ACK"]
        t, a = got
        assert ack_fields(a) == (*OTHER_GCS, M.MAV_MISSION_INVALID_SEQUENCE, MISSION)
        assert t.severity == M.MAV_SEVERITY_WARNING and t.text == f"Mission set current: no item {seq}"
    assert b.v.navigator.current == 1
    assert b.v.stats["mission_request_out_of_range"] == 2


def test_ardupilot_set_current_cannot_pick_home(bench):
    b = bench(autopilot="ardupilot")
    b.upload(waypoints(b.v, 3))
    assert [b.mission.set_current(s) for s in (0, 1, 2, 3)] == [False, True, True, False]


# -- uploads: the count -------------------------------------------------------------------------------
def test_count_for_an_unknown_plan_type_is_unsupported(bench):
    b = bench(autopilot="px4")
    for mtype in (ALL, 7):
        b.clear()
        b.count(2, mtype)
        assert ack_fields(b.one("MISSION_ACK")) == (*GCS, M.MAV_MISSION_UNSUPPORTED, mtype)
    assert b.mission.upload is None


def test_count_up_to_each_capacity_is_requested_beyond_it_no_space(bench):
    b = bench(autopilot="px4")
    caps = {MISSION: b.v.flavour.mission_capacity, FENCE: b.v.flavour.fence_capacity,
            RALLY: b.v.flavour.rally_capacity}
    for mtype, cap in caps.items():
        b.clear()
        b.count(cap + 1, mtype)
        assert ack_fields(b.one("MISSION_ACK")) == (*GCS, M.MAV_MISSION_NO_SPACE, mtype)
        assert b.mission.upload is None
        b.count(cap, mtype)
        r = b.one("MISSION_REQUEST_INT")
        assert (r.seq, r.mission_type) == (0, mtype)
        b.rx(M.MAVLink_mission_ack_message(1, 1, M.MAV_MISSION_OPERATION_CANCELLED, mtype))
    b.count(1, MISSION)  # after a NO_SPACE during an upload the upload is gone
    b.count(caps[MISSION] + 1, MISSION)
    b.take()
    assert b.mission.upload is None


def test_count_zero_clears_that_plan_and_is_accepted(bench):
    b = bench(autopilot="px4")
    b.upload(waypoints(b.v, 3))
    b.upload(fence_items(b.v), FENCE)
    b.clear()
    b.count(0, FENCE)
    assert ack_fields(b.one("MISSION_ACK")) == (*GCS, M.MAV_MISSION_ACCEPTED, FENCE)
    assert b.mission.plan(FENCE) == [] and len(b.mission.plan(MISSION)) == 3
    assert b.mission.upload is None and b.take() == []


def test_one_item_upload_is_requested_and_stored(bench):
    b = bench(autopilot="px4")
    b.clear()
    b.count(1)
    r = b.one("MISSION_REQUEST_INT")
    assert (r.target_system, r.target_component, r.seq, r.mission_type) == (*GCS, 0, MISSION)
    b.send_item(waypoints(b.v, 1)[0], 0)
    assert ack_fields(b.one("MISSION_ACK")) == (*GCS, M.MAV_MISSION_ACCEPTED, MISSION)
    assert len(b.mission.plan(MISSION)) == 1


def test_count_from_a_second_ground_station_during_an_upload_is_denied(bench):
    b = bench(autopilot="px4")
    b.count(3, MISSION)
    b.clear()
    b.count(2, FENCE, src=OTHER_GCS)
    assert ack_fields(b.one("MISSION_ACK")) == (*OTHER_GCS, M.MAV_MISSION_DENIED, FENCE)
    assert b.mission.upload.partner == GCS and b.mission.upload.count == 3
    b.clear()
    b.mission.wall_tick(b.mission.upload.deadline)  # the first upload goes on
    r = b.one("MISSION_REQUEST_INT")
    assert (r.target_system, r.target_component, r.seq) == (*GCS, 0)


def test_each_repeated_count_before_item_0_is_answered_and_counted(bench):
    b = bench(autopilot="px4")
    b.count(3)
    b.mission.upload.heard = 0.0
    b.clear()
    for _ in range(2):
        b.count(3)
    assert [r.seq for r in b.take("MISSION_REQUEST_INT")] == [0, 0]
    assert b.v.stats["mission_count_repeated"] == 2
    up = b.mission.upload
    assert up.heard > 0.0  # a repeat is a word from the ground
    b.mission.wall_tick(up.deadline)
    assert [r.seq for r in b.take("MISSION_REQUEST_INT")] == [0]  # retried, not cancelled


def test_a_different_count_before_item_0_restarts_the_upload(bench):
    b = bench(autopilot="px4")
    b.count(3)
    b.clear()
    b.count(2)
    assert [r.seq for r in b.take("MISSION_REQUEST_INT")] == [0]
    assert b.mission.upload.count == 2 and b.v.stats["mission_count_repeated"] == 0


def test_fence_upload_requests_carry_the_fence_type(bench):
    b = bench(autopilot="px4")
    fence = fence_items(b.v, 3)
    b.clear()
    b.count(3, FENCE)
    r = b.one("MISSION_REQUEST_INT")
    assert (r.target_system, r.target_component, r.seq, r.mission_type) == (*GCS, 0, FENCE)
    for seq in (0, 1):
        b.send_item(fence[seq], seq, FENCE)
        r = b.one("MISSION_REQUEST_INT")
        assert (r.seq, r.mission_type) == (seq + 1, FENCE)
    b.send_item(fence[2], 2, FENCE)
    assert ack_fields(b.one("MISSION_ACK")) == (*GCS, M.MAV_MISSION_ACCEPTED, FENCE)
    stored = b.mission.plan(FENCE)
    assert [(s.seq, s.mission_type, s.x) for s in stored] == [(i, FENCE, fence[i].x) for i in range(3)]
    assert b.mission.plan(MISSION) == []


# -- uploads: items ------------------------------------------------------------------------------------
def test_items_from_another_station_or_plan_type_are_not_part_of_the_upload(bench):
    b = bench(autopilot="px4")
    items = waypoints(b.v, 3)
    b.count(3)
    b.clear()
    b.send_item(items[0], 0, src=OTHER_GCS)
    b.send_item(items[0], 0, mtype=FENCE)
    assert b.take() == [] and b.mission.upload.items == []
    assert b.v.stats["mission_item_unexpected"] == 2
    b.send_item(items[0], 0)
    assert [r.seq for r in b.take("MISSION_REQUEST_INT")] == [1]


def test_an_item_outside_any_upload_is_unexpected(bench):
    b = bench(autopilot="px4")
    b.send_item(waypoints(b.v, 1)[0], 0)
    assert b.take() == [] and b.v.stats["mission_item_unexpected"] == 1
    assert b.v.stats["rx_handler_error"] == 0


def test_repeats_and_skips_are_each_counted(bench):
    b = bench(autopilot="px4")
    items = waypoints(b.v, 4)
    b.count(4)
    b.send_item(items[0], 0)
    b.send_item(items[1], 1)
    b.clear()
    for seq in (0, 1, 3, 3):
        b.send_item(items[seq], seq)
    assert [r.seq for r in b.take("MISSION_REQUEST_INT")] == [2, 2, 2, 2]
    assert (b.v.stats["mission_item_repeated"], b.v.stats["mission_item_out_of_sequence"]) == (2, 2)


def test_a_rejected_item_ends_the_upload_with_its_result(bench):
    b = bench(autopilot="px4")
    for n in range(2):
        items = waypoints(b.v, 3)
        items[1].x = 950_000_000
        ack = b.upload(items, src=OTHER_GCS)
        assert ack_fields(ack) == (*OTHER_GCS, M.MAV_MISSION_INVALID_PARAM5_X, MISSION)
        assert b.mission.upload is None
    assert b.v.stats["mission_item_rejected"] == 2
    fence = fence_items(b.v)
    fence[2].command = M.MAV_CMD_NAV_WAYPOINT
    assert ack_fields(b.upload(fence, FENCE)) == (*GCS, M.MAV_MISSION_UNSUPPORTED, FENCE)
    assert b.mission.plan(MISSION) == [] and b.mission.plan(FENCE) == []


def test_px4_validates_item_0_like_any_other(bench):
    b = bench(autopilot="px4")
    items = waypoints(b.v, 2)
    items[0].command = 31999
    assert b.upload(items).type == M.MAV_MISSION_UNSUPPORTED


# -- uploads: the end and after it -----------------------------------------------------------------------
def test_the_last_fence_item_again_is_acked_again_with_the_fence_type(bench):
    b = bench(autopilot="px4")
    fence = fence_items(b.v)
    assert b.upload(fence, FENCE).type == M.MAV_MISSION_ACCEPTED
    b.clear()
    b.send_item(fence[2], 2, FENCE)
    assert ack_fields(b.one("MISSION_ACK")) == (*GCS, M.MAV_MISSION_ACCEPTED, FENCE)
    b.send_item(fence[2], 2, MISSION)  # not the plan that was uploaded
    b.send_item(fence[1], 1, FENCE)  # not the last item
    assert b.take() == [] and b.v.stats["mission_item_unexpected"] == 2
    assert b.v.stats["mission_final_item_repeated"] == 1


def test_a_new_count_forgets_the_ended_upload(bench):
    b = bench(autopilot="px4")
    items = waypoints(b.v, 2)
    b.upload(items)
    b.count(3)
    b.rx(M.MAVLink_mission_ack_message(1, 1, M.MAV_MISSION_OPERATION_CANCELLED, MISSION))
    b.clear()
    b.send_item(items[1], 1)
    assert b.take() == [] and b.v.stats["mission_item_unexpected"] == 1
    assert b.v.stats["rx_handler_error"] == 0


def test_nack_upload_stores_nothing_and_nacks_the_last_item_again(bench):
    b = bench(autopilot="px4", mission_faults=MissionFaults(nack_upload=1))
    fence = fence_items(b.v)
    assert ack_fields(b.upload(fence, FENCE)) == (*GCS, M.MAV_MISSION_ERROR, FENCE)
    assert b.mission.plan(FENCE) == [] and b.v.stats["fault_nack_upload"] == 1
    b.send_item(fence[2], 2, FENCE)
    assert ack_fields(b.one("MISSION_ACK")) == (*GCS, M.MAV_MISSION_ERROR, FENCE)


def test_nack_final_resend_stores_the_plan_sends_no_ack_and_nacks_the_last_item_again(bench):
    b = bench(autopilot="px4", mission_faults=MissionFaults(nack_final_resend=1))
    items = waypoints(b.v, 3)
    assert b.upload(items) is None
    assert len(b.mission.plan(MISSION)) == 3 and b.v.stats["fault_nack_final_resend"] == 1
    b.send_item(items[2], 2)
    assert ack_fields(b.one("MISSION_ACK")) == (*GCS, M.MAV_MISSION_ERROR, MISSION)
    assert b.upload(items).type == M.MAV_MISSION_ACCEPTED  # once only


def test_drop_final_ack_always_never_acks_and_counts_every_drop(bench):
    b = bench(autopilot="px4", mission_faults=MissionFaults(drop_final_ack=ALWAYS))
    items = waypoints(b.v, 2)
    assert b.upload(items) is None
    assert len(b.mission.plan(MISSION)) == 2
    b.clear()
    for _ in range(2):
        b.send_item(items[1], 1)
    assert b.take() == []
    assert b.v.stats["fault_drop_final_ack"] == 3 and b.v.stats["mission_final_item_repeated"] == 2


def test_drop_final_ack_once_acks_the_last_item_again(bench):
    b = bench(autopilot="px4", mission_faults=MissionFaults(drop_final_ack=1))
    items = waypoints(b.v, 2)
    assert b.upload(items) is None
    b.send_item(items[1], 1)
    assert ack_fields(b.one("MISSION_ACK")) == (*GCS, M.MAV_MISSION_ACCEPTED, MISSION)
    assert b.v.stats["fault_drop_final_ack"] == 1


# -- upload faults -----------------------------------------------------------------------------------
def test_early_ack_accepts_instead_of_requesting_the_last_item(bench):
    b = bench(autopilot="px4", mission_faults=MissionFaults(early_ack=1))
    items = fence_items(b.v, 3)
    b.clear()
    b.count(3, FENCE)
    assert [r.seq for r in b.take("MISSION_REQUEST_INT")] == [0]
    b.send_item(items[0], 0, FENCE)
    assert [r.seq for r in b.take("MISSION_REQUEST_INT")] == [1]
    b.send_item(items[1], 1, FENCE)
    got = b.take()
    assert [m.get_type() for m in got] == ["MISSION_ACK"]
    assert ack_fields(got[0]) == (*GCS, M.MAV_MISSION_ACCEPTED, FENCE)
    assert b.mission.upload is None and b.mission.plan(FENCE) == []
    assert b.v.stats["fault_early_ack"] == 1
    assert b.upload(items, FENCE).type == M.MAV_MISSION_ACCEPTED and len(b.mission.plan(FENCE)) == 3


def test_early_ack_on_a_one_item_upload_comes_instead_of_the_first_request(bench):
    b = bench(autopilot="px4", mission_faults=MissionFaults(early_ack=1))
    b.clear()
    b.count(1)
    assert ack_fields(b.one("MISSION_ACK")) == (*GCS, M.MAV_MISSION_ACCEPTED, MISSION)
    assert b.take("MISSION_REQUEST_INT") == []


def test_wrong_request_asks_for_the_next_item_each_time_it_fires(bench):
    b = bench(autopilot="px4", mission_faults=MissionFaults(wrong_request_item0=2))
    b.clear()
    b.count(3)
    up = b.mission.upload
    b.mission.wall_tick(up.deadline)
    b.mission.wall_tick(up.deadline)
    assert [r.seq for r in b.take("MISSION_REQUEST_INT")] == [1, 1, 0]
    assert b.v.stats["fault_wrong_request_item0"] == 2


def test_wrong_request_of_item_1(bench):
    b = bench(autopilot="px4", mission_faults=MissionFaults(wrong_request_item1=1))
    items = waypoints(b.v, 3)
    b.clear()
    b.count(3)
    b.send_item(items[0], 0)
    assert [r.seq for r in b.take("MISSION_REQUEST_INT")] == [0, 2]


def test_nack_request_ends_the_upload_with_an_error(bench):
    b = bench(autopilot="px4", mission_faults=MissionFaults(nack_request_item1=1))
    items = rally_items(b.v) * 2
    b.clear()
    b.count(2, RALLY, src=OTHER_GCS)
    b.send_item(items[0], 0, RALLY, src=OTHER_GCS)
    got = b.take()
    assert [m.get_type() for m in got] == ["MISSION_REQUEST_INT", "MISSION_ACK"]
    assert ack_fields(got[1]) == (*OTHER_GCS, M.MAV_MISSION_ERROR, RALLY)
    assert b.mission.upload is None and b.v.stats["fault_nack_request_item1"] == 1


def test_no_request_item1_stays_silent_until_the_retry(bench):
    b = bench(autopilot="px4", mission_faults=MissionFaults(no_request_item1=1))
    items = waypoints(b.v, 2)
    b.count(2)
    b.clear()
    b.send_item(items[0], 0)
    assert b.take() == [] and b.v.stats["fault_no_request_item1"] == 1
    b.mission.wall_tick(b.mission.upload.deadline)
    assert [r.seq for r in b.take("MISSION_REQUEST_INT")] == [1]


def test_no_request_item0_ignores_the_count_and_keeps_no_upload(bench):
    b = bench(autopilot="px4", mission_faults=MissionFaults(no_request_item0=1))
    b.clear()
    b.count(2)
    assert b.take() == [] and b.mission.upload is None
    assert b.v.stats["fault_no_request_item0"] == 1
    b.mission.wall_tick(1e9)
    assert b.take() == []


# -- the upload's timers -----------------------------------------------------------------------------
def test_request_is_repeated_from_its_deadline_on_not_before(bench):
    b = bench(autopilot="px4")
    b.count(2)
    up = b.mission.upload
    b.clear()
    assert up.deadline >= up.heard + mission_service.ITEM_TIMEOUT_S
    b.mission.wall_tick(up.heard)
    b.mission.wall_tick(up.deadline - 0.01)
    assert b.take() == []
    due = up.deadline
    b.mission.wall_tick(due)
    assert [r.seq for r in b.take("MISSION_REQUEST_INT")] == [0]
    assert up.deadline >= due  # the next retry is due later
    b.mission.wall_tick(up.deadline)
    assert len(b.take("MISSION_REQUEST_INT")) == 1
    assert b.v.stats["mission_request_retry"] == 2 and b.v.stats["mission_upload_timeout"] == 0


def test_upload_is_cancelled_exactly_at_the_protocol_timeout(bench):
    b = bench(autopilot="px4")
    for n in range(2):
        b.count(2, RALLY, src=OTHER_GCS)
        up = b.mission.upload
        up.heard, up.deadline = 100.0, 0.0
        b.clear()
        b.mission.wall_tick(100.0 + mission_service.PROTOCOL_TIMEOUT_S - 0.5)
        assert [r.seq for r in b.take("MISSION_REQUEST_INT")] == [0]
        up.deadline = 0.0
        b.mission.wall_tick(100.0 + mission_service.PROTOCOL_TIMEOUT_S)
        assert ack_fields(b.one("MISSION_ACK")) == (*OTHER_GCS, M.MAV_MISSION_OPERATION_CANCELLED, RALLY)
        assert b.mission.upload is None
    assert b.v.stats["mission_upload_timeout"] == 2 and b.v.stats["mission_request_retry"] == 2
    b.mission.wall_tick(1e9)  # nothing left to time out
    assert b.take() == []


# -- the ground's MISSION_ACK -------------------------------------------------------------------------
def test_only_the_uploading_stations_cancel_of_that_plan_ends_the_upload(bench):
    b = bench(autopilot="px4")
    b.count(3, FENCE)
    cancel = M.MAV_MISSION_OPERATION_CANCELLED
    b.rx(M.MAVLink_mission_ack_message(1, 1, M.MAV_MISSION_ACCEPTED, FENCE))
    b.rx(M.MAVLink_mission_ack_message(1, 1, cancel, FENCE), OTHER_GCS)
    b.rx(M.MAVLink_mission_ack_message(1, 1, cancel, MISSION))
    assert b.mission.upload is not None and b.v.stats["mission_upload_cancelled"] == 0
    b.rx(M.MAVLink_mission_ack_message(1, 1, cancel, FENCE))
    assert b.mission.upload is None and b.v.stats["mission_upload_cancelled"] == 1
    assert b.v.stats["mission_ack_received"] == 4
    b.rx(M.MAVLink_mission_ack_message(1, 1, cancel, FENCE))  # no upload: nothing to cancel
    assert b.v.stats["mission_upload_cancelled"] == 1 and b.v.stats["rx_handler_error"] == 0
    b.count(2, RALLY)
    b.rx(M.MAVLink_mission_ack_message(1, 1, cancel, RALLY))
    assert b.v.stats["mission_upload_cancelled"] == 2
    b.clear()
    b.mission.wall_tick(1e9)
    assert b.take() == []


# -- downloads ------------------------------------------------------------------------------------------
def test_request_list_counts_each_plan_and_rejects_unknown_types(bench):
    b = bench(autopilot="px4")
    b.upload(waypoints(b.v, 3))
    b.upload(rally_items(b.v), RALLY)
    b.clear()
    for mtype, n in ((MISSION, 3), (FENCE, 0), (RALLY, 1)):
        b.rx(M.MAVLink_mission_request_list_message(1, 1, mtype), OTHER_GCS)
        c = b.one("MISSION_COUNT")
        assert (c.target_system, c.target_component, c.count, c.mission_type) == (*OTHER_GCS, n, mtype)
    b.rx(M.MAVLink_mission_request_list_message(1, 1, ALL))
    assert ack_fields(b.one("MISSION_ACK")) == (*GCS, M.MAV_MISSION_UNSUPPORTED, ALL)


def test_no_count_fault_ignores_the_request_list_as_often_as_asked(bench):
    b = bench(autopilot="px4", mission_faults=MissionFaults(no_count=2))
    b.clear()
    for _ in range(2):
        b.rx(M.MAVLink_mission_request_list_message(1, 1, MISSION))
    assert b.take() == [] and b.v.stats["fault_no_count"] == 2
    b.rx(M.MAVLink_mission_request_list_message(1, 1, MISSION))
    assert b.one("MISSION_COUNT").count == 0


def test_download_item_int_carries_every_field(bench):
    b = bench(autopilot="px4")
    items = waypoints(b.v, 3)
    it = items[1]
    it.frame, it.autocontinue = M.MAV_FRAME_GLOBAL_INT, 0
    it.param1, it.param2, it.param3, it.param4, it.z = 1.5, 2.5, 3.5, 4.5, 33.25
    b.upload(items)
    got = b.request(1, src=OTHER_GCS)
    assert [m.get_type() for m in got] == ["MISSION_ITEM_INT"]
    g = got[0]
    assert (g.target_system, g.target_component, g.seq, g.frame, g.command, g.current, g.autocontinue) == \
           (*OTHER_GCS, 1, M.MAV_FRAME_GLOBAL_INT, M.MAV_CMD_NAV_WAYPOINT, 0, 0)
    assert (g.param1, g.param2, g.param3, g.param4, g.x, g.y, g.z, g.mission_type) == \
           (1.5, 2.5, 3.5, 4.5, it.x, it.y, 33.25, MISSION)


def test_download_legacy_item_carries_every_field_in_degrees(bench):
    b = bench(autopilot="px4")
    items = waypoints(b.v, 3)
    it = items[2]
    it.x, it.y = 473977420, 85455940
    it.param1, it.param2, it.param3, it.param4, it.z = 1.5, 2.5, 3.5, 4.5, 33.25
    b.upload(items)
    got = b.request(2, legacy=True, src=OTHER_GCS)
    assert [m.get_type() for m in got] == ["MISSION_ITEM"]
    g = got[0]
    assert (g.target_system, g.target_component, g.seq, g.frame, g.command, g.current, g.autocontinue) == \
           (*OTHER_GCS, 2, M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, M.MAV_CMD_NAV_WAYPOINT, 0, 1)
    assert (g.param1, g.param2, g.param3, g.param4, g.z, g.mission_type) == (1.5, 2.5, 3.5, 4.5, 33.25, MISSION)
    assert g.x == pytest.approx(47.397742, abs=1e-12) and g.y == pytest.approx(8.545594, abs=1e-12)


def test_only_the_current_mission_item_is_marked_current(bench):
    b = bench(autopilot="px4")
    b.upload(waypoints(b.v, 3))
    b.upload(fence_items(b.v, 3), FENCE)
    b.mission.set_current(1)
    assert [b.request(s)[0].current for s in range(3)] == [0, 1, 0]
    assert [b.request(s, legacy=True)[0].current for s in range(3)] == [0, 1, 0]
    assert [b.request(s, FENCE)[0].current for s in range(3)] == [0, 0, 0]
    assert [b.request(s, FENCE)[0].mission_type for s in range(3)] == [FENCE] * 3
    assert [(m.get_type(), m.current, m.mission_type) for s in range(3) for m in b.request(s, FENCE, legacy=True)] \
           == [("MISSION_ITEM", 0, FENCE)] * 3


def test_download_request_bounds_first_last_and_one_past(bench):
    b = bench(autopilot="px4")
    b.upload(waypoints(b.v, 3))
    assert [m.seq for m in b.request(0)] == [0]
    assert [m.seq for m in b.request(2)] == [2]
    for seq, mtype in ((3, MISSION), (0, FENCE)):
        got = b.request(seq, mtype, src=OTHER_GCS)
        assert [ack_fields(m) for m in got] == [(*OTHER_GCS, M.MAV_MISSION_INVALID_SEQUENCE, mtype)]
    assert b.v.stats["mission_request_out_of_range"] == 2
    got = b.request(0, 9)
    assert [ack_fields(m) for m in got] == [(*GCS, M.MAV_MISSION_UNSUPPORTED, 9)]


def test_download_faults_nack_no_answer_and_wrong_item(bench):
    b = bench(autopilot="px4", mission_faults=MissionFaults(nack_item0=1, no_answer_item1=1, wrong_item0=ALWAYS))
    fence = fence_items(b.v, 3)
    b.upload(fence, FENCE)
    got = b.request(0, FENCE, src=OTHER_GCS)
    assert [ack_fields(m) for m in got] == [(*OTHER_GCS, M.MAV_MISSION_ERROR, FENCE)]
    assert b.request(1, FENCE) == []
    assert [m.seq for m in b.request(1, FENCE)] == [1]
    for _ in range(2):
        got = b.request(0, FENCE, src=OTHER_GCS)
        assert [(m.get_type(), m.seq, m.target_system) for m in got] == [("MISSION_ITEM_INT", 1, OTHER_GCS[0])]
        assert (got[0].x, got[0].y) == (fence[1].x, fence[1].y)  # item 1 itself, not item 0 renumbered
    assert (b.v.stats["fault_nack_item0"], b.v.stats["fault_no_answer_item1"], b.v.stats["fault_wrong_item0"]) == \
           (1, 1, 2)


def test_wrong_item_for_the_last_item_sends_it_numbered_one_past(bench):
    b = bench(autopilot="px4", mission_faults=MissionFaults(wrong_item1=1))
    items = waypoints(b.v, 2)
    b.upload(items)
    got = b.request(1)
    assert len(got) == 1
    g = got[0]
    assert (g.get_type(), g.seq, g.x, g.y) == ("MISSION_ITEM_INT", 2, items[1].x, items[1].y)
    assert b.mission.plan(MISSION)[1].seq == 1  # the stored item is left alone


# -- MISSION_CLEAR_ALL --------------------------------------------------------------------------------
def _three_plans(b):
    b.upload(waypoints(b.v, 3))
    b.upload(fence_items(b.v), FENCE)
    b.upload(rally_items(b.v), RALLY)


def test_clear_all_of_one_type_clears_only_that_plan(bench):
    b = bench(autopilot="px4")
    _three_plans(b)
    b.clear()
    b.rx(M.MAVLink_mission_clear_all_message(1, 1, FENCE), OTHER_GCS)
    assert ack_fields(b.one("MISSION_ACK")) == (*OTHER_GCS, M.MAV_MISSION_ACCEPTED, FENCE)
    assert [len(b.mission.plan(t)) for t in (MISSION, FENCE, RALLY)] == [3, 0, 1]
    b.rx(M.MAVLink_mission_clear_all_message(1, 1, MISSION))
    assert [len(b.mission.plan(t)) for t in (MISSION, FENCE, RALLY)] == [0, 0, 1]


def test_clear_all_of_type_all_clears_mission_fence_and_rally(bench):
    b = bench(autopilot="px4")
    _three_plans(b)
    b.clear()
    b.rx(M.MAVLink_mission_clear_all_message(1, 1, ALL))
    assert ack_fields(b.one("MISSION_ACK")) == (*GCS, M.MAV_MISSION_ACCEPTED, ALL)
    assert [b.mission.plan(t) for t in (MISSION, FENCE, RALLY)] == [[], [], []]


def test_clear_all_of_an_unknown_type_is_unsupported_and_clears_nothing(bench):
    b = bench(autopilot="px4")
    _three_plans(b)
    b.clear()
    b.rx(M.MAVLink_mission_clear_all_message(1, 1, 7))
    assert ack_fields(b.one("MISSION_ACK")) == (*GCS, M.MAV_MISSION_UNSUPPORTED, 7)
    assert [len(b.mission.plan(t)) for t in (MISSION, FENCE, RALLY)] == [3, 3, 1]


def test_ardupilot_clear_keeps_home_in_the_mission_only(bench):
    b = bench(autopilot="ardupilot")
    _three_plans(b)
    b.rx(M.MAVLink_mission_clear_all_message(1, 1, ALL))
    assert b.mission.plan(MISSION) == [b.mission._home_item()]
    assert b.mission.plan(FENCE) == [] and b.mission.plan(RALLY) == []
    _three_plans(b)
    b.rx(M.MAVLink_mission_clear_all_message(1, 1, FENCE))
    assert b.mission.plan(FENCE) == [] and len(b.mission.plan(MISSION)) == 3


def test_clearing_the_mission_restarts_the_navigator(bench):
    b = bench(autopilot="ardupilot")
    b.upload(waypoints(b.v, 4))
    b.mission.set_current(3)
    b.v.navigator.complete = True
    b.rx(M.MAVLink_mission_clear_all_message(1, 1, MISSION))
    assert (b.v.navigator.current, b.v.navigator.complete) == (0, False)
    assert b.request(0)[0].current == 1  # home is item 0, and current again


def test_clear_during_an_upload_ends_it(bench):
    b = bench(autopilot="px4")
    b.count(3)
    b.rx(M.MAVLink_mission_clear_all_message(1, 1, MISSION))
    assert b.mission.upload is None
    b.clear()
    b.mission.wall_tick(1e9)
    assert b.take() == []


def test_clear_all_of_type_all_via_the_ground(ground, make_vehicle):
    v = make_vehicle(autopilot="px4")
    fence = fence_items(v)
    assert upload(ground, v.sysid, waypoints(v, 3)).type == M.MAV_MISSION_ACCEPTED
    assert upload(ground, v.sysid, fence, FENCE).type == M.MAV_MISSION_ACCEPTED
    assert upload(ground, v.sysid, rally_items(v), RALLY).type == M.MAV_MISSION_ACCEPTED
    ground.drain()
    ground.mav.mission_clear_all_send(v.sysid, 1, ALL)
    ack = ground.wait("MISSION_ACK", dt=0.0)
    assert (ack.type, ack.mission_type, ack.target_system, ack.target_component) == \
           (M.MAV_MISSION_ACCEPTED, ALL, 255, 190)
    assert [download(ground, v.sysid, t) for t in (MISSION, FENCE, RALLY)] == [[], [], []]


# -- mission_rules: decoding ----------------------------------------------------------------------------
def _legacy(x, y, frame=M.MAV_FRAME_GLOBAL_RELATIVE_ALT, command=M.MAV_CMD_NAV_WAYPOINT):
    return M.MAVLink_mission_item_message(1, 1, 3, frame, command, 1, 1, 1.5, 2.5, 3.5, 4.5,
                                          x, y, 33.25, FENCE)


def test_decode_item_int_keeps_every_field():
    m = M.MAVLink_mission_item_int_message(1, 1, 3, M.MAV_FRAME_GLOBAL_INT, M.MAV_CMD_NAV_LOITER_TIME, 1, 0,
                                           1.5, 2.5, 3.5, 4.5, 473977420, 85455940, 33.25, FENCE)
    assert decode_item(m, RALLY) == MissionItem(3, M.MAV_FRAME_GLOBAL_INT, M.MAV_CMD_NAV_LOITER_TIME, 1, 0,
                                                1.5, 2.5, 3.5, 4.5, 473977420, 85455940, 33.25, RALLY)


def test_decode_legacy_item_converts_degrees_to_degE7():
    got = decode_item(_legacy(47.397742, -8.545594), RALLY)
    assert got == MissionItem(3, M.MAV_FRAME_GLOBAL_RELATIVE_ALT, M.MAV_CMD_NAV_WAYPOINT, 1, 1,
                              1.5, 2.5, 3.5, 4.5, 473977420, -85455940, 33.25, RALLY)


@pytest.mark.parametrize("x, y, want", [
    (NAN, 8.5, (SENTINEL, SENTINEL)),  # one unusable coordinate spoils both
    (47.5, NAN, (SENTINEL, SENTINEL)),
    (math.inf, 8.5, (SENTINEL, SENTINEL)),
    (1000.0, 8.5, (SENTINEL, 85000000)),
    (1000.5, -1000.5, (SENTINEL, SENTINEL)),
    (-999.5, 1000.0, (-9995000000, SENTINEL)),
    (5000.0, 8.5, (SENTINEL, 85000000)),
])
def test_decode_legacy_item_marks_unusable_lat_lon(x, y, want):
    got = decode_item(_legacy(x, y), MISSION)
    assert (got.x, got.y) == want


def test_decode_legacy_item_in_the_mission_frame_has_no_position():
    got = decode_item(_legacy(47.5, 8.5, frame=M.MAV_FRAME_MISSION), MISSION)
    assert (got.x, got.y, got.z, got.frame) == (0, 0, 33.25, M.MAV_FRAME_MISSION)


def test_legacy_upload_is_stored_in_degE7(bench):
    b = bench(autopilot="px4")
    b.count(1)
    b.rx(M.MAVLink_mission_item_message(1, 1, 0, M.MAV_FRAME_GLOBAL_RELATIVE_ALT, M.MAV_CMD_NAV_WAYPOINT,
                                        0, 1, 0, 0, 0, 0, 47.25, -8.5, 12.0, MISSION))
    assert b.one("MISSION_ACK").type == M.MAV_MISSION_ACCEPTED
    s = b.mission.plan(MISSION)[0]
    assert (s.x, s.y, s.z) == (472500000, -85000000, 12.0)


# -- mission_rules: validation ----------------------------------------------------------------------------
def _it(command=M.MAV_CMD_NAV_WAYPOINT, x=473977420, y=85455940, z=10.0, frame=M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
        seq=1, p=(0.0, 0.0, 0.0, 0.0)):
    return MissionItem(seq, frame, command, 0, 1, *p, x, y, z)


def test_item_0_is_accepted_unseen_only_for_the_ardupilot_mission():
    bad = _it(command=31999, seq=0)
    assert validate_item(bad, MISSION, True) == M.MAV_MISSION_ACCEPTED
    assert validate_item(bad, MISSION, False) == M.MAV_MISSION_UNSUPPORTED
    assert validate_item(_it(command=31999, seq=1), MISSION, True) == M.MAV_MISSION_UNSUPPORTED
    assert validate_item(_it(command=M.MAV_CMD_NAV_WAYPOINT, seq=0), FENCE, True) == M.MAV_MISSION_UNSUPPORTED


def test_each_plan_type_takes_its_own_commands_only():
    assert validate_item(_it(M.MAV_CMD_NAV_RALLY_POINT), RALLY, False) == M.MAV_MISSION_ACCEPTED
    assert validate_item(_it(M.MAV_CMD_NAV_RALLY_POINT), MISSION, False) == M.MAV_MISSION_UNSUPPORTED
    assert validate_item(_it(M.MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION), FENCE, False) == M.MAV_MISSION_ACCEPTED
    assert validate_item(_it(M.MAV_CMD_NAV_WAYPOINT), MISSION, False) == M.MAV_MISSION_ACCEPTED


def test_only_known_frames_are_accepted():
    assert validate_item(_it(frame=M.MAV_FRAME_LOCAL_NED), MISSION, False) == M.MAV_MISSION_UNSUPPORTED_FRAME
    assert validate_item(_it(frame=M.MAV_FRAME_MISSION, x=0, y=0), MISSION, False) == M.MAV_MISSION_ACCEPTED
    assert validate_item(_it(frame=M.MAV_FRAME_GLOBAL), MISSION, False) == M.MAV_MISSION_ACCEPTED


@pytest.mark.parametrize("field, value, want", [
    ("x", 900_000_000, M.MAV_MISSION_ACCEPTED), ("x", -900_000_000, M.MAV_MISSION_ACCEPTED),
    ("x", 900_000_001, M.MAV_MISSION_INVALID_PARAM5_X), ("x", -900_000_001, M.MAV_MISSION_INVALID_PARAM5_X),
    ("y", 1_800_000_000, M.MAV_MISSION_ACCEPTED), ("y", -1_800_000_000, M.MAV_MISSION_ACCEPTED),
    ("y", 1_800_000_001, M.MAV_MISSION_INVALID_PARAM6_Y), ("y", -1_800_000_001, M.MAV_MISSION_INVALID_PARAM6_Y),
    ("z", 100_000.0, M.MAV_MISSION_ACCEPTED), ("z", -100_000.0, M.MAV_MISSION_ACCEPTED),
    ("z", 100_000.5, M.MAV_MISSION_INVALID_PARAM7), ("z", -100_000.5, M.MAV_MISSION_INVALID_PARAM7),
    ("z", NAN, M.MAV_MISSION_INVALID_PARAM7), ("z", math.inf, M.MAV_MISSION_INVALID_PARAM7),
])
def test_position_bounds_of_a_global_positional_item(field, value, want):
    it = _it(**{field: value})
    assert validate_item(it, MISSION, False) == want


def test_position_is_checked_only_for_positional_items_in_a_global_frame():
    far = {"x": 950_000_000, "y": 1_900_000_000, "z": NAN}
    assert validate_item(_it(M.MAV_CMD_DO_CHANGE_SPEED, **far), MISSION, False) == M.MAV_MISSION_ACCEPTED
    assert validate_item(_it(frame=M.MAV_FRAME_MISSION, **far), MISSION, False) == M.MAV_MISSION_ACCEPTED
    assert validate_item(_it(frame=M.MAV_FRAME_GLOBAL, **far), MISSION, False) == M.MAV_MISSION_INVALID_PARAM5_X
    assert validate_item(_it(M.MAV_CMD_NAV_LAND, x=0, **{k: v for k, v in far.items() if k != "x"}),
                         MISSION, False) == M.MAV_MISSION_INVALID_PARAM6_Y


@pytest.mark.parametrize("i", range(4))
def test_an_infinite_param_is_rejected_by_its_number(i):
    p = [0.0] * 4
    p[i] = -math.inf
    assert validate_item(_it(p=tuple(p)), MISSION, False) == M.MAV_MISSION_INVALID_PARAM1 + i
    p[i] = NAN  # NaN: unset, fine
    assert validate_item(_it(p=tuple(p)), MISSION, False) == M.MAV_MISSION_ACCEPTED


def test_do_jump_needs_a_target():
    jump = {"command": M.MAV_CMD_DO_JUMP, "frame": M.MAV_FRAME_MISSION, "x": 0, "y": 0}
    assert validate_item(_it(p=(NAN, 2, 0, 0), **jump), MISSION, False) == M.MAV_MISSION_INVALID_PARAM1
    assert validate_item(_it(p=(1, 2, 0, 0), **jump), MISSION, False) == M.MAV_MISSION_ACCEPTED
    assert validate_item(_it(p=(NAN, 0, 0, 0)), MISSION, False) == M.MAV_MISSION_ACCEPTED


def test_a_region_of_interest_and_a_home_by_coordinates_are_positions_too():
    roi, home = M.MAV_CMD_DO_SET_ROI_LOCATION, M.MAV_CMD_DO_SET_HOME
    assert validate_item(_it(roi, x=910_000_000), MISSION, False) == M.MAV_MISSION_INVALID_PARAM5_X
    assert validate_item(_it(roi), MISSION, False) == M.MAV_MISSION_ACCEPTED
    assert validate_item(_it(home, y=1_810_000_000), MISSION, False) == M.MAV_MISSION_INVALID_PARAM6_Y
    here = _it(home, y=1_810_000_000, p=(1.0, 0.0, 0.0, 0.0))  # "home is here": no position
    assert validate_item(here, MISSION, False) == M.MAV_MISSION_ACCEPTED


def test_a_legacy_item_whose_degrees_do_not_fit_int32_is_refused_not_stored():
    """500 degrees is 5e9 degE7: it could never be sent back in a MISSION_ITEM_INT."""
    it = decode_item(_legacy(500.0, 8.5, command=M.MAV_CMD_DO_CHANGE_SPEED), MISSION)
    assert it.x == 5_000_000_000
    assert validate_item(it, MISSION, False) == M.MAV_MISSION_INVALID_PARAM5_X
    it = decode_item(_legacy(47.0, -600.0, command=M.MAV_CMD_DO_CHANGE_SPEED), MISSION)
    assert validate_item(it, MISSION, False) == M.MAV_MISSION_INVALID_PARAM6_Y


@pytest.mark.parametrize("x, y, want", [
    (2**31 - 1, 0, M.MAV_MISSION_ACCEPTED), (-2**31, 0, M.MAV_MISSION_ACCEPTED),
    (0, 2**31 - 1, M.MAV_MISSION_ACCEPTED), (0, -2**31, M.MAV_MISSION_ACCEPTED),
    (2**31, 0, M.MAV_MISSION_INVALID_PARAM5_X), (-2**31 - 1, 0, M.MAV_MISSION_INVALID_PARAM5_X),
    (0, 2**31, M.MAV_MISSION_INVALID_PARAM6_Y), (0, -2**31 - 1, M.MAV_MISSION_INVALID_PARAM6_Y),
])
def test_any_item_takes_exactly_the_int32_range_of_x_and_y(x, y, want):
    assert validate_item(_it(M.MAV_CMD_DO_CHANGE_SPEED, x=x, y=y), MISSION, False) == want
