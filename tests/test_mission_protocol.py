"""The mission protocol between the ground (mission_ctrl.link.mission, plans.transfer) and
fake-autopilot vehicles: loss, every MockLink failure mode once and for good, and the
ground's rules (timeouts, re-sends, refused sequences and early acks) on a fake clock."""

from __future__ import annotations

import itertools
import time
from concurrent.futures import ThreadPoolExecutor

import pytest
from ground_fakes import RecordingLink

from coopsearch_dialect import mavlink as M
from fake_autopilot import FaultConfig, MissionFaults, Swarm, VehicleConfig
from fake_autopilot.services.mission_faults import ALWAYS
from fake_autopilot.testing import free_udp_port
from mission_ctrl.link import GroundLink, LinkError
from mission_ctrl.link.mission import GIVE_UP, ITEM_RESEND, RESEND, DownloadTx, UploadTx
from mission_ctrl.plans.transfer import download_items, upload_items

N_ITEMS = 13
DOWNLOAD_FAULTS = {n for n in MissionFaults.NAMES if n.startswith(("no_count", "no_answer", "wrong_item", "nack_item"))}
# what the one-line error says for each fault that never stops
NAMED = {
    "no_request_item0": "no MISSION_REQUEST_INT 0 (MISSION_COUNT sent",
    "no_request_item1": "no MISSION_REQUEST_INT 1 (MISSION_ITEM_INT 0 sent",
    "wrong_request_item0": "requested item 1, expected item 0",
    "wrong_request_item1": "requested item 2, expected item 1",
    "nack_request_item0": "MAV_MISSION_ERROR (awaiting MISSION_REQUEST_INT 0",
    "nack_request_item1": "MAV_MISSION_ERROR (awaiting MISSION_REQUEST_INT 1",
    "drop_final_ack": f"no MISSION_ACK (MISSION_ITEM_INT {N_ITEMS - 1} sent",
    "nack_final_resend": f"MAV_MISSION_ERROR (awaiting MISSION_ACK, MISSION_ITEM_INT {N_ITEMS - 1} sent 2 times",
    "nack_upload": "MAV_MISSION_ERROR (awaiting MISSION_ACK)",
    "early_ack": f"early MISSION_ACK: the vehicle accepted the upload after {N_ITEMS - 1} of {N_ITEMS} items",
    "no_count": "no MISSION_COUNT (MISSION_REQUEST_LIST sent",
    "no_answer_item0": "no MISSION_ITEM_INT 0 (MISSION_REQUEST_INT 0 sent",
    "no_answer_item1": "no MISSION_ITEM_INT 1 (MISSION_REQUEST_INT 1 sent",
    "wrong_item0": "the vehicle sent item 1, expected item 0",
    "wrong_item1": "the vehicle sent item 2, expected item 1",
    "nack_item0": "MAV_MISSION_ERROR (awaiting MISSION_ITEM_INT 0",
    "nack_item1": "MAV_MISSION_ERROR (awaiting MISSION_ITEM_INT 1",
}


def mission(n: int = N_ITEMS) -> list:
    """Takeoff, waypoints 10 m apart, land: MISSION_ITEM_INT messages seq 0..n-1."""
    def one(i: int):
        cmd = M.MAV_CMD_NAV_TAKEOFF if i == 0 else M.MAV_CMD_NAV_LAND if i == n - 1 else M.MAV_CMD_NAV_WAYPOINT
        return M.MAVLink_mission_item_int_message(
            0, 0, i, M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, cmd, 0, 1, 0, 0, 0, 0,
            473977420 + 900 * i, 85455940 + 1300 * i, 20.0 + i, 0)
    return [one(i) for i in range(n)]


def same_items(got, sent) -> bool:
    key = lambda m: (m.seq, m.command, m.frame, m.x, m.y, round(m.z, 3))  # noqa: E731
    return got is not None and [key(m) for m in got] == [key(m) for m in sent]


# -- real vehicles -----------------------------------------------------------------------------
@pytest.fixture(scope="module")
def swarm():
    s = Swarm(lockstep=False, speedup=5)
    s.start()
    yield s
    s.stop()


_sysids = itertools.count(1)


@pytest.fixture
def team(swarm):
    """``team(k, **config)``: k new vehicles in the swarm and a GroundLink that has heard
    them all, on a free port; returns (link, [vehicles]). Closed after the test."""
    links = []

    def make(k: int = 1, **kw):
        port = free_udp_port()
        vehicles = [swarm.add(VehicleConfig(sysid=next(_sysids), endpoint=f"udpout:127.0.0.1:{port}", **kw))
                    for _ in range(k)]
        link = GroundLink([f"udpin:127.0.0.1:{port}"], team=[v.sysid for v in vehicles])
        links.append(link)
        link.wait_heartbeats(20.0)
        return link, vehicles

    yield make
    for link in links:
        link.close()


def test_uploads_succeed_10_of_10_under_30_percent_loss_each_way_and_read_back_the_same(team):
    link, vehicles = team(10, faults=FaultConfig(loss_in=0.3, loss_out=0.3))
    items = mission()
    ups = link.run([UploadTx(v.sysid, items) for v in vehicles], 60.0)
    assert [u.error for u in ups] == [None] * 10
    downs = link.run([DownloadTx(v.sysid) for v in vehicles], 60.0)
    assert [d.error for d in downs] == [None] * 10
    assert all(same_items(d.result, items) for d in downs)
    lost = sum(v.link.stats["tx_dropped_loss"] + v.link.stats["rx_dropped_loss"] for v in vehicles)
    assert lost > 100  # the loss was real


def test_a_lost_final_ack_is_recovered_within_the_upload_by_resending_the_last_item(team):
    link, (v,) = team(mission_faults=MissionFaults(drop_final_ack=1))
    tx = link.run([UploadTx(v.sysid, mission())], 10.0)[0]
    assert tx.ok, tx.error
    assert v.stats["fault_drop_final_ack"] == 1 and v.stats["mission_final_item_repeated"] >= 1


@pytest.mark.parametrize("fault", MissionFaults.NAMES)
def test_each_fault_once_the_transfer_recovers_and_reads_back_the_same(team, fault):
    link, (v,) = team(mission_faults=MissionFaults(**{fault: 1}))
    items = mission()
    t0 = time.monotonic()
    upload_items(link, v.sysid, items)
    assert same_items(download_items(link, v.sysid), items)
    assert v.stats[f"fault_{fault}"] == 1
    assert time.monotonic() - t0 < 3.0


def test_each_fault_for_good_fails_in_seconds_with_one_line_naming_the_vehicle_and_the_failure(team):
    made = {f: team(mission_faults=MissionFaults(**{f: ALWAYS})) for f in MissionFaults.NAMES}

    def attempt(fault: str):
        link, (v,) = made[fault]
        t0 = time.monotonic()
        try:
            if fault in DOWNLOAD_FAULTS:
                upload_items(link, v.sysid, mission())
                t0 = time.monotonic()
                download_items(link, v.sysid)
            else:
                upload_items(link, v.sysid, mission())
        except LinkError as e:
            return v.sysid, str(e), time.monotonic() - t0
        return v.sysid, None, time.monotonic() - t0

    with ThreadPoolExecutor(len(made)) as pool:
        results = dict(zip(made, pool.map(attempt, made)))
    for fault, (sysid, error, took) in results.items():
        assert error is not None, fault
        assert error.startswith(f"vehicle {sysid}: mission ") and "\n" not in error, (fault, error)
        assert NAMED[fault] in error, (fault, error)
        assert took < GIVE_UP + 3.0, (fault, took)


# -- the ground's rules on a fake clock ------------------------------------------------------
def _names(msgs) -> list[str]:
    return [m.get_type() + (f" {m.seq}" if hasattr(m, "seq") else "") for m in msgs]


def _request(seq: int):
    return M.MAVLink_mission_request_int_message(255, 190, seq, 0)


def _ack(result: int = M.MAV_MISSION_ACCEPTED):
    return M.MAVLink_mission_ack_message(255, 190, result, 0)


def _upload(n: int = 3):
    link, tx = RecordingLink(), UploadTx(7, mission(n))
    tx.attach(link, 0.0)
    return link, tx


def test_upload_resends_count_then_the_last_item_and_gives_up_naming_what_it_awaited():
    link, tx = _upload()
    tx.tick(RESEND - 0.01)
    tx.tick(RESEND)
    assert _names(link.sent) == ["MISSION_COUNT", "MISSION_COUNT"]
    tx.handle(_request(0), 1.0)
    tx.tick(1.0 + ITEM_RESEND)
    assert _names(link.sent[2:]) == ["MISSION_ITEM_INT 0", "MISSION_ITEM_INT 0"]
    t = 1.0 + ITEM_RESEND
    while not tx.done:
        t += ITEM_RESEND
        tx.tick(t)
    assert abs(t - (1.0 + GIVE_UP)) < 1e-6
    assert tx.error.startswith("mission upload: no MISSION_REQUEST_INT 1 (MISSION_ITEM_INT 0 sent 20 times")
    assert _names(link.sent[-1:]) == ["MISSION_ACK"] and link.sent[-1].type == M.MAV_MISSION_OPERATION_CANCELLED


def test_upload_answers_repeated_requests_and_a_lost_final_ack_costs_one_resend():
    link, tx = _upload()
    for t, seq in ((0.1, 0), (0.2, 1), (0.3, 0), (0.4, 1), (0.5, 2)):
        tx.handle(_request(seq), t)
    tx.tick(0.5 + ITEM_RESEND)  # the final ack was lost
    assert _names(link.sent[1:]) == [f"MISSION_ITEM_INT {s}" for s in (0, 1, 0, 1, 2, 2)]
    tx.handle(_ack(), 0.8)
    assert tx.ok


def test_upload_refuses_a_sequence_jump_and_an_item_never_announced():
    link, tx = _upload()
    tx.handle(_request(0), 0.1)
    tx.handle(_request(2), 0.2)
    assert tx.done and tx.retryable
    assert tx.error == "mission upload: the vehicle requested item 2, expected item 1 (or a repeat of 0..0)"
    assert link.sent[-1].type == M.MAV_MISSION_OPERATION_CANCELLED
    link, tx = _upload()
    tx.handle(_request(3), 0.1)
    assert tx.error.startswith("mission upload: the vehicle requested item 3, but the mission has 3 items")


def test_upload_refuses_an_early_ack_as_a_failure_and_an_error_ack_at_once_by_name():
    link, tx = _upload()
    tx.handle(_request(0), 0.1)
    tx.handle(_request(1), 0.2)
    tx.handle(_ack(), 0.3)
    assert tx.done and not tx.ok
    assert tx.error == ("mission upload: early MISSION_ACK: the vehicle accepted the upload after 2 of 3 "
                        "items were sent (expected MISSION_REQUEST_INT 2)")
    link, tx = _upload()
    tx.handle(_request(0), 0.1)
    tx.handle(_ack(M.MAV_MISSION_NO_SPACE), 0.2)
    assert tx.error == "mission upload: refused by the vehicle: MAV_MISSION_NO_SPACE (awaiting MISSION_REQUEST_INT 1)"
    assert not tx.retryable and tx.result == M.MAV_MISSION_NO_SPACE


def test_download_rerequests_ignores_late_copies_and_refuses_an_item_not_asked_for():
    link, tx = RecordingLink(), DownloadTx(7)
    tx.attach(link, 0.0)
    tx.handle(M.MAVLink_mission_count_message(255, 190, 3, 0), 0.1)
    tx.tick(0.1 + ITEM_RESEND)
    assert _names(link.sent) == ["MISSION_REQUEST_LIST", "MISSION_REQUEST_INT 0", "MISSION_REQUEST_INT 0"]
    items = mission(3)
    tx.handle(items[0], 0.4)
    tx.handle(items[0], 0.41)  # the answer to the repeated request
    assert not tx.done and len(tx.items) == 1
    tx.handle(items[2], 0.5)
    assert tx.error == "mission download: the vehicle sent item 2, expected item 1"
