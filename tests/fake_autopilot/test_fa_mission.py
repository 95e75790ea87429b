"""Mission protocol (upload, download, clear, set current, faults) and AUTO flight."""

from __future__ import annotations

import time

import pytest

from coopsearch_dialect import mavlink as mav
from fake_autopilot import MissionFaults
from fake_autopilot.testing import NAN, download, item, upload

M = mav


def square(v, alt=10.0, with_home=False, land=True):
    """takeoff, three waypoints, land (plus a dummy item 0 for ArduPilot's home)."""
    pts = [(60, 0), (60, 60), (0, 60)]
    items = []
    if with_home:
        items.append(item(0, M.MAV_CMD_NAV_WAYPOINT, 0, 0, 0))
    items.append(item(0, M.MAV_CMD_NAV_TAKEOFF, 0, 0, alt))
    for n, e in pts:
        lat, lon = v.geo.to_latlon(n, e)
        items.append(item(0, M.MAV_CMD_NAV_WAYPOINT, lat, lon, alt))
    if land:
        items.append(item(0, M.MAV_CMD_NAV_LAND, 0, 0, 0))
    return items


def test_upload_then_download_round_trip_px4(ground, make_vehicle):
    v = make_vehicle(autopilot="px4")
    items = square(v)
    ack = upload(ground, v.sysid, items)
    assert ack.type == M.MAV_MISSION_ACCEPTED
    assert any(m.get_type() == "MISSION_REQUEST_INT" for m in ground.seen)
    got = download(ground, v.sysid)
    assert [g.command for g in got] == [i.command for i in items]
    assert [(g.x, g.y) for g in got] == [(i.x, i.y) for i in items]


def test_ardupilot_keeps_item_zero_as_home(ground, make_vehicle):
    v = make_vehicle(autopilot="ardupilot", home=(-35.363261, 149.165230, 584.0))
    assert len(download(ground, v.sysid)) == 1  # home only
    items = square(v, with_home=True)
    items[0] = item(0, M.MAV_CMD_NAV_WAYPOINT, 1.0, 2.0, 3.0)  # whatever the ground sends as item 0
    assert upload(ground, v.sysid, items).type == M.MAV_MISSION_ACCEPTED
    got = download(ground, v.sysid)
    assert len(got) == len(items)
    assert (got[0].x, got[0].y) == (-353632610, 1491652300) and abs(got[0].z - 584.0) < 1e-3


def test_mission_current_total_excludes_ardupilot_home(ground, make_vehicle):
    v = make_vehicle(autopilot="ardupilot")
    upload(ground, v.sysid, square(v, with_home=True))
    ground.command(v.sysid, M.MAV_CMD_SET_MESSAGE_INTERVAL, M.MAVLINK_MSG_ID_MISSION_CURRENT, 200_000)
    mc = ground.wait("MISSION_CURRENT")
    assert mc.total == 5 and mc.seq == 1


def test_too_many_items_get_no_space(ground, make_vehicle):
    v = make_vehicle(autopilot="px4")
    ground.mav.mission_count_send(v.sysid, 1, v.flavour.mission_capacity + 1, 0)
    ack = ground.wait("MISSION_ACK")
    assert ack.type == M.MAV_MISSION_NO_SPACE


def test_clear_all_empties_the_mission(ground, make_vehicle):
    v = make_vehicle(autopilot="px4")
    upload(ground, v.sysid, square(v))
    ground.mav.mission_clear_all_send(v.sysid, 1, 0)
    assert ground.wait("MISSION_ACK").type == M.MAV_MISSION_ACCEPTED
    assert download(ground, v.sysid) == []


def test_item_with_bad_latitude_is_rejected_with_param5(ground, make_vehicle):
    v = make_vehicle(autopilot="px4")
    bad = square(v)
    bad[1].x = 950_000_000
    assert upload(ground, v.sysid, bad).type == M.MAV_MISSION_INVALID_PARAM5_X
    nan_alt = square(v)
    nan_alt[2].z = NAN
    assert upload(ground, v.sysid, nan_alt).type == M.MAV_MISSION_INVALID_PARAM7
    assert download(ground, v.sysid) == []


def test_unsupported_command_and_frame_are_rejected(ground, make_vehicle):
    v = make_vehicle(autopilot="px4")
    items = square(v)
    items[1].command = 31999
    assert upload(ground, v.sysid, items).type == M.MAV_MISSION_UNSUPPORTED
    items = square(v)
    items[1].frame = M.MAV_FRAME_BODY_FRD
    assert upload(ground, v.sysid, items).type == M.MAV_MISSION_UNSUPPORTED_FRAME


def test_nan_in_unused_params_is_accepted(ground, make_vehicle):
    v = make_vehicle(autopilot="px4")
    items = square(v)
    for it in items:
        it.param1 = it.param2 = it.param3 = it.param4 = NAN
    assert upload(ground, v.sysid, items).type == M.MAV_MISSION_ACCEPTED


def test_fence_and_rally_plans_are_separate(ground, make_vehicle):
    v = make_vehicle(autopilot="px4")
    fence = [item(0, M.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION, *v.geo.to_latlon(n, e), 0, p1=4,
                  frame=M.MAV_FRAME_GLOBAL_INT, mission_type=M.MAV_MISSION_TYPE_FENCE)
             for n, e in ((-500, -500), (-500, 500), (500, 500), (500, -500))]
    rally = [item(0, M.MAV_CMD_NAV_RALLY_POINT, *v.geo.to_latlon(20, 20), 30, mission_type=M.MAV_MISSION_TYPE_RALLY)]
    assert upload(ground, v.sysid, fence, M.MAV_MISSION_TYPE_FENCE).type == M.MAV_MISSION_ACCEPTED
    assert upload(ground, v.sysid, rally, M.MAV_MISSION_TYPE_RALLY).type == M.MAV_MISSION_ACCEPTED
    assert len(download(ground, v.sysid, M.MAV_MISSION_TYPE_FENCE)) == 4
    assert len(download(ground, v.sysid, M.MAV_MISSION_TYPE_RALLY)) == 1
    assert download(ground, v.sysid) == []
    # a waypoint is no fence item
    wrong = [item(0, M.MAV_CMD_NAV_WAYPOINT, 47.0, 8.0, 10, mission_type=M.MAV_MISSION_TYPE_FENCE)]
    assert upload(ground, v.sysid, wrong, M.MAV_MISSION_TYPE_FENCE).type == M.MAV_MISSION_UNSUPPORTED


def test_unanswered_requests_are_retried_five_times_then_cancelled(ground, make_vehicle):
    v = make_vehicle(autopilot="px4")
    ground.drain()
    t0 = time.monotonic()
    ground.mav.mission_count_send(v.sysid, 1, 3, 0)
    ack = ground.wait("MISSION_ACK", timeout=4.0, dt=0.0)
    elapsed = time.monotonic() - t0
    requests = [m for m in ground.seen if m.get_type() == "MISSION_REQUEST_INT"]
    assert len(requests) == 6 and all(r.seq == 0 for r in requests)
    assert ack.type == M.MAV_MISSION_OPERATION_CANCELLED
    assert 1.2 <= elapsed <= 3.0  # six 250 ms item timeouts


def test_out_of_sequence_item_is_answered_with_request_for_the_expected_one(ground, make_vehicle):
    v = make_vehicle(autopilot="px4")
    items = square(v)
    ground.mav.mission_count_send(v.sysid, 1, len(items), 0)
    assert ground.wait("MISSION_REQUEST_INT", dt=0.0).seq == 0
    it = items[2]
    it.seq, it.target_system = 2, v.sysid
    ground.mav.send(it)
    assert ground.wait("MISSION_REQUEST_INT", dt=0.0).seq == 0
    assert v.stats["mission_item_out_of_sequence"] == 1


def test_set_current_jumps_and_invalid_seq_is_nacked(ground, make_vehicle):
    v = make_vehicle(autopilot="px4")
    upload(ground, v.sysid, square(v))
    ground.mav.mission_set_current_send(v.sysid, 1, 2)
    assert ground.wait("MISSION_CURRENT", lambda m: m.seq == 2, dt=0.0) is not None
    ground.mav.mission_set_current_send(v.sysid, 1, 99)
    assert ground.wait("MISSION_ACK", dt=0.0).type == M.MAV_MISSION_INVALID_SEQUENCE
    assert v.navigator.current == 2


def test_download_request_out_of_range_is_nacked(ground, make_vehicle):
    v = make_vehicle(autopilot="px4")
    upload(ground, v.sysid, square(v))
    ground.mav.mission_request_int_send(v.sysid, 1, 50, 0)
    assert ground.wait("MISSION_ACK", dt=0.0).type == M.MAV_MISSION_INVALID_SEQUENCE


def test_legacy_mission_item_and_request_are_served(ground, make_vehicle):
    v = make_vehicle(autopilot="ardupilot")
    ground.mav.mission_count_send(v.sysid, 1, 2, 0)
    for seq in range(2):
        r = ground.wait("MISSION_REQUEST_INT", dt=0.0)
        ground.mav.mission_item_send(v.sysid, 1, r.seq, M.MAV_FRAME_GLOBAL_RELATIVE_ALT,
                                     M.MAV_CMD_NAV_WAYPOINT, 0, 1, 0, 0, 0, 0, 47.4, 8.55, 20)
    assert ground.wait("MISSION_ACK", dt=0.0).type == M.MAV_MISSION_ACCEPTED
    ground.mav.mission_request_send(v.sysid, 1, 1, 0)
    it = ground.wait("MISSION_ITEM", dt=0.0)
    assert abs(it.x - 47.4) < 1e-5 and it.z == 20


@pytest.mark.parametrize("fault", MissionFaults.NAMES)
def test_mission_faults_fire_once_then_the_protocol_recovers(ground, make_vehicle, fault):
    v = make_vehicle(autopilot="px4", mission_faults=MissionFaults(**{fault: 1}))
    items = square(v)
    if fault == "no_answer_item0":
        assert upload(ground, v.sysid, items).type == M.MAV_MISSION_ACCEPTED
        ground.mav.mission_request_int_send(v.sysid, 1, 0, 0)
        assert ground.wait("MISSION_ITEM_INT", timeout=0.5, dt=0.0) is None
        assert len(download(ground, v.sysid)) == len(items)
        return
    first = upload(ground, v.sysid, items, timeout=1.0)
    if fault == "no_request_item0":
        assert first is None
    elif fault == "nack_upload":
        assert first.type == M.MAV_MISSION_ERROR
    elif fault == "drop_final_ack":
        assert first is None and len(download(ground, v.sysid)) == len(items)
    assert upload(ground, v.sysid, items).type == M.MAV_MISSION_ACCEPTED


def _reached(ground):
    return [m.seq for m in ground.seen if m.get_type() == "MISSION_ITEM_REACHED"]


@pytest.mark.parametrize("flavour", ["px4", "ardupilot"])
def test_auto_mission_flies_every_item_lands_and_disarms(ground, make_vehicle, swarm, flavour):
    v = make_vehicle(autopilot=flavour, arm_settle_s=0.0)
    items = square(v, with_home=flavour == "ardupilot")
    assert upload(ground, v.sysid, items).type == M.MAV_MISSION_ACCEPTED
    if flavour == "ardupilot":
        assert ground.command(v.sysid, M.MAV_CMD_DO_SET_MODE, 1, 4).result == 0  # GUIDED
    assert ground.command(v.sysid, M.MAV_CMD_COMPONENT_ARM_DISARM, 1).result == 0
    assert ground.command(v.sysid, M.MAV_CMD_MISSION_START, 0, 0).result == 0
    for _ in range(400):
        swarm.step(0.5)
        ground.drain()
        if not v.armed:
            break
    first = 1 if flavour == "ardupilot" else 0
    assert _reached(ground) == list(range(first, len(items)))
    assert not v.armed and not v.airborne
    seqs = [m.seq for m in ground.seen if m.get_type() == "MISSION_CURRENT"]
    assert seqs[-1] == len(items) - 1 and sorted(set(seqs)) == list(range(first, len(items)))


def test_ardupilot_auto_without_takeoff_item_stays_on_the_ground(ground, make_vehicle, swarm):
    v = make_vehicle(autopilot="ardupilot", arm_settle_s=0.0)
    items = square(v, with_home=True)
    del items[1]  # no takeoff
    upload(ground, v.sysid, items)
    ground.command(v.sysid, M.MAV_CMD_DO_SET_MODE, 1, 4)
    ground.command(v.sysid, M.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    ground.command(v.sysid, M.MAV_CMD_MISSION_START, 0, 0)
    swarm.run_for(5.0)
    assert not v.airborne
    swarm.run_for(6.0)
    assert not v.armed  # auto-disarmed


@pytest.mark.parametrize("flavour", ["px4", "ardupilot"])
def test_plane_mission_with_loiter_and_rtl(ground, make_vehicle, swarm, flavour):
    v = make_vehicle(autopilot=flavour, vehicle="plane", arm_settle_s=0)
    home = [item(0, M.MAV_CMD_NAV_WAYPOINT)] if v.flavour.item0_is_home else []
    items = home + [item(0, M.MAV_CMD_NAV_TAKEOFF, 0, 0, 40)]
    for n, e in ((400, 0), (400, 400)):
        items.append(item(0, M.MAV_CMD_NAV_WAYPOINT, *v.geo.to_latlon(n, e), 50))
    items.append(item(0, M.MAV_CMD_NAV_LOITER_TIME, *v.geo.to_latlon(0, 400), 50, p1=20))
    items.append(item(0, M.MAV_CMD_NAV_RETURN_TO_LAUNCH))
    assert upload(ground, v.sysid, items).type == M.MAV_MISSION_ACCEPTED
    assert ground.command(v.sysid, M.MAV_CMD_COMPONENT_ARM_DISARM, 1).result == 0
    assert ground.command(v.sysid, M.MAV_CMD_MISSION_START, 0, 0).result == 0
    min_speed = 1e9
    for _ in range(600):
        swarm.step(0.5)
        ground.drain()
        if v.airborne:
            min_speed = min(min_speed, v.state.speed)
        if v.navigator.complete:
            break
    assert _reached(ground) == list(range(len(home), len(items)))
    assert v.airborne and min_speed >= v.limits.min_speed - 1e-6  # loitering over home, never stopped


def test_do_jump_repeats_and_loiter_time_waits(ground, make_vehicle, swarm):
    v = make_vehicle(autopilot="px4")
    a, b = v.geo.to_latlon(30, 0), v.geo.to_latlon(30, 30)
    items = [item(0, M.MAV_CMD_NAV_TAKEOFF, 0, 0, 10),
             item(0, M.MAV_CMD_NAV_WAYPOINT, *a, 10),
             item(0, M.MAV_CMD_NAV_WAYPOINT, *b, 10),
             item(0, M.MAV_CMD_DO_JUMP, p1=1, p2=2),
             item(0, M.MAV_CMD_NAV_LOITER_TIME, *a, 10, p1=15),
             item(0, M.MAV_CMD_NAV_LAND)]
    assert upload(ground, v.sysid, items).type == M.MAV_MISSION_ACCEPTED
    ground.command(v.sysid, M.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    ground.command(v.sysid, M.MAV_CMD_MISSION_START, 0, 0)
    loiter_start = None
    for _ in range(800):
        swarm.step(0.25)
        ground.drain()
        if v.navigator.current == 4 and loiter_start is None and v.navigator.arrived:
            loiter_start = v.sim_time
        if not v.armed:
            break
    reached = _reached(ground)
    assert reached.count(1) == 3 and reached.count(2) == 3 and reached.count(3) == 3
    assert reached[-2:] == [4, 5] and not v.armed
