"""GroundLink, its liveness policy, command transactions and scans, on a fake clock with an
in-memory transport: every time below is the link's clock, none is waited for."""

import pytest
from ground_fakes import (SENSOR, FakeClock, command_ack, fake_link, heartbeat, scan_message)

from coopsearch_dialect import Scan, mavlink
from mission_ctrl.link import LinkError
from mission_ctrl.link.command import CommandTx
from mission_ctrl.link.liveness import HEARTBEAT_TIMEOUT, LossReason

RTL = mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH
TERMINATION = mavlink.MAV_STATE_FLIGHT_TERMINATION


def hear(link, fake, *msgs):
    """Deliver ``msgs`` in one receive that takes no time."""
    fake.inbox += list(msgs)
    return link.pump(0.0)


def idle(link, clock, until):
    """Pump with nothing received until the clock reads ``until``."""
    link.pump(until - clock())
    assert clock() == until


# -- liveness -------------------------------------------------------------------------------
def test_heartbeat_timeout_default_is_three_seconds():
    with fake_link() as (link, _):
        assert link.liveness.heartbeat_timeout == HEARTBEAT_TIMEOUT == 3.0


def test_vehicle_silent_longer_than_the_heartbeat_timeout_is_lost_as_silent():
    clock = FakeClock(100.0)
    with fake_link(team=(1, 2), clock=clock) as (link, fake):
        hear(link, fake, heartbeat(1), heartbeat(2))
        v = link.vehicles[1]
        assert v.alive and v.last_seen == 100.0
        idle(link, clock, 102.0)
        hear(link, fake, heartbeat(2))  # vehicle 2 keeps talking
        idle(link, clock, 103.5)
        assert not v.alive
        assert v.loss.reason is LossReason.SILENT
        assert v.lost == "silent for 3 s"
        assert v.lost_at == 103.5
        assert link.vehicles[2].alive


def test_silence_is_measured_from_any_message_not_only_heartbeats():
    clock = FakeClock(100.0)
    with fake_link(clock=clock) as (link, fake):
        hear(link, fake, heartbeat(1))
        idle(link, clock, 102.5)
        hear(link, fake, command_ack(1, RTL))
        idle(link, clock, 105.5)
        assert link.vehicles[1].alive
        idle(link, clock, 105.75)
        assert link.vehicles[1].lost == "silent for 3 s"


def test_silence_exactly_the_timeout_is_not_a_loss_just_past_it_is():
    clock = FakeClock(100.0)
    with fake_link(clock=clock) as (link, fake):
        hear(link, fake, heartbeat(1))
        idle(link, clock, 103.0)  # exactly 3 s of silence
        assert link.vehicles[1].alive and link.vehicles[1].loss is None
        idle(link, clock, 103.0 + 1 / 1024)  # just past
        assert link.vehicles[1].loss.reason is LossReason.SILENT
        assert link.vehicles[1].lost_at == 103.0 + 1 / 1024


def test_the_heartbeat_timeout_is_the_links_parameter():
    clock = FakeClock(100.0)
    with fake_link(clock=clock, heartbeat_timeout=0.5) as (link, fake):
        hear(link, fake, heartbeat(1))
        idle(link, clock, 100.5)
        assert link.vehicles[1].alive
        idle(link, clock, 100.75)
        assert link.vehicles[1].lost == "silent for 0.5 s"


def test_a_vehicle_never_heard_is_not_lost_for_silence():
    clock = FakeClock(100.0)
    with fake_link(team=(1,), clock=clock) as (link, fake):
        idle(link, clock, 200.0)
        v = link.vehicles[1]
        assert v.loss is None and not v.heard and not v.alive


def test_silent_vehicle_heard_again_is_back():
    clock = FakeClock(100.0)
    with fake_link(clock=clock) as (link, fake):
        hear(link, fake, heartbeat(1))
        idle(link, clock, 104.0)
        assert link.vehicles[1].lost == "silent for 3 s"
        hear(link, fake, heartbeat(1))
        v = link.vehicles[1]
        assert v.alive and v.loss is None and v.lost is None
        assert v.last_seen == 104.0
        idle(link, clock, 107.0)  # the silence is counted afresh
        assert v.alive
        idle(link, clock, 107.25)
        assert v.loss.reason is LossReason.SILENT and v.lost_at == 107.25


def test_flight_termination_heartbeat_loses_the_vehicle_at_once():
    clock = FakeClock(100.0)
    with fake_link(clock=clock) as (link, fake):
        hear(link, fake, heartbeat(1))
        idle(link, clock, 100.5)
        hear(link, fake, heartbeat(1, status=TERMINATION))
        v = link.vehicles[1]
        assert not v.alive
        assert v.loss.reason is LossReason.TERMINATED
        assert v.lost == "flight termination"
        assert v.lost_at == 100.5


def test_terminated_vehicle_heard_again_stays_lost():
    clock = FakeClock(100.0)
    with fake_link(clock=clock) as (link, fake):
        hear(link, fake, heartbeat(1, status=TERMINATION))
        for t in (100.5, 101.0, 110.0):
            idle(link, clock, t)
            hear(link, fake, heartbeat(1))
            v = link.vehicles[1]
            assert v.loss.reason is LossReason.TERMINATED and v.lost_at == 100.0
            assert not v.alive


def test_silent_vehicle_that_comes_back_terminated_is_lost_for_good():
    clock = FakeClock(100.0)
    with fake_link(clock=clock) as (link, fake):
        hear(link, fake, heartbeat(1))
        idle(link, clock, 104.0)
        assert link.vehicles[1].loss.reason is LossReason.SILENT
        hear(link, fake, heartbeat(1, status=TERMINATION))
        assert link.vehicles[1].loss.reason is LossReason.TERMINATED
        hear(link, fake, heartbeat(1))
        assert not link.vehicles[1].alive


def test_termination_state_from_another_component_is_not_the_vehicles():
    with fake_link() as (link, fake):
        hear(link, fake, heartbeat(1, status=TERMINATION, compid=mavlink.MAV_COMP_ID_CAMERA))
        assert link.vehicles[1].alive


def test_messages_from_systems_outside_a_fixed_team_are_counted_and_ignored():
    with fake_link(team=(1,)) as (link, fake):
        hear(link, fake, heartbeat(9), command_ack(9, RTL))
        assert link.counters.unknown_system == 2
        assert set(link.vehicles) == {1}


def test_an_open_team_takes_vehicles_by_their_heartbeat_but_not_ground_stations():
    with fake_link(team=None) as (link, fake):
        hear(link, fake, command_ack(4, RTL), heartbeat(5, vtype=mavlink.MAV_TYPE_GCS),
             heartbeat(6))
        assert set(link.vehicles) == {6}
        assert link.counters.unknown_system == 2


def test_the_ground_sends_its_heartbeat_twice_a_second():
    clock = FakeClock(100.0)
    with fake_link(clock=clock) as (link, fake):
        for _ in range(40):
            link.pump(0.1)  # 100.1 .. 104.0
        beats = fake.sent_of("HEARTBEAT")
        # from 100.1 every 0.5 s, on the first pump at or after it (the clock moves 0.1 s a
        # pump, so rounding may push one beat a pump later): 7 or 8 beats in 3.9 s
        assert len(beats) in (7, 8), len(beats)
        assert all(m.type == mavlink.MAV_TYPE_GCS for m in beats)
        assert all(s is None for m, s in fake.sent if m.get_type() == "HEARTBEAT")


# -- command transactions -------------------------------------------------------------------
def test_command_is_resent_after_its_timeout_and_gives_up_after_its_retries():
    clock = FakeClock(100.0)
    with fake_link(clock=clock) as (link, fake):
        hear(link, fake, heartbeat(1))
        tx = link.start(CommandTx(1, RTL, timeout=0.5, retries=2))
        assert len(fake.sent_of("COMMAND_LONG", 1)) == 1
        idle(link, clock, 100.25)
        assert len(fake.sent_of("COMMAND_LONG", 1)) == 1  # not yet
        idle(link, clock, 100.5)
        assert len(fake.sent_of("COMMAND_LONG", 1)) == 2
        idle(link, clock, 100.75)
        assert len(fake.sent_of("COMMAND_LONG", 1)) == 2
        idle(link, clock, 101.0)
        sent = fake.sent_of("COMMAND_LONG", 1)
        assert len(sent) == 3 and not tx.done
        assert [m.confirmation for m in sent] == [0, 1, 2]
        assert all(m.command == RTL and m.target_system == 1 for m in sent)
        idle(link, clock, 101.5)
        assert tx.done and not tx.ok
        assert tx.error == "MAV_CMD_NAV_RETURN_TO_LAUNCH: no COMMAND_ACK after 3 tries"
        assert len(fake.sent_of("COMMAND_LONG", 1)) == 3
        assert tx not in link.transactions


def test_acknowledged_command_succeeds_with_the_result():
    with fake_link() as (link, fake):
        hear(link, fake, heartbeat(1))
        tx = link.start(CommandTx(1, RTL, timeout=0.5, retries=2))
        hear(link, fake, command_ack(1, RTL))
        assert tx.ok and tx.result == mavlink.MAV_RESULT_ACCEPTED


def test_refused_command_fails_with_the_results_name():
    with fake_link() as (link, fake):
        hear(link, fake, heartbeat(1))
        tx = link.start(CommandTx(1, RTL))
        hear(link, fake, command_ack(1, RTL, mavlink.MAV_RESULT_DENIED))
        assert tx.done and tx.result == mavlink.MAV_RESULT_DENIED
        assert tx.error == "MAV_CMD_NAV_RETURN_TO_LAUNCH MAV_RESULT_DENIED"


def test_run_one_raises_naming_the_vehicle_and_the_refusal():
    with fake_link() as (link, fake):
        hear(link, fake, heartbeat(1))
        fake.inbox.append(command_ack(1, RTL, mavlink.MAV_RESULT_UNSUPPORTED))
        with pytest.raises(LinkError, match="^vehicle 1: MAV_CMD_NAV_RETURN_TO_LAUNCH "
                                            "MAV_RESULT_UNSUPPORTED$"):
            link.run_one(CommandTx(1, RTL), timeout=5.0)


def test_in_progress_ack_extends_the_wait():
    clock = FakeClock(100.0)
    with fake_link(clock=clock) as (link, fake):
        tx = link.start(CommandTx(1, RTL, timeout=0.5, retries=0))
        idle(link, clock, 100.25)
        hear(link, fake, command_ack(1, RTL, mavlink.MAV_RESULT_IN_PROGRESS))
        idle(link, clock, 100.5)  # the first deadline has passed
        assert not tx.done and len(fake.sent_of("COMMAND_LONG")) == 1
        idle(link, clock, 100.75)
        assert tx.error == "MAV_CMD_NAV_RETURN_TO_LAUNCH: no COMMAND_ACK after 1 tries"


def test_command_ack_from_another_vehicle_is_ignored():
    clock = FakeClock(100.0)
    with fake_link(team=(1, 2), clock=clock) as (link, fake):
        hear(link, fake, heartbeat(1), heartbeat(2))
        tx = link.start(CommandTx(1, RTL, timeout=0.5, retries=1))
        hear(link, fake, command_ack(2, RTL), command_ack(2, RTL, mavlink.MAV_RESULT_DENIED))
        assert not tx.done
        idle(link, clock, 100.5)
        assert len(fake.sent_of("COMMAND_LONG", 1)) == 2  # still waiting: resent
        hear(link, fake, command_ack(1, RTL))
        assert tx.ok


def test_command_ack_for_another_ground_station_or_command_is_ignored():
    with fake_link() as (link, fake):
        tx = link.start(CommandTx(1, RTL))
        hear(link, fake, command_ack(1, RTL, target=254),
             command_ack(1, mavlink.MAV_CMD_NAV_LAND))
        assert not tx.done
        hear(link, fake, command_ack(1, RTL, target=0))  # broadcast ack: ours
        assert tx.ok


def test_transaction_to_a_terminated_vehicle_fails_naming_the_loss():
    with fake_link() as (link, fake):
        hear(link, fake, heartbeat(1, status=TERMINATION))
        tx = link.start(CommandTx(1, RTL))
        link.pump(0.0)
        assert tx.error == "MAV_CMD_NAV_RETURN_TO_LAUNCH: vehicle lost (flight termination)"


def test_transaction_to_a_vehicle_that_falls_silent_fails_naming_the_silence():
    clock = FakeClock(100.0)
    with fake_link(clock=clock) as (link, fake):
        hear(link, fake, heartbeat(1))
        tx = link.start(CommandTx(1, RTL, timeout=0.5, retries=1000))
        idle(link, clock, 103.0)
        assert not tx.done
        idle(link, clock, 103.25)  # lost in this pump; the transaction sees it in the next
        link.pump(0.0)
        assert tx.error == "MAV_CMD_NAV_RETURN_TO_LAUNCH: vehicle lost (silent for 3 s)"


def test_second_command_of_the_same_kind_waits_for_the_first():
    with fake_link() as (link, fake):
        first = link.start(CommandTx(1, RTL))
        second = link.start(CommandTx(1, RTL))
        other = link.start(CommandTx(1, mavlink.MAV_CMD_NAV_LAND))
        assert second in link.queued and other in link.transactions
        assert len(fake.sent_of("COMMAND_LONG")) == 2  # RTL once, LAND
        hear(link, fake, command_ack(1, RTL))
        assert first.ok and not second.done and second in link.transactions
        assert len(fake.sent_of("COMMAND_LONG")) == 3
        hear(link, fake, command_ack(1, RTL))
        assert second.ok


def test_run_times_out_on_the_link_clock():
    clock = FakeClock(100.0)
    with fake_link(clock=clock) as (link, fake):
        tx = CommandTx(1, RTL, timeout=10.0, retries=0)
        link.run([tx], timeout=2.0)
        assert tx.error == "timed out"
        assert 102.0 <= clock() < 102.1
        assert tx not in link.transactions


def test_wait_heartbeats_names_the_missing_vehicles():
    clock = FakeClock(100.0)
    with fake_link(team=(1, 2, 3), clock=clock) as (link, fake):
        fake.inbox.append(heartbeat(2))
        with pytest.raises(LinkError, match=r"^no heartbeat from vehicle\(s\) 1, 3 within 1 s$"):
            link.wait_heartbeats(timeout=1.0)


# -- scans ----------------------------------------------------------------------------------
def test_scan_from_a_team_vehicle_is_acknowledged_and_taken_once_even_if_delivered_twice():
    seen = []
    with fake_link(team=(1,), on_scan=seen.append) as (link, fake):
        hear(link, fake, heartbeat(1))
        msg = scan_message(1, seq=0, step=1, cell=(3, 4), detection=1)
        hear(link, fake, msg)
        hear(link, fake, scan_message(1, seq=0, step=1, cell=(3, 4), detection=1))  # a resend
        acks = fake.sent_of("COOPSEARCH_SCAN_ACK")
        assert len(acks) == 2  # every copy is acknowledged
        assert all((a.target_system, a.target_component, a.session, a.seq) == (1, SENSOR, 7, 0)
                   for a in acks)
        assert all(s == 1 for m, s in fake.sent if m.get_type() == "COOPSEARCH_SCAN_ACK")
        got = link.take_scans()
        assert len(got) == 1 and isinstance(got[0], Scan)
        s = got[0]
        assert (s.system, s.component, s.session, s.seq, s.step, s.cell_x, s.cell_y,
                s.detection) == (1, SENSOR, 7, 0, 1, 3, 4, 1)
        assert seen == got
        assert link.take_scans() == []


def test_scans_delivered_twice_in_one_receive_are_taken_once():
    with fake_link(team=(1, 2)) as (link, fake):
        hear(link, fake, *[scan_message(s, seq=q, step=q + 1, cell=(q, 0))
                           for q in range(3) for s in (1, 2) for _ in range(2)])
        got = link.take_scans()
        assert sorted((s.system, s.seq) for s in got) == [(s, q) for s in (1, 2) for q in range(3)]
        assert len(fake.sent_of("COOPSEARCH_SCAN_ACK")) == 12
        assert link.scans.duplicates == 6


def test_scan_from_an_unknown_system_is_counted_not_taken_nor_acknowledged():
    with fake_link(team=(1,)) as (link, fake):
        hear(link, fake, scan_message(9, seq=0, step=1, cell=(0, 0)))
        assert link.counters.unknown_system == 1
        assert link.take_scans() == []
        assert fake.sent_of("COOPSEARCH_SCAN_ACK") == []


def test_a_scan_is_heard_from_the_vehicle_and_keeps_it_alive():
    clock = FakeClock(100.0)
    with fake_link(clock=clock) as (link, fake):
        hear(link, fake, heartbeat(1))
        idle(link, clock, 102.5)
        hear(link, fake, scan_message(1, seq=0, step=1, cell=(0, 0)))
        idle(link, clock, 105.5)
        assert link.vehicles[1].alive
