"""Forged frames do not kill a team member: without a key a frame claiming a vehicle's
system id from another address than its route is dropped (``spoofed``), with a key an
unsigned one is (``unsigned``), and a replayed signed one is (``replayed``); the vehicle's
own termination heartbeat still loses it at once. Real fake autopilots on free ports."""

from __future__ import annotations

import hashlib
import socket
import time

import pytest

from coopsearch_dialect import mavlink
from fake_autopilot import Swarm, VehicleConfig
from fake_autopilot.testing import free_udp_port
from mission_ctrl.link import GroundLink, action
from mission_ctrl.link.liveness import LossReason
from mission_ctrl.link.signing import sign_outgoing
from mission_ctrl.link.transport import Transport

KEY = hashlib.sha256(b"coopsearch team key").digest()
SYSID = 4
TERMINATION = mavlink.MAV_STATE_FLIGHT_TERMINATION


@pytest.fixture
def swarm():
    s = Swarm(lockstep=False, speedup=5.0)
    s.start()
    yield s
    s.stop()


@pytest.fixture
def forger():
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    yield s
    s.close()


def heartbeat_frames(sysid: int, n: int, status: int = TERMINATION, key: bytes | None = None) -> list[bytes]:
    """``n`` autopilot HEARTBEATs of ``sysid`` in ``status`` (signed with ``key``, if given)."""
    packer = mavlink.MAVLink(None, srcSystem=sysid, srcComponent=mavlink.MAV_COMP_ID_AUTOPILOT1)
    if key is not None:
        sign_outgoing(packer, key)
    out = []
    for _ in range(n):
        hb = mavlink.MAVLink_heartbeat_message(
            mavlink.MAV_TYPE_QUADROTOR, mavlink.MAV_AUTOPILOT_PX4,
            mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 0, status, 3)
        out.append(hb.pack(packer))
        packer.seq += 1
    return out


def flying_team(swarm, key):
    """A vehicle sending to a ground's free port; returns (vehicle, link, port)."""
    port = free_udp_port()
    v = swarm.add(VehicleConfig(sysid=SYSID, endpoint=f"udpout:127.0.0.1:{port}", signing_key=key))
    link = GroundLink([f"udpin:127.0.0.1:{port}"], team=[SYSID], signing_key=key)
    link.wait_heartbeats(5.0)
    return v, link, port


def heartbeats_go_on(link, n: int = 2) -> None:
    """Pump until the vehicle's own heartbeat has been heard ``n`` more times."""
    v = link.vehicles[SYSID]
    for _ in range(n):
        last = v.last_heartbeat
        link.wait_for(lambda: v.last_heartbeat > last, 3.0, "the vehicle's next heartbeat")


@pytest.mark.parametrize("keyed", [False, True], ids=["no-key", "key"])
def test_forged_termination_heartbeats_mid_run_do_not_lose_a_healthy_vehicle(swarm, forger, keyed):
    v, link, port = flying_team(swarm, KEY if keyed else None)
    with link:
        heartbeats_go_on(link)
        counter = "unsigned" if keyed else "spoofed"
        for frame in heartbeat_frames(SYSID, 3):
            forger.sendto(frame, ("127.0.0.1", port))
        link.wait_for(lambda: getattr(link.counters, counter) >= 3, 3.0, f"3 {counter} frames")
        heartbeats_go_on(link)
        state = link.vehicles[SYSID]
        assert state.alive and state.loss is None
        assert state.system_status != TERMINATION
        assert getattr(link.counters, counter) == 3
        assert link.transport.routes[SYSID][1] == v.link.local_address
        link.run_one(action.set_mode(SYSID, state.flavour, "GUIDED"), 5.0)  # still flown


def test_forged_frames_signed_with_another_key_do_not_lose_a_keyed_vehicle(swarm, forger):
    v, link, port = flying_team(swarm, KEY)
    with link:
        for frame in heartbeat_frames(SYSID, 3, key=hashlib.sha256(b"guess").digest()):
            forger.sendto(frame, ("127.0.0.1", port))
        link.wait_for(lambda: link.counters.bad_signature >= 3, 3.0, "3 badly signed frames")
        heartbeats_go_on(link)
        assert link.vehicles[SYSID].alive and link.counters.bad_signature == 3


@pytest.mark.parametrize("keyed", [False, True], ids=["no-key", "key"])
def test_a_real_termination_heartbeat_from_the_vehicles_route_loses_it_at_once(swarm, keyed):
    v, link, _ = flying_team(swarm, KEY if keyed else None)
    with link:
        heartbeats_go_on(link, 1)
        t0 = link.clock()
        v.kill("shot down")
        state = link.vehicles[SYSID]
        link.wait_for(lambda: state.loss is not None, 1.0, "the vehicle's loss")
        assert state.loss.reason is LossReason.TERMINATED
        assert state.loss.at - t0 < 1.0 < link.liveness.heartbeat_timeout
        assert link.counters.spoofed == link.counters.unsigned == 0


# -- the transport's rules, on sockets, with the transport's clock in hand -----------------
class Clock:
    def __init__(self) -> None:
        self.now = 1000.0

    def __call__(self) -> float:
        return self.now


def receive_until(t: Transport, cond, timeout: float = 2.0) -> list:
    """Messages received until ``cond()`` holds (AssertionError after ``timeout`` s)."""
    out: list = []
    deadline = time.monotonic() + timeout
    while not cond():
        assert time.monotonic() < deadline, "timed out"
        out += t.receive(0.02)
    return out


@pytest.fixture
def sockets():
    socks = []
    for _ in range(2):
        s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        s.bind(("127.0.0.1", 0))
        socks.append(s)
    yield socks
    for s in socks:
        s.close()


def test_a_route_silent_longer_than_the_timeout_is_relearned_at_a_new_address(sockets):
    clock = Clock()
    t = Transport(["udpin:127.0.0.1:0"], clock=clock, route_timeout=3.0)
    real, other = sockets
    dest = ("127.0.0.1", t.endpoints[0].local_port)
    c = t.counters
    try:
        real.sendto(heartbeat_frames(SYSID, 1, mavlink.MAV_STATE_ACTIVE)[0], dest)
        assert len(receive_until(t, lambda: c.received == 1)) == 1
        clock.now += 2.9  # alive still: the other address is not the vehicle
        other.sendto(heartbeat_frames(SYSID, 1, mavlink.MAV_STATE_ACTIVE)[0], dest)
        assert receive_until(t, lambda: c.spoofed == 1) == []
        assert t.routes[SYSID][1] == real.getsockname()
        clock.now += 3.1  # the route has been silent too long: the vehicle moved
        other.sendto(heartbeat_frames(SYSID, 1, mavlink.MAV_STATE_ACTIVE)[0], dest)
        assert len(receive_until(t, lambda: c.received == 2)) == 1
        assert t.routes[SYSID][1] == other.getsockname()
        real.sendto(heartbeat_frames(SYSID, 1, mavlink.MAV_STATE_ACTIVE)[0], dest)
        assert receive_until(t, lambda: c.spoofed == 2) == []  # the old address is a stranger now
        t.send(mavlink.MAVLink_heartbeat_message(6, 8, 0, 0, 4, 3), SYSID)
        other.settimeout(2.0)
        assert other.recvfrom(1024)[0]  # answers go to the route
    finally:
        t.close()


def test_a_signed_frame_replayed_from_another_address_is_refused(sockets):
    t = Transport(["udpin:127.0.0.1:0"], signing_key=KEY)
    real, other = sockets
    dest = ("127.0.0.1", t.endpoints[0].local_port)
    c = t.counters
    first, second = heartbeat_frames(SYSID, 2, key=KEY)
    try:
        real.sendto(first, dest)
        got = receive_until(t, lambda: c.received == 1)
        assert got[0].get_signed()
        other.sendto(first, dest)  # the same frame from elsewhere
        real.sendto(first, dest)  # and from the vehicle's own address
        assert receive_until(t, lambda: c.replayed == 2) == []
        other.sendto(second, dest)  # a fresh signed frame is the vehicle's wherever it comes from
        assert len(receive_until(t, lambda: c.received == 2)) == 1
        assert t.routes[SYSID][1] == other.getsockname()
        assert (c.unsigned, c.bad_signature, c.spoofed, c.bad_data) == (0, 0, 0, 0)
    finally:
        t.close()


def test_a_keyed_transport_signs_what_it_sends(sockets):
    t = Transport(["udpin:127.0.0.1:0"], signing_key=KEY)
    real, _ = sockets
    dest = ("127.0.0.1", t.endpoints[0].local_port)
    try:
        real.sendto(heartbeat_frames(SYSID, 1, key=KEY)[0], dest)
        receive_until(t, lambda: t.counters.received == 1)
        t.send(mavlink.MAVLink_heartbeat_message(6, 8, 0, 0, 4, 3), SYSID)
        real.settimeout(2.0)
        data, _ = real.recvfrom(1024)
        checker = mavlink.MAVLink(None)
        checker.signing.secret_key = KEY
        m = checker.parse_buffer(data)[0]
        assert m.get_type() == "HEARTBEAT" and m.get_signed() and m._link_id == 0
    finally:
        t.close()
