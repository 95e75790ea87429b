"""Search sensor: reliable scan delivery under loss; death of a vehicle."""

from __future__ import annotations

import time

import pytest

import coopsearch_dialect as cd
from coopsearch_dialect import mavlink as mav
from fake_autopilot import FaultConfig
from fake_autopilot.testing import holds_for

M = mav


def _collect(ground, receiver, want, timeout=20.0):
    scans = []
    end = time.monotonic() + timeout
    while len(scans) < want and time.monotonic() < end:
        for m in ground.drain():
            s = receiver.handle(m)
            if s is not None:
                scans.append(s)
        time.sleep(0.005)
    return scans


def test_scan_is_reported_by_the_payload_component_and_acked(ground, make_vehicle):
    v = make_vehicle(sysid=5)
    rx = cd.ScanReceiver(ground.conn)
    seq = v.sensor.report(3, 4, True, value=0.9, step=17)
    (scan,) = _collect(ground, rx, 1, timeout=3)
    assert (scan.system, scan.component, scan.seq) == (5, v.config.sensor_component, seq)
    assert (scan.cell_x, scan.cell_y, scan.detection, scan.step) == (3, 4, 1, 17)
    assert abs(scan.value - 0.9) < 1e-6
    end = time.monotonic() + 2
    while v.sensor.unacked and time.monotonic() < end:
        time.sleep(0.01)
    assert v.sensor.unacked == 0


@pytest.mark.parametrize("loss", [0.3])
def test_no_scan_lost_and_none_counted_twice_under_loss(ground, make_vehicle, loss):
    v = make_vehicle(faults=FaultConfig(loss_out=loss, loss_in=loss, duplicate=0.1, reorder=0.1, seed=7),
                     scan_retry_s=0.05)
    rx = cd.ScanReceiver(ground.conn)
    n = 200
    for i in range(n):
        v.report_scan(i % 20, i // 20, i % 7 == 0)
    scans = _collect(ground, rx, n, timeout=30)
    assert sorted(s.seq for s in scans) == list(range(n))  # every scan, exactly once
    assert [(s.cell_x, s.cell_y) for s in sorted(scans, key=lambda s: s.seq)] == [(i % 20, i // 20) for i in range(n)]
    end = time.monotonic() + 20
    while v.sensor.unacked and time.monotonic() < end:
        for m in ground.drain():
            rx.handle(m)
        time.sleep(0.01)
    assert v.sensor.unacked == 0
    assert v.stats["scans_retransmitted"] > 0 and rx.duplicates > 0  # lost acks: copies seen again
    assert rx.delivered == n


def test_receiver_dedups_by_session_and_sequence():
    rx = cd.ScanReceiver()
    m = M.MAVLink_coopsearch_scan_message(11, 0, 0, 0, 1, 2, 0, 0, 0.0, 0.0, 0)
    m._header = M.MAVLink_header(m.id, 0, 0, 1, 191)
    assert rx.accept(m) is not None and rx.accept(m) is None
    m2 = M.MAVLink_coopsearch_scan_message(12, 0, 0, 0, 1, 2, 0, 0, 0.0, 0.0, 0)  # new session restarts
    m2._header = M.MAVLink_header(m2.id, 0, 0, 1, 191)
    assert rx.accept(m2) is not None
    assert (rx.delivered, rx.duplicates) == (2, 1)


def test_kill_sends_final_heartbeat_and_statustext_then_silence(ground, make_vehicle, swarm):
    v = make_vehicle(sysid=2)
    ground.wait("HEARTBEAT", lambda m: m.get_srcComponent() == v.config.sensor_component)
    ground.drain()
    v.kill("shot down")
    got = ground.wait_all(0.3)
    hbs = [m for m in got if m.get_type() == "HEARTBEAT" and m.get_srcComponent() == 1]
    texts = [m for m in got if m.get_type() == "STATUSTEXT"]
    assert hbs and hbs[-1].system_status == M.MAV_STATE_FLIGHT_TERMINATION
    assert texts and "shot down" in texts[-1].text
    swarm.run_for(5.0)
    ground.mav.command_long_send(2, 1, M.MAV_CMD_REQUEST_MESSAGE, 0, 148, 0, 0, 0, 0, 0, 0)
    # nothing from any component, even when asked, for longer than a wall-clock heartbeat period
    holds_for(lambda: ground.drain() == [], 1.5, "silence from the dead vehicle")
    assert not v.alive and v.sensor.report(1, 1, False) == -1


def test_attached_world_hook_is_asked_every_tick_and_its_readings_reported(ground, make_vehicle, swarm):
    from fake_autopilot import Reading

    v = make_vehicle()
    calls = []

    def world(vehicle, dt):
        calls.append(dt)
        if len(calls) % 5 == 0:
            return [Reading(len(calls), 0, True, 1.0, step=len(calls))]
        return None

    v.sensor.attach(world)
    rx = cd.ScanReceiver(ground.conn)
    swarm.step(1.0)
    v.sensor.attach(None)
    scans = _collect(ground, rx, 2, timeout=3)
    assert len(calls) == 10
    assert sorted((s.cell_x, s.step) for s in scans) == [(5, 5), (10, 10)]


def test_sensor_status_lets_the_ground_know_it_has_every_scan_of_a_step(ground, make_vehicle, swarm):
    v = make_vehicle(faults=FaultConfig(loss_out=0.4, loss_in=0.4, seed=11), scan_retry_s=0.05)
    rx = cd.ScanReceiver(ground.conn)
    for i in range(30):
        v.sensor.report(i, 0, False, step=1)
    v.sensor.mark_step(1)
    end = time.monotonic() + 20
    while time.monotonic() < end:
        for m in ground.drain():
            rx.handle(m)
        if rx.step_of(v.sysid) == 1 and rx.missing(v.sysid) == 0:
            break
        time.sleep(0.01)
    assert rx.step_of(v.sysid) == 1 and rx.missing(v.sysid) == 0 and rx.delivered == 30
