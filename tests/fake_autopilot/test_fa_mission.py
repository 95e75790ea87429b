"""Mission protocol (upload, download, clear, set current, faults) and AUTO flight."""

from __future__ import annotations

import time

import pytest

from coopsearch_dialect import mavlink as mav
from fake_autopilot import MissionFaults, VehicleConfig
from fake_autopilot.cli import build_parser, configs_from_args
from fake_autopilot.services import mission as mission_service
from fake_autopilot.services.mission_faults import ALWAYS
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


def test_unanswered_requests_are_repeated_every_250_ms_until_the_ground_is_silent_then_cancelled(
        ground, make_vehicle, monkeypatch):
    monkeypatch.setattr(mission_service, "PROTOCOL_TIMEOUT_S", 1.5)  # PX4: 5 s; shorter to keep this quick
    v = make_vehicle(autopilot="px4")
    ground.drain()
    t0 = time.monotonic()
    ground.mav.mission_count_send(v.sysid, 1, 3, 0)
    ack = ground.wait("MISSION_ACK", timeout=4.0, dt=0.0)
    elapsed = time.monotonic() - t0
    requests = [m for m in ground.seen if m.get_type() == "MISSION_REQUEST_INT"]
    assert len(requests) == 6 and all(r.seq == 0 for r in requests)
    assert ack.type == M.MAV_MISSION_OPERATION_CANCELLED
    assert 1.4 <= elapsed <= 3.0  # 1.5 s without a word from the ground


def _start_upload(ground, v, items, upto):
    """Send MISSION_COUNT and items 0..upto-1 as requested; returns the next request."""
    ground.drain()
    ground.mav.mission_count_send(v.sysid, 1, len(items), 0)
    for seq in range(upto + 1):
        r = ground.wait("MISSION_REQUEST_INT", dt=0.0)
        assert r.seq == seq
        if seq < upto:
            _send_item(ground, v, items, seq)
    return r


def _send_item(ground, v, items, seq):
    it = items[seq]
    it.seq, it.target_system = seq, v.sysid
    ground.mav.send(it)


def test_repeated_final_item_is_acknowledged_again(ground, make_vehicle):
    v = make_vehicle(autopilot="px4")
    items = square(v)
    assert upload(ground, v.sysid, items).type == M.MAV_MISSION_ACCEPTED
    for _ in range(2):  # the ground did not hear the ack: it sends the last item again
        _send_item(ground, v, items, len(items) - 1)
        assert ground.wait("MISSION_ACK", dt=0.0).type == M.MAV_MISSION_ACCEPTED
    assert v.stats["mission_final_item_repeated"] == 2 and v.stats["missions_stored"] == 1
    _send_item(ground, v, items, 1)  # not the last item: nothing to answer
    assert ground.wait("MISSION_ACK", timeout=0.3, dt=0.0) is None
    assert v.stats["mission_item_unexpected"] == 1


def test_repeated_earlier_item_is_answered_with_the_request_for_the_item_due(ground, make_vehicle):
    v = make_vehicle(autopilot="px4")
    items = square(v)
    _start_upload(ground, v, items, 3)
    _send_item(ground, v, items, 1)
    assert ground.wait("MISSION_REQUEST_INT", dt=0.0).seq == 3
    assert v.stats["mission_item_repeated"] == 1 and v.stats["mission_item_out_of_sequence"] == 0


def test_repeated_count_before_item_0_is_answered_with_the_request_again(ground, make_vehicle):
    v = make_vehicle(autopilot="px4")
    items = square(v)
    _start_upload(ground, v, items, 0)
    ground.mav.mission_count_send(v.sysid, 1, len(items), 0)
    assert ground.wait("MISSION_REQUEST_INT", dt=0.0).seq == 0
    assert v.stats["mission_count_repeated"] == 1


def test_cancel_from_the_ground_ends_the_upload(ground, make_vehicle):
    v = make_vehicle(autopilot="px4")
    _start_upload(ground, v, square(v), 2)
    ground.mav.mission_ack_send(v.sysid, 1, M.MAV_MISSION_OPERATION_CANCELLED, 0)
    assert ground.wait("MISSION_REQUEST_INT", timeout=0.6, dt=0.0) is None
    assert v.mission.upload is None and v.stats["mission_upload_cancelled"] == 1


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


@pytest.mark.parametrize("fault", ["no_answer_item0", "no_request_item0", "nack_upload", "drop_final_ack"])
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


@pytest.mark.parametrize("times", [2, ALWAYS])
def test_a_fault_fires_as_often_as_asked(ground, make_vehicle, times):
    v = make_vehicle(autopilot="px4", mission_faults=MissionFaults(nack_upload=times))
    results = [upload(ground, v.sysid, square(v)).type for _ in range(3)]
    bad = M.MAV_MISSION_ERROR
    assert results == ([bad, bad, M.MAV_MISSION_ACCEPTED] if times == 2 else [bad] * 3)
    assert v.stats["fault_nack_upload"] == (2 if times == 2 else 3)


def test_fault_words_name_once_a_count_or_always():
    f = MissionFaults.parse(["drop-final-ack", "drop_final_ack", "no-count:3", "nack-item1:always"])
    assert (f.drop_final_ack, f.no_count, f.nack_item1) == (2, 3, ALWAYS)
    assert f.active() == ["drop_final_ack", "no_count", "nack_item1"]
    assert [f.take("nack_item1") for _ in range(3)] == [True] * 3 and f.nack_item1 == ALWAYS
    for bad, words in (("explode", "unknown mission fault"), ("no-count:0", "count >= 1 or 'always'"),
                       ("no-count:often", "count >= 1 or 'always'")):
        with pytest.raises(ValueError, match=words):
            MissionFaults.parse([bad])
    with pytest.raises(ValueError, match="mission fault no_count"):
        VehicleConfig(mission_faults=MissionFaults(no_count=-5)).validate()


def test_the_command_line_gives_each_vehicle_its_own_faults():
    parser = build_parser()
    args = parser.parse_args(["--count", "2", "--mission-fault", "drop-final-ack:always",
                              "--mission-fault", "no-count", "--mission-fault", "no-count"])
    a, b = (c.mission_faults for c in configs_from_args(args, parser))
    assert a == b == MissionFaults(drop_final_ack=ALWAYS, no_count=2) and a is not b
    assert "NAME:always" in parser.format_help() and "early-ack" in parser.format_help()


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
