"""The link's rules at their edges: the liveness policy's boundaries, a command that waits
through a silence, the messages a transaction sends field by field, and the names of
values no enum holds. Fake clock, no sockets, nothing waited for."""

import pytest
from ground_fakes import FakeClock, RecordingLink, command_ack, fake_link, heartbeat

from coopsearch_dialect import mavlink as M
from mission_ctrl.link.command import CommandTx, command_name, result_name
from mission_ctrl.link.liveness import LivenessPolicy, Loss, LossReason
from mission_ctrl.link.mission import DownloadTx, UploadTx, mission_result_name

RTL = M.MAV_CMD_NAV_RETURN_TO_LAUNCH
FENCE = M.MAV_MISSION_TYPE_FENCE
POLICY = LivenessPolicy(heartbeat_timeout=3.0, progress_timeout=60.0, silence_grace=6.0)


# -- the liveness policy ----------------------------------------------------------------------
def test_silence_is_a_loss_only_past_the_heartbeat_timeout_and_is_dated_now():
    assert POLICY.silence(10.0, 13.0) is None
    loss = POLICY.silence(10.0, 13.5)
    assert loss == Loss(LossReason.SILENT, 13.5, "silent for 3 s")


def test_a_silence_outlasts_the_grace_only_past_it():
    silent = POLICY.silence(10.0, 13.5)  # declared at 13.5, so silent since 10.5
    assert POLICY.silent_too_long(silent, 16.5) is None  # 6 s exactly
    assert POLICY.silent_too_long(silent, 16.75) == Loss(LossReason.SILENT, 16.75, "silent for 6 s")


def test_only_a_silence_can_outlast_the_grace():
    assert POLICY.silent_too_long(None, 1e9) is None
    assert POLICY.silent_too_long(POLICY.terminated(1.0), 1e9) is None
    stuck = POLICY.no_progress(0.0, 61.0, "no scan of step 2")
    assert POLICY.silent_too_long(stuck, 1e9) is None


def test_gone_for_a_lockstep_search_is_a_termination_at_once_and_a_silence_after_the_grace():
    terminated = POLICY.terminated(5.0)
    assert POLICY.gone(terminated, 5.0) is terminated
    assert POLICY.gone(None, 1e9) is None
    silent = POLICY.silence(0.0, 3.5)
    assert POLICY.gone(silent, 6.5) is None  # an outage, waited out
    assert POLICY.gone(silent, 7.0).reason is LossReason.SILENT


def test_only_a_silence_recovers():
    assert POLICY.recovers(POLICY.silence(0.0, 4.0))
    assert not POLICY.recovers(POLICY.terminated(0.0))
    assert not POLICY.recovers(POLICY.no_progress(0.0, 61.0, "x"))


def test_no_progress_is_a_loss_only_past_the_progress_timeout_and_names_what_was_awaited():
    assert POLICY.no_progress(100.0, 160.0, "no scan of step 7") is None
    loss = POLICY.no_progress(100.0, 160.5, "no scan of step 7")
    assert loss == Loss(LossReason.NO_PROGRESS, 160.5, "no scan of step 7 within 60 s")
    assert str(loss) == "no scan of step 7 within 60 s"


# -- commands -----------------------------------------------------------------------------------
def hear(link, fake, *msgs):
    fake.inbox += list(msgs)
    return link.pump(0.0)


def test_a_command_through_silence_is_resent_while_the_vehicle_is_silent_and_succeeds_when_it_is_back():
    clock = FakeClock(100.0)
    with fake_link(clock=clock) as (link, fake):
        hear(link, fake, heartbeat(1))
        tx = link.start(CommandTx(1, RTL, timeout=0.5, retries=100, through_silence=True))
        for _ in range(8):  # 4 s in steps of the ack timeout
            link.pump(0.5)
        assert link.vehicles[1].loss.reason is LossReason.SILENT
        during = len(fake.sent_of("COMMAND_LONG", 1))
        for _ in range(4):
            link.pump(0.5)
        assert not tx.done and len(fake.sent_of("COMMAND_LONG", 1)) == during + 4
        hear(link, fake, heartbeat(1), command_ack(1, RTL))
        assert tx.ok


def test_a_command_through_silence_still_fails_for_a_terminated_vehicle():
    with fake_link() as (link, fake):
        hear(link, fake, heartbeat(1, status=M.MAV_STATE_FLIGHT_TERMINATION))
        tx = link.start(CommandTx(1, RTL, through_silence=True))
        link.pump(0.0)
        assert tx.error == "MAV_CMD_NAV_RETURN_TO_LAUNCH: vehicle lost (flight termination)"


def test_a_command_goes_to_the_autopilot_with_unused_params_zero_and_its_confirmation_capped_at_255():
    clock = FakeClock(100.0)
    with fake_link(clock=clock) as (link, fake):
        link.start(CommandTx(1, RTL, params=(1.0, 2.0), timeout=0.01, retries=300))
        for _ in range(300):
            link.pump(0.02)
        sent = fake.sent_of("COMMAND_LONG", 1)
        assert len(sent) == 301
        first = sent[0]
        assert first.target_system == 1 and first.target_component == M.MAV_COMP_ID_AUTOPILOT1
        assert (first.param1, first.param2) == (1.0, 2.0)
        params = [first.param3, first.param4, first.param5, first.param6, first.param7]
        assert params == [0.0] * 5  # reserved: 0 (a NaN aborts real ArduPilot SITL)
        assert [m.confirmation for m in sent[254:258]] == [254, 255, 255, 255]
        for m in sent[-3:]:  # still packs: confirmation is a uint8
            m.pack(M.MAVLink(None, srcSystem=255))


def test_values_no_enum_holds_are_named_by_number():
    assert result_name(M.MAV_RESULT_DENIED) == "MAV_RESULT_DENIED"
    assert result_name(250) == "MAV_RESULT 250"
    assert command_name(RTL) == "MAV_CMD_NAV_RETURN_TO_LAUNCH"
    assert command_name(64999) == "MAV_CMD 64999"
    assert mission_result_name(M.MAV_MISSION_NO_SPACE) == "MAV_MISSION_NO_SPACE"
    assert mission_result_name(200) == "MAV_MISSION_RESULT 200"


# -- mission transactions -----------------------------------------------------------------------
def _fence_items(n: int = 3) -> list:
    return [M.MAVLink_mission_item_int_message(
        0, 0, i, M.MAV_FRAME_GLOBAL, M.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION, 0, 0, n, 0, 0, 0,
        473977420 + 1000 * i, 85455940, 0.0, FENCE) for i in range(n)]


def test_a_refusal_of_ours_cancels_the_transfer_of_its_own_mission_type_on_its_vehicle():
    link, tx = RecordingLink(), UploadTx(7, _fence_items(), mission_type=FENCE)
    tx.attach(link, 0.0)
    tx.handle(M.MAVLink_mission_request_int_message(255, 190, 2, FENCE), 0.1)  # a jump
    assert tx.done and not tx.ok
    ack = link.sent[-1]
    assert ack.get_type() == "MISSION_ACK"
    assert (ack.target_system, ack.target_component) == (7, M.MAV_COMP_ID_AUTOPILOT1)
    assert (ack.type, ack.mission_type) == (M.MAV_MISSION_OPERATION_CANCELLED, FENCE)


def test_a_refusal_by_the_vehicle_is_not_answered_with_a_cancel():
    link, tx = RecordingLink(), UploadTx(7, _fence_items(), mission_type=FENCE)
    tx.attach(link, 0.0)
    tx.handle(M.MAVLink_mission_request_int_message(255, 190, 0, FENCE), 0.1)
    before = len(link.sent)
    tx.handle(M.MAVLink_mission_ack_message(255, 190, M.MAV_MISSION_NO_SPACE, FENCE), 0.2)
    assert tx.done and tx.result == M.MAV_MISSION_NO_SPACE
    assert len(link.sent) == before  # the vehicle ended it: nothing to cancel


def test_a_finished_download_is_acknowledged_to_its_vehicle_for_its_mission_type():
    link, tx = RecordingLink(), DownloadTx(7, mission_type=FENCE)
    tx.attach(link, 0.0)
    tx.handle(M.MAVLink_mission_count_message(255, 190, 2, FENCE), 0.1)
    for item in _fence_items(2):
        tx.handle(item, 0.2)
    assert tx.ok and len(tx.result) == 2
    ack = link.sent[-1]
    assert ack.get_type() == "MISSION_ACK"
    assert (ack.target_system, ack.target_component) == (7, M.MAV_COMP_ID_AUTOPILOT1)
    assert (ack.type, ack.mission_type) == (M.MAV_MISSION_ACCEPTED, FENCE)


def test_a_download_answer_of_another_mission_type_is_not_ours():
    link, tx = RecordingLink(), DownloadTx(7, mission_type=FENCE)
    tx.attach(link, 0.0)
    tx.handle(M.MAVLink_mission_count_message(255, 190, 2, M.MAV_MISSION_TYPE_MISSION), 0.1)
    assert tx.count is None and not tx.done


def _request(seq: int, mtype: int = FENCE, kind: str = "int"):
    make = M.MAVLink_mission_request_int_message if kind == "int" else M.MAVLink_mission_request_message
    return make(255, 190, seq, mtype)


def test_a_fence_upload_and_download_carry_the_fence_type_and_the_given_component_throughout():
    items = _fence_items(3)
    link, up = RecordingLink(), UploadTx(7, items, mission_type=FENCE, compid=M.MAV_COMP_ID_MISSIONPLANNER)
    up.attach(link, 0.0)
    up.handle(_request(0, M.MAV_MISSION_TYPE_MISSION), 0.05)  # another type's: not ours
    assert [m.get_type() for m in link.sent] == ["MISSION_COUNT"]
    for seq in range(3):
        up.handle(_request(seq), 0.1 * (seq + 1))
    up.handle(M.MAVLink_mission_ack_message(255, 190, M.MAV_MISSION_ACCEPTED, FENCE), 0.5)
    assert up.ok
    down_link, down = RecordingLink(), DownloadTx(7, mission_type=FENCE, compid=M.MAV_COMP_ID_MISSIONPLANNER)
    down.attach(down_link, 0.0)
    down.handle(M.MAVLink_mission_count_message(255, 190, 3, FENCE), 0.1)
    for it in items:
        down.handle(it, 0.2)
    assert down.ok and [m.seq for m in down.result] == [0, 1, 2]
    for m in link.sent + down_link.sent:
        assert m.mission_type == FENCE, m.get_type()
        assert (m.target_system, m.target_component) == (7, M.MAV_COMP_ID_MISSIONPLANNER)
    assert [m.get_type() for m in down_link.sent] == [
        "MISSION_REQUEST_LIST", "MISSION_REQUEST_INT", "MISSION_REQUEST_INT", "MISSION_REQUEST_INT",
        "MISSION_ACK"]


def test_an_upload_answers_the_legacy_mission_request_too():
    link, tx = RecordingLink(), UploadTx(7, _fence_items(2), mission_type=FENCE)
    tx.attach(link, 0.0)
    tx.handle(_request(0, kind="legacy"), 0.1)
    tx.handle(_request(1, kind="legacy"), 0.2)
    assert [m.get_type() for m in link.sent] == ["MISSION_COUNT", "MISSION_ITEM_INT", "MISSION_ITEM_INT"]


def test_an_empty_download_completes_on_the_count_and_a_one_item_one_on_its_item():
    link, empty = RecordingLink(), DownloadTx(7)
    empty.attach(link, 0.0)
    empty.handle(M.MAVLink_mission_count_message(255, 190, 0, 0), 0.1)
    assert empty.ok and empty.result == []
    assert [m.get_type() for m in link.sent] == ["MISSION_REQUEST_LIST", "MISSION_ACK"]
    link, one = RecordingLink(), DownloadTx(7)
    one.attach(link, 0.0)
    one.handle(M.MAVLink_mission_count_message(255, 190, 1, 0), 0.1)
    assert not one.done
    item = _fence_items(1)[0]
    item.mission_type = 0
    one.handle(item, 0.2)
    assert one.ok and len(one.result) == 1


def test_the_upload_refusals_say_exactly_what_was_asked_and_what_was_due():
    link, tx = RecordingLink(), UploadTx(7, _fence_items(3), mission_type=FENCE)
    tx.attach(link, 0.0)
    tx.handle(_request(0), 0.1)
    tx.handle(_request(5), 0.2)
    assert tx.error == ("mission upload: the vehicle requested item 5, but the mission has 3 items "
                        "(items 0..2; expected item 1)")
    assert tx.retryable is True
    link, tx = RecordingLink(), UploadTx(7, _fence_items(3), mission_type=FENCE)
    tx.attach(link, 0.0)
    tx.handle(_request(2), 0.1)  # a jump before anything was sent: no repeat to allow
    assert tx.error == "mission upload: the vehicle requested item 2, expected item 0"


def test_a_download_item_past_the_count_says_how_many_items_there_are():
    for seq, what in ((3, " of a 3-item mission"), (2, "")):
        link, tx = RecordingLink(), DownloadTx(7, mission_type=FENCE)
        tx.attach(link, 0.0)
        tx.handle(M.MAVLink_mission_count_message(255, 190, 3, FENCE), 0.1)
        tx.handle(_fence_items(4)[seq], 0.2)
        assert tx.error == f"mission download: the vehicle sent item {seq}{what}, expected item 0"


def test_an_upload_that_hears_nothing_gives_up_naming_the_time_and_may_not_be_retried():
    link, tx = RecordingLink(), UploadTx(7, _fence_items(2), mission_type=FENCE)
    tx.attach(link, 10.0)
    t = 10.0
    while not tx.done:
        t += 0.25
        tx.tick(t)
    assert tx.error.startswith("mission upload: no MISSION_REQUEST_INT 0 (MISSION_COUNT sent ")
    assert tx.error.endswith(f" times in {t - 10.0:.1f} s)")
    assert tx.retryable is False


def test_a_mission_item_is_made_from_degrees_and_metres_with_the_protocols_defaults():
    from mission_ctrl.link.mission import item_int

    m = item_int(3, M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, M.MAV_CMD_NAV_WAYPOINT, (2.0,),
                 47.3977420, 8.5455940, 20.0)
    assert (m.seq, m.current, m.autocontinue, m.target_system, m.target_component) == (3, 0, 1, 0, 0)
    assert (m.param1, m.param2, m.param3, m.param4) == (2.0, 0.0, 0.0, 0.0)
    assert (m.x, m.y, m.z, m.mission_type) == (473977420, 85455940, 20.0, M.MAV_MISSION_TYPE_MISSION)
    assert (m.frame, m.command) == (M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, M.MAV_CMD_NAV_WAYPOINT)
    f = item_int(0, M.MAV_FRAME_GLOBAL_INT, M.MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION, (1.0, 2.0, 3.0, 4.0),
                 -35.0, 149.0, 5.0, mission_type=FENCE)
    assert (f.param1, f.param2, f.param3, f.param4) == (1.0, 2.0, 3.0, 4.0)
    assert (f.frame, f.command, f.mission_type) == (M.MAV_FRAME_GLOBAL_INT,
                                                    M.MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION, FENCE)
    f.pack(M.MAVLink(None, srcSystem=255))


def test_a_transfer_that_timed_out_is_tried_once_and_a_fresh_one_is_not_retryable():
    from mission_ctrl.link import LinkError
    from mission_ctrl.plans.transfer import run_transfer

    assert UploadTx(7, []).retryable is False and DownloadTx(7).retryable is False
    made = []

    def make():
        made.append(DownloadTx(1))
        return made[-1]

    with fake_link() as (link, fake):
        hear(link, fake, heartbeat(1))
        with pytest.raises(LinkError, match=r"^vehicle 1: timed out$"):
            run_transfer(link, make, timeout=1.0)
    assert len(made) == 1


def test_a_request_past_the_end_names_the_last_item_when_everything_was_sent():
    for sent, due in ((2, 2), (3, 2)):  # items 0..sent-1 sent; the item due, at most the last
        link, tx = RecordingLink(), UploadTx(7, _fence_items(3), mission_type=FENCE)
        tx.attach(link, 0.0)
        for seq in range(sent):
            tx.handle(_request(seq), 0.1 * (seq + 1))
        tx.handle(_request(5), 1.0)
        assert tx.error == ("mission upload: the vehicle requested item 5, but the mission has 3 "
                            f"items (items 0..2; expected item {due})")


def test_a_setup_request_waits_through_a_silence_past_the_heartbeat_timeout_and_succeeds_when_answered():
    """A vehicle silent for 4 s while the setup asks for its streams (a PX4 still starting
    up, a starved SITL) is asked again, not given up on at the heartbeat timeout."""
    from mission_ctrl.control.team import ControlConfig, request_telemetry, setup_command_kw

    clock = FakeClock(100.0)
    interval = M.MAV_CMD_SET_MESSAGE_INTERVAL
    with fake_link(clock=clock) as (link, fake):
        hear(link, fake, heartbeat(1))
        receive, silent_until = fake.receive, clock() + 4.0
        lost = []

        def answering_after_the_silence(timeout):
            lost.append(link.vehicles[1].loss is not None)
            if clock() > silent_until:  # back: heard, and every ask so far acked
                fake.inbox += [heartbeat(1), command_ack(1, interval)]
            return receive(timeout)

        fake.receive = answering_after_the_silence
        request_telemetry(link, [1], {M.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: 5.0},
                          setup_command_kw(ControlConfig()))
        assert any(lost) and link.vehicles[1].loss is None  # lost for its silence, then back
        assert len(fake.sent_of("COMMAND_LONG", 1)) > 10  # asked again all along the silence


def test_a_setup_request_to_a_vehicle_that_stays_silent_fails_naming_the_silence():
    from mission_ctrl.control.team import ControlConfig, request_telemetry, setup_command_kw
    from mission_ctrl.link import LinkError

    with fake_link(clock=FakeClock(100.0)) as (link, fake):
        hear(link, fake, heartbeat(1))
        with pytest.raises(LinkError, match=r"requesting telemetry failed: vehicle 1: "
                           r"MAV_CMD_SET_MESSAGE_INTERVAL: no COMMAND_ACK after 41 tries, "
                           r"vehicle silent for 3 s"):
            request_telemetry(link, [1], {M.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: 5.0},
                              setup_command_kw(ControlConfig()))
